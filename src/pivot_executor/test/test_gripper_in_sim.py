"""The simulated jaws are the gripper description's (core.gripper): for every pad of the
cell's set, and round pads, the pads' collision shapes, world AABB, mass and inertia, the
fingers' shapes and the stroke in PyBullet equal the model."""

import dataclasses

import numpy as np
import pybullet
import pytest

from pivot_executor.sim.workcell import Workcell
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
        low, high = (np.array(v) for v in pybullet.getAABB(cell.robot, link,
                                                             physicsClientId=cell.client))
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
    """The `pads` parameter builds the sim's jaws (and the executor's model of them) with
    those pads for the run; pads not in the set stop the node with one clear line."""
    import rclpy
    from rclpy.parameter import Parameter
    if node_name == 'workcell_sim':
        from pivot_executor.workcell_sim_node import WorkcellSimNode as NodeClass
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
        with pytest.raises(SystemExit):
            NodeClass(context=context, namespace='/gripper_test',
                      parameter_overrides=[Parameter('pads', value='7mm')])
    finally:
        rclpy.shutdown(context=context)
