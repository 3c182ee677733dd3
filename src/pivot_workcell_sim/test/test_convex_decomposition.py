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
Test the convex decomposition of part meshes.

Convex parts keep their hull, the pieces cover the mesh and nothing more, results are
deterministic and come back from memory and disk, and a failing CoACD falls back to V-HACD.
"""

from dataclasses import replace
import os

import numpy as np
import pytest
import trimesh

from nonconvex_parts import l_bracket, u_channel
from pivot_workcell_sim import convex_decomposition
from pivot_workcell_sim.convex_decomposition import (DEFAULT_SETTINGS, coacd_options,
                                                     decompose, is_convex, mesh_key,
                                                     read_hulls, simplify)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """Give a fresh disk cache and an empty memory cache."""
    monkeypatch.setenv('PIVOT_CACHE_DIR', str(tmp_path / 'decompositions'))
    monkeypatch.setattr(convex_decomposition, '_MEMORY', {})
    return tmp_path / 'decompositions'


def _union_volume(hulls):
    """Volume of the union of convex hulls by a seeded Monte Carlo count in their box."""
    rng = np.random.default_rng(7)
    points = np.concatenate(hulls)
    low, high = points.min(axis=0), points.max(axis=0)
    samples = rng.uniform(low, high, size=(200000, 3))
    inside = np.zeros(len(samples), bool)
    for hull in hulls:
        mesh = trimesh.convex.convex_hull(hull)
        offsets = np.einsum('ij,ij->i', mesh.face_normals, mesh.triangles[:, 0])
        inside |= np.all(samples @ mesh.face_normals.T <= offsets + 1e-12, axis=1)
    return inside.mean() * np.prod(high - low)


def test_a_convex_part_is_its_own_hull_and_never_decomposed(cache):
    box = trimesh.creation.box([0.03, 0.02, 0.01])
    assert is_convex(box.vertices, box.faces)
    result = decompose(box.vertices, box.faces)
    assert result.method == 'convex' and len(result.hulls) == 1 and result.path == ''
    assert not cache.exists() or not os.listdir(cache)


def test_the_bracket_is_cut_into_pieces_of_its_own_volume(cache):
    part = l_bracket()
    assert not is_convex(part.vertices, part.triangles)
    result = decompose(part.vertices, part.triangles)
    assert result.method == 'coacd' and 2 <= len(result.hulls) <= DEFAULT_SETTINGS.max_convex_hull
    # The hull would add the notch's 24 x 34 / 2 mm^2 triangle (x 20 mm) to the 7680 mm^3.
    assert part.volume == pytest.approx(7.68e-6, rel=1e-9)
    assert _union_volume(result.hulls) == pytest.approx(part.volume, rel=0.02)
    assert trimesh.convex.convex_hull(part.vertices).volume > 1.9 * part.volume


def test_decompositions_are_deterministic_and_cached_on_disk_and_in_memory(
        cache, monkeypatch, tmp_path):
    part = u_channel()
    first = decompose(part.vertices, part.triangles)
    assert first.seconds > 0.0 and os.path.exists(first.path)
    assert os.path.dirname(first.path) == str(cache)
    assert decompose(part.vertices, part.triangles) is first          # memory
    monkeypatch.setattr(convex_decomposition, '_MEMORY', {})
    from_disk = decompose(part.vertices, part.triangles)
    assert from_disk.seconds == 0.0 and from_disk.method == 'coacd'
    assert all(np.array_equal(a, b) for a, b in zip(first.hulls, from_disk.hulls))
    # A fresh cache decomposes again, to the same pieces (CoACD's seed is fixed).
    monkeypatch.setenv('PIVOT_CACHE_DIR', str(tmp_path / 'other'))
    monkeypatch.setattr(convex_decomposition, '_MEMORY', {})
    again = decompose(part.vertices, part.triangles)
    assert again.seconds > 0.0 and len(again.hulls) == len(first.hulls)
    assert all(np.allclose(a, b, atol=1e-12) for a, b in zip(first.hulls, again.hulls))
    # Other settings are another cache entry.
    other = decompose(part.vertices, part.triangles, replace(DEFAULT_SETTINGS, seed=1))
    assert other.path != again.path


def test_coacd_over_its_time_limit_falls_back_to_vhacd(cache):
    part = l_bracket()
    result = decompose(part.vertices, part.triangles, replace(DEFAULT_SETTINGS, time_limit=1e-3))
    assert result.method == 'vhacd' and len(result.hulls) >= 2
    assert read_hulls(result.path)[1] == 'vhacd'
    assert _union_volume(result.hulls) < 1.5 * part.volume


def test_both_over_their_time_limits_leave_the_convex_hull(cache):
    part = l_bracket()
    result = decompose(part.vertices, part.triangles,
                       replace(DEFAULT_SETTINGS, time_limit=1e-3, fallback_time_limit=1e-3))
    assert result.method == 'hull' and len(result.hulls) == 1


def test_a_detailed_mesh_gets_the_coarse_search(cache):
    """A mesh above coarse_above is decomposed with the coarse options, and keyed by them."""
    part = l_bracket()
    count = len(part.triangles)
    assert count <= DEFAULT_SETTINGS.coarse_above
    fine = coacd_options(DEFAULT_SETTINGS, count)
    assert (fine['threshold'], fine['mcts_iterations']) == \
        (DEFAULT_SETTINGS.threshold, DEFAULT_SETTINGS.mcts_iterations)
    # The coarse settings do not change the key (and so the cache) of a mesh that is not
    # detailed.
    assert mesh_key(part.vertices, part.triangles, DEFAULT_SETTINGS) == mesh_key(
        part.vertices, part.triangles, replace(DEFAULT_SETTINGS, coarse_threshold=0.3))
    detailed = replace(DEFAULT_SETTINGS, coarse_above=count - 1)
    coarse = coacd_options(detailed, count)
    assert (coarse['threshold'], coarse['resolution'], coarse['mcts_nodes'],
            coarse['mcts_iterations'], coarse['mcts_max_depth']) == (
        DEFAULT_SETTINGS.coarse_threshold, DEFAULT_SETTINGS.coarse_resolution,
        DEFAULT_SETTINGS.coarse_mcts_nodes, DEFAULT_SETTINGS.coarse_mcts_iterations,
        DEFAULT_SETTINGS.coarse_mcts_max_depth)
    assert not any(name.startswith('coarse_') for name in coarse)
    assert mesh_key(part.vertices, part.triangles, detailed) != \
        mesh_key(part.vertices, part.triangles, DEFAULT_SETTINGS)
    result = decompose(part.vertices, part.triangles, detailed)
    assert result.method == 'coacd' and len(result.hulls) >= 2
    assert _union_volume(result.hulls) < 1.5 * part.volume


def test_a_huge_mesh_is_simplified_to_its_triangle_budget():
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=0.02)    # 81920 triangles
    vertices, triangles = simplify(sphere.vertices, sphere.faces, 5000)
    assert 1000 < len(triangles) <= 5000
    radii = np.linalg.norm(vertices, axis=1)
    assert np.all(np.abs(radii - 0.02) < 1e-3)
