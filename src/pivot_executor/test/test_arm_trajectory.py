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
Test arm_trajectory: tool goals to joint trajectories, jaw-yaw choices, the goal check.

arm_trajectory: tool goals to sampled joint trajectories (checked against the analytic
trapezoid and forward kinematics), the jaw-yaw choices, and the goal-reached check.
"""

import math

import numpy as np
import pytest

from pivot_executor.arm_trajectory import (ARM_BASE, SAMPLING_TOLERANCE, GoalTolerance,
                                           check_arrival, joint_vector, plan_tool_motion,
                                           sample_motion, tool_goal_joints)
from pivot_executor.kinematics import (ScaraGeometry, UnreachableError, forward_kinematics,
                                       plan_joint_motion)

GEOMETRY = ScaraGeometry()
HOME = np.array([0.0, 0.0, 0.0, 0.0])


def _linear(trajectory, t):
    return np.array([np.interp(t, trajectory.times, trajectory.positions[:, j])
                     for j in range(4)])


@pytest.mark.parametrize('start, goal, scale', [
    ((0.0, 0.0, 0.0, 0.0), (1.2, -0.8, 0.15, 3.0), 1.0),     # long: a cruise
    ((0.3, 0.5, 0.05, -1.0), (0.31, 0.49, 0.052, -1.0), 1.0),  # short: triangular
    ((-1.0, 2.0, 0.1, 5.0), (1.5, -2.0, 0.0, -5.0), 0.3),      # slow, every joint far
    ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.12, 0.0), 1.0),        # one joint only
])
def test_linear_interpolation_stays_on_the_analytic_profile(start, goal, scale):
    motion = plan_joint_motion(GEOMETRY, start, goal, scale)
    trajectory = sample_motion(motion)
    assert trajectory.times[0] == 0.0 and np.all(np.diff(trajectory.times) > 0)
    assert trajectory.duration == pytest.approx(motion.duration)
    np.testing.assert_allclose(trajectory.positions[0], start, atol=1e-12)
    np.testing.assert_array_equal(trajectory.positions[-1], goal)
    worst = np.zeros(4)
    for t in np.linspace(0.0, motion.duration, 20001):
        worst = np.maximum(worst, np.abs(_linear(trajectory, t) - motion.sample(t)))
    assert (worst <= np.asarray(SAMPLING_TOLERANCE) * 1.0001).all(), worst
    # Not needlessly dense either: some joint uses most of its tolerance.
    assert (worst / np.asarray(SAMPLING_TOLERANCE)).max() > 0.2, worst


def test_velocities_and_accelerations_are_the_profiles():
    motion = plan_joint_motion(GEOMETRY, HOME, (1.0, -1.5, 0.1, 2.0))
    trajectory = sample_motion(motion)
    h = 1e-6
    for t, velocity, acceleration in zip(trajectory.times[1:-1], trajectory.velocities[1:-1],
                                         trajectory.accelerations[1:-1]):
        numeric = (motion.sample(t + h) - motion.sample(t - h)) / (2 * h)
        np.testing.assert_allclose(velocity, numeric, atol=1e-4)
        # The acceleration of the phase beginning at t (from the right).
        right = (motion.sample(t + 2 * h) - 2 * motion.sample(t + h) + motion.sample(t)) / h ** 2
        np.testing.assert_allclose(acceleration, right, rtol=1e-3, atol=1e-2)
    np.testing.assert_array_equal(trajectory.velocities[[0, -1]], 0.0)
    assert (np.abs(trajectory.velocities) <= np.asarray(GEOMETRY.max_velocity) + 1e-9).all()
    assert (np.abs(trajectory.accelerations) <=
            np.asarray(GEOMETRY.max_acceleration) * (1 + 1e-6)).all()


def test_no_motion_is_one_point():
    trajectory = sample_motion(plan_joint_motion(GEOMETRY, (0.1, 0.2, 0.0, 0.3),
                                                 (0.1, 0.2, 0.0, 0.3)))
    assert trajectory.times.tolist() == [0.0]
    np.testing.assert_array_equal(trajectory.goal, (0.1, 0.2, 0.0, 0.3))


@pytest.mark.parametrize('point, jaw_yaw', [
    ((0.75, -0.35, 0.1), 0.3), ((0.5, -0.1, 0.02), -2.0), ((0.45, -0.1, 0.19), 3.0)])
def test_the_last_point_puts_the_jaws_at_the_goal(point, jaw_yaw):
    current = np.array([0.2, 1.0, 0.05, -0.4])
    trajectory = plan_tool_motion(GEOMETRY, point, jaw_yaw, current)
    x, y, z, palm_yaw = forward_kinematics(GEOMETRY, trajectory.goal)
    np.testing.assert_allclose([x + ARM_BASE[0], y + ARM_BASE[1], z], point, atol=1e-9)
    # Exactly this jaw yaw modulo 2 pi (a held part turns with the wrist).
    assert math.remainder(palm_yaw + math.pi / 2 - jaw_yaw, 2 * math.pi) == \
        pytest.approx(0.0, abs=1e-9)
    assert trajectory.goal[1] > 0                               # elbow left
    np.testing.assert_allclose(trajectory.positions[0], current)


def test_exact_yaw_takes_the_wrist_turn_of_least_travel():
    # The palm is at yaw 0; jaw yaw pi/2 + 3.0 is palm 3.0: turning by +3.0, not -3.28.
    current = tool_goal_joints(GEOMETRY, (0.7, -0.4, 0.1), math.pi / 2, HOME)
    assert sum(current[[0, 1, 3]]) == pytest.approx(0.0, abs=1e-9)
    joints = tool_goal_joints(GEOMETRY, (0.7, -0.4, 0.1), math.pi / 2 + 3.0, current)
    assert joints[3] - current[3] == pytest.approx(3.0, abs=1e-9)
    joints = tool_goal_joints(GEOMETRY, (0.7, -0.4, 0.1), math.pi / 2 - 3.0 + 2 * math.pi,
                              current)
    assert joints[3] - current[3] == pytest.approx(-3.0, abs=1e-9)


def test_parallel_jaws_take_psi_or_psi_plus_pi_whichever_is_nearer():
    current = tool_goal_joints(GEOMETRY, (0.7, -0.4, 0.1), math.pi / 2, HOME)
    # Jaw yaw pi/2 + 2.5: exact turns the wrist 2.5; the parallel jaws turn -(pi - 2.5).
    exact = tool_goal_joints(GEOMETRY, (0.7, -0.4, 0.1), math.pi / 2 + 2.5, current)
    parallel = tool_goal_joints(GEOMETRY, (0.7, -0.4, 0.1), math.pi / 2 + 2.5, current,
                                parallel_jaw=True)
    assert exact[3] - current[3] == pytest.approx(2.5, abs=1e-9)
    assert parallel[3] - current[3] == pytest.approx(2.5 - math.pi, abs=1e-9)
    np.testing.assert_allclose(parallel[:3], exact[:3])


@pytest.mark.parametrize('point, jaw_yaw, words', [
    ((2.0, 0.0, 0.1), 0.0, 'reach'),
    ((0.7, -0.4, 0.5), 0.0, 'stroke'),
    ((0.7, math.nan, 0.1), 0.0, 'finite'),
    ((0.7, -0.4, 0.1), math.inf, 'finite'),
])
def test_unreachable_goals_are_refused_naming_why(point, jaw_yaw, words):
    with pytest.raises(UnreachableError, match=words):
        plan_tool_motion(GEOMETRY, point, jaw_yaw, HOME)


def test_a_bad_speed_scale_or_current_state_is_refused():
    with pytest.raises(ValueError, match='speed_scale'):
        plan_tool_motion(GEOMETRY, (0.7, -0.4, 0.1), 0.0, HOME, speed_scale=1.5)
    with pytest.raises(ValueError, match='current joints'):
        plan_tool_motion(GEOMETRY, (0.7, -0.4, 0.1), 0.0, [0.0, math.nan, 0.0, 0.0])


def test_arrival_reached_only_within_tolerance_and_still():
    goal = np.array([0.5, 1.0, 0.1, -0.2])
    tolerance = GoalTolerance()
    near = goal + np.array(tolerance.position) * 0.9
    assert check_arrival(goal, near, np.zeros(4), 1.0, 1.0).reached
    assert check_arrival(goal, near, None, 1.2, 1.0).reached
    assert not check_arrival(goal, near, np.zeros(4), 0.99, 1.0).done   # before its end
    moving = check_arrival(goal, near, [0.0, 0.5, 0.0, 0.0], 1.1, 1.0)
    assert not moving.done
    off = goal + np.array([0.0, 0.0, 0.004, 0.0])
    assert not check_arrival(goal, off, np.zeros(4), 1.0 + tolerance.goal_time, 1.0).done
    failed = check_arrival(goal, off, np.zeros(4), 1.0 + tolerance.goal_time + 0.01, 1.0)
    assert failed.done and not failed.reached
    assert failed.message == 'joints stopped [0.0, 0.0, 0.004, 0.0] from the target'


def test_joint_vector_reads_the_arm_joints_in_any_order():
    names = ['jf_l', 'j4', 'j2', 'j3', 'j1']
    np.testing.assert_array_equal(joint_vector(names, [9.0, 4.0, 2.0, 3.0, 1.0]),
                                  [1.0, 2.0, 3.0, 4.0])
    assert joint_vector(['j1', 'j2', 'j3'], [0.0, 0.0, 0.0]) is None
    assert joint_vector(list('1234'), [0.0] * 4) is None
    assert joint_vector(['j1', 'j2', 'j3', 'j4'], [0.0, math.nan, 0.0, 0.0]) is None
