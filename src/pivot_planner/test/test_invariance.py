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

"""Rotating and translating the mesh gives the same transition matrix."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
import trimesh

from pivot_planner.core import part_from_arrays, stable_poses, transition_matrix

from part_builders import DIFFERENTIAL, NOTCHED_OUTLINE, extrusion, random_extrusion


@pytest.mark.parametrize('mesh', [extrusion(NOTCHED_OUTLINE, 30.0), random_extrusion(2),
                                  trimesh.load(f'{DIFFERENTIAL}/diff_motor_cover.stl')],
                         ids=['fig3', 'random', 'motor_cover'])
def test_rigid_motion_invariance(mesh):
    rotation = Rotation.from_euler('xyz', [0.3, -1.1, 2.0]).as_matrix()
    shift = np.array([12.0, -40.0, 7.5])
    original = part_from_arrays(mesh.vertices, mesh.faces)
    moved = part_from_arrays(mesh.vertices @ rotation.T + shift, mesh.faces)
    margin = original.size * 1e-3
    poses_a = stable_poses(original, min_margin=margin)
    poses_b = stable_poses(moved, min_margin=margin)
    assert len(poses_a) == len(poses_b)
    # Match poses through the rotated normals.
    match = [int(np.argmax([rotation @ a.normal @ b.normal for b in poses_b])) for a in poses_a]
    assert sorted(match) == list(range(len(poses_b)))
    for a, k in zip(poses_a, match, strict=True):
        np.testing.assert_allclose(rotation @ a.normal, poses_b[k].normal, atol=1e-9)
        assert a.com_height == pytest.approx(poses_b[k].com_height, rel=1e-9)
    mu_a = transition_matrix(original, poses_a, 0.6).required_mu()
    mu_b = transition_matrix(moved, poses_b, 0.6).required_mu()
    # STL coordinates are float32: normals, hence small mu, carry about 1e-7 of roundoff.
    np.testing.assert_allclose(mu_a, mu_b[np.ix_(match, match)], atol=1e-6)
