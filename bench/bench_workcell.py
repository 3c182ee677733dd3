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
Workcell benchmark (not a test): the sim's real-time factor and a pivot's cycle time.

The real-time factor of the headless sim with 10 parts on the moving belt, and the simulated
cycle time of one pivot grasp, pick to place.
"""

import argparse
import os
import time

from ament_index_python.packages import get_package_share_directory
import numpy as np
from scipy.spatial.transform import Rotation

from pivot_executor.pivot_motion import (bearing_damping, part_inertia, plan_pivot_motion,
                                         squeeze_force)
from pivot_workcell_sim.belt import BeltConfig
from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
from pivot_workcell_sim.workcell import Workcell, WorkcellConfig
from pivot_planner.core import load_part, stable_poses, transition_matrix
from pivot_planner.core.orientation import rest_rotation

PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
TYPES = (('notched_block', 2700.0), ('chamfered_block', 1050.0), ('motor_cover', 1150.0))


def real_time_factor(seconds=10.0):
    cell = Workcell(WorkcellConfig(belt=BeltConfig()))
    rng = np.random.default_rng(3)
    for index in range(10):
        name, density = TYPES[index % 3]
        part = load_part(os.path.join(PARTS, f'{name}.stl'), scale=0.001)
        rotation = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        position = np.array([-0.25 + 0.075 * index, 0.0, 0.06]) - rotation @ part.com
        cell.add_part(index + 1, name, part, density, 0.6, position, rotation)
    cell.belt.speed = 0.05
    steps = int(seconds / cell.config.time_step)
    begin = time.perf_counter()
    cell.step(steps)
    wall = time.perf_counter() - begin
    cell.close()
    return steps, wall


def cycle_time(name, density, start, goal):
    part = load_part(os.path.join(PARTS, f'{name}.stl'), scale=0.001)
    poses = stable_poses(part, min_margin=5e-4)
    grasp = transition_matrix(part, poses, np.inf).transitions[start][goal].grasp
    cell = Workcell()
    rotation = rest_rotation(poses[start].normal, 0.4)
    spot = np.array([0.82, -0.40, 0.0])
    position = spot + [0, 0, poses[start].com_height + 5e-4] - rotation @ part.com
    cell.add_part(1, name, part, density, 0.8, position, rotation)
    cell.step(120)
    position, rotation, _, _ = cell.part_state(1)
    motion = plan_pivot_motion(position, rotation, grasp, part, poses[goal], 0.5, (0.78, -0.57),
                               squeeze=squeeze_force(part.volume * density, 0.8),
                               damping=bearing_damping(part_inertia(part, density),
                                                       part.volume * density, grasp))
    result = run_pivot_cycle(cell, 1, motion, retreat=False)
    cell.close()
    return result.cycle_time


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--out', default=None)
    args = parser.parse_args()
    steps, wall = real_time_factor()
    lines = ['| headless sim, 10 parts on the moving belt, 240 Hz | steps/s | real-time factor |',
             '|---|---:|---:|',
             f'| 10 s of sim time | {steps / wall:.0f} | {steps / 240.0 / wall:.1f} |', '',
             '| one pivot grasp, approach to release (sim time) | cycle [s] |', '|---|---:|']
    for name, density, start, goal in (('notched_block', 2700.0, 0, 2),
                                       ('chamfered_block', 1050.0, 2, 5)):
        seconds = cycle_time(name, density, start, goal)
        lines.append(f'| {name} {start} -> {goal} | {seconds:.2f} |')
    table = '\n'.join(lines)
    print(table)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(table + '\n')


if __name__ == '__main__':
    main()
