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
Test the camera model.

Field of view, exact poses without noise, noise and fault statistics, classification,
seeding.
"""

import numpy as np
import pytest

from pose_sensor_sim.camera import (NOT_AT_REST, CameraModel, PartShape, TruePart,
                                    axis_angle_matrix, observe)

# A cuboid's six stable poses: normals along the part axes.
NORMALS = {'block': PartShape(np.array([[0, 0, -1], [0, 0, 1], [0, -1, 0], [0, 1, 0],
                                        [-1, 0, 0], [1, 0, 0]], float))}


def _parts(n, rng):
    return [TruePart(k + 1, 'block',
                     np.array([rng.uniform(0.0, 0.8), rng.uniform(-0.3, 0.3), 0.01]),
                     np.eye(3)) for k in range(n)]


def test_without_noise_detections_equal_truth_inside_the_field_of_view():
    camera = CameraModel()
    parts = _parts(50, np.random.default_rng(0))
    seen = observe(camera, parts, NORMALS, np.random.default_rng(1))
    inside = [p for p in parts if camera.in_view(p.position)]
    assert 0 < len(inside) < len(parts)
    assert [o.instance_id for o in seen] == sorted(p.instance_id for p in inside)
    for observation in seen:
        truth = next(p for p in parts if p.instance_id == observation.instance_id)
        np.testing.assert_array_equal(observation.position, truth.position)
        np.testing.assert_allclose(observation.rotation, truth.rotation, atol=1e-15)
        # Identity rotation: gravity along -z of the part, i.e. resting on pose 0.
        assert observation.stable_pose_id == 0 and observation.confidence == 1.0


def test_noise_and_fault_statistics_match_the_parameters():
    camera = CameraModel(position_sigma=0.002, yaw_sigma=0.01, tilt_sigma=0.02,
                         miss_probability=0.2, false_class_probability=0.1)
    part = TruePart(1, 'block', np.array([0.4, 0.0, 0.01]), np.eye(3))
    rng = np.random.default_rng(5)
    frames = [observe(camera, [part], NORMALS, rng) for _ in range(5000)]
    seen = [f[0] for f in frames if f]
    assert len(seen) / len(frames) == pytest.approx(0.8, abs=0.02)
    dx = np.array([o.position[0] - 0.4 for o in seen])
    assert dx.std() == pytest.approx(0.002, rel=0.05) and abs(dx.mean()) < 2e-4
    tilt = np.array([np.arccos(np.clip(o.rotation[2, 2], -1, 1)) for o in seen])
    assert np.sqrt((tilt ** 2).mean()) == pytest.approx(0.02, rel=0.05)
    yaw = np.array([np.arctan2(o.rotation[1, 0], o.rotation[0, 0]) for o in seen])
    assert yaw.std() == pytest.approx(0.01, rel=0.1)
    wrong = np.mean([o.stable_pose_id != 0 for o in seen])
    assert wrong == pytest.approx(0.1, abs=0.015)
    assert NOT_AT_REST not in {o.stable_pose_id for o in seen}


def test_moving_and_leaning_parts_are_not_at_rest():
    camera = CameraModel()
    moving = TruePart(1, 'block', np.array([0.4, 0.0, 0.01]), np.eye(3),
                      linear_velocity=np.array([0.05, 0.0, 0.0]))
    leaning = TruePart(2, 'block', np.array([0.4, 0.1, 0.01]),
                       axis_angle_matrix([1.0, 0.0, 0.0], 0.3))
    seen = observe(camera, [moving, leaning], NORMALS, np.random.default_rng(0))
    assert [o.stable_pose_id for o in seen] == [NOT_AT_REST, NOT_AT_REST]
    assert all(o.confidence <= 0.5 for o in seen)


def test_same_seed_same_frames():
    camera = CameraModel(position_sigma=0.001, miss_probability=0.3)
    parts = _parts(20, np.random.default_rng(2))
    first = observe(camera, parts, NORMALS, np.random.default_rng(9))
    second = observe(camera, parts, NORMALS, np.random.default_rng(9))
    assert [(o.instance_id, o.position.tolist()) for o in first] == \
        [(o.instance_id, o.position.tolist()) for o in second]


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match='field of view'):
        CameraModel(x_min=1.0, x_max=0.0)
    with pytest.raises(ValueError, match='miss_probability'):
        CameraModel(miss_probability=1.5)
