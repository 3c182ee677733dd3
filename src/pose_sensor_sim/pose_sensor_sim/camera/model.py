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
An overhead camera over the belt.

Which parts it sees, how noisy their poses are, and on which stable pose it judges each part
to rest.

Poses are (position (3,), rotation (3, 3)) of the part frame in the world frame (world <-
part, metres). Noise: position gaussian in x and y with sigma ``position_sigma`` [m] (the
height comes from the belt model, so it is not perturbed); a turn about the world vertical
with sigma ``yaw_sigma`` [rad]; a tilt about a random horizontal axis with sigma
``tilt_sigma`` [rad]. Faults: a part in view is missed with probability ``miss_probability``
per frame; a resting part gets a wrong stable pose id with probability
``false_class_probability``. A frame's random numbers are seeded by (seed, exposure time),
so the same truth at the same time always gives the same detections.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, List, Sequence

import numpy as np

__all__ = ['CameraModel', 'PartShape', 'TruePart', 'Observation', 'observe',
           'axis_angle_matrix', 'NOT_AT_REST']

NOT_AT_REST = -1
DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class CameraModel:
    """Field of view (a rectangle of the belt, world frame [m]), noise and fault rates."""

    x_min: float = 0.2
    x_max: float = 0.6
    y_min: float = -0.15
    y_max: float = 0.15
    position_sigma: float = 0.0           # [m]
    yaw_sigma: float = 0.0                # [rad]
    tilt_sigma: float = 0.0               # [rad]
    miss_probability: float = 0.0         # per part and frame
    false_class_probability: float = 0.0  # per resting part and frame
    classification_tolerance: float = 0.087   # [rad] off a pose normal still counts as resting
    rest_linear_speed: float = 0.002      # [m/s] faster: moving
    rest_angular_speed: float = 0.02      # [rad/s] faster: moving

    def __post_init__(self):
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError(f'empty field of view x {self.x_min}..{self.x_max}, '
                             f'y {self.y_min}..{self.y_max}')
        for name in ('position_sigma', 'yaw_sigma', 'tilt_sigma', 'classification_tolerance',
                     'rest_linear_speed', 'rest_angular_speed'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)!r}')
        for name in ('miss_probability', 'false_class_probability'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {getattr(self, name)!r}')

    def in_view(self, position) -> bool:
        return bool(self.x_min <= position[0] <= self.x_max and
                    self.y_min <= position[1] <= self.y_max)


@dataclass(frozen=True)
class PartShape:
    """
    What the camera knows of a part type: its stable poses and its COG.

    normals : (m, 3) float   outward normals of the stable poses, in id order, part frame
    com : (3,) float         COG in the part frame [m]; the camera sees the part there
    """

    normals: np.ndarray
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class TruePart:
    """Ground truth of one part instance: pose world <- part and velocity (world frame)."""

    instance_id: int
    part_type: str
    position: np.ndarray
    rotation: np.ndarray
    linear_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Observation:
    """
    A measured part.

    Its noisy pose (world <- part), the stable pose it rests on or NOT_AT_REST, and the
    detector's confidence in [0, 1].
    """

    instance_id: int
    part_type: str
    position: np.ndarray
    rotation: np.ndarray
    stable_pose_id: int
    confidence: float


def axis_angle_matrix(axis, angle) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about unit ``axis`` (3,) (Rodrigues)."""
    axis = np.asarray(axis, dtype=np.float64)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def observe(camera: CameraModel, parts: Sequence[TruePart], shapes: Dict[str, PartShape],
            rng: np.random.Generator) -> List[Observation]:
    """
    One camera frame: the parts in view that are not missed, with noisy poses and classes.

    A part is in view when its COG is; a part of a type without a known shape is judged by
    its frame origin and reported NOT_AT_REST.
    """
    result = []
    for part in sorted(parts, key=lambda p: p.instance_id):
        shape = shapes.get(part.part_type)
        centre = np.asarray(part.position) + (
            np.asarray(part.rotation) @ shape.com if shape is not None else 0.0)
        if not camera.in_view(centre):
            continue
        # Always draw the same numbers per part, so one part's fault never shifts another's.
        miss, dx, dy, yaw, tilt, heading, false_class, other = (
            rng.random(), *rng.standard_normal(4), rng.random(), rng.random(), rng.random())
        if miss < camera.miss_probability:
            continue
        position = np.array(part.position, dtype=np.float64)
        position[:2] += camera.position_sigma * np.array([dx, dy])
        horizontal = np.array([math.cos(2 * math.pi * heading),
                               math.sin(2 * math.pi * heading), 0.0])
        rotation = axis_angle_matrix([0.0, 0.0, 1.0], camera.yaw_sigma * yaw) @ \
            axis_angle_matrix(horizontal, camera.tilt_sigma * tilt) @ np.asarray(part.rotation)
        moving = (np.linalg.norm(part.linear_velocity) > camera.rest_linear_speed or
                  np.linalg.norm(part.angular_velocity) > camera.rest_angular_speed)
        normals = shape.normals if shape is not None else None
        pose_id, confidence = NOT_AT_REST, 0.0
        if normals is not None and len(normals):
            down = rotation.T @ DOWN
            cosines = normals @ down
            nearest = int(np.argmax(cosines))
            angle = math.acos(min(1.0, max(-1.0, float(cosines[nearest]))))
            tolerance = max(camera.classification_tolerance, 1e-12)
            if not moving and angle <= camera.classification_tolerance:
                pose_id = nearest
                confidence = 1.0 - 0.5 * angle / tolerance
                if len(normals) > 1 and false_class < camera.false_class_probability:
                    wrong = int(other * (len(normals) - 1))
                    pose_id = wrong if wrong < nearest else wrong + 1
            else:
                confidence = 0.5 * max(0.0, 1.0 - angle / math.pi)
        result.append(Observation(part.instance_id, part.part_type, position, rotation,
                                  pose_id, confidence))
    return result
