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
A bounded triangle mesh for display: vertex-clustering decimation of a part's surface.

The planner publishes the part in each of its stable poses as RViz markers; a marker of the
full mesh was most of load_part's cost (a 131k-triangle part: 12 s and gigabytes of message
for its poses). Display needs the shape, not every triangle: vertices are snapped to a grid
whose cell is as fine as the bound allows, triangles that collapse are dropped
(Rossignac-Borrel vertex clustering). ROS-free.
"""

from typing import Tuple

import numpy as np

__all__ = ['MAX_MARKER_TRIANGLES', 'decimate']

# Triangles of the part shown per stable pose marker.
MAX_MARKER_TRIANGLES = 5000


def decimate(vertices, triangles, max_triangles: int = MAX_MARKER_TRIANGLES
             ) -> Tuple[np.ndarray, np.ndarray]:
    """
    At most ``max_triangles`` triangles approximating the mesh (the mesh itself if small).

    vertices : (n, 3) float
    triangles : (k, 3) int
    Returns (vertices (n', 3) float, triangles (k', 3) int), k' <= max_triangles: each
    vertex is the mean of the vertices in its grid cell, the triangles keep their winding.
    """
    vertices = np.asanyarray(vertices, dtype=np.float64)
    triangles = np.asanyarray(triangles, dtype=np.int64)
    if max_triangles < 1:
        raise ValueError(f'max_triangles must be >= 1, got {max_triangles}')
    if len(triangles) <= max_triangles:
        return vertices, triangles
    low = vertices.min(axis=0)
    extent = float((vertices.max(axis=0) - low).max())
    # Cells per axis: a box-like surface on a grid of c cells per axis keeps about 12 c^2
    # triangles; start finer than that and coarsen until the bound holds.
    cells = max(2, int(np.sqrt(max_triangles / 2.0)))
    while True:
        result = _cluster(vertices, triangles, low, extent / cells)
        if len(result[1]) <= max_triangles or cells <= 1:
            return result
        cells = max(1, int(cells / 1.4))


def _cluster(vertices, triangles, low, cell):
    keys = np.floor((vertices - low) / cell).astype(np.int64)
    _, labels, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    labels = labels.reshape(-1)
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, labels, vertices)
    merged /= counts[:, None]
    new = labels[triangles]
    keep = (new[:, 0] != new[:, 1]) & (new[:, 1] != new[:, 2]) & (new[:, 0] != new[:, 2])
    new = new[keep]
    # Two triangles on the same three cells (either winding) show the same patch once.
    _, first = np.unique(np.sort(new, axis=1), axis=0, return_index=True)
    return merged, new[np.sort(first)]
