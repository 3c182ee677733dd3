"""The pivot-plan console script: tables, JSON schema, figures, one-line errors."""

import json
import os
import shutil
import subprocess

import pytest

from part_builders import PARTS_DIR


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
