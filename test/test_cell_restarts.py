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
A cell (sim, sensor, executor; no planner) through restarts of its other processes.

- the pose sensor killed and restarted: the belt holds while the camera is silent and moves
  again when detections return (it once ran on, and parts passed the belt end unseen);
- the world reset (as a restarted sim does): the executor closes the open job with that
  reason, and the new world's parts get new ids; a part the executor has not yet seen gets
  its outcome from the sim's removed_parts event;
- the sim killed and restarted: a part of the lost world that no other process had seen gets
  its outcome from the restarted sim (its world journal).
"""

import threading
import time

from geometry_msgs.msg import Point, Pose
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from pivot_bringup.cell_launcher import Cell, cell_clock_topic
from pivot_msgs.msg import ExecutorState, FeederEvent, PartDetectionArray, PartStateArray, Status
from pivot_msgs.srv import RemovePart, ResetWorld, SpawnPart

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/restarts'
TIMEOUT = 90.0


class Watcher:
    """Ground truth, sim time and feeder events of the cell."""

    def __init__(self, context):
        self.node = rclpy.create_node('restart_watcher', namespace=NAMESPACE, context=context)
        self.states, self.events, self.phase, self.clock = {}, [], None, 0.0
        self.node.create_subscription(PartStateArray, 'part_states', self._on_states, 10)
        self.node.create_subscription(FeederEvent, 'feeder_events',
                                      self.events.append, FEEDER_EVENTS_QOS)
        self.node.create_subscription(ExecutorState, 'executor_state', self._on_state, 10)
        # The cell's own sim clock (every node of the cell has '/clock' remapped to it).
        self.node.create_subscription(Clock, cell_clock_topic(NAMESPACE), self._on_clock, 10)
        self.frames = []     # exposure stamps of the camera's frames [s of sim time]
        self.node.create_subscription(
            PartDetectionArray, 'part_detections',
            lambda m: self.frames.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9),
            10)

    def _on_states(self, message):
        self.states = {p.instance_id: p for p in message.parts}

    def _on_state(self, message):
        self.phase = message

    def _on_clock(self, message):
        self.clock = message.clock.sec + message.clock.nanosec * 1e-9

    def call(self, kind, name, **fields):
        client = self.node.create_client(kind, name)
        assert client.wait_for_service(timeout_sec=TIMEOUT)
        return client.call(kind.Request(**fields), timeout_sec=TIMEOUT)

    def x(self, instance_id):
        return self.states[instance_id].pose.position.x

    def wait(self, condition, what):
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            assert time.monotonic() < deadline, what
            time.sleep(0.05)

    def wait_sim(self, seconds):
        target = self.clock + seconds
        self.wait(lambda: self.clock >= target, f'sim time did not reach {target}')


@pytest.fixture(scope='module')
def cell(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp('restarts')
    # At real time, so that the sensor's restart takes little sim time; rest_timeout long, so
    # that a job without a planner stays open until the world is reset.
    cell = Cell(NAMESPACE, str(log_dir), roles=('sim', 'sensor', 'executor'),
                sim=['real_time_factor:=1.0', 'belt_speed:=0.0'],
                executor=['feeding:=true', 'rest_timeout:=60.0', 'belt_speed:=0.1'])
    context = rclpy.Context()
    rclpy.init(context=context)
    watcher = Watcher(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher.node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    yield cell, watcher, log_dir
    executor.shutdown()
    spinner.join(timeout=10)
    watcher.node.destroy_node()
    rclpy.shutdown(context=context)
    cell.close()


def test_the_belt_holds_while_the_camera_is_down(cell):
    cell, watcher, log_dir = cell
    # Upstream of the camera's view (x from 0.2): the belt carries it while feeding.
    part = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                        pose=Pose(position=Point(x=-0.25, y=0.0)),
                        random_orientation=True).instance_id
    watcher.wait(lambda: part in watcher.states, 'the part never appeared')
    start = watcher.x(part)
    watcher.wait(lambda: watcher.x(part) > start + 0.03, 'the belt did not run')
    cell.stop('sensor')
    watcher.wait_sim(1.5)     # camera_timeout 1 s: held by now
    held = watcher.x(part)
    watcher.wait_sim(2.0)
    assert abs(watcher.x(part) - held) < 0.002, 'the belt ran on while the camera was down'
    cell.start('sensor', 'pose_sensor_sim', 'pose_sensor',
               ['fov_x_min:=0.2', 'fov_x_max:=1.0', 'fov_y_min:=-0.65', 'fov_y_max:=0.12',
                'use_sim_time:=true'])
    watcher.wait(lambda: watcher.x(part) > held + 0.03, 'the belt did not resume')
    log = (log_dir / 'executor.log').read_text()
    assert 'the belt holds' in log and 'the belt resumes' in log
    assert watcher.call(RemovePart,
                        'remove_part', instance_id=part).status.code == Status.SUCCESS


def test_a_reset_world_closes_the_open_job_with_the_reason(cell):
    cell, watcher, _ = cell
    # Into the pick zone: the executor takes it on and waits for a planner (there is none).
    part = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                        pose=Pose(position=Point(x=0.5, y=0.0)),
                        random_orientation=True).instance_id
    watcher.wait(lambda: watcher.phase is not None and
                 watcher.phase.active_instance_id == part, 'the part was not taken on')
    before = watcher.clock
    assert watcher.call(ResetWorld, 'reset_world', seed=2).status.code == Status.SUCCESS
    # The camera goes on in the new world's time at once (it once waited until the new
    # clock reached the old one's, with its frames queued at the old world's times).
    reset_at = time.monotonic()
    watcher.wait(lambda: watcher.frames and watcher.frames[-1] < before - 1.0,
                 'no camera frame of the new world')
    assert time.monotonic() - reset_at < min(5.0, before / 2), 'the camera stalled'
    watcher.wait(lambda: any(e.instance_id == part for e in watcher.events),
                 'no event for the part of the old world')
    event = next(e for e in watcher.events if e.instance_id == part)
    assert event.outcome == FeederEvent.RECIRCULATED and 'world reset' in event.reason.message
    # The new world's part has a new id, and is taken on as the old one was.
    new = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                       pose=Pose(position=Point(x=0.5, y=0.0)),
                       random_orientation=True).instance_id
    assert new != part
    watcher.wait(lambda: watcher.phase.active_instance_id == new, 'the new part was not taken on')


def _unseen_part(watcher):
    """
    Spawn a part the executor has not seen; return its id.

    At the belt's upstream end (x = -0.3), far from the camera (its view starts at x = 0.2).
    Dropped beyond the end, at -0.45, it fell off the belt.
    """
    watcher.wait(lambda: watcher.phase is not None and
                 watcher.node.count_subscribers(f'{NAMESPACE}/removed_parts') > 0,
                 'the executor is not up')
    part = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                        pose=Pose(position=Point(x=-0.25, y=0.0)),
                        random_orientation=True).instance_id
    watcher.wait(lambda: part in watcher.states, 'the part never appeared')
    assert watcher.x(part) < 0.1
    return part


def test_a_reset_world_gives_each_unseen_part_its_outcome(cell):
    cell, watcher, _ = cell
    # The executor has not seen it when the world is reset, and the sim's event is all it
    # gets (it once had none).
    part = _unseen_part(watcher)
    assert watcher.call(ResetWorld, 'reset_world', seed=3).status.code == Status.SUCCESS
    watcher.wait(lambda: any(e.instance_id == part for e in watcher.events),
                 'no event for the unseen part of the old world')
    events = [e for e in watcher.events if e.instance_id == part]
    assert len(events) == 1
    assert events[0].outcome == FeederEvent.RECIRCULATED
    assert 'world reset' in events[0].reason.message


def test_a_killed_sim_gives_each_part_of_its_lost_world_an_outcome(cell):
    cell, watcher, _ = cell
    # A part the camera has not seen when the sim is killed: only the sim knew of it; the
    # restarted sim reads its world journal and reports it (once lost).
    part = _unseen_part(watcher)
    cell.processes['sim'].kill()            # no clean-up: as a crash
    cell.processes['sim'].wait(timeout=20)
    cell.start('sim', parameters=['real_time_factor:=1.0', 'belt_speed:=0.0'])
    watcher.wait(lambda: any(e.instance_id == part for e in watcher.events),
                 'no event for the part of the killed sim\'s world')
    time.sleep(1.0)                         # no second one
    events = [e for e in watcher.events if e.instance_id == part]
    assert len(events) == 1 and events[0].outcome == FeederEvent.RECIRCULATED
    assert 'the sim restarted' in events[0].reason.message
