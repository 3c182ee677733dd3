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
A set of part types that none of the cell's tuning has seen.

Generated families and real CAD meshes, each written as a parts library (mesh + a YAML with
only `mesh`, `units`, `mu`, `density` and `default_target_pose`, as a new user would write
it).

Families (issue 16): thin plates 6-12 mm thick, crosses and L-brackets, rings and couplings,
parts with through-holes and deep notches, prisms of 5-12 sides, tall parts; real meshes: parts
of the differential in pybullet_data other than the bundled motor cover. The parts in HELD_OUT
are kept out of any tuning loop: look at their figures only after a change is made.

    python bench/part_set.py OUT_DIR [--only a,b]
"""

import argparse
import math
import os
import shutil

import numpy as np
import pybullet_data
from shapely.geometry import Point, Polygon, box
from shapely.ops import unary_union
import trimesh

DIFFERENTIAL = os.path.join(pybullet_data.getDataPath(), 'differential')

# Held out of every tuning loop (one per family where the family has several).
HELD_OUT = ('hinge_plate', 'u_channel', 'prism_7', 'coupling', 'spider_gear')


def _regular_polygon(sides, radius):
    angles = 2.0 * math.pi * np.arange(sides) / sides + math.pi / 2.0
    return Polygon(np.column_stack([radius * np.cos(angles), radius * np.sin(angles)]))


def _extrude(polygon, height):
    return trimesh.creation.extrude_polygon(polygon, height)


def _profiles():
    """Return name -> (mesh in mm, mu, density [kg/m^3], what it is)."""
    plates = {
        'plate_8': (trimesh.creation.box([45.0, 30.0, 8.0]), 0.5, 2700.0,
                    'thin aluminium plate 45 x 30 x 8 mm'),
        'hinge_plate': (_extrude(box(-25, -11, 25, 11).difference(
            unary_union([Point(-15, 0).buffer(3.5, 24), Point(15, 0).buffer(3.5, 24)])), 6.0),
            0.5, 7800.0, 'steel hinge leaf 50 x 22 x 6 mm with two 7 mm holes'),
        'cross_plate': (_extrude(unary_union([box(-24, -7, 24, 7), box(-7, -24, 7, 24)]), 10.0),
                        0.5, 2700.0, 'cross-shaped plate 48 mm, arms 14 mm, 10 mm thick'),
        'l_bracket': (_extrude(unary_union([box(0, 0, 40, 8), box(0, 0, 8, 30)]), 25.0),
                      0.5, 2700.0, 'L-bracket 40 x 30 mm, 8 mm walls, 25 mm long'),
        'u_channel': (_extrude(box(-20, 0, 20, 30).difference(box(-13, 7, 13, 31)), 20.0),
                      0.5, 2700.0, 'U-channel 40 x 30 mm with a 23 mm deep notch, 20 mm long'),
        't_profile': (_extrude(unary_union([box(-20, 22, 20, 30), box(-5, 0, 5, 30)]), 18.0),
                      0.5, 2700.0, 'T-profile 40 x 30 mm, 18 mm long'),
        'holed_block': (_extrude(box(-18, -14, 18, 14).difference(Point(0, 0).buffer(5.0, 24)),
                                 20.0), 0.5, 2700.0,
                        'block 36 x 28 x 20 mm with a 10 mm through-hole'),
        'ring': (_extrude(Point(0, 0).buffer(18.0, 12).difference(
            Point(0, 0).buffer(11.0, 12)), 10.0), 0.5, 7800.0,
            'steel ring 36 mm, bore 22 mm, 10 mm high (48-gon)'),
        'coupling': (_extrude(Point(0, 0).buffer(14.0, 12).difference(
            Point(0, 0).buffer(6.0, 12)), 30.0), 0.5, 2700.0,
            'round coupling 28 mm, bore 12 mm, 30 mm long (48-gon)'),
        'prism_5': (_extrude(_regular_polygon(5, 20.0), 15.0), 0.5, 1150.0,
                    'pentagonal prism, circumradius 20 mm, 15 mm high'),
        'prism_7': (_extrude(_regular_polygon(7, 18.0), 12.0), 0.5, 1150.0,
                    'heptagonal prism, circumradius 18 mm, 12 mm high'),
        'prism_12': (_extrude(_regular_polygon(12, 18.0), 14.0), 0.5, 1150.0,
                     '12-sided prism, circumradius 18 mm, 14 mm high'),
        'tall_hex': (_extrude(_regular_polygon(6, 10.0), 50.0), 0.5, 2700.0,
                     'tall hexagonal bar, circumradius 10 mm, 50 mm long'),
    }
    return plates


REAL = {
    # name -> (pybullet_data differential mesh, mu, density, what it is)
    'pinion': ('diff_pinion.stl', 0.5, 7800.0,
               'bevel pinion of the differential (14.8k triangles)'),
    'spider_gear': ('diff_spider.stl', 0.5, 7800.0, 'spider gear of the differential'),
    'side_gear': ('diff_side.stl', 0.5, 7800.0, 'side gear of the differential'),
    'diff_arm': ('diff_arm.stl', 0.5, 2700.0, 'arm of the differential, 50 mm long'),
    'carrier_cover': ('diff_carrier_cover.stl', 0.6, 1150.0, 'carrier cover of the differential'),
}


def part_names():
    return sorted(list(_profiles()) + list(REAL))


def write_part_set(directory, only=None):
    """Write the part set (or the parts named in ``only``) to ``directory``; returns the names."""
    os.makedirs(directory, exist_ok=True)
    written = []
    profiles = _profiles()
    for name in part_names():
        if only and name not in only:
            continue
        if name in profiles:
            mesh, mu, density, what = profiles[name]
            mesh_file = f'{name}.stl'
            mesh.export(os.path.join(directory, mesh_file))
        else:
            source, mu, density, what = REAL[name]
            mesh_file = source
            shutil.copy(os.path.join(DIFFERENTIAL, source), directory)
        with open(os.path.join(directory, f'{name}.yaml'), 'w', encoding='utf-8') as stream:
            stream.write(f'# {what}\nmesh: {mesh_file}\nunits: 0.001\nmu: {mu}\n'
                         f'density: {density}\ndefault_target_pose: 0\n')
        written.append(name)
    return written


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('out')
    parser.add_argument('--only', default='', help='comma-separated part names')
    args = parser.parse_args()
    only = [name for name in args.only.split(',') if name]
    unknown = sorted(set(only) - set(part_names()))
    if unknown:
        parser.error(f'unknown part(s) {", ".join(unknown)}; known: {", ".join(part_names())}')
    for name in write_part_set(args.out, only):
        print(name, '(held out)' if name in HELD_OUT else '')


if __name__ == '__main__':
    main()
