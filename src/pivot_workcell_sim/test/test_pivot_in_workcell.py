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
Pivot grasps executed by the simulated SCARA and pivoting gripper.

The part ends on the planned face with the planned yaw; a grasp needing more friction than the
simulation has slips or drops.
"""

import math
import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pytest
import trimesh

from pivot_executor.pivot_motion import (bearing_damping, part_inertia, plan_pivot_motion,
                                         squeeze_force)
from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
from pivot_workcell_sim.workcell import Workcell
from pivot_planner.core import (load_part, part_from_arrays, stable_poses, transition_matrix)
from pivot_planner.core.orientation import DOWN, rest_rotation, yaw_about_vertical

pytestmark = pytest.mark.slow

PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')


def _cuboid():
    box = trimesh.creation.box([0.05, 0.03, 0.02])
    box.apply_translation([0.01, -0.004, 0.002])    # part frame away from the COG
    return part_from_arrays(box.vertices, box.faces)


def _run(part, density, mu_part, start_id, goal_id, goal_yaw, start_yaw=0.4):
    poses = stable_poses(part, min_margin=5e-4)
    matrix = transition_matrix(part, poses, mu=np.inf)
    arc = matrix.transitions[start_id][goal_id]
    assert arc.accessible
    cell = Workcell()
    try:
        rotation = rest_rotation(poses[start_id].normal, start_yaw)
        spot = np.array([0.82, -0.40, 0.0])     # (0.42, 0.05) from the arm's base
        position = spot + [0.0, 0.0, poses[start_id].com_height + 5e-4] - rotation @ part.com
        cell.add_part(1, 'test', part, density, mu_part, position, rotation)
        cell.step(120)
        position, rotation, _, _ = cell.part_state(1)
        motion = plan_pivot_motion(position, rotation, arc.grasp, part, poses[goal_id], goal_yaw,
                                   place_xy=(0.78, -0.57),
                                   squeeze=squeeze_force(part.volume * density, mu_part),
                                   damping=bearing_damping(part_inertia(part, density),
                                                           part.volume * density, arc.grasp))
        result = run_pivot_cycle(cell, 1, motion)
        return arc, poses, result
    finally:
        cell.close()


@pytest.mark.parametrize('start_id, goal_id', [(0, 4), (2, 0)])
def test_cuboid_pivot_ends_on_the_planned_face_and_yaw(start_id, goal_id):
    part = _cuboid()
    arc, poses, result = _run(part, 1100.0, 0.8, start_id, goal_id, goal_yaw=0.7)
    assert result.held and not result.dropped
    down = result.rotation.T @ DOWN
    angles = [math.degrees(math.acos(np.clip(down @ p.normal, -1, 1))) for p in poses]
    assert int(np.argmin(angles)) == goal_id and min(angles) < 2.0, angles
    yaw = yaw_about_vertical(result.rotation, poses[goal_id].normal)
    assert abs(math.remainder(yaw - 0.7, 2 * math.pi)) < math.radians(4.0)


def test_non_convex_part_pivot_ends_on_the_planned_face():
    part = load_part(os.path.join(PARTS, 'notched_block.stl'), scale=0.001)
    arc, poses, result = _run(part, 2700.0, 0.8, 0, 2, goal_yaw=-1.0)
    assert result.held and not result.dropped
    down = result.rotation.T @ DOWN
    angles = [math.degrees(math.acos(np.clip(down @ p.normal, -1, 1))) for p in poses]
    assert int(np.argmin(angles)) == 2 and min(angles) < 2.0, angles
    yaw = yaw_about_vertical(result.rotation, poses[2].normal)
    assert abs(math.remainder(yaw + 1.0, 2 * math.pi)) < math.radians(4.0)


def test_small_hang_grasp_of_the_known_limitation_lands_on_its_face():
    """
    Check that the small-hang grasp of the README's known limitation lands on its face.

    The README's known limitation: notched_block 4 -> 2 hangs the COG 6.25 mm below the axis,
    8 % of the part's 78 mm size, and might slip while the part still drags on the table. With
    the squeeze and bearing dampers set for the part (pivot_motion) the pads hold it: the part
    swings onto face 2 at the planned yaw, the axis stays put in the part.
    """
    part = load_part(os.path.join(PARTS, 'notched_block.stl'), scale=0.001)
    arc, poses, result = _run(part, 2700.0, 0.5, 4, 2, goal_yaw=1.0, start_yaw=0.0)
    assert arc.grasp.hang_distance == pytest.approx(0.00625, abs=1e-6)
    assert arc.grasp.hang_distance == pytest.approx(0.08 * part.size, rel=1e-3)
    assert result.held and not result.dropped and result.slip < 0.002, result.slip
    down = result.rotation.T @ DOWN
    angles = [math.degrees(math.acos(np.clip(down @ p.normal, -1, 1))) for p in poses]
    assert int(np.argmin(angles)) == 2 and min(angles) < 2.0, angles
    yaw = yaw_about_vertical(result.rotation, poses[2].normal)
    # Within the cell's claim for a fed part's yaw (5 deg against ground truth; the executor
    # turns a part further off than its yaw_tolerance by a transfer). Measured: 4.4 deg with
    # the part colliding as its convex decomposition, under 4 deg as its convex hull.
    assert abs(math.remainder(yaw - 1.0, 2 * math.pi)) < math.radians(5.0)


def test_grasp_needing_more_friction_than_simulated_slips_and_is_reported():
    """
    Check that a grasp needing more friction than simulated slips and is reported.

    Chamfered block 2 -> 5 contacts the 45-degree chamfer: it needs mu = 1.
    """
    part = load_part(os.path.join(PARTS, 'chamfered_block.stl'), scale=0.001)
    arc, poses, slippery = _run(part, 1050.0, 0.3, 2, 5, goal_yaw=0.5)
    assert arc.required_mu == pytest.approx(1.0, abs=1e-9)
    # Reported: the jaws lost the part or it slid along the axis by millimetres.
    assert not slippery.held or slippery.dropped or slippery.slip > 0.005
    arc, poses, grippy = _run(part, 1050.0, 1.6, 2, 5, goal_yaw=0.5)
    assert grippy.held and not grippy.dropped and grippy.slip < 0.002
    down = grippy.rotation.T @ DOWN
    angles = [math.degrees(math.acos(np.clip(down @ p.normal, -1, 1))) for p in poses]
    assert int(np.argmin(angles)) == 5 and min(angles) < 2.0
