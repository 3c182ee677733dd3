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

"""Part builders shared by the planner core tests."""

import os

import numpy as np
import pybullet_data
import shapely.geometry
import trimesh

from pivot_planner.core import part_from_arrays

DIFFERENTIAL = os.path.join(pybullet_data.getDataPath(), 'differential')
PARTS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'parts')

# Like the paper's Fig. 3: a 9-gon extruded (18 vertices, 11 faces).
NOTCHED_OUTLINE = [(0, 0), (60, 0), (60, 40), (45, 40), (40, 20), (30, 30), (20, 20), (15, 40),
                   (0, 40)]


def mesh_part(mesh, **kwargs):
    return part_from_arrays(mesh.vertices, mesh.faces, **kwargs)


def extrusion(outline, height):
    return trimesh.creation.extrude_polygon(shapely.geometry.Polygon(outline), height)


def random_extrusion(seed, n=9):
    """Return a seeded random non-convex polygon (star about its centre), extruded."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(10.0, 30.0, n)
    outline = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    polygon = shapely.geometry.Polygon(outline)
    if not polygon.is_valid:
        polygon = polygon.buffer(0)
    return trimesh.creation.extrude_polygon(polygon, rng.uniform(8.0, 25.0))
