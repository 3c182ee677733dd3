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
Exact test of whether points lie within a distance of a triangle surface.

Used by core/symmetry.py to verify a candidate symmetry: the moved surface must lie on the
surface again. Every triangle is covered by samples of its own, no point of it farther than
``spacing`` from one of them, so the triangles within the distance d of a point are among
those of the samples within d + spacing: the test neither accepts a point that is farther nor
refuses one that is nearer (up to rounding). A cheap upper bound (the nearest sample, or the
plane of a nearest sample's triangle that the point projects into) settles most points first.
"""

import numpy as np
from scipy.spatial import cKDTree
from trimesh.triangles import closest_point

__all__ = ['SurfaceDistanceTest', 'covering_samples']

# About this many samples cover the surface (fewer when many triangles are slivers).
COVERING_SAMPLES = 20000
# Nearest samples whose triangles bound a point's distance before the exact test.
_NEIGHBOURS = 4


class SurfaceDistanceTest:
    """Whether points lie within ``distance`` of the surface of ``triangles`` (k, 3, 3)."""

    def __init__(self, triangles, distance: float, samples: int = COVERING_SAMPLES):
        self.triangles = np.asarray(triangles, dtype=np.float64)
        self.distance = float(distance)
        edge1 = self.triangles[:, 1] - self.triangles[:, 0]
        edge2 = self.triangles[:, 2] - self.triangles[:, 0]
        cross = np.cross(edge1, edge2)
        doubled = np.linalg.norm(cross, axis=1)
        self.spacing = covering_spacing(self.triangles, 0.5 * doubled, samples)
        points, self.sample_triangle = covering_samples(self.triangles, self.spacing)
        self.tree = cKDTree(points)
        # Per triangle: the edges from its first corner, its unit normal and the inverse Gram
        # matrix of the edges (packed 00, 01, 11), for barycentric projections. A needle
        # triangle gets NaN: nothing projects into it (the exact test still measures it).
        self.edge1, self.edge2 = edge1, edge2
        with np.errstate(divide='ignore', invalid='ignore'):
            self.normals = cross / doubled[:, None]
            d11 = np.einsum('ki,ki->k', edge1, edge1)
            d12 = np.einsum('ki,ki->k', edge1, edge2)
            d22 = np.einsum('ki,ki->k', edge2, edge2)
            determinant = d11 * d22 - d12 * d12
            self.gram = np.column_stack([d22, -d12, d11]) / np.where(
                determinant > 1e-12 * np.maximum(d11, d22) ** 2, determinant, np.nan)[:, None]

    def within(self, points) -> bool:
        """
        Tell whether every point of ``points`` (m, 3) lies within the distance of the surface.

        Points the upper bound does not settle are measured exactly, worst first and in growing
        batches, so that a false answer costs a few points.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        # A lower bound first: every surface point lies within the spacing of a sample, so a
        # point whose nearest sample is farther than distance + spacing is off the surface
        # (most candidate symmetries of an asymmetric part fail here, at a k-d tree query).
        nearest_sample, _ = self.tree.query(points)
        if (nearest_sample > self.distance + self.spacing).any():
            return False
        bound = self.bounds(points)
        suspects = np.flatnonzero(bound > self.distance)
        suspects = suspects[np.argsort(-bound[suspects])]
        start, batch = 0, 16
        while start < len(suspects):
            if not self.near(points[suspects[start:start + batch]]).all():
                return False
            start, batch = start + batch, 8 * batch
        return True

    def bounds(self, points) -> np.ndarray:
        """
        Return (m,) upper bounds of the distances of ``points`` (m, 3) to the surface.

        The nearest sample's distance, or the distance to the plane of one of the nearest samples'
        triangles that the point projects into.
        """
        gap, nearest = self.tree.query(points, k=min(_NEIGHBOURS, self.tree.n))
        gap, nearest = gap.reshape(len(points), -1), nearest.reshape(len(points), -1)
        bound = gap[:, 0].copy()
        rows = np.flatnonzero(bound > self.distance)
        if len(rows) == 0:
            return bound
        triangle = self.sample_triangle[nearest[rows]]                # (m, k)
        offset = points[rows, None, :] - self.triangles[triangle, 0]  # (m, k, 3)
        along1 = np.einsum('mki,mki->mk', offset, self.edge1[triangle])
        along2 = np.einsum('mki,mki->mk', offset, self.edge2[triangle])
        gram = self.gram[triangle]                                    # (m, k, 3)
        u = gram[..., 0] * along1 + gram[..., 1] * along2
        v = gram[..., 1] * along1 + gram[..., 2] * along2
        inside = (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0)
        height = np.abs(np.einsum('mki,mki->mk', offset, self.normals[triangle]))
        bound[rows] = np.minimum(bound[rows], np.where(inside, height, np.inf).min(axis=1))
        return bound

    def near(self, points) -> np.ndarray:
        """(m,) bool, exact: a triangle lies within the distance of each of ``points``."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        found = self.tree.query_ball_point(points, self.distance + self.spacing)
        owner = np.repeat(np.arange(len(points)), [len(f) for f in found])
        result = np.zeros(len(points), dtype=bool)
        if len(owner) == 0:
            return result
        triangle = self.sample_triangle[np.concatenate(found).astype(np.int64)]
        pairs = np.unique(owner * len(self.triangles) + triangle)
        owner, triangle = np.divmod(pairs, len(self.triangles))
        gap = np.linalg.norm(closest_point(self.triangles[triangle], points[owner])
                             - points[owner], axis=1)
        result[owner[gap <= self.distance]] = True
        return result


def covering_spacing(triangles, areas, samples: int = COVERING_SAMPLES) -> float:
    """Return a spacing for which covering_samples gives at most about ``samples`` samples."""
    spacing = np.sqrt(areas.sum() / samples)
    for _ in range(3):
        _, _, _, rows, short = _rows(triangles, spacing)
        count = int(((rows + 1) * (1 + np.ceil(short / spacing))).sum())
        if count <= samples:
            break
        spacing *= np.sqrt(count / samples)
    return float(spacing)


def _rows(triangles, spacing):
    """
    Return the sample rows of each triangle.

    Per triangle: its apex (the corner opposite the shortest edge), the two edges from it, the
    number of rows parallel to the short edge, ceil(longest edge / spacing), and the short edge's
    length.
    """
    edges = np.stack([triangles[:, 2] - triangles[:, 1], triangles[:, 0] - triangles[:, 2],
                      triangles[:, 1] - triangles[:, 0]], axis=1)     # opposite each corner
    lengths = np.linalg.norm(edges, axis=2)
    apex = np.argmin(lengths, axis=1)
    index = np.arange(len(triangles))
    a = triangles[index, apex]
    b = triangles[index, (apex + 1) % 3]
    c = triangles[index, (apex + 2) % 3]
    rows = np.maximum(1, np.ceil(lengths.max(axis=1) / spacing)).astype(np.int64)
    return a, b - a, c - a, rows, lengths[index, apex]


def _ramp(counts):
    """For counts (r,): per item j of each run of counts[i] + 1 items, j / max(counts[i], 1)."""
    lengths = counts + 1
    run = np.repeat(np.arange(len(counts)), lengths)
    position = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    return run, position / np.maximum(counts[run], 1)


def covering_samples(triangles, spacing):
    """
    Return samples (s, 3) covering every triangle within ``spacing``, and each one's triangle.

    Row i of n (t = i / n) runs from a + t (b - a) to a + t (c - a) with ceil(t |bc| / s) + 1
    evenly spaced samples. A point a + t ((1 - u) (b - a) + u (c - a)) of the triangle is within
    |t - t_i| max(|ab|, |ac|) <= longest / (2 n) <= s / 2 of the point at the same u on its
    nearest row, which is within s / 2 of a sample of that row.
    """
    a, ab, ac, rows, short = _rows(np.asarray(triangles, dtype=np.float64), spacing)
    owner, t = _ramp(rows)
    across = np.ceil(t * short[owner] / spacing).astype(np.int64)
    row, u = _ramp(across)
    triangle = owner[row]
    t = t[row][:, None]
    points = a[triangle] + t * ((1.0 - u)[:, None] * ab[triangle] + u[:, None] * ac[triangle])
    return points, triangle
