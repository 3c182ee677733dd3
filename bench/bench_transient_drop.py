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
Transient-pose drop study (not a test): where parts really come to rest on a belt.

On which facets do parts really come to rest on a belt, and how deep are those facets'
energy wells?

Parts are dropped in PyBullet onto the workcell's belt (pivot_workcell_sim.belt.Belt: the treadmill
box with SAT contacts, friction 0.8, time step 1/240 s, 100 solver iterations), from random
orientations, and left to settle. Then the belt starts at full speed at once, carries the
part, and stops at once, as the cell's belt does between picks; the part settles again. Per
drop it records the facet the part came to rest on, the depth of that facet's own energy well
(the lowest pass out of its basin minus its rest height, over the part's bounding radius),
whether the quasi-static tumble from the release orientation predicted that facet, and
whether the part was still on it after the belt's start and stop.

Shapes: a tessellated cylinder and coupling (trimesh.creation.cylinder / annulus, 64
sections), n-gonal prisms (n = 6 ... 32, the rim facets' wells shrink as 1 - cos(pi / n)) and a
box. Prints a Markdown table per depth band; ``--out`` writes it. Run:
    python bench/bench_transient_drop.py --drops 40 --out /tmp/transient.md
"""

import argparse
import time

import numpy as np
import pybullet
from scipy.spatial.transform import Rotation
import trimesh

from pivot_workcell_sim.belt import Belt, BeltConfig
from pivot_workcell_sim.part_body import (create_part_body, part_pose, part_velocity,
                                          set_part_pose)
from pivot_planner.core import gauss_map, part_from_arrays, stable_poses, tumble
from pivot_planner.core.orientation import DOWN

STEP = 1.0 / 240.0
BELT_SPEED = 0.1           # [m/s]
BANDS = [0.0, 0.002, 0.005, 0.01, 0.02, 0.04, 0.08, np.inf]   # well depth / bounding radius


def shapes():
    """(name, trimesh mesh in metres)."""
    out = [('cylinder 64', trimesh.creation.cylinder(radius=0.012, height=0.02, sections=64)),
           ('coupling 64', trimesh.creation.annulus(r_min=0.006, r_max=0.012, height=0.012,
                                                    sections=64))]
    for n in (6, 8, 10, 12, 16, 20, 24, 32):
        out.append((f'prism {n}', trimesh.creation.cylinder(radius=0.012, height=0.02,
                                                            sections=n)))
    out.append(('box', trimesh.creation.box(extents=(0.03, 0.02, 0.012))))
    return out


class BeltWorld:
    """One part on the cell's belt, in a DIRECT PyBullet world."""

    def __init__(self, part):
        self.client = pybullet.connect(pybullet.DIRECT)
        pybullet.setPhysicsEngineParameter(fixedTimeStep=STEP, numSolverIterations=100,
                                           deterministicOverlappingPairs=1, enableSAT=1,
                                           physicsClientId=self.client)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=self.client)
        self.belt = Belt(self.client, BeltConfig(x_start=-1.0, x_end=1.0, y_min=-0.3,
                                                 y_max=0.3))
        self.part = part
        self.body = create_part_body(self.client, part, density=1150.0, lateral_friction=0.6)

    def close(self):
        pybullet.disconnect(self.client)

    def step(self):
        self.belt.before_step()
        pybullet.stepSimulation(physicsClientId=self.client)

    def settle(self, max_seconds=3.0, calm=0.25):
        """
        Step until the part has moved slower than 5 mm/s and 0.05 rad/s for ``calm`` seconds.

        The speeds are relative to the belt.
        """
        quiet = 0
        for _ in range(int(max_seconds / STEP)):
            self.step()
            linear, angular = part_velocity(self.body)
            relative = linear - np.array([self.belt.speed, 0.0, 0.0])
            slow = np.linalg.norm(relative) < 5e-3 and np.linalg.norm(angular) < 0.05
            quiet = quiet + 1 if slow else 0
            if quiet * STEP >= calm:
                return True
        return False

    def drop(self, rotation, height):
        relative = self.part.vertices - self.part.com
        lowest = (rotation @ relative.T)[2].min()
        position = np.array([0.0, 0.0, height - lowest]) - rotation @ self.part.com
        set_part_pose(self.body, position, rotation)
        pybullet.resetBaseVelocity(self.body.body_id, [0, 0, 0], [0, 0, 0],
                                   physicsClientId=self.client)

    def down(self):
        return part_pose(self.body)[1].T @ DOWN

    def carry(self, seconds):
        self.belt.speed = BELT_SPEED
        for _ in range(int(seconds / STEP)):
            self.step()
        self.belt.speed = 0.0


def study(name, mesh, drops, height, seed):
    part = part_from_arrays(mesh.vertices, mesh.faces, source=name)
    poses = stable_poses(part)
    gauss = gauss_map(part, poses)
    radius = gauss.bounding_radius
    # The depth of each facet's own well: its lowest pass to any other basin.
    own = {}
    for saddle in gauss.saddles:
        a, b = saddle.poses
        if a != b:
            for p in (a, b):
                own[p] = min(own.get(p, np.inf), saddle.height - poses[p].com_height)
    normals = np.array([pose.normal for pose in poses])
    rng = np.random.default_rng(seed)
    world = BeltWorld(part)
    rows = []
    try:
        for _ in range(drops):
            rotation = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
            predicted = tumble(gauss, rotation.T @ DOWN).pose_id
            world.drop(rotation, height)
            settled = world.settle()
            first = int(np.argmax(normals @ world.down()))
            world.carry(0.5)
            world.settle(max_seconds=2.0)
            after = int(np.argmax(normals @ world.down()))
            rows.append((own.get(first, np.inf) / radius, first == predicted, after == first,
                         settled))
    finally:
        world.close()
    return rows, len(poses)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--drops', type=int, default=40)
    parser.add_argument('--height', type=float, default=0.01, help='drop height [m]')
    parser.add_argument('--shapes', default=None,
                        help='comma-separated shape names (default: all)')
    parser.add_argument('--out', default=None)
    args = parser.parse_args()
    wanted = None if args.shapes is None else set(args.shapes.split(','))
    every = []
    lines = ['| shape | poses | drops | rests in wells < 0.01 R | predicted | kept through '
             'the belt start and stop |', '|---|---|---|---|---|---|']
    begin = time.perf_counter()
    for index, (name, mesh) in enumerate(shapes()):
        if wanted is not None and name not in wanted:
            continue
        rows, m = study(name, mesh, args.drops, args.height, seed=100 + index)
        every.extend(rows)
        depth = np.array([r[0] for r in rows])
        lines.append(f'| {name} | {m} | {len(rows)} | {(depth < 0.01).sum()} | '
                     f'{np.mean([r[1] for r in rows]):.2f} | '
                     f'{np.mean([r[2] for r in rows]):.2f} |')
        print(lines[-1], flush=True)
    lines += ['', '| own well depth / bounding radius | rests | came to rest within 3 s | '
              'predicted by the quasi-static tumble | kept through the belt start and stop |',
              '|---|---|---|---|---|']
    depth = np.array([r[0] for r in every])
    for low, high in zip(BANDS[:-1], BANDS[1:]):
        chosen = [r for r, d in zip(every, depth) if low <= d < high]
        if not chosen:
            continue
        lines.append(f'| {low:g} to {high:g} | {len(chosen)} | '
                     f'{np.mean([r[3] for r in chosen]):.2f} | '
                     f'{np.mean([r[1] for r in chosen]):.2f} | '
                     f'{np.mean([r[2] for r in chosen]):.2f} |')
    lines.append(f'\n{len(every)} drops from {args.height * 1000:g} mm, '
                 f'{time.perf_counter() - begin:.0f} s')
    text = '\n'.join(lines) + '\n'
    print(text)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(text)


if __name__ == '__main__':
    main()
