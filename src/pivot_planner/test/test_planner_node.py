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
The planner node over DDS.

Every service, every error code, path refusal, caching, markers, parameter validation, and a
cached answer while a large part is computing.
"""

import math
import os
import subprocess
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation

from pivot_msgs.msg import Status
from pivot_msgs.srv import (GetStablePoses, GetTransitionMatrix, ListParts, LoadPart,
                            PlanReorientation)
from geometry_msgs.msg import Quaternion
from visualization_msgs.msg import MarkerArray

from pivot_planner.core import (DEFAULT_TRANSIENT_DEPTH, augmented_matrix, capture_regions,
                                capturing_grasps, gauss_map, load_part, plan_lengths,
                                shortest_plan, stable_poses, transition_matrix, tumble)
from pivot_planner.core.orientation import DOWN, quaternion_to_matrix, yaw_about_vertical
from pivot_planner.core.symmetry import part_symmetry, pose_classes
from pivot_planner.planner_node import PlannerNode
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from part_builders import PARTS_DIR
from planner_library import make_library

pytestmark = pytest.mark.integration

TIMEOUT = 60.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Graph:
    """A client node (and optionally the planner node) spun by a background executor."""

    def __init__(self, planner_parameters=None, namespace='/planner_test'):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.planner = None
        if planner_parameters is not None:
            self.planner = PlannerNode(context=self.context, namespace=namespace,
                                       parameter_overrides=planner_parameters)
            self.executor.add_node(self.planner)
        self.client = rclpy.create_node('planner_test_client', context=self.context,
                                        namespace=namespace)
        self.executor.add_node(self.client)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.clients = {}

    def call(self, kind, name, timeout=TIMEOUT, **fields):
        client = self.clients.get(name)
        if client is None:
            client = self.clients[name] = self.client.create_client(kind, name)
            assert client.wait_for_service(timeout_sec=TIMEOUT), f'{name} not available'
        response = client.call(kind.Request(**fields), timeout_sec=timeout)
        assert response is not None, f'{name}: no answer in {timeout} s'
        return response

    def close(self):
        self.executor.shutdown()
        if self.planner is not None:
            self.planner.destroy_node()
        self.client.destroy_node()
        rclpy.shutdown(context=self.context)


def _node_limits(library, part_id):
    """
    Return the limits the node plans the part with by default (metres).

    The cell gripper's, with the pads it mounts for the part.
    """
    return PartsLibrary(PlannerSettings(parts_dir=library, gripper=cell_gripper())).limits(
        part_id)


@pytest.fixture(scope='module')
def library(tmp_path_factory):
    return make_library(str(tmp_path_factory.mktemp('library')))


@pytest.fixture(scope='module')
def graph(library):
    # The large part's matrix may take longer than the default request timeout on a busy
    # machine: these tests wait for results, test_planner_node_robustness for the timeout.
    graph = Graph([Parameter('parts_dir', value=library),
                   Parameter('request_timeout', value=300.0)])
    yield graph
    graph.close()


def test_list_parts_reports_load_errors_without_stopping(graph):
    response = graph.call(ListParts, 'list_parts')
    assert response.status.code == Status.SUCCESS
    parts = {p.part_id: p for p in response.parts}
    assert set(parts) == {'absolute', 'broken', 'chamfered_block', 'escape', 'notched_block',
                          'pinion', 'pyramid', 'symlinked'}
    assert parts['notched_block'].loaded and parts['notched_block'].n_stable_poses == 6
    assert parts['notched_block'].mass == pytest.approx(60000e-9 * 2700.0)
    assert parts['broken'].status.code == Status.PART_LOAD_FAILED
    assert 'not watertight' in parts['broken'].status.message
    assert parts['escape'].status.code == Status.PATH_OUTSIDE_LIBRARY
    assert parts['symlinked'].status.code == Status.PATH_OUTSIDE_LIBRARY


def test_the_warm_up_prepares_the_parts_in_the_background(graph):
    """
    Test that each loadable part gets its capture regions and capturing grasps soon after start-up.

    list_parts says so, so that the first capturing plan is answered at once.
    """
    deadline = time.monotonic() + 120.0
    while True:
        parts = {p.part_id: p for p in graph.call(ListParts, 'list_parts').parts}
        if parts['notched_block'].prepared and parts['chamfered_block'].prepared:
            break
        assert time.monotonic() < deadline, 'the warm-up did not finish'
        time.sleep(0.2)
    assert not parts['broken'].prepared
    response = _plan(graph, start_pose_id=1, goal_pose_id=0, allow_capturing=True)
    assert response.status.code == Status.SUCCESS, response.status.message


@pytest.mark.parametrize('part_id, code, text', [
    ('notched_block', Status.SUCCESS, '6 stable poses'),
    ('broken', Status.PART_LOAD_FAILED, 'not watertight'),
    ('escape', Status.PATH_OUTSIDE_LIBRARY, 'relative path inside'),
    ('symlinked', Status.PATH_OUTSIDE_LIBRARY, 'resolves outside'),
    ('absolute', Status.PATH_OUTSIDE_LIBRARY, 'relative path inside'),
    ('../escape', Status.UNKNOWN_PART, 'unknown part'),
    ('nope', Status.UNKNOWN_PART, 'unknown part'),
])
def test_load_part(graph, part_id, code, text):
    response = graph.call(LoadPart, 'load_part', part_id=part_id, reload=True)
    assert response.status.code == code, response.status.message
    assert text in response.status.message


def test_stable_poses_in_metres_equal_the_core(graph, library):
    response = graph.call(GetStablePoses, 'get_stable_poses', part_id='notched_block')
    assert response.status.code == Status.SUCCESS
    core = stable_poses(load_part(os.path.join(library, 'notched_block.stl'), scale=0.001))
    assert len(response.stable_poses) == len(core)
    for message, pose in zip(response.stable_poses, core, strict=True):
        np.testing.assert_allclose([message.normal.x, message.normal.y, message.normal.z],
                                   pose.normal, atol=1e-12)
        assert message.com_height == pytest.approx(pose.com_height)
        assert message.stability_margin == pytest.approx(pose.margin)


def test_transition_matrix_equals_the_core(graph, library):
    response = graph.call(GetTransitionMatrix, 'get_transition_matrix', part_id='notched_block',
                          mu=0.0)
    assert response.status.code == Status.SUCCESS
    matrix = response.matrix
    assert matrix.mu == 0.5 and matrix.m == 6 and len(matrix.entries) == 36
    part = load_part(os.path.join(library, 'notched_block.stl'), scale=0.001)
    core = transition_matrix(part, stable_poses(part), 0.5,
                             limits=_node_limits(library, 'notched_block')).required_mu()
    for entry in matrix.entries:
        expected = core[entry.from_pose_id, entry.to_pose_id]
        if np.isfinite(expected):
            assert entry.accessible and entry.required_mu == pytest.approx(expected, abs=1e-12)
            assert entry.feasible == (expected <= 0.5)
            assert entry.intervals
        else:
            assert not entry.accessible
    assert list(matrix.plan_lengths[:6]) == [0, 2, 1, 1, 1, 1]


def _plan(graph, timeout=TIMEOUT, **fields):
    defaults = dict(part_id='notched_block', start_kind=0, start_pose_id=4, goal_pose_id=0,
                    goal_yaw=0.3, mu=0.0, max_steps=4)
    defaults.update(fields)
    return graph.call(PlanReorientation, 'plan_reorientation', timeout=timeout, **defaults)


def test_plan_from_a_pose_id_equals_the_core_and_ends_in_the_goal_orientation(graph, library):
    response = _plan(graph)
    assert response.status.code == Status.SUCCESS, response.status.message
    part = load_part(os.path.join(library, 'notched_block.stl'), scale=0.001)
    poses = stable_poses(part)
    core = shortest_plan(transition_matrix(part, poses, 0.5,
                                           limits=_node_limits(library, 'notched_block')), 4, 0)
    steps = response.plan.steps
    assert [s.pose_before for s in steps] + [steps[-1].pose_after] == list(core.poses)
    last = steps[-1].orientation_after
    rotation = quaternion_to_matrix([last.x, last.y, last.z, last.w])
    np.testing.assert_allclose(rotation @ poses[0].normal, DOWN, atol=1e-9)
    assert yaw_about_vertical(rotation, poses[0].normal) == pytest.approx(0.3)
    # Each step's expected orientation rests the part on that step's goal pose.
    for step in steps:
        q = step.orientation_after
        rotation = quaternion_to_matrix([q.x, q.y, q.z, q.w])
        np.testing.assert_allclose(rotation @ poses[step.pose_after].normal, DOWN, atol=1e-9)


def test_plan_from_an_observed_orientation(graph, library):
    part = load_part(os.path.join(library, 'notched_block.stl'), scale=0.001)
    poses = stable_poses(part)
    message = graph.call(GetStablePoses, 'get_stable_poses', part_id='notched_block')
    assert [p.id for p in message.stable_poses] == [p.id for p in poses]
    # The probabilities are the core's exact basin areas.
    assert all(p.has_probability for p in message.stable_poses)
    np.testing.assert_allclose([p.probability for p in message.stable_poses],
                               gauss_map(part, poses).probabilities(), atol=1e-12)
    poses_message = message.stable_poses
    normal = np.array([poses_message[2].normal.x, poses_message[2].normal.y,
                       poses_message[2].normal.z])
    rotation, _ = Rotation.align_vectors([DOWN], [normal])
    observed = Rotation.from_rotvec([0.0, 0.0, 1.2]) * Rotation.from_rotvec([0.02, 0.0, 0.0]) \
        * rotation
    x, y, z, w = observed.as_quat()
    response = _plan(graph, start_kind=1, start_orientation=Quaternion(x=x, y=y, z=z, w=w))
    assert response.status.code == Status.SUCCESS, response.status.message
    assert response.classified_start_pose_id == 2 and response.start_at_rest
    assert response.classification_error == pytest.approx(0.02, abs=1e-6)
    tilted = (Rotation.from_rotvec([0.5, 0.0, 0.0]) * rotation).as_quat()
    response = _plan(graph, start_kind=1, start_orientation=Quaternion(
        x=tilted[0], y=tilted[1], z=tilted[2], w=tilted[3]))
    # Not at rest: the planner tumbles the observed configuration to the pose it will rest on.
    assert response.status.code == Status.SUCCESS, response.status.message
    assert not response.start_at_rest and response.start_predicted
    down = Rotation.from_quat(tilted).as_matrix().T @ np.array([0.0, 0.0, -1.0])
    expected = tumble(gauss_map(part, poses), down).pose_id
    assert response.classified_start_pose_id == expected
    assert response.plan.start_pose_id == expected


def test_capturing_grasps_shorten_plans_between_opposite_faces(graph, library):
    part = load_part(os.path.join(library, 'notched_block.stl'), scale=0.001)
    poses = stable_poses(part)
    opposite = [(i, j) for i in range(len(poses)) for j in range(len(poses))
                if poses[i].normal @ poses[j].normal < -0.999]
    assert opposite
    regions = capture_regions(gauss_map(part, poses))
    limits = _node_limits(library, 'notched_block')
    augmented = augmented_matrix(transition_matrix(part, poses, 0.5, limits=limits),
                                 capturing_grasps(part, poses, regions, limits=limits))
    # The half turn about y makes some opposite faces one pose class: already the goal.
    classes = pose_classes(part_symmetry(part), poses)
    same = [(i, j) for i, j in opposite if classes.class_of[i] == classes.class_of[j]]
    assert len(same) < len(opposite)
    for start, goal in same:
        response = _plan(graph, start_pose_id=start, goal_pose_id=goal, allow_capturing=True)
        assert response.status.code == Status.SUCCESS and not response.plan.steps
    for start, goal in sorted(set(opposite) - set(same)):
        pivots_only = _plan(graph, start_pose_id=start, goal_pose_id=goal)
        assert pivots_only.status.code == Status.SUCCESS
        assert not any(s.grasp.capturing for s in pivots_only.plan.steps)
        response = _plan(graph, start_pose_id=start, goal_pose_id=goal, allow_capturing=True)
        assert response.status.code == Status.SUCCESS, response.status.message
        core = shortest_plan(augmented, start, goal)
        steps = response.plan.steps
        assert [s.pose_before for s in steps] + [steps[-1].pose_after] == list(core.poses)
        assert [s.grasp.capturing for s in steps] == [s.use_capture for s in core.steps]
        assert len(steps) <= len(pivots_only.plan.steps)
        for step, arc in zip(steps, core.steps, strict=True):
            turn = step.tumble_rotation
            turn = quaternion_to_matrix([turn.x, turn.y, turn.z, turn.w])
            if arc.use_capture:
                q = step.grasp.pivot_configuration
                q = np.array([q.x, q.y, q.z])
                assert regions.contains(arc.to_id, q)[0]
                # The tumble's rotation takes the release configuration to the goal pose.
                np.testing.assert_allclose(turn.T @ q, poses[arc.to_id].normal, atol=1e-9)
            else:
                np.testing.assert_allclose(turn, np.eye(3), atol=1e-12)
    assert any(len(shortest_plan(augmented, i, j).steps) == 1 for i, j in opposite)


@pytest.mark.parametrize('fields, code, text', [
    (dict(part_id='nope'), Status.UNKNOWN_PART, 'unknown part'),
    (dict(mu=math.nan), Status.INVALID_REQUEST, 'friction'),
    (dict(mu=-0.5), Status.INVALID_REQUEST, 'friction'),
    (dict(goal_pose_id=17), Status.INVALID_REQUEST, 'out of range'),
    (dict(start_pose_id=99), Status.INVALID_REQUEST, 'out of range'),
    (dict(start_kind=1, start_orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)),
     Status.INVALID_REQUEST, 'quaternion'),
    (dict(start_kind=7), Status.INVALID_REQUEST, 'start_kind'),
    (dict(goal_yaw=math.inf), Status.INVALID_REQUEST, 'yaw'),
    (dict(max_steps=1), Status.UNREACHABLE_GOAL, 'fewest is 2'),
    (dict(part_id='pyramid', start_pose_id=0, goal_pose_id=1), Status.UNREACHABLE_GOAL,
     'any number'),
    (dict(part_id='broken'), Status.PART_LOAD_FAILED, 'not watertight'),
    (dict(part_id='escape'), Status.PATH_OUTSIDE_LIBRARY, 'inside the parts library'),
])
def test_plan_errors(graph, fields, code, text):
    response = _plan(graph, **fields)
    assert response.status.code == code, response.status.message
    assert text in response.status.message


def test_markers_are_latched(graph):
    graph.call(LoadPart, 'load_part', part_id='chamfered_block', reload=False)
    _plan(graph)
    received = {}
    for topic in ('stable_pose_markers', 'plan_markers'):
        graph.client.create_subscription(MarkerArray, topic,
                                         lambda m, t=topic: received.setdefault(t, m), LATCHED)
    deadline = time.monotonic() + TIMEOUT
    while len(received) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(received['plan_markers'].markers) == 2
    assert all(len(m.points) == 2 for m in received['plan_markers'].markers)
    assert len(received['stable_pose_markers'].markers) >= 6


def test_parameters_are_validated(graph, library):
    """
    Test that parts_dir is read-only after start-up.

    A peer cannot point the node at other files.
    """
    result = graph.planner.set_parameters([Parameter('parts_dir', value='/no/such/dir')])
    assert not result[0].successful and 'read-only' in result[0].reason
    result = graph.planner.set_parameters([Parameter('parts_dir', value='/tmp')])
    assert not result[0].successful and 'read-only' in result[0].reason
    assert graph.planner.get_parameter('parts_dir').value == library
    result = graph.planner.set_parameters([Parameter('default_mu', value=-1.0)])
    assert not result[0].successful


def test_the_pads_are_reported_and_the_gripper_parameters_checked(graph):
    """
    Check that every pad feeds the notched block in as many grasps: the largest is picked.

    The chamfered block's definition names its pads.
    """
    response = graph.call(LoadPart, 'load_part', part_id='notched_block', reload=False)
    assert response.status.code == Status.SUCCESS
    # 0.65 grasps expected (1.16 before the symmetry: pose 1 is the target pose 0's class).
    assert 'pads 12mm (picked: 100.0 % of drops fed, 100.0 % seated, 0.65 grasps expected; ' \
        '4mm 100.0 %, 0.65, 100.0 % seated; 6mm 100.0 %, 0.65, 100.0 % seated; 9mm 100.0 %, ' \
        '0.65, 100.0 % seated)' in response.status.message
    response = graph.call(LoadPart, 'load_part', part_id='chamfered_block', reload=False)
    assert 'pads 12mm (named by the part definition)' in response.status.message
    listed = graph.call(ListParts, 'list_parts').status.message
    assert 'chamfered_block 12mm' in listed and 'notched_block 12mm' in listed
    for name, value, reason in (('pads', '7mm', "no pads '7mm' in the set"),
                                ('gripper_file', '/no/such.yaml',
                                 'cannot read gripper description')):
        result = graph.planner.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and reason in result.reason


def test_cached_plan_is_answered_while_a_large_part_computes(graph):
    assert _plan(graph).status.code == Status.SUCCESS   # warm the cache
    client = graph.client.create_client(GetTransitionMatrix, 'get_transition_matrix')
    assert client.wait_for_service(timeout_sec=TIMEOUT)
    big = client.call_async(GetTransitionMatrix.Request(part_id='pinion', mu=0.5))
    time.sleep(0.5)
    for _ in range(5):
        assert _plan(graph).status.code == Status.SUCCESS
    assert not big.done(), 'the large matrix finished too early to prove anything'
    # The background warm-up prepares the pinion too (its capturing grasps take minutes; its
    # tumbling failed at once before issue 20's fix) and shares the interpreter with the
    # matrix: on a loaded machine 120 s were not always enough.
    deadline = time.monotonic() + 600.0
    while not big.done() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert big.result().status.code == Status.SUCCESS
    assert big.result().matrix.m > 50


def test_node_runs_as_its_own_process(library):
    prefix = os.environ.get('PIVOT_WS', '')
    executable = os.path.join(prefix, 'install', 'pivot_planner', 'lib', 'pivot_planner',
                              'planner_node')
    process = subprocess.Popen([executable, '--ros-args', '-r', '__ns:=/cross_process', '-p',
                                f'parts_dir:={library}'], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    graph = Graph(namespace='/cross_process')
    try:
        response = _plan(graph)
        assert response.status.code == Status.SUCCESS, response.status.message
        assert len(response.plan.steps) == 2
        assert _plan(graph, part_id='nope').status.code == Status.UNKNOWN_PART
        assert graph.call(LoadPart, 'load_part', part_id='symlinked').status.code == \
            Status.PATH_OUTSIDE_LIBRARY
        listed = graph.call(ListParts, 'list_parts')
        assert len(listed.parts) == 8
        matrix = graph.call(GetTransitionMatrix, 'get_transition_matrix',
                            part_id='chamfered_block', mu=0.6)
        assert matrix.status.code == Status.SUCCESS and matrix.matrix.m == 7
    finally:
        graph.close()
        process.terminate()
        process.wait(timeout=20)


def test_reload_drops_cached_results(tmp_path):
    library = make_library(str(tmp_path))
    # Ideal point fingers: no pads of the cell's gripper pivot the pyramid off its base (its
    # COG 7.5 mm up, the axis sinking as the COG hangs below it), at any friction.
    graph = Graph([Parameter('parts_dir', value=library), Parameter('gripper_file', value='')],
                  namespace='/reload_test')
    try:
        first = graph.call(GetTransitionMatrix, 'get_transition_matrix', part_id='pyramid', mu=0.0)
        assert first.matrix.mu == pytest.approx(0.3)
        assert _plan(graph, part_id='pyramid', start_pose_id=0, goal_pose_id=1).status.code == \
            Status.UNREACHABLE_GOAL
        definition = os.path.join(library, 'pyramid.yaml')
        with open(definition, encoding='utf-8') as stream:
            text = stream.read().replace('mu: 0.3', 'mu: 2.0')
        with open(definition, 'w', encoding='utf-8') as stream:
            stream.write(text)
        # Still cached until the reload.
        assert graph.call(GetTransitionMatrix, 'get_transition_matrix', part_id='pyramid',
                          mu=0.0).matrix.mu == pytest.approx(0.3)
        assert graph.call(LoadPart, 'load_part', part_id='pyramid', reload=True).part.mu == 2.0
        assert graph.call(GetTransitionMatrix, 'get_transition_matrix', part_id='pyramid',
                          mu=0.0).matrix.mu == pytest.approx(2.0)
        assert _plan(graph, part_id='pyramid', start_pose_id=0, goal_pose_id=1).status.code == \
            Status.SUCCESS
    finally:
        graph.close()


def test_markers_use_sim_time_when_set(library):
    from rosgraph_msgs.msg import Clock
    graph = Graph([Parameter('parts_dir', value=library), Parameter('use_sim_time', value=True)],
                  namespace='/sim_time_test')
    try:
        clock = graph.client.create_publisher(Clock, '/clock', 10)
        received = []
        graph.client.create_subscription(MarkerArray, 'stable_pose_markers', received.append,
                                         LATCHED)
        deadline = time.monotonic() + TIMEOUT
        while graph.planner.get_clock().now().nanoseconds < 42 * 10 ** 9 and \
                time.monotonic() < deadline:
            message = Clock()
            message.clock.sec = 42
            clock.publish(message)
            time.sleep(0.05)
        assert graph.call(LoadPart, 'load_part', part_id='notched_block').status.code == \
            Status.SUCCESS
        while not received and time.monotonic() < deadline:
            time.sleep(0.05)
        assert received[-1].markers[0].header.stamp.sec == 42
    finally:
        graph.close()


def test_plans_avoid_poses_in_shallow_wells(graph, library):
    """
    Test that plans pass through poses in shallow wells only when nothing else reaches the goal.

    The chamfered block's chamfer poses sit in wells far shallower than 1 mm (the node's default
    min_well_depth).
    """
    part = load_part(os.path.join(library, 'chamfered_block.stl'), scale=0.001)
    poses = stable_poses(part)
    depths = capture_regions(gauss_map(part, poses)).well_depths()
    shallow = set(np.flatnonzero(depths < 0.001).tolist())
    assert shallow, 'the chamfered block has shallow poses'
    matrix = transition_matrix(part, poses, 0.6, limits=_node_limits(library, 'chamfered_block'))
    lengths = plan_lengths(matrix, avoid=shallow)
    crossed = 0
    for start in range(len(poses)):
        response = _plan(graph, part_id='chamfered_block', start_pose_id=start, goal_pose_id=0)
        assert response.status.code == Status.SUCCESS, response.status.message
        steps = response.plan.steps
        path = [s.pose_before for s in steps] + [steps[-1].pose_after] if steps else [start]
        unconstrained = shortest_plan(matrix, start, 0)
        crossed += bool(set(unconstrained.poses[1:-1]) & shallow)
        if lengths[start, 0] >= 0:
            assert not set(path[1:-1]) & shallow, (start, path)
            assert len(steps) == lengths[start, 0]
    assert crossed, 'some fewest-grasp plan would cross a shallow pose'


def test_pinion_filtered_by_min_margin_tumbles_and_plans(graph):
    """
    Test that the pinion filtered by min_margin tumbles and plans.

    The test library's pinion drops marginal facets (min_margin 0.05 mm): its stable poses and a
    plan from a tumbling orientation are answered (a TumblingError before, issue 20); the tumble
    ends on a pose a part can rest on (probability > 0).
    """
    message = graph.call(GetStablePoses, 'get_stable_poses', part_id='pinion')
    assert message.status.code == Status.SUCCESS, message.status.message
    probability = np.array([p.probability for p in message.stable_poses])
    assert probability.sum() == pytest.approx(1.0, abs=1e-6)
    goal = int(np.argmax(probability))
    x, y, z, w = Rotation.from_rotvec([0.9, 0.4, 0.0]).as_quat()
    # The first plan of the 112-pose pinion waits for its pad choice (three matrices, tens of
    # seconds on a loaded machine): within the fixture's request timeout.
    response = _plan(graph, timeout=300.0, part_id='pinion', start_kind=1, goal_pose_id=goal,
                     max_steps=0, start_orientation=Quaternion(x=x, y=y, z=z, w=w))
    assert response.status.code in (Status.SUCCESS, Status.UNREACHABLE_GOAL), \
        response.status.message
    if response.status.code == Status.SUCCESS:
        assert response.start_predicted
        assert probability[response.classified_start_pose_id] > 0.0


def test_transient_depth_parameter(graph, library):
    """
    Test the node's transient_depth parameter.

    The chamfered block's shallow poses get probability 0 and are refused as goals at the
    default; at 0 the probabilities are the plain basins; a value out of range is refused. (Last
    in this module: it leaves the default set again.)
    """
    from pivot_planner.core import load_library_part, read_definition
    part = load_library_part(read_definition(os.path.join(library, 'chamfered_block.yaml'),
                                             library))
    expected = gauss_map(part.model, part.poses, transient_depth=DEFAULT_TRANSIENT_DEPTH)
    assert expected.transient, 'the chamfered block has transient poses'
    message = graph.call(GetStablePoses, 'get_stable_poses', part_id='chamfered_block')
    probability = [p.probability for p in message.stable_poses]
    np.testing.assert_allclose(probability, expected.probabilities(), atol=1e-12)
    assert all(probability[k] == 0.0 for k in expected.transient)
    response = _plan(graph, part_id='chamfered_block', start_pose_id=0,
                     goal_pose_id=expected.transient[0])
    assert response.status.code == Status.UNREACHABLE_GOAL
    assert 'transient' in response.status.message
    assert not graph.planner.set_parameters([Parameter('transient_depth', value=-0.5)])[0] \
        .successful
    try:
        assert graph.planner.set_parameters([Parameter('transient_depth', value=0.0)])[0] \
            .successful
        message = graph.call(GetStablePoses, 'get_stable_poses', part_id='chamfered_block')
        np.testing.assert_allclose([p.probability for p in message.stable_poses],
                                   gauss_map(part.model, part.poses).probabilities(),
                                   atol=1e-12)
    finally:
        graph.planner.set_parameters([Parameter('transient_depth',
                                                value=DEFAULT_TRANSIENT_DEPTH)])


# Each gripper-limit parameter of the node, with a part and a value at which it changes the
# part's matrix from the cell gripper's: the node must plan with exactly that limit.
LIMIT_PARAMETERS = [('max_jaw_opening', 'max_opening', 0.03, 'notched_block'),
                    ('fingertip_radius', 'fingertip_radius', 0.008, 'notched_block'),
                    ('min_axis_height', 'min_axis_height', 0.02, 'notched_block'),
                    ('min_hang_distance', 'min_hang_distance', 0.016, 'notched_block'),
                    ('min_start_lever', 'min_start_lever', 0.01, 'motor_cover')]


@pytest.mark.parametrize('parameter, field, value, part_id', LIMIT_PARAMETERS)
def test_each_limit_parameter_is_the_limit_the_node_plans_with(library, parameter, field,
                                                               value, part_id):
    from dataclasses import replace
    if part_id not in ('notched_block', 'chamfered_block'):   # the sample parts' library
        library = PARTS_DIR
    part = load_part(os.path.join(library, f'{part_id}.stl'), scale=0.001)
    poses = stable_poses(part)
    default = _node_limits(library, part_id)
    # Independent of the node: the limit takes grasps away on this part at this value. The
    # node's matrix has no arcs into transient poses (GetTransitionMatrix.srv).
    mu = 0.5 if part_id == 'notched_block' else 0.6
    transient = gauss_map(part, poses, transient_depth=DEFAULT_TRANSIENT_DEPTH).transient
    expected = transition_matrix(part, poses, mu, limits=replace(default, **{field: value}),
                                 skip_goals=transient).required_mu()
    unlimited = transition_matrix(part, poses, mu, limits=default,
                                  skip_goals=transient).required_mu()
    assert np.isfinite(expected).sum() < np.isfinite(unlimited).sum()
    graph = Graph([Parameter('parts_dir', value=library), Parameter('warm_up', value=False),
                   Parameter(parameter, value=value)], namespace=f'/limit_{parameter}')
    try:
        response = graph.call(GetTransitionMatrix, 'get_transition_matrix',
                              part_id=part_id, mu=0.0)
        assert response.status.code == Status.SUCCESS, response.status.message
        for entry in response.matrix.entries:
            required = expected[entry.from_pose_id, entry.to_pose_id]
            assert entry.accessible == bool(np.isfinite(required)), (entry, required)
            if np.isfinite(required):
                assert entry.required_mu == pytest.approx(required, abs=1e-12)
    finally:
        graph.close()
