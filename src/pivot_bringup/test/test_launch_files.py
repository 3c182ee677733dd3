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
Run every launch file of pivot_bringup against launch's and launch_ros' Jazzy interfaces.

There is no launch wheel here, so the launch modules are stand-ins with the signatures of the
Jazzy releases (ros2/launch and ros2/launch_ros, branch jazzy: LaunchDescription,
DeclareLaunchArgument, OpaqueFunction, IncludeLaunchDescription,
PythonLaunchDescriptionSource, LaunchConfiguration, launch_ros.actions.Node and the
ExecuteProcess keywords it passes on): a keyword they do not take fails here as it would in
`ros2 launch`. Each file's description is then resolved as launch would resolve it, with
namespace:=cell1 part_type:=notched_block: included files exist in the installed share and
declare the arguments passed to them, and every Node names an executable that `ros2 run`
finds (lib/<package>/<executable> of the installed package), the installed parameter file
with a section for the node, and the cell's /clock remapping.
"""

import glob
import os
import runpy
import sys
import types

from ament_index_python.packages import get_package_prefix, get_package_share_directory
import pytest
import yaml

LAUNCH_DIR = os.path.join(get_package_share_directory('pivot_bringup'), 'launch')
ARGUMENTS = {'namespace': 'cell1', 'part_type': 'notched_block'}
# launch.actions.ExecuteProcess / ExecuteLocal (jazzy) and launch.Action: what Node passes on.
EXECUTE_PROCESS_KEYWORDS = {
    'prefix', 'cwd', 'env', 'additional_env', 'shell', 'sigterm_timeout', 'sigkill_timeout',
    'emulate_tty', 'output', 'output_format', 'cached_output', 'log_cmd', 'on_exit',
    'respawn', 'respawn_delay', 'respawn_max_retries', 'condition'}


class LaunchDescription:
    def __init__(self, initial_entities=None, *, deprecated_reason=None):
        self.entities = list(initial_entities or [])


class DeclareLaunchArgument:
    def __init__(self, name, *, default_value=None, description=None, choices=None,
                 condition=None):
        self.name, self.default_value = name, default_value


class OpaqueFunction:
    def __init__(self, *, function, args=None, kwargs=None, condition=None):
        self.function, self.args, self.kwargs = function, args or [], kwargs or {}


class IncludeLaunchDescription:
    def __init__(self, launch_description_source, *, launch_arguments=None, condition=None):
        self.source, self.launch_arguments = launch_description_source, launch_arguments


class PythonLaunchDescriptionSource:
    def __init__(self, launch_file_path):
        self.path = launch_file_path


class LaunchConfiguration:
    def __init__(self, variable_name, *, default=None):
        self.variable_name, self.default = variable_name, default

    def perform(self, context):
        if self.variable_name in context.launch_configurations:
            return context.launch_configurations[self.variable_name]
        if self.default is None:
            raise KeyError(f'launch configuration {self.variable_name!r} is not set')
        return self.default


class Node:
    def __init__(self, *, executable, package=None, name=None, namespace=None,
                 exec_name=None, parameters=None, remappings=None, ros_arguments=None,
                 arguments=None, **kwargs):
        unknown = set(kwargs) - EXECUTE_PROCESS_KEYWORDS
        if unknown:
            raise TypeError(f'Node() got unexpected keyword arguments {sorted(unknown)}')
        self.executable, self.package, self.name = executable, package, name
        self.namespace, self.parameters = namespace, parameters or []
        self.remappings = list(remappings or [])


class Context:
    def __init__(self, configurations):
        self.launch_configurations = dict(configurations)


@pytest.fixture
def launch_modules(monkeypatch):
    """Install the stand-in launch and launch_ros modules for the test."""
    modules = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.substitutions', 'launch.launch_description_sources',
        'launch_ros', 'launch_ros.actions')}
    modules['launch'].LaunchDescription = LaunchDescription
    for name, value in (('DeclareLaunchArgument', DeclareLaunchArgument),
                        ('OpaqueFunction', OpaqueFunction),
                        ('IncludeLaunchDescription', IncludeLaunchDescription)):
        setattr(modules['launch.actions'], name, value)
    modules['launch.substitutions'].LaunchConfiguration = LaunchConfiguration
    modules['launch.launch_description_sources'].PythonLaunchDescriptionSource = \
        PythonLaunchDescriptionSource
    modules['launch_ros.actions'].Node = Node
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)


def resolve(path, given):
    """Return the Nodes ``path`` starts with the launch arguments ``given`` (name -> value)."""
    description = runpy.run_path(path)['generate_launch_description']()
    declared = {e.name: e.default_value for e in description.entities
                if isinstance(e, DeclareLaunchArgument)}
    assert set(given) <= set(declared), \
        f'{os.path.basename(path)} does not declare {sorted(set(given) - set(declared))}'
    context = Context({**declared, **given})
    nodes = []
    for entity in description.entities:
        if isinstance(entity, OpaqueFunction):
            nodes += entity.function(context, *entity.args, **entity.kwargs)
        elif isinstance(entity, IncludeLaunchDescription):
            assert os.path.isfile(entity.source.path), entity.source.path
            passed = {name: value.perform(context) if isinstance(value, LaunchConfiguration)
                      else value for name, value in entity.launch_arguments}
            nodes += resolve(entity.source.path, passed)
        else:
            assert isinstance(entity, DeclareLaunchArgument), entity
    return nodes


def check_node(node):
    executable = os.path.join(get_package_prefix(node.package), 'lib', node.package,
                              node.executable)
    assert os.access(executable, os.X_OK), f'ros2 run {node.package} {node.executable}'
    params_file, overrides = node.parameters
    with open(params_file, encoding='utf-8') as stream:
        sections = yaml.safe_load(stream)
    assert f'/**/{node.name}' in sections, (params_file, node.name)
    assert node.namespace == '/cell1'
    assert ('/clock', '/cell1/clock') in node.remappings
    return overrides


def test_the_cell_launch_file_starts_the_four_nodes(launch_modules):
    nodes = resolve(os.path.join(LAUNCH_DIR, 'cell.launch.py'), ARGUMENTS)
    assert sorted(n.name for n in nodes) == ['executor', 'pivot_planner', 'pose_sensor',
                                             'workcell_sim']
    for node in nodes:
        overrides = check_node(node)
        # The run's pads, for the nodes that mount them (picked for the part type).
        assert ('pads' in overrides) == (node.name != 'pose_sensor'), (node.name, overrides)


@pytest.mark.parametrize('launch_file', sorted(
    os.path.basename(p) for p in glob.glob(os.path.join(LAUNCH_DIR, '*.launch.py'))
    if os.path.basename(p) != 'cell.launch.py'))
def test_each_node_launch_file_starts_its_node(launch_modules, launch_file):
    nodes = resolve(os.path.join(LAUNCH_DIR, launch_file), ARGUMENTS)
    assert len(nodes) == 1
    check_node(nodes[0])
    assert launch_file.startswith({'executor': 'executor', 'pivot_planner': 'pivot_planner',
                                   'pose_sensor': 'pose_sensor',
                                   'workcell_sim': 'workcell_sim'}[nodes[0].name])


def test_an_unknown_keyword_fails_as_in_ros2_launch(launch_modules):
    with pytest.raises(TypeError, match='unexpected keyword'):
        Node(executable='executor', package='pivot_executor', output_screen=True)
