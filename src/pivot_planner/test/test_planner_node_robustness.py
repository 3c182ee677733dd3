# Copyright 2026 pivot_feeder_ws maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The planner node against hostile or mistaken input over DDS (issue 19 items 5, 10, 11, 13).

An overflowing quaternion, an absurd yaw, a library with a broken part, a large part's markers,
a parts_dir changed by a peer, and a node started on a library that is not there.
"""

import os
import shutil
import subprocess
import time

import pytest
from rclpy.parameter import Parameter
from scipy.spatial.transform import Rotation
from visualization_msgs.msg import MarkerArray

from geometry_msgs.msg import Quaternion
from pivot_msgs.msg import Status
from pivot_msgs.srv import ListParts, LoadPart, PlanReorientation

from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import classify_orientation
from pivot_planner.planner_node import MAX_MARKER_TRIANGLES

from part_builders import DIFFERENTIAL, PARTS_DIR
from test_planner_node import LATCHED, TIMEOUT, Graph


@pytest.fixture(scope='module')
def library(tmp_path_factory):
    library = str(tmp_path_factory.mktemp('robust') / 'parts')
    os.makedirs(library)
    for name in ('notched_block', 'chamfered_block'):
        for extension in ('yaml', 'stl'):
            shutil.copy(os.path.join(PARTS_DIR, f'{name}.{extension}'), library)
    with open(os.path.join(library, 'huge.yaml'), 'w', encoding='utf-8') as stream:
        stream.write('mesh: notched_block.stl\nunits: 1e300\n')
    with open(os.path.join(library, 'typo.yaml'), 'w', encoding='utf-8') as stream:
        stream.write('mesh: notched_block.stl\nunit: 0.001\n')
    shutil.copy(os.path.join(DIFFERENTIAL, 'diff_pinion.stl'), library)
    with open(os.path.join(library, 'pinion.yaml'), 'w', encoding='utf-8') as stream:
        stream.write('mesh: diff_pinion.stl\nunits: 0.001\nmin_margin: 0.05\n')
    return library


@pytest.fixture(scope='module')
def graph(library):
    graph = Graph([Parameter('parts_dir', value=library), Parameter('warm_up', value=False)],
                  namespace='/robust_test')
    yield graph
    graph.close()


def _plan(graph, **fields):
    request = dict(part_id='notched_block', goal_pose_id=0,
                   start_kind=PlanReorientation.Request.START_POSE_ID, start_pose_id=1)
    request.update(fields)
    return graph.call(PlanReorientation, 'plan_reorientation', **request)


def test_an_overflowing_quaternion_is_classified_as_its_rotation(graph, library):
    """
    Test that an overflowing quaternion is classified as its rotation.

    (1e300, 1e300, 0, 0) was read as the identity and got a wrong SUCCESS.
    """
    part = load_library_part(read_definition(os.path.join(library, 'notched_block.yaml'),
                                             library))
    expected, _ = classify_orientation(Rotation.from_quat([1, 1, 0, 0]).as_matrix(), part.poses)
    assert expected != classify_orientation(Rotation.identity().as_matrix(), part.poses)[0]
    response = _plan(graph, start_kind=PlanReorientation.Request.START_ORIENTATION,
                     start_orientation=Quaternion(x=1e300, y=1e300, z=0.0, w=0.0))
    assert response.status.code == Status.SUCCESS, response.status.message
    assert response.classified_start_pose_id == expected
    response = _plan(graph, start_kind=PlanReorientation.Request.START_ORIENTATION,
                     start_orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=0.0))
    assert response.status.code == Status.INVALID_REQUEST


@pytest.mark.parametrize('yaw', [1e300, -1e4, float('inf')])
def test_an_absurd_goal_yaw_is_refused(graph, yaw):
    response = _plan(graph, goal_yaw=yaw)
    assert response.status.code == Status.INVALID_REQUEST
    assert 'goal yaw' in response.status.message


def test_list_parts_reports_the_bad_parts_and_serves_the_rest(graph):
    """
    Test that list_parts reports the bad parts and serves the rest.

    A units: 1e300 part made list_parts fail for the whole library (code 199).
    """
    response = graph.call(ListParts, 'list_parts')
    assert response.status.code == Status.SUCCESS, response.status.message
    parts = {p.part_id: p for p in response.parts}
    assert set(parts) == {'chamfered_block', 'huge', 'notched_block', 'pinion', 'typo'}
    assert parts['notched_block'].loaded and parts['chamfered_block'].loaded
    assert parts['huge'].status.code == Status.PART_LOAD_FAILED
    assert 'units: 1e+300' in parts['huge'].status.message
    assert parts['typo'].status.code == Status.PART_LOAD_FAILED
    assert "did you mean 'units'" in parts['typo'].status.message


@pytest.mark.slow
def test_the_pose_markers_of_a_large_part_are_bounded(graph):
    """
    Test that the pose markers of a large part are bounded.

    The full mesh in every pose was most of load_part's cost (a 131k-triangle part took 12 s);
    the pinion has 14,800 triangles in each of its 112 poses.
    """
    received = []
    subscription = graph.client.create_subscription(
        MarkerArray, 'stable_pose_markers', received.append, LATCHED)
    try:
        begin = time.monotonic()
        response = graph.call(LoadPart, 'load_part', part_id='pinion')
        assert response.status.code == Status.SUCCESS, response.status.message
        elapsed = time.monotonic() - begin
        deadline = time.monotonic() + TIMEOUT
        while not any(m.markers and m.markers[0].ns.startswith('pinion') for m in received) \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        markers = next(m for m in reversed(received) if m.markers[0].ns.startswith('pinion'))
        points = sum(len(marker.points) for marker in markers.markers)
        assert 0 < points <= 3 * MAX_MARKER_TRIANGLES
        assert len(markers.markers) == min(64, response.part.n_stable_poses)
        assert elapsed < 30.0
    finally:
        graph.client.destroy_subscription(subscription)


def test_parts_dir_is_read_only(graph, library):
    result = graph.planner.set_parameters([Parameter('parts_dir', value=PARTS_DIR)])
    assert not result[0].successful and 'read-only' in result[0].reason
    assert graph.planner.get_parameter('parts_dir').value == library
    assert graph.call(ListParts, 'list_parts').status.code == Status.SUCCESS


def _executable(package, name):
    prefix = os.environ.get('PIVOT_WS', '')
    return os.path.join(prefix, 'install', package, 'lib', package, name)


@pytest.mark.slow
@pytest.mark.parametrize('package, name', [('pivot_planner', 'planner_node'),
                                           ('pose_sensor_sim', 'pose_sensor')])
@pytest.mark.parametrize('kind, message', [('missing', 'is not a directory'),
                                           ('empty', 'holds no part definitions')])
def test_a_node_refuses_to_start_without_parts(tmp_path, package, name, kind, message):
    parts_dir = str(tmp_path / kind)
    if kind == 'empty':
        os.makedirs(parts_dir)
    result = subprocess.run([_executable(package, name), '--ros-args', '-r',
                             '__ns:=/refusal_test', '-p', f'parts_dir:={parts_dir}'],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    output = result.stdout + result.stderr
    lines = [line for line in output.splitlines() if 'refusing to start' in line]
    assert len(lines) == 1 and message in lines[0] and parts_dir in lines[0], output
    assert 'Traceback' not in output


def test_the_preparations_log_writes_every_level_from_one_logger():
    """A warning then an info through leveled_log: rclpy refused it from one line (CI, 14)."""
    import rclpy.logging
    from pivot_planner.ros_support import leveled_log
    log = leveled_log(rclpy.logging.get_logger('leveled_log_test'))
    for level in ('warning', 'info', 'error', 'debug', 'info', 'warning'):
        log(level, f'a message at {level}')
