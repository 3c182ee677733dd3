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
Transfer grasps: pick a part resting on a stable pose and set it down on the same pose.

A transfer (a part that already rests on its goal pose, or one that must only turn about the
vertical to its goal yaw) is the pivot grasp with s = f: any axis direction a orthogonal to s,
horizontal in the resting pose, and the axis line L_lambda(t) = c + t a - lambda s straight
above the COG (Eq. 2 with q = s). The contacts, the friction each needs, the jaws' opening and
the axis height above the table come from ``grasp_family`` under the same ``GripperLimits`` as
every pivot grasp, so no transfer puts its axis below the pads' reach.

Which transfer grasp, physically. Lifted on any of them the part hangs in equilibrium in its
resting orientation (the COG is already straight below the axis), and the wrist turns it
about the vertical. What turns it about the axis is the axis's error: an axis a distance e
off the vertical through the COG (pose estimate, jaw placement) leaves the part hanging
turned by atan(e / lambda), and a bearing friction torque tau by up to asin(tau / (m g
lambda)). Both shrink as lambda grows; at lambda -> 0 the hang is neutral (the part may end
turned any way about the axis) and below the COG it is unstable (the part flips). So a
transfer wants the COG as far below the axis as the contacts allow, not lambda ~ 0: the
caller's ``limits.min_hang_distance`` keeps the neutral hangs out. Among the grasps whose
contacts hold at ``mu`` the choice is, in this order:
  1. the least required friction (tied within tolerances.friction_tie): a flat pad seats
     on a face normal to the axis; on a face inclined to it the pad touches at an edge and
     the contact slips first;
  2. the largest hang distance lambda, each direction's grasp taken, as optimal_grasp
     does, at the middle of its longest least-friction lambda-run (half the run is the
     tolerance for an axis misplaced along s either way);
  3. the least jaw opening.
With the pads' size in the limits (gripper.transfer_grasp_limits) a grasp counts only where
both pads seat (core.pad_seating): of hang distances on a grid over the family, the seated
ones of least friction, at the middle of their longest run.
The axis directions tried are the horizontal normals of the part's vertical faces (a pair of
parallel vertical faces needs no friction at all) and every ``1 / directions`` of a half turn
(a and -a give the same line).
"""

from dataclasses import replace
from typing import List

import numpy as np

from .errors import InvalidArgumentError, NoTransferGraspError
from .grasp_plane import NO_LIMITS, Grasp, GripperLimits, grasp_family
from .jaw_access import best_grasp_where, hang_grid, jaws_clear
from .pad_seating import pad_seats
from .part_model import PartModel
from .stable_poses import StablePose
from .tolerances import DEFAULT_TOLERANCES, Tolerances
from .transition_graph import check_mu

__all__ = ['transfer_grasp', 'transfer_grasps', 'transfer_axis_directions', 'transfer_limits',
           'transfer_reachable', 'has_transfer_grasp', 'transfer_problem']

DEFAULT_DIRECTIONS = 36     # uniform axis directions over a half turn (every 5 deg)
VERTICAL_FACE_SINE = 1e-6   # a face whose normal is this close to horizontal is vertical


def transfer_limits(limits: GripperLimits, neutral_hang: float) -> GripperLimits:
    """
    Return the limits of a transfer grasp from a gripper's pivot-grasp ``limits``.

    The same reach (opening, fingertips, least axis height), but the COG need only hang
    ``neutral_hang`` below the axis (nearer, the part hangs neutrally and could end turned any
    way about it) and no start lever: a transfer turns the part about no axis, so the pivot's
    least hang (gravity turning the part against the bearing) does not apply; the largest hang
    is still preferred (transfer_grasp's ranking). In the limits' length unit.
    """
    return replace(limits, min_hang_distance=neutral_hang, min_start_lever=None)


def transfer_reachable(part: PartModel, poses, lengths, mu: float, limits: GripperLimits,
                       classes=None):
    """
    Mark unreachable the poses in the target that no transfer grasp can move to the output.

    ``lengths`` (m,) fewest pivot grasps from each pose to the target (UNREACHABLE = -1) with
    the poses already in the target (0 grasps) that no transfer grasp under ``limits``
    (transfer_limits) can move to the output marked unreachable: such a part is not fed.
    ``classes`` (core.symmetry.PoseClasses): one pose of each class is tried for all of them
    (a symmetry carries its transfer grasps onto the others'; a round coupling's 48 rim poses
    cost one).
    """
    lengths = np.array(lengths, copy=True)
    held = {}    # class (or pose) -> whether a transfer grasp holds there
    for pose_id in np.flatnonzero(lengths == 0):
        key = int(pose_id) if classes is None else classes.class_of[int(pose_id)]
        if key not in held:
            held[key] = has_transfer_grasp(part, poses[pose_id], mu, limits)
        if not held[key]:
            lengths[pose_id] = -1
    return lengths


def has_transfer_grasp(part: PartModel, pose, mu: float, limits: GripperLimits,
                       directions: int = DEFAULT_DIRECTIONS, method: str = 'auto',
                       tolerances: Tolerances = DEFAULT_TOLERANCES) -> bool:
    """
    Tell whether a transfer grasp under ``limits`` takes ``pose`` to the output.

    ``limits``: the transfer grasps' limits (transfer_limits). The same grasps as
    transfer_grasps, but it stops at the first that holds at ``mu``: with seated pads the pad
    choice asks this of every pose in the target for every pad, and most of its time went to
    the seating of grasps it then did not need (a sample part's first plan, 1.4 s).
    """
    mu = check_mu(mu)
    tolerance = tolerances.coplanar_distance * part.size
    for family in _families(part, pose, limits, directions, method, tolerances):
        if limits.pad_half_size is None:
            grasp = family.optimal_grasp(tolerances)
            if grasp is not None and grasp.hang_distance > 0.0 and grasp.required_mu <= mu:
                return True
            continue
        grid = hang_grid(family, limits.pad_half_size)
        if grid is None:
            continue
        hangs, where, inside, _ = grid
        for k in np.flatnonzero(inside):
            if float(family.interval_mu[where[k]]) <= mu and _pads_seat(
                    part, family, float(hangs[k]), family.interval_faces[where[k]], limits,
                    tolerance):
                return True
    return False


def transfer_problem(part: PartModel, pose, mu: float, limits: GripperLimits):
    """
    Return why no transfer grasp under ``limits`` takes ``pose`` to the output, or None.

    The friction or the limit that rules every one out, as transfer_grasp's
    NoTransferGraspError says after its "no transfer grasp in pose i: ".
    """
    return _best_transfer(part, pose, check_mu(mu), limits, DEFAULT_DIRECTIONS, 'auto',
                          DEFAULT_TOLERANCES)[1]


def transfer_axis_directions(part: PartModel, normal, directions: int = DEFAULT_DIRECTIONS,
                             tolerances: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """
    Return (k, 3) unit axis directions orthogonal to ``normal`` (the resting pose's s).

    One per line direction: the normals of the ``directions`` largest vertical faces (a
    tessellated gear has hundreds: its teeth's flanks), then ``directions`` uniform ones.
    """
    if isinstance(directions, bool) or not isinstance(directions, (int, np.integer)) or \
            directions < 1:
        raise InvalidArgumentError(f'directions must be a positive integer, got {directions!r}')
    s = np.asarray(normal, dtype=np.float64)
    helper = np.eye(3)[int(np.argmin(np.abs(s)))]
    u = np.cross(s, helper)
    u /= np.linalg.norm(u)
    v = np.cross(s, u)
    normals = np.asarray(part.face_normals, dtype=np.float64)
    corners = part.vertices[part.triangles]
    areas = np.zeros(len(normals))
    np.add.at(areas, part.triangle_face, np.linalg.norm(np.cross(
        corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1))
    upright = np.flatnonzero(np.abs(normals @ s) < VERTICAL_FACE_SINE)
    vertical = normals[upright[np.argsort(-areas[upright], kind='stable')][:directions]]
    angles = list(np.arctan2(vertical @ v, vertical @ u) % np.pi)
    angles += list(np.arange(directions) * (np.pi / directions))
    kept: List[float] = []
    for angle in angles:   # one per line direction, in order: the face normals first
        if all(abs(np.remainder(angle - other + 0.5 * np.pi, np.pi) - 0.5 * np.pi) >
               tolerances.parallel_sine for other in kept):
            kept.append(float(angle))
    kept = np.asarray(kept)
    axes = np.outer(np.cos(kept), u) + np.outer(np.sin(kept), v)
    # Exactly orthogonal to s and of unit length (grasp_family checks both).
    axes -= np.outer(axes @ s, s)
    return axes / np.linalg.norm(axes, axis=1, keepdims=True)


def transfer_grasps(part: PartModel, pose: StablePose, limits: GripperLimits = NO_LIMITS,
                    directions: int = DEFAULT_DIRECTIONS, method: str = 'auto',
                    tolerances: Tolerances = DEFAULT_TOLERANCES) -> List[Grasp]:
    """
    Return every direction's transfer grasp on ``pose`` under ``limits``, best first.

    Whatever friction it needs, best first by the module's order; empty when no horizontal axis
    has one.
    """
    found = []
    for family in _families(part, pose, limits, directions, method, tolerances):
        grasp = family.optimal_grasp(tolerances) if limits.pad_half_size is None else \
            _seated_grasp(part, family, limits, tolerances)
        if grasp is not None and grasp.hang_distance > 0.0:
            found.append(grasp)
    return _ranked(found, tolerances)


def _families(part, pose, limits, directions, method, tolerances):
    """Yield the grasp family of each transfer axis direction on ``pose`` (q = s)."""
    s = np.asarray(pose.normal, dtype=np.float64)
    for axis in transfer_axis_directions(part, s, directions, tolerances):
        yield grasp_family(part, s, s, limits=limits, start_com_height=pose.com_height,
                           method=method, tolerances=tolerances, axis=axis)


def _seated_grasp(part, family, limits, tolerances):
    """
    Return the family's best grasp on which both pads seat and the open jaws come down.

    core.jaw_access.best_grasp_where with core.pad_seating's tests; None if no hang has both.
    """
    tolerance = tolerances.coplanar_distance * part.size
    return best_grasp_where(family, limits.pad_half_size,
                            lambda hang, faces: _pads_seat(part, family, hang, faces, limits,
                                                           tolerance), tolerances)


def _pads_seat(part, family, hang, faces, limits, tolerance):
    """Tell whether both pads seat on the family's grasp at ``hang`` on ``faces`` (+, -)."""
    positive, negative = family.contacts_at(hang)
    depth = max(limits.pad_depth if limits.pad_depth is not None else 0.0, 2.0 * tolerance)
    up = -family.configuration      # a transfer: q = s, the resting pose's down direction
    if limits.open_jaws is not None and not jaws_clear(part, positive, negative, family.axis,
                                                       up, limits.open_jaws, tolerance):
        return False
    normals = part.face_normals
    return all(pad_seats(part, contact, toward, up, normals[int(face)], limits.pad_half_size,
                         depth, tolerance, limits.pad_square)
               for contact, toward, face in ((positive, family.axis, faces[0]),
                                             (negative, -family.axis, faces[1])))


def transfer_grasp(part: PartModel, pose: StablePose, mu: float,
                   limits: GripperLimits = NO_LIMITS, directions: int = DEFAULT_DIRECTIONS,
                   method: str = 'auto', tolerances: Tolerances = DEFAULT_TOLERANCES) -> Grasp:
    """
    Return the best transfer grasp on ``pose`` whose contacts hold at friction ``mu``.

    Returns a Grasp with configuration = pose.normal (the part keeps its pose). Raises
    NoTransferGraspError naming the limit (or the friction) that rules every one out.
    """
    grasp, problem = _best_transfer(part, pose, check_mu(mu), limits, directions, method,
                                    tolerances)
    if grasp is None:
        raise NoTransferGraspError(f'no transfer grasp in pose {pose.id}: {problem}')
    return grasp


def _best_transfer(part, pose, mu, limits, directions, method, tolerances):
    """Return (the best transfer grasp holding at ``mu``, None) or (None, why none does)."""
    found = transfer_grasps(part, pose, limits, directions, method, tolerances)
    holding = [grasp for grasp in found if grasp.required_mu <= mu]
    if holding:
        return _ranked(holding, tolerances)[0], None
    return None, _why_none(part, pose, mu, limits, found, directions, method, tolerances)


def _ranked(grasps, tolerances):
    """
    Return the sort key of the module's order.

    Least friction (tied), then the largest lambda, then the least opening.
    """
    if not grasps:
        return []
    least = min(grasp.required_mu for grasp in grasps)
    tie = tolerances.friction_tie * max(1.0, least) if np.isfinite(least) else 0.0

    def key(grasp):
        tied = grasp.required_mu <= least + tie
        opening = float(np.linalg.norm(grasp.contact_positive - grasp.contact_negative))
        return (not tied, grasp.required_mu if not tied else least, -grasp.hang_distance,
                opening)

    return sorted(grasps, key=key)


def _why_none(part, pose, mu, limits, found, directions, method, tolerances):
    """
    Return the reason no transfer grasp holds.

    Friction, or the first limit whose removal would give one.
    """
    if found:
        return (f'every horizontal axis needs friction >= {found[0].required_mu:.3g}, more '
                f'than mu = {mu:.3g}')
    height = float(pose.com_height + np.max((part.vertices - part.com) @ -pose.normal))
    if limits.min_axis_height is not None and height <= limits.min_axis_height:
        return (f'the part is {height:.4g} high, not above the least axis height '
                f'{limits.min_axis_height:.4g} (the pads would touch the table)')
    relaxed = {'max_opening': 'the jaws\' largest opening {:.4g}',
               'fingertip_radius': 'the fingertip radius {:.4g} (contacts too near an edge)',
               'min_axis_height': 'the least axis height {:.4g} (the pads would touch the '
                                  'table)',
               'min_hang_distance': 'the least hang distance {:.4g} of the COG below the axis',
               'pad_half_size': 'the pads\' size {:.4g} x 2 (the part stands in front of a '
                                'pad: it would not seat)'}
    for name, text in relaxed.items():
        value = getattr(limits, name)
        if value is None:
            continue
        looser = replace(limits, **{name: None})
        if transfer_grasps(part, pose, looser, directions, method, tolerances):
            return 'every one is ruled out by ' + text.format(value)
    return 'no horizontal line above the COG meets the part from both sides'
