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
Test the executor's feed_part action.

One detected part fed on request (feeding stopped), with feedback while it runs and the
part's outcome as the result. The part is dropped resting on its stable pose 2, one pivot
grasp from the target pose 0, and must be fed: the ground truth rests on pose 0 at the goal's
yaw.
"""

import os
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor

from pivot_bringup.cell_launcher import Cell
from pivot_bringup.demo import fed_pose_errors
from pivot_msgs.action import FeedPart
from pivot_msgs.msg import FeederEvent, PartDetectionArray, PartStateArray, Status
from pivot_msgs.srv import SpawnPart
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import matrix_to_quaternion, rest_rotation
from pivot_planner.ros_support import default_parts_dir

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TIMEOUT = 180.0
START_POSE, TARGET_POSE, TARGET_YAW = 2, 0, 0.4   # [rad] a yaw the wrist must turn to


def test_feed_one_part_by_action(tmp_path):
    # The belt stands still from the start: with feeding off the executor keeps it stopped,
    # but a sim faster than the executor's start-up would otherwise carry the part on.
    # Dropped from 5 mm, the part lands on the pose it is released on.
    cell = Cell('/action_cell', str(tmp_path / 'logs'),
                sim=['seed:=3', 'belt_speed:=0.0', 'drop_height:=0.005'])
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('feed_part_test', namespace='/action_cell', context=context)
    seen = {}
    node.create_subscription(PartDetectionArray, 'part_detections',
                             lambda m: seen.update({d.instance_id: d for d in m.detections}), 10)
    truth = {}
    node.create_subscription(PartStateArray, 'part_states',
                             lambda m: truth.update({s.instance_id: s for s in m.parts}), 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        spawn = node.create_client(SpawnPart, 'spawn_part')
        assert spawn.wait_for_service(timeout_sec=60)
        # Dropped right in the pick zone: the belt is stopped while feeding is off.
        parts_dir = default_parts_dir()
        part = load_library_part(read_definition(os.path.join(parts_dir, 'notched_block.yaml'),
                                                 parts_dir))
        x, y, z, w = matrix_to_quaternion(rest_rotation(part.poses[START_POSE].normal))
        instance = spawn.call(SpawnPart.Request(
            part_type='notched_block',
            pose=Pose(position=Point(x=0.5, y=0.0),
                      orientation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))),
            random_orientation=False), timeout_sec=30).instance_id
        deadline = time.monotonic() + TIMEOUT
        while (instance not in seen or seen[instance].stable_pose_id != START_POSE) and \
                time.monotonic() < deadline:
            time.sleep(0.1)
        assert seen[instance].stable_pose_id == START_POSE, seen[instance]
        client = ActionClient(node, FeedPart, 'feed_part')
        assert client.wait_for_server(timeout_sec=60)
        feedback = []
        goal = client.send_goal_async(FeedPart.Goal(instance_id=instance,
                                                    part_type='notched_block',
                                                    target_pose_id=TARGET_POSE,
                                                    target_yaw=TARGET_YAW),
                                      feedback_callback=feedback.append)
        while not goal.done() and time.monotonic() < deadline:
            time.sleep(0.1)
        handle = goal.result()
        assert handle.accepted
        result = handle.get_result_async()
        while not result.done() and time.monotonic() < deadline:
            time.sleep(0.2)
        outcome = result.result().result
        assert outcome.event.instance_id == instance
        assert outcome.event.outcome == FeederEvent.FED, outcome.status.message
        assert outcome.status.code == Status.SUCCESS
        assert outcome.event.grasps >= 1
        errors = fed_pose_errors(parts_dir, [outcome.event], truth,
                                 {'notched_block': TARGET_YAW})
        assert errors[instance].tilt < 3.0 and errors[instance].yaw < 5.0, errors
        assert feedback, 'feedback while the part was fed'
        # A part that is not in the cell: the goal ends (aborted) with the reason, no waiting.
        goal = client.send_goal_async(FeedPart.Goal(instance_id=999, part_type='notched_block',
                                                    target_pose_id=0, target_yaw=0.0))
        while not goal.done() and time.monotonic() < deadline:
            time.sleep(0.1)
        result = goal.result().get_result_async()
        while not result.done() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert result.done(), 'a goal for a missing part must end'
        missing = result.result().result
        assert missing.status.code == Status.NO_DETECTION
        assert 'did not come into the pick zone' in missing.status.message
    finally:
        executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=context)
        cell.close()
