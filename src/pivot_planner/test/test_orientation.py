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

"""Orientation helpers against scipy's rotations and the pivot geometry."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_planner.core import InvalidArgumentError, stable_poses
from pivot_planner.core.orientation import (DOWN, classify_orientation, matrix_to_quaternion,
                                            pivot_rotation, quaternion_to_matrix,
                                            rest_rotation, yaw_about_vertical)

from part_builders import NOTCHED_OUTLINE, extrusion, mesh_part


@pytest.mark.parametrize('normal', [[0, 0, -1], [0, 0, 1], [1, 0, 0], [0.3, -0.5, 0.8]])
@pytest.mark.parametrize('yaw', [0.0, 1.0, -2.5])
def test_rest_rotation_puts_the_normal_down_with_the_yaw(normal, yaw):
    normal = np.array(normal, float) / np.linalg.norm(normal)
    rotation = rest_rotation(normal, yaw)
    np.testing.assert_allclose(rotation @ normal, DOWN, atol=1e-12)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert yaw_about_vertical(rotation, normal) == pytest.approx(yaw)


def test_quaternions_round_trip_like_scipy():
    for quat in Rotation.random(50, random_state=3).as_quat():
        matrix = quaternion_to_matrix(quat)
        np.testing.assert_allclose(matrix, Rotation.from_quat(quat).as_matrix(), atol=1e-12)
        back = matrix_to_quaternion(matrix)
        np.testing.assert_allclose(np.abs(back @ quat), 1.0, atol=1e-12)


@pytest.mark.parametrize('bad', [[0, 0, 0, 0], [np.nan, 0, 0, 1], [1, 2, 3]])
def test_bad_quaternions(bad):
    with pytest.raises(InvalidArgumentError, match='quaternion'):
        quaternion_to_matrix(bad)


def test_classification_and_pivot_rotation():
    part = mesh_part(extrusion(NOTCHED_OUTLINE, 30.0))
    poses = stable_poses(part)
    for pose in poses:
        tilt = Rotation.from_rotvec([0.02, -0.01, 0.0]).as_matrix()
        pose_id, error = classify_orientation(tilt @ rest_rotation(pose.normal, 0.7), poses)
        assert pose_id == pose.id and error == pytest.approx(np.hypot(0.02, 0.01), rel=1e-6)
    s, f = poses[0].normal, poses[2].normal
    axis = np.cross(s, f) / np.linalg.norm(np.cross(s, f))
    before = rest_rotation(s, 0.4)
    after = pivot_rotation(before, axis, f)
    np.testing.assert_allclose(after @ f, DOWN, atol=1e-12)
    # The pivot turns about the world axis R a, which stays put.
    np.testing.assert_allclose(after @ axis, before @ axis, atol=1e-12)
