"""ROS-free planning core of pivot_planner: part model -> stable poses -> transition graph.

Imports neither rclpy nor any message package.
"""

from .errors import (InvalidArgumentError, InvalidMeshError, NoStablePoseError, NotAtRestError,
                     PartFileError, PivotPlannerError, UnknownPartError, UnknownPoseError,
                     UnreachableGoalError)
from .grasp_plane import Grasp, GraspFamily, GraspInterval, GripperLimits, grasp_family
from .part_library import (LibraryPart, PartDefinition, PathOutsideLibraryError,
                           list_definitions, load_definition_part, load_library_part,
                           read_definition)
from .part_model import PartModel, load_part, part_from_arrays
from .stable_poses import StablePose, convex_hull, stable_poses
from .tolerances import DEFAULT_TOLERANCES, Tolerances
from .transition_graph import (UNREACHABLE, Plan, Transition, TransitionMatrix, plan_lengths,
                               plans_to_goal, shortest_plan, transition, transition_matrix)

__all__ = [
    'PivotPlannerError', 'PartFileError', 'InvalidMeshError', 'NoStablePoseError',
    'InvalidArgumentError', 'UnknownPoseError', 'PathOutsideLibraryError', 'UnknownPartError',
    'UnreachableGoalError', 'NotAtRestError',
    'Tolerances', 'DEFAULT_TOLERANCES',
    'PartModel', 'load_part', 'part_from_arrays',
    'PartDefinition', 'read_definition', 'list_definitions', 'load_definition_part',
    'LibraryPart', 'load_library_part',
    'StablePose', 'convex_hull', 'stable_poses',
    'GripperLimits', 'GraspInterval', 'GraspFamily', 'Grasp', 'grasp_family',
    'Transition', 'TransitionMatrix', 'Plan', 'UNREACHABLE', 'transition', 'transition_matrix',
    'plan_lengths', 'shortest_plan', 'plans_to_goal',
]
