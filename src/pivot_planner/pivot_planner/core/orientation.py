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
Part orientations in the world.

Resting poses, yaw, classification, and the pivot rotation (paper Appendix: any rotation is
V(alpha) H(phi, k)).

Rotations are (3, 3) matrices R = world <- part; gravity in the world is (0, 0, -1), so the
gravity direction in the part frame is q = R^T (0, 0, -1) (docs/conventions.md).
"""

from typing import Sequence, Tuple

import numpy as np

from .errors import InvalidArgumentError
from .stable_poses import StablePose

__all__ = ['DOWN', 'rest_rotation', 'yaw_about_vertical', 'rotation_about', 'down_in_part',
           'classify_orientation', 'pivot_rotation', 'quaternion_to_matrix',
           'matrix_to_quaternion', 'MAX_YAW', 'check_yaw']

DOWN = np.array([0.0, 0.0, -1.0])
# The largest |yaw| [rad] a request may give: a yaw is an angle, and beyond a thousand
# radians (160 turns) a value is a unit mix-up or garbage, not a goal (at 1e300 a double
# does not even resolve a turn).
MAX_YAW = 1e3


def rotation_about(axis, angle) -> np.ndarray:
    """Rotation by ``angle`` [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    x, y, z = np.asarray(axis, dtype=np.float64)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rest_rotation(normal, yaw: float = 0.0) -> np.ndarray:
    """
    World <- part rotation resting the part on the facet with outward normal ``normal``.

    Yaw 0 is the least rotation taking the normal to straight down (a half turn about the
    part's x axis when the normal is straight up); ``yaw`` then turns about the vertical.
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    axis = np.cross(n, DOWN)
    sine = np.linalg.norm(axis)
    cosine = float(n @ DOWN)
    if sine < 1e-12:
        base = np.eye(3) if cosine > 0 else rotation_about([1.0, 0.0, 0.0], np.pi)
    else:
        base = rotation_about(axis / sine, np.arctan2(sine, cosine))
    return rotation_about([0.0, 0.0, 1.0], yaw) @ base


def yaw_about_vertical(rotation, normal) -> float:
    """Return the yaw of ``rotation`` relative to rest_rotation(normal, 0) [rad, (-pi, pi]]."""
    relative = np.asarray(rotation) @ rest_rotation(normal, 0.0).T
    return float(np.arctan2(relative[1, 0] - relative[0, 1], relative[0, 0] + relative[1, 1]))


def down_in_part(rotation) -> np.ndarray:
    """Return q = R^T (0, 0, -1), the gravity direction in the part frame."""
    return np.asarray(rotation, dtype=np.float64).T @ DOWN


def classify_orientation(rotation, poses: Sequence[StablePose]) -> Tuple[int, float]:
    """
    Return the stable pose whose normal is nearest the part-frame gravity direction.

    Also the angle between them [rad].
    """
    q = down_in_part(rotation)
    cosines = np.array([pose.normal @ q for pose in poses])
    best = int(np.argmax(cosines))
    return poses[best].id, float(np.arccos(np.clip(cosines[best], -1.0, 1.0)))


def pivot_rotation(rotation, axis_in_part, goal_normal) -> np.ndarray:
    """
    Return the orientation after lifting on a pivot grasp.

    The part turns about the horizontal world axis R a until the goal normal points straight
    down (H(phi, k) of the Appendix).
    """
    rotation = np.asarray(rotation, dtype=np.float64)
    k = rotation @ np.asarray(axis_in_part, dtype=np.float64)
    k = k / np.linalg.norm(k)
    u = rotation @ np.asarray(goal_normal, dtype=np.float64)
    angle = np.arctan2(k @ np.cross(u, DOWN), u @ DOWN)
    return rotation_about(k, angle) @ rotation


def check_yaw(yaw, name: str = 'yaw') -> float:
    """``yaw`` as a float; raises InvalidArgumentError unless finite and |yaw| <= MAX_YAW."""
    try:
        value = float(yaw)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f'{name} must be a number [rad], got {yaw!r}') from None
    if not np.isfinite(value) or abs(value) > MAX_YAW:
        raise InvalidArgumentError(f'{name} must be finite and within +-{MAX_YAW:g} rad, '
                                   f'got {value!r}')
    return value


def quaternion_to_matrix(quaternion) -> np.ndarray:
    """
    Convert an (x, y, z, w) quaternion (any non-zero length) to a rotation matrix.

    Raise on zero or non-finite input.
    """
    q = np.asarray(quaternion, dtype=np.float64).reshape(-1)
    if q.shape != (4,) or not np.isfinite(q).all():
        raise InvalidArgumentError(f'orientation must be a finite non-zero quaternion '
                                   f'(x, y, z, w), got {np.asarray(quaternion).tolist()}')
    # Scale by the largest component first: the norm of (1e300, 1e300, 0, 0) overflows to
    # inf, and dividing by it gives the zero quaternion, which reads as the identity.
    largest = float(np.abs(q).max())
    scaled = q / largest if largest > 0.0 else q
    if largest * float(np.linalg.norm(scaled)) < 1e-9:
        raise InvalidArgumentError(f'orientation must be a finite non-zero quaternion '
                                   f'(x, y, z, w), got {np.asarray(quaternion).tolist()}')
    x, y, z, w = scaled / np.linalg.norm(scaled)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_to_quaternion(rotation) -> np.ndarray:
    """Rotation matrix -> (x, y, z, w) unit quaternion with w >= 0."""
    m = np.asarray(rotation, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q
