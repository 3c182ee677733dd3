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
Test symmetry groups, pose classes and matching poses up to symmetry.

Against shapes whose group is known by construction, the sample parts' geometry worked out by
hand, brute-force distances and random rigid motions.
"""

import itertools
import os

import numpy as np
import pytest
import shapely.geometry
from scipy.spatial.transform import Rotation
import trimesh
from trimesh.triangles import closest_point

from pivot_planner.core import (DEFAULT_TOLERANCES, InvalidArgumentError, Tolerances,
                                UnknownPoseError, load_part, match_pose, part_from_arrays,
                                part_symmetry, pose_classes, stable_poses)
from pivot_planner.core.orientation import rest_rotation, rotation_about
from pivot_planner.core.surface_distance import SurfaceDistanceTest, covering_samples

from part_builders import NOTCHED_OUTLINE, PARTS_DIR, extrusion, mesh_part, random_extrusion

PLUS = [(-1, -3), (1, -3), (1, -1), (3, -1), (3, 1), (1, 1), (1, 3), (-1, 3), (-1, 1),
        (-3, 1), (-3, -1), (-1, -1)]


def tetrahedron():
    return trimesh.convex.convex_hull(np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1],
                                                [-1, -1, 1]], float))


def coupling(sides=256, holes=12, hole_sides=32):
    """
    Return a flange: a ring with a bore and a circle of bolt holes, extruded.

    About 3000 triangles; its caps are triangulated without symmetry.
    """
    shape = shapely.geometry.Point(0, 0).buffer(30, quad_segs=sides // 4).difference(
        shapely.geometry.Point(0, 0).buffer(10, quad_segs=sides // 8))
    for angle in np.arange(holes) * 2 * np.pi / holes:
        shape = shape.difference(shapely.geometry.Point(
            20 * np.cos(angle), 20 * np.sin(angle)).buffer(3, quad_segs=hole_sides // 4))
    return trimesh.creation.extrude_polygon(shape, 12.0)


def rounded_cube():
    """
    Return the hull of small spheres at a cube's corners.

    428 triangles, most of them corners, with three equal moments (every direction is a
    candidate axis).
    """
    corners = np.array(list(itertools.product([-1.0, 1.0], repeat=3)))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.2).vertices
    return trimesh.convex.convex_hull((corners[:, None] + ball[None]).reshape(-1, 3))


def noisy_sphere():
    """
    Return an icosphere with its vertices moved radially at random.

    No symmetry, but three nearly equal moments, so thousands of candidate directions.
    """
    sphere = trimesh.creation.icosphere(subdivisions=3)
    scale = 1.0 + 0.01 * np.random.default_rng(0).standard_normal((len(sphere.vertices), 1))
    return trimesh.Trimesh(sphere.vertices * scale, sphere.faces)


# name: (mesh builder, group name, order, sorted pose-class sizes or None)
SHAPES = {
    'cube': (lambda: trimesh.creation.box([2, 2, 2]), 'O', 24, [6]),
    'square_prism': (lambda: trimesh.creation.box([2, 2, 5]), 'D4', 8, [2, 4]),
    'hexagonal_prism': (lambda: trimesh.creation.cylinder(1.0, 3.0, sections=6), 'D6', 12,
                        [2, 6]),
    'box': (lambda: trimesh.creation.box([1, 2, 3]), 'D2', 4, [2, 2, 2]),
    'cylinder32': (lambda: trimesh.creation.cylinder(1.0, 2.0, sections=32), 'D32', 64,
                   [2, 32]),
    'cylinder64': (lambda: trimesh.creation.cylinder(1.0, 2.0, sections=64), 'D64', 128,
                   [2, 64]),
    'cross_plate': (lambda: extrusion(PLUS, 1.0), 'D4', 8, [2, 4, 4]),
    'tetrahedron': (tetrahedron, 'T', 12, [4]),
    'icosahedron': (trimesh.creation.icosahedron, 'I', 60, [20]),
    'notched': (lambda: extrusion(NOTCHED_OUTLINE, 30.0), 'C2', 2, [1, 1, 2, 2]),
    'random_extrusion': (lambda: random_extrusion(3), 'C1', 1, None),
    'random_hull': (lambda: trimesh.convex.convex_hull(
        np.random.default_rng(5).normal(size=(30, 3))), 'C1', 1, None),
    'coupling': (coupling, 'D12', 24, None),
    'rounded_cube': (rounded_cube, 'O', 24, [6, 8]),   # faces and corner facets
    'noisy_sphere': (noisy_sphere, 'C1', 1, None),
}


def brute_force_distances(mesh, points):
    """Distances of ``points`` to the mesh surface, against every triangle."""
    triangles = np.asarray(mesh.triangles)
    pairs = np.array(list(itertools.product(range(len(points)), range(len(triangles)))))
    closest = closest_point(triangles[pairs[:, 1]], points[pairs[:, 0]])
    return np.linalg.norm(closest - points[pairs[:, 0]], axis=1).reshape(
        len(points), len(triangles)).min(axis=1)


@pytest.mark.parametrize('name', sorted(SHAPES))
def test_group_of_shapes_known_by_construction(name):
    build, expected_name, order, class_sizes = SHAPES[name]
    part = mesh_part(build())
    group = part_symmetry(part)
    assert (group.name, group.order) == (expected_name, order)
    rotations = group.rotations
    np.testing.assert_allclose(rotations[0], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rotations @ rotations.transpose(0, 2, 1),
                               np.broadcast_to(np.eye(3), rotations.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-9)
    # Closed under composition: every product is an element.
    for g in rotations[:: max(1, order // 12)]:
        products = g @ rotations
        gaps = np.abs(products[:, None] - rotations[None]).max(axis=(2, 3)).min(axis=1)
        assert gaps.max() < 1e-6
    # The folds count the elements: the identity plus fold - 1 turns about each axis.
    assert sum(axis.fold - 1 for axis in group.axes) == order - 1
    if class_sizes is not None:
        classes = pose_classes(group, stable_poses(part))
        assert sorted(len(c) for c in classes.classes) == class_sizes


def test_every_element_maps_the_vertices_onto_the_surface_brute_force():
    mesh = trimesh.creation.cylinder(1.0, 2.0, sections=12)
    part = mesh_part(mesh)
    group = part_symmetry(part)
    assert group.name == 'D12'
    relative = part.vertices - part.com
    for g in group.rotations:
        moved = relative @ g.T + part.com
        assert brute_force_distances(mesh, moved).max() < 1e-9


def test_cube_group_is_the_signed_permutations_of_determinant_one():
    group = part_symmetry(mesh_part(trimesh.creation.box([2, 2, 2])))
    expected = [np.eye(3)[list(p)] * np.array(s)[:, None]
                for p in itertools.permutations(range(3))
                for s in itertools.product([1, -1], repeat=3)]
    expected = [m for m in expected if np.linalg.det(m) > 0]
    assert len(expected) == 24
    for matrix in expected:
        assert np.abs(group.rotations - matrix).max(axis=(1, 2)).min() < 1e-9
    assert sorted(a.fold for a in group.axes) == [2] * 6 + [3] * 4 + [4] * 3


def test_tessellated_cylinder_axis_is_continuous_only_when_fine():
    coarse = part_symmetry(mesh_part(trimesh.creation.cylinder(1.0, 2.0, sections=32)))
    fine = part_symmetry(mesh_part(trimesh.creation.cylinder(1.0, 2.0, sections=64)))
    # Sagitta r (1 - cos(pi / n)) against the tolerance 1e-3 of the diagonal (2.83 r):
    # 4.8e-3 r for 32 sides fails, 1.2e-3 r for 64 sides passes.
    assert (coarse.axes[0].fold, coarse.axes[0].continuous) == (32, False)
    assert (fine.axes[0].fold, fine.axes[0].continuous) == (64, True)
    np.testing.assert_allclose(np.abs(fine.axes[0].axis), [0, 0, 1], atol=1e-9)
    assert all(not axis.continuous for axis in fine.axes[1:])
    assert fine.yaw_free([0, 0, 1]) and not fine.yaw_free([1, 0, 0])
    assert fine.yaw_fold([0, 0, -1]) == 64 and fine.yaw_fold([1, 0, 0]) == 2
    hexagon = part_symmetry(mesh_part(trimesh.creation.cylinder(1.0, 3.0, sections=6)))
    assert not hexagon.axes[0].continuous


def _sample_mesh(name):
    mesh = trimesh.load(os.path.join(PARTS_DIR, f'{name}.stl'), process=False)
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)


MOVED = {**{name: SHAPES[name] for name in sorted(SHAPES)
            if name not in ('coupling', 'noisy_sphere')},
         'chamfered_block': (lambda: _sample_mesh('chamfered_block'), 'C1', 1, None),
         'motor_cover': (lambda: _sample_mesh('motor_cover'), 'C2', 2, None),
         'notched_block': (lambda: _sample_mesh('notched_block'), 'C2', 2, [1, 1, 2, 2])}


@pytest.mark.parametrize('name', sorted(MOVED))
@pytest.mark.parametrize('seed', [1, 2])
def test_random_rigid_motion_gives_the_same_group_with_turned_axes(name, seed):
    build, expected_name, order, class_sizes = MOVED[name]
    mesh = build()
    rotation = Rotation.random(random_state=seed).as_matrix()
    shift = np.random.default_rng(seed).uniform(-50, 50, 3)
    original = part_symmetry(mesh_part(mesh))
    moved_part = part_from_arrays(mesh.vertices @ rotation.T + shift, mesh.faces)
    moved = part_symmetry(moved_part)
    assert (moved.name, moved.order) == (expected_name, order)
    for axis in original.axes:
        turned = rotation @ axis.axis
        assert any(abs(turned @ other.axis) > 1 - 1e-6 and other.fold == axis.fold
                   for other in moved.axes), (axis, moved.axes)
    # The moved group is the conjugate R G R^T.
    conjugate = rotation @ original.rotations @ rotation.T
    for g in moved.rotations:
        assert np.abs(conjugate - g).max(axis=(1, 2)).min() < 1e-6
    if class_sizes is not None:
        classes = pose_classes(moved, stable_poses(moved_part))
        assert sorted(len(c) for c in classes.classes) == class_sizes


def _sample_part(name):
    return load_part(os.path.join(PARTS_DIR, f'{name}.stl'))


def test_chamfered_block_has_no_symmetry():
    # Its section, (0,0) (30,0) (30,10) (20,20) (0,20) extruded 50: the edge lengths 30, 10,
    # 14.1, 20, 20 read the same in no cyclic order nor reversed, so the pentagon has no
    # rotation or mirror of its own; a half turn about an axis in the mid-plane would need
    # one, a turn about the extrusion axis a rotation of it. Only the identity is left.
    part = _sample_part('chamfered_block')
    group = part_symmetry(part)
    assert (group.name, group.order) == ('C1', 1)
    poses = stable_poses(part)
    assert pose_classes(group, poses).classes == tuple((p.id,) for p in poses)


def test_notched_block_has_a_half_turn_about_y():
    # Outline mirror-symmetric about x = 30, extruded over z in [0, 30]: x -> 60 - x with
    # z -> 30 - z is the half turn about the y axis through (30, y, 15), the COG's x and z.
    part = _sample_part('notched_block')
    group = part_symmetry(part)
    assert (group.name, group.order) == ('C2', 2)
    np.testing.assert_allclose(group.axes[0].axis, [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(part.com[[0, 2]], [30, 15], atol=1e-9)
    poses = stable_poses(part)
    classes = pose_classes(group, poses)
    by_normal = {tuple(np.round(p.normal, 6)): classes.class_of_pose(p.id) for p in poses}
    assert by_normal[(0, 0, 1)] == by_normal[(0, 0, -1)]
    assert by_normal[(1, 0, 0)] == by_normal[(-1, 0, 0)]
    assert by_normal[(0, -1, 0)] != by_normal[(0, 0, 1)]
    assert classes.yaw_folds[by_normal[(0, -1, 0)]] == 2
    assert classes.yaw_folds[by_normal[(1, 0, 0)]] == 1


def test_motor_cover_has_a_half_turn_about_z_and_no_more():
    # The cover is mirror-symmetric in x (every vertex has its mirror image, 1e-5 mm) and,
    # as a surface, in y; the half turn about z is the product. Its extents about the COG,
    # 28.0 x 29.0 x 22.0 mm, are all different, so no axis has a higher fold and the
    # half turns about x and y would swap its asymmetric top (13.9 mm) and bottom (8.1 mm).
    part = _sample_part('motor_cover')
    group = part_symmetry(part)
    assert (group.name, group.order) == ('C2', 2)
    np.testing.assert_allclose(np.abs(group.axes[0].axis), [0, 0, 1], atol=1e-6)
    mesh = trimesh.Trimesh(part.vertices, part.triangles, process=False)
    relative = part.vertices - part.com
    half_turn = np.diag([-1.0, -1.0, 1.0])
    gaps = brute_force_distances(mesh, relative @ half_turn.T + part.com)
    assert gaps.max() <= DEFAULT_TOLERANCES.symmetry_distance * part.size
    poses = stable_poses(part, min_margin=0.5)
    classes = pose_classes(group, poses)
    sizes = {tuple(np.round(p.normal, 3)): len(classes.classes[classes.class_of_pose(p.id)])
             for p in poses}
    assert sizes[(0, 0, -1)] == sizes[(0, 0, 1)] == 1
    assert sizes[(1, 0, 0)] == sizes[(0, 1, 0)] == 2


def test_pose_classes_of_the_square_prism_and_the_cross():
    prism = mesh_part(trimesh.creation.box([2, 2, 5]))
    classes = pose_classes(part_symmetry(prism), stable_poses(prism))
    # Ids go by COG height: the four sides (height 1) first, then the two ends (2.5).
    assert classes.classes == ((0, 1, 2, 3), (4, 5))
    assert classes.class_of == (0, 0, 0, 0, 1, 1)
    assert classes.yaw_folds == (2, 4)
    assert classes.yaw_period(1) == pytest.approx(np.pi / 2)
    cross = mesh_part(extrusion(PLUS, 1.0))
    poses = stable_poses(cross)
    classes = pose_classes(part_symmetry(cross), poses)
    flat = [p.id for p in poses if abs(p.normal[2]) > 0.999]
    assert len(flat) == 2
    assert classes.class_of_pose(flat[0]) == classes.class_of_pose(flat[1])
    assert classes.yaw_folds[classes.class_of_pose(flat[0])] == 4
    with pytest.raises(UnknownPoseError, match='no stable pose with id 99'):
        classes.class_of_pose(99)


def test_match_pose_accepts_any_equivalent_pose_and_yaw():
    prism = mesh_part(trimesh.creation.box([2, 2, 5]))
    poses = stable_poses(prism)
    group = part_symmetry(prism)
    end = next(p for p in poses if p.normal[2] < -0.999)
    other_end = next(p for p in poses if p.normal[2] > 0.999)
    target = rest_rotation(end.normal, 0.3)
    flip = rotation_about([1, 0, 0], np.pi)            # in G: swaps the ends
    small = rotation_about([0, 0, 1], np.radians(3.0))  # a 3 deg yaw error
    measured = small @ target @ rotation_about([0, 0, 1], np.pi / 2) @ flip
    match = match_pose(group, poses, measured, end.id, 0.3)
    assert match.equivalent and match.pose_id == other_end.id
    assert match.tilt == pytest.approx(0.0, abs=1e-9)
    assert match.yaw_error == pytest.approx(np.radians(3.0), abs=1e-9)
    # 50 deg off is 40 deg off modulo the quarter turn: refused at 5 deg, reported as -40.
    measured = rotation_about([0, 0, 1], np.radians(50.0)) @ target
    match = match_pose(group, poses, measured, end.id, 0.3)
    assert not match.equivalent
    assert match.yaw_error == pytest.approx(np.radians(-40.0), abs=1e-9)
    # Lying on a side is another class: tilted by a quarter turn.
    side = next(p for p in poses if abs(p.normal[2]) < 1e-9)
    match = match_pose(group, poses, rest_rotation(side.normal, 0.0), end.id, 0.3)
    assert not match.equivalent and match.tilt == pytest.approx(np.pi / 2, abs=1e-9)


def test_match_pose_without_symmetry_is_the_plain_yaw_and_free_on_a_round_axis():
    part = mesh_part(random_extrusion(3))
    poses = stable_poses(part)
    group = part_symmetry(part)
    target = rest_rotation(poses[0].normal, 1.0)
    match = match_pose(group, poses, rotation_about([0, 0, 1], -2.5) @ target, poses[0].id,
                       1.0)
    assert match.yaw_error == pytest.approx(-2.5) and not match.equivalent
    cylinder = mesh_part(trimesh.creation.cylinder(1.0, 2.0, sections=64))
    poses = stable_poses(cylinder)
    cap = next(p for p in poses if p.normal[2] < -0.999)
    match = match_pose(part_symmetry(cylinder), poses,
                       rotation_about([0, 0, 1], 0.02) @ rest_rotation(cap.normal, 0.0),
                       cap.id, 0.0, yaw_tolerance=0.0)
    assert match.yaw_free and match.equivalent
    assert abs(match.yaw_error) <= np.pi / 64 + 1e-9


def test_bad_arguments_are_refused_with_the_value():
    part = mesh_part(trimesh.creation.box([1, 2, 3]))
    poses = stable_poses(part)
    group = part_symmetry(part)
    with pytest.raises(InvalidArgumentError, match='proper 3x3 rotation'):
        match_pose(group, poses, np.diag([1.0, 1.0, -1.0]), 0)
    with pytest.raises(InvalidArgumentError, match='yaw_tolerance'):
        match_pose(group, poses, np.eye(3), 0, yaw_tolerance=float('nan'))
    with pytest.raises(UnknownPoseError, match='no stable pose with id 7'):
        match_pose(group, poses, np.eye(3), 7)
    with pytest.raises(InvalidArgumentError, match='symmetry_distance'):
        part_symmetry(part, Tolerances(symmetry_distance=0.0))
    with pytest.raises(InvalidArgumentError, match='normal'):
        group.yaw_fold([0.0, 0.0, 0.0])


def test_distance_test_agrees_with_brute_force():
    mesh = extrusion(NOTCHED_OUTLINE, 30.0)
    triangles = np.asarray(mesh.triangles)
    rng = np.random.default_rng(7)
    on_surface, _ = trimesh.sample.sample_surface(mesh, 400, seed=3)
    points = on_surface + rng.normal(size=(400, 3)) * 0.4
    exact = brute_force_distances(mesh, points)
    test = SurfaceDistanceTest(triangles, 0.3, samples=2000)
    np.testing.assert_array_equal(test.near(points), exact <= 0.3)
    assert np.all(test.bounds(points) >= exact - 1e-9)
    assert test.within(points[exact <= 0.3]) and not test.within(points)


def test_covering_samples_cover_every_triangle_within_the_spacing():
    triangles = np.array([[[0, 0, 0], [10, 0, 0], [0, 0.05, 0]],      # a sliver
                          [[0, 0, 1], [3, 0, 1], [1.5, 2.6, 1]],      # near equilateral
                          [[0, 0, 2], [8, 0, 2], [7, 0.5, 2]]], float)  # obtuse
    samples, owner = covering_samples(triangles, 0.5)
    rng = np.random.default_rng(1)
    for index, triangle in enumerate(triangles):
        weights = rng.dirichlet(np.ones(3), size=2000)
        points = weights @ triangle
        own = samples[owner == index]
        gaps = np.linalg.norm(points[:, None] - own[None], axis=2).min(axis=1)
        assert gaps.max() <= 0.5


def test_a_three_thousand_triangle_flange_is_d12():
    # Its time is a benchmark's business (issue 17's measures), not a test's.
    part = mesh_part(coupling())
    assert part.n_triangles > 3000
    assert part_symmetry(part).name == 'D12'
