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
Test the cell description, the cell's parameter file and the launch files.

The cell description both launchers build from, the cell's parameter file and the launch
files (ROS-free: launch is not installed here, so the launch files are read as Python source
with ast, and their description-building helper is called from cell_description).
"""

import ast
import glob
import os

import pytest
import yaml

from pivot_bringup import cell_description, cell_launcher
from pivot_bringup.cell_description import (CELL_OVERRIDES, LAUNCH_ARGUMENTS, NODES, ROLES,
                                            cell_launch, file_key, read_parameter_file)

PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCE_FILE = os.path.join(PACKAGE_DIR, 'config', 'cell.yaml')
LAUNCH_DIR = os.path.join(PACKAGE_DIR, 'launch')
SRC_DIR = os.path.dirname(PACKAGE_DIR)


def test_the_file_has_one_namespace_free_section_per_node():
    with open(SOURCE_FILE, encoding='utf-8') as stream:
        keys = list(yaml.safe_load(stream))
    assert keys == [file_key(node.name) for node in NODES]
    assert keys == ['/**/pivot_planner', '/**/workcell_sim', '/**/pose_sensor', '/**/executor']


def test_the_installed_file_is_the_source_file():
    with open(cell_description.parameter_file(), encoding='utf-8') as installed, \
            open(SOURCE_FILE, encoding='utf-8') as source:
        assert installed.read() == source.read()


def test_the_overrides_are_in_the_file():
    sections = read_parameter_file(SOURCE_FILE)
    for node_name, overrides in CELL_OVERRIDES.items():
        for name, value in overrides.items():
            assert sections[node_name][name] == value, (node_name, name)
    # The camera covers the output place and the regrasp spot: the executor verifies there.
    sensor, executor = sections['pose_sensor'], sections['executor']
    for x, y in ((executor['place_x'], executor['place_y']),
                 (executor['regrasp_x'], executor['regrasp_y'])):
        assert sensor['fov_x_min'] <= x <= sensor['fov_x_max']
        assert sensor['fov_y_min'] <= y <= sensor['fov_y_max']


@pytest.mark.parametrize('text, message', [
    ('executor:\n  ros__parameters: {feeding: true}\n', "key 'executor' is not /**/<node>"),
    ('/**/no_node:\n  ros__parameters: {a: 1}\n', "key '/**/no_node' is not /**/<node>"),
    ('/**/executor:\n  feeding: true\n', '/**/executor has no ros__parameters mapping'),
    ('- a\n', 'not a mapping'),
])
def test_a_bad_parameter_file_is_refused_naming_the_problem(tmp_path, text, message):
    path = tmp_path / 'cell.yaml'
    path.write_text(text)
    with pytest.raises(ValueError) as error:
        read_parameter_file(str(path))
    assert message in str(error.value) and str(path) in str(error.value)


def test_package_configs_are_gone_or_exactly_the_cell_section():
    """Check that no per-package node parameter file drifts from cell.yaml."""
    sections = read_parameter_file(SOURCE_FILE)
    names = {node.name for node in NODES}
    for path in glob.glob(os.path.join(SRC_DIR, '*', 'config', '*.yaml')):
        if os.path.samefile(path, SOURCE_FILE):
            continue
        with open(path, encoding='utf-8') as stream:
            content = yaml.safe_load(stream)
        for key, section in content.items():
            if isinstance(section, dict) and 'ros__parameters' in section:
                name = str(key).replace('/**/', '')
                assert name in names, (path, key)
                assert section['ros__parameters'] == sections[name], path


def test_wheel_launcher_passes_the_file_then_the_overrides(tmp_path, monkeypatch):
    monkeypatch.setattr(cell_launcher, 'get_package_prefix', lambda package: f'/p/{package}')
    params = tmp_path / 'mine.yaml'
    params.write_text(open(SOURCE_FILE, encoding='utf-8').read())
    cell = cell_launcher.Cell.__new__(cell_launcher.Cell)
    journal = str(tmp_path / 'world_journal.sqlite')
    cell.__dict__.update(namespace='/c1', pads='9mm', remap={'a': '/b'},
                         parts_dir=str(tmp_path), params_file=str(params),
                         world_journal=journal, lockstep=True)
    for node in NODES:
        command = cell.command(node.role, ['seed:=3'])
        assert command[0] == f'/p/{node.package}/lib/{node.package}/{node.executable}'
        assert command[1:5] == ['--ros-args', '-r', '__ns:=/c1', '-r']
        assert '/clock:=/c1/clock' in command and 'a:=/b' in command
        file_at = command.index('--params-file')
        assert command[file_at + 1] == str(params)
        flags = [i for i, a in enumerate(command) if a == '-p']
        assert flags and min(flags) > file_at    # -p after the file: they win
        overrides = [command[i + 1] for i in flags]
        expected = [f'parts_dir:={tmp_path}'] + (['pads:=9mm'] if node.gets_pads else []) + \
            ([f'world_journal:={journal}'] if node.role == 'sim' else []) + \
            (['lockstep:=true'] if node.role != 'planner' else [])
        assert overrides == expected + ['seed:=3'], node.role


def test_a_root_cell_has_no_clock_remap():
    launch = cell_description.node_launch('sim', '')
    assert launch.namespace == '/' and launch.remappings == ()
    assert cell_description.node_launch('sim', 'a/').remappings == (('/clock', '/a/clock'),)


def test_an_unknown_role_is_named():
    with pytest.raises(ValueError, match="unknown cell role 'camera'; the cell has planner"):
        cell_launch(roles='planner,camera')


def _launch_tree(name):
    path = os.path.join(LAUNCH_DIR, name)
    with open(path, encoding='utf-8') as stream:
        return ast.parse(stream.read(), filename=path)


def _imports(tree):
    found = {}
    for statement in ast.walk(tree):
        if isinstance(statement, ast.ImportFrom):
            for alias in statement.names:
                found[alias.name] = statement.module
    return found


def test_cell_launch_file_builds_from_the_description():
    tree = _launch_tree('cell.launch.py')
    imports = _imports(tree)
    assert imports['Node'] == 'launch_ros.actions'
    assert imports['LaunchDescription'] == 'launch'
    assert imports['cell_launch'] == imports['LAUNCH_ARGUMENTS'] == \
        'pivot_bringup.cell_description'
    functions = {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    # Node(**launch.launch_node_arguments()) for each launch of cell_launch(**arguments).
    calls = [c for c in ast.walk(functions['cell_nodes']) if isinstance(c, ast.Call)]
    node_calls = [c for c in calls if getattr(c.func, 'id', None) == 'Node']
    assert len(node_calls) == 1 and node_calls[0].keywords[0].arg is None
    assert node_calls[0].keywords[0].value.func.attr == 'launch_node_arguments'
    assert any(getattr(c.func, 'id', None) == 'cell_launch' for c in calls)


def test_one_launch_file_per_node_includes_the_cell_with_its_role():
    names = sorted(os.path.basename(p) for p in glob.glob(os.path.join(LAUNCH_DIR, '*.py')))
    assert names == sorted(['cell.launch.py'] + [f'{n.name}.launch.py' for n in NODES])
    for node in NODES:
        tree = _launch_tree(f'{node.name}.launch.py')
        roles = [s.value.value for s in tree.body if isinstance(s, ast.Assign)
                 and s.targets[0].id == 'ROLE']
        assert roles == [node.role]
        assert _imports(tree)['IncludeLaunchDescription'] == 'launch.actions'
        assert "'cell.launch.py'" in ast.unparse(tree)


def test_the_launch_files_are_installed():
    share = os.path.dirname(os.path.dirname(cell_description.parameter_file()))
    for name in ['cell.launch.py'] + [f'{n.name}.launch.py' for n in NODES]:
        assert os.path.isfile(os.path.join(share, 'launch', name)), name


def test_the_launch_description_of_a_namespaced_cell():
    """Check what cell.launch.py namespace:=cell1 part_type:=notched_block hands launch_ros."""
    assert set(LAUNCH_ARGUMENTS) == {'namespace', 'part_type', 'parts_dir', 'params_file',
                                     'roles'}
    defaults = {name: default for name, (default, _) in LAUNCH_ARGUMENTS.items()}
    launches = cell_launch(**{**defaults, 'namespace': 'cell1', 'part_type': 'notched_block'})
    pads = cell_description.run_pads('notched_block').pad
    assert [launch.description.role for launch in launches] == list(ROLES)
    for launch, node in zip(launches, NODES):
        kwargs = launch.launch_node_arguments()
        assert (kwargs['package'], kwargs['executable'], kwargs['name']) == \
            (node.package, node.executable, node.name)
        assert kwargs['namespace'] == '/cell1'
        assert kwargs['parameters'][0] == cell_description.parameter_file()
        assert kwargs['parameters'][1] == ({'pads': pads} if node.gets_pads else {})
        assert kwargs['remappings'] == [('/clock', '/cell1/clock')]
    # Only the planner, with the library and parameter file of one's own:
    [planner] = cell_launch(namespace='/x', parts_dir='/lib', params_file='/f.yaml',
                            roles='planner')
    assert planner.launch_node_arguments()['parameters'] == ['/f.yaml', {'parts_dir': '/lib'}]


def _planner_marker_topics():
    """Return the topics planner_node publishes MarkerArray on, read from its source."""
    path = os.path.join(SRC_DIR, 'pivot_planner', 'pivot_planner', 'planner_node.py')
    with open(path, encoding='utf-8') as stream:
        tree = ast.parse(stream.read())
    return {call.args[1].value for call in ast.walk(tree) if isinstance(call, ast.Call)
            and getattr(call.func, 'attr', None) == 'create_publisher'
            and getattr(call.args[0], 'id', None) == 'MarkerArray'}


def test_the_rviz_config_shows_the_planner_markers():
    with open(os.path.join(PACKAGE_DIR, 'rviz', 'cell.rviz'), encoding='utf-8') as stream:
        config = yaml.safe_load(stream)['Visualization Manager']
    planner = read_parameter_file(SOURCE_FILE)['pivot_planner']
    assert config['Global Options']['Fixed Frame'] == planner['marker_frame']
    markers = [d for d in config['Displays'] if d['Class'] == 'rviz_default_plugins/MarkerArray']
    topics = {d['Topic']['Value'] for d in markers}
    assert topics == {f'/cell1/{topic}' for topic in _planner_marker_topics()}
    assert len(topics) == 2
    # The planner latches them: a late RViz must ask for transient-local to get them.
    assert all(d['Topic']['Durability Policy'] == 'Transient Local' for d in markers)
    share = os.path.dirname(os.path.dirname(cell_description.parameter_file()))
    assert os.path.isfile(os.path.join(share, 'rviz', 'cell.rviz'))


RUN_WITHOUT_ROS = '''
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('rclpy', 'launch', 'launch_ros') or name.endswith('_msgs'):
            raise ImportError('blocked for the test: ' + name)
        return None
sys.meta_path.insert(0, Block())
from pivot_bringup.cell_description import cell_launch
launches = cell_launch(namespace='cell1', part_type='notched_block')
print(' '.join(launch.launch_node_arguments()['name'] for launch in launches))
'''


def test_the_description_builds_without_rclpy_or_launch():
    import subprocess
    import sys
    result = subprocess.run([sys.executable, '-c', RUN_WITHOUT_ROS], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [node.name for node in NODES]


def test_restarting_a_role_checks_its_executable(tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(cell_launcher, 'get_package_prefix', lambda package: f'/p/{package}')
    monkeypatch.setattr(cell_launcher.subprocess, 'Popen',
                        lambda arguments, **kwargs: started.append(arguments))
    cell = cell_launcher.Cell('/r', str(tmp_path), roles=())
    cell.start('sensor', 'pose_sensor_sim', 'pose_sensor', ['seed:=4'])
    assert started[0][0] == '/p/pose_sensor_sim/lib/pose_sensor_sim/pose_sensor'
    assert started[0][-2:] == ['-p', 'seed:=4']
    with pytest.raises(ValueError, match="role 'sensor' is pose_sensor_sim pose_sensor, not "
                                         "pivot_executor executor"):
        cell.start('sensor', 'pivot_executor', 'executor')


def test_the_default_parts_dir_is_the_nodes_default():
    from pivot_planner.ros_support import default_parts_dir
    assert cell_description.planner_parts_dir() == default_parts_dir()
