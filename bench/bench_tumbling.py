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
Pose-probability benchmark (not a test): exact quasi-static basins against others.

Against trimesh.poses.compute_stable_poses and against PyBullet drops.

For each part: the exact probabilities (time), trimesh's sampled estimate (time, matched to our
poses by normal), and for the library parts N gentle PyBullet releases (at rest, lowest point
0.1 mm above the table) and N drops from 50 mm. Run by `make bench`; prints Markdown tables
and writes them to --out.
"""

import argparse
import os
import sys
import time

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pybullet_data
from scipy.spatial.transform import Rotation
import trimesh

from pivot_planner.core import (convex_hull, gauss_map, load_part, part_from_arrays,
                                stable_poses)

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test'))
from physics_harness import Table  # noqa: E402

PARTS_DIR = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
DIFFERENTIAL = os.path.join(pybullet_data.getDataPath(), 'differential')


def ellipsoid_hull(facets_wanted=5000, seed=3):
    """Return a convex hull of random points on an ellipsoid: about 2 (k - 2) triangular facets."""
    points = np.random.default_rng(seed).normal(size=(facets_wanted // 2 + 2, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    mesh = trimesh.convex.convex_hull(points * [10.0, 13.0, 17.0])
    return part_from_arrays(mesh.vertices, mesh.faces, source='ellipsoid hull')


def trimesh_probabilities(part, poses):
    """trimesh.poses.compute_stable_poses, each of its poses matched to our nearest normal."""
    mesh = trimesh.Trimesh(part.vertices, part.triangles, process=False)
    begin = time.perf_counter()
    transforms, probabilities = trimesh.poses.compute_stable_poses(mesh, center_mass=part.com)
    seconds = time.perf_counter() - begin
    normals = np.array([pose.normal for pose in poses])
    matched = np.zeros(len(poses))
    for transform, probability in zip(transforms, probabilities):
        down = transform[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        matched[int(np.argmax(normals @ down))] += probability
    return matched, seconds, len(transforms)


def drop_frequencies(part, poses, drops, height, seed):
    table = Table(part, density=1000.0, friction=1.0, angular_damping=0.04,
                  linear_damping=0.04)
    rng = np.random.default_rng(seed)
    counts = np.zeros(len(poses))
    normals = np.array([pose.normal for pose in poses])
    try:
        for _ in range(drops):
            table.place(Rotation.random(random_state=rng.integers(1 << 31)).as_matrix(),
                        gap=height)
            table.settle(max_steps=2400)
            counts[int(np.argmax(normals @ table.down_in_part()))] += 1
    finally:
        table.close()
    return counts / drops


def tv(a, b):
    return 0.5 * float(np.abs(np.asarray(a) - np.asarray(b)).sum())


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--drops', type=int, default=2000)
    parser.add_argument('--out', default=None)
    args = parser.parse_args()
    cases = [(name, load_part(os.path.join(PARTS_DIR, f'{name}.stl'), scale=0.001), True)
             for name in ('notched_block', 'chamfered_block', 'motor_cover')]
    cases += [(name, load_part(os.path.join(DIFFERENTIAL, f'{name}.stl'), scale=0.001), False)
              for name in ('diff_side', 'diff_carrier')]
    cases.append(('ellipsoid hull', ellipsoid_hull(), False))
    timing = ['| part | hull facets | stable poses | exact basins [s] | trimesh [s] | '
              'trimesh poses | TV(exact, trimesh) |', '|---|---|---|---|---|---|---|']
    detail = []
    for name, part, physics in cases:
        poses = stable_poses(part, min_margin=1e-3 if physics else 0.0)
        hull = convex_hull(part)
        gauss_map(part, poses, hull)   # warm-up
        runs = []
        for _ in range(3):
            begin = time.perf_counter()
            probability = gauss_map(part, poses, hull).probabilities()
            runs.append(time.perf_counter() - begin)
        sampled, trimesh_seconds, trimesh_count = trimesh_probabilities(part, poses)
        timing.append(f'| {name} | {len(hull.facets)} | {len(poses)} | {min(runs):.3f} | '
                      f'{trimesh_seconds:.2f} | {trimesh_count} | '
                      f'{tv(probability, sampled):.3f} |')
        print(timing[-1], flush=True)
        if physics:
            gentle = drop_frequencies(part, poses, args.drops, 1e-4, seed=1)
            high = drop_frequencies(part, poses, args.drops, 0.05, seed=2)
            detail.append(f'\n**{name}** ({args.drops} drops each; poses with a stability '
                          f'margin of at least 1 mm)\n')
            detail.append('| pose | exact | trimesh | gentle drops | 50 mm drops |')
            detail.append('|---|---|---|---|---|')
            for k in range(len(poses)):
                detail.append(f'| {k} | {probability[k]:.3f} | {sampled[k]:.3f} | '
                              f'{gentle[k]:.3f} | {high[k]:.3f} |')
            detail.append(f'| TV to exact | 0 | {tv(probability, sampled):.3f} | '
                          f'{tv(probability, gentle):.3f} | {tv(probability, high):.3f} |')
            print('\n'.join(detail[-len(poses) - 5:]), flush=True)
    text = '\n'.join(timing + detail) + '\n'
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(text)


if __name__ == '__main__':
    main()
