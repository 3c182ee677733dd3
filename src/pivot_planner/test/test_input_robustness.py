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
Test hostile and mistaken input to the planner core, its parts library and the CLI.

Issue 19 items 5 and 11, issue 16 item 4: each gets one clear error naming the problem,
never a wrong answer or a traceback, and one bad part never stops the rest of the library.
ROS-free.
"""

import os
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
import trimesh

from pivot_planner import cli
from pivot_planner.core import (InvalidArgumentError, PartFileError, PartScaleError,
                                PartTooLargeError, check_library_dir, load_library_part,
                                load_part, part_from_arrays, read_definition, stable_poses)
from pivot_planner.core.orientation import (MAX_YAW, check_yaw, classify_orientation,
                                            quaternion_to_matrix)
from pivot_planner.core.part_library import METRE_SIZE_RANGE
from pivot_planner.core.part_model import SIZE_RANGE, SUPPORTED_FORMATS
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

from part_builders import NOTCHED_OUTLINE, PARTS_DIR, extrusion


def _sample_library(root, names=('notched_block', 'chamfered_block')):
    library = os.path.join(str(root), 'parts')
    os.makedirs(library)
    for name in names:
        for extension in ('yaml', 'stl'):
            shutil.copy(os.path.join(PARTS_DIR, f'{name}.{extension}'), library)
    return library


def _write(path, text):
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
    return path


# -- item 5: quaternions and yaw ------------------------------------------------------------

@pytest.mark.parametrize('scale', [1e300, 1e150, 1.0, 1e-8])
def test_a_quaternion_of_any_length_gives_its_rotation(scale):
    """
    Check that a quaternion of any length gives its rotation.

    (1e300, 1e300, 0, 0) is a half-right turn about x, as (1, 1, 0, 0) is: its norm overflowed
    to inf and the rotation read as the identity.
    """
    quaternion = np.array([1.0, 1.0, 0.0, 0.0]) * scale
    expected = Rotation.from_quat([1.0, 1.0, 0.0, 0.0]).as_matrix()
    np.testing.assert_allclose(quaternion_to_matrix(quaternion), expected, atol=1e-12)


@pytest.mark.parametrize('quaternion', [
    (0.0, 0.0, 0.0, 0.0), (1e-300, 0.0, 0.0, 0.0), (np.nan, 0.0, 0.0, 1.0),
    (np.inf, 0.0, 0.0, 1.0), (1.0, 2.0, 3.0)])
def test_zero_or_non_finite_quaternions_are_refused(quaternion):
    with pytest.raises(InvalidArgumentError, match='finite non-zero quaternion'):
        quaternion_to_matrix(quaternion)


@pytest.mark.parametrize('yaw', [1e300, -1e300, MAX_YAW * 1.01, np.inf, np.nan, 'x'])
def test_an_absurd_yaw_is_refused(yaw):
    with pytest.raises(InvalidArgumentError, match='yaw'):
        check_yaw(yaw)


def test_plan_classifies_a_huge_quaternion_and_refuses_a_huge_yaw(tmp_path):
    library = PartsLibrary(PlannerSettings(_sample_library(tmp_path, ('notched_block',))))
    part = library.part('notched_block')
    turned = Rotation.from_quat([1.0, 1.0, 0.0, 0.0]).as_matrix()
    expected, _ = classify_orientation(turned, part.poses)
    identity_pose, _ = classify_orientation(np.eye(3), part.poses)
    assert expected != identity_pose   # the overflow bug would be visible
    result = library.plan('notched_block', goal_pose=0,
                          start_orientation=(1e300, 1e300, 0.0, 0.0))
    assert result.plan.start == expected
    with pytest.raises(InvalidArgumentError, match='goal yaw'):
        library.plan('notched_block', goal_pose=0, goal_yaw=1e300, start_pose=1)
    assert library.plan('notched_block', goal_pose=0, goal_yaw=-MAX_YAW,
                        start_pose=1).goal_yaw == -MAX_YAW


# -- item 11: scales and coordinates ----------------------------------------------------------

@pytest.mark.parametrize('scale', [1e11, 1e200, 1e-9, 1e-300])
def test_out_of_range_scales_are_refused_naming_the_size(scale):
    """
    Refuse out-of-range scales, naming the size.

    --units 1e11 gave 8 vertices and 7 faces instead of 18 and 11 (exit 0), 1e200 a Qhull
    traceback.
    """
    mesh = extrusion(NOTCHED_OUTLINE, 30.0)
    with pytest.raises(PartScaleError, match='units across') as error:
        part_from_arrays(mesh.vertices, mesh.faces, scale=scale)
    size = np.linalg.norm(np.ptp(mesh.vertices, axis=0)) * scale
    assert error.value.size == pytest.approx(size)
    assert not SIZE_RANGE[0] <= error.value.size <= SIZE_RANGE[1]


@pytest.mark.parametrize('size', [2e-6, 1.0, 9e5])
def test_a_thin_plate_is_the_same_part_at_every_supported_scale(size):
    """
    Check that a thin plate is the same part at every supported scale.

    A 10 x 10 x 0.01 plate: at 2e-6 units across its faces are 1.4e-9 apart, which the absolute
    vertex merging collapsed; coordinates are now normalised first.
    """
    plate = trimesh.creation.box([10.0, 10.0, 0.01])
    reference = part_from_arrays(plate.vertices, plate.faces)
    scale = size / reference.size
    part = part_from_arrays(plate.vertices, plate.faces, scale=scale)
    assert (part.n_vertices, part.n_faces) == (8, 6)
    np.testing.assert_allclose(part.vertices, reference.vertices * scale, rtol=1e-12)
    assert part.volume == pytest.approx(reference.volume * scale ** 3, rel=1e-9)
    normals = [pose.normal for pose in stable_poses(part)]
    expected = [pose.normal for pose in stable_poses(reference)]
    np.testing.assert_allclose(normals, expected, atol=1e-9)


def test_a_huge_units_part_fails_alone_and_the_library_serves_the_rest(tmp_path):
    """units: 1e300 made list_parts fail for the whole library (a Qhull error escaped)."""
    library_dir = _sample_library(tmp_path)
    _write(os.path.join(library_dir, 'huge.yaml'), 'mesh: notched_block.stl\nunits: 1e300\n')
    _write(os.path.join(library_dir, 'giant.yaml'), 'mesh: notched_block.stl\nunits: 1.0\n')
    library = PartsLibrary(PlannerSettings(library_dir))
    statuses = {part_id: library.status(part_id) for part_id in library.part_ids()}
    assert statuses['notched_block'].loaded is not None
    assert statuses['chamfered_block'].loaded is not None
    for part_id in ('huge', 'giant'):
        assert isinstance(statuses[part_id].error, PartScaleError)
        assert '"units: ' in str(statuses[part_id].error)
        assert f'{METRE_SIZE_RANGE[1]:g} m' in str(statuses[part_id].error)


# -- issue 16 item 4: part definition keys and target poses ----------------------------------

@pytest.mark.parametrize('key, suggestion', [('unit', "'units'"), ('densty', "'density'"),
                                             ('colour', None)])
def test_an_unknown_definition_key_is_refused_naming_it(tmp_path, key, suggestion):
    """``unit: 0.001`` (for units) silently made a 60 m part."""
    library_dir = _sample_library(tmp_path, ('notched_block',))
    path = _write(os.path.join(library_dir, 'typo.yaml'),
                  f'mesh: notched_block.stl\n{key}: 0.001\n')
    with pytest.raises(PartFileError, match=f"unknown key '{key}'") as error:
        read_definition(path, library_dir)
    if suggestion:
        assert f'did you mean {suggestion}' in str(error.value)
    else:
        assert 'did you mean' not in str(error.value)


def test_a_default_target_pose_that_does_not_exist_is_refused(tmp_path):
    library_dir = _sample_library(tmp_path, ('notched_block',))
    path = _write(os.path.join(library_dir, 'far.yaml'),
                  'mesh: notched_block.stl\nunits: 0.001\ndefault_target_pose: 6\n')
    with pytest.raises(PartFileError, match=r'"default_target_pose: 6" does not exist: '
                                            r'the part has 6 stable poses \(ids 0..5\)'):
        load_library_part(read_definition(path, library_dir))
    path = _write(os.path.join(library_dir, 'spin.yaml'),
                  'mesh: notched_block.stl\nunits: 0.001\ndefault_target_yaw: 1e300\n')
    with pytest.raises(PartFileError, match='default_target_yaw'):
        read_definition(path, library_dir)


@pytest.mark.parametrize('line, message', [
    ('com: [.nan, 0, 0]', '"com" must be finite'), ('units: -1', "'units' out of range"),
    ('mu: .inf', "'mu' out of range"), ('default_target_pose: -2', 'a pose id >= 0'),
    ('mesh: part.xyz', 'is not one of stl, obj, ply, off')])
def test_bad_definition_values_are_refused_naming_the_key(tmp_path, line, message):
    library_dir = _sample_library(tmp_path, ('notched_block',))
    text = f'mesh: notched_block.stl\n{line}\n' if not line.startswith('mesh') else line
    path = _write(os.path.join(library_dir, 'bad.yaml'), text)
    with pytest.raises(PartFileError, match=message):
        read_definition(path, library_dir)


def test_a_missing_or_empty_library_is_refused(tmp_path):
    with pytest.raises(PartFileError, match='is not a directory'):
        check_library_dir(str(tmp_path / 'nowhere'))
    os.makedirs(tmp_path / 'empty')
    _write(str(tmp_path / 'empty' / 'notes.txt'), 'no parts here\n')
    with pytest.raises(PartFileError, match='holds no part definitions'):
        check_library_dir(str(tmp_path / 'empty'))
    assert check_library_dir(_sample_library(tmp_path)) == ('chamfered_block', 'notched_block')


# -- mesh files: garbage, unknown formats, too large ------------------------------------------

@pytest.mark.parametrize('extension', SUPPORTED_FORMATS)
def test_a_garbage_mesh_file_gets_a_clear_error(tmp_path, extension):
    """Random bytes named .stl reported "No module named 'charset_normalizer'"."""
    path = tmp_path / f'garbage.{extension}'
    path.write_bytes(np.random.default_rng(7).bytes(5000))
    with pytest.raises(PartFileError, match=f'cannot read mesh file .*{extension.upper()}') \
            as error:
        load_part(str(path))
    assert 'module' not in str(error.value)


def test_a_mesh_over_the_triangle_limit_is_refused_before_it_is_read(tmp_path):
    """
    Refuse a mesh over the triangle limit before it is read.

    A 2.1M-triangle mesh took 250 s and 7.6 GB; the binary STL header's count is checked first.
    """
    import time
    sphere = trimesh.creation.icosphere(subdivisions=7, radius=20.0)   # 327,680 triangles
    path = str(tmp_path / 'sphere.stl')
    sphere.export(path)
    begin = time.perf_counter()
    with pytest.raises(PartTooLargeError, match='327680 triangles, more than the 200000'):
        load_part(path)
    assert time.perf_counter() - begin < 0.5
    small = trimesh.creation.icosphere(subdivisions=2, radius=20.0)    # 320 triangles
    small.export(str(tmp_path / 'small.obj'))
    with pytest.raises(PartTooLargeError, match='320 triangles, more than the 100'):
        load_part(str(tmp_path / 'small.obj'), max_triangles=100)
    assert load_part(str(tmp_path / 'small.obj')).n_triangles == 320


def test_every_supported_format_loads_the_same_part(tmp_path):
    mesh = extrusion(NOTCHED_OUTLINE, 30.0)
    for extension in SUPPORTED_FORMATS:
        path = str(tmp_path / f'notched.{extension}')
        mesh.export(path)
        part = load_part(path)
        assert (part.n_vertices, part.n_faces) == (18, 11), extension
        assert part.volume == pytest.approx(60000.0, rel=1e-6), extension   # 2000 mm^2 x 30


# -- the CLI: one line, exit code 2 --------------------------------------------------------------

def _main(capsys, *argv):
    code = cli.main(list(argv))
    captured = capsys.readouterr()
    return code, [line for line in captured.err.splitlines() if 'error' in line], captured


@pytest.mark.parametrize('argv, message', [
    (['poses', 'NOTCHED', '--figure', 'x.xyz'], "unsupported image format 'xyz'"),
    (['matrix', 'NOTCHED', '--mu', '0.5', '--figure', 'm.xyz'], "unsupported image format"),
    (['poses', 'NOTCHED', '--units', '1e200'], 'units across'),
    (['poses', 'NOTCHED', '--units', '1e11'], 'units across'),
    (['poses', 'GARBAGE'], 'cannot read mesh file'),
    (['poses', 'TYPO'], "unknown key 'unit'; did you mean 'units'?"),
    (['poses', 'x.xyz'], "unsupported mesh format 'xyz'"),
])
def test_cli_bad_input_is_one_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'garbage.stl').write_bytes(np.random.default_rng(3).bytes(4000))
    (tmp_path / 'x.xyz').write_text('0 0 0\n')
    shutil.copy(os.path.join(PARTS_DIR, 'notched_block.stl'), tmp_path)
    _write(str(tmp_path / 'typo.yaml'), 'mesh: notched_block.stl\nunit: 0.001\n')
    names = {'NOTCHED': os.path.join(PARTS_DIR, 'notched_block.stl'),
             'GARBAGE': 'garbage.stl', 'TYPO': 'typo.yaml'}
    code, errors, captured = _main(capsys, *[names.get(a, a) for a in argv])
    assert code == 2
    assert len(errors) == 1 and message in errors[0], captured.err
    assert 'Traceback' not in captured.err
    assert not (tmp_path / 'm.xyz').exists()
