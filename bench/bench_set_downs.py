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
Set-down benchmark (not a test): the executor's plans replayed in a bare PyBullet cell.

For each sample part, random starts (every stable pose but the target in turn, random yaw and
spot in the pick zone) are planned as the cell's planner plans them (the cell gripper with the
pads picked for the part, capturing grasps) and run grasp by grasp with the executor's
sequence (pivot_motion, sim.pivot_cycle) on the workcell with its belt, without ROS. A start
counts as right when every grasp finds the part in the planned pose and it ends on the target
pose within the executor's default yaw tolerance. Reports the right starts per start pose and
the mean time per grasp (approach to release, from wherever the arm is).
"""

import argparse
import math
import os

import numpy as np

from pivot_bringup.cell_description import node_parameters
from pivot_executor.pivot_motion import (bearing_damping, part_inertia, plan_pivot_motion,
                                         squeeze_force)
from pivot_workcell_sim.belt import BeltConfig
from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
from pivot_workcell_sim.workcell import Workcell, WorkcellConfig
from pivot_planner.core import load_definition_part
from pivot_planner.core.orientation import DOWN, rest_rotation, yaw_about_vertical
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.ros_support import default_parts_dir


def executor_defaults():
    """
    Return the output place, regrasp spot [m] and yaw tolerance [rad] of the cell.

    As the cell's parameter file (pivot_bringup config/cell.yaml) sets them.
    """
    values = node_parameters('executor')
    return ((values['place_x'], values['place_y']), (values['regrasp_x'], values['regrasp_y']),
            values['yaw_tolerance'])


def replay(library, part_type, trials, seed):
    """{start pose: (right, tried)} and the mean time per grasp [s]."""
    info = library.part(part_type)
    definition = info.definition
    sim_part = load_definition_part(definition, to_metres=True)
    inertia = part_inertia(info.model, definition.density)
    normals = np.array([pose.normal for pose in info.poses])
    target, yaw = definition.default_target_pose, definition.default_target_yaw
    starts = [s for s in range(len(info.poses)) if s != target]
    place, regrasp, yaw_tolerance = executor_defaults()
    rng = np.random.default_rng(seed)
    counts = {s: [0, 0] for s in starts}
    grasp_time, grasps = 0.0, 0
    for trial in range(trials):
        start = starts[trial % len(starts)]
        result = library.plan(part_type, target, yaw, 0.0, start_pose=start, max_steps=4,
                              allow_capturing=True)
        gripper = library.gripper(part_type)
        cell = Workcell(WorkcellConfig(belt=BeltConfig()), gripper=gripper)
        try:
            rotation = rest_rotation(info.poses[start].normal, rng.uniform(-math.pi, math.pi))
            spot = np.array([rng.uniform(0.43, 0.47), rng.uniform(-0.03, 0.03), 0.0])
            position = spot + [0, 0, info.poses[start].com_height + 5e-4] - rotation @ sim_part.com
            cell.add_part(1, part_type, sim_part, definition.density, definition.mu, position,
                          rotation)
            cell.step(120)
            right = True
            for index, step in enumerate(result.plan.steps):
                position, rotation, _, _ = cell.part_state(1)
                if int(np.argmax(normals @ (rotation.T @ DOWN))) != step.from_id:
                    right = False
                    break
                final = index == len(result.plan.steps) - 1
                grasp = step.capture.grasp if step.use_capture else step.grasp
                motion = plan_pivot_motion(position, rotation, grasp, info.model,
                                           info.poses[step.to_id], yaw if final else None,
                                           place if final else regrasp,
                                           result.tumbles[index] if step.use_capture else None,
                                           squeeze_force(info.mass, definition.mu, gripper),
                                           bearing_damping(inertia, info.mass, grasp, gripper),
                                           gripper)
                cycle = run_pivot_cycle(cell, 1, motion)
                grasp_time, grasps = grasp_time + cycle.cycle_time, grasps + 1
                if not cycle.held or cycle.dropped:
                    right = False
                    break
            if right:
                _, rotation, _, _ = cell.part_state(1)
                error = math.remainder(yaw_about_vertical(rotation, normals[target]) - yaw,
                                       2 * math.pi)
                right = int(np.argmax(normals @ (rotation.T @ DOWN))) == target and \
                    abs(error) < yaw_tolerance
            counts[start][0] += right
            counts[start][1] += 1
        finally:
            cell.close()
    return counts, grasp_time / max(grasps, 1)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--trials', type=int, default=240, help='starts per part')
    parser.add_argument('--seed', type=int, default=6)
    parser.add_argument('--part-types', default='notched_block,chamfered_block,motor_cover')
    parser.add_argument('--out', default=None)
    parser.add_argument('--pads', default=None,
                        help="mount these pads of the gripper's set (default: picked per part)")
    args = parser.parse_args()
    library = PartsLibrary(PlannerSettings(
        parts_dir=default_parts_dir(), gripper=cell_gripper(), pads=args.pads))
    lines = ['| part | pads | right / starts | per start pose (right / starts) | time per '
             'grasp [s] |', '|---|---|---:|---|---:|']
    for part_type in args.part_types.split(','):
        counts, grasp_time = replay(library, part_type, args.trials, args.seed)
        right = sum(c[0] for c in counts.values())
        tried = sum(c[1] for c in counts.values())
        poses = ', '.join(f'{s}: {c[0]}/{c[1]}' for s, c in counts.items())
        lines.append(f'| {part_type} | {library.pad_choice(part_type).pad} | {right} / {tried} '
                     f'| {poses} | {grasp_time:.2f} |')
    text = '\n'.join(lines)
    print(text)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, 'w', encoding='utf-8') as out:
            out.write(text + '\n')


if __name__ == '__main__':
    main()
