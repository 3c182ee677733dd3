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
Kinematics of a 4-DoF SCARA arm: inverse kinematics and trapezoidal joint motions.

Closed-form inverse kinematics with elbow choice, and time-optimal synchronised trapezoidal
joint motions within velocity and acceleration limits.

Joints: j1 shoulder [rad] and j2 elbow [rad] about the vertical, j3 vertical stroke [m]
(positive down, as on real SCARAs), j4 wrist [rad]. Tool yaw = j1 + j2 + j4.
"""

from dataclasses import dataclass
import math
from typing import Tuple

import numpy as np

__all__ = ['ScaraGeometry', 'UnreachableError', 'JointTrajectory', 'forward_kinematics',
           'inverse_kinematics', 'jaw_yaw_choice', 'plan_joint_motion']


class UnreachableError(ValueError):
    """A tool pose lies outside the arm's workspace or joint limits."""


@dataclass(frozen=True)
class ScaraGeometry:
    """
    Link lengths and limits of a mid-size SCARA (0.6 m reach, 0.2 m stroke).

    Limits are ordered (j1, j2, j3, j4); units rad, rad, m, rad (and per second).
    """

    link1: float = 0.325                       # shoulder to elbow [m]
    link2: float = 0.275                       # elbow to wrist axis [m]
    tool_height: float = 0.2                   # jaw-centre height above the table at j3 = 0 [m]
    lower: Tuple[float, ...] = (-2.3, -2.6, 0.0, -2 * math.pi)
    upper: Tuple[float, ...] = (2.3, 2.6, 0.2, 2 * math.pi)
    max_velocity: Tuple[float, ...] = (7.3, 12.5, 1.1, 35.0)       # [rad/s, m/s]
    max_acceleration: Tuple[float, ...] = (25.0, 40.0, 8.0, 120.0)  # [rad/s^2, m/s^2]


def forward_kinematics(geometry: ScaraGeometry, joints) -> np.ndarray:
    """Tool pose (x, y, z, yaw) of joint values (j1, j2, j3, j4)."""
    j1, j2, j3, j4 = (float(v) for v in joints)
    x = geometry.link1 * math.cos(j1) + geometry.link2 * math.cos(j1 + j2)
    y = geometry.link1 * math.sin(j1) + geometry.link2 * math.sin(j1 + j2)
    return np.array([x, y, geometry.tool_height - j3, j1 + j2 + j4])


def _wrap_into(angle, low, high):
    """Return angle + 2 k pi inside [low, high], the one nearest 0, or None."""
    candidates = [angle + 2.0 * math.pi * k for k in range(-3, 4)]
    inside = [a for a in candidates if low <= a <= high]
    return min(inside, key=abs) if inside else None


def inverse_kinematics(geometry: ScaraGeometry, x: float, y: float, z: float, yaw: float,
                       elbow_left: bool = True) -> np.ndarray:
    """
    Return the joint values reaching tool position (x, y, z) with tool yaw ``yaw``.

    Raises UnreachableError naming the pose when it is outside reach or joint limits.
    """
    l1, l2 = geometry.link1, geometry.link2
    cosine = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 <= cosine <= 1.0:
        raise UnreachableError(f'tool position ({x:.4f}, {y:.4f}) is at radius '
                               f'{math.hypot(x, y):.4f} m, outside the reach '
                               f'{abs(l1 - l2):.3f}..{l1 + l2:.3f} m')
    j2 = math.acos(cosine) * (1.0 if elbow_left else -1.0)
    j1 = math.atan2(y, x) - math.atan2(l2 * math.sin(j2), l1 + l2 * math.cos(j2))
    j3 = geometry.tool_height - z
    j1 = _wrap_into(j1, geometry.lower[0], geometry.upper[0])
    if j1 is None:
        raise UnreachableError(f'shoulder angle for ({x:.4f}, {y:.4f}) is outside its limits')
    if not geometry.lower[1] <= j2 <= geometry.upper[1]:
        raise UnreachableError(f'elbow angle {j2:.3f} rad is outside its limits')
    if not geometry.lower[2] - 1e-12 <= j3 <= geometry.upper[2] + 1e-12:
        raise UnreachableError(f'tool height z={z:.4f} m needs stroke {j3:.4f} m, outside '
                               f'{geometry.lower[2]}..{geometry.upper[2]} m')
    j4 = _wrap_into(yaw - j1 - j2, geometry.lower[3], geometry.upper[3])
    if j4 is None:
        raise UnreachableError(f'wrist angle for yaw {yaw:.3f} rad is outside its limits')
    return np.array([j1, j2, min(max(j3, geometry.lower[2]), geometry.upper[2]), j4])


def jaw_yaw_choice(geometry: ScaraGeometry, current_j4: float, j1: float, j2: float,
                   jaw_yaw: float) -> float:
    """
    Return the wrist angle for a parallel-jaw yaw.

    psi and psi + pi give the same grasp; return the j4 within limits with the least travel
    from ``current_j4``.
    """
    options = []
    for flip in (0.0, math.pi):
        for k in range(-3, 4):
            j4 = jaw_yaw + flip - j1 - j2 + 2.0 * math.pi * k
            if geometry.lower[3] <= j4 <= geometry.upper[3]:
                options.append(j4)
    if not options:
        raise UnreachableError(f'no wrist angle reaches jaw yaw {jaw_yaw:.3f} rad')
    return min(options, key=lambda j4: abs(j4 - current_j4))


@dataclass(frozen=True)
class JointTrajectory:
    """
    Synchronised trapezoidal motion from ``start`` to ``goal`` taking ``duration`` seconds.

    start, goal : (4,) float
    """

    start: np.ndarray
    goal: np.ndarray
    duration: float
    accel_time: float      # time of the acceleration (and deceleration) phase [s]

    def sample(self, t: float) -> np.ndarray:
        """Joint values at time t (clamped to [0, duration])."""
        if self.duration <= 0.0:
            return self.goal.copy()
        t = min(max(t, 0.0), self.duration)
        ta, total = self.accel_time, self.duration
        # Normalised path parameter of a trapezoidal velocity profile.
        peak = 1.0 / (total - ta)
        if t < ta:
            s = 0.5 * peak / ta * t * t
        elif t <= total - ta:
            s = 0.5 * peak * ta + peak * (t - ta)
        else:
            remaining = total - t
            s = 1.0 - 0.5 * peak / ta * remaining * remaining
        return self.start + (self.goal - self.start) * s


def plan_joint_motion(geometry: ScaraGeometry, start, goal, speed_scale: float = 1.0):
    """
    Plan the time-optimal synchronised trapezoidal motion from ``start`` to ``goal``.

    Every joint starts and stops together and none exceeds speed_scale times its velocity and
    acceleration limit.
    """
    if not 0.0 < speed_scale <= 1.0:
        raise ValueError(f'speed_scale must be in (0, 1], got {speed_scale!r}')
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    distance = np.abs(goal - start)
    vmax = np.asarray(geometry.max_velocity) * speed_scale
    amax = np.asarray(geometry.max_acceleration) * speed_scale
    # Per joint: triangular if it cannot reach vmax, trapezoidal otherwise.
    triangular = distance < vmax ** 2 / amax
    times = np.where(triangular, 2.0 * np.sqrt(distance / amax), distance / vmax + vmax / amax)
    duration = float(times.max())
    if duration <= 0.0:
        return JointTrajectory(start, goal, 0.0, 0.0)
    # Shared profile: the acceleration time that keeps every joint within both limits.
    # A joint moving d in T with accel time ta has peak velocity d/(T-ta) and acceleration
    # d/(ta (T-ta)); choose the largest ta <= T/2 satisfying the velocity limit of all joints,
    # then stretch T if the acceleration limit is still exceeded.
    for _ in range(60):
        ta_velocity = duration - np.max(np.where(distance > 0, distance / vmax, 0.0))
        ta = min(max(ta_velocity, 0.0), 0.5 * duration)
        if ta <= 0.0:
            ta = 0.5 * duration
        accel = np.where(distance > 0, distance / (ta * (duration - ta)), 0.0)
        if (accel <= amax * (1 + 1e-9)).all():
            return JointTrajectory(start, goal, duration, float(ta))
        duration *= 1.02
    return JointTrajectory(start, goal, duration, float(0.5 * duration))
