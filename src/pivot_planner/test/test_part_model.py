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

"""Part loading and validation: every bad input gets its own error naming the problem."""

import numpy as np
import pytest
import trimesh

from pivot_planner.core import (InvalidArgumentError, InvalidMeshError, NoStablePoseError,
                                PartFileError, load_part, part_from_arrays, stable_poses)
from pivot_planner.core.part_model import winding_number

from part_builders import extrusion, mesh_part


def test_box_volume_centroid_and_faces():
    box = trimesh.creation.box([4.0, 2.0, 1.0])
    box.apply_translation([1.0, 2.0, 3.0])
    part = mesh_part(box)
    assert part.n_faces == 6 and part.n_triangles == 12
    np.testing.assert_allclose(part.volume, 8.0)
    np.testing.assert_allclose(part.com, [1.0, 2.0, 3.0], atol=1e-12)
    assert part.star_shaped and part.com_inside_part and part.warnings == ()


def test_units_scale_coordinates(tmp_path):
    path = tmp_path / 'box.stl'
    trimesh.creation.box([40.0, 20.0, 10.0]).export(path)
    part = load_part(str(path), scale=0.001)
    np.testing.assert_allclose(part.volume, 8e-6)


@pytest.mark.parametrize('content, message', [
    (None, 'not found'),
    (b'', 'empty'),
    (b'solid x\nfacet normal garbage\n', 'cannot read|no triangles'),
])
def test_bad_files(tmp_path, content, message):
    path = tmp_path / 'part.stl'
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(PartFileError, match=message):
        load_part(str(path))


def test_unsupported_format(tmp_path):
    path = tmp_path / 'part.step'
    path.write_text('ISO-10303-21;')
    with pytest.raises(PartFileError, match='unsupported mesh format'):
        load_part(str(path))


def test_nan_coordinates():
    box = trimesh.creation.box()
    vertices = box.vertices.copy()
    vertices[3, 1] = np.nan
    with pytest.raises(InvalidMeshError, match='NaN or infinite.*vertex 3'):
        part_from_arrays(vertices, box.faces)


def test_open_mesh():
    box = trimesh.creation.box()
    with pytest.raises(InvalidMeshError, match='not watertight: 4 boundary edges'):
        part_from_arrays(box.vertices, box.faces[2:])


def test_non_manifold_edge():
    box = trimesh.creation.box()
    vertices = np.vstack([box.vertices, [[2.0, 2.0, 2.0]]])
    edge = box.faces[0][:2]
    fin = [[edge[0], edge[1], len(vertices) - 1], [edge[1], edge[0], len(vertices) - 1]]
    with pytest.raises(InvalidMeshError, match='non-manifold'):
        part_from_arrays(vertices, np.vstack([box.faces, fin]))


def test_two_bodies():
    first = trimesh.creation.box()
    second = trimesh.creation.box()
    second.apply_translation([3.0, 0.0, 0.0])
    both = trimesh.util.concatenate([first, second])
    with pytest.raises(InvalidMeshError, match='2 disconnected bodies'):
        mesh_part(both)


def test_inverted_winding_is_repaired_with_a_warning():
    box = trimesh.creation.box([2.0, 2.0, 2.0])
    part = part_from_arrays(box.vertices, box.faces[:, ::-1])
    assert part.volume == pytest.approx(8.0)
    assert any('inverted' in w for w in part.warnings)


def test_inconsistent_winding():
    box = trimesh.creation.box()
    faces = box.faces.copy()
    faces[0] = faces[0][::-1]
    with pytest.raises(InvalidMeshError, match='inconsistent triangle winding'):
        part_from_arrays(box.vertices, faces)


def test_degenerate_triangles_are_removed_with_a_warning():
    box = trimesh.creation.box()
    faces = np.vstack([box.faces, [[0, 0, 1]]])
    part = part_from_arrays(box.vertices, faces)
    assert part.n_triangles == 12
    assert any('degenerate' in w for w in part.warnings)


def test_zero_volume():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    faces = np.array([[0, 1, 2], [2, 1, 0], [1, 3, 2], [2, 3, 1]])
    with pytest.raises(InvalidMeshError):
        part_from_arrays(vertices, faces)


def test_com_outside_the_hull_has_no_stable_pose():
    part = mesh_part(trimesh.creation.box(), com=[5.0, 0.0, 0.0])
    with pytest.raises(NoStablePoseError, match='outside the convex hull'):
        stable_poses(part)


def test_com_outside_the_part_is_warned():
    # U shape: a COG given in the gap lies inside the hull but outside the part.
    part = mesh_part(extrusion([(0, 0), (30, 0), (30, 30), (20, 30), (20, 10), (10, 10),
                                (10, 30), (0, 30)], 10.0), com=[15.0, 20.0, 5.0])
    assert not part.com_inside_part
    assert any('outside the part itself' in w for w in part.warnings)
    assert len(stable_poses(part)) > 0


@pytest.mark.parametrize('com', [[1.0, 2.0], [np.nan, 0, 0], 'abc'])
def test_bad_com(com):
    with pytest.raises((InvalidArgumentError, ValueError)):
        mesh_part(trimesh.creation.box(), com=com)


def test_winding_number_inside_and_outside():
    box = trimesh.creation.box([2.0, 2.0, 2.0])
    assert winding_number(box.vertices, box.faces, [0.2, 0.1, -0.3]) == pytest.approx(1.0)
    assert winding_number(box.vertices, box.faces, [3.0, 0.0, 0.0]) == pytest.approx(
        0.0, abs=1e-12)
