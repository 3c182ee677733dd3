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

"""A test's own ROS node: its own context, spun in a thread, torn down after (the tests' idiom)."""

from contextlib import contextmanager
import threading

import rclpy
from rclpy.executors import SingleThreadedExecutor

from pivot_executor.feeding import FEEDER_EVENTS_KEPT
from pivot_planner.ros_support import latched_qos

__all__ = ['spinning_node', 'FEEDER_EVENTS_QOS']

# The executor latches its feeder_events: a test whose discovery of the executor comes after
# the first part has ended still gets that part's outcome.
FEEDER_EVENTS_QOS = latched_qos(FEEDER_EVENTS_KEPT)


@contextmanager
def spinning_node(name, namespace):
    """
    Yield a node named ``name`` in ``namespace``, spinning in a daemon thread.

    Its own rclpy context (a test's node never shares the default one); on exit the executor
    stops, the node is destroyed and the context shut down.
    """
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, namespace=namespace, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        yield node
    finally:
        executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=context)
