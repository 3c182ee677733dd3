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
Test that every pivot_msgs interface survives a round trip between two OS processes.

Over DDS (that the files are all built and their values fill every field:
test_interface_definitions).
"""

import os
import pathlib
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

import pivot_msgs.action
import pivot_msgs.msg
import pivot_msgs.srv
from interface_fill import fill

pytestmark = pytest.mark.integration

SOURCE = pathlib.Path(__file__).resolve().parents[1] / 'src' / 'pivot_msgs'
MESSAGES = sorted(p.stem for p in (SOURCE / 'msg').glob('*.msg'))
SERVICES = sorted(p.stem for p in (SOURCE / 'srv').glob('*.srv'))
ACTIONS = sorted(p.stem for p in (SOURCE / 'action').glob('*.action'))
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TIMEOUT = 30.0


@pytest.fixture(scope='module')
def graph():
    assert os.environ.get('ROS_DOMAIN_ID'), 'tests must run with a unique ROS_DOMAIN_ID'
    peer = subprocess.Popen(
        [sys.executable, str(pathlib.Path(__file__).with_name('interface_peer.py')),
         ','.join(MESSAGES), ','.join(SERVICES), ','.join(ACTIONS)],
        stdout=subprocess.PIPE, text=True, cwd=os.path.dirname(__file__))
    assert peer.stdout.readline().strip() == 'ready'
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('interface_roundtrip_test', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)
    peer.terminate()
    peer.wait(timeout=10)


def _spin_until(executor, predicate):
    deadline = time.monotonic() + TIMEOUT
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return predicate()


@pytest.mark.parametrize('name', MESSAGES)
def test_message_round_trip(graph, name):
    node, executor = graph
    kind = getattr(pivot_msgs.msg, name)
    received = []
    subscription = node.create_subscription(kind, f'roundtrip/msg_{name.lower()}',
                                            received.append, LATCHED)
    try:
        assert _spin_until(executor, lambda: received), f'{name} never arrived'
        expected = fill(kind)
        assert expected != kind(), 'the filled message must differ from the default'
        assert received[0] == expected
    finally:
        node.destroy_subscription(subscription)


@pytest.mark.parametrize('name', SERVICES)
def test_service_round_trip(graph, name):
    node, executor = graph
    kind = getattr(pivot_msgs.srv, name)
    client = node.create_client(kind, f'roundtrip/srv_{name.lower()}')
    try:
        assert _spin_until(executor, client.service_is_ready), f'{name} server not found'
        future = client.call_async(fill(kind.Request))
        assert _spin_until(executor, future.done), f'{name} call not answered'
        assert future.result() == fill(kind.Response)
        assert fill(kind.Response) != kind.Response()
    finally:
        node.destroy_client(client)


@pytest.mark.parametrize('name', ACTIONS)
def test_action_round_trip(graph, name):
    node, executor = graph
    kind = getattr(pivot_msgs.action, name)
    client = ActionClient(node, kind, f'roundtrip/action_{name.lower()}')
    feedback = []
    try:
        assert _spin_until(executor, client.server_is_ready), f'{name} server not found'
        sent = client.send_goal_async(fill(kind.Goal), feedback_callback=feedback.append)
        assert _spin_until(executor, sent.done)
        goal_handle = sent.result()
        assert goal_handle.accepted
        result = goal_handle.get_result_async()
        assert _spin_until(executor, result.done)
        assert result.result().result == fill(kind.Result)
        assert _spin_until(executor, lambda: feedback)
        assert feedback[0].feedback == fill(kind.Feedback)
    finally:
        client.destroy()


def test_status_codes_are_distinct_and_named():
    codes = {name: getattr(pivot_msgs.msg.Status, name) for name in dir(pivot_msgs.msg.Status)
             if name.isupper() and name not in ('SLOT_TYPES',) and '__' not in name}
    assert codes['SUCCESS'] == 0
    assert len(set(codes.values())) == len(codes), codes
