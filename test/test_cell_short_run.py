"""A short run of the real nodes (planner, pose sensor, workcell sim, executor) as separate
processes over DDS: parts dropped on the belt are fed into the target pose or recirculated
with a reason, each exactly once, and the ground truth confirms the fed ones."""

import os
import threading
import time

from geometry_msgs.msg import Point, Pose
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from ament_index_python.packages import get_package_share_directory
from pivot_executor.cell_launcher import Cell
from pivot_msgs.msg import FeederEvent, PartStateArray
from pivot_msgs.srv import FeederControl, GetStatistics, SpawnPart
from pivot_planner.core import load_definition_part, read_definition, stable_poses
from pivot_planner.core.orientation import DOWN, quaternion_to_matrix

PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
WALL_LIMIT = 240.0


def _target_normal(part_type):
    definition = read_definition(os.path.join(PARTS, f'{part_type}.yaml'), PARTS)
    part = load_definition_part(definition, to_metres=True)
    poses = stable_poses(part, min_margin=definition.min_margin * definition.units)
    return poses[definition.default_target_pose].normal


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

    node.create_subscription(FeederEvent, 'feeder_events', events.append, 100)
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
        for k in range(count - 1):
            response = spawn.call(SpawnPart.Request(
                part_type='notched_block', pose=Pose(position=Point(x=0.1 - 0.12 * k, y=0.0)),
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
        assert len(fed) >= 2, [(e.instance_id, e.reason.message) for e in events]
        normal = _target_normal('notched_block')
        for event in fed:
            truth = last_truth[event.instance_id].pose.orientation
            rotation = quaternion_to_matrix([truth.x, truth.y, truth.z, truth.w])
            angle = np.degrees(np.arccos(np.clip((rotation.T @ DOWN) @ normal, -1, 1)))
            assert angle < 3.0, (event.instance_id, angle)
            assert event.final_pose_id == event.target_pose_id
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
