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
