"""Physics check of optimal pivot grasps in PyBullet: the part, hinged on the planned grasp
axis and lifted, swings until gravity points along the goal normal f in the part frame, and
set down it rests on face f.

The hinge is two point-to-point constraints at the planned contacts (pybullet.md, model B);
the part body is its convex hull with the mesh's exact mass, COM and principal inertia.
"""

import os

import numpy as np
import pybullet as p
import pytest
from scipy.spatial.transform import Rotation

from pivot_planner.core import load_part, stable_poses, transition_matrix

from part_builders import PARTS_DIR

STEP = 1.0 / 240.0


def _rest_rotation(normal):
    """World <- part rotation putting the part-frame direction ``normal`` straight down."""
    rotation, _ = Rotation.align_vectors([[0.0, 0.0, -1.0]], [normal])
    return rotation.as_matrix()


def _body(client, part, density):
    """A PyBullet body of the part's convex hull with its exact mass, COM and inertia."""
    import trimesh
    mesh = trimesh.Trimesh(part.vertices, part.triangles, process=False)
    mesh.density = density
    inertia = mesh.moment_inertia
    eigenvalues, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] *= -1
    body_vertices = (part.vertices - part.com) @ axes   # principal COM frame
    shape = client.createCollisionShape(p.GEOM_MESH, vertices=body_vertices.tolist())
    body = client.createMultiBody(baseMass=mesh.mass, baseCollisionShapeIndex=shape)
    client.changeDynamics(body, -1, localInertiaDiagonal=eigenvalues.tolist(),
                          collisionMargin=1e-4, lateralFriction=0.6, angularDamping=0.6,
                          linearDamping=0.2)
    return body, axes


def _part_rotation(client, body, axes):
    _, orientation = client.getBasePositionAndOrientation(body)
    world_from_body = np.array(client.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    return world_from_body @ axes.T


def _angle(a, b):
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


def simulate_pivot(part, poses, transition, density):
    client = p.connect(p.DIRECT)
    try:
        bullet = p
        bullet.setGravity(0, 0, -9.81, physicsClientId=client)
        bullet.setPhysicsEngineParameter(fixedTimeStep=STEP, deterministicOverlappingPairs=1,
                                         physicsClientId=client)
        plane = bullet.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        bullet.createMultiBody(0, plane, physicsClientId=client)

        class Client:
            def __getattr__(self, name):
                function = getattr(bullet, name)
                return lambda *a, **k: function(*a, physicsClientId=client, **k)
        sim = Client()
        body, axes = _body(sim, part, density)
        start, goal = poses[transition.from_id], poses[transition.to_id]
        rotation = _rest_rotation(start.normal)
        com_world = np.array([0.0, 0.0, start.com_height + 1e-4])
        sim.resetBasePositionAndOrientation(
            body, com_world.tolist(), Rotation.from_matrix(rotation @ axes).as_quat().tolist())
        for _ in range(120):
            sim.stepSimulation()
        rotation = _part_rotation(sim, body, axes)
        com_world = np.array(sim.getBasePositionAndOrientation(body)[0])
        grasp = transition.grasp
        anchors, constraints = [], []
        for contact in (grasp.contact_positive, grasp.contact_negative):
            world = rotation @ (contact - part.com) + com_world
            in_body = axes.T @ (contact - part.com)
            cid = sim.createConstraint(body, -1, -1, -1, p.JOINT_POINT2POINT, [0, 0, 0],
                                       in_body.tolist(), world.tolist())
            sim.changeConstraint(cid, maxForce=1000.0)
            anchors.append(world)
            constraints.append(cid)
        lift = 1.5 * part.size + grasp.hang_distance
        for step in range(480):
            for cid, anchor in zip(constraints, anchors):
                raised = anchor + [0.0, 0.0, lift * min(1.0, (step + 1) / 240.0)]
                sim.changeConstraint(cid, jointChildPivot=raised.tolist(), maxForce=1000.0)
            sim.stepSimulation()
        for _ in range(1200):
            sim.stepSimulation()
        hanging = _part_rotation(sim, body, axes).T @ [0.0, 0.0, -1.0]
        hang_error = _angle(hanging, goal.normal)
        # Set down: lower the axis until the part touches the table in pose f, then release.
        axis_height = goal.com_height + grasp.hang_distance + 0.0005
        tops = [anchor + [0.0, 0.0, lift] for anchor in anchors]
        for step in range(240):
            fraction = (step + 1) / 240.0
            for cid, top in zip(constraints, tops):
                lowered = top.copy()
                lowered[2] = top[2] + fraction * (axis_height - top[2])
                sim.changeConstraint(cid, jointChildPivot=lowered.tolist(), maxForce=1000.0)
            sim.stepSimulation()
        for cid in constraints:
            sim.removeConstraint(cid)
        for _ in range(480):
            sim.stepSimulation()
        resting = _part_rotation(sim, body, axes).T @ [0.0, 0.0, -1.0]
        return hang_error, resting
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
