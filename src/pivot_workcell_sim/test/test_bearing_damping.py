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
Test the pad bearings' damping set for a grasp (pivot_motion.bearing_damping) in PyBullet.

The part hanging in the jaws is a pendulum of the predicted inertia and stiffness, damped at
the chosen ratio, so it creeps into its hang at the slow pole the linear model gives.
"""

import math

import numpy as np
import pytest
import trimesh

from pivot_executor.pivot_motion import (DAMPING_RATIO, GRAVITY, bearing_damping,
                                         part_inertia, plan_pivot_motion, squeeze_force)
from pivot_workcell_sim.workcell import Workcell
from pivot_planner.core import part_from_arrays, stable_poses, transition_matrix
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.core.orientation import rest_rotation

PAD_INERTIA = cell_gripper().pad_inertia   # [kg m^2] each pad, as the sim builds it

DENSITY = 1100.0    # [kg/m^3]
MU = 0.8


def _cuboid_mesh():
    box = trimesh.creation.box([0.05, 0.03, 0.02])
    box.apply_translation([0.01, -0.004, 0.002])    # part frame away from the COG
    return box


def _cuboid():
    box = _cuboid_mesh()
    return part_from_arrays(box.vertices, box.faces)


def _hang_angles(part, poses, grasp, goal_id, start_id, damping, seconds=1.5):
    """Sim times [s] and angles [rad] between gravity and the axis -> COG arm after the lift."""
    cell = Workcell()
    try:
        rotation = rest_rotation(poses[start_id].normal, 0.4)
        spot = np.array([0.82, -0.40, 0.0])
        position = spot + [0.0, 0.0, poses[start_id].com_height + 5e-4] - rotation @ part.com
        cell.add_part(1, 'cuboid', part, DENSITY, MU, position, rotation)
        cell.step(120)
        position, rotation, _, _ = cell.part_state(1)
        motion = plan_pivot_motion(position, rotation, grasp, part, poses[goal_id], None,
                                   (0.82, -0.40))
        cell.open_gripper(motion.opening)
        cell.move_tool(*motion.approach_point, motion.jaw_yaw)
        cell.move_tool(*motion.grasp_point, motion.jaw_yaw)
        assert cell.close_gripper(squeeze_force(part.volume * DENSITY, MU),
                                  bearing_damping=damping) == 1
        cell.move_tool(*motion.approach_point, motion.jaw_yaw)
        times, angles = [], []
        for _ in range(int(seconds / cell.config.time_step)):
            cell.step()
            position, rotation, _, _ = cell.part_state(1)
            arm = position + rotation @ part.com - cell.tool_point()
            angles.append(math.acos(np.clip(-arm[2] / np.linalg.norm(arm), -1.0, 1.0)))
            times.append(cell.time)
        return np.array(times), np.array(angles)
    finally:
        cell.close()


@pytest.mark.parametrize('start_id, goal_id', [(0, 4), (2, 0), (4, 2)])
def test_the_hanging_part_creeps_into_its_hang_at_the_predicted_slow_pole(start_id, goal_id):
    part = _cuboid()
    poses = stable_poses(part, min_margin=5e-4)
    grasp = transition_matrix(part, poses, mu=np.inf).transitions[start_id][goal_id].grasp
    mass = part.volume * DENSITY
    damping = bearing_damping(part_inertia(part, DENSITY), mass, grasp)
    # Independent truth: the linear pendulum I th'' + 2 c th' + m g h th = 0 (two bearings)
    # with I about the axis by the parallel-axis theorem from trimesh's own inertia tensor of
    # the box, damped at the documented DAMPING_RATIO: the slow pole of that ratio, not one
    # derived from the damping the code chose.
    box = _cuboid_mesh()
    box.density = DENSITY
    assert box.mass == pytest.approx(mass, rel=1e-9)
    hang = grasp.hang_distance
    about_axis = grasp.axis @ box.moment_inertia @ grasp.axis + mass * hang ** 2 + \
        2 * PAD_INERTIA
    natural = math.sqrt(mass * GRAVITY * hang / about_axis)
    slow_pole = natural * (DAMPING_RATIO - math.sqrt(DAMPING_RATIO ** 2 - 1.0))
    times, angles = _hang_angles(part, poses, grasp, goal_id, start_id, damping)
    # Fit the decay between 20 and 6 deg: small angles, but well above the degree or two at
    # which the contacts leave the part hanging.
    window = (angles < math.radians(20.0)) & (angles > math.radians(6.0))
    assert window.sum() > 20
    assert np.all(np.diff(times[window]) > 0) and np.ptp(times[window]) < 1.0
    rate = -np.polyfit(times[window], np.log(angles[window]), 1)[0]
    assert rate == pytest.approx(slow_pole, rel=0.2)


def test_a_neutral_grasp_keeps_the_gripper_damping_and_bad_damping_is_refused():
    part = _cuboid()
    through_the_cog = type('Grasp', (), {'hang_distance': 0.0, 'axis': np.array([1.0, 0, 0])})
    assert bearing_damping(part_inertia(part, DENSITY), 0.03, through_the_cog) is None
    cell = Workcell()
    try:
        with pytest.raises(ValueError, match='bearing_damping'):
            cell.command_close(5.0, bearing_damping=-1e-4)
    finally:
        cell.close()
