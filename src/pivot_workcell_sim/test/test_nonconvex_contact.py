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
Test that the simulator collides a part where the planner puts its contacts.

Every planned contact of the sample parts and of generated non-convex parts lies on the
PyBullet collision surface within 0.5 mm, measured by PyBullet itself (a ray coming from
outside along the grasp axis first meets the part's collision shape at the contact;
sphere-traced with getClosestPoints). With the convex hull of old, contacts on the motor
cover, the notched block, the bracket, the channel and the cross plate lay 9-30 mm inside the
shape, and the jaws of a grasp on the bracket's notch met the hull face spanning it and slid
the part 9 mm; here it is held.
"""

from dataclasses import replace
import math
import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pybullet
import pytest
from scipy.spatial import ConvexHull

from nonconvex_parts import GENERATED, l_bracket
from pivot_executor.pivot_motion import (bearing_damping, part_inertia, plan_pivot_motion,
                                         squeeze_force)
from pivot_workcell_sim.part_body import create_part_body
from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
from pivot_workcell_sim.workcell import Workcell
from pivot_planner.core import (GripperLimits, load_library_part, read_definition, stable_poses,
                                transition_matrix)
from pivot_planner.core.orientation import DOWN, rest_rotation
from pivot_planner.core.gripper import cell_gripper

PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
SAMPLES = ('chamfered_block', 'motor_cover', 'notched_block')
SAT_FEATURES = 4096
TOLERANCE = 5e-4    # [m]
# Friction of the grippiest pads: grasps needing more are never planned (on a face nearly
# parallel to the axis, where a contact is only grazed).
MU_MAX = 2.0
# The planner node's limits, and contacts at least 1 mm from their face's edges: at an edge
# the jaw meets both faces and the line may graze the other face's plane, where no 0.5 mm
# criterion can tell a contact from the margin of the face it runs along.
# The cell gripper's swing limits (its least hang and start lever); the pads' size is left out
# so that the test sees every grasp the decomposition must hold.
SWING_LIMITS = GripperLimits(min_hang_distance=cell_gripper().min_hang_distance,
                             min_start_lever=cell_gripper().min_start_lever)
PAD_LIMITS = replace(SWING_LIMITS, fingertip_radius=1e-3)
PROBE_RADIUS = 1e-5     # [m] the sphere whose distance to the shape is queried
STEP_TOLERANCE = 1e-5   # [m] a ray this near the collision surface has met it


def _sample(name):
    library = load_library_part(read_definition(os.path.join(PARTS, f'{name}.yaml'), PARTS))
    return library.model, library.poses


def _generated(name):
    part = GENERATED[name]()
    return part, stable_poses(part, min_margin=5e-4)


def planned_contacts(part, poses):
    """
    Return every contact of the transition matrix's grasps that hold at MU_MAX.

    Returns (points (k, 3), directions (k, 3)): each arc's least-friction grasp and its family's
    grasp at the middle of every such lambda-interval, part frame, each with the direction from
    outside towards it (-a for the contact met from +infinity along the axis a, +a for the
    other).
    """
    matrix = transition_matrix(part, poses, mu=MU_MAX, limits=PAD_LIMITS)
    points, directions = [], []
    for row in matrix.transitions:
        for arc in row:
            if arc is None or arc.family is None or not arc.feasible(MU_MAX):
                continue
            family = arc.family
            grasps = [(arc.grasp.contact_positive, arc.grasp.contact_negative)]
            grasps += [family.contacts_at(0.5 * (low + high))
                       for (low, high), mu in zip(family.interval_bounds, family.interval_mu)
                       if mu <= MU_MAX]
            for positive, negative in grasps:
                points += [positive, negative]
                directions += [-family.axis, family.axis]
    return np.array(points), np.array(directions)


def surface_distances(part, points, directions, flags=SAT_FEATURES):
    """
    Return the distance [m] from each point to the part's PyBullet collision shape along a ray.

    The ray comes from outside along the point's direction; the distance is to where it first
    meets the shape (inf where it misses).

    Found by sphere tracing with PyBullet's own distance query (getClosestPoints, GJK on the
    collision shape, margin included): from a point far out along the ray, step towards the
    point by the distance to the shape, which no surface can lie within, until a step falls
    below STEP_TOLERANCE. (pybullet.rayTest reports a convex hull hit up to 1 mm to the side
    of its edges, too coarse to tell 0.5 mm.)
    """
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = create_part_body(client, part, 1000.0, flags=flags).body_id
        probe = pybullet.createMultiBody(0.0, pybullet.createCollisionShape(
            pybullet.GEOM_SPHERE, radius=PROBE_RADIUS, physicsClientId=client),
            physicsClientId=client)
        reach = 2.0 * part.size + 0.01
        distances = []
        for point, direction in zip(points, directions):
            travelled = 0.0
            while travelled < 2.0 * reach:
                where = point + (travelled - reach) * direction
                pybullet.resetBasePositionAndOrientation(probe, where.tolist(), (0, 0, 0, 1),
                                                         physicsClientId=client)
                closest = pybullet.getClosestPoints(probe, body, 2.0 * reach,
                                                    physicsClientId=client)
                gap = min((item[8] for item in closest), default=np.inf) + PROBE_RADIUS
                if gap < STEP_TOLERANCE:
                    break
                travelled += gap
            distances.append(abs(travelled - reach) if travelled < 2.0 * reach else np.inf)
        return np.array(distances)
    finally:
        pybullet.disconnect(client)


@pytest.mark.parametrize('name', SAMPLES + tuple(GENERATED))
def test_every_planned_contact_lies_on_the_collision_surface(name):
    part, poses = _sample(name) if name in SAMPLES else _generated(name)
    points, directions = planned_contacts(part, poses)
    assert len(points) >= 20
    distances = surface_distances(part, points, directions)
    worst = int(np.argmax(distances))
    assert distances[worst] <= TOLERANCE, \
        f'{name}: {np.sum(distances > TOLERANCE)} of {len(points)} contacts off the surface, ' \
        f'worst {distances[worst] * 1e3:.2f} mm at {points[worst]}'


def test_a_grasp_on_the_bracket_notch_is_held():
    """
    Hold an L-bracket by a grasp on its notch.

    The L-bracket lying flat (pose 1) is turned to stand on its short leg's end (pose 4) by a
    grasp across the long leg: the contacts, 6 mm apart, lie on the leg's inner face (the notch
    side) and its outer face, where the convex hull is 13.9 mm wide.
    """
    part = l_bracket()
    poses = stable_poses(part, min_margin=5e-4)
    matrix = transition_matrix(part, poses, mu=np.inf, limits=SWING_LIMITS)
    arc = matrix.transitions[1][4]
    assert np.allclose(poses[1].normal, [0, 0, -1]) and np.allclose(poses[4].normal, [-1, 0, 0])
    opening = np.linalg.norm(arc.grasp.contact_positive - arc.grasp.contact_negative)
    assert opening == pytest.approx(0.006, abs=1e-6)
    assert _hull_chord(part, arc.grasp) > opening + 0.005
    cell = Workcell()
    try:
        density, mu = 2700.0, 0.8
        rotation = rest_rotation(poses[arc.from_id].normal, 0.4)
        spot = np.array([0.82, -0.40, 0.0])
        position = spot + [0.0, 0.0, poses[arc.from_id].com_height + 5e-4] - rotation @ part.com
        cell.add_part(1, 'bracket', part, density, mu, position, rotation)
        cell.step(120)
        position, rotation, _, _ = cell.part_state(1)
        motion = plan_pivot_motion(position, rotation, arc.grasp, part, poses[arc.to_id], 0.3,
                                   place_xy=(0.78, -0.57),
                                   squeeze=squeeze_force(part.volume * density, mu),
                                   damping=bearing_damping(part_inertia(part, density),
                                                           part.volume * density, arc.grasp))
        result = run_pivot_cycle(cell, 1, motion)
    finally:
        cell.close()
    assert result.held and not result.dropped and result.slip < 0.002, result
    down = result.rotation.T @ DOWN
    angles = [math.degrees(math.acos(np.clip(down @ p.normal, -1, 1))) for p in poses]
    assert int(np.argmin(angles)) == arc.to_id and min(angles) < 3.0, angles


def _hull_chord(part, grasp):
    """Length of the grasp line inside the part's convex hull (where hull jaws would meet)."""
    planes = ConvexHull(part.vertices).equations       # n . x + d <= 0 inside
    rates = planes[:, :3] @ grasp.axis
    offsets = planes[:, :3] @ grasp.contact_positive + planes[:, 3]
    with np.errstate(divide='ignore'):
        bounds = -offsets / rates
    return float(np.min(bounds[rates > 0]) - np.max(bounds[rates < 0]))
