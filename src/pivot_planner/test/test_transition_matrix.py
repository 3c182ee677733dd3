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

"""The transition matrix against analytic cases (paper Sec. V, VII)."""

import numpy as np
import pytest
import trimesh

from pivot_planner.core import (GripperLimits, InvalidArgumentError, UnknownPoseError,
                                plan_lengths, plans_to_goal, shortest_plan, stable_poses,
                                transition_matrix)

from part_builders import DIFFERENTIAL, mesh_part, random_extrusion


def _face_normal(part, face):
    return part.face_normals[face]


def test_cuboid():
    part = mesh_part(trimesh.creation.box([4.0, 2.0, 1.0]))
    poses = stable_poses(part)
    matrix = transition_matrix(part, poses, mu=0.0)
    for i, row in enumerate(matrix.transitions):
        for j, item in enumerate(row):
            if i == j:
                continue
            anti_parallel = np.dot(poses[i].normal, poses[j].normal) < -0.5
            if anti_parallel:
                assert item.family is None and not item.accessible
                continue
            assert item.required_mu == pytest.approx(0.0, abs=1e-12)
            axis = item.grasp.axis
            for interval in item.family.intervals:
                # Contacts on the two faces parallel to the axis... i.e. normals along +-a.
                np.testing.assert_allclose(_face_normal(part, interval.face_positive), axis,
                                           atol=1e-12)
                np.testing.assert_allclose(_face_normal(part, interval.face_negative), -axis,
                                           atol=1e-12)
    lengths = plan_lengths(transition_matrix(part, poses, mu=1e-6))
    assert lengths.max() == 2 and (lengths >= 0).all()


@pytest.mark.parametrize('sections, cap_side_mu', [
    (6, np.tan(np.pi / 6)), (10, np.tan(np.pi / 10)), (8, 0.0), (12, 0.0)])
def test_regular_prism(sections, cap_side_mu):
    """
    Check the transition matrix of regular prisms.

    Cap <-> side: the axis is parallel to the goal side's edge; the sides it meets make angle
    pi/n with it when n = 2 mod 4 and contain it when n = 0 mod 4. Side <-> side pivots about
    the prism axis with contacts on the caps: mu = 0.
    """
    part = mesh_part(trimesh.creation.cylinder(radius=1.0, height=3.0, sections=sections))
    poses = stable_poses(part)
    matrix = transition_matrix(part, poses, mu=1.0)
    required = matrix.required_mu()
    caps = [p.id for p in poses if abs(p.normal[2]) > 0.5]
    sides = [p.id for p in poses if abs(p.normal[2]) < 0.5]
    for i in caps:
        for j in sides:
            assert required[i, j] == pytest.approx(cap_side_mu, abs=1e-9)
            assert required[j, i] == pytest.approx(cap_side_mu, abs=1e-9)
    for i in sides:
        for j in sides:
            if i != j and np.dot(poses[i].normal, poses[j].normal) > -0.999:
                assert required[i, j] == pytest.approx(0.0, abs=1e-9)


def test_pyramid_on_its_base_cannot_be_reoriented_with_small_friction():
    height = 1.5
    vertices = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, height]], float)
    part = mesh_part(trimesh.convex.convex_hull(vertices))
    poses = stable_poses(part)
    base = 0
    matrix = transition_matrix(part, poses, mu=0.3)
    required = matrix.required_mu()
    # Base <-> lateral face: the axis runs parallel to the base edge, contacts on the two
    # adjacent lateral faces, whose normals make angle atan(1/height) with it.
    np.testing.assert_allclose(required[base, 1:], 1.0 / height, atol=1e-9)
    np.testing.assert_allclose(required[1:, base], 1.0 / height, atol=1e-9)
    lengths = plan_lengths(matrix)
    assert (lengths[base, 1:] == -1).all() and (lengths[1:, base] == -1).all()
    assert shortest_plan(matrix, base, 1) is None
    assert shortest_plan(transition_matrix(part, poses, mu=0.7), base, 1) is not None


@pytest.mark.slow
@pytest.mark.parametrize('maker', [
    lambda: mesh_part(random_extrusion(3)),
    lambda: mesh_part(random_extrusion(11)),
    lambda: mesh_part(trimesh.load(f'{DIFFERENTIAL}/diff_arm.stl')),
    lambda: mesh_part(trimesh.load(f'{DIFFERENTIAL}/diff_leftshaft.stl')),
])
def test_infinite_friction_and_com_inside_gives_every_single_grasp(maker):
    """Section VII: solution-completeness with the COG inside the part and infinite mu."""
    part = maker()
    assert part.com_inside_part
    poses = stable_poses(part)
    matrix = transition_matrix(part, poses, mu=np.inf)
    for i, row in enumerate(matrix.transitions):
        for j, item in enumerate(row):
            if i != j and np.dot(poses[i].normal, poses[j].normal) > -1 + 1e-9:
                assert item.accessible and item.feasible(np.inf), (i, j)


def test_fig3_extrusion_has_envelopes_of_several_segments(notched_part):
    assert (notched_part.n_vertices, notched_part.n_faces) == (18, 11)
    poses = stable_poses(notched_part)
    assert len(poses) == 6
    matrix = transition_matrix(notched_part, poses, mu=0.5)
    families = [item.family for row in matrix.transitions for item in row
                if item is not None and item.accessible]
    assert len(families) == 24    # 30 ordered pairs minus 6 anti-parallel
    assert max(len(f.intervals) for f in families) >= 2
    upper_faces = [len({i.face_positive for i in f.intervals}) for f in families]
    assert max(upper_faces) >= 2


def test_gripper_limits_shrink_the_family():
    part = mesh_part(trimesh.creation.box([4.0, 2.0, 1.0]))
    poses = stable_poses(part)
    free = transition_matrix(part, poses, mu=0.5)
    # Pose 0 -> 4 pivots about an axis along y: jaw opening 2 (the box's y extent).
    narrow = transition_matrix(part, poses, mu=0.5, limits=GripperLimits(max_opening=1.5))
    assert free.transitions[0][4].accessible and not narrow.transitions[0][4].accessible
    # Pose 2 -> 0 pivots about x: contacts on the x faces, 4 apart.
    assert not transition_matrix(part, poses, mu=0.5, limits=GripperLimits(
        max_opening=3.9)).transitions[2][0].accessible
    assert transition_matrix(part, poses, mu=0.5, limits=GripperLimits(
        max_opening=4.1)).transitions[2][0].accessible
    tip = transition_matrix(part, poses, mu=0.5, limits=GripperLimits(fingertip_radius=0.2))
    interval = tip.transitions[0][4].family.intervals
    # Pose 0 -> 4: contacts (lambda, +-1, 0) on the 4 x 1 faces y = +-1; the face edge at
    # x = 2 must stay 0.2 away: lambda in [0, 1.8] (free: [0, 2]).
    assert free.transitions[0][4].family.intervals[-1].lambda_max == pytest.approx(2.0)
    assert interval[0].lambda_min == pytest.approx(0.0, abs=1e-12)
    assert interval[-1].lambda_max == pytest.approx(1.8)
    # A 0.6 radius fingertip does not fit the 1-high face at all.
    assert not transition_matrix(part, poses, mu=0.5, limits=GripperLimits(
        fingertip_radius=0.6)).transitions[0][4].accessible
    high = transition_matrix(part, poses, mu=0.5, limits=GripperLimits(min_axis_height=0.8))
    # From pose 0 (resting on -z, COG at height 0.5) pivoting to 4: the axis rises with lambda
    # at rate f . s = 0, so a 0.8 high axis is impossible; to pose 2 likewise.
    assert not high.transitions[0][4].accessible


def test_bad_arguments():
    part = mesh_part(trimesh.creation.box())
    poses = stable_poses(part)
    with pytest.raises(InvalidArgumentError, match='friction'):
        transition_matrix(part, poses, mu=-1.0)
    with pytest.raises(InvalidArgumentError):
        GripperLimits(max_opening=-2.0)
    matrix = transition_matrix(part, poses, mu=0.5)
    with pytest.raises(UnknownPoseError, match='out of range'):
        shortest_plan(matrix, 0, 17)


def test_single_target_query_matches_the_full_matrix_with_less_work(notched_part):
    poses = stable_poses(notched_part)
    for mu in (0.0, 0.5, 2.0):
        matrix = transition_matrix(notched_part, poses, mu)
        for goal in range(len(poses)):
            plans, arcs = plans_to_goal(notched_part, poses, goal, mu)
            assert arcs < len(poses) * (len(poses) - 1)
            for start in range(len(poses)):
                full = shortest_plan(matrix, start, goal)
                single = plans[start]
                assert (full is None) == (single is None)
                if full is not None:
                    assert full.poses == single.poses
                    assert full.worst_required_mu == single.worst_required_mu


def test_plans_prefer_fewer_grasps_then_lower_friction(notched_part):
    poses = stable_poses(notched_part)
    matrix = transition_matrix(notched_part, poses, mu=0.5)
    lengths = plan_lengths(matrix)
    required = matrix.required_mu()
    for start in range(len(poses)):
        for goal in range(len(poses)):
            plan = shortest_plan(matrix, start, goal)
            assert len(plan.steps) == lengths[start, goal]
            # Brute force over all two-step plans when the plan has two steps.
            if len(plan.steps) == 2:
                best = min(max(required[start, k], required[k, goal]) for k in range(len(poses))
                           if k not in (start, goal) and required[start, k] <= 0.5 and
                           required[k, goal] <= 0.5)
                assert plan.worst_required_mu == pytest.approx(best)
    assert shortest_plan(matrix, 4, 0, max_steps=1) is None
    assert shortest_plan(matrix, 3, 3).steps == ()


@pytest.mark.slow
@pytest.mark.parametrize('maker', [
    lambda: trimesh.creation.box([4.0, 2.0, 1.0]),
    lambda: trimesh.creation.cylinder(radius=1.0, height=3.0, sections=9),
    lambda: trimesh.convex.convex_hull(np.random.default_rng(7).normal(size=(60, 3))),
    lambda: trimesh.creation.icosphere(1),
])
def test_star_shaped_walk_equals_the_general_sweep(maker):
    mesh = maker()
    rotation = trimesh.transformations.random_rotation_matrix(np.random.default_rng(1).random(3))
    mesh.apply_transform(rotation)
    part = mesh_part(mesh)
    assert part.star_shaped
    poses = stable_poses(part)
    sweep = transition_matrix(part, poses, 0.5, method='sweep')
    star = transition_matrix(part, poses, 0.5, method='star')
    for row_a, row_b in zip(sweep.transitions, star.transitions, strict=True):
        for a, b in zip(row_a, row_b, strict=True):
            if a is None or a.family is None:
                continue
            np.testing.assert_allclose(a.family.interval_bounds, b.family.interval_bounds,
                                       atol=part.size * 1e-9)
            np.testing.assert_array_equal(a.family.interval_faces, b.family.interval_faces)
            np.testing.assert_allclose(a.family.interval_mu, b.family.interval_mu, atol=1e-12)


def test_non_star_shaped_parts_are_detected(notched_part):
    assert not notched_part.star_shaped
    assert mesh_part(trimesh.creation.box()).star_shaped


def _brute_force_lengths(matrix, avoid):
    """Fewest grasps by breadth-first search over every path, no avoided pose in between."""
    m = matrix.m
    lengths = np.full((m, m), -1, dtype=int)
    for start in range(m):
        frontier, seen, level = [start], {start}, 0
        lengths[start, start] = 0
        while frontier:
            level += 1
            following = []
            for u in frontier:
                if u in avoid and u != start:
                    continue
                for v in range(m):
                    if v not in seen and matrix.transitions[u][v].feasible(matrix.mu):
                        seen.add(v)
                        lengths[start, v] = level
                        following.append(v)
            frontier = following
    return lengths


@pytest.mark.parametrize('avoid', [(), (2,), (2, 3), (4, 5)])
def test_plans_can_avoid_passing_through_poses(notched_part, avoid):
    poses = stable_poses(notched_part)
    matrix = transition_matrix(notched_part, poses, mu=0.5)
    lengths = plan_lengths(matrix, avoid=avoid)
    np.testing.assert_array_equal(lengths, _brute_force_lengths(matrix, set(avoid)))
    for start in range(len(poses)):
        for goal in range(len(poses)):
            plan = shortest_plan(matrix, start, goal, avoid=avoid)
            if lengths[start, goal] < 0:
                assert plan is None
                continue
            assert len(plan.steps) == lengths[start, goal]
            assert not set(plan.poses[1:-1]) & set(avoid)
    with pytest.raises(UnknownPoseError):
        shortest_plan(matrix, 0, 1, avoid=(9,))


def test_min_hang_distance_keeps_the_cog_below_the_axis():
    """
    Check that min_hang_distance keeps the COG below the axis.

    Box 4 x 2 x 1, pose 0 -> 4 about an axis along y: the grasps are lambda in [0, 2] (contacts
    (lambda, +-1, 0)); a 0.5 least hang leaves [0.5, 2], and the optimal grasp moves to the
    middle of what is left.
    """
    part = mesh_part(trimesh.creation.box([4.0, 2.0, 1.0]))
    poses = stable_poses(part)
    free = transition_matrix(part, poses, mu=0.5).transitions[0][4]
    hung = transition_matrix(part, poses, mu=0.5,
                             limits=GripperLimits(min_hang_distance=0.5)).transitions[0][4]
    assert free.family.intervals[0].lambda_min == pytest.approx(0.0, abs=1e-12)
    assert hung.family.intervals[0].lambda_min == pytest.approx(0.5)
    assert hung.family.intervals[-1].lambda_max == pytest.approx(2.0)
    assert hung.grasp.hang_distance == pytest.approx(1.25)
    assert not transition_matrix(part, poses, mu=0.5, limits=GripperLimits(
        min_hang_distance=2.5)).transitions[0][4].accessible
    with pytest.raises(InvalidArgumentError):
        GripperLimits(min_hang_distance=-1.0)
