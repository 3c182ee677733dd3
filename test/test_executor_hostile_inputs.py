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
Test the executor as its own process against a hostile peer.

The executor as its own process against a hostile peer: garbage detections (zero, NaN and
infinite quaternions, NaN positions, unknown types, pose ids out of range, huge names, huge
frames) neither kill it nor create parts; feed_part goals with a bad target are rejected.
"""

import math
import subprocess
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor

from pivot_bringup.cell_launcher import executable
from pivot_msgs.action import FeedPart
from pivot_msgs.msg import PartDetection, PartDetectionArray
from pivot_msgs.srv import GetStatistics

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/hostile'
TIMEOUT = 60.0


def detection(instance_id, part_type='notched_block', position=(0.5, 0.0, 0.01),
              orientation=(0.0, 0.0, 0.0, 1.0), pose_id=PartDetection.NOT_AT_REST):
    return PartDetection(instance_id=instance_id, part_type=part_type,
                         pose=Pose(position=Point(x=position[0], y=position[1], z=position[2]),
                                   orientation=Quaternion(x=orientation[0], y=orientation[1],
                                                          z=orientation[2], w=orientation[3])),
                         stable_pose_id=pose_id, confidence=1.0)


@pytest.fixture(scope='module')
def peer(tmp_path_factory):
    log = tmp_path_factory.mktemp('executor') / 'executor.log'
    with open(log, 'w') as out:
        process = subprocess.Popen([executable('pivot_executor', 'executor'), '--ros-args',
                                    '-r', f'__ns:={NAMESPACE}'], stdout=out,
                                   stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('hostile_peer', namespace=NAMESPACE, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    statistics = node.create_client(GetStatistics, 'get_statistics')
    assert statistics.wait_for_service(timeout_sec=TIMEOUT)
    yield process, node, statistics, log
    executor.shutdown()
    spinner.join(timeout=10)
    node.destroy_node()
    rclpy.shutdown(context=context)
    process.terminate()
    process.wait(timeout=20)


def _arrived(statistics):
    response = statistics.call(GetStatistics.Request(), timeout_sec=TIMEOUT)
    assert response is not None
    return response.statistics.arrived


def test_garbage_detections_neither_kill_the_executor_nor_make_parts(peer):
    process, node, statistics, log = peer
    publisher = node.create_publisher(PartDetectionArray, 'part_detections', 10)
    deadline = time.monotonic() + TIMEOUT
    while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    nan, inf = math.nan, math.inf
    garbage = [
        detection(1, orientation=(0.0, 0.0, 0.0, 0.0)),
        detection(2, orientation=(nan, 0.0, 0.0, 1.0)),
        detection(3, orientation=(inf, 0.0, 0.0, 1.0)),
        detection(4, position=(5.0, 3.0, 0.0), orientation=(0.0, 0.0, 0.0, 0.0)),  # far away
        detection(5, position=(nan, 0.0, 0.01)),
        detection(6, part_type='no_such_part'),
        detection(7, pose_id=99),
        detection(8, part_type='x' * 100000),
        detection(0),
    ]
    # One per frame, and all in one frame; spaced so that none falls out of the executor's
    # 10-deep subscription queue on a loaded machine (the log lines are asserted below).
    for item in garbage:
        publisher.publish(PartDetectionArray(detections=[item]))
        time.sleep(0.1)
    publisher.publish(PartDetectionArray(detections=garbage))
    time.sleep(0.1)
    publisher.publish(PartDetectionArray(detections=[detection(100 + i) for i in range(2000)]))
    time.sleep(2.0)
    assert process.poll() is None, 'the executor died'
    assert _arrived(statistics) == 0, 'phantom parts from garbage'
    # Good detections still count: one in the pick zone with an unnormalised quaternion.
    publisher.publish(PartDetectionArray(detections=[
        detection(50, orientation=(0.0, 0.0, 0.0, 3.0))]))
    while _arrived(statistics) == 0 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _arrived(statistics) == 1
    text = log.read_text()
    assert 'detection dropped: part 1: pose.orientation must be a non-zero quaternion' in text
    assert 'detection frame dropped: 2000 detections' in text


BAD_GOALS = [
    (FeedPart.Goal(instance_id=50, part_type='notched_block', target_pose_id=99),
     'target_pose_id'),
    (FeedPart.Goal(instance_id=50, part_type='notched_block', target_yaw=math.nan),
     'target_yaw'),
    (FeedPart.Goal(instance_id=50, part_type='no_such_part'), 'part_type: unknown part type'),
]


def test_feed_part_goals_with_a_bad_target_are_rejected(peer):
    # One action client, its goals one after the other: several clients of one action in a
    # process took each other's goal responses here (a goal then never heard back).
    process, node, _, log = peer
    client = ActionClient(node, FeedPart, 'feed_part')
    try:
        assert client.wait_for_server(timeout_sec=TIMEOUT)
        for goal, named in BAD_GOALS:
            future = client.send_goal_async(goal)
            deadline = time.monotonic() + TIMEOUT
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.05)
            assert future.done(), f'no answer to the goal with a bad {named}'
            assert not future.result().accepted, f'the goal with a bad {named} was accepted'
            assert process.poll() is None
            time.sleep(0.3)
            text = log.read_text()
            assert 'feed_part goal for part 50 rejected: ' in text and named in text
    finally:
        client.destroy()
