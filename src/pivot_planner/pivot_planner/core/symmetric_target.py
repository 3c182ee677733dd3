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
A target (stable pose, yaw) up to the part's symmetry.

Where else the part may rest and at which yaw it then counts as the target, and whether a
measured orientation is the target.

A target is the orientation T = rest_rotation(n_target, yaw) (world <- part). For a symmetry
g (symmetry.SymmetryGroup, part frame, about the COG) T g puts the part onto the same set of
points, and rests on the facet g^T n_target: every pose of the target's class (pose_classes)
is the target at the yaws of the T g that rest on it (several when the facet has a yaw fold).

API (ROS-free; rotations (3, 3) world <- part):
- ``equivalent_yaws(group, poses, target_pose, target_yaw, pose_id)``: the yaws on pose
  ``pose_id`` that are the target (empty: not in its class);
- ``equivalent_yaw(..., near_yaw)``: of them the one nearest ``near_yaw`` (a set-down that
  turns the wrist least);
- ``class_lengths(lengths, classes, excluded)``: plan lengths (transition_graph.plan_lengths)
  to the class of each goal pose, the fewest over its members;
- ``check_target(group, poses, rotation, target_pose, target_yaw, tilt_tolerance,
  yaw_tolerance) -> TargetCheck``: on which pose of the class the part rests, its tilt, and
  the smallest yaw error modulo the symmetry (symmetry.match_pose on the facet it rests on).
"""

from dataclasses import dataclass, replace
from typing import Iterable, Sequence

import numpy as np

from .errors import InvalidArgumentError, UnknownPoseError
from .orientation import DOWN, rest_rotation, yaw_about_vertical
from .stable_poses import StablePose
from .symmetry import PoseClasses, SymmetryGroup, match_pose, wrap_yaw
from .transition_graph import UNREACHABLE

__all__ = ['TargetCheck', 'equivalent_yaws', 'equivalent_yaw', 'check_target', 'class_lengths']


@dataclass(frozen=True)
class TargetCheck:
    """A measured orientation against a target (pose, yaw), up to the part's symmetry."""

    in_pose: bool          # resting on a pose of the target's class within the tilt tolerance
    at_target: bool        # in_pose and within the yaw tolerance (or its yaw is free)
    pose_id: int           # the pose of the target's class nearest the measured down direction
    tilt: float            # [rad] from that pose's normal
    yaw_error: float       # [rad] measured minus target yaw on it, smallest over the symmetry
    yaw_free: bool         # a continuous symmetry axis is vertical: any yaw is the target


def _pose_normal(poses, pose_id):
    for pose in poses:
        if pose.id == pose_id:
            return np.asarray(pose.normal, dtype=np.float64)
    raise UnknownPoseError(f'no stable pose with id {pose_id!r}; the poses are '
                           f'{sorted(p.id for p in poses)}')


def _onto(group: SymmetryGroup, target_normal, normal) -> np.ndarray:
    """Return the indices of the symmetries g with g^T n_target = n (within the group's angle)."""
    images = np.einsum('kji,j->ki', group.rotations, target_normal)   # g^T n_target
    return np.flatnonzero(images @ normal >= np.cos(group.angle_tolerance))


def equivalent_yaws(group: SymmetryGroup, poses: Sequence[StablePose], target_pose: int,
                    target_yaw: float, pose_id: int) -> np.ndarray:
    """
    Return the yaws y [rad] (as in rest_rotation) at which pose ``pose_id`` is the target.

    Sorted, distinct; empty when the pose is not in the target's class.
    """
    target_normal = _pose_normal(poses, target_pose)
    normal = _pose_normal(poses, pose_id)
    target = rest_rotation(target_normal, target_yaw)
    yaws = sorted(wrap_yaw(yaw_about_vertical(target @ group.rotations[k], normal))
                  for k in _onto(group, target_normal, normal))
    distinct = []
    for yaw in yaws:
        if not distinct or abs(wrap_yaw(yaw - distinct[-1])) > group.angle_tolerance:
            distinct.append(yaw)
    if len(distinct) > 1 and abs(wrap_yaw(distinct[0] - distinct[-1])) <= group.angle_tolerance:
        distinct.pop()
    return np.array(distinct, dtype=np.float64)


def equivalent_yaw(group: SymmetryGroup, poses: Sequence[StablePose], target_pose: int,
                   target_yaw: float, pose_id: int, near_yaw: float) -> float:
    """
    Return the yaw [rad] on pose ``pose_id`` equivalent to the target nearest ``near_yaw``.

    ``near_yaw`` itself when a continuous axis is vertical on that pose. Raises
    InvalidArgumentError when the pose is not in the target's class.
    """
    yaws = equivalent_yaws(group, poses, target_pose, target_yaw, pose_id)
    if not len(yaws):
        raise InvalidArgumentError(f'pose {pose_id} is not equivalent to the target pose '
                                   f'{target_pose} under the part\'s symmetry {group.name}')
    if group.yaw_free(_pose_normal(poses, pose_id)):
        return float(near_yaw)
    offsets = [abs(wrap_yaw(yaw - near_yaw)) for yaw in yaws]
    return float(yaws[int(np.argmin(offsets))])


def check_target(group: SymmetryGroup, poses: Sequence[StablePose], rotation,
                 target_pose: int, target_yaw: float, tilt_tolerance: float,
                 yaw_tolerance: float) -> TargetCheck:
    """
    Check whether ``rotation`` is on a pose of the target's class at the target yaw.

    Whether the measured ``rotation`` rests on a pose of the target's class and is at the target
    yaw, up to the symmetry.

    The facet is the class member nearest the measured down direction; the yaw error is
    match_pose's over the symmetries that carry the target onto that facet only (match_pose
    alone takes the g nearest overall, which at a large yaw error can be another facet of
    the class, tilted by less than the yaw error is large).
    """
    measured = np.asarray(rotation, dtype=np.float64)
    target_normal = _pose_normal(poses, target_pose)
    down = measured.T @ DOWN
    members = [pose for pose in poses if len(_onto(group, target_normal, pose.normal))]
    cosines = np.array([pose.normal @ down for pose in members])
    nearest = members[int(np.argmax(cosines))]
    coset = replace(group, rotations=group.rotations[_onto(group, target_normal,
                                                           nearest.normal)])
    match = match_pose(coset, poses, measured, target_pose, target_yaw,
                       tilt_tolerance=tilt_tolerance, yaw_tolerance=yaw_tolerance)
    in_pose = match.tilt <= tilt_tolerance
    return TargetCheck(in_pose=bool(in_pose), at_target=bool(in_pose and match.equivalent),
                       pose_id=int(nearest.id), tilt=float(match.tilt),
                       yaw_error=float(match.yaw_error), yaw_free=bool(match.yaw_free))


def class_lengths(lengths, classes: PoseClasses, excluded: Iterable[int] = ()) -> np.ndarray:
    """
    Return the fewest grasps (m, m) int from each pose to each pose's class.

    Column j: the fewest grasps (``lengths``, UNREACHABLE: none) from each pose to any pose of j's
    class but those ``excluded`` (transient poses: never a goal); 0 from within the class. The
    columns of excluded poses are kept.
    """
    lengths = np.asarray(lengths)
    excluded = set(int(k) for k in excluded)
    result = np.array(lengths, copy=True)
    never = np.iinfo(lengths.dtype).max
    for members in classes.classes:
        usable = [k for k in members if k not in excluded]
        if len(usable) < 2:
            continue
        block = lengths[:, usable]
        fewest = np.where(block == UNREACHABLE, never, block).min(axis=1)
        result[:, usable] = np.where(fewest == never, UNREACHABLE, fewest)[:, None]
    return result
