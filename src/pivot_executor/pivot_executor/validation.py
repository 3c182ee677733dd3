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
Checks of what comes in over topics, services and action goals, ROS-free.

Every check names the bad field and its value, so that a node can refuse the input (a
status, a rejected goal, a throttled warning) before it touches any state. The functions read
message fields by attribute and import no ROS package: they take the pivot_msgs messages as
well as any object with the same fields.
"""

import math
from typing import Mapping, Optional, Sequence, Tuple

import numpy as np

__all__ = ['InvalidInput', 'MAX_DETECTIONS', 'MAX_NAME_LENGTH', 'WORLD_EXTENT', 'ANGLE_LIMIT',
           'finite', 'point_field', 'name_field', 'unit_quaternion', 'detection_problem',
           'detections_problem', 'target_problem', 'removed_problem']

# A camera frame of this cell holds a few parts; far more is a broken or hostile sender.
MAX_DETECTIONS = 1000
# Part type names are file stems of the parts library.
MAX_NAME_LENGTH = 256
# [m] no coordinate of the cell lies farther from the world origin than this.
WORLD_EXTENT = 10.0
# [rad] a commanded or target yaw beyond this many turns is a broken sender, not a wish.
ANGLE_LIMIT = 100.0
NOT_AT_REST = 4294967295   # PartDetection.NOT_AT_REST


class InvalidInput(ValueError):
    """An input field is malformed; the message names the field and its value."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


def _short(value, limit=60):
    text = repr(value)
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


def finite(field: str, value, low: float = -math.inf, high: float = math.inf) -> float:
    """``value`` as a float if it is finite and within [low, high]; raises InvalidInput."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(field, f'{field} must be a number, got {_short(value)}') from None
    if not math.isfinite(number):
        raise InvalidInput(field, f'{field} must be finite, got {number}')
    if not low <= number <= high:
        raise InvalidInput(field, f'{field} must be in {low:g}..{high:g}, got {number:g}')
    return number


def point_field(field: str, point, extent: float = WORLD_EXTENT) -> np.ndarray:
    return np.array([finite(f'{field}.{axis}', getattr(point, axis), -extent, extent)
                     for axis in 'xyz'])


def unit_quaternion(field: str, orientation) -> Tuple[float, float, float, float]:
    """
    Return the (x, y, z, w) quaternion of a geometry_msgs/Quaternion, normalised.

    Raise InvalidInput if a component is not finite or it is zero. Scaled by its largest
    component first, so that huge components do not overflow the norm.
    """
    values = np.array([finite(f'{field}.{axis}', getattr(orientation, axis))
                       for axis in 'xyzw'])
    largest = float(np.max(np.abs(values)))
    if largest == 0.0 or largest < 1e-150:
        raise InvalidInput(field, f'{field} must be a non-zero quaternion, got '
                                  f'{values.tolist()}')
    values = values / largest
    values = values / float(np.linalg.norm(values))
    return tuple(float(v) for v in values)


def name_field(field: str, value, known: Optional[Mapping] = None) -> str:
    if not isinstance(value, str) or len(value) > MAX_NAME_LENGTH:
        raise InvalidInput(field, f'{field} must be a name of at most {MAX_NAME_LENGTH} '
                                  f'characters, got {_short(value)}')
    if known is not None and value not in known:
        raise InvalidInput(field, f'{field}: unknown part type {_short(value)}; known: '
                                  f'{", ".join(sorted(known)) or "none"}')
    return value


def detection_problem(detection, pose_counts: Mapping[str, int]
                      ) -> Tuple[Optional[str], Optional[Tuple[float, float, float, float]]]:
    """
    (None, normalised quaternion) for a usable PartDetection, or (why not, None).

    ``pose_counts`` maps each known part type to its number of stable poses: the type must be
    one of them and ``stable_pose_id`` one of its poses or NOT_AT_REST.
    """
    try:
        part_type = name_field('part_type', detection.part_type, pose_counts)
        if detection.instance_id == 0:
            raise InvalidInput('instance_id', 'instance_id 0 names no part')
        pose_id = detection.stable_pose_id
        if pose_id != NOT_AT_REST and not 0 <= pose_id < pose_counts[part_type]:
            raise InvalidInput('stable_pose_id', f'stable_pose_id {pose_id} is not a pose of '
                                                 f'{part_type} (0..{pose_counts[part_type] - 1}'
                                                 f' or NOT_AT_REST)')
        point_field('pose.position', detection.pose.position)
        quaternion = unit_quaternion('pose.orientation', detection.pose.orientation)
        finite('confidence', detection.confidence)
    except InvalidInput as error:
        return f'part {detection.instance_id}: {error}', None
    return None, quaternion


def detections_problem(detections: Sequence) -> Optional[str]:
    """Why a whole detection array is refused (too many parts, a repeated id), or None."""
    if len(detections) > MAX_DETECTIONS:
        return f'{len(detections)} detections in one frame (at most {MAX_DETECTIONS})'
    ids = [d.instance_id for d in detections]
    if len(set(ids)) != len(ids):
        repeated = sorted({i for i in ids if ids.count(i) > 1})[:5]
        return f'instance ids {repeated} appear more than once in one frame'
    return None


def target_problem(part_type, target_pose_id, target_yaw,
                   pose_counts: Mapping[str, int]) -> Optional[str]:
    """Why a feeding target (SetTargetPose, a feed_part goal) is refused, or None."""
    try:
        name_field('part_type', part_type, pose_counts)
        if not 0 <= target_pose_id < pose_counts[part_type]:
            raise InvalidInput('target_pose_id', f'target_pose_id must be in 0..'
                                                 f'{pose_counts[part_type] - 1} (the poses of '
                                                 f'{part_type}), got {target_pose_id}')
        finite('target_yaw', target_yaw, -ANGLE_LIMIT, ANGLE_LIMIT)
    except InvalidInput as error:
        return str(error)
    return None


def removed_problem(event) -> Optional[str]:
    """
    Return why a removed_parts FeederEvent is refused, or None.

    It is refused if it would open and close a record.
    """
    try:
        if event.instance_id == 0:
            raise InvalidInput('instance_id', 'instance_id 0 names no part')
        name_field('part_type', event.part_type)
    except InvalidInput as error:
        return f'part {event.instance_id}: {error}'
    return None
