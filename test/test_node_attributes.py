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
No node of the workspace shadows an attribute of rclpy's Node.

The workcell sim once kept its /clock publisher as ``self._clock``, rclpy's own clock
attribute: any set_parameters then failed inside rclpy (``'Publisher' object has no attribute
'now'``) and killed the node. Each node is built in this process, on its own context, and
every private name of rclpy.node.Node (class attributes and the instance attributes a plain
Node has after construction) must still hold what a plain Node holds there.
"""

import pytest
import rclpy
from rclpy.node import Node

from pivot_executor.executor_node import ExecutorNode
from pivot_workcell_sim.workcell_sim_node import WorkcellSimNode
from pivot_planner.planner_node import PlannerNode
from pose_sensor_sim.sensor_node import PoseSensorNode

NODES = [ExecutorNode, WorkcellSimNode, PlannerNode, PoseSensorNode]


@pytest.fixture(scope='module')
def context():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    yield context
    rclpy.shutdown(context=context)


def _private_names(node):
    return {name for name in set(dir(Node)) | set(vars(node))
            if name.startswith('_') and not name.startswith('__')}


def shadowed(node, plain):
    """Names of rclpy Node internals that ``node`` (a subclass instance) has replaced."""
    names = _private_names(plain)
    found = []
    for klass in type(node).__mro__:
        if klass is Node:
            break
        found += [name for name in vars(klass) if name in names]
    for name in names & set(vars(node)):
        if name not in vars(plain) or type(vars(node)[name]) is not type(vars(plain)[name]):
            found.append(name)
    return sorted(set(found))


def test_the_scan_finds_a_shadowing_attribute(context):
    class Shadowing(Node):
        def __init__(self):
            super().__init__('shadowing', context=context)
            self._clock = object()

    plain = Node('plain', context=context)
    node = Shadowing()
    try:
        assert shadowed(node, plain) == ['_clock']
    finally:
        node.destroy_node()
        plain.destroy_node()


@pytest.mark.parametrize('node_class', NODES, ids=lambda c: c.__name__)
def test_node_keeps_rclpy_attributes(context, node_class):
    plain = Node('plain', namespace='/attribute_scan', context=context)
    node = node_class(context=context, namespace='/attribute_scan')
    try:
        assert shadowed(node, plain) == []
        # What broke the sim: a parameter set goes through rclpy's own attributes.
        # (autostart, read at construction only, is read-only.)
        name = sorted(name for name in node._parameters
                      if not node.describe_parameter(name).read_only)[0]
        result = node.set_parameters([node.get_parameter(name)])
        assert result[0].successful, result[0].reason
    finally:
        node.destroy_node()
        plain.destroy_node()
