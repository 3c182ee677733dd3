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

"""SCARA kinematics against forward kinematics and the limits (analytic truth)."""

import math

import numpy as np
import pytest

from pivot_executor.kinematics import (ScaraGeometry, UnreachableError, forward_kinematics,
                                       inverse_kinematics, jaw_yaw_choice, plan_joint_motion)

GEOMETRY = ScaraGeometry()


@pytest.mark.parametrize('elbow_left', [True, False])
def test_inverse_then_forward_is_identity(elbow_left):
    rng = np.random.default_rng(3)
    for _ in range(200):
        radius = rng.uniform(0.2, 0.59)
        angle = rng.uniform(-0.6, 0.6)
        target = np.array([radius * math.cos(angle), radius * math.sin(angle),
                           rng.uniform(0.01, 0.19), rng.uniform(-3.0, 3.0)])
        joints = inverse_kinematics(GEOMETRY, *target, elbow_left=elbow_left)
        reached = forward_kinematics(GEOMETRY, joints)
        np.testing.assert_allclose(reached[:3], target[:3], atol=1e-12)
        assert math.remainder(reached[3] - target[3], 2 * math.pi) == pytest.approx(0, abs=1e-12)
        assert (joints[1] > 0) == elbow_left


@pytest.mark.parametrize('target', [(0.7, 0.0, 0.3, 0.0), (0.0, 0.01, 0.3, 0.0),
                                    (0.4, 0.0, -0.05, 0.0)])
def test_unreachable_poses_are_named(target):
    with pytest.raises(UnreachableError):
        inverse_kinematics(GEOMETRY, *target)


def test_jaw_yaw_symmetry_picks_least_travel():
    j4 = jaw_yaw_choice(GEOMETRY, current_j4=3.0, j1=0.0, j2=0.0, jaw_yaw=0.1)
    assert j4 == pytest.approx(0.1 + math.pi)


def test_trapezoidal_motion_respects_limits_and_ends_on_target():
    start = np.array([0.0, 0.5, 0.0, 0.0])
    goal = np.array([1.5, -0.7, 0.15, 2.0])
    motion = plan_joint_motion(GEOMETRY, start, goal)
    times = np.linspace(0.0, motion.duration, 2001)
    samples = np.array([motion.sample(t) for t in times])
    np.testing.assert_allclose(samples[0], start)
    np.testing.assert_allclose(samples[-1], goal)
    dt = times[1] - times[0]
    velocity = np.diff(samples, axis=0) / dt
    acceleration = np.diff(velocity, axis=0) / dt
    assert (np.abs(velocity).max(axis=0) <= np.array(GEOMETRY.max_velocity) * 1.001).all()
    assert (np.abs(acceleration).max(axis=0) <= np.array(GEOMETRY.max_acceleration) * 1.01).all()
    # The slowest joint alone sets the time: no faster than its own time-optimal profile.
    alone = plan_joint_motion(GEOMETRY, [0, 0, 0, 0], [1.5, 0, 0, 0])
    assert motion.duration >= alone.duration - 1e-12
