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

"""Generated non-convex test parts (metres): extrusions of shapely outlines, holes included."""

import shapely.geometry
import trimesh

from pivot_planner.core import part_from_arrays


def _extruded(polygon, height_mm, name):
    mesh = trimesh.creation.extrude_polygon(polygon, height_mm)
    return part_from_arrays(mesh.vertices, mesh.faces, scale=0.001, source=name)


def l_bracket():
    """40 x 30 mm legs, 6 mm thick, 20 mm wide."""
    outline = [(0, 0), (40, 0), (40, 6), (6, 6), (6, 30), (0, 30)]
    return _extruded(shapely.geometry.Polygon(outline), 20.0, 'l_bracket')


def u_channel():
    """36 x 24 mm, 6 mm walls around an 24 x 18 mm slot, 18 mm long."""
    outline = [(0, 0), (36, 0), (36, 24), (30, 24), (30, 6), (6, 6), (6, 24), (0, 24)]
    return _extruded(shapely.geometry.Polygon(outline), 18.0, 'u_channel')


def cross_plate():
    """Return a 50 mm cross of 14 mm arms, 8 mm thick."""
    a, b = 25.0, 7.0
    outline = [(-b, -a), (b, -a), (b, -b), (a, -b), (a, b), (b, b), (b, a), (-b, a), (-b, b),
               (-a, b), (-a, -b), (-b, -b)]
    return _extruded(shapely.geometry.Polygon(outline), 8.0, 'cross_plate')


def holed_plate():
    """Return a 40 x 30 x 10 mm plate with a 14 mm 16-gon through-hole."""
    plate = shapely.geometry.box(-20, -15, 20, 15)
    hole = shapely.geometry.Point(0, 0).buffer(7.0, quad_segs=4)
    return _extruded(plate.difference(hole), 10.0, 'holed_plate')


GENERATED = {'l_bracket': l_bracket, 'u_channel': u_channel, 'cross_plate': cross_plate,
             'holed_plate': holed_plate}
