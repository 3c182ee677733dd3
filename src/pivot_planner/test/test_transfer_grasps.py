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
Test transfer grasps (a part picked and set down on the same pose).

The axis horizontal and straight above the COG, at or above the least axis height, the
contacts on the part's surface where the axis line first meets it, the friction within mu;
and a clear reason when there is none. Checked against box geometry worked out by hand and
an independent ray-cast brute force. Lengths in millimetres (the part's units).
"""

import importlib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
import trimesh

from pivot_planner.core import (GripperLimits, InvalidArgumentError, NoTransferGraspError,
                                grasp_family, stable_poses, transfer_grasp, transfer_grasps)
from pivot_planner.core.transfer_grasps import transfer_axis_directions

from part_builders import NOTCHED_OUTLINE, extrusion, mesh_part, random_extrusion

# The cell's gripper in mm: 12 mm pads need the axis 9 mm up; the jaws open 140 mm, less
# 12 mm of clearance each side; the COG at least 1 mm below the axis.
LIMITS = GripperLimits(max_opening=116.0, min_axis_height=9.0, min_hang_distance=1.0)


def _plate(size=(60.0, 40.0, 10.0), seed=None):
    """Return a box plate, its frame moved off the COG and, with ``seed``, turned at random."""
    box = trimesh.creation.box(size)
    box.apply_translation([7.0, -3.0, 2.0])
    if seed is not None:
        turn = np.eye(4)
        turn[:3, :3] = Rotation.random(random_state=seed).as_matrix()
        box.apply_transform(turn)
    return mesh_part(box)


def _flat_pose(part, poses):
    """Return the pose resting on a largest face (the plate lying flat)."""
    return min(poses, key=lambda p: p.com_height)


def _ray_hits(part, origin, direction):
    """
    Return (t, triangle) of every crossing of origin + t direction with the mesh.

    Own Moller-Trumbore, independent of the envelope machinery.
    """
    corners = part.vertices[part.triangles]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum('ij,ij->i', e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - corners[:, 0]
    u = np.einsum('ij,ij->i', s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum('ij,ij->i', e2, q) * inv
    hit = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)
    return t[hit], np.flatnonzero(hit)


def _contact_mu(part, point, axis):
    """
    Tell whether ``point`` lies on the part's surface, and the friction its contact needs.

    Whether it lies inside a triangle, within 1e-7, and tan of the angle between ``axis`` and
    that triangle's normal (the least if on several).
    """
    corners = part.vertices[part.triangles]
    normals = part.triangle_normals
    in_plane = np.abs(np.einsum('ij,ij->i', normals, point - corners[:, 0])) < 1e-7
    best = np.inf
    on_surface = False
    for index in np.flatnonzero(in_plane):
        a, b, c = corners[index]
        coefficients, *_ = np.linalg.lstsq(np.column_stack([b - a, c - a]), point - a,
                                           rcond=None)
        if coefficients.min() >= -1e-7 and coefficients.sum() <= 1 + 1e-7:
            on_surface = True
            along = abs(normals[index] @ axis)
            best = min(best, np.inf if along == 0 else
                       np.linalg.norm(np.cross(normals[index], axis)) / along)
    return on_surface, best


def _check_grasp(part, pose, grasp, limits, mu):
    """Check the properties every transfer grasp must have, each from first principles."""
    s, a = pose.normal, grasp.axis
    assert abs(np.linalg.norm(a) - 1.0) < 1e-12 and abs(a @ s) < 1e-9   # horizontal
    np.testing.assert_allclose(grasp.configuration, s)                   # keeps the pose
    up = -s
    for contact in (grasp.contact_positive, grasp.contact_negative):
        offset = contact - part.com
        # On the line c + t a - lambda s: the COG straight below the axis, lambda down.
        np.testing.assert_allclose(offset - (offset @ a) * a, grasp.hang_distance * up,
                                   atol=1e-7)
    axis_height = pose.com_height + grasp.hang_distance
    top = pose.com_height + np.max((part.vertices - part.com) @ up)
    assert limits.min_axis_height <= axis_height < top
    assert grasp.hang_distance >= limits.min_hang_distance
    opening = np.linalg.norm(grasp.contact_positive - grasp.contact_negative)
    assert opening <= limits.max_opening + 1e-9
    worst = 0.0
    for contact in (grasp.contact_positive, grasp.contact_negative):
        on_surface, contact_mu = _contact_mu(part, contact, a)
        assert on_surface
        worst = max(worst, contact_mu)
    assert worst == pytest.approx(grasp.required_mu, abs=1e-7)
    assert grasp.required_mu <= mu
    # Accessible: nothing of the part lies on the axis line beyond either contact.
    t, _ = _ray_hits(part, grasp.contact_negative, a)
    assert t.min() >= -1e-7 and t.max() <= opening + 1e-7


def test_thin_plate_lying_flat_is_gripped_at_the_sides_above_the_pads_reach():
    """
    Grip a thin plate lying flat at the sides, above the pads' reach.

    60 x 40 x 10 plate flat: COG 5 mm up, top 10 mm. The axis must be 9..10 mm up, so lambda in
    [4, 5] mm and the grasp at its middle, 4.5 mm; the 40 mm sides face each other (no friction
    needed, the smaller of the two zero-friction openings).
    """
    part = _plate()
    poses = stable_poses(part)
    pose = _flat_pose(part, poses)
    assert pose.com_height == pytest.approx(5.0)
    grasp = transfer_grasp(part, pose, mu=0.5, limits=LIMITS)
    _check_grasp(part, pose, grasp, LIMITS, 0.5)
    assert grasp.hang_distance == pytest.approx(4.5, abs=1e-9)
    assert grasp.required_mu == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(grasp.contact_positive - grasp.contact_negative) == \
        pytest.approx(40.0, abs=1e-9)
    assert abs(grasp.axis @ [0.0, 1.0, 0.0]) == pytest.approx(1.0)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_transfer_grasp_turns_with_the_part_frame(seed):
    """The same plate in a turned, shifted mesh frame: the same grasp, turned."""
    plain, turned = _plate(), _plate(seed=seed)
    rotation = Rotation.random(random_state=seed).as_matrix()
    expected = transfer_grasp(plain, _flat_pose(plain, stable_poses(plain)), 0.5, LIMITS)
    pose = _flat_pose(turned, stable_poses(turned))
    grasp = transfer_grasp(turned, pose, 0.5, LIMITS)
    _check_grasp(turned, pose, grasp, LIMITS, 0.5)
    assert grasp.hang_distance == pytest.approx(expected.hang_distance, abs=1e-7)
    assert abs(grasp.axis @ (rotation @ expected.axis)) == pytest.approx(1.0, abs=1e-9)
    assert np.linalg.norm(grasp.contact_positive - grasp.contact_negative) == pytest.approx(
        np.linalg.norm(expected.contact_positive - expected.contact_negative), abs=1e-7)


@pytest.mark.parametrize('make', [
    lambda: mesh_part(extrusion(NOTCHED_OUTLINE, 12.0)),
    lambda: mesh_part(random_extrusion(4)),
], ids=['notched-plate', 'random-4'])
@pytest.mark.slow
def test_every_pose_against_a_ray_cast_brute_force(make):
    """
    Check every pose against a ray-cast brute force.

    For each stable pose and each axis direction tried, an independent ray cast over a dense
    lambda grid finds the least friction any allowed line needs; the chosen grasp needs exactly
    the least of those (or, above mu, there is none).
    """
    part = make()
    mu = 0.5
    for pose in stable_poses(part):
        s = pose.normal
        top = np.max((part.vertices - part.com) @ -s)
        low = max(LIMITS.min_axis_height - pose.com_height, LIMITS.min_hang_distance)
        best = np.inf
        for axis in transfer_axis_directions(part, s):
            for lam in np.linspace(low, top, 63)[1:-1]:
                t, ids = _ray_hits(part, part.com - lam * s, axis)
                if len(t) < 2 or t.max() - t.min() > LIMITS.max_opening:
                    continue
                ends = []
                for end in (t.max(), t.min()):
                    touching = ids[np.abs(t - end) < 1e-9]
                    ends.append(min(np.linalg.norm(np.cross(part.triangle_normals[i], axis)) /
                                    max(abs(part.triangle_normals[i] @ axis), 1e-300)
                                    for i in touching))
                best = min(best, max(ends))
        if best > mu:
            with pytest.raises(NoTransferGraspError):
                transfer_grasp(part, pose, mu, LIMITS)
            continue
        grasp = transfer_grasp(part, pose, mu, LIMITS)
        _check_grasp(part, pose, grasp, LIMITS, mu)
        assert grasp.required_mu == pytest.approx(best, abs=1e-6)


def test_ranking_prefers_least_friction_then_the_largest_hang():
    """
    Check that the ranking prefers the least friction, then the largest hang.

    Every direction's grasp is listed; the first needs the least friction, and among equally
    good ones hangs the COG farthest below the axis.
    """
    part = mesh_part(extrusion(NOTCHED_OUTLINE, 30.0))
    pose = _flat_pose(part, stable_poses(part))
    found = transfer_grasps(part, pose, LIMITS)
    assert len(found) > 5
    least = min(g.required_mu for g in found)
    assert found[0].required_mu == pytest.approx(least, abs=1e-9)
    tied = [g for g in found if g.required_mu <= least + 1e-6]
    assert found[0].hang_distance == pytest.approx(max(g.hang_distance for g in tied))


def test_plate_too_thin_for_the_pads_has_no_transfer_grasp_and_says_why():
    part = _plate((60.0, 40.0, 6.0))
    pose = _flat_pose(part, stable_poses(part))
    with pytest.raises(NoTransferGraspError, match='least axis height 9'):
        transfer_grasp(part, pose, 0.5, LIMITS)
    # With pads that reach down to 5 mm it has one.
    lower = GripperLimits(max_opening=116.0, min_axis_height=5.0, min_hang_distance=1.0)
    _check_grasp(part, pose, transfer_grasp(part, pose, 0.5, lower), lower, 0.5)


def test_no_transfer_grasp_needing_less_friction_than_the_part_has():
    """
    Find no transfer grasp needing less friction than the part has.

    A square frustum plate (sides at 30 deg from vertical): every horizontal axis meets two
    inclined sides, tan 30 deg = 0.577 at the least (along a side's normal).
    """
    bottom, top, height = 40.0, 40.0 - 2 * 10.0 * np.tan(np.radians(30.0)), 10.0
    vertices = [[x * bottom / 2, y * bottom / 2, 0.0] for x, y in
                ((-1, -1), (1, -1), (1, 1), (-1, 1))] + \
        [[x * top / 2, y * top / 2, height] for x, y in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    frustum = trimesh.convex.convex_hull(np.array(vertices))
    part = mesh_part(frustum)
    pose = _flat_pose(part, stable_poses(part))
    with pytest.raises(NoTransferGraspError, match='friction >= 0.577'):
        transfer_grasp(part, pose, 0.5, LIMITS)
    grasp = transfer_grasp(part, pose, 0.6, LIMITS)
    _check_grasp(part, pose, grasp, LIMITS, 0.6)
    assert grasp.required_mu == pytest.approx(np.tan(np.radians(30.0)), abs=1e-9)


def test_plate_wider_than_the_jaws_has_no_transfer_grasp_and_says_why():
    part = _plate((150.0, 130.0, 10.0))
    pose = _flat_pose(part, stable_poses(part))
    with pytest.raises(NoTransferGraspError, match='largest opening 116'):
        transfer_grasp(part, pose, 0.5, LIMITS)


def test_a_given_axis_must_be_orthogonal_to_the_poses():
    part = _plate()
    s = _flat_pose(part, stable_poses(part)).normal
    with pytest.raises(InvalidArgumentError, match='orthogonal'):
        grasp_family(part, s, s, axis=s)
    with pytest.raises(InvalidArgumentError, match='unit vector'):
        grasp_family(part, s, s, axis=[2.0, 0.0, 0.0])


# A cube's six faces are one pose class (O): whether a transfer grasp holds on one holds on
# all. With the classes, one face is tried for the six; the answer is the same either way,
# for the cell's pads (the 20 mm cube's axis 11-20 mm up) and for an axis height above its top.
@pytest.mark.parametrize('least_axis_height, reachable', [(9.0, True), (25.0, False)])
def test_transfer_reachability_tries_one_pose_per_symmetry_class(
        least_axis_height, reachable, monkeypatch):
    module = importlib.import_module('pivot_planner.core.transfer_grasps')
    from pivot_planner.core import part_symmetry, pose_classes
    part = mesh_part(trimesh.creation.box((20.0, 20.0, 20.0)))
    poses = stable_poses(part)
    classes = pose_classes(part_symmetry(part), poses)
    assert len(classes.classes) == 1 and len(poses) == 6
    limits = GripperLimits(max_opening=116.0, min_axis_height=least_axis_height,
                           min_hang_distance=1.0)
    tried = []
    has = module.has_transfer_grasp
    monkeypatch.setattr(module, 'has_transfer_grasp',
                        lambda *args: tried.append(args[1].id) or has(*args))
    lengths = [0, 0, 0, 0, 0, 0]
    each = module.transfer_reachable(part, poses, lengths, 0.5, limits)
    assert len(tried) == 6
    tried.clear()
    classed = module.transfer_reachable(part, poses, lengths, 0.5, limits, classes)
    assert len(tried) == 1
    np.testing.assert_array_equal(each, classed)
    np.testing.assert_array_equal(classed, [0 if reachable else -1] * 6)


def test_a_near_half_turn_has_its_start_lever_from_the_cross_product():
    """Check a start normal 1e-8 off antiparallel to q: an axis exists, 1 - cos^2 is 0."""
    part = _plate()
    s = np.array([0.0, 0.0, -1.0])
    q = np.array([1e-8, 0.0, 1.0]) / np.linalg.norm([1e-8, 0.0, 1.0])
    assert 1.0 - float(q @ s) ** 2 == 0.0
    family = grasp_family(part, s, q, limits=GripperLimits(min_start_lever=2.0))
    # The lever 2 mm needs a hang of 2 / 1e-8 mm: no grasp in a 60 mm part.
    assert family is not None and not family.accessible
