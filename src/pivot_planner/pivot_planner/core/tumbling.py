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
Quasi-static tumbling on the Gauss map of the convex hull, and exact pose probabilities.

A configuration q is the gravity direction in the part frame with the part just touching the
table (unit vector, part frame). The COG height is h(q) = max over hull vertices v of
(v - c) . q, and quasi-static dissipative motion is the steepest descent of h on the sphere
(the minimum-norm element of its subdifferential):

- touching one vertex v, q moves on the great circle away from p_v = (v - c)/|v - c|;
- touching an edge (v, w), q slides along the edge's arc away from its balance point, which
  happens exactly when the COG projects inside the edge: s(v, w) = (v - c).(v - w) > 0 and
  s(w, v) > 0. Otherwise the part rolls over the edge onto the lone vertex beyond the COG;
- on an unstable facet the part tips over the boundary point of the facet nearest the projected
  COG: across that edge, or about that vertex.

In the gnomonic chart centred on p_v the vertex region of v is a convex polygon and its flow
lines are rays from the origin, so every region splits into angular sectors with one final pose
each. Basins (and so drop probabilities) are exact sums of spherical triangles.

The flow is built on every local minimum of h (every facet with the COG inside it), whether or
not it is one of the poses asked for; a minimum left out (min_margin) or too shallow to keep the
part (transient) is left over the lowest pass out of its well (energy_wells), and its basin
counts for the pose the part rolls on to.
"""

from dataclasses import dataclass
from functools import cached_property
import math
import numbers
import sys
from typing import Dict, List, Optional, Sequence, Tuple

from numba import njit
import numpy as np

from .energy_wells import EnergyWell, merge_wells, well_records
from .errors import InvalidArgumentError, TumblingError
from .orientation import rotation_about
from .part_model import PartModel
from .stable_poses import ConvexHullModel, StablePose, convex_hull, cross3, stable_poses
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['GaussMap', 'Saddle', 'TumblePath', 'ContactFeature', 'gauss_map', 'tumble',
           'pose_probabilities', 'settled_pose', 'spherical_triangle_area']


@dataclass(frozen=True)
class ContactFeature:
    """
    What touches the table: kind 'vertex' (index,), 'edge' (i, j) or 'facet' (facet,).

    ``configuration`` : (3,) float, where the part entered this contact (part frame).
    """

    kind: str
    index: Tuple[int, ...]
    configuration: np.ndarray


@dataclass(frozen=True)
class TumblePath:
    """The contact features a part passes while tumbling from a configuration to rest."""

    start: np.ndarray
    pose_id: int
    features: Tuple[ContactFeature, ...]

    @property
    def rotation(self) -> np.ndarray:
        """
        Return the tumble as a rotation Q of the part frame, (3, 3) float.

        A part touching the table in orientation R (world <- part) whose gravity direction
        R^T (0, 0, -1) is ``start`` comes to rest in R @ Q.

        Each arc of the path is a turn about a horizontal world axis (rolling over an edge,
        or falling about a vertex in the vertical plane through it and the COG, with no spin
        about the vertical), so the yaw it leaves is known, as in the quasi-static model.
        """
        turn = np.eye(3)
        here = np.asarray(self.start, dtype=np.float64)
        for feature in self.features[1:]:
            there = feature.configuration
            normal = np.cross(here, there)
            size = float(np.linalg.norm(normal))
            if size > 1e-12:
                angle = math.atan2(size, float(here @ there))
                turn = turn @ rotation_about(normal / size, -angle)
            here = there
        return turn


@dataclass(frozen=True)
class Saddle:
    """
    An edge balance point: a saddle of h where the part balances on a hull edge.

    configuration : (3,) float, part frame. ``poses``: where the part ends when it falls off
    the balance point to either side.
    """

    height: float
    configuration: np.ndarray
    edge: Tuple[int, int]
    poses: Tuple[int, int]


@dataclass(frozen=True)
class GaussMap:
    """
    The Gauss map of a part's hull with every vertex region split into final-pose sectors.

    vertices : (h, 3) float      hull corners relative to the COG, part units
    facet_normals : (F, 3) float outward unit normals of the hull facets
    facet_pose : (F,) int        stable pose id of each facet, -1 when not a pose
    facet_final : (F,) int       pose a part put down on the facet ends on
    facet_well : (F,) int        the energy well (index into ``wells``) of each facet, -1 when
                                 the COG does not project inside it
    region_corners[v] : (k,) int facets around vertex v, counter-clockwise about p_v
    region_neighbours[v] : (k,) int  the vertex across the arc from corner k to corner k + 1
    """

    vertices: np.ndarray
    facet_normals: np.ndarray
    facet_vertices: Tuple[np.ndarray, ...]
    facet_pose: np.ndarray
    facet_final: np.ndarray
    region_corners: Tuple[np.ndarray, ...]
    region_neighbours: Tuple[np.ndarray, ...]
    region_frames: np.ndarray               # (h, 3, 3): rows p_v, e1, e2 of the chart
    region_references: np.ndarray           # (h,) chart angle sector angles are relative to
    arc_owner: np.ndarray                   # (A,) per Gauss-map arc: its vertex region,
    arc_vertex: np.ndarray                  # the vertex across it,
    arc_from: np.ndarray                    # and the facets at its two ends
    arc_to: np.ndarray
    sectors: Tuple['_RegionSectors', ...]
    poses: Tuple[StablePose, ...]
    size: float
    saddles: Tuple[Saddle, ...]
    facet_well: np.ndarray = None
    wells: Tuple[EnergyWell, ...] = ()      # every local minimum of h, poses or not
    transient_depth: float = 0.0            # the threshold, a fraction of bounding_radius

    @property
    def m(self) -> int:
        return len(self.poses)

    @property
    def bounding_radius(self) -> float:
        """Return the largest distance of a hull vertex from the COG (part units)."""
        return float(np.linalg.norm(self.vertices, axis=1).max())

    @cached_property
    def pose_wells(self) -> Tuple[EnergyWell, ...]:
        """(m,) the energy well of each stable pose, in pose id order."""
        by_pose = {well.pose_id: well for well in self.wells if well.pose_id >= 0}
        return tuple(by_pose[pose.id] for pose in self.poses)

    @property
    def rolls_into(self) -> np.ndarray:
        """(m,) int: the pose a part resting on each pose ends on (itself unless transient)."""
        return np.array([well.rolls_into for well in self.pose_wells], dtype=int)

    @property
    def transient(self) -> Tuple[int, ...]:
        """
        Return the ids of the transient poses.

        Wells shallower than transient_depth times the bounding radius, whose parts roll on (their
        probability is given to rolls_into).
        """
        return tuple(well.pose_id for well in self.pose_wells if well.transient)

    @property
    def well_depths(self) -> np.ndarray:
        """(m,) float: the depth of the well each pose heads (energy_wells), part units."""
        return np.array([well.depth for well in self.pose_wells])

    @cached_property
    def edge_facets(self) -> Dict[Tuple[int, int], Tuple[int, ...]]:
        """(i < j) -> the facets on hull edge (i, j)."""
        return _edge_facet_map(self.arc_owner, self.arc_vertex, self.arc_from, self.arc_to)

    def height(self, configurations) -> np.ndarray:
        """COG height h(q) for (k, 3) or (3,) unit configurations; (k,) float."""
        q = np.atleast_2d(configurations)
        return (q @ self.vertices.T).max(axis=1)

    def probabilities(self) -> np.ndarray:
        """(m,) float: the basin area of each stable pose over 4 pi."""
        area = np.zeros(self.m)
        for region in self.sectors:
            np.add.at(area, region.labels, region.areas)
        return area / (4.0 * np.pi)


UNKNOWN, MIXED, EXACT = -1, -2, -3   # region states of the label propagation
_WHOLE_REGION = np.array([-np.pi])     # the one sector of a single-pose region (read-only)
_WHOLE_REGION.setflags(write=False)
_NO_CHANGES = np.zeros(0)
_NO_CHANGES.setflags(write=False)


@njit(cache=True)
def _propagate(final, tip_facet, tip_vertex, region, ptr, exits, crease, inside, arc_from,
               arc_to, arc_vertex, lower, through):
    """
    Compute the fixed point of the single-pose labels (in place).

    final (F,): pose of each facet, -1 unknown. region (h,): pose of a single-pose region,
    UNKNOWN, MIXED (all exit arcs known, several poses: needs exact sectors) or EXACT.
    An exit arc's label: a crease arc's end facets (split at an inside balance point); an arc
    the flow passes through into region w: w's pose, or ``through`` once w is EXACT.
    """
    changed = True
    while changed:
        changed = False
        for f in range(len(final)):
            if final[f] >= 0:
                continue
            if tip_facet[f] >= 0 and final[tip_facet[f]] >= 0:
                final[f] = final[tip_facet[f]]
                changed = True
            elif tip_vertex[f] >= 0 and region[tip_vertex[f]] >= 0:
                final[f] = region[tip_vertex[f]]
                changed = True
        for v in range(len(region)):
            if region[v] != UNKNOWN:
                continue
            label = -1
            state = 0      # 0 single so far, 1 unknown arc, 2 several poses
            for k in range(ptr[v], ptr[v + 1]):
                if not exits[k]:
                    continue
                if crease[k]:
                    if inside[k]:
                        a, b = final[arc_from[k]], final[arc_to[k]]
                    else:
                        a = final[lower[k]]
                        b = a
                else:
                    w = arc_vertex[k]
                    a = region[w] if region[w] >= 0 else (through[k] if region[w] == EXACT
                                                          else UNKNOWN)
                    b = a
                if a == UNKNOWN or b == UNKNOWN:
                    state = 1
                    break
                if a == MIXED or b == MIXED:
                    state = 2
                    continue
                for x in (a, b):
                    if label == -1:
                        label = x
                    elif x != label:
                        state = 2
            if state == 1:
                continue
            region[v] = label if state == 0 else MIXED
            changed = True


def spherical_triangle_area(a, b, c) -> np.ndarray:
    """
    Area of the spherical triangles (a, b, c) (Van Oosterom and Strackee).

    a, b, c : (..., 3) unit vectors;  returns (...,) float in [0, 2 pi)
    """
    a, b, c = (np.asarray(x, dtype=np.float64) for x in (a, b, c))
    # b x c by components: np.cross is slow on many small arrays.
    bc = np.stack([b[..., 1] * c[..., 2] - b[..., 2] * c[..., 1],
                   b[..., 2] * c[..., 0] - b[..., 0] * c[..., 2],
                   b[..., 0] * c[..., 1] - b[..., 1] * c[..., 0]], axis=-1)
    triple = np.abs(np.einsum('...i,...i->...', a, bc))
    denominator = 1.0 + np.einsum('...i,...i->...', a, b) + np.einsum('...i,...i->...', b, c) \
        + np.einsum('...i,...i->...', c, a)
    return 2.0 * np.arctan2(triple, denominator)


def gauss_map(part: PartModel, poses: Optional[Sequence[StablePose]] = None,
              hull: Optional[ConvexHullModel] = None,
              tolerances: Tolerances = DEFAULT_TOLERANCES,
              transient_depth: float = 0.0) -> GaussMap:
    """
    Build the Gauss map of ``part``'s hull and its exact basins.

    ``poses`` and ``hull`` default to stable_poses(part) and convex_hull(part); pass them
    when already computed (the hull is then not rebuilt). The flow is built on every local
    minimum of h; a minimum that is not one of ``poses`` (dropped by min_margin, say), and a
    pose whose well is shallower than ``transient_depth`` times the bounding radius
    (transient), is left over the lowest pass out of its well (energy_wells): its basin
    counts for the pose the part rolls on to.
    """
    poses = tuple(stable_poses(part, tolerances=tolerances)) if poses is None else tuple(poses)
    if isinstance(transient_depth, bool) or not isinstance(transient_depth, numbers.Real) or \
            not math.isfinite(transient_depth) or transient_depth < 0.0:
        raise InvalidArgumentError(f'transient_depth must be a finite number >= 0 (a fraction '
                                   f'of the bounding radius), got {transient_depth!r}')
    hull = convex_hull(part, tolerances) if hull is None else hull
    builder = _Builder(part, hull, poses, tolerances)
    return builder.build(float(transient_depth))


def settled_pose(gauss: GaussMap, configurations) -> np.ndarray:
    """
    Return the stable pose each configuration tumbles to, from the exact sectors (vectorised).

    configurations : (k, 3) or (3,) float (normalised here);  returns (k,) int
    """
    q = _unit_rows(configurations)
    region = np.argmax(q @ gauss.vertices.T, axis=1)
    result = np.empty(len(q), dtype=int)
    for v in np.unique(region):
        rows = np.flatnonzero(region == v)
        local = q[rows] @ gauss.region_frames[v].T
        angle = np.arctan2(local[:, 2], local[:, 1]) - gauss.region_references[v]
        angle = np.mod(angle + np.pi, 2.0 * np.pi) - np.pi
        sectors = gauss.sectors[v]
        index = np.searchsorted(sectors.lows, angle, side='right') - 1
        result[rows] = sectors.labels[np.clip(index, 0, len(sectors.labels) - 1)]
    return result


def pose_probabilities(part: PartModel, poses: Optional[Sequence[StablePose]] = None,
                       tolerances: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """
    Return the exact quasi-static probability (m,) of each stable pose for a random drop.

    A uniformly random drop orientation (basin area / 4 pi).
    """
    return gauss_map(part, poses, tolerances).probabilities()


def tumble(gauss: GaussMap, configuration, max_events: int = 100000) -> TumblePath:
    """
    Event-driven quasi-static tumble from ``configuration`` (3,) to a stable pose.

    Exact: each step follows a great circle to the next contact event. A configuration exactly
    on a balance point (vertex or edge equilibrium) leaves it towards the region's first corner.
    A well that is not a pose, or a transient one, is left over its exit pass
    (EnergyWell.exit_configuration) to the facet beyond: the one place a path climbs.
    """
    q = _unit_rows(configuration)[0]
    start = q.copy()
    verts = gauss.vertices
    tol = 1e-9 * gauss.size
    features: List[ContactFeature] = []
    heights = verts @ q
    active = np.flatnonzero(heights >= heights.max() - tol)
    motion = _classify(gauss, q, active)
    for _ in range(max_events):
        kind, index = motion
        features.append(ContactFeature(kind, tuple(int(i) for i in index), q.copy()))
        if kind == 'facet':
            facet = index[0]
            well = gauss.wells[gauss.facet_well[facet]] if gauss.facet_well[facet] >= 0 \
                else None
            if well is None and gauss.facet_pose[facet] >= 0 or well is not None and well.stays:
                return TumblePath(start, int(gauss.facet_pose[facet]), tuple(features))
            if well is not None:
                # A well that is not a pose, or a transient one: the part leaves it over the
                # lowest pass out (the only place a path climbs), to the facet beyond.
                features.append(ContactFeature('edge', well.exit_edge,
                                               well.exit_configuration.copy()))
                q = gauss.facet_normals[well.exit_facet].copy()
                motion = ('facet', (well.exit_facet,))
                continue
            q = gauss.facet_normals[facet].copy()
            motion = _facet_exit(gauss, facet)
            continue
        if kind == 'vertex':
            v = index[0]
            p = verts[v] / np.linalg.norm(verts[v])
            away = q - (q @ p) * p
            if np.linalg.norm(away) < 1e-12:
                corner = gauss.facet_normals[gauss.region_corners[v][0]]
                away = corner - (corner @ p) * p
            away /= np.linalg.norm(away)
            theta0 = np.arctan2(q @ away, q @ p)
            q, hit = _first_contact(verts, v, p, away, theta0, np.pi, tol)
        else:
            v, w = index
            axis = verts[v] - verts[w]
            axis /= np.linalg.norm(axis)
            descent = -(verts[v] - (verts[v] @ q) * q - (verts[v] @ axis) * axis)
            if np.linalg.norm(descent) < 1e-12 * np.linalg.norm(verts[v]):
                # Exactly on the edge's balance point: leave towards the lower-index facet.
                target = gauss.facet_normals[min(gauss.edge_facets[(min(v, w), max(v, w))])]
                descent = target - (target @ q) * q - (target @ axis) * axis
            descent /= np.linalg.norm(descent)
            q, hit = _first_contact(verts, v, q, descent, 0.0, np.pi, tol, exclude=(w,))
            # Sliding along an edge's arc ends on the edge's other facet.
            left = features[-2].index[0] if len(features) > 1 and \
                features[-2].kind == 'facet' else None
            ahead = [f for f in gauss.edge_facets.get((min(v, w), max(v, w)), ()) if f != left]
            if ahead:
                facet = max(ahead, key=lambda f: gauss.facet_normals[f] @ descent)
                q = gauss.facet_normals[facet].copy()
                motion = ('facet', (facet,))
                continue
        heights = verts @ q
        active = np.union1d(np.flatnonzero(heights >= heights.max() - tol), hit)
        motion = _classify(gauss, q, active)
    raise TumblingError(f'tumble did not come to rest within {max_events} contact events')


# --- tumbling steps ------------------------------------------------------------------------

def _first_contact(verts, v, origin, direction, theta0, theta_max, tol, exclude=()):
    """
    Follow q(t) from t = theta0 while vertex v is lowest, to the next vertex as low.

    q(t) = cos t origin + sin t direction; return the configuration where another vertex first
    becomes as low, and its index.
    """
    difference = verts[v] - verts
    a = difference @ origin
    b = difference @ direction
    radius = np.hypot(a, b)
    phase = np.arctan2(b, a)
    # (v - w) . q(t) = radius cos(t - phase) turns negative at t = phase + pi/2 (mod 2 pi).
    crossing = np.mod(phase + 0.5 * np.pi - theta0, 2.0 * np.pi) + theta0
    candidate = (radius > tol) & (np.arange(len(verts)) != v)
    for other in exclude:
        candidate[other] = False
    # A vertex already level with v (radius cos(theta0 - phase) ~ 0) that rises is not a hit.
    slack = np.mod(crossing - theta0, 2.0 * np.pi)
    candidate &= slack > 1e-12
    crossing = np.where(candidate, crossing, np.inf)
    t = float(crossing.min())
    if not np.isfinite(t) or t > theta0 + np.pi + 1e-9:
        raise TumblingError('a vertex region of the hull is unbounded: degenerate hull')
    q = np.cos(t) * origin + np.sin(t) * direction
    q /= np.linalg.norm(q)
    hit = np.flatnonzero(crossing <= t + 1e-12)
    return q, hit


def _classify(gauss, q, active):
    """Classify the motion from q given the lowest vertices ``active``."""
    verts = gauss.vertices
    if len(active) == 1:
        return ('vertex', (int(active[0]),))
    if len(active) == 2:
        v, w = int(active[0]), int(active[1])
        s_vw = verts[v] @ (verts[v] - verts[w])
        s_wv = verts[w] @ (verts[w] - verts[v])
        if s_vw > 0.0 and s_wv > 0.0:
            return ('edge', (v, w))
        return ('vertex', (w,)) if s_wv <= 0.0 else ('vertex', (v,))
    facet = _facet_at(gauss, q, active)
    if facet is None:
        # Several collinear lowest vertices: an edge contact with its two extreme vertices.
        direction = verts[active[1]] - verts[active[0]]
        order = np.argsort(verts[active] @ direction)
        return _classify(gauss, q, np.array([active[order[0]], active[order[-1]]]))
    return ('facet', (facet,))


def _facet_at(gauss, q, active):
    active_set = set(int(i) for i in active)
    best, best_cos = None, -2.0
    for facet in gauss.region_corners[int(active[0])]:
        if len(active_set.intersection(gauss.facet_vertices[facet].tolist())) >= 3:
            cosine = float(gauss.facet_normals[facet] @ q)
            if cosine > best_cos:
                best, best_cos = facet, cosine
    return best


def _facet_exit(gauss, facet):
    """Where an unstable facet tips: ('edge', (u, w)) or ('vertex', (u,))."""
    kind, index = _nearest_boundary_feature(gauss.vertices, gauss.facet_vertices[facet],
                                            gauss.facet_normals[facet])
    return kind, index


def _nearest_boundary_feature(verts, corner_ids, normal):
    """
    Return the edge or vertex of a facet nearest the COG projected onto it.

    The COG is the origin.
    """
    polygon = verts[corner_ids]
    best = (np.inf, None, None)
    for k in range(len(corner_ids)):
        a, b = polygon[k], polygon[(k + 1) % len(corner_ids)]
        edge = b - a
        t = float(-(a @ edge) / (edge @ edge))
        if t <= 0.0:
            candidate, feature = a, ('vertex', (int(corner_ids[k]),))
        elif t >= 1.0:
            candidate, feature = b, ('vertex', (int(corner_ids[(k + 1) % len(corner_ids)]),))
        else:
            candidate = a + t * edge
            feature = ('edge', (int(corner_ids[k]), int(corner_ids[(k + 1) % len(corner_ids)])))
        in_plane = candidate - (candidate @ normal) * normal
        distance = float(in_plane @ in_plane)
        if distance < best[0] - 1e-18:
            best = (distance, feature[0], feature[1])
    return best[1], best[2]


def _unit_rows(configurations):
    q = np.atleast_2d(np.asarray(configurations, dtype=np.float64))
    if q.shape[1] != 3 or not np.isfinite(q).all():
        raise InvalidArgumentError(f'configurations must be finite (k, 3) vectors, got shape '
                                   f'{q.shape}')
    norm = np.linalg.norm(q, axis=1)
    if (norm < 1e-12).any():
        raise InvalidArgumentError('a configuration is the zero vector')
    return q / norm[:, None]


# --- exact basins --------------------------------------------------------------------------

class _Builder:
    """Builds the Gauss map and labels every vertex region's sectors with their final pose."""

    def __init__(self, part, hull, poses, tolerances):
        self.size = part.size
        self.poses = poses
        self.normals = np.array([f.normal for f in hull.facets])
        corner_ids, ptr, arc_from, arc_to, arc_vertex = _hull_topology(
            hull.triangles, hull.triangle_facet, len(part.vertices))
        self._corner_ids = corner_ids
        self.verts = part.vertices[corner_ids] - part.com
        h = len(corner_ids)
        p = self.verts / np.linalg.norm(self.verts, axis=1)[:, None]
        helper = np.eye(3)[np.argmin(np.abs(p), axis=1)]
        e1 = np.cross(p, helper)
        e1 /= np.linalg.norm(e1, axis=1)[:, None]
        self.frames = np.stack([p, e1, np.cross(p, e1)], axis=1)
        # Per arc (CSR by region): its start corner's chart point, sorted counter-clockwise
        # about the region's centre (the Gauss map keeps the outward orientation).
        owner = np.repeat(np.arange(h), np.diff(ptr))
        local = np.einsum('kij,kj->ki', self.frames[owner], self.normals[arc_from])
        if (local[:, 0] <= 0.0).any():
            raise TumblingError('a vertex region leaves the hemisphere of its vertex: the COG '
                                'is not inside the hull')
        chart = local[:, 1:] / local[:, :1]
        counts = np.diff(ptr).astype(float)
        centre = np.column_stack([np.bincount(owner, chart[:, 0], h),
                                  np.bincount(owner, chart[:, 1], h)]) / counts[:, None]
        angle = np.arctan2(chart[:, 1] - centre[owner, 1], chart[:, 0] - centre[owner, 0])
        order = np.lexsort((angle, owner))
        arc_from, arc_to, arc_vertex = arc_from[order], arc_to[order], arc_vertex[order]
        chart = chart[order]
        following = np.arange(len(order)) + 1
        following[ptr[1:] - 1] = ptr[:-1]
        broken = np.unique(owner[arc_to != arc_from[following]])
        for v in broken.tolist():
            # A sliver region can defeat the angular sort: chain its arcs end to start.
            rows = np.arange(ptr[v], ptr[v + 1])
            by_start = {int(arc_from[r]): int(r) for r in rows}
            chain = [int(rows[0])]
            while len(chain) < len(rows):
                nxt = by_start.get(int(arc_to[chain[-1]]))
                if nxt is None or nxt in chain:
                    raise TumblingError(f'the facets around hull vertex {v} do not form one '
                                        f'cycle')
                chain.append(nxt)
            arc_from[rows], arc_to[rows] = arc_from[chain], arc_to[chain]
            arc_vertex[rows], chart[rows] = arc_vertex[chain], chart[chain]
        self.ptr, self.owner = ptr, owner
        self.arc_from, self.arc_to, self.arc_vertex = arc_from, arc_to, arc_vertex
        verts = self.verts
        self.arc_exit = np.einsum('ij,ij->i', verts[owner] - verts[arc_vertex], verts[owner]) > 0
        self.references = np.arctan2(centre[:, 1], centre[:, 0])
        bounds = list(zip(ptr[:-1].tolist(), ptr[1:].tolist()))
        self.region_corners = [arc_from[i:j] for i, j in bounds]
        self.region_neighbours = [arc_vertex[i:j] for i, j in bounds]
        self.charts = [chart[i:j] for i, j in bounds]
        self.exit_arc = [self.arc_exit[i:j] for i, j in bounds]
        self._edge_facets: Optional[Dict[Tuple[int, int], Tuple[int, ...]]] = None
        self._creases = None            # _crease_geometry(), computed once
        self._arc_chart_cache = None    # _arc_charts(), computed once
        self.facet_vertices = self._facet_polygons(hull)
        # The flow is built on every well (local minimum of h), not only on the poses: a
        # minimum left out would be a state the flow cannot leave (a part there tips back).
        self.pose_of_facet = np.full(len(hull.facets), -1, dtype=int)
        for pose in poses:
            self.pose_of_facet[int(np.argmax(self.normals @ pose.normal))] = pose.id
        minima = stable_poses(part, 0.0, tolerances, hull=hull)
        facets = [int(np.argmax(self.normals @ pose.normal)) for pose in minima]
        heights = [pose.com_height for pose in minima]
        for pose in poses:
            facet = int(np.argmax(self.normals @ pose.normal))
            if facet not in facets:
                facets.append(facet)
                heights.append(pose.com_height)
        self.well_facets = np.array(facets, dtype=int)
        self.well_heights = np.array(heights, dtype=np.float64)
        self.well_poses = self.pose_of_facet[self.well_facets]
        self.facet_well = np.full(len(hull.facets), -1, dtype=int)
        self.facet_well[self.well_facets] = np.arange(len(facets))
        self.facet_final = np.full(len(hull.facets), -1, dtype=int)
        self.arcs: Dict[Tuple[int, int], Tuple[List[float], List[int]]] = {}
        self.sectors: Dict[int, '_RegionSectors'] = {}
        self.in_progress = set()

    @property
    def edge_facets(self) -> Dict[Tuple[int, int], Tuple[int, ...]]:
        """(i < j) -> the facets on hull edge (i, j) (built on first use)."""
        if self._edge_facets is None:
            self._edge_facets = _edge_facet_map(self.owner, self.arc_vertex, self.arc_from,
                                                self.arc_to)
        return self._edge_facets

    def _facet_polygons(self, hull):
        """Each facet's corners counter-clockwise about its outward normal."""
        n_facets = len(hull.facets)
        members = np.bincount(self.arc_from, minlength=n_facets)
        polygons: List[Optional[np.ndarray]] = [None] * n_facets
        # A triangle that is a facet on its own keeps its (outward counter-clockwise) order.
        singles = np.bincount(hull.triangle_facet, minlength=n_facets) == 1
        corner_of = np.full(int(max(hull.triangles.max(), 0)) + 1, -1)
        corner_of[self._corner_ids] = np.arange(len(self._corner_ids))
        alone = np.flatnonzero(singles[hull.triangle_facet])
        ids = corner_of[hull.triangles[alone]]
        facets = hull.triangle_facet[alone]
        good = (ids >= 0).all(axis=1) & (members[facets] == 3)
        done = np.zeros(n_facets, bool)
        done[facets[good]] = True
        for facet, row in zip(facets[good].tolist(), ids[good]):
            polygons[facet] = row
        grouped: Dict[int, List[int]] = {}
        pending = ~done[self.arc_from]
        for v, f in zip(self.owner[pending].tolist(), self.arc_from[pending].tolist()):
            grouped.setdefault(f, []).append(v)
        for facet, ids in grouped.items():
            polygons[facet] = self._ordered_corners(facet, ids)
        return tuple(p if p is not None else np.zeros(0, dtype=int) for p in polygons)

    def _ordered_corners(self, facet, ids):
        """Return the facet's corners counter-clockwise about its outward normal."""
        ids = np.array(sorted(set(ids)), dtype=int)
        normal = self.normals[facet]
        helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
        u = cross3(normal, helper)
        u /= np.linalg.norm(u)
        w = cross3(normal, u)
        points = self.verts[ids]
        centre = points.mean(axis=0)
        angle = np.arctan2((points - centre) @ w, (points - centre) @ u)
        return ids[np.argsort(angle)]

    def _chart(self, v, points):
        local = np.atleast_2d(points) @ self.frames[v].T
        if (local[:, 0] <= 0.0).any():
            raise TumblingError(f'vertex region {v} leaves the hemisphere of its vertex: the '
                                f'COG is not inside the hull')
        return local[:, 1:] / local[:, :1]

    def _relative_angle(self, v, xy):
        angle = np.arctan2(xy[..., 1], xy[..., 0]) - self.references[v]
        return np.mod(angle + np.pi, 2.0 * np.pi) - np.pi

    def build(self, transient_depth: float) -> GaussMap:
        """
        Build the flow to the wells, then replace each well's label by the pose its part ends on.

        The replacement is merge_wells.
        """
        self._propagate_uniform_labels()
        limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(limit, 20 * len(self.verts) + 1000))
        try:
            for facet in np.flatnonzero(self.facet_final < 0).tolist():
                self.final_of_facet(facet)
            sectors = tuple(self.region_sectors(v) for v in range(len(self.verts)))
        finally:
            sys.setrecursionlimit(limit)
        saddles, saddle_facets = self._saddles()
        passes = [k for k, saddle in enumerate(saddles) if saddle.poses[0] != saddle.poses[1]]
        pass_wells = np.array([saddles[k].poses for k in passes], dtype=int).reshape(-1, 2)
        radius = float(np.linalg.norm(self.verts, axis=1).max())
        merge = merge_wells(self.well_heights, self.well_poses >= 0, pass_wells,
                            [saddles[k].height for k in passes], transient_depth * radius)
        wells = well_records(self.well_facets, self.normals[self.well_facets],
                             self.well_heights, self.well_poses, merge, pass_wells,
                             [saddles[k].configuration for k in passes],
                             [saddle_facets[k] for k in passes],
                             [saddles[k].edge for k in passes])
        label = self.well_poses[merge.target]          # the pose each well's part ends on
        sectors = tuple(_RegionSectors.merged(region.lows, label[region.labels], region.areas)
                        for region in sectors)
        saddles = tuple(Saddle(saddle.height, saddle.configuration, saddle.edge,
                               (int(label[saddle.poses[0]]), int(label[saddle.poses[1]])))
                        for saddle in saddles)
        return GaussMap(vertices=self.verts, facet_normals=self.normals,
                        facet_vertices=self.facet_vertices, facet_pose=self.pose_of_facet,
                        facet_final=label[self.facet_final],
                        region_corners=tuple(self.region_corners),
                        region_neighbours=tuple(self.region_neighbours),
                        region_frames=self.frames, region_references=self.references,
                        arc_owner=self.owner, arc_vertex=self.arc_vertex,
                        arc_from=self.arc_from, arc_to=self.arc_to,
                        sectors=sectors, poses=self.poses, size=self.size,
                        saddles=saddles, facet_well=self.facet_well, wells=wells,
                        transient_depth=transient_depth)

    def _crease_geometry(self):
        """
        Return the crease geometry per arc.

        Per arc: crease (both sides slide into the edge), balance point inside the arc, the balance
        point (A, 3) and the lower end facet.
        """
        if self._creases is None:
            self._creases = self._compute_crease_geometry()
        return self._creases

    def _compute_crease_geometry(self):
        verts, owner, w = self.verts, self.owner, self.arc_vertex
        s_wv = np.einsum('ij,ij->i', verts[w] - verts[owner], verts[w])
        crease = self.arc_exit & (s_wv > 0.0)
        n1, n2 = self.normals[self.arc_from], self.normals[self.arc_to]
        normal = np.cross(n1, n2)
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
        v = verts[owner]
        balance = v - np.einsum('ij,ij->i', v, normal)[:, None] * normal
        balance /= np.maximum(np.linalg.norm(balance, axis=1), 1e-300)[:, None]
        inside = (np.einsum('ij,ij->i', np.cross(n1, balance), normal) > 0.0) & \
            (np.einsum('ij,ij->i', np.cross(balance, n2), normal) > 0.0)
        lower = np.where(np.einsum('ij,ij->i', v, n1) < np.einsum('ij,ij->i', v, n2),
                         self.arc_from, self.arc_to)
        return crease, inside, balance, lower

    def _arc_charts(self):
        """
        Return each arc's ends in the chart of the region across it.

        Per arc: its ends in the chart of the region across it ((A, 2, 2)) with their angles
        ((A, 2)), and where the balance point lies along the chord in the owner's chart ((A,),
        meaningful for crease arcs).
        """
        if self._arc_chart_cache is None:
            _, _, balance, _ = self._crease_geometry()
            ends = np.stack([self.normals[self.arc_from], self.normals[self.arc_to]], axis=1)
            across = np.einsum('kij,kej->kei', self.frames[self.arc_vertex], ends)
            with np.errstate(divide='ignore', invalid='ignore'):
                chart_across = across[:, :, 1:] / across[:, :, :1]
            angles = np.arctan2(chart_across[:, :, 1], chart_across[:, :, 0]) - \
                self.references[self.arc_vertex][:, None]
            angles = np.mod(angles + np.pi, 2.0 * np.pi) - np.pi
            own = np.einsum('kij,kej->kei', self.frames[self.owner],
                            np.concatenate([ends, balance[:, None, :]], axis=1))
            with np.errstate(divide='ignore', invalid='ignore'):
                chart_own = own[:, :, 1:] / own[:, :, :1]
            chord = chart_own[:, 1] - chart_own[:, 0]
            fraction = np.einsum('ij,ij->i', chart_own[:, 2] - chart_own[:, 0], chord) / \
                np.einsum('ij,ij->i', chord, chord)
            self._arc_chart_cache = (chart_across, angles, fraction)
        return self._arc_chart_cache

    def _propagate_uniform_labels(self):
        """
        Label every region whose flow reaches a single pose (vectorised first pass).

        The final pose of every facet and vertex region whose flow reaches a single pose, by
        fixed-point iteration; the rest is left to the exact sector computation.
        """
        verts, normals = self.verts, self.normals
        n_facets, h = len(normals), len(verts)
        final = self.facet_well.copy()
        # Where each unstable facet tips: across an edge (to a facet) or about a vertex.
        tip_facet = np.full(n_facets, -1)
        tip_vertex = np.full(n_facets, -1)
        lengths = np.array([len(ids) for ids in self.facet_vertices])
        usable = (final < 0) & (lengths >= 3)
        if usable.any():
            facet_of = np.repeat(np.flatnonzero(usable), lengths[usable])
            first = np.concatenate([self.facet_vertices[f] for f in np.flatnonzero(usable)])
            # The next corner of each facet polygon: the following entry, wrapping per facet.
            offsets = np.concatenate([[0], np.cumsum(lengths[usable])])
            following = np.arange(len(first)) + 1
            following[offsets[1:] - 1] = offsets[:-1]
            second = first[following]
            a, b = verts[first], verts[second]
            edge = b - a
            t = -np.einsum('ij,ij->i', a, edge) / np.einsum('ij,ij->i', edge, edge)
            clipped = np.clip(t, 0.0, 1.0)
            point = a + clipped[:, None] * edge
            n = normals[facet_of]
            in_plane = point - np.einsum('ij,ij->i', point, n)[:, None] * n
            distance = np.einsum('ij,ij->i', in_plane, in_plane)
            order = np.lexsort((distance, facet_of))
            best = order[np.r_[True, facet_of[order][1:] != facet_of[order][:-1]]]
            facets = facet_of[best]
            on_edge = (t[best] > 0.0) & (t[best] < 1.0)
            tip_vertex[facets[~on_edge]] = np.where(t[best][~on_edge] <= 0.0,
                                                    first[best][~on_edge],
                                                    second[best][~on_edge])
            # The facet across the tipping edge (u, w): the other end of the arc at u
            # towards w (left to the exact pass where a sliver puts three facets on it).
            edge_facet = facets[on_edge]
            u, w = first[best][on_edge], second[best][on_edge]
            keys = self.owner * h + self.arc_vertex
            order = np.argsort(keys, kind='stable')
            wanted = u * h + w
            at = np.clip(np.searchsorted(keys[order], wanted), 0, len(keys) - 1)
            arc = order[at]
            sorted_keys = keys[order]
            duplicate = np.zeros(len(keys), bool)
            duplicate[order[1:]] = sorted_keys[1:] == sorted_keys[:-1]
            duplicate[order[:-1]] |= sorted_keys[1:] == sorted_keys[:-1]
            found = (keys[arc] == wanted) & ~duplicate[arc]
            other = np.where(self.arc_from[arc] == edge_facet, self.arc_to[arc],
                             self.arc_from[arc])
            ok = found & ((self.arc_from[arc] == edge_facet) | (self.arc_to[arc] == edge_facet))
            tip_facet[edge_facet[ok]] = other[ok]
        crease, inside, _, lower = self._crease_geometry()
        starts = self.ptr[:-1]
        # The area of each single-pose region: a fan of spherical triangles from its first
        # corner.
        corner = self.normals[self.arc_from]
        fan = np.ones(len(corner), bool)
        fan[starts] = False
        fan[self.ptr[1:] - 1] = False
        index = np.flatnonzero(fan)
        area = spherical_triangle_area(corner[starts[self.owner[index]]], corner[index],
                                       corner[index + 1])
        region_area = np.bincount(self.owner[index], area, minlength=h)
        region = np.full(h, UNKNOWN)
        through = np.full(len(self.arc_from), UNKNOWN)   # labels of arcs into exact regions
        incoming: Dict[int, List[int]] = {}
        for k in np.flatnonzero(self.arc_exit & ~crease).tolist():
            incoming.setdefault(int(self.arc_vertex[k]), []).append(k)
        tipping: Dict[int, List[int]] = {}
        for f in np.flatnonzero(tip_vertex >= 0).tolist():
            tipping.setdefault(int(tip_vertex[f]), []).append(f)
        seeded = np.zeros(h, bool)
        for _ in range(h + 1):
            _propagate(final, tip_facet, tip_vertex, region, self.ptr, self.arc_exit, crease,
                       inside, self.arc_from, self.arc_to, self.arc_vertex, lower, through)
            for v in np.flatnonzero((region >= 0) & ~seeded).tolist():
                self.sectors[v] = _RegionSectors(_WHOLE_REGION, region[v:v + 1],
                                                 region_area[v:v + 1], _NO_CHANGES)
            seeded |= region >= 0
            ready = np.flatnonzero(region == MIXED)
            if len(ready) == 0:
                break
            known = final >= 0
            self.facet_final[known] = final[known]
            for v in ready.tolist():
                # Every exit arc of v is known: its exact sectors, then what flows into it.
                sectors = self.region_sectors(v)
                region[v] = EXACT
                arcs = np.array(incoming.get(v, ()), dtype=np.int64)
                if len(arcs):
                    # An arc into v carries one pose unless a change angle of v's sectors
                    # falls inside the angles it spans seen from p_v.
                    angles = self._arc_charts()[1][arcs]
                    lo, hi = angles.min(axis=1), angles.max(axis=1)
                    changes = sectors.changes
                    single = np.searchsorted(changes, lo, side='right') == \
                        np.searchsorted(changes, hi, side='left')
                    middle = 0.5 * (lo + hi)
                    index = np.clip(np.searchsorted(sectors.lows, middle, side='right') - 1,
                                    0, len(sectors.labels) - 1)
                    through[arcs] = np.where(single, sectors.labels[index], MIXED)
                for f in tipping.get(v, ()):
                    if final[f] < 0:
                        local = self._chart(v, self.normals[f][None, :])
                        final[f] = sectors.label_at(float(self._relative_angle(v, local)[0]))
        known = final >= 0
        self.facet_final[known] = final[known]

    def _saddles(self):
        """
        Return every edge balance point inside its arc, with the wells on its two sides.

        Also the facets at its arc's two ends.
        """
        crease, inside, balance, _ = self._crease_geometry()
        chosen = np.flatnonzero(crease & inside)
        heights = np.einsum('ij,ij->i', self.verts[self.owner[chosen]], balance[chosen])
        seen = set()
        out = []
        for k, height in zip(chosen.tolist(), heights.tolist()):
            v, w = int(self.owner[k]), int(self.arc_vertex[k])
            edge = (min(v, w), max(v, w))
            if edge in seen:
                continue
            seen.add(edge)
            ends = (int(self.arc_from[k]), int(self.arc_to[k]))
            out.append((Saddle(height, balance[k], edge,
                               (int(self.facet_final[ends[0]]), int(self.facet_final[ends[1]]))),
                        ends))
        out.sort(key=lambda item: (item[0].height, item[0].edge))
        return tuple(item[0] for item in out), tuple(item[1] for item in out)

    def _enter(self, key):
        if key in self.in_progress:
            raise TumblingError(f'tumbling cycle through {key}')
        self.in_progress.add(key)

    def final_of_facet(self, facet) -> int:
        if self.facet_final[facet] >= 0:
            return int(self.facet_final[facet])
        if self.facet_well[facet] >= 0:
            self.facet_final[facet] = self.facet_well[facet]
            return int(self.facet_well[facet])
        self._enter(('facet', facet))
        kind, index = _nearest_boundary_feature(self.verts, self.facet_vertices[facet],
                                                self.normals[facet])
        if kind == 'edge':
            u, w = index
            across = [f for f in self.edge_facets.get((min(u, w), max(u, w)), ())
                      if f != facet]
            if not across:
                raise TumblingError(f'facet {facet} has no neighbour across edge {index}')
            # Tip the way h descends along the edge's arc (with a sliver facet on the edge
            # there are two candidates).
            axis = self.verts[u] - self.verts[w]
            axis /= np.linalg.norm(axis)
            here = self.normals[facet]
            descent = -(self.verts[u] - (self.verts[u] @ here) * here
                        - (self.verts[u] @ axis) * axis)
            result = self.final_of_facet(max(across, key=lambda f: self.normals[f] @ descent))
        else:
            u = index[0]
            local = self._chart(u, self.normals[facet][None, :])
            result = self.region_sectors(u).label_at(float(self._relative_angle(u, local)[0]))
        self.in_progress.discard(('facet', facet))
        self.facet_final[facet] = result
        return result

    def arc_labels(self, v, k):
        """
        Return the labels along exit arc k of region v.

        (fractions of the chart chord from corner k to corner k + 1 where the label changes, labels
        of the pieces).
        """
        key = (v, k)
        if key in self.arcs:
            return self.arcs[key]
        self._enter(key)
        corners = self.region_corners[v]
        f1, f2 = corners[k], corners[(k + 1) % len(corners)]
        w = int(self.region_neighbours[v][k])
        crease, inside, _, lower = self._crease_geometry()
        arc = int(self.ptr[v]) + k
        if crease[arc]:
            # Both sides slide into the crease: split at the edge's balance point.
            if inside[arc]:
                fraction = float(self._arc_charts()[2][arc])
                result = ([fraction], [self.final_of_facet(f1), self.final_of_facet(f2)])
            else:
                result = ([], [self.final_of_facet(int(lower[arc]))])
        else:
            known = self.sectors.get(w)
            if known is not None and len(known.changes) == 0:
                result = ([], [int(known.labels[0])])
            else:
                result = self.pull_back(arc)
        result = _merge_labels(*result)
        self.in_progress.discard(key)
        self.arcs[key] = result
        return result

    def pull_back(self, arc):
        """
        Return the labels along exit arc ``arc`` (global index) the flow passes through.

        Through the arc, the flow passes into the region across it.
        """
        v, w = int(self.owner[arc]), int(self.arc_vertex[arc])
        target = self.region_sectors(w)
        if len(target.changes) == 0:
            return [], [int(target.labels[0])]
        chart_across, all_angles, _ = self._arc_charts()
        ends, angles = chart_across[arc], all_angles[arc]
        lo, hi = min(angles), max(angles)
        inside = np.sort(target.changes[(target.changes > lo) & (target.changes < hi)])
        if len(inside) == 0:
            return [], [target.label_at(0.5 * (lo + hi))]
        if angles[0] > angles[1]:
            inside = inside[::-1]
        # Seen from p_w the arc sweeps its angles monotonically from one end to the other:
        # the pieces between consecutive change angles, each labelled at its middle angle.
        bounds = np.concatenate([[angles[0]], inside, [angles[1]]])
        middles = 0.5 * (bounds[:-1] + bounds[1:])
        index = np.clip(np.searchsorted(target.lows, middles, side='right') - 1, 0,
                        len(target.labels) - 1)
        labels = target.labels[index].tolist()
        fractions = _pulled_back_fractions(
            ends, inside + self.references[w], self.frames[w], self.frames[v],
            self.normals[self.arc_from[arc]], self.normals[self.arc_to[arc]])
        return fractions.tolist(), labels

    def region_sectors(self, v) -> '_RegionSectors':
        if v in self.sectors:
            return self.sectors[v]
        self._enter(('region', v))
        chart = self.charts[v]
        exits = self.exit_arc[v]
        n = len(chart)
        frame = self.frames[v]
        labelled = []   # per exit arc: (fractions, labels)
        all_labels = set()
        for k in range(n):
            if exits[k]:
                fractions, labels = self.arc_labels(v, k)
                labelled.append((k, fractions, labels))
                all_labels.update(labels)
        if not labelled:
            raise TumblingError(f'vertex region {v} has no exit arc: degenerate hull')
        origin_inside = bool(exits.all())
        if len(all_labels) == 1:
            label = next(iter(all_labels))
            area = _convex_polygon_area(self.normals[self.region_corners[v]])
            result = _RegionSectors(np.array([-np.pi]), np.array([label]), np.array([area]),
                                    np.zeros(0))
        else:
            points = [chart]
            for k, fractions, _ in labelled:
                if fractions:
                    a, b = chart[k], chart[(k + 1) % n]
                    points.append(a + np.asarray(fractions)[:, None] * (b - a))
            breaks = np.unique(self._relative_angle(v, np.concatenate(points)))
            if origin_inside:
                breaks = np.unique(np.concatenate([[-np.pi], breaks, [np.pi]]))
            lows, highs = breaks[:-1], breaks[1:]
            keep = highs - lows > 1e-13
            lows, highs = lows[keep], highs[keep]
            middles = 0.5 * (lows + highs) + self.references[v]
            exit_k, exit_u = _ray_hits(chart, exits, middles, farthest=True)
            labels = np.empty(len(lows), dtype=int)
            by_arc = {k: (fractions, lab) for k, fractions, lab in labelled}
            for i in range(len(lows)):
                fractions, lab = by_arc[int(exit_k[i])]
                labels[i] = lab[int(np.searchsorted(fractions, exit_u[i]))]
            area = self._sector_areas(v, chart, exits, lows, highs, exit_k, origin_inside)
            result = _RegionSectors.merged(lows, labels, area)
        self.in_progress.discard(('region', v))
        self.sectors[v] = result
        del frame
        return result

    def _sector_areas(self, v, chart, exits, lows, highs, exit_k, origin_inside):
        entry_k = exit_k
        if not origin_inside:
            middles = 0.5 * (lows + highs) + self.references[v]
            entry_k, _ = _ray_hits(chart, ~exits, middles, farthest=False)
        return _sector_areas(chart, self.frames[v], self.references[v], lows, highs, exit_k,
                             entry_k, origin_inside)


@dataclass(frozen=True)
class _RegionSectors:
    """
    The sectors of one vertex region, by angle about p_v relative to the region's centre.

    lows : (k,) float ascending sector start angles (the first is the lowest angle of the region)
    labels : (k,) int final pose per sector;  areas : (k,) float steradians
    changes : (k - 1,) float angles where the label changes
    """

    lows: np.ndarray
    labels: np.ndarray
    areas: np.ndarray
    changes: np.ndarray

    @staticmethod
    def merged(lows, labels, areas):
        keep = np.ones(len(lows), bool)
        keep[1:] = labels[1:] != labels[:-1]
        group = np.cumsum(keep) - 1
        summed = np.bincount(group, weights=areas)
        return _RegionSectors(lows[keep], labels[keep], summed, lows[keep][1:])

    def label_at(self, angle: float) -> int:
        index = int(np.searchsorted(self.lows, angle, side='right')) - 1
        return int(self.labels[max(index, 0)])


def _merge_labels(fractions, labels):
    fractions, labels = list(fractions), list(labels)
    out_f, out_l = [], [labels[0]]
    for u, label in zip(fractions, labels[1:]):
        if label != out_l[-1]:
            out_f.append(u)
            out_l.append(label)
    return out_f, out_l


@njit(cache=True)
def _ray_hits(chart, allowed, angles, farthest):
    """
    Return, for rays at ``angles``, the allowed edge hit farthest (or nearest).

    Also the fraction along it.

    chart : (n, 2);  allowed : (n,) bool;  angles : (r,)  ->  (r,) int, (r,) float
    """
    n = chart.shape[0]
    best = np.zeros(len(angles), np.int64)
    fraction = np.full(len(angles), 0.5)
    for i in range(len(angles)):
        dx, dy = np.cos(angles[i]), np.sin(angles[i])
        found = False
        score_best = -np.inf
        for k in range(n):
            if not allowed[k]:
                continue
            ax, ay = chart[k, 0], chart[k, 1]
            ex, ey = chart[(k + 1) % n, 0] - ax, chart[(k + 1) % n, 1] - ay
            det = -dx * ey + dy * ex
            if det == 0.0:
                continue
            t = (-ax * ey + ay * ex) / det
            u = (dx * ay - dy * ax) / det
            if t > 0.0 and -1e-9 <= u <= 1.0 + 1e-9:
                score = t if farthest else -t
                if score > score_best:
                    score_best = score
                    best[i] = k
                    fraction[i] = u
                    found = True
        if not found:
            # A ray grazing a corner misses by rounding: the nearest allowed edge by angle.
            gap_best = np.inf
            for k in range(n):
                if not allowed[k]:
                    continue
                mx = 0.5 * (chart[k, 0] + chart[(k + 1) % n, 0])
                my = 0.5 * (chart[k, 1] + chart[(k + 1) % n, 1])
                gap = abs((angles[i] - np.arctan2(my, mx) + np.pi) % (2 * np.pi) - np.pi)
                if gap < gap_best:
                    gap_best = gap
                    best[i] = k
            fraction[i] = 0.5
        fraction[i] = min(max(fraction[i], 0.0), 1.0)
    return best, fraction


@njit(cache=True)
def _triangle_area(a, b, c):
    """Area of the spherical triangle of unit vectors a, b, c (Van Oosterom and Strackee)."""
    bc0 = b[1] * c[2] - b[2] * c[1]
    bc1 = b[2] * c[0] - b[0] * c[2]
    bc2 = b[0] * c[1] - b[1] * c[0]
    triple = abs(a[0] * bc0 + a[1] * bc1 + a[2] * bc2)
    denominator = 1.0 + (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) + \
        (b[0] * c[0] + b[1] * c[1] + b[2] * c[2]) + (c[0] * a[0] + c[1] * a[1] + c[2] * a[2])
    return 2.0 * np.arctan2(triple, denominator)


@njit(cache=True)
def _lift_point(frame, x, y):
    point = frame[0] + x * frame[1] + y * frame[2]
    return point / np.sqrt(point[0] ** 2 + point[1] ** 2 + point[2] ** 2)


@njit(cache=True)
def _sector_areas(chart, frame, reference, lows, highs, exit_k, entry_k, origin_inside):
    """
    Return the area of each angular sector [low, high] of a vertex region.

    The spherical triangle from p_v to the exit edge, less the one to the entry edge when p_v
    lies outside the region.
    """
    low_exit = _ray_on_edges(chart, exit_k, lows + reference)
    high_exit = _ray_on_edges(chart, exit_k, highs + reference)
    low_entry = _ray_on_edges(chart, entry_k, lows + reference)
    high_entry = _ray_on_edges(chart, entry_k, highs + reference)
    centre = frame[0]
    areas = np.empty(len(lows))
    for i in range(len(lows)):
        area = _triangle_area(centre, _lift_point(frame, low_exit[i, 0], low_exit[i, 1]),
                              _lift_point(frame, high_exit[i, 0], high_exit[i, 1]))
        if not origin_inside:
            area -= _triangle_area(centre,
                                   _lift_point(frame, low_entry[i, 0], low_entry[i, 1]),
                                   _lift_point(frame, high_entry[i, 0], high_entry[i, 1]))
        areas[i] = max(area, 0.0)
    return areas


@njit(cache=True)
def _pulled_back_fractions(ends, angles, frame_across, frame_own, start, end):
    """
    Return where rays at ``angles`` in the chart across an arc meet the arc.

    The arc's ends are (2, 2) in that chart; the result is fractions along the arc's chord in
    the owner's chart (start, end: (3,)).
    """
    ax, ay = ends[0, 0], ends[0, 1]
    ex, ey = ends[1, 0] - ax, ends[1, 1] - ay
    s_local = frame_own @ start
    e_local = frame_own @ end
    sx, sy = s_local[1] / s_local[0], s_local[2] / s_local[0]
    cx, cy = e_local[1] / e_local[0] - sx, e_local[2] / e_local[0] - sy
    chord = cx * cx + cy * cy
    out = np.empty(len(angles))
    for i in range(len(angles)):
        dx, dy = np.cos(angles[i]), np.sin(angles[i])
        det = -dx * ey + dy * ex
        u = 0.5 if det == 0.0 else (dx * ay - dy * ax) / det
        point = _lift_point(frame_across, ax + u * ex, ay + u * ey)
        local = frame_own @ point
        px, py = local[1] / local[0] - sx, local[2] / local[0] - sy
        out[i] = min(max((px * cx + py * cy) / chord, 0.0), 1.0)
    return out


@njit(cache=True)
def _ray_on_edges(chart, edges, angles):
    """Points where rays at ``angles`` meet the lines of chart edges ``edges``: (r, 2)."""
    n = chart.shape[0]
    out = np.empty((len(edges), 2))
    for i in range(len(edges)):
        k = edges[i]
        ax, ay = chart[k, 0], chart[k, 1]
        ex, ey = chart[(k + 1) % n, 0] - ax, chart[(k + 1) % n, 1] - ay
        dx, dy = np.cos(angles[i]), np.sin(angles[i])
        det = -dx * ey + dy * ex
        u = 0.5 if det == 0.0 else (dx * ay - dy * ax) / det
        u = min(max(u, 0.0), 1.0)
        out[i, 0] = ax + u * ex
        out[i, 1] = ay + u * ey
    return out


def _convex_polygon_area(corners):
    """Area of the convex spherical polygon with ordered unit ``corners`` (k, 3)."""
    if len(corners) < 3:
        return 0.0
    first = np.broadcast_to(corners[0], (len(corners) - 2, 3))
    return float(spherical_triangle_area(first, corners[1:-1], corners[2:]).sum())


def _edge_facet_map(owner, vertex, start, end):
    """{(i < j): facets on hull edge (i, j)} from the Gauss map's arcs."""
    result: Dict[Tuple[int, int], Tuple[int, ...]] = {}
    low, high = np.minimum(owner, vertex), np.maximum(owner, vertex)
    for v, w, f, g in zip(low.tolist(), high.tolist(), start.tolist(), end.tolist()):
        facets = result.get((v, w))
        if facets is None:
            result[(v, w)] = (f, g)
        else:
            result[(v, w)] = facets + tuple(x for x in (f, g) if x not in facets)
    return result


def _hull_topology(triangles, triangle_facet, n_points):
    """
    Corners and arcs of the merged-facet hull's Gauss map.

    triangles : (t, 3) int counter-clockwise from outside;  triangle_facet : (t,) int
    A corner is a hull vertex where at least three merged facets meet; vertices inside a facet
    or on the straight chain between two facets have zero-area regions and are skipped, so
    both sides of every arc agree on its end corners. Crossing the edge (v, y) counter-clockwise
    about v goes from the facet holding y -> v to the facet holding v -> y.
    Returns (corner part-vertex ids (h,), CSR offsets (h + 1,) of the arcs by corner, and per
    arc its start facet, end facet and the corner across it), arcs unordered within a corner.
    """
    source = triangles.reshape(-1).astype(np.int64)
    target = triangles[:, [1, 2, 0]].reshape(-1).astype(np.int64)
    key = source * n_points + target
    order = np.argsort(key)
    position = np.searchsorted(key[order], target * n_points + source)
    position = np.minimum(position, len(key) - 1)
    if (key[order][position] != target * n_points + source).any():
        raise TumblingError('the hull triangulation is not closed')
    twin = order[position]
    group = np.repeat(np.asarray(triangle_facet, dtype=np.int64), 3)
    boundary = np.flatnonzero(group != group[twin])
    degree = np.bincount(source[boundary], minlength=n_points)
    is_corner = degree >= 3
    corner_ids = np.flatnonzero(is_corner)
    index_of = np.full(n_points, -1)
    index_of[corner_ids] = np.arange(len(corner_ids))
    keep = boundary[is_corner[source[boundary]]]
    arc_owner = index_of[source[keep]]
    arc_from, arc_to = group[twin[keep]], group[keep]
    ends = target[keep].copy()
    loose = np.flatnonzero(~is_corner[ends])
    if len(loose):
        # Follow the straight chain between the two facets to the next corner.
        onward: Dict[Tuple[int, int, int], int] = {}
        for h in boundary[~is_corner[source[boundary]]].tolist():
            onward[(int(source[h]), int(group[h]), int(group[twin[h]]))] = int(target[h])
        for k in loose.tolist():
            previous, current = int(source[keep[k]]), int(ends[k])
            left, right = int(arc_to[k]), int(arc_from[k])
            for _ in range(n_points):
                if is_corner[current]:
                    break
                step = onward.get((current, left, right))
                if step is None or step == previous:
                    raise TumblingError(f'the chain between facets {right} and {left} breaks '
                                        f'at vertex {current}')
                previous, current = current, step
            ends[k] = current
    order = np.argsort(arc_owner, kind='stable')
    ptr = np.concatenate([[0], np.cumsum(np.bincount(arc_owner, minlength=len(corner_ids)))])
    return (corner_ids, ptr, arc_from[order], arc_to[order], index_of[ends[order]])
