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
Convex hull and stable poses of a part (paper Sec. III and V).

A stable pose is a planar facet F of the convex hull on which the part rests when the gravity
direction in the part frame equals F's outward normal; it is stable when the COG projected
along the normal lies strictly inside F.
Pose ids: poses sorted by ascending COG height (most stable first), ties broken by the
normal's components (x, then y, then z, rounded to 1e-9), so ids are deterministic.
"""

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from scipy.spatial import ConvexHull
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .errors import NoStablePoseError
from .part_model import PartModel
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['HullFacet', 'StablePose', 'ConvexHullModel', 'convex_hull', 'stable_poses',
           'cog_height']


@dataclass(frozen=True)
class HullFacet:
    """
    A planar facet of the convex hull.

    normal : (3,) float   outward unit normal
    polygon : (p, 3) float   vertices, counter-clockwise seen from outside
    """

    normal: np.ndarray
    offset: float          # normal . x for every x on the facet
    polygon: np.ndarray


@dataclass(frozen=True)
class StablePose:
    """
    A stable pose: the part rests on hull facet ``polygon`` with gravity along ``normal``.

    normal : (3,) float   outward unit normal of the support facet, part frame
    polygon : (p, 3) float   support facet, counter-clockwise seen from outside
    """

    id: int
    normal: np.ndarray
    polygon: np.ndarray
    com_height: float      # COG height above the table in this pose
    margin: float          # distance of the projected COG to the facet boundary


@dataclass(frozen=True)
class ConvexHullModel:
    """
    Convex hull of a part as merged planar facets.

    vertices : (h, 3) float   hull vertices
    triangles : (t, 3) int    the hull's triangles as indices into the part's vertices,
                              counter-clockwise seen from outside
    triangle_facet : (t,) int the merged facet each triangle belongs to
    """

    vertices: np.ndarray
    facets: Tuple[HullFacet, ...]
    triangles: np.ndarray
    triangle_facet: np.ndarray


def convex_hull(part: PartModel, tolerances: Tolerances = DEFAULT_TOLERANCES) -> ConvexHullModel:
    """Convex hull of the part with coplanar hull triangles merged into planar facets."""
    hull = ConvexHull(part.vertices)
    normals = hull.equations[:, :3]
    offsets = -hull.equations[:, 3]
    simplices = hull.simplices
    neighbours = hull.neighbors
    rows = np.repeat(np.arange(len(simplices)), 3)
    cols = neighbours.reshape(-1)
    cosine = np.einsum('ij,ij->i', normals[rows], normals[cols])
    # Coplanar when the normals agree and the neighbour's vertices lie on this plane.
    distance = np.abs(np.einsum('ijk,ik->ij', part.vertices[simplices[cols]], normals[rows])
                      - offsets[rows, None]).max(axis=1)
    merge = (cosine >= np.cos(tolerances.coplanar_angle)) & \
        (distance <= tolerances.coplanar_distance * part.size)
    graph = coo_matrix((np.ones(int(merge.sum())), (rows[merge], cols[merge])),
                       shape=(len(simplices), len(simplices)))
    n_groups, labels = connected_components(graph, directed=False)
    areas = 0.5 * np.linalg.norm(np.cross(
        part.vertices[simplices[:, 1]] - part.vertices[simplices[:, 0]],
        part.vertices[simplices[:, 2]] - part.vertices[simplices[:, 0]]), axis=1)
    facets = []
    for group in range(n_groups):
        members = np.flatnonzero(labels == group)
        normal = (normals[members] * areas[members, None]).sum(axis=0)
        if np.linalg.norm(normal) == 0.0:
            normal = normals[members[0]]
        normal = normal / np.linalg.norm(normal)
        corner_ids = np.unique(simplices[members])
        corners = part.vertices[corner_ids]
        offset = float((corners @ normal).max())
        facets.append(HullFacet(normal=normal, offset=offset,
                                polygon=_convex_polygon(corners, normal)))
    triangles = simplices.copy()
    corner = part.vertices[triangles]
    turned = np.einsum('ij,ij->i', np.cross(corner[:, 1] - corner[:, 0],
                                            corner[:, 2] - corner[:, 0]), normals) < 0.0
    triangles[turned] = triangles[turned][:, ::-1]
    return ConvexHullModel(vertices=part.vertices[hull.vertices], facets=tuple(facets),
                           triangles=triangles, triangle_facet=labels.astype(int))


def stable_poses(part: PartModel, min_margin: float = 0.0,
                 tolerances: Tolerances = DEFAULT_TOLERANCES,
                 hull: Optional[ConvexHullModel] = None) -> Tuple[StablePose, ...]:
    """
    Return the stable poses of a part, in id order (see module docstring).

    ``min_margin`` drops poses whose stability margin (in the part's units) is below it.
    ``hull`` is convex_hull(part, tolerances) when already computed.
    Raises NoStablePoseError when the COG lies outside the convex hull.
    """
    hull = convex_hull(part, tolerances) if hull is None else hull
    com = part.com
    candidates = []
    for facet in hull.facets:
        height = facet.offset - float(facet.normal @ com)
        if height < -tolerances.stability_margin * part.size:
            raise NoStablePoseError(
                f'{part.source}: centre of gravity {com.tolist()} lies outside the convex hull '
                f'(beyond the facet with normal {np.round(facet.normal, 6).tolist()} by '
                f'{-height:.6g}); the part has no stable pose')
        margin = _inside_margin(facet.polygon, facet.normal, com)
        if margin > tolerances.stability_margin * part.size and margin >= min_margin:
            candidates.append((height, facet, margin))
    if not candidates:
        raise NoStablePoseError(f'{part.source}: no hull facet has the projected COG inside it '
                                f'by at least min_margin={min_margin}')
    candidates.sort(key=lambda item: (round(item[0] / part.size, 9),
                                      *np.round(item[1].normal, 9).tolist()))
    return tuple(StablePose(id=index, normal=facet.normal, polygon=facet.polygon,
                            com_height=height, margin=margin)
                 for index, (height, facet, margin) in enumerate(candidates))


def cog_height(hull_vertices: np.ndarray, com: np.ndarray, down: np.ndarray) -> np.ndarray:
    """
    COG height above the table for gravity directions ``down`` (part frame).

    h(q) = max over hull vertices v of (v - c) . q.
    hull_vertices : (h, 3) float;  down : (3,) or (k, 3) float unit vectors
    """
    down = np.atleast_2d(down)
    return ((hull_vertices - com) @ down.T).max(axis=0)


def cross3(a, b) -> np.ndarray:
    """Cross product of two (3,) vectors (np.cross costs ~40 us on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _plane_basis(normal):
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = cross3(normal, helper)
    u /= np.linalg.norm(u)
    return u, cross3(normal, u)


def _convex_polygon(points, normal):
    """Vertices of the convex polygon spanned by coplanar ``points``, CCW about ``normal``."""
    if len(points) == 3:
        turn = cross3(points[1] - points[0], points[2] - points[0]) @ normal
        return points if turn > 0.0 else points[::-1]
    u, v = _plane_basis(normal)
    flat = np.column_stack([points @ u, points @ v])
    order = np.lexsort((flat[:, 1], flat[:, 0]))
    flat, points = flat[order], points[order]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for index in range(len(flat)):
        while len(lower) >= 2 and cross(flat[lower[-2]], flat[lower[-1]], flat[index]) <= 0:
            lower.pop()
        lower.append(index)
    for index in reversed(range(len(flat))):
        while len(upper) >= 2 and cross(flat[upper[-2]], flat[upper[-1]], flat[index]) <= 0:
            upper.pop()
        upper.append(index)
    ring = lower[:-1] + upper[:-1]
    return points[ring]


def _inside_margin(polygon, normal, point):
    """Signed in-plane distance of ``point`` projected on the facet to its boundary."""
    u, v = _plane_basis(normal)
    flat = np.column_stack([polygon @ u, polygon @ v])
    target = np.array([point @ u, point @ v])
    start = flat
    end = np.roll(flat, -1, axis=0)
    edge = end - start
    length = np.linalg.norm(edge, axis=1)
    # CCW polygon: inside is to the left of each edge.
    signed = (edge[:, 0] * (target[1] - start[:, 1]) - edge[:, 1] * (target[0] - start[:, 0]))
    return float((signed / length).min())
