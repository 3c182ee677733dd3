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
Transfer grasps executed by the simulated SCARA and pivoting gripper.

A thin plate lying in its pose is picked by the transfer grasp (axis at least the cell's least
axis height up, so the 12 mm pads stay off the table), turned about the vertical and set down in
the same pose at the commanded yaw. This is the executor's yaw correction and its grasp for a
part that arrives in the target pose.
"""

import math

import numpy as np
import pytest
import trimesh

from pivot_executor.pivot_motion import (bearing_damping, part_inertia, plan_pivot_motion,
                                         squeeze_force)
from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
from pivot_workcell_sim.workcell import Workcell
from pivot_planner.core import NoTransferGraspError, part_from_arrays, stable_poses, \
    transfer_grasp
from pivot_planner.core.gripper import cell_gripper, transfer_grasp_limits
from pivot_planner.core.orientation import DOWN, rest_rotation, yaw_about_vertical

DENSITY = 1100.0   # [kg/m^3] a plastic plate
MU = 0.6
GRIPPER = cell_gripper()                  # the mounted 12 mm pads
MIN_AXIS_HEIGHT = GRIPPER.min_axis_height  # 9 mm: half the pad and the table clearance


def _plate(thickness):
    box = trimesh.creation.box([0.06, 0.04, thickness])
    box.apply_translation([0.01, -0.004, 0.002])    # part frame away from the COG
    return part_from_arrays(box.vertices, box.faces)


def _cell_limits():
    return transfer_grasp_limits(GRIPPER)


def test_cell_transfer_limits_keep_the_pads_off_the_table_and_within_the_jaws():
    part = _plate(0.010)
    pose = min(stable_poses(part), key=lambda p: p.com_height)
    grasp = transfer_grasp(part, pose, MU, _cell_limits())
    assert pose.com_height + grasp.hang_distance >= MIN_AXIS_HEIGHT
    opening = np.linalg.norm(grasp.contact_positive - grasp.contact_negative)
    assert opening + 2 * GRIPPER.opening_clearance <= GRIPPER.max_opening
    with pytest.raises(NoTransferGraspError, match='least axis height'):
        thin = _plate(0.006)
        transfer_grasp(thin, min(stable_poses(thin), key=lambda p: p.com_height), MU,
                       _cell_limits())


@pytest.mark.parametrize('turn', [math.pi / 2, -math.pi / 2])
def test_thin_plate_is_picked_turned_about_the_vertical_and_placed_in_its_pose(turn):
    part = _plate(0.010)
    poses = stable_poses(part, min_margin=5e-4)
    pose = min(poses, key=lambda p: p.com_height)       # lying flat, COG 5 mm up
    grasp = transfer_grasp(part, pose, MU, _cell_limits())
    start_yaw = 0.4
    goal_yaw = start_yaw + turn
    cell = Workcell()
    try:
        rotation = rest_rotation(pose.normal, start_yaw)
        spot = np.array([0.82, -0.40, 0.0])     # (0.42, 0.05) from the arm's base
        position = spot + [0.0, 0.0, pose.com_height + 5e-4] - rotation @ part.com
        cell.add_part(1, 'plate', part, DENSITY, MU, position, rotation)
        cell.step(120)
        position, rotation, _, _ = cell.part_state(1)
        mass = part.volume * DENSITY
        motion = plan_pivot_motion(position, rotation, grasp, part, pose, goal_yaw,
                                   place_xy=(0.78, -0.57), squeeze=squeeze_force(mass, MU),
                                   damping=bearing_damping(part_inertia(part, DENSITY), mass,
                                                           grasp))
        assert motion.grasp_point[2] >= MIN_AXIS_HEIGHT
        assert abs(math.remainder(motion.wrist_turn - turn, 2 * math.pi)) < math.radians(2.0)
        result = run_pivot_cycle(cell, 1, motion)
    finally:
        cell.close()
    assert result.held and not result.dropped and result.slip < 0.002
    down = result.rotation.T @ DOWN
    angles = [math.degrees(math.acos(np.clip(down @ p.normal, -1, 1))) for p in poses]
    assert int(np.argmin(angles)) == pose.id and min(angles) < 2.0, angles
    yaw = yaw_about_vertical(result.rotation, pose.normal)
    assert abs(math.degrees(math.remainder(yaw - goal_yaw, 2 * math.pi))) < 3.0
