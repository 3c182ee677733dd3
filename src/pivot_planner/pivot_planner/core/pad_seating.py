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
Whether a flat fingertip pad seats on the part at a contact (nothing else of the part in its way).

A pad is a flat plate on its bearing, its face normal to the grasp axis. Pressed on the part at
a contact c with the axis direction d pointing from the part towards the pad, it occupies the
slab 0 < (x - c) . d < ``depth`` (its thickness) over its footprint about the axis line: a
square of half side ``half_size`` with two sides vertical (``up``, as it hangs at rest on its
bearing before it closes; gripper.yaml's least axis height assumes the same), or a disc of
that radius for a round pad. It **seats** when the pad, closing, meets the contact's own face
first: no point of the part's surface in its footprint lies further towards it than the
contact face's plane does there (by more than ``tolerance``, within ``depth``). On a face
normal to the axis that plane is the contact plane; on an inclined one (a cone, a tooth's
flank) the pad meets the face at its edge, up to half_size (|up . n| + |across . n|) / (d . n)
in front, as the planner's friction model already has it (an inclined face needs friction).
Faces that fall away behind (a convex edge the pad overhangs) are no obstacle; material
standing in front (the gear under a pinion's stub shaft, a flange beside a stem, the floor of
a notch) is.

The surface is represented by points at most ``spacing`` apart on every triangle
(``surface_points``, cached per part and spacing), so the test is a vectorised point query: a
point within ``tolerance`` of the allowed plane counts as on it. An obstacle thinner than the
spacing (a sliver between two grid points) can be missed; at
the cell's spacing (a quarter of the pads' half size, 1.5 mm for 12 mm pads) no feature a pad
could seat against is. The footprint turned any way (a disc of half the diagonal) left the
L-bracket lying flat no transfer with 9 and 12 mm pads, where the cell fed it by transfers.
The concave-edge test of GripperLimits.pad_clearance sees only sharp concave edges, not a
filleted or tessellated one (the pinion's shaft meets its gear through small facets, each edge
nearly flat), and costs minutes on such a mesh.
"""

from typing import Optional

import numpy as np

from .grasp_plane import Grasp, GraspFamily, GraspInterval, GripperLimits
from .part_model import PartModel
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['pad_seats', 'surface_points', 'seated_grasp', 'grasp_seats', 'SEAT_SAMPLES']

SPACING_OF_REACH = 0.25   # sample spacing as a fraction of the pad's half size
_POINTS = {}              # (id(part), spacing) -> (part, points)


def surface_points(part: PartModel, spacing: float) -> np.ndarray:
    """
    Return (k, 3) points of the part's surface, every point of it within ``spacing`` of one.

    Each triangle's barycentric grid of k = ceil(longest side / spacing) steps (its corners
    when k = 1): the grid's small triangles have sides of at most ``spacing``. Cached per part
    and spacing (a part model is immutable).
    """
    key = (id(part), float(spacing))
    cached = _POINTS.get(key)
    if cached is not None and cached[0] is part:
        return cached[1]
    corners = part.vertices[part.triangles]                       # (n, 3, 3)
    sides = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    steps = np.maximum(1, np.ceil(sides / spacing - 1e-9)).astype(int)
    chunks = [part.vertices]
    for k in np.unique(steps[steps > 1]):
        i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing='ij')
        keep = i + j <= k
        u, v = i[keep] / k, j[keep] / k                            # (g,)
        chosen = corners[steps == k]                               # (t, 3, 3)
        grid = chosen[:, None, 0] + u[None, :, None] * (chosen[:, None, 1] - chosen[:, None, 0]) \
            + v[None, :, None] * (chosen[:, None, 2] - chosen[:, None, 0])
        chunks.append(grid.reshape(-1, 3))
    points = np.vstack(chunks)
    points.setflags(write=False)
    if len(_POINTS) > 64:
        _POINTS.clear()
    _POINTS[key] = (part, points)
    return points


def pad_seats(part: PartModel, contact, toward_pad, up, face_normal, half_size: float,
              depth: float, tolerance: float, square: bool = True) -> bool:
    """
    Tell whether a pad seats at ``contact`` on the face of outward ``face_normal``.

    (Module docstring.) ``toward_pad``: unit vector from the part towards the pad along the
    grasp axis; ``up``: the vertical in the part frame (orthogonal to it); lengths in part
    units.
    """
    d = np.asarray(toward_pad, dtype=np.float64)
    vertical = np.asarray(up, dtype=np.float64)
    across = np.cross(d, vertical)
    n = np.asarray(face_normal, dtype=np.float64)
    facing = float(n @ d)
    spread = abs(float(n @ vertical)) + abs(float(n @ across)) if square else \
        float(np.sqrt(max(0.0, 1.0 - facing * facing)))
    allowed = half_size * spread / facing if facing > 1e-9 else 0.0
    spacing = SPACING_OF_REACH * half_size
    points = surface_points(part, spacing)
    # A face running out from the contact plane (a flange's side) shows in the slab only
    # where its points are: two spacings deep at least, however thin the pad.
    depth = max(depth, 2.0 * spacing)
    offsets = points - np.asarray(contact, dtype=np.float64)
    heights = offsets @ d
    front = (heights > allowed + tolerance) & (heights < allowed + depth)
    if not front.any():
        return True
    lateral = offsets[front] - np.outer(heights[front], d)
    if not square:
        return bool(np.einsum('ij,ij->i', lateral, lateral).min() > half_size * half_size)
    inside = (np.abs(lateral @ vertical) < half_size) & (np.abs(lateral @ across) < half_size)
    return not bool(inside.any())


SEAT_SAMPLES = 24   # at most this many hang distances tried per axis direction for seated pads


def seated_grasp(part: PartModel, family: GraspFamily, limits: GripperLimits, up,
                 tolerances: Tolerances = DEFAULT_TOLERANCES) -> Optional[Grasp]:
    """
    Return the family's best grasp on which both pads seat, or None.

    ``up``: the vertical in the part frame while the jaws close (-s of the start pose); the
    pads' size, shape and thickness from ``limits`` (pad_half_size, pad_square, pad_depth).

    Hang distances on a grid over its accessible intervals (a quarter of the pads' half
    size apart, at most SEAT_SAMPLES); of the seated ones, those of least friction (tied within
    friction_tie), and of their runs of neighbouring grid points the longest (the higher of
    equal ones); the grasp is at the run's middle point, its interval the run.
    """
    if not family.accessible:
        return None
    bounds = family.interval_bounds
    low, high = max(float(bounds[0, 0]), 0.0), float(bounds[-1, 1])
    if high <= low:
        return None
    step = max(SPACING_OF_REACH * limits.pad_half_size, (high - low) / SEAT_SAMPLES)
    grid = low + step * (np.arange(int(np.ceil((high - low) / step))) + 0.5)
    where = np.searchsorted(bounds[:, 1], grid)
    inside = (where < len(bounds))
    inside[inside] = grid[inside] >= bounds[where[inside], 0]
    tolerance = tolerances.coplanar_distance * part.size
    mu = family.interval_mu
    least = float(mu.min())
    tie = tolerances.friction_tie * max(1.0, least)
    tier = np.full(len(grid), np.inf)
    for k in np.flatnonzero(inside):
        if _pads_seat(part, family, float(grid[k]), family.interval_faces[where[k]], limits,
                      up, tolerance):
            value = float(mu[where[k]])
            tier[k] = least if value <= least + tie else value
    best = float(tier.min())
    if not np.isfinite(best):
        return None
    chosen = None     # (length, last index) of the longest run of the best tier, higher on ties
    run = 0
    for k in range(len(grid)):
        run = run + 1 if tier[k] == best else 0
        if run and (chosen is None or run >= chosen[0]):
            chosen = (run, k)
    run, last = chosen
    first = last - run + 1
    middle = (first + last) // 2 if run % 2 else (first + last + 1) // 2
    hang = float(grid[middle])
    interval = int(where[middle])
    positive, negative = family.contacts_at(hang)
    faces = family.interval_faces[interval]
    required = float(mu[interval])
    return Grasp(contact_positive=positive, contact_negative=negative, axis=family.axis,
                 configuration=family.configuration, hang_distance=hang,
                 interval=GraspInterval(float(grid[first] - 0.5 * step),
                                        float(grid[last] + 0.5 * step), int(faces[0]),
                                        int(faces[1]), required),
                 required_mu=required)


def grasp_seats(part: PartModel, grasp: Grasp, limits: GripperLimits, up,
                tolerances: Tolerances = DEFAULT_TOLERANCES) -> bool:
    """Tell whether both pads seat on ``grasp`` (on its interval's faces), ``up`` vertical."""
    depth = max(limits.pad_depth if limits.pad_depth is not None else 0.0,
                2.0 * tolerances.coplanar_distance * part.size)
    normals = part.face_normals
    interval = grasp.interval
    return all(pad_seats(part, contact, toward, up, normals[int(face)], limits.pad_half_size,
                         depth, tolerances.coplanar_distance * part.size, limits.pad_square)
               for contact, toward, face in (
                   (grasp.contact_positive, grasp.axis, interval.face_positive),
                   (grasp.contact_negative, -grasp.axis, interval.face_negative)))


def _pads_seat(part, family, hang, faces, limits, up, tolerance):
    """Tell whether both pads seat on the family's grasp at ``hang`` on ``faces`` (+, -)."""
    positive, negative = family.contacts_at(hang)
    depth = max(limits.pad_depth if limits.pad_depth is not None else 0.0, 2.0 * tolerance)
    normals = part.face_normals
    return all(pad_seats(part, contact, toward, up, normals[int(face)], limits.pad_half_size,
                         depth, tolerance, limits.pad_square)
               for contact, toward, face in ((positive, family.axis, faces[0]),
                                             (negative, -family.axis, faces[1])))
