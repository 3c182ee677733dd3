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

"""Conversions between planner results (metres, numpy) and pivot_msgs messages."""

import math

from geometry_msgs.msg import Point, Quaternion, Vector3
from pivot_msgs.msg import (LambdaInterval, PartInfo, PivotGrasp, Plan, PlanStep, StablePose,
                            Status, TransitionEntry, TransitionMatrix)

from .core import (ComputationCancelledError, InvalidArgumentError, InvalidMeshError,
                   NoStablePoseError, NotAtRestError, PartFileError, PathOutsideLibraryError,
                   UnknownPartError, UnknownPoseError, UnreachableGoalError)
from .computations import PlannerBusyError, StillComputingError
from .core.orientation import matrix_to_quaternion

ERROR_CODES = (
    ((StillComputingError, PlannerBusyError, ComputationCancelledError), Status.PLANNER_BUSY),
    (PathOutsideLibraryError, Status.PATH_OUTSIDE_LIBRARY),
    (UnknownPartError, Status.UNKNOWN_PART),
    (NotAtRestError, Status.NOT_AT_REST),
    (UnreachableGoalError, Status.UNREACHABLE_GOAL),
    ((InvalidArgumentError, UnknownPoseError), Status.INVALID_REQUEST),
    ((PartFileError, InvalidMeshError, NoStablePoseError), Status.PART_LOAD_FAILED),
)


def status(code=Status.SUCCESS, message=''):
    return Status(code=code, message=message)


def error_status(error):
    """Return the status of a core exception (PLANNER_INTERNAL_ERROR for anything unexpected)."""
    for kinds, code in ERROR_CODES:
        if isinstance(error, kinds):
            return status(code, str(error))
    return status(Status.PLANNER_INTERNAL_ERROR, f'{type(error).__name__}: {error}')


def point(values):
    return Point(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def vector(values):
    return Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def quaternion(rotation):
    x, y, z, w = matrix_to_quaternion(rotation)
    return Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))


def stable_pose_message(pose, probability=None):
    return StablePose(id=pose.id, normal=vector(pose.normal),
                      support_polygon=[point(p) for p in pose.polygon],
                      com_height=float(pose.com_height), stability_margin=float(pose.margin),
                      probability=float(probability) if probability is not None else 0.0,
                      has_probability=probability is not None)


def part_info_message(entry, prepared=False):
    info = PartInfo(part_id=entry.part_id, status=status(), prepared=bool(prepared))
    if entry.definition is not None:
        definition = entry.definition
        info.mesh_file = definition.mesh_name
        info.units = definition.units
        info.mu = definition.mu
        info.default_target_pose_id = definition.default_target_pose
        info.default_target_yaw = definition.default_target_yaw
    if entry.loaded is not None:
        info.loaded = True
        info.n_stable_poses = len(entry.loaded.poses)
        info.mass = float(entry.loaded.mass)
    if entry.error is not None:
        info.status = error_status(entry.error)
    return info


def _finite(value):
    return float(value) if math.isfinite(value) else float('inf')


def grasp_message(transition):
    """Return the grasp an arc is executed with: its pivot grasp, or its capturing grasp."""
    grasp = transition.step_grasp
    return PivotGrasp(
        start_pose_id=transition.from_id, goal_pose_id=transition.to_id,
        contact_positive=point(grasp.contact_positive),
        contact_negative=point(grasp.contact_negative), axis=vector(grasp.axis),
        hang_distance=grasp.hang_distance, hang_distance_min=grasp.interval.lambda_min,
        hang_distance_max=grasp.interval.lambda_max, required_mu=_finite(grasp.required_mu),
        capturing=bool(transition.use_capture), pivot_configuration=vector(grasp.configuration))


def transition_matrix_message(part_id, matrix, lengths):
    m = matrix.m
    entries = []
    for i in range(m):
        for j in range(m):
            item = matrix.transitions[i][j]
            entry = TransitionEntry(from_pose_id=i, to_pose_id=j)
            if item is not None and item.accessible:
                entry.accessible = True
                entry.feasible = item.feasible(matrix.mu)
                entry.required_mu = _finite(item.required_mu)
                entry.grasp = grasp_message(item)
                entry.intervals = [
                    LambdaInterval(lambda_min=float(b[0]), lambda_max=float(b[1]),
                                   required_mu=_finite(mu), face_positive=int(f[0]),
                                   face_negative=int(f[1]))
                    for b, f, mu in zip(item.family.interval_bounds,
                                        item.family.interval_faces, item.family.interval_mu)]
            entries.append(entry)
    return TransitionMatrix(
        part_id=part_id, mu=float(matrix.mu), m=m,
        stable_poses=[stable_pose_message(p) for p in matrix.poses], entries=entries,
        plan_lengths=[int(v) if v >= 0 else TransitionMatrix.UNREACHABLE
                      for v in lengths.reshape(-1)])


def plan_message(result):
    plan = result.plan
    steps = [PlanStep(index=k, grasp=grasp_message(step), pose_before=step.from_id,
                      pose_after=step.to_id, orientation_after=quaternion(rotation),
                      tumble_rotation=quaternion(tumble_turn))
             for k, (step, rotation, tumble_turn) in enumerate(
                 zip(plan.steps, result.orientations, result.tumbles))]
    return Plan(part_id=result.part_id, start_pose_id=plan.start, goal_pose_id=plan.goal,
                goal_yaw=float(result.goal_yaw), mu=float(result.mu),
                worst_required_mu=_finite(plan.worst_required_mu), steps=steps)
