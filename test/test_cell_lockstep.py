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
The sim's lockstep mode in the whole cell (separate processes over DDS).

The world waits for a stalled executor: the executor's process is frozen (SIGSTOP) for 1.5 s of
wall time while its approach to a part is in flight. Running free, the sim steps on without it
(it ran 5.2 s on: the motion's goal check then fails, "joints stopped ... from the target", as
CI once saw under load). In lockstep the sim's clock must stand within one state period of where
it was frozen, and the part is fed with its one grasp and no failed attempt.

A seed reproduces a run: two cells started alike, whose worlds wait for every node to be there
(lockstep_wait_for), with the parts dropped at set sim times by the test (itself a lockstep
participant), give each part the same outcome, grasps, final pose, duration and end time.
"""

import os
import signal
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest
from rosgraph_msgs.msg import Clock

from pivot_bringup.cell_launcher import Cell
from pivot_msgs.msg import ExecutorState, FeederEvent, LockstepAck, PartStateArray, Status
from pivot_msgs.srv import FeederControl, SpawnPart
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import matrix_to_quaternion, rest_rotation
from pivot_planner.ros_support import default_parts_dir
from spinning_node import FEEDER_EVENTS_QOS, spinning_node

pytestmark = [pytest.mark.integration, pytest.mark.slow]

WALL_LIMIT = 180.0
FROZEN = 1.5          # [s of wall time] under the sim's lockstep_timeout (2 s)
STATE_PERIOD = 0.02   # [s of sim time] the sim's state_rate is 50 Hz


def test_the_world_waits_for_a_frozen_executor(tmp_path):
    log_dir = tmp_path / 'logs'
    cell = Cell('/frozen', str(log_dir), lockstep=True,
                sim=['seed:=5', 'belt_speed:=0.0', 'drop_height:=0.005'])
    try:
        moved, response, events = _freeze_during_the_approach(cell)
    finally:
        cell.close()
    assert moved <= STATE_PERIOD + 1e-6, f'the sim ran {moved:.3f} s on without the executor'
    assert [e.instance_id for e in events] == [response.instance_id]
    assert events[0].outcome == FeederEvent.FED, events[0].reason.message
    assert events[0].grasps == 1
    log = (log_dir / 'executor.log').read_text()
    assert 'motion failed' not in log and 'attempt' not in log, log


def _freeze_during_the_approach(cell):
    """
    Drop a part in the pick zone, feed it, freeze the executor while it approaches.

    Return the sim time that passed while it was frozen, the spawn response and the events.
    """
    with spinning_node('frozen_test', '/frozen') as node:
        return _fed_with_a_freeze(node, cell)


def _fed_with_a_freeze(node, cell):
    """Run the part (see _freeze_during_the_approach) with the test's ``node``."""
    events, sim_time, approach = [], [0.0], threading.Event()

    def on_state(message):
        if message.phase == ExecutorState.APPROACH and message.active_instance_id:
            approach.set()

    def on_clock(message):
        sim_time[0] = message.clock.sec + message.clock.nanosec * 1e-9

    node.create_subscription(FeederEvent, 'feeder_events', events.append, FEEDER_EVENTS_QOS)
    node.create_subscription(ExecutorState, 'executor_state', on_state, 10)
    node.create_subscription(Clock, cell.clock_topic, on_clock, 10)
    executor_pid = cell.processes['executor'].pid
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
    return moved, response, events


SEED = 11
DROPS = ((0.5, 'notched_block'), (2.0, 'chamfered_block'), (3.5, 'notched_block'),
         (5.0, 'motor_cover'))        # [s of sim time] from the world's start, part type


class ScheduledDrops:
    """A lockstep participant that drops the parts at their sim times."""

    def __init__(self, node):
        self.node = node
        self.spawn = node.create_client(SpawnPart, 'spawn_part')
        self.ack = node.create_publisher(LockstepAck, 'lockstep_ack', 10)
        self.lock = threading.Lock()
        self.drops = list(DROPS)
        self.pending = None        # the spawn call in flight
        self.spawned = []          # instance ids, in the order of the drops
        self.errors = []
        self.stamp = None          # the newest state's
        node.create_subscription(PartStateArray, 'part_states', self._on_state, 10)

    def _on_state(self, message):
        """Drop a part that is due before acknowledging the state (the world waits)."""
        with self.lock:
            self.stamp = message.header.stamp
            if self.pending is not None:
                return
            if self.drops and self.stamp.sec + self.stamp.nanosec * 1e-9 >= \
                    self.drops[0][0] - 1e-9:
                _, part_type = self.drops.pop(0)
                self.pending = self.spawn.call_async(SpawnPart.Request(
                    part_type=part_type, random_orientation=True,
                    pose=Pose(position=Point(x=0.25, y=0.0))))
                self.pending.add_done_callback(self._on_spawned)
                return
            self._acknowledge()

    def _on_spawned(self, future):
        with self.lock:
            response = future.result()
            if response.status.code == Status.SUCCESS:
                self.spawned.append(response.instance_id)
            else:
                self.errors.append(response.status.message)
            self.pending = None
            self._acknowledge()

    def _acknowledge(self):
        if not self.spawn.service_is_ready():   # it joins once it can drop the parts
            return
        ack = LockstepAck(participant=self.node.get_fully_qualified_name())
        ack.header.stamp = self.stamp
        self.ack.publish(ack)


def _seeded_run(log_dir):
    """Run the seeded stream in a new cell; return its events in the order of the drops."""
    with spinning_node('repeat_test', '/repeat') as node:
        events = {}
        node.create_subscription(FeederEvent, 'feeder_events',
                                 lambda e: events.setdefault(e.instance_id, e), FEEDER_EVENTS_QOS)
        drops = ScheduledDrops(node)
        # The world's first state waits until the camera, the executor and this test are there.
        everyone = '[/repeat/pose_sensor,/repeat/executor,/repeat/repeat_test]'
        cell = Cell('/repeat', log_dir, lockstep=True,
                    sim=[f'seed:={SEED}', f'lockstep_wait_for:={everyone}'],
                    sensor=[f'seed:={SEED}', 'position_sigma:=0.001', 'yaw_sigma:=0.01'],
                    executor=['feeding:=true', 'plan_cache_time:=0.0'])
        try:
            deadline = time.monotonic() + WALL_LIMIT
            while time.monotonic() < deadline:
                with drops.lock:
                    spawned = list(drops.spawned)
                if drops.errors or (len(spawned) == len(DROPS) and
                                    all(i in events for i in spawned)):
                    break
                time.sleep(0.5)
        finally:
            cell.close()
    assert not drops.errors, drops.errors
    assert len(spawned) == len(DROPS) and all(i in events for i in spawned), \
        f'not every part ended: spawned {spawned}, ended {sorted(events)}; ' \
        f'the executor logged: {_outcome_lines(log_dir)}'
    return [events[i] for i in spawned]


def _outcome_lines(log_dir):
    """Return the executor's log lines that name a part or a fault, for a failure's message."""
    try:
        with open(os.path.join(log_dir, 'executor.log'), encoding='utf-8') as stream:
            return [line.strip() for line in stream if ' part ' in line or 'FAULT' in line]
    except OSError as error:
        return [f'no executor log: {error}']


def test_a_seed_reproduces_a_lockstep_run_part_by_part(tmp_path):
    runs = [_seeded_run(str(tmp_path / f'run{k}')) for k in range(2)]

    def summary(events):
        return [(e.part_type, e.outcome, e.reason.message, e.grasps, e.final_pose_id,
                 round(e.duration, 6), e.header.stamp.sec, e.header.stamp.nanosec)
                for e in events]
    first, second = (summary(events) for events in runs)
    assert [e.outcome for e in runs[0]].count(FeederEvent.FED) >= 3, first
    assert second == first
