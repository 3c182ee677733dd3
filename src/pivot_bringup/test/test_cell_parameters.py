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
The cell's parameter file against the code, and against the running node.

1. Every parameter each node declares (recorded from its declare_parameter calls while the real
   node is constructed in-process) is in config/cell.yaml at the code's default, with the
   default's type, unless cell_description lists it as a cell override (then the file holds
   the override, which differs from the default) or as left out of the file.
2. The wheel launcher passes --params-file: a value changed in a copy of cell.yaml reaches the
   running node (read back with a GetParameters call), and a -p override after the file wins.
"""

import time

import pytest
import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml

from pivot_bringup.cell_description import (CELL_OVERRIDES, NODES, NOT_IN_FILE, file_key,
                                            parameter_file, read_parameter_file)
from pivot_bringup.cell_launcher import Cell

pytestmark = pytest.mark.integration

NODE_CLASSES = {
    'pivot_planner': ('pivot_planner.planner_node', 'PlannerNode'),
    'workcell_sim': ('pivot_workcell_sim.workcell_sim_node', 'WorkcellSimNode'),
    'pose_sensor': ('pose_sensor_sim.sensor_node', 'PoseSensorNode'),
    'executor': ('pivot_executor.executor_node', 'ExecutorNode'),
}
# Constructing the planner must not start its warm-up of every part (the recorded default of
# warm_up is still the code's: the recorder sees the declare_parameter call's value).
CONSTRUCTION_OVERRIDES = {'pivot_planner': [Parameter('warm_up', value=False)]}


def _declared(make_node, context, overrides=()):
    """
    Record the parameters ``make_node`` declares while it builds the node.

    Returns {name: default value} of every declare_parameter call while ``make_node`` builds
    the node (a Parameter.Type as the default: declared without a value).
    """
    declared = {}
    original = Node.declare_parameter

    def record(node, name, value=None, *args, **kwargs):
        declared[name] = value
        return original(node, name, value, *args, **kwargs)

    Node.declare_parameter = record
    try:
        node = make_node(context=context, parameter_overrides=list(overrides))
    finally:
        Node.declare_parameter = original
    node.destroy_node()
    return declared


@pytest.fixture(scope='module')
def declared_parameters():
    import importlib
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    try:
        # Parameters rclpy itself declares on every node (use_sim_time is the cell's concern).
        own = set(_declared(lambda **kw: Node('bare', **kw), context)) - {'use_sim_time'}
        found = {}
        for name, (module, cls) in NODE_CLASSES.items():
            make = getattr(importlib.import_module(module), cls)
            declared = _declared(make, context, CONSTRUCTION_OVERRIDES.get(name, ()))
            found[name] = {k: v for k, v in declared.items() if k not in own}
        return found
    finally:
        rclpy.shutdown(context=context)


def test_the_node_classes_are_the_described_nodes():
    assert set(NODE_CLASSES) == {node.name for node in NODES}


@pytest.mark.parametrize('node_name', sorted(NODE_CLASSES))
def test_every_declared_parameter_is_in_the_file_at_its_default(declared_parameters,
                                                                node_name):
    declared = declared_parameters[node_name]
    section = read_parameter_file()[node_name]
    overrides = CELL_OVERRIDES.get(node_name, {})
    left_out = NOT_IN_FILE[node_name]
    assert 'use_sim_time' in declared and len(declared) > 5
    assert left_out <= set(declared), 'NOT_IN_FILE names a parameter the node lacks'
    assert set(section) == set(declared) - left_out, \
        f'{node_name}: in the file only {set(section) - set(declared)}, missing ' \
        f'{set(declared) - left_out - set(section)}'
    for name, default in declared.items():
        if name in left_out:
            continue
        value = section[name]
        if name in overrides:
            assert value == overrides[name] and value != default, (node_name, name)
        else:
            assert value == default, f'{node_name}.{name}: file {value!r}, code {default!r}'
        assert type(value) is type(default), f'{node_name}.{name}: file {type(value)}, ' \
                                             f'code {type(default)}'


def _get_parameters(node, service, names, timeout=30.0):
    client = node.create_client(GetParameters, service)
    deadline = time.monotonic() + timeout
    while not client.wait_for_service(timeout_sec=0.5):
        assert time.monotonic() < deadline, f'{service} never appeared'
    future = client.call_async(GetParameters.Request(names=names))
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    executor.shutdown()
    assert future.done(), f'{service} did not answer'
    return [value for value in future.result().values]


@pytest.mark.slow
def test_a_changed_value_in_the_file_reaches_the_running_node(tmp_path):
    with open(parameter_file(), encoding='utf-8') as stream:
        content = yaml.safe_load(stream)
    sensor = content[file_key('pose_sensor')]['ros__parameters']
    assert (sensor['rate'], sensor['fov_x_max'], sensor['seed']) == (10.0, 1.0, 0)
    sensor.update(rate=7.5, fov_x_max=0.9, seed=3)
    modified = tmp_path / 'cell.yaml'
    modified.write_text(yaml.safe_dump(content))
    cell = Cell('/param_check', str(tmp_path / 'logs'), roles=('sensor',),
                params_file=str(modified), sensor=['latency:=0.125'])
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    node = rclpy.create_node('param_check', context=context)
    try:
        values = _get_parameters(node, '/param_check/pose_sensor/get_parameters',
                                 ['rate', 'fov_x_max', 'seed', 'latency', 'use_sim_time'])
        assert [v.double_value for v in values[:2]] == [7.5, 0.9]
        assert values[2].integer_value == 3
        assert values[3].double_value == 0.125      # -p after the file wins
        assert values[4].bool_value is True         # the rest of the file applies too
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        cell.close()
    log = (tmp_path / 'logs' / 'sensor.log').read_text()
    assert 'Traceback' not in log, log
