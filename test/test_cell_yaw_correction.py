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
Yaw correction in the whole cell (the real nodes as separate processes over DDS).

The part is a user's own, a thin plate (60 x 40 x 10 mm) from its own parts directory: dropped into
the pick zone lying flat, in its target pose but 69 deg off the target yaw, it is picked by a
transfer grasp (axis at the cell's least axis height, above the pads' reach: a transfer through the
COG would put the 12 mm pads into the belt), turned and set down. Once that transfer is under way
the line supervisor moves the target yaw by 34 deg, so the camera finds the set-down off the new
yaw: the executor corrects it with a second transfer instead of counting a failed attempt, and the
plate is fed at the new yaw.
"""

import math
import os
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from scipy.spatial.transform import Rotation
import trimesh

from pivot_bringup.cell_launcher import Cell
from pivot_msgs.msg import ExecutorState, FeederEvent, PartStateArray, Status
from pivot_msgs.srv import FeederControl, SetTargetPose, SpawnPart
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import quaternion_to_matrix, rest_rotation, \
    yaw_about_vertical

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = [pytest.mark.integration, pytest.mark.slow]

WALL_LIMIT = 300.0
YAW_TOLERANCE = 0.05     # [rad] the executor's, tighter than its default
START_YAW, FIRST_YAW, SECOND_YAW = 1.2, 0.0, 0.6   # [rad]


def _plate_library(directory):
    """Make a parts directory with the plate only; return it and the plate's flat pose."""
    os.makedirs(directory)
    trimesh.creation.box([60.0, 40.0, 10.0]).export(os.path.join(directory, 'plate.stl'))
    definition_file = os.path.join(directory, 'plate.yaml')

    def write(target):
        with open(definition_file, 'w') as stream:
            stream.write('mesh: plate.stl\nunits: 0.001\nmu: 0.6\ndensity: 1100.0\n'
                         f'default_target_pose: {target}\ndefault_target_yaw: {FIRST_YAW}\n')
    write(0)
    part = load_library_part(read_definition(definition_file, directory))
    flat = min(part.poses, key=lambda p: p.com_height)
    write(flat.id)
    return directory, flat


def test_a_part_off_the_target_yaw_is_turned_by_transfers_and_fed(tmp_path):
    parts_dir, flat = _plate_library(str(tmp_path / 'parts'))
    library = [f'parts_dir:={parts_dir}']
    log_dir = tmp_path / 'logs'
    cell = Cell('/yaw_fix', str(log_dir), planner=library, sensor=library,
                # The belt runs only as the executor commands it: at the sim's initial
                # speed it could carry the plate off before the executor's belt commands
                # reach the sim (on a loaded machine, seen once).
                sim=library + ['drop_height:=0.003', 'belt_speed:=0.0'],
                executor=library + [f'yaw_tolerance:={YAW_TOLERANCE}'])
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('yaw_fix_test', namespace='/yaw_fix', context=context)
    events, truth, under_way = [], {}, threading.Event()

    def on_state(message):
        # The jaws approach: the transfer's motion is planned for the target of the moment.
        if message.phase == ExecutorState.APPROACH and message.active_instance_id:
            under_way.set()

    def on_truth(message):
        for state in message.parts:
            truth[state.instance_id] = state.pose

    node.create_subscription(FeederEvent, 'feeder_events', events.append, FEEDER_EVENTS_QOS)
    node.create_subscription(ExecutorState, 'executor_state', on_state, 10)
    node.create_subscription(PartStateArray, 'part_states', on_truth, 10)
    spinner_executor = SingleThreadedExecutor(context=context)
    spinner_executor.add_node(node)
    spinner = threading.Thread(target=spinner_executor.spin, daemon=True)
    spinner.start()
    try:
        spawn = node.create_client(SpawnPart, 'spawn_part')
        control = node.create_client(FeederControl, 'feeder_control')
        target = node.create_client(SetTargetPose, 'set_target_pose')
        for client in (spawn, control, target):
            assert client.wait_for_service(timeout_sec=90)
        x, y, z, w = Rotation.from_matrix(rest_rotation(flat.normal, START_YAW)).as_quat()
        response = spawn.call(SpawnPart.Request(
            part_type='plate', pose=Pose(position=Point(x=0.5, y=0.0),
                                         orientation=Quaternion(x=x, y=y, z=z, w=w))),
                              timeout_sec=30)
        assert response.status.code == Status.SUCCESS, response.status.message
        plate = response.instance_id
        assert control.call(FeederControl.Request(command=FeederControl.Request.START),
                            timeout_sec=30).feeding
        deadline = time.monotonic() + WALL_LIMIT
        assert under_way.wait(timeout=WALL_LIMIT), 'the plate was never approached'
        # The first transfer's motion is under way for FIRST_YAW: move the target.
        answer = target.call(SetTargetPose.Request(part_type='plate', target_pose_id=flat.id,
                                                   target_yaw=SECOND_YAW), timeout_sec=30)
        assert answer.status.code == Status.SUCCESS, answer.status.message
        while not events and time.monotonic() < deadline:
            time.sleep(0.5)
        assert [e.instance_id for e in events] == [plate]
        event = events[0]
        assert event.outcome == FeederEvent.FED, event.reason.message
        assert event.grasps == 2      # the transfer to FIRST_YAW and the yaw correction
        assert event.final_pose_id == flat.id
        pose = truth[plate].orientation
        rotation = quaternion_to_matrix([pose.x, pose.y, pose.z, pose.w])
        down = rotation.T @ np.array([0.0, 0.0, -1.0])
        assert math.degrees(math.acos(np.clip(down @ flat.normal, -1, 1))) < 2.0
        error = math.remainder(yaw_about_vertical(rotation, flat.normal) - SECOND_YAW,
                               2 * math.pi)
        assert abs(error) < YAW_TOLERANCE, math.degrees(error)
    finally:
        spinner_executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=context)
        cell.close()
    log = (log_dir / 'executor.log').read_text()
    assert 'deg off the target yaw; turning it by a transfer (yaw correction 1)' in log, log
    assert 'attempt' not in log, 'the correction counted as a failed attempt'
