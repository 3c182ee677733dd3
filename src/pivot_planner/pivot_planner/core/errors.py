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

"""Exception hierarchy of the planner core: every error names the problem and the bad value."""

__all__ = [
    'PivotPlannerError',
    'PartFileError',
    'PartScaleError',
    'PartTooLargeError',
    'InvalidMeshError',
    'NoStablePoseError',
    'InvalidArgumentError',
    'UnknownPoseError',
    'UnknownPartError',
    'UnreachableGoalError',
    'NotAtRestError',
    'TumblingError',
    'NoTransferGraspError',
]


class PivotPlannerError(Exception):
    """Base class of every error raised by the planner core."""


class PartFileError(PivotPlannerError):
    """The part's mesh file is missing, unreadable, of an unknown format or empty."""


class PartScaleError(PartFileError):
    """The part's size at its scale (units) is outside the supported range."""

    def __init__(self, message, size):
        super().__init__(message)
        self.size = size


class PartTooLargeError(PartFileError):
    """The mesh has more triangles, or its file more bytes, than the planner accepts."""


class InvalidMeshError(PivotPlannerError):
    """The mesh is not a valid polyhedral solid (NaN, open, non-manifold, several bodies, ...)."""


class NoStablePoseError(PivotPlannerError):
    """The part has no stable pose (its centre of gravity lies outside its convex hull)."""


class InvalidArgumentError(PivotPlannerError, ValueError):
    """An argument of a core function is out of its domain (negative friction, NaN, ...)."""


class UnknownPoseError(PivotPlannerError, KeyError):
    """A stable pose id does not name one of the part's stable poses."""

    def __str__(self):
        return str(self.args[0]) if self.args else ''


class UnknownPartError(PivotPlannerError, KeyError):
    """A part id does not name a part definition of the parts library."""

    def __str__(self):
        return str(self.args[0]) if self.args else ''


class UnreachableGoalError(PivotPlannerError):
    """No plan reaches the goal pose within the allowed grasps at this friction."""


class NotAtRestError(PivotPlannerError):
    """An observed orientation is not resting on a stable pose."""

    def __init__(self, message, nearest_pose, angle):
        super().__init__(message)
        self.nearest_pose = nearest_pose
        self.angle = angle


class TumblingError(PivotPlannerError):
    """The hull's Gauss map is numerically inconsistent, so a tumble cannot be followed."""


class ComputationCancelledError(PivotPlannerError):
    """A long computation was stopped before its end (its library was closed)."""


class NoTransferGraspError(PivotPlannerError):
    """No grasp keeps the part in its pose within the gripper's limits and the friction."""
