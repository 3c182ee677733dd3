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

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .part_model import PartModel

__all__ = ['OpenJaws', 'jaws_come_down', 'pad_seats', 'surface_points']

SPACING_OF_REACH = 0.25   # sample spacing as a fraction of the pad's half size
_POINTS = {}              # (id(part), spacing) -> (part, (points, KD-tree))


def surface_points(part: PartModel, spacing: float) -> np.ndarray:
    """
    Return (k, 3) points of the part's surface, every point of it within ``spacing`` of one.

    Each triangle a, b, c gets the grid a + (i / k1)(b - a) + (j / k2)(c - a) with
    i / k1 + j / k2 <= 1 and k1, k2 the sides ab, ac over ``spacing`` (rounded up), plus points
    ``spacing`` apart along bc: the grid's cells are parallelograms of sides at most
    ``spacing`` (a long thin triangle, a tessellated cylinder's, gets a row, not k^2 points).
    Cached per part and spacing (a part model is immutable).
    """
    return _surface(part, spacing)[0]


def _surface(part, spacing):
    """Return (points, their KD-tree) of surface_points, cached."""
    key = (id(part), float(spacing))
    cached = _POINTS.get(key)
    if cached is not None and cached[0] is part:
        return cached[1]
    corners = part.vertices[part.triangles]                       # (n, 3, 3)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    steps_b = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / spacing - 1e-9)).astype(int)
    steps_c = np.maximum(1, np.ceil(np.linalg.norm(c - a, axis=1) / spacing - 1e-9)).astype(int)
    steps_bc = np.maximum(1, np.ceil(np.linalg.norm(c - b, axis=1) / spacing - 1e-9)).astype(int)
    chunks = [part.vertices]
    for k1, k2 in set(zip(steps_b.tolist(), steps_c.tolist())):
        if k1 == 1 and k2 == 1:
            continue
        i, j = np.meshgrid(np.arange(k1 + 1), np.arange(k2 + 1), indexing='ij')
        keep = i * k2 + j * k1 <= k1 * k2
        u, v = i[keep] / k1, j[keep] / k2
        chosen = (steps_b == k1) & (steps_c == k2)
        grid = a[chosen][:, None] + u[None, :, None] * (b - a)[chosen][:, None] + \
            v[None, :, None] * (c - a)[chosen][:, None]
        chunks.append(grid.reshape(-1, 3))
    for k in np.unique(steps_bc[steps_bc > 1]):
        chosen = steps_bc == k
        t = np.arange(1, k) / k
        chunks.append((b[chosen][:, None] + t[None, :, None] * (c - b)[chosen][:, None])
                      .reshape(-1, 3))
    points = np.vstack(chunks)
    points.setflags(write=False)
    tree = cKDTree(points)
    if len(_POINTS) > 64:
        _POINTS.clear()
    _POINTS[key] = (part, (points, tree))
    return points, tree


def pad_seats(part: PartModel, contact, toward_pad, up, face_normal, half_size: float,
              depth: float, tolerance: float, square: bool = True) -> bool:
    """
    Tell whether a pad seats at ``contact`` on the face of outward ``face_normal``.

    (Module docstring.) ``toward_pad``: unit vector from the part towards the pad along the
    grasp axis; ``up``: the vertical in the part frame (orthogonal to it); lengths in part
    units.
    """
    # Plain floats for the few 3-vectors: numpy's cross and outer cost more than the query
    # (the pad choice calls this some 10^4 times on a sample part).
    dx, dy, dz = (float(x) for x in toward_pad)
    vx, vy, vz = (float(x) for x in up)
    nx, ny, nz = (float(x) for x in face_normal)
    ax, ay, az = dy * vz - dz * vy, dz * vx - dx * vz, dx * vy - dy * vx    # across = d x up
    facing = nx * dx + ny * dy + nz * dz
    spread = abs(nx * vx + ny * vy + nz * vz) + abs(nx * ax + ny * ay + nz * az) if square else \
        float(np.sqrt(max(0.0, 1.0 - facing * facing)))
    allowed = half_size * spread / facing if facing > 1e-9 else 0.0
    spacing = SPACING_OF_REACH * half_size
    points, tree = _surface(part, spacing)
    # A face running out from the contact plane (a flange's side) shows in the slab only
    # where its points are: two spacings deep at least, however thin the pad.
    depth = max(depth, 2.0 * spacing)
    # Only points the footprint's slab can hold: within its corner's reach of the contact.
    reach = float(np.sqrt(2.0 * half_size ** 2 + (allowed + depth) ** 2))
    centre = np.array([float(x) for x in contact])
    near = tree.query_ball_point(centre, reach)
    if not near:
        return True
    # Each point's height towards the pad, and its offsets up and across the pad's face.
    frame = np.array([[dx, vx, ax], [dy, vy, ay], [dz, vz, az]])
    heights, ups, acrosses = ((points[near] - centre) @ frame).T
    front = (heights > allowed + tolerance) & (heights < allowed + depth)
    if not front.any():
        return True
    ups, acrosses = ups[front], acrosses[front]
    if not square:
        return bool((ups * ups + acrosses * acrosses).min() > half_size * half_size)
    return not bool(((np.abs(ups) < half_size) & (np.abs(acrosses) < half_size)).any())


@dataclass(frozen=True)
class OpenJaws:
    """
    The open jaws as they come down beside a grasp, in the part's length unit.

    Each pad hangs ``clearance`` beyond its contact along the grasp axis (the jaws open that
    far past the part before they close), ``pad_half_size`` about the axis up, down and across
    and ``pad_thickness`` thick; its finger stands behind it, ``finger_half_width`` across,
    ``finger_thickness`` thick, its lower end ``finger_lowest`` above the axis.
    """

    clearance: float
    pad_half_size: float
    pad_thickness: float
    finger_half_width: float
    finger_thickness: float
    finger_lowest: float


def jaws_come_down(part: PartModel, contact, toward_pad, up, jaws: OpenJaws,
                   tolerance: float) -> bool:
    """
    Tell whether the open pad and finger of one jaw come down beside ``contact`` untouched.

    Lowered vertically (``up``, the part frame's vertical at the grasp) to the grasp height,
    the open pad sweeps the column over its footprint at ``jaws.clearance`` to ``clearance +
    pad_thickness`` from the contact towards it (``toward_pad``), from its lower edge up; the
    finger the column behind it, from its lower end up. A point of the part's surface in
    either (more than ``tolerance`` inside) is material the jaw would land on: on the
    differential's bevel pinion lying on its teeth, a grasp across its 8 mm stub shaft put the
    open pads over the gear beside the shaft, and the jaws closed on air in 9 of 9 PyBullet
    trials with 4, 6 and 9 mm pads. Material between the contact and the open pad is the pad's
    seating (pad_seats), not its descent.
    """
    dx, dy, dz = (float(x) for x in toward_pad)
    vx, vy, vz = (float(x) for x in up)
    ax, ay, az = dy * vz - dz * vy, dz * vx - dx * vz, dx * vy - dy * vx    # across = d x up
    near_face = jaws.clearance + tolerance
    behind_pad = jaws.clearance + jaws.pad_thickness
    far_face = behind_pad + jaws.finger_thickness - tolerance
    points, tree = _surface(part, SPACING_OF_REACH * jaws.pad_half_size)
    centre = np.array([float(x) for x in contact])
    # The ball about the columns' box, from the lower of the pad's edge and the finger's end
    # up to the part's top (its highest vertex above the contact), holds every point that can
    # be in them.
    vertical = np.array([vx, vy, vz])
    top = float(np.max((part.vertices - centre) @ vertical))
    bottom = min(-jaws.pad_half_size, jaws.finger_lowest)
    if top <= bottom:
        return True
    half_width = max(jaws.pad_half_size, jaws.finger_half_width)
    middle = 0.5 * (near_face + far_face)
    radius = float(np.sqrt((0.5 * (far_face - near_face)) ** 2 + half_width ** 2 +
                           (0.5 * (top - bottom)) ** 2))
    near = tree.query_ball_point(centre + middle * np.array([dx, dy, dz]) +
                                 0.5 * (top + bottom) * vertical, radius)
    if not near:
        return True
    frame = np.array([[dx, vx, ax], [dy, vy, ay], [dz, vz, az]])
    heights, ups, acrosses = ((points[near] - centre) @ frame).T
    spans = np.abs(acrosses)
    pad = (heights > near_face) & (heights < behind_pad) & \
        (spans < jaws.pad_half_size - tolerance) & (ups > -jaws.pad_half_size + tolerance)
    finger = (heights >= behind_pad) & (heights < far_face) & \
        (spans < jaws.finger_half_width - tolerance) & (ups > jaws.finger_lowest + tolerance)
    return not bool(pad.any() or finger.any())
