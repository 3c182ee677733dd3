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
Test the executor's decisions on a part at rest after its last set-down.

Up to the part's symmetry (target_pose), on hand-made rotations of real meshes.
"""

import math

import numpy as np
import pytest
import trimesh

from pivot_bringup.demo import fed_pose_errors_of
from pivot_executor.pivot_motion import plan_pivot_motion
from pivot_executor.target_pose import final_set_down, set_down_yaw
from pivot_planner.core import part_from_arrays, stable_poses
from pivot_planner.core.orientation import rest_rotation, rotation_about, yaw_about_vertical
from pivot_planner.core.symmetry import part_symmetry

TILT, YAW = 0.087, 0.07


def _part(extents):
    mesh = trimesh.creation.box(extents)
    part = part_from_arrays(mesh.vertices * 0.001, mesh.faces)
    return part, stable_poses(part), part_symmetry(part)


@pytest.fixture(scope='module')
def prism():
    return _part([30.0, 30.0, 12.0])


@pytest.fixture(scope='module')
def cube():
    return _part([20.0, 20.0, 20.0])


def _flat(poses):
    return [p.id for p in poses if abs(p.normal[2]) > 0.99]


def test_square_prism_a_quarter_turn_off_is_at_the_target_yaw(prism):
    part, poses, group = prism
    target = _flat(poses)[0]
    for turn in (math.pi / 2, math.pi, -math.pi / 2, math.pi / 2 + 0.05):
        rotation = rest_rotation(poses[target].normal, 0.4 + turn)
        outcome = final_set_down(group, poses, rotation, target, target, 0.4, TILT, YAW)
        assert outcome.failure is None, (turn, outcome)
        assert abs(outcome.check.yaw_error - (turn - math.pi / 2 * round(turn / (math.pi / 2)))
                   ) < 1e-9


def test_square_prism_forty_five_degrees_off_is_corrected_by_the_smallest_turn(prism):
    part, poses, group = prism
    target = _flat(poses)[0]
    rotation = rest_rotation(poses[target].normal, 0.4 + math.radians(45.0))
    outcome = final_set_down(group, poses, rotation, target, target, 0.4, TILT, YAW)
    assert outcome.failure is not None and outcome.correctable
    assert abs(abs(outcome.check.yaw_error) - math.radians(45.0)) < 1e-9
    # 100 deg off is 10 deg off modulo the quarter turn: the correction turns by 10 deg.
    rotation = rest_rotation(poses[target].normal, 0.4 + math.radians(100.0))
    outcome = final_set_down(group, poses, rotation, target, target, 0.4, TILT, YAW)
    assert outcome.correctable
    assert abs(outcome.check.yaw_error - math.radians(10.0)) < 1e-9
    natural = yaw_about_vertical(rotation, poses[target].normal)
    goal = set_down_yaw(group, poses, target, 0.4, target, natural)
    assert abs(math.remainder(goal - natural, 2 * math.pi) + math.radians(10.0)) < 1e-9


def test_square_prism_on_the_flipped_face_is_the_target_and_on_a_side_it_is_not(prism):
    part, poses, group = prism
    up, down = _flat(poses)
    # The flipped face at the target's equivalent yaw: a half turn about the part's x axis.
    flipped = rest_rotation(poses[up].normal, 0.4) @ rotation_about([1.0, 0.0, 0.0], math.pi)
    outcome = final_set_down(group, poses, flipped, down, up, 0.4, TILT, YAW)
    assert outcome.failure is None and outcome.check.pose_id == down
    side = next(p for p in poses if abs(p.normal[2]) < 0.01)
    outcome = final_set_down(group, poses, rest_rotation(side.normal, 0.4), side.id, up, 0.4,
                             TILT, YAW)
    assert outcome.failure is not None and not outcome.correctable
    # Tilted beyond the tolerance off the flat face: not in the pose.
    tilted = rotation_about([1.0, 0.0, 0.0], 0.2) @ rest_rotation(poses[up].normal, 0.4)
    assert not final_set_down(group, poses, tilted, up, up, 0.4, TILT, YAW).check.in_pose


def test_a_cube_on_any_face_at_any_quarter_turn_is_fed(cube):
    part, poses, group = cube
    assert group.order == 24
    target = poses[0].id
    for pose in poses:
        for quarter in range(4):
            rotation = rest_rotation(pose.normal, 0.3 + quarter * math.pi / 2 + 0.02)
            outcome = final_set_down(group, poses, rotation, pose.id, target, 0.3, TILT, YAW)
            assert outcome.failure is None, (pose.id, quarter, outcome)
            assert outcome.check.pose_id == pose.id


def test_without_symmetry_only_the_target_itself_is_fed():
    mesh = trimesh.creation.box([30.0, 20.0, 12.0])
    part = part_from_arrays(mesh.vertices * 0.001, mesh.faces)
    poses = stable_poses(part)
    group = part_symmetry(part)
    assert group.name == 'D2'
    target = _flat(poses)[0]
    # D2: a half turn is the target, a quarter turn is not.
    half = rest_rotation(poses[target].normal, math.pi)
    assert final_set_down(group, poses, half, target, target, 0.0, TILT, YAW).failure is None
    quarter = rest_rotation(poses[target].normal, math.pi / 2)
    assert final_set_down(group, poses, quarter, target, target, 0.0, TILT, YAW).correctable


def test_final_set_down_turns_to_the_nearest_equivalent_yaw(prism):
    # The motion to the flipped face: the wrist turns by less than 45 deg whatever the target.
    part, poses, group = prism
    up, down = _flat(poses)
    from types import SimpleNamespace
    grasp = SimpleNamespace(contact_positive=np.array([0.015, 0.0, 0.0]),
                            contact_negative=np.array([-0.015, 0.0, 0.0]),
                            axis=np.array([1.0, 0.0, 0.0]), hang_distance=0.0,
                            configuration=poses[down].normal)
    rotation = rest_rotation(poses[up].normal, 0.0)
    for target_yaw in np.linspace(-3.0, 3.0, 13):
        motion = plan_pivot_motion(
            [0.5, 0.0, 0.006], rotation, grasp, part, poses[down],
            lambda natural: set_down_yaw(group, poses, up, target_yaw, down, natural),
            (0.4, -0.2))
        assert abs(motion.wrist_turn) <= math.pi / 4 + 1e-9
        outcome = final_set_down(group, poses, motion.expected_rotation, down, up, target_yaw,
                                 TILT, 1e-6)
        assert outcome.failure is None, (target_yaw, outcome)


def test_demo_ground_truth_errors_are_modulo_the_symmetry(prism):
    part, poses, group = prism
    up, down = _flat(poses)
    flipped = rest_rotation(poses[up].normal, 0.4) @ rotation_about([1.0, 0.0, 0.0], math.pi)
    off = rotation_about([0.0, 0.0, 1.0], math.radians(93.0)) @ flipped
    tilt, yaw = fed_pose_errors_of(group, poses, off, up, 0.4)
    assert tilt < 1e-6 and abs(yaw - 3.0) < 1e-6
