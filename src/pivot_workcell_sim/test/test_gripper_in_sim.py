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
Test that the simulated jaws are the gripper description's (core.gripper).

For every pad of the cell's set, and round pads, the pads' collision shapes, world AABB, mass
and inertia, the fingers' shapes and the stroke in PyBullet equal the model.
"""

import dataclasses

import numpy as np
import pybullet
import pytest

from pivot_workcell_sim.workcell import Workcell
from pivot_planner.core.gripper import cell_gripper

CELL = cell_gripper()
ROUND = dataclasses.replace(CELL, pads=tuple(dataclasses.replace(p, shape='round')
                                             for p in CELL.pads), table_clearance=0.001)
GRIPPERS = [CELL.with_pads(name) for name in CELL.pad_names] + [ROUND.with_pads('9mm')]


def _link(cell, name):
    for index in range(pybullet.getNumJoints(cell.robot, physicsClientId=cell.client)):
        info = pybullet.getJointInfo(cell.robot, index, physicsClientId=cell.client)
        if info[12].decode() == name:
            return index
    raise KeyError(name)


@pytest.fixture(params=GRIPPERS, ids=lambda g: f'{g.mounted_pad.shape}-{g.mounted}')
def cell(request):
    cell = Workcell(gripper=request.param)
    yield cell
    cell.close()


def test_the_pads_are_the_models(cell):
    gripper = cell.gripper
    pad = gripper.mounted_pad
    cell.step(1)
    for name in ('pad_l', 'pad_r'):
        link = _link(cell, name)
        shapes = pybullet.getCollisionShapeData(cell.robot, link, physicsClientId=cell.client)
        assert len(shapes) == 1
        shape = shapes[0]
        if pad.shape == 'square':
            assert shape[2] == pybullet.GEOM_BOX
            np.testing.assert_allclose(shape[3], [pad.size, gripper.pad_thickness, pad.size],
                                       rtol=1e-9)
        else:
            assert shape[2] == pybullet.GEOM_CYLINDER
            np.testing.assert_allclose(shape[3][:2], [gripper.pad_thickness, pad.size / 2],
                                       rtol=1e-9)
        dynamics = pybullet.getDynamicsInfo(cell.robot, link, physicsClientId=cell.client)
        assert dynamics[0] == pytest.approx(gripper.pad_mass, rel=1e-9)
        np.testing.assert_allclose(dynamics[2], [gripper.pad_inertia] * 3, rtol=1e-9)
        # The wrist at zero: the jaws close along world y, the pads at rest on their
        # bearings. PyBullet grows each AABB by its contact margin on every side.
        low, high = (np.array(v) for v in pybullet.getAABB(
            cell.robot, link, physicsClientId=cell.client))
        margin = 0.5 * ((high - low)[1] - gripper.pad_thickness)
        assert 0.0 <= margin <= 1e-3 + 1e-6   # Bullet: 0 for a box, 1 mm for a cylinder
        np.testing.assert_allclose(high - low - 2 * margin,
                                   [pad.size, gripper.pad_thickness, pad.size], atol=1e-6)
        centre = 0.5 * (low + high)
        bearing = np.array(pybullet.getLinkState(cell.robot, link,
                                                 physicsClientId=cell.client)[4])
        # Centred on the bearing's axis, its face on the jaw side.
        np.testing.assert_allclose(centre[[0, 2]], bearing[[0, 2]], atol=1e-6)
        side = 1.0 if name == 'pad_l' else -1.0
        assert (centre[1] - bearing[1]) * side == pytest.approx(gripper.pad_thickness / 2,
                                                                abs=1e-6)


def test_the_fingers_and_the_stroke_are_the_models(cell):
    gripper = cell.gripper
    finger = gripper.finger
    for name, joint in (('finger_l', 'jf_l'), ('finger_r', 'jf_r')):
        link = _link(cell, name)
        shape = pybullet.getCollisionShapeData(cell.robot, link, physicsClientId=cell.client)[0]
        np.testing.assert_allclose(shape[3], [finger.width, finger.thickness, finger.length],
                                   rtol=1e-9)
        info = pybullet.getJointInfo(cell.robot, cell.joints[joint],
                                     physicsClientId=cell.client)
        assert info[9] == pytest.approx(gripper.max_opening / 2, rel=1e-9)
        low, high = pybullet.getAABB(cell.robot, link, physicsClientId=cell.client)
        pad = _link(cell, 'pad_l' if name == 'finger_l' else 'pad_r')
        axis = pybullet.getLinkState(cell.robot, pad, physicsClientId=cell.client)[4][2]
        margin = 0.5 * ((high[2] - low[2]) - finger.length)
        assert low[2] + margin - axis == pytest.approx(finger.lowest, abs=1e-6)
    cell.open_gripper(1.0)   # asks for more than the stroke: opens to the stroke
    assert cell.gripper_opening == pytest.approx(gripper.max_opening, abs=1e-3)


@pytest.mark.parametrize('node_name', ['workcell_sim', 'executor'])
def test_the_nodes_mount_the_runs_pads_and_refuse_unknown_ones(node_name):
    """
    Build the sim's jaws (and the executor's model of them) from the `pads` parameter.

    The jaws get those pads for the run; pads not in the set fail its configure, which with
    autostart stops the node with one clear line (run_node: a PivotPlannerError, exit 1).
    """
    import rclpy
    from rclpy.parameter import Parameter
    if node_name == 'workcell_sim':
        from pivot_workcell_sim.workcell_sim_node import WorkcellSimNode as NodeClass
    else:
        from pivot_executor.executor_node import ExecutorNode as NodeClass
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = NodeClass(context=context, namespace='/gripper_test',
                         parameter_overrides=[Parameter('pads', value='6mm')])
        try:
            assert node._gripper_model == CELL.with_pads('6mm')
            if node_name == 'workcell_sim':
                shape = pybullet.getCollisionShapeData(node._cell.robot,
                                                       _link(node._cell, 'pad_l'),
                                                       physicsClientId=node._cell.client)[0]
                np.testing.assert_allclose(shape[3], [0.006, CELL.pad_thickness, 0.006])
        finally:
            node.destroy_node()
        from pivot_planner.core import PivotPlannerError
        with pytest.raises(PivotPlannerError, match='configure failed: .*7mm'):
            NodeClass(context=context, namespace='/gripper_test',
                      parameter_overrides=[Parameter('pads', value='7mm')])
    finally:
        rclpy.shutdown(context=context)


def test_a_flat_plate_is_pivoted_on_small_pads_where_large_ones_strike_the_table():
    """
    Pivot a 10 mm plate lying flat on small pads, where large ones strike the table.

    A pivot onto a side face has its axis at the COG, 5 mm up. Lowered there, the 6 mm pads
    (3 mm below the axis) clear the table and the 12 mm pads (6 mm below it) press on it. On the
    6 mm pads the plate is held, lifted and turned off its face: set down on the 10 mm side face
    (a 5 mm margin) it stays there or tips on over onto the opposite flat face.
    """
    import math
    import trimesh
    from pivot_executor.pivot_motion import (bearing_damping, part_inertia,
                                             plan_pivot_motion, squeeze_force)
    from pivot_executor.kinematics import UnreachableError
    from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
    from pivot_workcell_sim.workcell import MotionError
    from pivot_planner.core import GripperLimits, part_from_arrays, stable_poses, \
        transition_matrix
    from pivot_planner.core.orientation import DOWN, rest_rotation

    box = trimesh.creation.box([0.06, 0.04, 0.01])
    plate = part_from_arrays(box.vertices, box.faces)
    poses = stable_poses(plate)
    flat = next(p.id for p in poses if abs(p.com_height - 0.005) < 1e-9)
    other_flat = next(p.id for p in poses if abs(p.com_height - 0.005) < 1e-9 and p.id != flat)
    side = next(p.id for p in poses if abs(p.com_height - 0.02) < 1e-9)   # on a 60 mm edge
    grasp = transition_matrix(plate, poses, 0.8, limits=GripperLimits(
        min_hang_distance=CELL.min_hang_distance)).transitions[flat][side].grasp
    density, mu = 2700.0, 0.8
    mass = plate.volume * density

    def cell_with_plate(pads):
        cell = Workcell(gripper=CELL.with_pads(pads))
        rotation = rest_rotation(poses[flat].normal, 0.3)
        position = np.array([0.82, -0.40, poses[flat].com_height + 5e-4])
        cell.add_part(1, 'plate', plate, density, mu, position, rotation)
        cell.step(120)
        position, rotation, _, _ = cell.part_state(1)
        motion = plan_pivot_motion(position, rotation, grasp, plate, poses[side], None,
                                   (0.78, -0.57), None, squeeze_force(mass, mu, cell.gripper),
                                   bearing_damping(part_inertia(plate, density), mass, grasp,
                                                   cell.gripper), cell.gripper)
        assert motion.grasp_point[2] == pytest.approx(0.005, abs=1e-3)
        return cell, motion

    touching = {}
    for pads in ('6mm', '12mm'):
        cell, motion = cell_with_plate(pads)
        try:
            cell.open_gripper(motion.opening)
            cell.move_tool(*motion.approach_point, motion.jaw_yaw)
            try:
                cell.move_tool(*motion.grasp_point, motion.jaw_yaw, speed_scale=0.3)
            except (MotionError, UnreachableError):   # stopped by the table: the contacts tell
                pass
            touching[pads] = any(
                pybullet.getContactPoints(cell.robot, cell.table, _link(cell, name),
                                          physicsClientId=cell.client)
                for name in ('pad_l', 'pad_r'))
        finally:
            cell.close()
    assert touching == {'6mm': False, '12mm': True}
    cell, motion = cell_with_plate('6mm')
    try:
        result = run_pivot_cycle(cell, 1, motion)
    finally:
        cell.close()
    assert result.held and not result.dropped
    down = result.rotation.T @ DOWN
    angles = {pose: math.degrees(math.acos(np.clip(down @ poses[pose].normal, -1, 1)))
              for pose in (side, other_flat)}
    assert min(angles.values()) < 2.0, angles
