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
The feeding state machine's vocabulary, ROS-free: its settings, its inputs and its commands.

feeding_machine.FeedingMachine takes these in (sightings of the camera, plan answers, the
results of the commands it gave) and gives commands out; the executor node translates
messages to them and them to messages (message_conversions). Frames and units: positions in
the world frame [m], rotations part frame -> world, times in seconds of (monotonic) sim time
unless named wall.
"""

from dataclasses import dataclass, field, fields
from typing import Optional, Tuple

import numpy as np

__all__ = ['CellSettings', 'SETTING_NAMES', 'NOT_AT_REST', 'ARM', 'GRIPPER', 'Sighting',
           'StepGrasp', 'PlannedStep', 'PlanAnswer', 'ArmMotion', 'GripperOpen',
           'GripperClose', 'BeltSpeed', 'PlanRequest', 'PlanWithdrawn', 'PartEnded']

NOT_AT_REST = 4294967295   # a sighting's stable_pose_id while the part moves or leans
ARM, GRIPPER = 'arm', 'gripper'   # the sources of a command (motion_status)


@dataclass(frozen=True)
class CellSettings:
    """
    The cell's tunable settings: the executor's parameters of the same names (defaults here).

    See the executor node's parameter descriptions; lengths [m], angles [rad], times [s of
    sim time], speeds [m/s].
    """

    pick_zone_x_min: float = 0.42
    pick_zone_x_max: float = 0.58
    belt_half_width: float = 0.1
    belt_speed: float = 0.1
    place_x: float = 0.49
    place_y: float = -0.22
    regrasp_x: float = 0.59
    regrasp_y: float = -0.22
    rest_timeout: float = 6.0
    yaw_tolerance: float = 0.07
    tilt_tolerance: float = 0.087
    mu: float = 0.0                 # 0: the part definition's
    plan_cache_time: float = 120.0
    speed_scale: float = 1.0
    max_attempts: int = 3
    max_yaw_corrections: int = 2
    max_steps: int = 4
    allow_capturing: bool = True
    camera_timeout: float = 1.0


SETTING_NAMES = tuple(f.name for f in fields(CellSettings))


# -- inputs ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)   # (arrays: compared by identity)
class Sighting:
    """One part in one camera frame, validated (a unit quaternion, a known pose id or none)."""

    instance_id: int
    part_type: str
    stable_pose_id: int             # NOT_AT_REST while it moves or leans
    position: np.ndarray            # (3,) part frame origin in the world [m]
    quaternion: Tuple[float, float, float, float]   # x, y, z, w: part frame -> world
    rotation: np.ndarray = field(repr=False)        # (3, 3) the same rotation

    @property
    def at_rest(self) -> bool:
        return self.stable_pose_id != NOT_AT_REST


@dataclass(frozen=True, eq=False)   # (arrays: compared by identity)
class StepGrasp:
    """A plan step's grasp in the part frame [m]: the contacts, the axis, the pivot hang."""

    contact_positive: np.ndarray
    contact_negative: np.ndarray
    axis: np.ndarray
    hang_distance: float
    configuration: np.ndarray


@dataclass(frozen=True, eq=False)   # (arrays: compared by identity)
class PlannedStep:
    """One pivot grasp of a plan: its grasp, the pose it leaves the part on."""

    grasp: StepGrasp
    pose_after: int
    tumble: Optional[np.ndarray] = None   # (3, 3) a capturing grasp's tumble; None: a pivot


@dataclass(frozen=True)
class PlanAnswer:
    """The planner's answer to a PlanRequest: its status (a pivot_msgs Status name)."""

    code: str
    message: str
    start_at_rest: bool = True
    start_pose_id: int = 0          # the pose the planner classified the start as
    steps: Tuple[PlannedStep, ...] = ()


# -- commands --------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)   # (arrays: compared by identity)
class ArmMotion:
    """A joint trajectory for the arm controller (it replaces the one in flight)."""

    command_id: int
    trajectory: object              # arm_trajectory.ArmTrajectory


@dataclass(frozen=True)
class GripperOpen:
    command_id: int
    opening: float                  # [m] between the pads


@dataclass(frozen=True)
class GripperClose:
    command_id: int
    squeeze_force: float            # [N]
    bearing_damping: float          # [N m s/rad] of each pad bearing (0: the gripper's own)


@dataclass(frozen=True)
class BeltSpeed:
    speed: float                    # [m/s]


@dataclass(frozen=True)
class PlanRequest:
    """Ask the planner for a plan from a part's observed orientation; answer with ``token``."""

    token: int
    part_type: str
    quaternion: Tuple[float, float, float, float]
    goal_pose_id: int
    goal_yaw: float
    mu: float
    max_steps: int
    allow_capturing: bool


@dataclass(frozen=True)
class PlanWithdrawn:
    """The request ``token`` is given up on (its answer will be ignored)."""

    token: int


@dataclass(frozen=True)
class PartEnded:
    """A part's one outcome (feeding.FED, RECIRCULATED, FAILED), for its feeder event."""

    instance_id: int
    part_type: str
    outcome: str
    code: str                       # a pivot_msgs Status name (SUCCESS for a fed part)
    reason: str
    target_pose_id: int
    final_pose_id: int              # as last seen at rest, NOT_AT_REST if not
    grasps: int
    duration: float                 # [s] from its arrival
    remove: bool                    # take it out of the world (remove_part)
