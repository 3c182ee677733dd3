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
Planner benchmark (not a test): transition-matrix time against triangle count and m.

Run by `make bench`; prints a Markdown table and writes it to --out.
"""

import argparse
import os
import statistics
import time

import numpy as np
import pybullet_data
import shapely.geometry
import trimesh

from pivot_planner.core import part_from_arrays, plans_to_goal, stable_poses, transition_matrix

DIFFERENTIAL = os.path.join(pybullet_data.getDataPath(), 'differential')
NOTCHED = [(0, 0), (60, 0), (60, 40), (45, 40), (40, 20), (30, 30), (20, 20), (15, 40), (0, 40)]


def cases():
    yield 'Fig. 3-like extrusion', trimesh.creation.extrude_polygon(
        shapely.geometry.Polygon(NOTCHED), 30.0), 0.0
    for name in ('diff_motor_cover', 'diff_arm', 'diff_side', 'diff_pinion', 'diff_ring'):
        yield name, trimesh.load(os.path.join(DIFFERENTIAL, f'{name}.stl')), 1e-3
    # Midpoint subdivision keeps the geometry, hence m and the matrix: pure n scaling.
    side = trimesh.load(os.path.join(DIFFERENTIAL, 'diff_side.stl'))
    for times in (1, 2):
        side = side.subdivide()
        yield f'diff_side subdivided x{4 ** times}', side, 1e-3
    yield 'cylinder, 128 sections (marginal poses)', trimesh.creation.cylinder(
        radius=10.0, height=5.0, sections=128), 0.0


def timed(function, repeats):
    times = []
    for _ in range(repeats):
        begin = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - begin)
    return statistics.median(times), result


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--out', default=None)
    args = parser.parse_args()
    rows = ['| part | triangles | faces | m | star-shaped | stable poses [ms] | matrix [ms] '
            '| per arc [ms] | single-target arcs / m(m-1) |',
            '|---|---:|---:|---:|:---:|---:|---:|---:|---:|']
    for name, mesh, margin_fraction in cases():
        part = part_from_arrays(mesh.vertices, mesh.faces)
        margin = part.size * margin_fraction
        pose_time, poses = timed(lambda: stable_poses(part, min_margin=margin), 3)
        m = len(poses)
        repeats = 5 if part.n_triangles < 20000 else 1
        transition_matrix(part, poses[:2], 0.5)   # compile the kernels outside the timing
        matrix_time, matrix = timed(lambda: transition_matrix(part, poses, 0.5), repeats)
        _, arcs = plans_to_goal(part, poses, 0, 0.5)
        row = (f'| {name} | {part.n_triangles} | {part.n_faces} | {m} | '
               f'{"yes" if part.star_shaped else "no"} | {pose_time * 1e3:.1f} | '
               f'{matrix_time * 1e3:.1f} | {matrix_time * 1e3 / max(1, m * (m - 1)):.3f} | '
               f'{arcs} / {m * (m - 1)} |')
        print(row, flush=True)
        rows.append(row)
    rows.append('')
    rows.append('| convex ellipsoid (star-shaped), 8 poses | triangles | sweep path per arc [ms] '
                '| star-shaped walk per arc [ms] |')
    rows.append('|---|---:|---:|---:|')
    for level in (3, 4, 5, 6):
        mesh = trimesh.creation.icosphere(level)
        mesh.apply_scale([1.0, 1.3, 0.7])
        part = part_from_arrays(mesh.vertices, mesh.faces)
        poses = stable_poses(part)[:8]
        per_arc = []
        for method in ('sweep', 'star'):
            transition_matrix(part, poses[:2], 0.5, method=method)
            seconds, _ = timed(lambda: transition_matrix(part, poses, 0.5, method=method), 3)
            per_arc.append(seconds * 1e3 / 56)
        row = f'| icosphere({level}) | {part.n_triangles} | {per_arc[0]:.3f} | {per_arc[1]:.3f} |'
        print(row, flush=True)
        rows.append(row)
    table = '\n'.join(rows)
    print(table)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(table + '\n')


if __name__ == '__main__':
    np.seterr(all='ignore')
    main()
