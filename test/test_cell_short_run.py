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
A short run of the real nodes as separate processes over DDS.

The nodes are the planner, the pose sensor, the workcell sim and the executor. Parts dropped on the
belt are fed into the target pose or recirculated with a reason, each exactly once, and the ground
truth confirms the fed ones (pose and yaw). The four parts dropped onto the belt, singulated like
the demo's supply, are all fed (the README's runs feed every notched block); the fifth misses the
belt.
"""

import os
import threading
import time

from geometry_msgs.msg import Point, Pose
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from ament_index_python.packages import get_package_share_directory
from pivot_bringup.cell_launcher import Cell
from pivot_bringup.demo import fed_pose_errors, pose_classes_of
from pivot_bringup.supply import supply_pitch
from pivot_msgs.msg import FeederEvent, PartStateArray
from pivot_msgs.srv import FeederControl, GetStatistics, SpawnPart
from pivot_planner.core import load_library_part, read_definition

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = [pytest.mark.integration, pytest.mark.slow]

PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
WALL_LIMIT = 240.0
TOLERANCE_DEG = 3.0        # tilt off the target pose's normal
YAW_TOLERANCE_DEG = 5.0    # turn about the vertical off the target yaw


def test_parts_on_the_belt_are_fed_or_recirculated_exactly_once(tmp_path):
    cell = Cell('/short_run', str(tmp_path / 'logs'), sim=['seed:=2'])
    rclpy_context = rclpy.Context()
    rclpy.init(context=rclpy_context)
    node = rclpy.create_node('short_run_test', namespace='/short_run', context=rclpy_context)
    events, last_truth = [], {}
    lock = threading.Lock()

    def on_truth(message):
        with lock:
            for state in message.parts:
                last_truth[state.instance_id] = state

    node.create_subscription(FeederEvent, 'feeder_events', events.append, FEEDER_EVENTS_QOS)
    node.create_subscription(PartStateArray, 'part_states', on_truth, 10)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        spawn = node.create_client(SpawnPart, 'spawn_part')
        control = node.create_client(FeederControl, 'feeder_control')
        assert spawn.wait_for_service(timeout_sec=60) and control.wait_for_service(timeout_sec=60)
        count = 5
        spawned = []
        # Spaced along the belt by more than the singulated supply's pitch (0.121 m): nearer,
        # a part that rolls could lie in the open jaws' way (JAWS_BLOCKED).
        part = load_library_part(read_definition(os.path.join(PARTS, 'notched_block.yaml'),
                                                 PARTS))
        spacing = supply_pitch(part) + 0.01
        for k in range(count - 1):
            response = spawn.call(SpawnPart.Request(
                part_type='notched_block', pose=Pose(position=Point(x=0.15 - spacing * k, y=0.0)),
                random_orientation=True), timeout_sec=30)
            spawned.append(response.instance_id)
        # One part misses the belt and falls to the floor, unseen by the camera: it must still
        # get its outcome.
        off_belt = spawn.call(SpawnPart.Request(
            part_type='notched_block', pose=Pose(position=Point(x=0.0, y=0.35)),
            random_orientation=True), timeout_sec=30).instance_id
        spawned.append(off_belt)
        assert control.call(FeederControl.Request(command=FeederControl.Request.START),
                            timeout_sec=30).feeding
        deadline = time.monotonic() + WALL_LIMIT
        while len({e.instance_id for e in events}) < count and time.monotonic() < deadline:
            time.sleep(0.5)
        ids = [e.instance_id for e in events]
        assert sorted(ids) == sorted(spawned), 'every part exactly one event'
        fed = [e for e in events if e.outcome == FeederEvent.FED]
        recirculated = [e for e in events if e.outcome == FeederEvent.RECIRCULATED]
        assert len(fed) + len(recirculated) == count
        assert all(e.reason.message for e in recirculated)
        assert [e.reason.message for e in events if e.instance_id == off_belt] == \
            ['fell off the belt']
        assert len(fed) == count - 1, [(e.instance_id, e.reason.message) for e in events]
        with lock:
            truth = dict(last_truth)
        errors = fed_pose_errors(PARTS, fed, truth)
        assert sorted(errors) == sorted(e.instance_id for e in fed)
        for instance_id, error in errors.items():
            assert error.tilt < TOLERANCE_DEG and error.yaw < YAW_TOLERANCE_DEG, \
                (instance_id, error)
        # The final pose may be any pose of the target's class (the part's symmetry).
        classes = pose_classes_of(PARTS, 'notched_block')
        assert all(classes.class_of[event.final_pose_id] == classes.class_of[
            event.target_pose_id] for event in fed)
        statistics = node.create_client(GetStatistics, 'get_statistics')
        assert statistics.wait_for_service(timeout_sec=30)
        counts = statistics.call(GetStatistics.Request(), timeout_sec=30).statistics
        assert (counts.arrived, counts.fed, counts.recirculated) == \
            (count, len(fed), len(recirculated))
    finally:
        executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=rclpy_context)
        cell.close()
