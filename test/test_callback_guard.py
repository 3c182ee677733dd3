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
Test that an exception escaping a callback is logged and the node spins on.

As run_node's spin_once_guarded does; the executor's own callbacks and services catch theirs
and answer.
"""

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from pivot_executor.executor_node import ExecutorNode
from pivot_msgs.msg import Status
from pivot_msgs.srv import GetStatistics
from pivot_planner.ros_support import spin_once_guarded


def test_a_raising_callback_does_not_stop_the_spin():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    node = Node('guarded', namespace='/guard_test', context=context)
    calls = []

    def tick():
        calls.append(len(calls))
        if len(calls) == 1:
            raise ZeroDivisionError('first tick fails')
    node.create_timer(0.01, tick)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    logged = []
    node.get_logger().error = lambda message, **_: logged.append(message)
    try:
        for _ in range(20):
            spin_once_guarded(node, executor, timeout_sec=0.1)
        assert len(calls) >= 3, 'the timer stopped after its exception'
        assert len(logged) == 1 and 'ZeroDivisionError: first tick fails' in logged[0]
        assert 'Traceback' in logged[0]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_executor_callbacks_and_services_catch_their_errors():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=0)
    node = ExecutorNode(context=context, namespace='/guard_test')
    try:
        def broken(*_):
            raise RuntimeError('broken on purpose')
        node.machine.tick = broken
        node._tick()                       # caught: the parts in hand end, nothing raises
        node._publish_state = broken
        node._tick()
        node.machine.take_commands = broken   # the commands' dispatch fails: logged
        node._tick()
        node.ledger.records = None         # the statistics service trips over it ...
        response = node._get_statistics(GetStatistics.Request(), GetStatistics.Response())
        # ... and still answers, with the error.
        assert response.status.code == Status.FEEDER_INTERNAL_ERROR
        assert 'TypeError' in response.status.message or 'AttributeError' in \
            response.status.message
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
