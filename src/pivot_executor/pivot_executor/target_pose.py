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
Whether a part is in its target, up to the part's symmetry, ROS-free.

The executor's decisions after the last set-down (fed, turn it by a yaw correction, or a
failed attempt) and the yaw a final set-down or a transfer turns the part to.

A target is a pose class and a yaw modulo the symmetry about the vertical
(pivot_planner.core.symmetric_target): a part on any pose of the target's class at an
equivalent yaw is fed, and a correction turns by the smallest yaw error modulo the symmetry.
"""

import math
from dataclasses import dataclass
from typing import Optional

from pivot_planner.core.symmetric_target import TargetCheck, check_target, equivalent_yaw
from pivot_planner.core.symmetry import SymmetryGroup

__all__ = ['SetDownOutcome', 'final_set_down', 'set_down_yaw']


@dataclass(frozen=True)
class SetDownOutcome:
    """A part seen at rest after its last set-down."""

    failure: Optional[str]    # why it is not fed; None: fed
    correctable: bool         # in the target's class but off the yaw: a transfer turns it
    check: TargetCheck


def final_set_down(group: SymmetryGroup, poses, rotation, seen_pose: int, target_pose: int,
                   target_yaw: float, tilt_tolerance: float, yaw_tolerance: float
                   ) -> SetDownOutcome:
    """
    Return the outcome of the last set-down of a part seen at rest.

    The part is seen in ``rotation`` (world <- part) and classified by the camera as pose
    ``seen_pose``.
    """
    check = check_target(group, poses, rotation, target_pose, target_yaw, tilt_tolerance,
                         yaw_tolerance)
    if not check.in_pose:
        return SetDownOutcome(f'expected pose {target_pose} (or one equivalent), saw '
                              f'{seen_pose}', False, check)
    if not check.at_target:
        return SetDownOutcome(f'in the target pose but {math.degrees(abs(check.yaw_error)):.0f}'
                              f' deg off the target yaw', True, check)
    return SetDownOutcome(None, False, check)


def set_down_yaw(group: SymmetryGroup, poses, target_pose: int, target_yaw: float,
                 pose_id: int, natural_yaw: float) -> float:
    """
    Return the yaw [rad] to set the part down at on pose ``pose_id`` (of the target's class).

    The target's equivalent yaw nearest ``natural_yaw``, the yaw it would land at without a turn
    of the wrist (so the turn is the smallest modulo the symmetry).
    """
    return equivalent_yaw(group, poses, target_pose, target_yaw, pose_id, natural_yaw)
