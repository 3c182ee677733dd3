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
Test quasi-static tumbling, exact pose probabilities and capture regions.

Against independent truth: symmetry, a time-stepped gradient descent of h on the sphere,
dense uniform sampling and brute-force barriers on a fine lattice.
"""

import os

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
import trimesh

from part_builders import DIFFERENTIAL, NOTCHED_OUTLINE, extrusion, mesh_part, random_extrusion
from pivot_planner.core import capture_regions, gauss_map, load_part, settled_pose, tumble
from pivot_planner.core.capturing_grasps import fibonacci_sphere


def _random_directions(count, seed):
    q = np.random.default_rng(seed).normal(size=(count, 3))
    return q / np.linalg.norm(q, axis=1)[:, None]


def _gradient_descent(gauss, q, step=2e-3, max_steps=200000):
    """
    Descend h(q) = max_v v . q on the sphere in time steps, to a stable pose normal.

    Time-stepped steepest descent, run to convergence (independent of the event-driven tumble).
    """
    vertices = gauss.vertices / gauss.size
    normals = np.array([pose.normal for pose in gauss.poses])
    q = q.copy()
    done = np.zeros(len(q), bool)
    label = np.full(len(q), -1)
    for k in range(max_steps):
        active = np.flatnonzero(~done)
        if len(active) == 0:
            break
        rate = step if k < 20000 else step * 0.1
        x = q[active]
        lowest = vertices[np.argmax(x @ vertices.T, axis=1)]
        gradient = lowest - np.einsum('ij,ij->i', lowest, x)[:, None] * x
        x = x - rate * gradient
        x /= np.linalg.norm(x, axis=1)[:, None]
        q[active] = x
        closeness = x @ normals.T
        converged = closeness.max(axis=1) > 1.0 - 1e-6
        label[active[converged]] = np.argmax(closeness[converged], axis=1)
        done[active[converged]] = True
    return label


PARTS = {
    'box': lambda: mesh_part(trimesh.creation.box(extents=(10.0, 20.0, 30.0))),
    'notched': lambda: mesh_part(extrusion(NOTCHED_OUTLINE, 30.0)),
    'random_extrusion': lambda: mesh_part(random_extrusion(5)),
    'diff_stand': lambda: load_part(os.path.join(DIFFERENTIAL, 'diff_stand.stl')),
}


def test_cube_poses_are_equally_likely():
    gauss = gauss_map(mesh_part(trimesh.creation.box(extents=(1.0, 1.0, 1.0))))
    assert gauss.m == 6
    assert np.allclose(gauss.probabilities(), 1.0 / 6.0, atol=1e-12)


def test_box_probabilities_are_symmetric_and_favour_the_large_faces():
    gauss = gauss_map(PARTS['box']())
    probability = gauss.probabilities()
    normals = np.array([pose.normal for pose in gauss.poses])
    assert probability.sum() == pytest.approx(1.0, abs=1e-12)
    by_axis = {}
    for p, n in zip(probability, normals, strict=True):
        by_axis.setdefault(int(np.argmax(np.abs(n))), []).append(p)
    for axis, pair in by_axis.items():
        assert pair[0] == pytest.approx(pair[1], abs=1e-12), axis
    # Resting on the 20 x 30 face (normal along x) is the most likely.
    assert min(by_axis[0]) > min(by_axis[1]) > min(by_axis[2])


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(PARTS))
def test_tumble_matches_time_stepped_gradient_descent(name):
    gauss = gauss_map(PARTS[name]())
    q = _random_directions(60, seed=11)
    event_driven = np.array([tumble(gauss, x).pose_id for x in q])
    stepped = _gradient_descent(gauss, q)
    assert (stepped >= 0).all(), 'gradient descent did not converge'
    assert (event_driven == stepped).mean() >= 0.95, (event_driven, stepped)


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(PARTS))
def test_exact_basins_match_tumbling_and_dense_sampling(name):
    gauss = gauss_map(PARTS[name]())
    probability = gauss.probabilities()
    assert probability.sum() == pytest.approx(1.0, abs=1e-9)
    # The sector labels agree with the event-driven tumble point by point ...
    q = _random_directions(400, seed=3)
    assert (settled_pose(gauss, q) == [tumble(gauss, x).pose_id for x in q]).all()
    # ... and the exact areas with a dense uniform sample (5 sigma).
    dense = _random_directions(200000, seed=4)
    frequency = np.bincount(settled_pose(gauss, dense), minlength=gauss.m) / len(dense)
    sigma = np.sqrt(probability * (1 - probability) / len(dense))
    assert (np.abs(frequency - probability) <= 5 * sigma + 1e-4).all()


def test_tumble_path_features_descend():
    gauss = gauss_map(PARTS['notched']())
    for q in _random_directions(20, seed=8):
        path = tumble(gauss, q)
        heights = [float(gauss.height(f.configuration)[0]) for f in path.features]
        assert all(b <= a + 1e-9 * gauss.size for a, b in zip(heights, heights[1:]))
        assert path.features[-1].kind == 'facet'
        assert gauss.facet_pose[path.features[-1].index[0]] == path.pose_id


def _descend_turning(gauss, q, step=1e-3, max_steps=100000):
    """
    Descend from one configuration, composing the part-frame rotation of the path.

    The same steepest descent for one configuration, composing the turn of each small step
    (about q x q', no spin) into the part-frame rotation of the whole path.
    """
    vertices = gauss.vertices / gauss.size
    normals = np.array([pose.normal for pose in gauss.poses])
    turn = np.eye(3)
    q = np.asarray(q, dtype=float)
    for _ in range(max_steps):
        lowest = vertices[np.argmax(vertices @ q)]
        moved = q - step * (lowest - (lowest @ q) * q)
        moved /= np.linalg.norm(moved)
        normal = np.cross(q, moved)
        size = np.linalg.norm(normal)
        if size < 1e-14:
            break
        angle = np.arctan2(size, q @ moved)
        turn = turn @ Rotation.from_rotvec(-angle * normal / size).as_matrix()
        q = moved
        if (q @ normals.T).max() > 1.0 - 1e-7:
            break
    return int(np.argmax(q @ normals.T)), turn


@pytest.mark.slow
@pytest.mark.parametrize('name', ['box', 'notched'])
def test_tumble_rotation_is_the_turn_integrated_along_the_descent(name):
    """
    Check TumblePath.rotation against the turn integrated along the descent.

    TumblePath.rotation (from the event endpoints) against the small turns of a time-stepped
    descent; it takes the start configuration to the final pose normal.
    """
    gauss = gauss_map(PARTS[name]())
    compared = 0
    for q in _random_directions(12, seed=21):
        path = tumble(gauss, q)
        turn = path.rotation
        np.testing.assert_allclose(turn @ turn.T, np.eye(3), atol=1e-9)
        np.testing.assert_allclose(turn.T @ q, gauss.poses[path.pose_id].normal, atol=1e-9)
        label, integrated = _descend_turning(gauss, q)
        if label != path.pose_id:
            continue   # a start next to a basin boundary
        compared += 1
        difference = Rotation.from_matrix(turn.T @ integrated).magnitude()
        assert np.degrees(difference) < 1.0, (q, np.degrees(difference))
    assert compared >= 10


def test_degenerate_balance_points_end_on_an_adjacent_face_and_leaning_ones_on_theirs():
    gauss = gauss_map(PARTS['box']())
    half = np.array([5.0, 10.0, 15.0])
    unit = lambda v: np.asarray(v, float) / np.linalg.norm(v)  # noqa: E731
    # Balanced on the edge between the +x and +y faces, and on the +x+y+z corner: h is
    # stationary there (a maximum along the edge's normal plane), so the part falls onto one
    # of the faces that meet there, whichever one.
    edge, corner = unit(half * [1, 1, 0]), unit(half)
    adjacent = {'edge': [(0, 1.0), (1, 1.0)], 'corner': [(0, 1.0), (1, 1.0), (2, 1.0)]}
    for name, q in (('edge', edge), ('corner', corner)):
        normal = gauss.poses[tumble(gauss, q).pose_id].normal
        assert any(normal[axis] == pytest.approx(sign) for axis, sign in adjacent[name]), \
            (name, normal)
    # Leaning 1 deg off the balance towards one face, h falls towards that face only
    # (independent truth: h(q) = max_v v . q of the box has its nearest minimum there).
    for axis, sign in adjacent['corner']:
        face = np.zeros(3)
        face[axis] = sign
        for q in (edge, corner):
            if q @ face <= 0:
                continue
            leaning = unit(q + np.radians(1.0) * unit(face - (face @ q) * q))
            normal = gauss.poses[tumble(gauss, leaning).pose_id].normal
            np.testing.assert_allclose(normal, face, atol=1e-9, err_msg=str((q, face)))


def test_box_barriers_are_the_lowest_edge_heights():
    gauss = gauss_map(PARTS['box']())
    regions = capture_regions(gauss)
    for pose, barrier in zip(gauss.poses, regions.barriers, strict=True):
        axis = int(np.argmax(np.abs(pose.normal)))
        half = np.array([5.0, 10.0, 15.0])
        others = [half[k] for k in range(3) if k != axis]
        # Tipping over the edge to the smaller neighbouring half-extent is cheapest.
        expected = np.hypot(half[axis], min(others))
        assert barrier == pytest.approx(expected, rel=1e-12)
    # The well depth is the COG's rise from resting on the face to balancing on that edge.
    for pose, depth in zip(gauss.poses, regions.well_depths(), strict=True):
        axis = int(np.argmax(np.abs(pose.normal)))
        half = np.array([5.0, 10.0, 15.0])
        smaller = min(half[k] for k in range(3) if k != axis)
        assert depth == pytest.approx(np.hypot(half[axis], smaller) - half[axis], rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize('name', ['notched', 'random_extrusion'])
def test_capture_region_membership_and_barriers_against_brute_force(name):
    gauss = gauss_map(PARTS[name]())
    regions = capture_regions(gauss)
    q = _random_directions(3000, seed=21)
    truth = np.array([tumble(gauss, x).pose_id for x in q])
    heights = gauss.height(q)
    for pose in range(gauss.m):
        brute = (heights < regions.barriers[pose]) & (truth == pose)
        assert (regions.contains(pose, q) == brute).all()
    # Barrier: the lowest point where a lattice neighbour pair straddles f's basin boundary.
    lattice = fibonacci_sphere(np.radians(0.5))
    labels = settled_pose(gauss, lattice)
    pairs = cKDTree(lattice).query_pairs(np.radians(0.5) * 1.6, output_type='ndarray')
    split = pairs[labels[pairs[:, 0]] != labels[pairs[:, 1]]]
    h = gauss.height(lattice)
    pair_height = np.maximum(h[split[:, 0]], h[split[:, 1]])
    for pose in range(gauss.m):
        touching = (labels[split[:, 0]] == pose) | (labels[split[:, 1]] == pose)
        brute = pair_height[touching].min()
        assert brute >= regions.barriers[pose] - 1e-9 * gauss.size
        assert brute - regions.barriers[pose] <= np.radians(0.8) * gauss.size


def test_boundary_arcs_lie_on_the_barrier_level_around_the_region():
    gauss = gauss_map(PARTS['notched']())
    regions = capture_regions(gauss)
    for pose in range(gauss.m):
        arcs = regions.boundary(pose)
        assert arcs, pose
        for arc in arcs:
            points = arc.points(7)
            assert np.allclose(np.linalg.norm(points, axis=1), 1.0)
            assert np.allclose(gauss.height(points), regions.barriers[pose],
                               atol=1e-9 * gauss.size)
            # Just inside: away from p_v along the flow ray (same sector, lower h).
            middle = points[3]
            inward = middle - 1e-5 * (arc.k / np.linalg.norm(arc.k) - middle)
            inward /= np.linalg.norm(inward)
            assert regions.contains(pose, inward)[0]
            outward = middle + 1e-5 * (arc.k / np.linalg.norm(arc.k) - middle)
            assert not regions.contains(pose, outward / np.linalg.norm(outward))[0]
