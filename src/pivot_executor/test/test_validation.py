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
Test the input checks of pivot_executor.validation.

Each malformed field is named, every well-formed input passes unchanged (table-driven, no
ROS graph).
"""

import math

from geometry_msgs.msg import Point, Pose, Quaternion
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_executor.validation import (MAX_DETECTIONS, detection_problem, detections_problem,
                                       removed_problem, target_problem, unit_quaternion)
from pivot_msgs.msg import FeederEvent, PartDetection

POSES = {'notched_block': 6, 'chamfered_block': 7}
NAN, INF = math.nan, math.inf


def detection(**fields):
    values = dict(instance_id=5, part_type='notched_block', stable_pose_id=2,
                  position=(0.5, 0.0, 0.02), orientation=(0.0, 0.0, 0.0, 1.0), confidence=1.0)
    values.update(fields)
    x, y, z = values.pop('position')
    qx, qy, qz, qw = values.pop('orientation')
    return PartDetection(pose=Pose(position=Point(x=x, y=y, z=z),
                                   orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)), **values)


@pytest.mark.parametrize('fields, named', [
    ({'orientation': (0.0, 0.0, 0.0, 0.0)}, 'non-zero quaternion'),
    ({'orientation': (NAN, 0.0, 0.0, 1.0)}, 'pose.orientation.x must be finite'),
    ({'orientation': (0.0, 0.0, INF, 1.0)}, 'pose.orientation.z must be finite'),
    ({'position': (NAN, 0.0, 0.0)}, 'pose.position.x must be finite'),
    ({'position': (0.5, -INF, 0.0)}, 'pose.position.y must be finite'),
    ({'position': (0.5, 0.0, 1e30)}, 'pose.position.z must be in'),
    ({'part_type': 'no_such_part'}, "part_type: unknown part type 'no_such_part'"),
    ({'part_type': 'x' * 100000}, 'at most 256 characters'),
    ({'stable_pose_id': 99}, 'stable_pose_id 99 is not a pose of notched_block (0..5'),
    ({'stable_pose_id': 6}, 'stable_pose_id 6'),
    ({'instance_id': 0}, 'instance_id 0'),
    ({'confidence': NAN}, 'confidence must be finite'),
])
def test_a_bad_detection_is_refused_naming_the_field(fields, named):
    problem, quaternion = detection_problem(detection(**fields), POSES)
    assert problem is not None and named in problem, problem
    assert problem.startswith('part ')
    assert quaternion is None
    assert len(problem) < 400      # a 100 kB name is not echoed whole


@pytest.mark.parametrize('seed', range(5))
def test_a_good_detection_passes_with_its_quaternion_normalised(seed):
    rng = np.random.default_rng(seed)
    rotation = Rotation.random(random_state=seed)
    scale = 10.0 ** rng.uniform(-6, 6)
    raw = rotation.as_quat() * scale
    problem, quaternion = detection_problem(detection(orientation=tuple(raw),
                                                      stable_pose_id=PartDetection.NOT_AT_REST),
                                            POSES)
    assert problem is None
    assert np.linalg.norm(quaternion) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(Rotation.from_quat(quaternion).as_matrix(), rotation.as_matrix(),
                               atol=1e-9)


def test_huge_quaternion_components_do_not_overflow_to_a_wrong_rotation():
    # (1e300, 1e300, 0, 0): the norm overflows to inf; scaled first it is the rotation by pi
    # about (1, 1, 0) / sqrt 2, not the identity.
    quaternion = unit_quaternion('q', Quaternion(x=1e300, y=1e300, z=0.0, w=0.0))
    np.testing.assert_allclose(quaternion, [math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0])


def test_a_frame_of_too_many_or_repeated_detections_is_refused():
    many = [detection(instance_id=i + 1) for i in range(MAX_DETECTIONS + 1)]
    assert f'{MAX_DETECTIONS + 1} detections' in detections_problem(many)
    assert detections_problem(many[:MAX_DETECTIONS]) is None
    assert '[3]' in detections_problem([detection(instance_id=3), detection(instance_id=3)])


@pytest.mark.parametrize('part_type, pose_id, yaw, named', [
    ('notched_block', 99, 0.0, 'target_pose_id must be in 0..5'),
    ('notched_block', 6, 0.0, 'got 6'),
    ('notched_block', 0, NAN, 'target_yaw must be finite'),
    ('notched_block', 0, 1e300, 'target_yaw must be in'),
    ('gear', 0, 0.0, "part_type: unknown part type 'gear'"),
])
def test_a_bad_target_is_refused_naming_the_field(part_type, pose_id, yaw, named):
    problem = target_problem(part_type, pose_id, yaw, POSES)
    assert problem is not None and named in problem, problem
    assert target_problem('chamfered_block', 6, -1.0, POSES) is None


def test_a_bad_removed_parts_event_is_refused():
    assert 'instance_id 0' in removed_problem(FeederEvent(instance_id=0, part_type='x'))
    assert 'at most 256' in removed_problem(FeederEvent(instance_id=4, part_type='x' * 300))
    assert removed_problem(FeederEvent(instance_id=4, part_type='notched_block')) is None
