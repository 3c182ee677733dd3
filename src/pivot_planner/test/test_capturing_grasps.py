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
Test capturing pivot grasps and the augmented transition graph.

Against a dense brute force over (axis angle, q, lambda) by ray casting.
"""

import importlib

import numpy as np
import pytest
import trimesh

from part_builders import NOTCHED_OUTLINE, extrusion, mesh_part
from pivot_planner.core import (GripperLimits, augmented_matrix, capture_regions,
                                capturing_grasp, capturing_grasps, gauss_map, shortest_plan,
                                stable_poses, transition_matrix, tumble)

RESOLUTION = np.radians(6.0)
DEPTH = 0.02   # of the part's size, as capturing_grasps' default


def tapered_notched():
    """
    Return the Fig. 3-like notched extrusion with its top scaled by 0.6.

    No face is normal to another, so the optimal grasps need real friction.
    """
    mesh = extrusion(NOTCHED_OUTLINE, 30.0)
    vertices = mesh.vertices.copy()
    top = vertices[:, 2] > 15.0
    centre = np.array([30.0, 20.0])
    vertices[top, :2] = centre + 0.6 * (vertices[top, :2] - centre)
    mesh.vertices = vertices
    return mesh_part(mesh)


def _line_hits(part, origin, direction):
    """
    Return parameters t and triangle ids where the line origin + t direction crosses the mesh.

    origin : (k, 3); direction : (3,)  ->  list of (t (h,), triangle (h,)) per line.
    """
    tri = part.vertices[part.triangles]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum('ij,ij->i', e1, p)
    ok = np.abs(det) > 1e-12
    result = []
    for o in origin:
        s = o - tri[:, 0]
        u = np.einsum('ij,ij->i', s, p) / np.where(ok, det, 1.0)
        qv = np.cross(s, e1)
        v = (qv @ direction) / np.where(ok, det, 1.0)
        t = np.einsum('ij,ij->i', e2, qv) / np.where(ok, det, 1.0)
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1)
        result.append((t[hit], np.flatnonzero(hit)))
    return result


def _ray_cast_mu(part, axis, q, hang):
    """Return the friction the grasp on the line c - hang q + t axis needs, by ray casting."""
    origin = (part.com - np.outer(hang, q))
    out = np.full(len(origin), np.inf)
    for k, (t, triangles) in enumerate(_line_hits(part, origin, axis)):
        if len(t) < 2:
            continue
        cosines = np.abs(part.triangle_normals[triangles[[np.argmin(t), np.argmax(t)]]] @ axis)
        worst = cosines.min()
        if worst > 1e-9:
            out[k] = np.sqrt(max(0.0, 1.0 - worst ** 2)) / worst
    return out


def _brute_force_mu(part, start, regions, goal_id, step_deg=3.0, hangs=40):
    """
    Return the least required friction over a dense grid, by ray casting.

    The grid is of axis angle, q on the circle q . a = 0 and lambda, each grasp's contacts found
    by ray casting.
    """
    s = start.normal
    helper = np.eye(3)[int(np.argmin(np.abs(s)))]
    u = np.cross(s, helper)
    u /= np.linalg.norm(u)
    v = np.cross(s, u)
    best = np.inf
    hang = np.linspace(0.0, part.size, hangs + 1)[1:]
    for phi in np.radians(np.arange(0.0, 180.0, step_deg)):
        axis = np.cos(phi) * u + np.sin(phi) * v
        across = np.cross(axis, s)
        theta = np.radians(np.arange(step_deg / 2, 360.0, step_deg))
        q = np.cos(theta)[:, None] * s + np.sin(theta)[:, None] * across
        inside = regions.contains(goal_id, q, DEPTH * part.size)
        for x in q[inside]:
            best = min(best, float(_ray_cast_mu(part, axis, x, hang).min()))
    return best


def _check_valid(part, gauss, regions, start, capture):
    grasp = capture.grasp
    q, axis = grasp.configuration, grasp.axis
    assert abs(axis @ start.normal) < 1e-9 and abs(axis @ q) < 1e-9
    assert tumble(gauss, q).pose_id == capture.to_id
    assert gauss.height(q)[0] < regions.barriers[capture.to_id]
    assert capture.depth >= DEPTH * part.size * (1 - 1e-9)
    cast = _ray_cast_mu(part, axis, q, np.array([grasp.hang_distance]))[0]
    assert cast == pytest.approx(capture.required_mu, abs=1e-6)
    for contact in (grasp.contact_positive, grasp.contact_negative):
        offset = contact - (part.com - grasp.hang_distance * q)
        assert np.linalg.norm(np.cross(offset, axis)) < 1e-6 * part.size


@pytest.fixture(scope='module')
def box():
    part = mesh_part(trimesh.creation.box(extents=(10.0, 20.0, 30.0)))
    poses = stable_poses(part)
    gauss = gauss_map(part, poses)
    return part, poses, gauss, capture_regions(gauss)


@pytest.mark.slow
def test_anti_parallel_pairs_of_a_box_get_single_capturing_grasps(box):
    part, poses, gauss, regions = box
    matrix = transition_matrix(part, poses, mu=0.5)
    anti = [(i, j) for i in range(6) for j in range(6)
            if i != j and poses[i].normal @ poses[j].normal < -0.999]
    assert len(anti) == 6
    captures = capturing_grasps(part, poses, regions, resolution=RESOLUTION, pairs=anti)
    for (i, j) in anti:
        assert not matrix.transitions[i][j].accessible
        capture = captures[(i, j)]
        assert capture is not None, (i, j)
        _check_valid(part, gauss, regions, poses[i], capture)
        assert capture.required_mu == pytest.approx(0.0, abs=1e-9)
    augmented = augmented_matrix(matrix, captures)
    for (i, j) in anti:
        plan = shortest_plan(augmented, i, j)
        assert len(plan.steps) == 1 and plan.steps[0].use_capture
    # Where an exact pivot grasp holds it is preferred.
    plan = shortest_plan(augmented, 0, 2)
    assert len(plan.steps) == 1 and not plan.steps[0].use_capture


@pytest.mark.slow
@pytest.mark.parametrize('pair', [(0, 1), (2, 3), (4, 5)])
def test_box_capturing_grasp_is_optimal_against_brute_force(box, pair):
    part, poses, gauss, regions = box
    capture = capturing_grasp(part, poses, regions, *pair, resolution=RESOLUTION)
    brute = _brute_force_mu(part, poses[pair[0]], regions, pair[1])
    assert capture.required_mu <= brute + 1e-6


@pytest.fixture(scope='module')
def notched():
    part = tapered_notched()
    poses = stable_poses(part)
    gauss = gauss_map(part, poses)
    return part, poses, gauss, capture_regions(gauss)


@pytest.mark.slow
def test_non_convex_capturing_grasps_are_valid_and_optimal(notched):
    part, poses, gauss, regions = notched
    captures = capturing_grasps(part, poses, regions)
    found = [c for c in captures.values() if c is not None]
    assert len(found) >= len(captures) // 2
    assert max(c.required_mu for c in found) > 0.3
    for capture in found:
        _check_valid(part, gauss, regions, poses[capture.from_id], capture)
    for (i, j), capture in sorted(captures.items()):
        brute = _brute_force_mu(part, poses[i], regions, j, step_deg=4.0, hangs=30)
        mine = capture.required_mu if capture is not None else np.inf
        assert mine <= brute + 1e-6, (i, j, mine, brute)


@pytest.mark.slow
def test_capturing_grasps_widen_the_graph(notched):
    part, poses, gauss, regions = notched
    matrix = transition_matrix(part, poses, mu=0.3)
    captures = capturing_grasps(part, poses, regions, resolution=RESOLUTION)
    augmented = augmented_matrix(matrix, captures)
    before = matrix.feasible().sum()
    after = augmented.feasible().sum()
    assert after > before
    for i, row in enumerate(augmented.transitions):
        for j, item in enumerate(row):
            if item is None:
                continue
            if matrix.transitions[i][j].feasible(0.3):
                assert not item.use_capture and item.grasp is matrix.transitions[i][j].grasp
            elif item.use_capture:
                assert item.capture.required_mu <= 0.3


def test_min_start_lever_keeps_half_turns_off_the_inverted_balance(box):
    """
    Keep the half turns' capturing grasps off the inverted balance with min_start_lever.

    The box's opposite faces are a half turn apart: without the limit their capturing grasps
    start close to the inverted balance, with it gravity's lever at the start, lambda |s x q|,
    is at least the limit (a brute-force check of every grasp found).
    """
    part, poses, gauss, regions = box
    anti = [(i, j) for i in range(6) for j in range(6)
            if i != j and poses[i].normal @ poses[j].normal < -0.999]
    lever = 0.025 * part.size

    def start_lever(capture):
        grasp = capture.grasp
        return grasp.hang_distance * np.linalg.norm(np.cross(poses[capture.from_id].normal,
                                                             grasp.configuration))

    free = capturing_grasps(part, poses, regions, resolution=RESOLUTION, pairs=anti)
    assert min(start_lever(c) for c in free.values()) < lever
    limited = capturing_grasps(part, poses, regions, resolution=RESOLUTION, pairs=anti,
                               limits=GripperLimits(min_start_lever=lever))
    found = [c for c in limited.values() if c is not None]
    assert found
    for capture in found:
        assert start_lever(capture) >= lever * (1 - 1e-9), capture
        _check_valid(part, gauss, regions, poses[capture.from_id], capture)
    # Turns of at most 90 deg are not limited.
    i, j = next((i, j) for i in range(6) for j in range(6)
                if abs(poses[i].normal @ poses[j].normal) < 1e-9)
    assert transition_matrix(part, poses, mu=0.5, limits=GripperLimits(
        min_start_lever=10 * part.size)).transitions[i][j].accessible


def _regular_prism(sides, radius, height):
    angles = 2.0 * np.pi * np.arange(sides) / sides
    return extrusion(np.column_stack([radius * np.cos(angles), radius * np.sin(angles)]), height)


def _cross_plate():
    arms = [(-24, -7), (-7, -7), (-7, -24), (7, -24), (7, -7), (24, -7), (24, 7), (7, 7),
            (7, 24), (-7, 24), (-7, 7), (-24, 7)]
    return extrusion(arms, 10.0)


def _moved(mesh, seed):
    """Return the mesh under a seeded random rigid motion (the part frame is arbitrary)."""
    from scipy.spatial.transform import Rotation
    moved = mesh.copy()
    transform = np.eye(4)
    transform[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    transform[:3, 3] = np.random.default_rng(seed).uniform(-50.0, 50.0, 3)
    moved.apply_transform(transform)
    return moved


# The cube (O, 24 rotations), a hexagonal prism (D6) and the cross plate (D4, non-convex), the
# last two moved rigidly at random. Each start pose that a symmetry carries from one searched
# before is not searched: its grasps are carried over and solved again on the mesh.
@pytest.mark.slow
@pytest.mark.parametrize('name, mesh, fewer', [
    ('cube', trimesh.creation.box(extents=(20.0, 20.0, 20.0)), 4.0),
    ('hexagonal prism', _moved(_regular_prism(6, 15.0, 20.0), 3), 2.0),
    ('cross plate', _moved(_cross_plate(), 5), 2.0)])
def test_capturing_grasps_per_symmetry_class_match_the_full_search(
        name, mesh, fewer, monkeypatch):
    from pivot_planner.core import part_symmetry
    module = importlib.import_module('pivot_planner.core.capturing_grasps')
    part = mesh_part(mesh)
    poses = stable_poses(part)
    gauss = gauss_map(part, poses)
    regions = capture_regions(gauss)
    limits = GripperLimits(min_hang_distance=0.1 * part.size, min_start_lever=0.05 * part.size)
    calls = []
    grasp = module._StartEvaluator.grasp
    monkeypatch.setattr(module._StartEvaluator, 'grasp',
                        lambda self, q: calls.append(1) or grasp(self, q))
    full = capturing_grasps(part, poses, regions, limits, RESOLUTION)
    full_calls = len(calls)
    calls.clear()
    group = part_symmetry(part)
    assert group.order > 1
    classed = capturing_grasps(part, poses, regions, limits, RESOLUTION, symmetry=group)
    assert full_calls >= fewer * len(calls), (name, full_calls, len(calls))
    assert classed.keys() == full.keys()
    assert sum(c is not None for c in full.values()) >= 6, name
    for key, capture in classed.items():
        if full[key] is not None:   # nothing the full search finds is lost
            assert capture is not None, (name, key)
            # The same optimum or one a local refinement away (the cross plate's differ by
            # 0.4 %), never a worse grasp beyond that.
            assert capture.required_mu <= full[key].required_mu * 1.01 + 1e-9, (name, key)
        if capture is not None:
            assert (capture.from_id, capture.to_id) == key
            _check_valid(part, gauss, regions, poses[key[0]], capture)
