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
One pivot grasp run synchronously in a Workcell: pick, pivot, rotate, place.

The same sequence the executor sends over topics, for tests and the cycle-time benchmark.
"""

from dataclasses import dataclass

import numpy as np

from pivot_executor.pivot_motion import (CARRY_SPEED, SETTLED_FOR, SETTLED_SPEED,
                                         SWING_SETTLE)

__all__ = ['CycleResult', 'run_pivot_cycle']

RELEASE_SETTLE = 0.6    # time after release before the part is measured [s]


@dataclass(frozen=True)
class CycleResult:
    """What happened; times in seconds of sim time."""

    held: bool                  # both pads pressed on the part after closing
    dropped: bool               # contact lost while the part was lifted
    slip: float                 # drift of the part along the axis in the grasp [m]
    cycle_time: float           # pick to place (approach to release)
    position: np.ndarray        # final part pose
    rotation: np.ndarray


def run_pivot_cycle(cell, instance_id, motion, speed_scale: float = 1.0,
                    retreat: bool = True) -> CycleResult:
    """Execute a pivot_motion.PivotMotion on part ``instance_id``."""
    start = cell.time
    cell.open_gripper(min(motion.opening, cell.gripper.max_opening), wait=False)
    cell.move_tool(*motion.approach_point, motion.jaw_yaw, speed_scale)
    cell.move_tool(*motion.grasp_point, motion.jaw_yaw, speed_scale)
    held = cell.close_gripper(motion.squeeze, bearing_damping=motion.bearing_damping) == \
        instance_id
    if not held:
        cell.open_gripper(cell.gripper.max_opening)
        position, rotation, _, _ = cell.part_state(instance_id)
        return CycleResult(False, False, 0.0, cell.time - start, position, rotation)
    grasped_position, grasped_rotation, _, _ = cell.part_state(instance_id)
    cell.move_tool(*motion.approach_point, motion.jaw_yaw, speed_scale)
    cell.move_tool_turning(*motion.place_above, motion.wrist_turn,
                           min(speed_scale, CARRY_SPEED))
    wait_for_swing(cell, motion.settled_speed)
    slip = _axial_drift(cell, instance_id, grasped_position, grasped_rotation, motion)
    dropped = cell.held_part() != instance_id
    if not dropped:
        cell.move_tool_turning(*motion.place_point, 0.0, speed_scale)
    release_time = cell.time
    cell.open_gripper(min(motion.opening, cell.gripper.max_opening))
    if retreat:
        cell.move_tool_turning(*motion.retreat_point, 0.0, speed_scale)
    cell.step(int(RELEASE_SETTLE / cell.config.time_step))
    position, rotation, _, _ = cell.part_state(instance_id)
    return CycleResult(True, dropped, slip, release_time - start, position, rotation)


def _axial_drift(cell, instance_id, position, rotation, motion):
    """How far the grasp centre moved along the part's axis since the grasp [m]."""
    now_position, now_rotation, _, _ = cell.part_state(instance_id)
    centre_then = rotation.T @ (motion.grasp_point - position)
    tool = cell.tool_point()
    centre_now = now_rotation.T @ (tool - now_position)
    return float(np.linalg.norm(centre_now - centre_then))


def wait_for_swing(cell, settled_speed: float = SETTLED_SPEED) -> float:
    """
    Step until the held part has settled in the pads; return the wait [s].

    Settled: turning in the pads slower than ``settled_speed`` [rad/s] for SETTLED_FOR, or
    SWING_SETTLE at most (the executor's rule).
    """
    begin = last_swing = cell.time
    while cell.time - begin < SWING_SETTLE and cell.time - last_swing < SETTLED_FOR:
        cell.step()
        if abs(cell.swing_rate()) > settled_speed:
            last_swing = cell.time
    return cell.time - begin
