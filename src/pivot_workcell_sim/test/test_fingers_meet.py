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
Test the executor's neighbour check (pivot_motion.fingers_meet) in PyBullet.

Jaws lowered beside a neighbouring block come down freely where the check says they clear
it, and land on it where the check says a pad or a finger meets it.
"""

import numpy as np
import pytest
import trimesh

from pivot_executor.pivot_motion import FINGER_MARGIN, fingers_meet
from pivot_workcell_sim.workcell import MotionError, Workcell
from pivot_planner.core import part_from_arrays
from pivot_planner.core.gripper import cell_gripper

# The cell gripper's jaws (config/gripper.yaml), outward from each pad's face [m].
GRIPPER = cell_gripper()
JAW_CLEARANCE = GRIPPER.opening_clearance
PAD_DEPTH = GRIPPER.pad_thickness
PAD_HALF_SIZE = GRIPPER.mounted_pad.half_height
FINGER_DEPTH = GRIPPER.pad_thickness + GRIPPER.finger.thickness
FINGER_LOWEST = GRIPPER.finger.lowest

SPOT = np.array([0.82, -0.40])   # (0.42, 0.05) from the arm's base
SIDE = 0.03                      # blocks' footprint [m]
HEIGHT = 0.02                    # the grasped block's height [m]


def _block(height):
    box = trimesh.creation.box((SIDE, SIDE, height))
    box.apply_translation([0.0, 0.0, height / 2])
    return part_from_arrays(box.vertices, box.faces)


# (neighbour height, where its near face lies outward from a pad's face, meets)
CASES = [
    (HEIGHT, PAD_DEPTH + 0.008, False),          # clear of the pad, below the finger
    (HEIGHT, PAD_DEPTH - 0.003, True),           # under the pad
    (0.045, FINGER_DEPTH + 0.006, False),        # tall, clear of the finger
    (0.045, FINGER_DEPTH - 0.003, True),         # tall: the finger comes down on it
]


@pytest.mark.parametrize('jaw_yaw', [0.0, 0.7])
@pytest.mark.parametrize('height, face_at, meets', CASES)
def test_the_check_agrees_with_the_descent(jaw_yaw, height, face_at, meets):
    grasped, neighbour = _block(HEIGHT), _block(height)
    opening = SIDE + 2 * JAW_CLEARANCE
    closing = np.array([np.cos(jaw_yaw), np.sin(jaw_yaw), 0.0])
    turn = np.array([[np.cos(jaw_yaw), -np.sin(jaw_yaw), 0.0],
                     [np.sin(jaw_yaw), np.cos(jaw_yaw), 0.0], [0.0, 0.0, 1.0]])
    neighbour_at = np.array([*SPOT, 0.0]) + (opening / 2 + face_at + SIDE / 2) * closing
    grasp_point = np.array([*SPOT, HEIGHT / 2])
    assert fingers_meet(neighbour.vertices @ turn.T + neighbour_at, grasp_point, jaw_yaw,
                        opening) == meets
    cell = Workcell()
    try:
        cell.add_part(1, 'grasped', grasped, 1000.0, 0.6, np.array([*SPOT, 5e-4]), turn)
        cell.add_part(2, 'neighbour', neighbour, 1000.0, 0.6, neighbour_at + [0, 0, 5e-4],
                      turn)
        cell.step(120)
        start, _, _, _ = cell.part_state(2)
        cell.open_gripper(opening)
        cell.move_tool(*grasp_point[:2], 0.08, jaw_yaw)
        try:
            cell.move_tool(*grasp_point, jaw_yaw, speed_scale=0.3)
            blocked = False
        except MotionError:
            blocked = True
        moved = float(np.linalg.norm(cell.part_state(2)[0] - start))
        assert (blocked or moved > 1e-3) == meets, (blocked, moved)
    finally:
        cell.close()


def test_only_what_rises_above_the_pads_lower_edge_counts():
    block = _block(HEIGHT)
    # Straight below the closed jaws: met only once the pads come down to its top.
    above = np.array([*SPOT, HEIGHT + PAD_HALF_SIZE + FINGER_MARGIN + 1e-3])
    assert not fingers_meet(block.vertices + [*SPOT, 0.0], above, 0.0, 0.0)
    assert fingers_meet(block.vertices + [*SPOT, 0.0], above - [0, 0, 2e-3], 0.0, 0.0)
    assert FINGER_LOWEST > PAD_HALF_SIZE
