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
Test the completeness and soundness of the envelopes against an independent brute force.

Sample lambda densely and ray-cast the axis line from +-infinity through every triangle.
"""

import numpy as np
import pytest
import trimesh

from pivot_planner.core import stable_poses, transition_matrix

from part_builders import DIFFERENTIAL, extrusion, mesh_part, random_extrusion, NOTCHED_OUTLINE

SAMPLES = 600


def _line_hits(part, origin, direction):
    """Parameters t and triangle ids where origin + t direction crosses the mesh."""
    corners = part.vertices[part.triangles]
    e1 = corners[:, 1] - corners[:, 0]
    e2 = corners[:, 2] - corners[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum('ij,ij->i', e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - corners[:, 0]
    u = np.einsum('ij,ij->i', s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum('ij,ij->i', e2, q) * inv
    eps = 1e-9
    hit = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps)
    return t[hit], np.flatnonzero(hit)


def _mu(normal, axis):
    along = abs(normal @ axis)
    return np.inf if along == 0 else np.linalg.norm(np.cross(normal, axis)) / along


def _first_contacts(part, axis, foot):
    t, ids = _line_hits(part, foot, axis)
    if len(t) == 0:
        return None
    scale = part.size * 1e-9
    top, bottom = t.max(), t.min()
    mu_top = min(_mu(part.triangle_normals[i], axis) for i in ids[t >= top - scale])
    mu_bottom = min(_mu(part.triangle_normals[i], axis) for i in ids[t <= bottom + scale])
    return top, bottom, max(mu_top, mu_bottom)


def brute_force_required_mu(part, s, f):
    axis = np.cross(s, f)
    axis /= np.linalg.norm(axis)
    reach = np.max((part.vertices - part.com) @ -f)
    best = np.inf
    # Irrational offset keeps samples off the mesh's special heights.
    for lam in (np.arange(SAMPLES) + 0.5 / np.sqrt(2.0)) / SAMPLES * reach:
        found = _first_contacts(part, axis, part.com - lam * f)
        if found is not None and found[0] - found[1] > part.size * 1e-9:
            best = min(best, found[2])
    return best


def _step_block():
    """
    Return two stacked boxes whose step face lies in the grasp planes.

    The COG put at the step height puts the step face (and edges and vertices) in the grasp
    planes of the horizontal-axis arcs: the degeneracies of Fig. 6.
    """
    outline = [(0, 0), (40, 0), (40, 10), (25, 10), (25, 20), (0, 20)]
    return mesh_part(extrusion(outline, 15.0), com=[18.0, 10.0, 7.5])


PARTS = {
    'subdivided_box': lambda: mesh_part(trimesh.creation.box([4.0, 3.0, 2.0]).subdivide()),
    'step_face_in_plane': _step_block,
    'fig3_extrusion': lambda: mesh_part(extrusion(NOTCHED_OUTLINE, 30.0)),
    'random_extrusion_5': lambda: mesh_part(random_extrusion(5, n=11)),
    'random_extrusion_8': lambda: mesh_part(random_extrusion(8, n=7)),
    'diff_motor_cover': lambda: mesh_part(trimesh.load(f'{DIFFERENTIAL}/diff_motor_cover.stl')),
    'diff_leftshaft': lambda: mesh_part(trimesh.load(f'{DIFFERENTIAL}/diff_leftshaft.stl')),
}


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(PARTS))
def test_envelopes_are_complete_and_sound(name):
    part = PARTS[name]()
    poses = stable_poses(part, min_margin=part.size * 1e-3)
    matrix = transition_matrix(part, poses, mu=np.inf)
    rng = np.random.default_rng(17)
    pairs = [(i, j) for i in range(len(poses)) for j in range(len(poses))
             if i != j and matrix.transitions[i][j].family is not None]
    limit = 40 if part.n_triangles < 200 else 12   # every arc of the small parts
    chosen = [pairs[k] for k in rng.choice(len(pairs), size=min(limit, len(pairs)),
                                           replace=False)]
    for i, j in chosen:
        item = matrix.transitions[i][j]
        s, f = poses[i].normal, poses[j].normal
        # Completeness: brute force never beats the exact algorithm.
        brute = brute_force_required_mu(part, s, f)
        if np.isfinite(brute):
            assert item.accessible, (name, i, j, brute)
            assert item.required_mu <= brute + 1e-6, (name, i, j, item.required_mu, brute)
        if not item.accessible:
            continue
        # Soundness of the reported optimal grasp.
        grasp = item.grasp
        foot = part.com - grasp.hang_distance * f
        for contact in (grasp.contact_positive, grasp.contact_negative):
            offset = contact - foot
            np.testing.assert_allclose(np.cross(offset, grasp.axis), 0.0, atol=part.size * 1e-9)
        top, bottom, mu = _first_contacts(part, grasp.axis, foot)
        np.testing.assert_allclose(grasp.contact_positive, foot + top * grasp.axis,
                                   atol=part.size * 1e-8)
        np.testing.assert_allclose(grasp.contact_negative, foot + bottom * grasp.axis,
                                   atol=part.size * 1e-8)
        assert mu <= grasp.required_mu + 1e-6, (name, i, j)
        assert grasp.hang_distance > 0.0
