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
A grasp as a sequence of actions, and the channel that turns actions into arm and gripper commands.

ROS-free. grasp_actions lays out one pivot grasp (or transfer) from its motion
(pivot_motion.PivotMotion); MotionChannel gives each action's commands (feeding_io) their
ids, plans the arm's joint trajectories and tells when one has reached its goal from the
joint states. Each action names the ExecutorState phase the cell is in while it runs.
"""

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from .arm_trajectory import GoalTolerance, check_arrival, plan_tool_motion
from .feeding_io import ARM, GRIPPER, ArmMotion, GripperClose, GripperOpen
from .kinematics import ScaraGeometry, UnreachableError
from .pivot_motion import CARRY_SPEED, SWING_SETTLE

__all__ = ['MoveArm', 'OpenJaws', 'CloseJaws', 'Together', 'AwaitVerified', 'Settle',
           'grasp_actions', 'release_actions', 'MotionChannel', 'ARM_GEOMETRY',
           'ARM_TOLERANCE']

ARM_GEOMETRY = ScaraGeometry()
ARM_TOLERANCE = GoalTolerance()   # when a trajectory's goal is reached, from joint_states


@dataclass(frozen=True)
class MoveArm:
    """Put the jaw centre at world ``point`` [m], closing along ``jaw_yaw`` [rad]."""

    point: np.ndarray
    jaw_yaw: float
    speed: float                    # fraction of the arm's limits
    phase: str


@dataclass(frozen=True)
class OpenJaws:
    opening: float                  # [m]
    phase: str


@dataclass(frozen=True)
class CloseJaws:
    squeeze: float                  # [N]
    damping: Optional[float]        # [N m s/rad]; None: the bearings' own
    phase: str


@dataclass(frozen=True)
class Together:
    """Commands sent at once; the action is done when all are."""

    actions: Tuple[object, ...]
    phase: str


@dataclass(frozen=True)
class AwaitVerified:
    """Wait until the camera has confirmed the part set down before (the jaws must not close)."""

    phase: str


@dataclass(frozen=True)
class Settle:
    """Wait, up to ``duration`` [s], until the hanging part's swing has settled."""

    duration: float
    phase: str


def grasp_actions(motion, opening, jaw_yaw, carried_yaw, speed, settle=SWING_SETTLE):
    """
    Return the actions of one grasp with ``motion`` (pivot_motion.PivotMotion).

    ``jaw_yaw``: the jaws' yaw at the part, ``carried_yaw``: at the set-down [rad];
    ``speed``: the fraction of the arm's limits (a hanging part: at most CARRY_SPEED).
    """
    return [
        Together((OpenJaws(opening, 'APPROACH'),
                  MoveArm(motion.approach_point, jaw_yaw, speed, 'APPROACH')), 'APPROACH'),
        # The part set down before this one is confirmed before these jaws close.
        AwaitVerified('APPROACH'),
        MoveArm(motion.grasp_point, jaw_yaw, speed, 'GRASP'),
        CloseJaws(motion.squeeze, motion.bearing_damping, 'GRASP'),
        # The lift clears the whole sweep of the swing (pivot_motion), so the part may go on
        # swinging while it is carried.
        MoveArm(motion.approach_point, jaw_yaw, speed, 'PIVOT'),
        MoveArm(motion.place_above, carried_yaw, min(speed, CARRY_SPEED), 'ROTATE'),
        Settle(settle, 'ROTATE'),
        MoveArm(motion.place_point, carried_yaw, speed, 'PLACE'),
        OpenJaws(opening, 'RELEASE'),
        MoveArm(motion.retreat_point, carried_yaw, speed, 'RELEASE'),
    ]


def release_actions(max_opening, safe_point, speed):
    """Return the actions that open the jaws wide and take the arm clear, to ``safe_point``."""
    return [OpenJaws(max_opening, 'RELEASE'), MoveArm(safe_point, 0.0, speed, 'RELEASE')]


class MotionChannel:
    """
    Turns arm and gripper actions into commands (appended to ``commands``) and tracks them.

    A command's key is (ARM or GRIPPER, command id), as its motion status reports it. An
    arm motion starts from the setpoint the controller holds (the last goal, once reached):
    from the measured joints it would first jump by the tracking error. Its completion comes
    from the joint states (check_arrival).
    """

    def __init__(self, commands, geometry=ARM_GEOMETRY, tolerance=ARM_TOLERANCE):
        self.commands = commands
        self.geometry = geometry
        self.tolerance = tolerance
        self.command_id = 0
        self.joints = None              # (positions, velocities or None) j1..j4
        self.refused = None             # (key, reason): the last arm goal out of reach
        self._motion = None             # (key, goal, duration, sent) of the trajectory in flight
        self._goal = None               # the last trajectory's last point

    def send(self, action, now):
        """Give the command of ``action`` (MoveArm, OpenJaws, CloseJaws); return its key."""
        self.command_id += 1
        if isinstance(action, MoveArm):
            key = (ARM, self.command_id)
            self._move(key, action, now)
            return key
        if isinstance(action, OpenJaws):
            self.commands.append(GripperOpen(self.command_id, float(action.opening)))
        else:
            self.commands.append(GripperClose(self.command_id, float(action.squeeze),
                                              float(action.damping or 0.0)))
        return GRIPPER, self.command_id

    def _move(self, key, action, now):
        """
        Plan the trajectory that puts the jaw centre at the action's point (elbow left).

        Closing along exactly its jaw_yaw (the wrist turn of least travel: a held part turns
        with the wrist); it replaces the one in flight. An unreachable goal is refused
        (nothing is sent, ``refused``), as is a motion from joints not yet heard of.
        """
        self._motion = None
        if self.joints is None:
            self.refused = (key, 'no joint_states yet: the arm position is unknown')
            return
        measured = self.joints[0]
        previous = self._goal
        start = previous if previous is not None and bool(
            (np.abs(measured - previous) <= np.asarray(self.tolerance.position)).all()) \
            else measured
        try:
            trajectory = plan_tool_motion(self.geometry, action.point, action.jaw_yaw, start,
                                          float(action.speed))
        except (UnreachableError, ValueError) as error:
            self.refused = (key, f'unreachable pose: {error}')
            return
        self.commands.append(ArmMotion(key[1], trajectory))
        self._goal = trajectory.goal
        self._motion = (key, trajectory.goal, trajectory.duration, now)

    def take_refusal(self):
        """Return (key, reason) of an arm goal just refused, once; or None."""
        refused, self.refused = self.refused, None
        return refused

    def arm_arrival(self, now):
        """
        Return (key, reached, message) once the trajectory in flight is done; else None.

        Reached: the joint states at ``now`` within the goal tolerance and still; failed:
        not so past its end plus the goal time.
        """
        if self._motion is None or self.joints is None:
            return None
        key, goal, duration, sent = self._motion
        positions, velocities = self.joints
        arrival = check_arrival(goal, positions, velocities, now - sent, duration,
                                self.tolerance)
        if not arrival.done:
            return None
        self._motion = None
        return key, arrival.reached, arrival.message
