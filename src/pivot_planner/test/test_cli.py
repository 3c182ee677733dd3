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

"""The pivot-plan console script: tables, JSON schema, figures, one-line errors."""

import json
import os
import shutil
import subprocess

import pytest

from part_builders import PARTS_DIR

# Each test starts the console script as a process (seconds of imports apiece).
pytestmark = pytest.mark.slow


def _pivot_plan():
    path = shutil.which('pivot-plan')
    if path is None:
        from ament_index_python.packages import get_package_prefix
        path = os.path.join(get_package_prefix('pivot_planner'), 'lib', 'pivot_planner',
                            'pivot-plan')
    return path


def run(*args):
    return subprocess.run([_pivot_plan(), *args], capture_output=True, text=True, timeout=300)


def test_matrix_json_and_figure(tmp_path):
    out = tmp_path / 'm.json'
    figure = tmp_path / 'm.png'
    result = run('matrix', os.path.join(PARTS_DIR, 'notched_block.stl'), '--mu', '0.5',
                 '--json', str(out), '--figure', str(figure))
    assert result.returncode == 0, result.stderr
    assert 'required friction coefficient' in result.stdout
    document = json.loads(out.read_text())
    assert document['schema'] == 'pivot_planner/matrix/1'
    assert document['part']['n_vertices'] == 18 and document['part']['n_faces'] == 11
    assert len(document['stable_poses']) == 6
    assert len(document['transitions']) == 30
    for item in document['transitions']:
        if item['required_mu'] is None:
            assert item['grasp'] is None and not item['feasible']
        else:
            assert item['feasible'] == (item['required_mu'] <= 0.5)
            assert set(item['grasp']) >= {'p1', 'p2', 'axis', 'lambda'}
            assert all(set(i) == {'lambda', 'required_mu', 'faces'} for i in item['intervals'])
    assert figure.stat().st_size > 10000
    assert (tmp_path / 'm_poses.png').stat().st_size > 10000


def test_poses_and_path(tmp_path):
    result = run('poses', os.path.join(PARTS_DIR, 'chamfered_block.yaml'), '--json',
                 str(tmp_path / 'p.json'))
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / 'p.json').read_text())['schema'] == 'pivot_planner/poses/1'
    result = run('path', os.path.join(PARTS_DIR, 'notched_block.yaml'), '--from', '4', '--to',
                 '0', '--mu', '0.5', '--json', str(tmp_path / 'path.json'))
    assert result.returncode == 0, result.stderr
    document = json.loads((tmp_path / 'path.json').read_text())
    assert document['poses'][0] == 4 and document['poses'][-1] == 0
    assert len(document['steps']) == 2


def test_poses_report_symmetry_and_pose_classes(tmp_path):
    # The notched block's outline is mirror-symmetric about x = 30 and its extrusion about
    # z = 15: a half turn about y through the COG; its two end faces (poses 0, 1) and its two
    # sides (4, 5) are one physical pose each.
    out = tmp_path / 'p.json'
    result = run('poses', os.path.join(PARTS_DIR, 'notched_block.yaml'), '--json', str(out))
    assert result.returncode == 0, result.stderr
    assert 'symmetry C2 (order 2): 1 x 2-fold [0.0, 1.0, 0.0]' in result.stdout
    assert 'class 1: poses 2; yaw period 180 deg' in result.stdout
    document = json.loads(out.read_text())
    symmetry = document['symmetry']
    assert (symmetry['name'], symmetry['order']) == ('C2', 2)
    assert symmetry['axes'] == [{'axis': [0.0, 1.0, 0.0], 'fold': 2, 'continuous': False}]
    assert len(symmetry['rotations']) == 2
    assert document['pose_classes'] == [[0, 1], [2], [3], [4, 5]]
    assert [p['class'] for p in document['stable_poses']] == [0, 0, 1, 2, 3, 3]
    assert [p['yaw_fold'] for p in document['stable_poses']] == [1, 1, 2, 2, 1, 1]


@pytest.mark.parametrize('args, message', [
    (['poses', '/no/such/part.stl'], 'mesh file not found'),
    (['matrix', os.path.join(PARTS_DIR, 'notched_block.stl'), '--mu', '-1'], 'friction'),
    (['poses', os.path.join(PARTS_DIR, 'notched_block.stl'), '--com', '500,0,0'],
     'outside the convex hull'),
])
def test_bad_input_is_one_line_without_traceback(args, message):
    result = run(*args)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if 'error' in line]
    assert len(errors) == 1 and message in errors[0] and 'Traceback' not in result.stderr


def test_capture_json_figure_and_capturing_path(tmp_path):
    out = tmp_path / 'c.json'
    figure = tmp_path / 'c.png'
    part = os.path.join(PARTS_DIR, 'notched_block.stl')
    result = run('capture', part, '--mu', '0.5', '--json', str(out), '--figure', str(figure))
    assert result.returncode == 0, result.stderr
    assert 'probability' in result.stdout and 'capturing grasp' in result.stdout
    document = json.loads(out.read_text())
    assert document['schema'] == 'pivot_planner/capture/1'
    poses = document['stable_poses']
    assert sum(p['probability'] for p in poses) == pytest.approx(1.0, abs=1e-9)
    assert all(p['barrier'] > p['com_height'] for p in poses)
    for item in document['transitions']:
        assert 'capture_grasp' in item and 'uses_capture' in item
        capture = item['capture_grasp']
        if capture is not None:
            assert set(capture) >= {'p1', 'p2', 'axis', 'lambda', 'q', 'required_mu'}
        if item['uses_capture']:
            assert item['required_mu'] is None or item['required_mu'] > 0.5
    assert figure.stat().st_size > 10000
    # The opposite caps (poses 0 and 1) need two pivot grasps, or one capturing grasp.
    pivots = run('path', part, '--mu', '0.5', '--from', '0', '--to', '1')
    assert '2 grasps (0 capturing)' in pivots.stdout, pivots.stdout
    path_json = tmp_path / 'p.json'
    result = run('path', part, '--mu', '0.5', '--from', '0', '--to', '1', '--capture',
                 '--json', str(path_json))
    assert result.returncode == 0, result.stderr
    assert '1 grasps (1 capturing)' in result.stdout, result.stdout
    plan = json.loads(path_json.read_text())
    assert plan['capturing_steps'] == 1 and plan['steps'][0]['uses_capture']


# -- the gripper ---------------------------------------------------------------------------
def _plate(directory, thickness, target=0):
    """Return a 60 x 40 x ``thickness`` mm plate's part definition (mm), target pose ``target``."""
    import trimesh
    trimesh.creation.box([60.0, 40.0, thickness]).export(str(directory / 'plate.stl'))
    (directory / 'plate.yaml').write_text(f'mesh: plate.stl\nunits: 0.001\nmu: 0.5\n'
                                          f'density: 2700.0\ndefault_target_pose: {target}\n')
    return str(directory / 'plate.yaml')


def _round_pad_gripper(path):
    """
    Return the cell's gripper with round pads and 1 mm of table clearance.

    A round pad reaches no further below the axis when it turns.
    """
    import yaml
    from pivot_planner.core.gripper import default_gripper_file
    with open(default_gripper_file(), encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    document['pads']['table_clearance'] = 0.001
    for pad in document['pads']['set'].values():
        pad['shape'] = 'round'
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return str(path)


def _matrix(tmp_path, *args):
    out = tmp_path / 'm.json'
    result = run('matrix', *args, '--mu', '0.5', '--json', str(out))
    assert result.returncode == 0, result.stderr
    return result.stdout, json.loads(out.read_text())


def _accessible(document):
    return {(t['from'], t['to']) for t in document['transitions']
            if t['required_mu'] is not None}


def test_the_gripper_changes_the_matrix_of_a_thin_plate(tmp_path):
    """
    Check that the gripper changes the transition matrix of a thin plate.

    A 10 mm plate lying flat has its COG 5 mm up; pivoting it onto a side face (square to the
    flat ones) keeps the axis at the COG height. With round pads and 1 mm clearance, 12 mm pads
    need the axis 6 + 1 = 7 mm up: no grasp from the flat poses; 6 mm pads need 3 + 1 = 4 mm: a
    grasp onto each of the four side faces (the opposite flat face has no single pivot axis).
    From a side pose every pose but the opposite side is one grasp.
    """
    plate = _plate(tmp_path, 10.0)
    gripper = _round_pad_gripper(tmp_path / 'round.yaml')
    big_out, big = _matrix(tmp_path, plate, '--gripper', gripper, '--pads', '12mm')
    small_out, small = _matrix(tmp_path, plate, '--gripper', gripper, '--pads', '6mm')
    heights = [p['com_height'] for p in small['stable_poses']]
    flat = [i for i, h in enumerate(heights) if h == pytest.approx(5.0)]
    sides = [i for i in range(6) if i not in flat]
    assert len(flat) == 2 and len(sides) == 4
    opposite = {i: next(j for j in range(6) if j != i and heights[j] == pytest.approx(heights[i])
                        and (i in flat) == (j in flat)) for i in range(6)}
    everything = {(i, j) for i in range(6) for j in range(6) if j not in (i, opposite[i])}
    from_sides = {(i, j) for i, j in everything if i in sides}
    assert _accessible(big) == from_sides
    assert _accessible(small) == everything
    assert 'pads 12mm (named by the command line)' in big_out
    assert 'min_axis_height 7' in big_out and 'min_axis_height 4' in small_out
    assert big['gripper']['pads'] == '12mm' and small['gripper']['pads'] == '6mm'
    assert small['gripper']['limits_part_units']['max_opening'] == pytest.approx(116.0)
    # Without --pads the cell's pick: the plate's half turn makes the flat pose opposite the
    # target the target's class, so every pad set feeds all drops and the larger pads win.
    picked_out, picked = _matrix(tmp_path, plate, '--gripper', gripper)
    assert 'pads 12mm (picked: 100.0 % of drops fed' in picked_out
    assert '6mm 100.0 %' in picked_out and _accessible(picked) == from_sides
    # Ideal point fingers, as asked or for a mesh file without a length unit.
    _, ideal = _matrix(tmp_path, plate, '--gripper', 'none')
    assert _accessible(ideal) == everything
    mesh_out, _ = _matrix(tmp_path, str(tmp_path / 'plate.stl'))
    assert 'gripper: none, ideal point fingers (a mesh file has no length unit' in mesh_out
    _, in_metres = _matrix(tmp_path, str(tmp_path / 'plate.stl'), '--units', '0.001',
                           '--length-unit', '1', '--gripper', gripper, '--pads', '12mm')
    assert _accessible(in_metres) == from_sides


def test_the_cell_gripper_is_the_default_and_flags_override_it(tmp_path):
    """
    Check that the cell's gripper is the default and that flags override it.

    The cell's square pads with 3 mm of clearance: a 14 mm plate (COG 7 mm up lying flat) is
    grasped flat with its 6 mm pads (6 mm axis height) only; its flipped flat pose is its
    target's class (the half turn), so any pads feed it and the cell picks the largest.
    """
    plate = _plate(tmp_path, 14.0)
    out, picked = _matrix(tmp_path, plate)
    assert 'gripper scara_pivot_gripper' in out and 'pads 12mm (picked' in out
    # The cell's planner (in metres) picks the same pads and has the same grasps.
    from pivot_planner.core.gripper import cell_gripper
    from pivot_planner.planning_service import PartsLibrary, PlannerSettings
    library = PartsLibrary(PlannerSettings(parts_dir=str(tmp_path), gripper=cell_gripper()))
    assert library.pad_choice('plate').describe() in out
    planner = library.matrix('plate', 0.5)
    assert _accessible(picked) == {(t.from_id, t.to_id) for row in planner.transitions
                                   for t in row if t is not None and t.accessible}
    _, big = _matrix(tmp_path, plate, '--pads', '12mm')
    flat = [i for i, p in enumerate(big['stable_poses']) if p['com_height'] == pytest.approx(7.0)]
    assert not {i for i, _ in _accessible(big)} & set(flat)
    _, small = _matrix(tmp_path, plate, '--pads', '6mm')
    assert {i for i, _ in _accessible(small)} >= set(flat)
    # The limit flags override the gripper's: at a least axis height of 7.5 mm the flat
    # poses have no grasp again.
    _, overridden = _matrix(tmp_path, plate, '--min-axis-height', '7.5')
    assert not {i for i, _ in _accessible(overridden)} & set(flat)


@pytest.mark.parametrize('extra, message', [
    (['--pads', '7mm'], "no pads '7mm' in the set of gripper"),
    (['--gripper', '/no/such/gripper.yaml'], 'cannot read gripper description'),
    (['--length-unit', '0.001'], '--length-unit is for a mesh file'),
])
def test_bad_gripper_input_is_one_line(tmp_path, extra, message):
    result = run('matrix', _plate(tmp_path, 14.0), '--mu', '0.5', *extra)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if 'error' in line]
    assert len(errors) == 1 and message in errors[0] and 'Traceback' not in result.stderr
