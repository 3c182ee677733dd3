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
The feeding cell, described once.

Its nodes (package, executable, node name), the cell's parameter file, the parameters each
node gets for a run, and the remappings.

Both launchers build from this module: the wheel launcher (cell_launcher.Cell, command lines
for subprocess) and the launch files (launch/cell.launch.py, launch_ros Node actions). It
imports neither rclpy nor launch, so that it is tested where launch is not installed.
"""

import os
from dataclasses import dataclass

import yaml

PACKAGE = 'pivot_bringup'
PARAMETER_FILE = 'cell.yaml'


@dataclass(frozen=True)
class NodeDescription:
    """One node of the cell: ``role`` is the cell's name for it (log file, Cell.start)."""

    role: str
    package: str
    executable: str
    name: str                 # the node's name, as its constructor gives it
    gets_pads: bool           # mounts the run's fingertip pads (one tool change per run)


NODES = (
    NodeDescription('planner', 'pivot_planner', 'planner_node', 'pivot_planner', True),
    NodeDescription('sim', 'pivot_workcell_sim', 'workcell_sim', 'workcell_sim', True),
    NodeDescription('sensor', 'pose_sensor_sim', 'pose_sensor', 'pose_sensor', False),
    NodeDescription('executor', 'pivot_executor', 'executor', 'executor', True),
)
ROLES = tuple(node.role for node in NODES)

# Where the cell's parameter file deliberately differs from a node's code default, and why
# (every other value in it is the code's default; test_cell_parameters checks both).
CELL_OVERRIDES = {
    'pose_sensor': {
        # The camera sees the belt's pick zone and the output table (place_x/y, regrasp_x/y
        # of the executor), not only the belt: the executor verifies each set-down.
        'fov_x_max': 1.0, 'fov_y_min': -0.65, 'fov_y_max': 0.12,
        'use_sim_time': True,
    },
    'executor': {'use_sim_time': True},
    # A cell keeps the planner's results across restarts (a bare node writes no file).
    'pivot_planner': {'result_store': '~/.cache/pivot_feeder/results.sqlite'},
}
# Declared parameters the file leaves out: their defaults are install locations the node
# finds itself (share/pivot_planner/...), or unset (fault injection, the nodes a lockstep
# world waits for: the cell's node names).
NOT_IN_FILE = {
    'pivot_planner': {'parts_dir', 'gripper_file'},
    'workcell_sim': {'parts_dir', 'gripper_file', 'slip_grasps', 'lockstep_wait_for'},
    'pose_sensor': {'parts_dir'},
    'executor': {'parts_dir', 'gripper_file'},
}

# The arguments of launch/cell.launch.py (name: (default, description)).
LAUNCH_ARGUMENTS = {
    'namespace': ('', "the cell's namespace, e.g. cell1 ('' = the root namespace)"),
    'part_type': ('', "the part type fed in this run: the planner, sim and executor mount "
                      "the pads picked for it ('' = the gripper's mounted pads)"),
    'parts_dir': ('', "the parts library of every node ('' = the installed library)"),
    'params_file': ('', "the cell's parameter file ('' = the installed config/cell.yaml)"),
    'roles': (','.join(ROLES), 'the nodes to start, comma-separated: ' + ', '.join(ROLES)),
}


def node(role):
    """Return the NodeDescription of ``role``; a ValueError names the roles there are."""
    for description in NODES:
        if description.role == role:
            return description
    raise ValueError(f'unknown cell role {role!r}; the cell has {", ".join(ROLES)}')


def parameter_file():
    """Return the installed config/cell.yaml (the source tree's if pivot_bringup is not built)."""
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
        try:
            return os.path.join(get_package_share_directory(PACKAGE), 'config', PARAMETER_FILE)
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        'config', PARAMETER_FILE)


def file_key(node_name):
    """Return the parameter file key of a node in any namespace ('executor' -> '/**/executor')."""
    return f'/**/{node_name}'


def read_parameter_file(path=None):
    """
    Read a cell parameter file into {node name: {parameter: value}}.

    A ValueError names the problem (a key that is not /**/<node of the cell>, a section without
    ros__parameters).
    """
    path = path or parameter_file()
    with open(path, encoding='utf-8') as stream:
        content = yaml.safe_load(stream)
    if not isinstance(content, dict):
        raise ValueError(f'{path}: not a mapping of /**/<node name> sections')
    names = {description.name for description in NODES}
    sections = {}
    for key, section in content.items():
        name = str(key)[len('/**/'):] if str(key).startswith('/**/') else None
        if name not in names:
            raise ValueError(f'{path}: key {key!r} is not /**/<node> for a node of the cell '
                             f'({", ".join(sorted(names))}): it would not match the node in '
                             f'a namespace')
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'),
                                                           dict):
            raise ValueError(f'{path}: {key} has no ros__parameters mapping')
        sections[name] = dict(section['ros__parameters'])
    return sections


def node_parameters(node_name, path=None):
    """Return the cell's parameters of one node (its section of the parameter file)."""
    return read_parameter_file(path).get(node_name, {})


def clock_topic(namespace):
    """Return the sim-time topic of the cell in ``namespace`` ('/cell_a' -> '/cell_a/clock')."""
    return '/' + '/'.join(part for part in (namespace.strip('/'), 'clock') if part)


def namespace_of(text):
    """'cell1', '/cell1/' -> '/cell1'; '' -> '/'."""
    return '/' + text.strip('/')


def cell_remappings(namespace, remap=None):
    """
    Return the remappings of every node of the cell: ``remap`` plus '/clock' -> '<ns>/clock'.

    The sim publishes the absolute '/clock' (where every use_sim_time node's time source
    listens); remapping it per cell gives each cell its own sim time, so that two cells on one
    domain do not see each other's clocks.
    """
    remappings = dict(remap or {})
    topic = clock_topic(namespace)
    if topic != '/clock':
        remappings.setdefault('/clock', topic)
    return tuple(remappings.items())


def ros_argument_value(value):
    """Format a parameter value as `-p name:=value` takes it (YAML syntax)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


@dataclass(frozen=True)
class NodeLaunch:
    """
    One node as a launcher starts it.

    The parameter file first, then ``parameters`` (name, value) pairs that override it, and the
    remappings.
    """

    description: NodeDescription
    namespace: str
    params_file: str
    parameters: tuple
    remappings: tuple

    def ros_arguments(self):
        """Return the `--ros-args ...` of the node's command line (as `ros2 run` takes them)."""
        arguments = ['--ros-args', '-r', f'__ns:={self.namespace}']
        for source, target in self.remappings:
            arguments += ['-r', f'{source}:={target}']
        arguments += ['--params-file', self.params_file]
        for name, value in self.parameters:
            arguments += ['-p', f'{name}:={ros_argument_value(value)}']
        return arguments

    def launch_node_arguments(self):
        """Return the keyword arguments of launch_ros.actions.Node for this node."""
        return dict(package=self.description.package,
                    executable=self.description.executable,
                    name=self.description.name,
                    namespace=self.namespace,
                    parameters=[self.params_file, dict(self.parameters)],
                    remappings=list(self.remappings),
                    output='screen')


def node_launch(role, namespace, pads=None, parts_dir=None, params_file=None, remap=None):
    """
    Return the NodeLaunch of ``role`` in ``namespace``.

    ``pads`` (the run's pads, for the nodes that mount them) and ``parts_dir`` override the
    parameter file when given.
    """
    description = node(role)
    namespace = namespace_of(namespace)
    parameters = []
    if parts_dir:
        parameters.append(('parts_dir', os.path.abspath(parts_dir)))
    if pads and description.gets_pads:
        parameters.append(('pads', pads))
    return NodeLaunch(description, namespace, os.path.abspath(params_file or parameter_file()),
                      tuple(parameters), cell_remappings(namespace, remap))


def planner_parts_dir():
    """
    Return the planner's installed parts library, the nodes' default parts_dir.

    As pivot_planner.ros_support.default_parts_dir finds it (that module imports rclpy).
    """
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('pivot_planner'), 'parts')


def cell_result_store():
    """Return the result store path the cell's planner uses (config/cell.yaml; '' = none)."""
    return str(node_parameters('pivot_planner').get('result_store', ''))


def run_pads(part_type, parts_dir=None):
    """
    Return the cell gripper's pads (a PadChoice) for a run feeding ``part_type``.

    They are chosen by core.pad_choice, as the planner node picks them with its default
    settings, through the cell's result store: the planner then finds the choice (and what it
    computed on the way) there. The choice is waited for however long it takes (minutes for a
    part of many thousand triangles): it is a run's set-up, not a request.
    """
    from pivot_planner.core.gripper import cell_gripper
    from pivot_planner.planning_service import PartsLibrary, PlannerSettings
    from pivot_planner.result_store import ResultStore
    path = cell_result_store()
    store = ResultStore(path) if path else None
    library = PartsLibrary(PlannerSettings(parts_dir=parts_dir or planner_parts_dir(),
                                           gripper=cell_gripper(), request_timeout=None),
                           store=store)
    try:
        return library.pad_choice(part_type)
    finally:
        library.close()


def parse_roles(text):
    """'planner,sim' -> ('planner', 'sim'); a ValueError names an unknown role."""
    roles = tuple(role.strip() for role in text.split(',') if role.strip())
    for role in roles:
        node(role)
    return roles


def cell_launch(namespace='', part_type='', parts_dir='', params_file='', roles=None):
    """
    Return the NodeLaunch of each node launch/cell.launch.py starts, from its arguments.

    The arguments are text, as launch arguments are; the result is what the launch file turns
    into launch_ros Node actions.
    """
    roles = parse_roles(roles) if isinstance(roles, str) else tuple(roles or ROLES)
    pads = run_pads(part_type, parts_dir or None).pad if part_type else None
    return [node_launch(role, namespace, pads=pads, parts_dir=parts_dir or None,
                        params_file=params_file or None) for role in roles]
