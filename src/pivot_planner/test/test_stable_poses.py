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

"""Stable poses against analytic cases."""

import numpy as np
import pytest
import trimesh

from pivot_planner.core import stable_poses

from part_builders import mesh_part


def test_cuboid_has_six_poses_with_exact_heights_and_margins():
    poses = stable_poses(mesh_part(trimesh.creation.box([4.0, 2.0, 1.0])))
    assert len(poses) == 6
    np.testing.assert_allclose([p.com_height for p in poses], [0.5, 0.5, 1.0, 1.0, 2.0, 2.0])
    np.testing.assert_allclose([p.margin for p in poses], [1.0, 1.0, 0.5, 0.5, 0.5, 0.5])
    assert [p.id for p in poses] == list(range(6))
    assert all(len(p.polygon) == 4 for p in poses)


@pytest.mark.parametrize('sections', [5, 6, 8])
def test_regular_prism(sections):
    prism = trimesh.creation.cylinder(radius=1.0, height=3.0, sections=sections)
    poses = stable_poses(mesh_part(prism))
    assert len(poses) == sections + 2
    apothem = np.cos(np.pi / sections)
    heights = sorted(p.com_height for p in poses)
    np.testing.assert_allclose(heights, sorted([apothem] * sections + [1.5, 1.5]), atol=1e-9)


def test_pyramid_apex_facet_is_absent_and_base_is_most_stable():
    vertices = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 1.5]], float)
    pyramid = trimesh.convex.convex_hull(vertices)
    poses = stable_poses(mesh_part(pyramid))
    assert len(poses) == 5
    np.testing.assert_allclose(poses[0].normal, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(poses[0].com_height, 1.5 / 4)


def test_min_margin_drops_marginal_facets_of_a_tessellated_cylinder():
    cylinder = trimesh.creation.cylinder(radius=10.0, height=5.0, sections=128)
    part = mesh_part(cylinder)
    every = stable_poses(part)
    assert len(every) == 130
    wide = stable_poses(part, min_margin=1.0)
    assert len(wide) == 2 and all(abs(p.normal[2]) == pytest.approx(1.0) for p in wide)


def test_ids_do_not_depend_on_triangle_order():
    box = trimesh.creation.box([3.0, 2.0, 1.0])
    rng = np.random.default_rng(4)
    shuffled = box.faces[rng.permutation(len(box.faces))]
    first = stable_poses(mesh_part(box))
    second = stable_poses(mesh_part(trimesh.Trimesh(box.vertices, shuffled, process=False)))
    for a, b in zip(first, second, strict=True):
        np.testing.assert_allclose(a.normal, b.normal, atol=1e-12)
