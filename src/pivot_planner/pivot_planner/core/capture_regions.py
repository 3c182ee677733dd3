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
Capture regions of the stable poses (Kriegman; paper Sec. VI).

The energy barrier u*(f) of stable pose f is the height of the lowest saddle (edge balance
point) whose two downhill sides end on f and on another pose: below that height f's sublevel
set cannot leave f's basin. The capture region C(f) is the component of {q : h(q) < u*(f)}
that holds f, which is exactly {q in basin(f) : h(q) < u*(f)}, since a point of the basin
descends to f without climbing. Any dissipative motion released at rest inside C(f) ends on f.

In the vertex region of v, h(q) = (v - c) . q, so the level set h = u* is the circle of angular
radius acos(u*/|v - c|) about p_v (Eq. 4); the boundary of C(f) is a set of such arcs.
"""

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from .errors import UnknownPoseError
from .tumbling import GaussMap, settled_pose

__all__ = ['CaptureRegions', 'BoundaryArc', 'capture_regions']


@dataclass(frozen=True)
class BoundaryArc:
    """
    One circular arc of a capture region's boundary (Eq. 4).

    q(t) = cos(t) i + sin(t) j + k for t in [t_start, t_end], part frame unit vectors.
    i, j, k : (3,) float
    """

    pose_id: int
    vertex: int
    i: np.ndarray
    j: np.ndarray
    k: np.ndarray
    t_start: float
    t_end: float

    def points(self, count: int = 32) -> np.ndarray:
        """(count, 3) points along the arc."""
        t = np.linspace(self.t_start, self.t_end, count)
        return np.cos(t)[:, None] * self.i + np.sin(t)[:, None] * self.j + self.k


@dataclass(frozen=True)
class CaptureRegions:
    """
    Barriers and capture regions of every stable pose of one part.

    barriers : (m,) float   u*(f) in the part's units (inf for a part with one stable pose)
    """

    gauss: GaussMap
    barriers: np.ndarray

    def contains(self, pose_id: int, configurations, margin: float = 0.0) -> np.ndarray:
        """
        Tell which configurations (k, 3) lie in C(pose_id): (k,) bool.

        A configuration lies in it at least ``margin`` (part units) below its barrier.
        """
        self._check(pose_id)
        q = np.atleast_2d(np.asarray(configurations, dtype=np.float64))
        q = q / np.linalg.norm(q, axis=1)[:, None]
        below = self.gauss.height(q) < self.barriers[pose_id] - margin
        result = np.zeros(len(q), bool)
        if below.any():
            result[below] = settled_pose(self.gauss, q[below]) == pose_id
        return result

    def well_depths(self) -> np.ndarray:
        """
        Return the depth (m,) of each pose's energy well: u*(f) minus the COG height on f.

        How far the COG must rise before a part resting on f can roll on to another pose (inf for a
        part with one pose).
        """
        return self.barriers - np.array([pose.com_height for pose in self.gauss.poses])

    def depth(self, pose_id: int, configurations) -> np.ndarray:
        """(k,) float: u*(f) - h(q), how far below the barrier a configuration lies."""
        self._check(pose_id)
        return self.barriers[pose_id] - self.gauss.height(configurations)

    def boundary(self, pose_id: int) -> Tuple[BoundaryArc, ...]:
        """Return the boundary of C(pose_id) as circular arcs (empty when u* is infinite)."""
        self._check(pose_id)
        barrier = float(self.barriers[pose_id])
        if not np.isfinite(barrier):
            return ()
        arcs = []
        gauss = self.gauss
        for v in range(len(gauss.vertices)):
            sectors = gauss.sectors[v]
            if pose_id not in sectors.labels:
                continue
            radius_3d = float(np.linalg.norm(gauss.vertices[v]))
            if barrier >= radius_3d:
                continue
            cos_psi = barrier / radius_3d
            chart_radius = np.sqrt(1.0 - cos_psi ** 2) / cos_psi
            frame = gauss.region_frames[v]
            corners = gauss.facet_normals[gauss.region_corners[v]] @ frame.T
            chart = corners[:, 1:] / corners[:, :1]
            reference = gauss.region_references[v]
            cut = _circle_polygon_angles(chart, chart_radius)
            if len(cut) == 0:
                continue
            cut = np.mod(cut - reference + np.pi, 2.0 * np.pi) - np.pi
            cuts = np.unique(np.concatenate([cut, sectors.changes, [-np.pi, np.pi]]))
            sin_psi = np.sqrt(1.0 - cos_psi ** 2)
            i_vec, j_vec, k_vec = sin_psi * frame[1], sin_psi * frame[2], cos_psi * frame[0]
            for low, high in zip(cuts[:-1], cuts[1:]):
                if high - low < 1e-12:
                    continue
                middle = 0.5 * (low + high)
                if sectors.label_at(middle) != pose_id:
                    continue
                angle = middle + reference
                if not _inside(chart, chart_radius * np.array([np.cos(angle), np.sin(angle)])):
                    continue
                arcs.append(BoundaryArc(pose_id, v, i_vec, j_vec, k_vec,
                                        float(low + reference), float(high + reference)))
        return tuple(_join(arcs))

    def _check(self, pose_id):
        if isinstance(pose_id, bool) or not isinstance(pose_id, (int, np.integer)) or \
                not 0 <= int(pose_id) < self.gauss.m:
            raise UnknownPoseError(f'stable pose id {pose_id!r} is out of range '
                                   f'0..{self.gauss.m - 1}')


def capture_regions(gauss: GaussMap) -> CaptureRegions:
    """
    Compute the energy barriers of every stable pose from the Gauss map's saddles.

    A transient pose keeps the level of its own pass (so well_depths reports its depth) but its
    capture region is empty: its basin counts for the pose it rolls into.
    """
    barriers = np.full(gauss.m, np.inf)
    for saddle in gauss.saddles:
        a, b = saddle.poses
        if a != b:
            barriers[a] = min(barriers[a], saddle.height)
            barriers[b] = min(barriers[b], saddle.height)
    for pose_id in gauss.transient:
        barriers[pose_id] = gauss.poses[pose_id].com_height + gauss.well_depths[pose_id]
    return CaptureRegions(gauss, barriers)


def _circle_polygon_angles(chart, radius):
    """Angles where the circle |x| = radius meets the edges of the chart polygon."""
    angles = []
    for k in range(len(chart)):
        a, b = chart[k], chart[(k + 1) % len(chart)]
        d = b - a
        qa, qb, qc = d @ d, 2.0 * (a @ d), a @ a - radius * radius
        disc = qb * qb - 4.0 * qa * qc
        if qa <= 0.0 or disc < 0.0:
            continue
        for u in ((-qb - np.sqrt(disc)) / (2 * qa), (-qb + np.sqrt(disc)) / (2 * qa)):
            if 0.0 <= u <= 1.0:
                point = a + u * d
                angles.append(np.arctan2(point[1], point[0]))
    if not angles:
        # No crossing: the circle lies wholly inside the polygon, or misses it.
        return np.array([0.0]) if _inside(chart, np.array([radius, 0.0])) else np.zeros(0)
    return np.array(angles)


def _inside(chart, point):
    edge = np.roll(chart, -1, axis=0) - chart
    rel = point - chart
    return bool((edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0] >= -1e-12).all())


def _join(arcs):
    """Merge arcs of one circle that continue each other."""
    out = []
    for arc in arcs:
        if out and out[-1].vertex == arc.vertex and abs(out[-1].t_end - arc.t_start) < 1e-12:
            prev = out.pop()
            arc = BoundaryArc(arc.pose_id, arc.vertex, arc.i, arc.j, arc.k, prev.t_start,
                              arc.t_end)
        out.append(arc)
    return out
