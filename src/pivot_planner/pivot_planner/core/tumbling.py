"""Quasi-static tumbling on the Gauss map of the convex hull, and exact pose probabilities.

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
"""

from dataclasses import dataclass
import sys
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import InvalidArgumentError, TumblingError
from .part_model import PartModel
from .stable_poses import ConvexHullModel, StablePose, convex_hull, cross3, stable_poses
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['GaussMap', 'Saddle', 'TumblePath', 'ContactFeature', 'gauss_map', 'tumble',
           'pose_probabilities', 'settled_pose', 'spherical_triangle_area']


@dataclass(frozen=True)
class ContactFeature:
    """What touches the table: kind 'vertex' (index,), 'edge' (i, j) or 'facet' (facet,).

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


@dataclass(frozen=True)
class Saddle:
    """An edge balance point: a saddle of h where the part balances on a hull edge.

    configuration : (3,) float, part frame. ``poses``: where the part ends when it falls off
    the balance point to either side.
    """

    height: float
    configuration: np.ndarray
    edge: Tuple[int, int]
    poses: Tuple[int, int]


@dataclass(frozen=True)
class GaussMap:
    """The Gauss map of a part's hull with every vertex region split into final-pose sectors.

    vertices : (h, 3) float      hull corners relative to the COG, part units
    facet_normals : (F, 3) float outward unit normals of the hull facets
    facet_pose : (F,) int        stable pose id of each facet, -1 when unstable
    facet_final : (F,) int       pose a part put down on the facet ends on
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
    edge_facets: Dict[Tuple[int, int], Tuple[int, ...]]   # (i < j) -> facets on that edge
    sectors: Tuple['_RegionSectors', ...]
    poses: Tuple[StablePose, ...]
    size: float
    saddles: Tuple[Saddle, ...]

    @property
    def m(self) -> int:
        return len(self.poses)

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


def spherical_triangle_area(a, b, c) -> np.ndarray:
    """Area of the spherical triangles (a, b, c) (Van Oosterom and Strackee).

    a, b, c : (..., 3) unit vectors;  returns (...,) float in [0, 2 pi)
    """
    a, b, c = (np.asarray(x, dtype=np.float64) for x in (a, b, c))
    triple = np.abs(np.einsum('...i,...i->...', a, np.cross(b, c)))
    denominator = 1.0 + np.einsum('...i,...i->...', a, b) + np.einsum('...i,...i->...', b, c) \
        + np.einsum('...i,...i->...', c, a)
    return 2.0 * np.arctan2(triple, denominator)


def gauss_map(part: PartModel, poses: Optional[Sequence[StablePose]] = None,
              hull: Optional[ConvexHullModel] = None,
              tolerances: Tolerances = DEFAULT_TOLERANCES) -> GaussMap:
    """Build the Gauss map of ``part``'s hull and its exact basins.

    ``poses`` and ``hull`` default to stable_poses(part) and convex_hull(part); pass them
    when already computed (the hull is then not rebuilt).
    """
    poses = tuple(stable_poses(part, tolerances=tolerances)) if poses is None else tuple(poses)
    hull = convex_hull(part, tolerances) if hull is None else hull
    builder = _Builder(part, hull, poses, tolerances)
    return builder.build()


def settled_pose(gauss: GaussMap, configurations) -> np.ndarray:
    """The stable pose each configuration tumbles to, from the exact sectors (vectorised).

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
    """(m,) float: exact quasi-static probability of each stable pose for a uniformly random
    drop orientation (basin area / 4 pi)."""
    return gauss_map(part, poses, tolerances).probabilities()


def tumble(gauss: GaussMap, configuration, max_events: int = 100000) -> TumblePath:
    """Event-driven quasi-static tumble from ``configuration`` (3,) to a stable pose.

    Exact: each step follows a great circle to the next contact event. A configuration exactly
    on a balance point (vertex or edge equilibrium) leaves it towards the region's first corner.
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
            if gauss.facet_pose[facet] >= 0:
                return TumblePath(start, int(gauss.facet_pose[facet]), tuple(features))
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
    """Follow q(t) = cos t origin + sin t direction from t = theta0 while vertex v is lowest;
    return the configuration where another vertex first becomes as low, and its index."""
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
    """The motion from q given the lowest vertices ``active``."""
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
    """The edge or vertex of a facet nearest the COG projected onto it (the COG is the origin)."""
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
        splits = ptr[1:-1]
        self.region_corners = np.split(arc_from, splits)
        self.region_neighbours = np.split(arc_vertex, splits)
        self.charts = np.split(chart, splits)
        self.exit_arc = np.split(self.arc_exit, splits)
        self.edge_facets: Dict[Tuple[int, int], List[int]] = {}
        for v, w, f, g in zip(owner.tolist(), arc_vertex.tolist(), arc_from.tolist(),
                              arc_to.tolist()):
            facets = self.edge_facets.setdefault((min(v, w), max(v, w)), [])
            for x in (f, g):
                if x not in facets:
                    facets.append(x)
        self.facet_vertices = self._facet_polygons(hull)
        self.facet_pose = np.full(len(hull.facets), -1, dtype=int)
        for pose in poses:
            self.facet_pose[int(np.argmax(self.normals @ pose.normal))] = pose.id
        self.facet_final = np.full(len(hull.facets), -1, dtype=int)
        self.arcs: Dict[Tuple[int, int], Tuple[List[float], List[int]]] = {}
        self.sectors: Dict[int, '_RegionSectors'] = {}
        self.in_progress = set()

    def _facet_polygons(self, hull):
        """Each facet's corners counter-clockwise about its outward normal."""
        n_facets = len(hull.facets)
        members = np.bincount(self.arc_from, minlength=n_facets)
        polygons: List[Optional[np.ndarray]] = [None] * n_facets
        # A triangle that is a facet on its own keeps its (outward counter-clockwise) order.
        singles = np.bincount(hull.triangle_facet, minlength=n_facets) == 1
        corner_of = np.full(int(max(hull.triangles.max(), 0)) + 1, -1)
        corner_of[self._corner_ids] = np.arange(len(self._corner_ids))
        for t in np.flatnonzero(singles[hull.triangle_facet]):
            facet = int(hull.triangle_facet[t])
            ids = corner_of[hull.triangles[t]]
            if (ids >= 0).all() and members[facet] == 3:
                polygons[facet] = ids
        grouped: Dict[int, List[int]] = {}
        for v, f in zip(self.owner.tolist(), self.arc_from.tolist()):
            if polygons[f] is None:
                grouped.setdefault(f, []).append(v)
        for facet, ids in grouped.items():
            polygons[facet] = self._ordered_corners(facet, ids)
        return tuple(p if p is not None else np.zeros(0, dtype=int) for p in polygons)

    def _ordered_corners(self, facet, ids):
        """The facet's corners counter-clockwise about its outward normal."""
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

    def build(self) -> GaussMap:
        self._propagate_uniform_labels()
        limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(limit, 20 * len(self.verts) + 1000))
        try:
            for facet in np.flatnonzero(self.facet_final < 0).tolist():
                self.final_of_facet(facet)
            sectors = tuple(self.region_sectors(v) for v in range(len(self.verts)))
        finally:
            sys.setrecursionlimit(limit)
        return GaussMap(vertices=self.verts, facet_normals=self.normals,
                        facet_vertices=self.facet_vertices, facet_pose=self.facet_pose,
                        facet_final=self.facet_final,
                        region_corners=tuple(self.region_corners),
                        region_neighbours=tuple(self.region_neighbours),
                        region_frames=self.frames, region_references=self.references,
                        edge_facets={k: tuple(v) for k, v in self.edge_facets.items()},
                        sectors=sectors, poses=self.poses, size=self.size,
                        saddles=self._saddles())

    def _crease_geometry(self):
        """Per arc: crease (both sides slide into the edge), balance point inside the arc,
        the balance point (A, 3) and the lower end facet."""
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

    def _propagate_uniform_labels(self):
        """Vectorised first pass: the final pose of every facet and vertex region whose flow
        reaches a single pose, by fixed-point iteration; the rest is left to the exact
        sector computation."""
        verts, normals = self.verts, self.normals
        n_facets, h = len(normals), len(verts)
        final = self.facet_pose.copy()
        # Where each unstable facet tips: across an edge (to a facet) or about a vertex.
        tip_facet = np.full(n_facets, -1)
        tip_vertex = np.full(n_facets, -1)
        lengths = np.array([len(ids) for ids in self.facet_vertices])
        usable = (final < 0) & (lengths >= 3)
        if usable.any():
            facet_of = np.repeat(np.flatnonzero(usable), lengths[usable])
            first = np.concatenate([self.facet_vertices[f] for f in np.flatnonzero(usable)])
            second = np.concatenate([np.roll(self.facet_vertices[f], -1)
                                     for f in np.flatnonzero(usable)])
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
            for facet, u, w in zip(facets[on_edge].tolist(), first[best][on_edge].tolist(),
                                   second[best][on_edge].tolist()):
                across = [g for g in self.edge_facets.get((min(u, w), max(u, w)), ())
                          if g != facet]
                if len(across) == 1:
                    tip_facet[facet] = across[0]
        crease, inside, _, lower = self._crease_geometry()
        passing = self.arc_exit & ~crease
        starts = self.ptr[:-1]
        region = np.full(h, -1)          # -1 unknown, -2 not a single pose
        big = np.iinfo(np.int64).max // 2
        for _ in range(4 * (h + n_facets)):
            changed = False
            pending = final < 0
            take = pending & (tip_facet >= 0)
            take[take] &= final[tip_facet[take]] >= 0
            take2 = pending & (tip_vertex >= 0)
            take2[take2] &= region[tip_vertex[take2]] >= 0
            if take.any() or take2.any():
                final[take] = final[tip_facet[take]]
                final[take2] = region[tip_vertex[take2]]
                changed = True
            label_a = np.where(inside, final[self.arc_from], final[lower])
            label_b = np.where(inside, final[self.arc_to], final[lower])
            through = region[self.arc_vertex]
            label_a = np.where(passing, through, label_a)
            label_b = np.where(passing, through, label_b)
            exits = self.arc_exit
            unknown = np.maximum.reduceat((exits & ((label_a == -1) | (label_b == -1)))
                                          .astype(int), starts)
            mixed = np.maximum.reduceat((exits & ((label_a == -2) | (label_b == -2)))
                                        .astype(int), starts)
            low = np.minimum.reduceat(np.where(exits, np.minimum(label_a, label_b), big),
                                      starts)
            high = np.maximum.reduceat(np.where(exits, np.maximum(label_a, label_b), -big),
                                       starts)
            new = np.where(unknown > 0, -1, np.where((mixed > 0) | (low != high), -2, low))
            new = np.where(region == -1, new, region)
            if (new != region).any():
                region = new
                changed = True
            if not changed:
                break
        known = final >= 0
        self.facet_final[known] = final[known]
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
        for v in np.flatnonzero(region >= 0).tolist():
            self.sectors[v] = _RegionSectors(np.array([-np.pi]), np.array([region[v]]),
                                             np.array([region_area[v]]), np.zeros(0))

    def _saddles(self):
        """Every edge balance point inside its arc, with the poses on its two sides."""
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
            out.append(Saddle(height, balance[k], edge,
                              (int(self.facet_final[self.arc_from[k]]),
                               int(self.facet_final[self.arc_to[k]]))))
        out.sort(key=lambda saddle: (saddle.height, saddle.edge))
        return tuple(out)

    def _enter(self, key):
        if key in self.in_progress:
            raise TumblingError(f'tumbling cycle through {key}')
        self.in_progress.add(key)

    def final_of_facet(self, facet) -> int:
        if self.facet_final[facet] >= 0:
            return int(self.facet_final[facet])
        if self.facet_pose[facet] >= 0:
            self.facet_final[facet] = self.facet_pose[facet]
            return int(self.facet_pose[facet])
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
        """Labels along exit arc k of region v: (fractions of the chart chord from corner k to
        corner k + 1 where the label changes, labels of the pieces)."""
        key = (v, k)
        if key in self.arcs:
            return self.arcs[key]
        self._enter(key)
        corners = self.region_corners[v]
        f1, f2 = corners[k], corners[(k + 1) % len(corners)]
        n1, n2 = self.normals[f1], self.normals[f2]
        w = int(self.region_neighbours[v][k])
        verts = self.verts
        if verts[w] @ (verts[w] - verts[v]) > 0.0:
            # Both sides slide into the crease: split at the edge's balance point.
            normal = cross3(n1, n2)
            normal /= np.linalg.norm(normal)
            balance = verts[v] - (verts[v] @ normal) * normal
            balance /= np.linalg.norm(balance)
            inside = (cross3(n1, balance) @ normal > 0.0) and \
                (cross3(balance, n2) @ normal > 0.0)
            if inside:
                fraction = _chord_fraction(self._chart(v, np.array([n1, balance, n2])))
                result = ([fraction[1]], [self.final_of_facet(f1), self.final_of_facet(f2)])
            else:
                lower = f1 if verts[v] @ n1 < verts[v] @ n2 else f2
                result = ([], [self.final_of_facet(lower)])
        else:
            result = self.pull_back(v, w, n1, n2)
        result = _merge_labels(*result)
        self.in_progress.discard(key)
        self.arcs[key] = result
        return result

    def pull_back(self, v, w, n1, n2):
        """Labels along the arc n1 -> n2 through which the flow passes into region w."""
        target = self.region_sectors(w)
        if len(target.changes) == 0:
            return [], [int(target.labels[0])]
        ends = self._chart(w, np.array([n1, n2]))
        angles = self._relative_angle(w, ends)
        lo, hi = sorted(angles)
        inside = target.changes[(target.changes > lo) & (target.changes < hi)]
        if len(inside) == 0:
            return [], [target.label_at(0.5 * (lo + hi))]
        points = [_ray_chord_point(ends[0], ends[1], angle + self.references[w])
                  for angle in inside]
        lifted = np.array([_lift(self.frames[w], xy) for xy in points])
        fractions = list(_chord_fraction(self._chart(v, np.vstack([n1, lifted, n2])))[1:-1])
        order = np.argsort(fractions)
        fractions = [fractions[i] for i in order]
        bounds = np.concatenate([[angles[0]], inside[order] if angles[0] < angles[1]
                                 else inside[order], [angles[1]]])
        # The pieces' labels, from the angle midway between consecutive breaks.
        along = np.concatenate([[0.0], fractions, [1.0]])
        labels = []
        for a, b in zip(along[:-1], along[1:]):
            middle = ends[0] + 0.5 * (a + b) * (ends[1] - ends[0])
            chart_point = _lift(self.frames[w], middle)
            labels.append(target.label_at(float(self._relative_angle(
                w, self._chart(w, chart_point[None, :]))[0])))
        del bounds
        return fractions, labels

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
            breaks = list(self._relative_angle(v, chart))
            for k, fractions, _ in labelled:
                a, b = chart[k], chart[(k + 1) % n]
                for u in fractions:
                    breaks.append(float(self._relative_angle(v, a + u * (b - a))))
            breaks = np.unique(np.array(breaks))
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
        n = len(chart)
        frame = self.frames[v]
        reference = self.references[v]
        ends_low = _ray_on_edges(chart, exit_k, lows + reference)
        ends_high = _ray_on_edges(chart, exit_k, highs + reference)
        p = np.broadcast_to(frame[0], (len(lows), 3))
        area = spherical_triangle_area(p, _lift_many(frame, ends_low),
                                       _lift_many(frame, ends_high))
        if not origin_inside:
            middles = 0.5 * (lows + highs) + reference
            entry_k, _ = _ray_hits(chart, ~exits, middles, farthest=False)
            starts_low = _ray_on_edges(chart, entry_k, lows + reference)
            starts_high = _ray_on_edges(chart, entry_k, highs + reference)
            area = area - spherical_triangle_area(p, _lift_many(frame, starts_low),
                                                  _lift_many(frame, starts_high))
        del n
        return np.maximum(area, 0.0)


@dataclass(frozen=True)
class _RegionSectors:
    """The sectors of one vertex region, by angle about p_v relative to the region's centre.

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


def _chord_fraction(chart_points):
    """Position of chart points along the chord from the first to the last, in [0, 1]."""
    chord = chart_points[-1] - chart_points[0]
    return (chart_points - chart_points[0]) @ chord / (chord @ chord)


def _ray_chord_point(a, b, angle):
    """Where the ray from the chart origin at ``angle`` meets the line through a and b."""
    dx, dy = np.cos(angle), np.sin(angle)
    ex, ey = b[0] - a[0], b[1] - a[1]
    det = -dx * ey + dy * ex
    if abs(det) < 1e-300:
        return 0.5 * (a + b)
    u = (dx * a[1] - dy * a[0]) / det
    return a + u * (b - a)


def _ray_hits(chart, allowed, angles, farthest):
    """For rays at ``angles``, the allowed edge hit farthest (or nearest) and the fraction
    along it. chart : (n, 2);  allowed : (n,) bool;  angles : (r,)  ->  (r,) int, (r,) float"""
    a = chart
    b = np.roll(chart, -1, axis=0)
    edge = b - a
    dx, dy = np.cos(angles)[:, None], np.sin(angles)[:, None]
    det = -dx * edge[None, :, 1] + dy * edge[None, :, 0]
    with np.errstate(divide='ignore', invalid='ignore'):
        t = (-a[None, :, 0] * edge[None, :, 1] + a[None, :, 1] * edge[None, :, 0]) / det
        u = (dx * a[None, :, 1] - dy * a[None, :, 0]) / det
    valid = allowed[None, :] & (t > 0.0) & (u >= -1e-9) & (u <= 1.0 + 1e-9) & np.isfinite(t)
    score = np.where(valid, t if farthest else -t, -np.inf)
    best = np.argmax(score, axis=1)
    missed = ~valid[np.arange(len(angles)), best]
    if missed.any():
        # A ray grazing a corner misses by rounding: use the nearest allowed edge by angle.
        middle = 0.5 * (a + b)
        edge_angle = np.arctan2(middle[:, 1], middle[:, 0])
        gap = np.abs(np.mod(angles[missed, None] - edge_angle[None, :] + np.pi, 2 * np.pi)
                     - np.pi)
        gap[:, ~allowed] = np.inf
        best[missed] = np.argmin(gap, axis=1)
    fraction = np.clip(u[np.arange(len(angles)), best], 0.0, 1.0)
    return best, np.nan_to_num(fraction, nan=0.5)


def _ray_on_edges(chart, edges, angles):
    """Points where rays at ``angles`` meet the lines of chart edges ``edges``: (r, 2)."""
    a = chart[edges]
    b = np.roll(chart, -1, axis=0)[edges]
    edge = b - a
    dx, dy = np.cos(angles), np.sin(angles)
    det = -dx * edge[:, 1] + dy * edge[:, 0]
    with np.errstate(divide='ignore', invalid='ignore'):
        u = (dx * a[:, 1] - dy * a[:, 0]) / det
    u = np.clip(np.nan_to_num(u, nan=0.5), 0.0, 1.0)
    return a + u[:, None] * edge


def _lift_many(frame, xy):
    points = frame[0][None, :] + xy[:, :1] * frame[1][None, :] + xy[:, 1:] * frame[2][None, :]
    return points / np.linalg.norm(points, axis=1)[:, None]


def _convex_polygon_area(corners):
    """Area of the convex spherical polygon with ordered unit ``corners`` (k, 3)."""
    if len(corners) < 3:
        return 0.0
    first = np.broadcast_to(corners[0], (len(corners) - 2, 3))
    return float(spherical_triangle_area(first, corners[1:-1], corners[2:]).sum())


def _hull_topology(triangles, triangle_facet, n_points):
    """Corners and arcs of the merged-facet hull's Gauss map.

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


def _lift(frame, xy):
    point = frame[0] + xy[0] * frame[1] + xy[1] * frame[2]
    return point / np.linalg.norm(point)
