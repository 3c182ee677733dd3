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
Test that the executor's ledger survives a SIGKILL and a restart.

The executor killed (SIGKILL) and restarted on the same ledger file: its statistics and
every part's outcome survive, and a part closed before the kill gets no second event when
the sim's latched removed_parts repeats its history.
"""

import subprocess
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from pivot_bringup.cell_launcher import executable
from pivot_executor.feeding import REMOVED_PARTS_KEPT
from pivot_msgs.msg import FeederEvent, PartDetection, PartDetectionArray, Status
from pivot_msgs.srv import GetStatistics
from pivot_planner.ros_support import latched_qos

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/restarted_executor'
TIMEOUT = 60.0


def test_statistics_and_outcomes_survive_a_kill(tmp_path):
    ledger = tmp_path / 'ledger.sqlite'

    def start():
        return subprocess.Popen([executable('pivot_executor', 'executor'), '--ros-args', '-r',
                                 f'__ns:={NAMESPACE}', '-p', f'ledger_file:={ledger}'],
                                stdout=open(tmp_path / 'executor.log', 'a'),
                                stderr=subprocess.STDOUT)
    process = start()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('restart_peer', namespace=NAMESPACE, context=context)
    events = []
    node.create_subscription(FeederEvent, 'feeder_events', events.append, 50)
    removed = node.create_publisher(FeederEvent, 'removed_parts',
                                    latched_qos(REMOVED_PARTS_KEPT))
    detections = node.create_publisher(PartDetectionArray, 'part_detections', 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()

    client = node.create_client(GetStatistics, 'get_statistics')

    def statistics():
        # A request right after discovery can go unanswered (the server's reply writer not
        # yet matched to this client): asked again after a while.
        assert client.wait_for_service(timeout_sec=TIMEOUT)
        for _ in range(int(TIMEOUT / 2)):
            future = client.call_async(GetStatistics.Request())
            deadline = time.monotonic() + 2.0
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.02)
            if future.done():
                return future.result().statistics
            client.remove_pending_request(future)
        raise AssertionError('get_statistics unanswered')

    def wait(condition, what):
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            assert time.monotonic() < deadline, what
            time.sleep(0.1)
    try:
        statistics()
        removed.publish(FeederEvent(instance_id=77, part_type='notched_block',
                                    outcome=FeederEvent.RECIRCULATED,
                                    reason=Status(code=Status.NO_DETECTION,
                                                  message='passed the belt end')))
        wait(lambda: any(e.instance_id == 77 for e in events), 'no event for part 77')
        seen = PartDetectionArray(detections=[PartDetection(
            instance_id=50, part_type='notched_block',
            pose=Pose(position=Point(x=0.5, y=0.0, z=0.01), orientation=Quaternion(w=1.0)),
            stable_pose_id=PartDetection.NOT_AT_REST, confidence=1.0)])
        wait(lambda: detections.publish(seen) or statistics().arrived == 2,
             'part 50 did not arrive')
        process.kill()                      # no clean-up: as a crash
        process.wait(timeout=20)
        process = start()
        wait(lambda: node.count_publishers('executor_state') > 0, 'no restarted executor')
        after = statistics()
        assert after.arrived == 2 and after.recirculated == 1
        assert list(after.recirculation_reasons) == ['passed the belt end']
        time.sleep(2.0)                     # the latched history has reached the new one
        assert [e.instance_id for e in events].count(77) == 1, 'part 77 closed twice'
    finally:
        executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=context)
        process.terminate()
        process.wait(timeout=20)
