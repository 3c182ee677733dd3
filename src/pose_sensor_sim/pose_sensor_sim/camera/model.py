"""An overhead camera over the belt: which parts it sees and how noisy their poses are.

Poses are (position (3,), rotation matrix (3, 3)) of the part frame in the world frame.
Noise: position gaussian in x and y with sigma ``position_sigma`` [m] (height is measured
from the table model, so not perturbed); a rotation about the world vertical with sigma
``yaw_sigma`` [rad]; and a tilt about a random horizontal axis with sigma ``tilt_sigma``
[rad]. Faults: a part in view is missed with probability ``miss_probability`` per frame.
"""

from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

__all__ = ['CameraModel', 'TruePart', 'Observation', 'observe', 'axis_angle_matrix']


@dataclass(frozen=True)
class CameraModel:
    """Field of view (a rectangle of the belt, world frame [m]) and noise parameters."""

    x_min: float = 0.2
    x_max: float = 0.6
    y_min: float = -0.15
    y_max: float = 0.15
    position_sigma: float = 0.0       # [m]
    yaw_sigma: float = 0.0            # [rad]
    tilt_sigma: float = 0.0           # [rad]
    miss_probability: float = 0.0     # per part and frame

    def __post_init__(self):
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError(f'empty field of view x {self.x_min}..{self.x_max}, '
                             f'y {self.y_min}..{self.y_max}')
        for name in ('position_sigma', 'yaw_sigma', 'tilt_sigma'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)!r}')
        if not 0.0 <= self.miss_probability <= 1.0:
            raise ValueError(f'miss_probability must be in [0, 1], '
                             f'got {self.miss_probability!r}')

    def in_view(self, position) -> bool:
        return bool(self.x_min <= position[0] <= self.x_max and
                    self.y_min <= position[1] <= self.y_max)


@dataclass(frozen=True)
class TruePart:
    """Ground truth of one part instance; rotation (3, 3) world <- part."""

    instance_id: int
    part_type: str
    position: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True)
class Observation:
    """A measured part pose; rotation (3, 3) world <- part."""

    instance_id: int
    part_type: str
    position: np.ndarray
    rotation: np.ndarray


def axis_angle_matrix(axis, angle) -> np.ndarray:
    """Rotation matrix of ``angle`` [rad] about unit ``axis`` (3,) (Rodrigues)."""
    axis = np.asarray(axis, dtype=np.float64)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def observe(camera: CameraModel, parts: Sequence[TruePart],
            rng: np.random.Generator) -> List[Observation]:
    """One camera frame: noisy poses of the parts in view that are not missed.

    Random numbers are drawn for every part in view in id order, so a seed fixes the frame.
    """
    result = []
    for part in sorted(parts, key=lambda p: p.instance_id):
        if not camera.in_view(part.position):
            continue
        miss, dx, dy, yaw, tilt, heading = rng.random(), *rng.standard_normal(4), rng.random()
        if miss < camera.miss_probability:
            continue
        position = np.array(part.position, dtype=np.float64)
        position[:2] += camera.position_sigma * np.array([dx, dy])
        horizontal = np.array([np.cos(2 * np.pi * heading), np.sin(2 * np.pi * heading), 0.0])
        rotation = axis_angle_matrix([0.0, 0.0, 1.0], camera.yaw_sigma * yaw) @ \
            axis_angle_matrix(horizontal, camera.tilt_sigma * tilt) @ np.asarray(part.rotation)
        result.append(Observation(part.instance_id, part.part_type, position, rotation))
    return result
