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
ROS-free planning core of pivot_planner.

Part model -> stable poses and their symmetry classes -> tumbling and capture regions ->
transition graph.

Imports neither rclpy nor any message package.
"""

from .errors import (ComputationCancelledError, InvalidArgumentError, InvalidMeshError,
                     NoStablePoseError, NotAtRestError, NoTransferGraspError, PartFileError,
                     PartScaleError, PartTooLargeError, PivotPlannerError, UnknownPartError,
                     UnknownPoseError, TumblingError, UnreachableGoalError)
from .capture_regions import BoundaryArc, CaptureRegions, capture_regions
from .energy_wells import DEFAULT_TRANSIENT_DEPTH, EnergyWell
from .capturing_grasps import CaptureGrasp, capturing_grasp, capturing_grasps
from .grasp_plane import Grasp, GraspFamily, GraspInterval, GripperLimits, grasp_family
from .part_library import (LibraryPart, PartDefinition, PathOutsideLibraryError,
                           check_library_dir, list_definitions, load_definition_part,
                           load_library_part, read_definition)
from .part_model import PartModel, load_part, part_from_arrays
from .stable_poses import StablePose, convex_hull, stable_poses
from .symmetry import (PoseClasses, PoseMatch, SymmetryAxis, SymmetryGroup, match_pose,
                       part_symmetry, pose_classes)
from .tolerances import DEFAULT_TOLERANCES, Tolerances
from .transfer_grasps import transfer_grasp, transfer_grasps, transfer_limits, transfer_reachable
from .transition_graph import (UNREACHABLE, Plan, Transition, TransitionMatrix,
                               augmented_matrix, plan_lengths, plans_to_goal, shortest_plan,
                               transition, transition_matrix)
from .tumbling import (GaussMap, Saddle, TumblePath, gauss_map,
                       pose_probabilities, settled_pose, tumble)

__all__ = [
    'PivotPlannerError', 'PartFileError', 'InvalidMeshError', 'NoStablePoseError',
    'InvalidArgumentError', 'UnknownPoseError', 'PathOutsideLibraryError', 'UnknownPartError',
    'UnreachableGoalError', 'NotAtRestError', 'PartScaleError', 'PartTooLargeError',
    'ComputationCancelledError',
    'Tolerances', 'DEFAULT_TOLERANCES',
    'PartModel', 'load_part', 'part_from_arrays',
    'PartDefinition', 'read_definition', 'list_definitions', 'check_library_dir',
    'load_definition_part',
    'LibraryPart', 'load_library_part',
    'StablePose', 'convex_hull', 'stable_poses',
    'SymmetryAxis', 'SymmetryGroup', 'PoseClasses', 'PoseMatch', 'part_symmetry',
    'pose_classes', 'match_pose',
    'GripperLimits', 'GraspInterval', 'GraspFamily', 'Grasp', 'grasp_family',
    'Transition', 'TransitionMatrix', 'Plan', 'UNREACHABLE', 'transition', 'transition_matrix',
    'plan_lengths', 'shortest_plan', 'plans_to_goal', 'augmented_matrix',
    'GaussMap', 'Saddle', 'TumblePath', 'TumblingError', 'gauss_map', 'pose_probabilities',
    'settled_pose', 'tumble',
    'CaptureRegions', 'BoundaryArc', 'capture_regions',
    'EnergyWell', 'DEFAULT_TRANSIENT_DEPTH',
    'CaptureGrasp', 'capturing_grasp', 'capturing_grasps',
    'NoTransferGraspError', 'transfer_grasp', 'transfer_grasps', 'transfer_limits',
    'transfer_reachable',
]
