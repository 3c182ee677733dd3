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
Small ROS helpers shared by the cell's nodes.

Where the parts library is, declaring a bounded floating-point parameter, the latched QoS,
publishing the node's health on /diagnostics, and running a node with the Jazzy shutdown
idiom.
"""

import os
import sys
import traceback

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .core import PivotPlannerError
from .diagnostics import DIAGNOSTICS_PERIOD, ERROR

__all__ = ['SERVICE_QUEUE_DEPTH', 'default_parts_dir', 'declare_bounded', 'diagnostic_array',
           'latched_qos', 'publish_diagnostics', 'run_node', 'service_qos', 'spin_once_guarded']

# Requests a service server keeps waiting for its executor, replies it keeps for
# retransmission, and replies a client keeps until its executor takes them. rclpy's default,
# qos_profile_services_default, keeps 10 of each, and with more concurrent clients than that
# requests went unanswered (issue 19: 102 of 1,000 with 50 clients): the server's queue
# overwrote the oldest requests of a burst, and each client's reply queue, which rmw_fastrtps
# fills with the replies to every client of the service (the client drops the others'),
# overwrote its own reply with the others' before its executor took it.
SERVICE_QUEUE_DEPTH = 1000


def default_parts_dir() -> str:
    """Return the planner's installed parts library (the source tree's when not installed)."""
    try:
        return os.path.join(get_package_share_directory('pivot_planner'), 'parts')
    except PackageNotFoundError:
        return os.path.join(os.path.dirname(os.path.dirname(__file__)), 'parts')


def declare_bounded(node, name, default, low, high, description):
    """Declare a float parameter with a description and an inclusive range."""
    return node.declare_parameter(name, float(default), ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=float(low), to_value=float(high),
                                                 step=0.0)]))


def leveled_log(logger):
    """
    Return log(level, message) writing to an rclpy logger at the level named.

    rclpy keys a log call's severity to the line that calls it (CallerId) and raises
    ValueError for another severity from the same line, so each severity has a line of its own.
    """
    def log(level, message):
        if level == 'error':
            logger.error(message)
        elif level == 'warning':
            logger.warning(message)
        elif level == 'debug':
            logger.debug(message)
        else:
            logger.info(message)
    return log


def latched_qos(depth: int = 1) -> QoSProfile:
    """
    Return a reliable and transient-local QoS.

    A subscriber that matches late still gets the last ``depth`` messages (publisher and
    subscriber must both use it).
    """
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def service_qos(depth: int = SERVICE_QUEUE_DEPTH) -> QoSProfile:
    """
    Return the QoS of a service server or client.

    Reliable, volatile, keep the last ``depth`` requests or replies (rclpy's default keeps 10:
    see SERVICE_QUEUE_DEPTH). Pass it as the qos_profile of create_service, and of
    create_client where many clients share a server.
    """
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def diagnostic_array(node, health):
    """
    Return a diagnostic_msgs/DiagnosticArray of one NodeHealth.

    name = the node's full name, hardware_id = its namespace (the cell), stamped with the node's
    clock.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    array = DiagnosticArray(status=[DiagnosticStatus(
        level=bytes([health.level]), name=node.get_fully_qualified_name(),
        message=health.message, hardware_id=node.get_namespace(),
        values=[KeyValue(key=key, value=value) for key, value in health.values])])
    array.header.stamp = node.get_clock().now().to_msg()
    return array


def publish_diagnostics(node, health):
    """
    Publish ``health()`` (a NodeHealth) on the absolute /diagnostics periodically.

    Every DIAGNOSTICS_PERIOD s of wall time (a steady-clock timer: it runs while the sim clock is
    stopped, when it is needed most). An exception in ``health`` is published as ERROR.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from .diagnostics import NodeHealth
    publisher = node.create_publisher(DiagnosticArray, '/diagnostics', 10)

    def publish():
        try:
            report = health()
        except Exception as error:  # a timer callback must not raise
            report = NodeHealth(ERROR, f'health check failed: {type(error).__name__}: {error}')
        try:
            publisher.publish(diagnostic_array(node, report))
        except Exception as error:  # noqa: BLE001 - shutting down, or a bad value
            node.get_logger().warning(f'diagnostics not published: {error}',
                                      throttle_duration_sec=10.0)
    return node.create_timer(DIAGNOSTICS_PERIOD, publish,
                             clock=Clock(clock_type=ClockType.STEADY_TIME))


def run_node(make_node, args=None, make_executor=SingleThreadedExecutor, spin=None):
    """
    Init rclpy, build the node, spin it until Ctrl-C or an external shutdown, clean up.

    ``make_executor`` is called after rclpy.init (an executor needs the context);
    ``spin(node, executor)`` replaces ``executor.spin()`` for a node that drives its own loop
    (with spin_once_guarded). An exception that a callback lets out is logged and the node
    goes on. A node whose start-up refuses its parameters (a PivotPlannerError: a missing
    parts_dir, say) logs the one-line reason and the process exits with code 1.
    """
    rclpy.init(args=args)
    try:
        node = make_node()
    except PivotPlannerError as error:
        name = getattr(make_node, '__name__', 'node')
        rclpy.logging.get_logger(name).fatal(f'refusing to start: {error}')
        rclpy.try_shutdown()
        sys.exit(1)
    executor = make_executor()
    executor.add_node(node)
    try:
        if spin is None:
            while rclpy.ok(context=executor.context):
                spin_once_guarded(node, executor)
        else:
            spin(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - a wait on a context shut down by SIGTERM: no error
        if rclpy.ok(context=executor.context):
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def spin_once_guarded(node, executor, timeout_sec=None):
    """
    Run one ``executor.spin_once``, logging what a callback lets out.

    An exception a callback lets out is logged with its traceback instead of ending the node:
    one bad message, request or parameter must not stop a cell. Callbacks still validate their
    input and answer with a status; this is the net below them.
    """
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    except (KeyboardInterrupt, ExternalShutdownException):
        raise
    except Exception as error:  # noqa: BLE001 - the node outlives any one callback
        if not rclpy.ok(context=executor.context):
            raise
        node.get_logger().error(f'a callback failed, the node goes on: '
                                f'{type(error).__name__}: {error}\n{traceback.format_exc()}')
