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
In lockstep the world waits for a stalled executor (the whole cell, separate processes).

The executor's process is frozen (SIGSTOP) for 1.5 s of wall time while its approach to a part
is in flight. Running free, the sim would step on without it (at several times real time: the
motion's goal check then fails, "joints stopped ... from the target", as CI once saw under
load). In lockstep the sim's clock must stand within one state period of where it was frozen,
and the part is fed with its one grasp and no failed attempt.
"""

import os
import signal
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from pivot_bringup.cell_launcher import Cell
from pivot_msgs.msg import ExecutorState, FeederEvent, Status
from pivot_msgs.srv import FeederControl, SpawnPart
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import matrix_to_quaternion, rest_rotation
from pivot_planner.ros_support import default_parts_dir

pytestmark = [pytest.mark.integration, pytest.mark.slow]

WALL_LIMIT = 180.0
FROZEN = 1.5          # [s of wall time] under the sim's lockstep_timeout (2 s)
STATE_PERIOD = 0.02   # [s of sim time] the sim's state_rate is 50 Hz


def test_the_world_waits_for_a_frozen_executor(tmp_path):
    log_dir = tmp_path / 'logs'
    cell = Cell('/frozen', str(log_dir), lockstep=True,
                sim=['seed:=5', 'belt_speed:=0.0', 'drop_height:=0.005'])
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('frozen_test', namespace='/frozen', context=context)
    events, sim_time, approach = [], [0.0], threading.Event()

    def on_state(message):
        if message.phase == ExecutorState.APPROACH and message.active_instance_id:
            approach.set()

    def on_clock(message):
        sim_time[0] = message.clock.sec + message.clock.nanosec * 1e-9

    node.create_subscription(FeederEvent, 'feeder_events', events.append, 10)
    node.create_subscription(ExecutorState, 'executor_state', on_state, 10)
    node.create_subscription(Clock, cell.clock_topic, on_clock, 10)
    spinner_executor = SingleThreadedExecutor(context=context)
    spinner_executor.add_node(node)
    spinner = threading.Thread(target=spinner_executor.spin, daemon=True)
    spinner.start()
    executor_pid = cell.processes['executor'].pid
    try:
        spawn = node.create_client(SpawnPart, 'spawn_part')
        control = node.create_client(FeederControl, 'feeder_control')
        for client in (spawn, control):
            assert client.wait_for_service(timeout_sec=90)
        parts_dir = default_parts_dir()
        part = load_library_part(read_definition(os.path.join(parts_dir, 'notched_block.yaml'),
                                                 parts_dir))
        x, y, z, w = matrix_to_quaternion(rest_rotation(part.poses[2].normal))
        response = spawn.call(SpawnPart.Request(
            part_type='notched_block',
            pose=Pose(position=Point(x=0.5, y=0.0),
                      orientation=Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)))),
                              timeout_sec=30)
        assert response.status.code == Status.SUCCESS, response.status.message
        assert control.call(FeederControl.Request(command=FeederControl.Request.START),
                            timeout_sec=30).feeding
        assert approach.wait(timeout=WALL_LIMIT), 'the part was never approached'
        os.kill(executor_pid, signal.SIGSTOP)
        try:
            time.sleep(0.2)                  # what was in flight lands
            frozen_at = sim_time[0]
            time.sleep(FROZEN - 0.2)
            moved = sim_time[0] - frozen_at
        finally:
            os.kill(executor_pid, signal.SIGCONT)
        deadline = time.monotonic() + WALL_LIMIT
        while not events and time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        spinner_executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=context)
        cell.close()
    assert moved <= STATE_PERIOD + 1e-6, f'the sim ran {moved:.3f} s on without the executor'
    assert [e.instance_id for e in events] == [response.instance_id]
    assert events[0].outcome == FeederEvent.FED, events[0].reason.message
    assert events[0].grasps == 1
    log = (log_dir / 'executor.log').read_text()
    assert 'motion failed' not in log and 'attempt' not in log, log
