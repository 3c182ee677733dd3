"""Physics check of optimal pivot grasps in PyBullet: the part, hinged on the planned grasp
axis and lifted, swings until gravity points along the goal normal f in the part frame, and
set down it rests on face f.

The hinge is two point-to-point constraints at the planned contacts (pybullet.md, model B);
the part body (pivot_executor.sim.part_body) is its convex hull with the mesh's exact mass,
COM and principal inertia.
"""

import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pybullet as p
import pytest

from pivot_executor.sim import create_part_body, part_pose
from pivot_planner.core import load_part, stable_poses, transition_matrix
from pivot_planner.core.orientation import DOWN, rest_rotation

PARTS_DIR = os.path.join(get_package_share_directory('pivot_planner'), 'parts')

STEP = 1.0 / 240.0


def _angle(a, b):
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


def simulate_pivot(part, poses, transition, density):
    """Rest on the start pose, hinge at the planned contacts, lift, settle, set down, release.

    Returns the hang error [deg] (gravity in the part frame against the goal normal) and the
    gravity direction in the part frame at the end.
    """
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        p.setPhysicsEngineParameter(fixedTimeStep=STEP, deterministicOverlappingPairs=1,
                                    physicsClientId=client)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        p.createMultiBody(0, plane, physicsClientId=client)
        start, goal = poses[transition.from_id], poses[transition.to_id]
        rotation = rest_rotation(start.normal)
        # Part frame origin so that the COG sits at its resting height (+0.1 mm).
        position = np.array([0.0, 0.0, start.com_height + 1e-4]) - rotation @ part.com
        body = create_part_body(client, part, density, lateral_friction=0.6,
                                position=position, rotation=rotation)
        p.changeDynamics(body.body_id, -1, angularDamping=0.6, linearDamping=0.2,
                         physicsClientId=client)

        def step(count):
            for _ in range(count):
                p.stepSimulation(physicsClientId=client)

        step(120)
        position, rotation = part_pose(body)
        grasp = transition.grasp
        anchors, constraints = [], []
        for contact in (grasp.contact_positive, grasp.contact_negative):
            world = position + rotation @ contact
            in_body = body.principal_axes.T @ (contact - body.com)
            cid = p.createConstraint(body.body_id, -1, -1, -1, p.JOINT_POINT2POINT, [0, 0, 0],
                                     in_body.tolist(), world.tolist(), physicsClientId=client)
            anchors.append(world)
            constraints.append(cid)

        def move_anchors(height_of):
            for cid, anchor in zip(constraints, anchors):
                target = anchor.copy()
                target[2] = height_of(anchor)
                p.changeConstraint(cid, jointChildPivot=target.tolist(), maxForce=1000.0,
                                   physicsClientId=client)

        lift = 1.5 * part.size + grasp.hang_distance
        for k in range(480):
            move_anchors(lambda a: a[2] + lift * min(1.0, (k + 1) / 240.0))
            step(1)
        step(1200)
        hanging = part_pose(body)[1].T @ DOWN
        hang_error = _angle(hanging, goal.normal)
        # Set down: lower the axis until the part touches the table in pose f, then release.
        axis_height = goal.com_height + grasp.hang_distance + 0.0005
        for k in range(240):
            fraction = (k + 1) / 240.0
            move_anchors(lambda a: a[2] + lift + fraction * (axis_height - a[2] - lift))
            step(1)
        for cid in constraints:
            p.removeConstraint(cid, physicsClientId=client)
        step(480)
        return hang_error, part_pose(body)[1].T @ DOWN
    finally:
        p.disconnect(client)


@pytest.mark.parametrize('name, density', [('notched_block', 2700.0),
                                           ('chamfered_block', 1050.0),
                                           ('motor_cover', 1150.0)])
def test_optimal_grasps_end_on_the_goal_face(name, density):
    part = load_part(os.path.join(PARTS_DIR, f'{name}.stl'), scale=0.001)
    poses = stable_poses(part, min_margin=5e-4)
    # Robust poses only: ones that tip over beyond 5 degrees of tilt, so the hinge's
    # settling error (about 1 degree of bearing-less damping) cannot tip it.
    robust = {pose.id for pose in poses if pose.margin > np.tan(np.radians(5.0)) * pose.com_height}
    matrix = transition_matrix(part, poses, mu=np.inf)
    arcs = [item for row in matrix.transitions for item in row
            if item is not None and item.accessible and item.to_id in robust and
            item.from_id in robust and
            item.grasp.hang_distance > 0.08 * part.size]
    rng = np.random.default_rng(23)
    chosen = [arcs[k] for k in sorted(rng.choice(len(arcs), size=min(6, len(arcs)),
                                                 replace=False))]
    assert len(chosen) >= 3, (name, len(arcs))
    for arc in chosen:
        hang_error, resting = simulate_pivot(part, poses, arc, density)
        assert hang_error < 3.0, (name, arc.from_id, arc.to_id, hang_error)
        faces = [_angle(resting, pose.normal) for pose in poses]
        assert int(np.argmin(faces)) == arc.to_id, (name, arc.from_id, arc.to_id, faces)
        assert min(faces) < 2.0
