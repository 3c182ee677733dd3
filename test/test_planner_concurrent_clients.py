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
The planner node answers every request of many concurrent clients (issue 19, item 9).

30 clients in one peer process, each calling plan_reorientation (a cached plan) 20 times with
one request outstanding: every request is answered. With rclpy's default service QoS (keep
the last 10 requests) the node lost requests as soon as more than 10 were waiting for its
executor: the oldest were overwritten in the DDS queue and never answered.
"""

import subprocess
import threading
import time

import pytest
import rclpy
from rclpy.executors import MultiThreadedExecutor

from pivot_bringup.cell_launcher import executable
from pivot_msgs.msg import Status
from pivot_msgs.srv import PlanReorientation
from pivot_planner.ros_support import service_qos

pytestmark = [pytest.mark.integration]

NAMESPACE = '/concurrent_clients'
CLIENTS = 30
CALLS = 20
ANSWER_TIMEOUT = 5.0     # [s] a request unanswered this long is lost


def request():
    return PlanReorientation.Request(part_id='notched_block', start_pose_id=4, goal_pose_id=0,
                                     max_steps=4)


def call(client, timeout):
    """Make one request; return the response, or None when unanswered within ``timeout`` s."""
    answered = threading.Event()
    future = client.call_async(request())
    future.add_done_callback(lambda _: answered.set())
    if answered.wait(timeout):
        return future.result()
    client.remove_pending_request(future)
    return None


@pytest.fixture
def planner(tmp_path):
    # No warm-up of the whole library: only the one part is planned (on the first request).
    with open(tmp_path / 'planner.log', 'w') as log:
        process = subprocess.Popen([executable('pivot_planner', 'planner_node'), '--ros-args',
                                    '-r', f'__ns:={NAMESPACE}', '-p', 'warm_up:=false'],
                                   stdout=log, stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('concurrent_clients', namespace=NAMESPACE, context=context)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    yield node
    executor.shutdown()
    spinner.join(timeout=10)
    node.destroy_node()
    rclpy.shutdown(context=context)
    process.terminate()
    process.wait(timeout=20)


def test_every_request_of_30_concurrent_clients_is_answered(planner):
    # Every client's reply reader gets the replies to all clients (rmw_fastrtps broadcasts
    # them; each client drops the others'): with rclpy's default depth of 10 a client's own
    # reply was overwritten by the others' before its executor took it.
    clients = [planner.create_client(PlanReorientation, 'plan_reorientation',
                                     qos_profile=service_qos())
               for _ in range(CLIENTS)]
    for client in clients:
        assert client.wait_for_service(timeout_sec=60.0)
    # Each client's first request until answered: the plan is computed and cached, and the
    # server's reply writer has matched every client (a request right after discovery can
    # go unanswered: that is discovery, not the queue under test).
    for client in clients:
        deadline = time.monotonic() + 60.0
        while (response := call(client, 10.0)) is None:
            assert time.monotonic() < deadline, 'the planner never answered'
        assert response.status.code == Status.SUCCESS, response.status.message
    start = threading.Barrier(CLIENTS)
    lost, failed = [], []

    def run(index, client):
        start.wait()
        for number in range(CALLS):
            response = call(client, ANSWER_TIMEOUT)
            if response is None:
                lost.append((index, number))
            elif response.status.code != Status.SUCCESS:
                failed.append(response.status.message)

    threads = [threading.Thread(target=run, args=(i, c)) for i, c in enumerate(clients)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not failed, failed[:3]
    assert not lost, f'{len(lost)} of {CLIENTS * CALLS} requests unanswered: {lost[:10]}'
