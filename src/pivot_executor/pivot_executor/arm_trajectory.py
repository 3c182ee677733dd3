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
Joint-space trajectories for a joint trajectory controller, and their completion check.

A real SCARA is driven through ros2_control's JointTrajectoryController: the executor sends
``trajectory_msgs/JointTrajectory`` on ``arm_controller/joint_trajectory`` and follows
``joint_states``. This module (ROS-free) turns a tool goal and the joints' current positions
into that trajectory: inverse kinematics (kinematics.inverse_kinematics), the time-optimal
synchronised trapezoid within the joint limits (kinematics.plan_joint_motion), sampled so
densely that linear interpolation between the points stays within SAMPLING_TOLERANCE of the
profile; and it decides, from joint positions and velocities, when the goal is reached or
the motion has failed (the controller's goal tolerances and goal-time allowance).

Frames: tool goals are in the world frame (z up) [m]; the SCARA's base sits at ARM_BASE in
it, its joint 1 axis vertical through that point. Jaw yaw = the jaws' closing direction about
the vertical [rad]; the palm's y axis closes, so palm yaw = jaw yaw - pi/2 = j1 + j2 + j4.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from .kinematics import (ScaraGeometry, UnreachableError, inverse_kinematics, jaw_yaw_choice,
                         plan_joint_motion)

__all__ = ['ARM_BASE', 'JOINT_NAMES', 'SAMPLING_TOLERANCE', 'ArmTrajectory', 'GoalTolerance',
           'Arrival', 'tool_goal_joints', 'turning_joints', 'sample_motion', 'plan_tool_motion',
           'check_arrival', 'joint_vector']

JOINT_NAMES = ('j1', 'j2', 'j3', 'j4')     # as in the URDF and joint_states
ARM_BASE = (0.4, -0.45)                    # the SCARA base (joint 1 axis) in the world [m]
# Largest deviation of the linear interpolation between trajectory points from the profile,
# per joint [rad, rad, m, rad]: 1 mrad, 0.1 mm.
SAMPLING_TOLERANCE = (1e-3, 1e-3, 1e-4, 1e-3)


@dataclass(frozen=True)
class GoalTolerance:
    """
    When a trajectory's goal counts as reached, as a controller's goal constraints.

    position [rad, rad, m, rad]: |joint - last point| at most this (the sim's former check);
    stopped_velocity [rad/s, rad/s, m/s, rad/s]: |velocity| at most this (the arm is still);
    goal_time [s]: past the last point's time_from_start by more than this, not reached is
    failed.
    """

    position: Tuple[float, ...] = (0.01, 0.01, 0.003, 0.02)
    stopped_velocity: Tuple[float, ...] = (0.2, 0.2, 0.05, 0.5)
    goal_time: float = 0.3


@dataclass(frozen=True)
class ArmTrajectory:
    """
    A sampled joint motion, as a JointTrajectory message carries it.

    times : (n,) float, time_from_start of each point, strictly increasing from 0 [s]
    positions, velocities, accelerations : (n, 4) float, joints j1..j4 [rad, m and per s, s^2]
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    @property
    def goal(self) -> np.ndarray:
        """Positions (4,) of the last point."""
        return self.positions[-1]

    @property
    def duration(self) -> float:
        """time_from_start of the last point [s]."""
        return float(self.times[-1])


def turning_joints(geometry: ScaraGeometry, local, wrist_turn: float, current,
                   elbow_left: bool = True) -> np.ndarray:
    """
    Return the joints that put the jaw centre at ``local`` with the palm turned by ``wrist_turn``.

    Joint values putting the jaw centre at ``local`` (x, y, z in the arm's base frame)
    with the palm turned by exactly ``wrist_turn`` [rad] from its yaw at ``current`` (a held
    part turns with the wrist: no jaw symmetry); of the wrist angles 2 pi apart, the one
    nearest the current wrist angle.
    """
    current = np.asarray(current, dtype=np.float64)
    palm_yaw = float(current[0] + current[1] + current[3]) + wrist_turn
    joints = inverse_kinematics(geometry, local[0], local[1], local[2], palm_yaw, elbow_left)
    inside = [j for j in (joints[3] + 2 * math.pi * k for k in (-1, 0, 1))
              if geometry.lower[3] <= j <= geometry.upper[3]]
    if not inside:
        raise UnreachableError(f'wrist cannot turn by {wrist_turn:.3f} rad here')
    joints[3] = min(inside, key=lambda j: abs(j - current[3]))
    return joints


def tool_goal_joints(geometry: ScaraGeometry, point, jaw_yaw: float, current,
                     elbow_left: bool = True, parallel_jaw: bool = False,
                     base: Sequence[float] = ARM_BASE) -> np.ndarray:
    """
    Return the joints that put the jaw centre at ``point`` with the jaws along ``jaw_yaw``.

    Joint values putting the jaw centre at world ``point`` (x, y, z) [m] with the jaws
    closing along ``jaw_yaw`` [rad], from joints ``current``.

    parallel_jaw: psi and psi + pi grasp alike (nothing held); the one of least wrist travel
    (kinematics.jaw_yaw_choice). Otherwise exactly ``jaw_yaw`` (modulo 2 pi), the wrist turn
    of least travel. Raises UnreachableError naming why the pose is out of reach.
    """
    values = [float(v) for v in point] + [float(jaw_yaw)]
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise UnreachableError(f'tool goal {values} is not a finite point and yaw')
    current = np.asarray(current, dtype=np.float64)
    local = (values[0] - base[0], values[1] - base[1], values[2])
    palm_yaw = jaw_yaw - math.pi / 2
    if parallel_jaw:
        joints = inverse_kinematics(geometry, *local, 0.0, elbow_left)
        joints[3] = jaw_yaw_choice(geometry, current[3], joints[0], joints[1], palm_yaw)
        return joints
    now = float(current[0] + current[1] + current[3])
    turn = math.atan2(math.sin(palm_yaw - now), math.cos(palm_yaw - now))
    return turning_joints(geometry, local, turn, current, elbow_left)


def _phase_times(begin: float, end: float, step: float) -> np.ndarray:
    """Return times from begin to end (both included) at most ``step`` apart."""
    if end <= begin:
        return np.array([begin])
    count = max(int(math.ceil((end - begin) / step - 1e-9)), 1)
    return np.linspace(begin, end, count + 1)


def sample_motion(motion, tolerance: Sequence[float] = SAMPLING_TOLERANCE) -> ArmTrajectory:
    """
    Return the trapezoidal ``motion`` (kinematics.JointTrajectory) as trajectory points.

    The path parameter is quadratic in the acceleration and deceleration phases and linear in
    between; a quadratic with acceleration a deviates at most a h^2 / 8 from its chord over h,
    so those phases are sampled at h = min_i sqrt(8 tolerance_i / |a_i|), the cruise needs its
    two ends only. Points fall on the phase boundaries. Velocities and accelerations are the
    profile's; where the acceleration jumps (a phase boundary) a point carries the one of the
    phase that begins there, the last point 0.
    """
    start, goal = np.asarray(motion.start, float), np.asarray(motion.goal, float)
    total, ta = float(motion.duration), float(motion.accel_time)
    if total <= 0.0:
        zero = np.zeros((1, len(goal)))
        return ArmTrajectory(np.zeros(1), goal[None, :].copy(), zero, zero.copy())
    delta = goal - start
    peak = 1.0 / (total - ta)                  # path speed in the cruise [1/s]
    path_accel = peak / ta                     # path acceleration in the ramps [1/s^2]
    joint_accel = np.abs(delta) * path_accel
    moving = joint_accel > 0.0
    step = float(np.min(np.sqrt(8.0 * np.asarray(tolerance)[moving] / joint_accel[moving])))
    times = np.concatenate([_phase_times(0.0, ta, step)[:-1],
                            _phase_times(ta, total - ta, math.inf)[:-1],
                            _phase_times(total - ta, total, step)])
    speed = np.where(times < ta, path_accel * times,
                     np.where(times <= total - ta, peak, path_accel * (total - times)))
    ramp = np.where(times < ta, path_accel,
                    np.where(times < total - ta, 0.0, -path_accel))
    ramp[-1] = 0.0
    positions = np.array([motion.sample(t) for t in times])
    positions[-1] = goal
    return ArmTrajectory(times, positions, np.outer(speed, delta), np.outer(ramp, delta))


def plan_tool_motion(geometry: ScaraGeometry, point, jaw_yaw: float, current,
                     speed_scale: float = 1.0, elbow_left: bool = True,
                     parallel_jaw: bool = False,
                     base: Sequence[float] = ARM_BASE) -> ArmTrajectory:
    """
    Plan the trajectory from joints ``current`` to the tool goal (tool_goal_joints).

    It stays within speed_scale times the joint limits. Raises UnreachableError for a goal
    out of reach, ValueError for a speed_scale outside (0, 1] or a ``current`` that is not 4
    finite values.
    """
    current = np.asarray(current, dtype=np.float64).reshape(-1)
    if current.shape != (4,) or not np.isfinite(current).all():
        raise ValueError(f'current joints must be 4 finite values, got {current.tolist()}')
    goal = tool_goal_joints(geometry, point, jaw_yaw, current, elbow_left, parallel_jaw, base)
    return sample_motion(plan_joint_motion(geometry, current, goal, speed_scale))


@dataclass(frozen=True)
class Arrival:
    """The state of a trajectory's goal: done (reached or failed) and why."""

    done: bool
    reached: bool
    message: str


def check_arrival(goal, positions, velocities, elapsed: float, duration: float,
                  tolerance: GoalTolerance = GoalTolerance()) -> Arrival:
    """
    Tell whether the joints have reached ``goal``, the last point of a trajectory.

    Joints at ``positions`` moving at ``velocities`` (j1..j4; None: unknown, taken as still),
    against ``goal``, the last point of a trajectory of ``duration`` [s] started ``elapsed``
    [s] ago: reached when past its end, within the position tolerance and still; failed once
    elapsed exceeds duration + goal_time without that. Not reached before the last point's
    time (as a joint trajectory controller judges its goal): a decelerating arm is within the
    tolerances a little before its end.
    """
    error = np.abs(np.asarray(positions, dtype=np.float64) - np.asarray(goal, dtype=np.float64))
    still = velocities is None or bool(
        (np.abs(np.asarray(velocities, dtype=np.float64)) <=
         np.asarray(tolerance.stopped_velocity)).all())
    if elapsed >= duration and bool((error <= np.asarray(tolerance.position)).all()) and still:
        return Arrival(True, True, 'reached')
    if elapsed > duration + tolerance.goal_time:
        return Arrival(True, False, f'joints stopped {error.round(4).tolist()} from the target')
    return Arrival(False, False, '')


def joint_vector(names: Sequence[str], values: Sequence[float]) -> Optional[np.ndarray]:
    """
    Return the arm's joints j1..j4 from a joint_states-like (names, values).

    None if one is missing or not finite.
    """
    by_name = dict(zip(names, values))
    if not all(name in by_name for name in JOINT_NAMES):
        return None
    vector = np.array([by_name[name] for name in JOINT_NAMES], dtype=np.float64)
    return vector if np.isfinite(vector).all() else None
