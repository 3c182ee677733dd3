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
The other OS process of the interface round trip.

It publishes, serves and acts on every pivot_msgs interface with values from interface_fill,
until terminated.
"""

import importlib
import sys

import rclpy
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from interface_fill import fill

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main():
    messages, services, actions = (sys.argv[1].split(','), sys.argv[2].split(','),
                                   sys.argv[3].split(','))
    rclpy.init()
    node = rclpy.create_node('interface_peer')
    msg_module = importlib.import_module('pivot_msgs.msg')
    srv_module = importlib.import_module('pivot_msgs.srv')
    action_module = importlib.import_module('pivot_msgs.action')
    publishers = []
    for name in messages:
        kind = getattr(msg_module, name)
        publisher = node.create_publisher(kind, f'roundtrip/msg_{name.lower()}', LATCHED)
        publisher.publish(fill(kind))
        publishers.append(publisher)

    def service_handler(kind):
        def handle(request, response):
            # Answer with the filled response only if the request arrived intact.
            return fill(kind.Response) if request == fill(kind.Request) else response
        return handle

    servers = [node.create_service(getattr(srv_module, name), f'roundtrip/srv_{name.lower()}',
                                   service_handler(getattr(srv_module, name)))
               for name in services]

    def action_handler(kind):
        def execute(goal_handle):
            intact = goal_handle.request == fill(kind.Goal)
            goal_handle.publish_feedback(fill(kind.Feedback))
            goal_handle.succeed()
            return fill(kind.Result) if intact else kind.Result()
        return execute

    action_servers = [ActionServer(node, getattr(action_module, name),
                                   f'roundtrip/action_{name.lower()}',
                                   action_handler(getattr(action_module, name)))
                      for name in actions]
    print('ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        del publishers, servers, action_servers
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
