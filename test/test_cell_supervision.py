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
The line supervisor's handles on one running cell.

They run in order on one cell start (starts are slow): the executor's state while idle, a cancelled
feed_part goal, a non-default target pose set with `pivot-feeder-ctl target` on an executor that
may not plan capturing grasps, STOP, `pivot-feeder-ctl reset` (RESET_STATISTICS), a part that
leaves the pick zone unhandled, and reset_world.

Independent truth: the notched block's opposite caps, poses 0 and 1, have no single pivot grasp
(their normals are anti-parallel: a = s x f = 0), so without capturing grasps the plan for a part
resting on pose 0 to pose 1 has exactly two (with them, one); the fed pose and yaw are checked on
the sim's ground truth; the statistics against the events this test saw.
"""

import os
import subprocess
import threading
import time

from action_msgs.msg import GoalStatus
from geometry_msgs.msg import Point, Pose, Quaternion
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from pivot_bringup.cell_launcher import Cell, cell_clock_topic, executable
from pivot_bringup.demo import fed_pose_errors
from pivot_msgs.action import FeedPart
from pivot_msgs.msg import ExecutorState, FeederEvent, PartDetectionArray, PartStateArray, Status
from pivot_msgs.srv import GetStatistics, RemovePart, ResetWorld, SpawnPart
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import matrix_to_quaternion, rest_rotation
from pivot_planner.ros_support import default_parts_dir

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/supervision'
TIMEOUT = 240.0         # [s of wall time] for a part to be fed on the loaded machine
TARGET_POSE, TARGET_YAW = 3, 0.5    # not the notched block's default (pose 0, yaw 0)
# The start of the parts fed to it: pose 2 -> 0 -> 3 are two pivot grasps without capturing
# ones (pose 0 would be one: its class is {0, 1}, pose 1 had been the target before symmetry).
START_POSE = 2


class Line:
    """The cell, a listener of its topics and clients of its services, spun in the background."""

    def __init__(self, log_dir):
        # The belt stands still (feeding is off, and the parts are dropped in the pick zone);
        # parts dropped from 5 mm land on the pose they are released on.
        self.cell = Cell(NAMESPACE, log_dir, sim=['seed:=5', 'belt_speed:=0.0',
                                                  'drop_height:=0.005'],
                         executor=['allow_capturing:=false'])
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('supervision_test', namespace=NAMESPACE,
                                      context=self.context)
        self.lock = threading.Lock()
        self.detections, self.truth, self.events, self.states = {}, {}, [], []
        self.sim_time = 0.0
        self.node.create_subscription(PartDetectionArray, 'part_detections',
                                      self._on_detections, 10)
        self.node.create_subscription(PartStateArray, 'part_states', self._on_truth, 10)
        self.node.create_subscription(FeederEvent, 'feeder_events',
                                      self._on_event, FEEDER_EVENTS_QOS)
        self.node.create_subscription(ExecutorState, 'executor_state', self._on_state, 50)
        self.node.create_subscription(Clock, cell_clock_topic(NAMESPACE), self._on_clock, 10)
        self.spawn = self.node.create_client(SpawnPart, 'spawn_part')
        self.remove = self.node.create_client(RemovePart, 'remove_part')
        self.reset_world = self.node.create_client(ResetWorld, 'reset_world')
        self.statistics = self.node.create_client(GetStatistics, 'get_statistics')
        self.feed_part = ActionClient(self.node, FeedPart, 'feed_part')
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        parts_dir = default_parts_dir()
        self.parts_dir = parts_dir
        self.part = load_library_part(read_definition(
            os.path.join(parts_dir, 'notched_block.yaml'), parts_dir))
        for client in (self.spawn, self.remove, self.reset_world, self.statistics):
            assert client.wait_for_service(timeout_sec=120), client.srv_name
        assert self.feed_part.wait_for_server(timeout_sec=120)

    def _on_detections(self, message):
        with self.lock:
            self.detections.update({d.instance_id: d for d in message.detections})

    def _on_truth(self, message):
        with self.lock:
            self.truth.update({s.instance_id: s for s in message.parts})

    def _on_event(self, message):
        with self.lock:
            self.events.append(message)

    def _on_state(self, message):
        with self.lock:
            self.states.append(message)
            del self.states[:-2000]

    def _on_clock(self, message):
        self.sim_time = message.clock.sec + message.clock.nanosec * 1e-9

    def ctl(self, *arguments):
        result = subprocess.run([executable('pivot_executor', 'pivot-feeder-ctl'),
                                 '--namespace', NAMESPACE, *arguments], capture_output=True,
                                text=True, timeout=180)
        assert result.returncode == 0, result.stderr
        return result.stdout.strip()

    def drop(self, pose_id, x=0.5, y=0.0):
        """
        Drop a notched block resting on ``pose_id`` in the pick zone.

        Return its id once the camera sees it at rest on that pose.
        """
        qx, qy, qz, qw = matrix_to_quaternion(rest_rotation(self.part.poses[pose_id].normal))
        response = self.spawn.call(SpawnPart.Request(
            part_type='notched_block', pose=Pose(
                position=Point(x=x, y=y),
                orientation=Quaternion(x=float(qx), y=float(qy), z=float(qz), w=float(qw))),
            random_orientation=False), timeout_sec=30)
        assert response.status.code == Status.SUCCESS, response.status.message
        instance = response.instance_id
        self.wait(lambda: self.detections.get(instance) is not None and
                  self.detections[instance].stable_pose_id == pose_id, 120.0,
                  f'part {instance} seen at rest on pose {pose_id}')
        return instance

    def wait(self, predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            # Not under the lock: a predicate may call a service, whose answer the spinning
            # thread delivers (and the subscriptions' callbacks take the lock).
            if predicate():
                return
            time.sleep(0.05)
        raise AssertionError(f'timed out waiting for {what}')

    def wait_sim(self, seconds):
        """Let ``seconds`` of the cell's sim time pass."""
        end = self.sim_time + seconds
        self.wait(lambda: self.sim_time >= end, 120.0, f'{seconds} s of sim time')

    def event_of(self, instance):
        with self.lock:
            events = [e for e in self.events if e.instance_id == instance]
        assert len(events) <= 1, f'part {instance} has {len(events)} events'
        return events[0] if events else None

    def stats(self):
        response = self.statistics.call(GetStatistics.Request(), timeout_sec=30)
        assert response.status.code == Status.SUCCESS
        return response.statistics

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.cell.close()


@pytest.fixture(scope='module')
def line(tmp_path_factory):
    line = Line(str(tmp_path_factory.mktemp('logs')))
    yield line
    line.close()


def test_an_idle_executor_reports_idle_and_a_goal_can_be_cancelled(line):
    line.wait(lambda: len(line.states) >= 10, 120.0, 'executor_state')
    with line.lock:
        recent = line.states[-5:]
    assert recent and all(s.phase == ExecutorState.IDLE and not s.feeding and
                          s.active_instance_id == 0 for s in recent), recent
    # A goal for a part that is not (yet) in the cell waits up to rest_timeout (6 s of sim
    # time) for it; cancelled at once it ends cancelled, not aborted by that timeout.
    begin = line.sim_time
    sent = line.feed_part.send_goal_async(FeedPart.Goal(
        instance_id=777, part_type='notched_block', target_pose_id=0, target_yaw=0.0))
    line.wait(sent.done, 60.0, 'the goal accepted')
    handle = sent.result()
    assert handle.accepted
    cancel = handle.cancel_goal_async()
    line.wait(cancel.done, 60.0, 'the cancel answered')
    assert len(cancel.result().goals_canceling) == 1
    result = handle.get_result_async()
    line.wait(result.done, 60.0, 'the cancelled goal\'s result')
    assert result.result().status == GoalStatus.STATUS_CANCELED
    assert result.result().result.status.code == Status.CANCELLED
    assert line.sim_time - begin < 6.0


def test_a_non_default_target_without_capturing_grasps_is_planned_in_two_pivots(line):
    assert line.ctl('target', 'notched_block', str(TARGET_POSE), '--yaw', str(TARGET_YAW)) == \
        f'notched_block: fed into stable pose {TARGET_POSE}, yaw {TARGET_YAW:g} rad'
    instance = line.drop(START_POSE)
    assert line.ctl('start') == 'feeding: on'
    line.wait(lambda: line.event_of(instance) is not None, TIMEOUT, f'part {instance} fed')
    event = line.event_of(instance)
    assert event.outcome == FeederEvent.FED, event.reason.message
    # Two pivot grasps planned (at least two made: an off-plan landing is recovered from).
    assert event.target_pose_id == TARGET_POSE and event.grasps >= 2
    line.first_grasps = event.grasps
    with line.lock:
        truth = dict(line.truth)
        states = list(line.states)
    errors = fed_pose_errors(line.parts_dir, [event], truth, {'notched_block': TARGET_YAW})
    assert errors[instance].tilt < 3.0 and errors[instance].yaw < 5.0, errors
    # executor_state followed the part: feeding, that part active, its plan of two steps
    # (with capturing grasps it would be one).
    active = [s for s in states if s.active_instance_id == instance]
    assert active and all(s.feeding for s in active)
    assert 2 in {s.total_steps for s in active}
    assert not {s.total_steps for s in active} - {0, 2}, {s.total_steps for s in active}
    assert {ExecutorState.GRASP, ExecutorState.PLACE} <= {s.phase for s in active}


def test_stop_leaves_a_part_waiting_and_reset_keeps_only_open_parts(line):
    assert line.ctl('stop') == 'feeding: off'
    waiting = line.drop(0)
    line.wait_sim(4.0)
    assert line.event_of(waiting) is None, 'a part fed after STOP'
    with line.lock:
        recent = line.states[-5:]
    assert all(s.phase == ExecutorState.IDLE and not s.feeding for s in recent), recent
    before = line.stats()
    assert (before.arrived, before.fed, before.recirculated, before.failed) == (2, 1, 0, 0)
    assert before.grasps == line.first_grasps
    # RESET_STATISTICS forgets the parts that have their outcome, keeps the waiting one.
    assert line.ctl('reset') == 'feeding: off'
    after = line.stats()
    assert (after.arrived, after.fed, after.recirculated, after.failed, after.grasps) == \
        (1, 0, 0, 0, 0)
    assert after.parts_per_minute == 0.0


def test_a_part_gone_from_view_passed_the_pick_zone_unfed(line):
    waiting = max(line.detections)
    assert line.event_of(waiting) is None
    response = line.remove.call(RemovePart.Request(instance_id=waiting), timeout_sec=30)
    assert response.status.code == Status.SUCCESS
    # Unseen for 3 s of sim time: it left the cell on the belt, with its one outcome.
    line.wait(lambda: line.event_of(waiting) is not None, 120.0, 'the vanished part\'s event')
    event = line.event_of(waiting)
    assert event.outcome == FeederEvent.RECIRCULATED
    assert event.reason.code == Status.NO_DETECTION
    assert event.reason.message == 'passed the pick zone unfed'
    stats = line.stats()
    assert (stats.arrived, stats.recirculated) == (1, 1)
    assert list(stats.recirculation_reasons) == ['passed the pick zone unfed']


def test_reset_world_ends_the_old_world_s_parts_and_a_new_one_is_fed(line):
    # A part waits (feeding is off) when the world restarts: sim time from 0, no parts. The
    # waiting part is gone with the old world and ends recirculated at once (not when the
    # new world's time passes the old one's); a part of the new world gets an id of its own
    # and is fed like any other.
    waiting = line.drop(0)
    line.wait(lambda: line.stats().arrived == 2, 60.0, 'the waiting part arrived')
    old_ids = set(line.detections)
    response = line.reset_world.call(ResetWorld.Request(seed=9), timeout_sec=30)
    assert response.status.code == Status.SUCCESS
    line.wait(lambda: line.sim_time < 5.0, 60.0, 'sim time restarted')
    line.wait(lambda: line.event_of(waiting) is not None, 60.0, 'the old world\'s part ended')
    event = line.event_of(waiting)
    assert event.outcome == FeederEvent.RECIRCULATED and event.grasps == 0
    assert event.reason.code == Status.NO_DETECTION
    assert event.reason.message.startswith('world reset'), event.reason.message
    assert line.sim_time < 5.0
    with line.lock:
        line.detections.clear()
    instance = line.drop(START_POSE)
    assert instance not in old_ids     # ids are unique across worlds (a new run id)
    assert line.ctl('start') == 'feeding: on'
    line.wait(lambda: line.event_of(instance) is not None, TIMEOUT, f'the new part {instance}')
    event = line.event_of(instance)
    assert event.outcome == FeederEvent.FED, event.reason.message
    assert event.target_pose_id == TARGET_POSE and event.grasps >= 2
    stats = line.stats()
    assert (stats.arrived, stats.fed, stats.recirculated) == (3, 1, 2)


def test_a_part_hemmed_in_by_neighbours_is_recirculated_as_jaws_blocked(line):
    # A block resting on its cap with four more around it, 8 mm away along both of its
    # horizontal axes. Any pivot grasp from the cap turns about one of those axes (the side
    # faces' normals lie in the cap's plane, a = s x f), and the jaws open 12 mm beyond the
    # contacts on either side: a finger would come down on a neighbour. The executor must
    # recirculate the block as JAWS_BLOCKED before lowering the jaws (no grasp counted).
    assert line.ctl('stop') == 'feeding: off'
    line.wait_sim(1.0)
    centre = line.drop(0)
    rotation = rest_rotation(line.part.poses[0].normal)
    extent = line.part.model.vertices.max(axis=0) - line.part.model.vertices.min(axis=0)
    gap = 0.008
    neighbours = []
    for axis in (0, 1):
        assert abs(rotation[2, axis]) < 1e-9      # a horizontal axis of the resting block
        for side in (1.0, -1.0):
            offset = side * (extent[axis] + gap) * rotation[:, axis]
            neighbours.append(line.drop(0, x=0.5 + offset[0], y=offset[1]))
    assert min(neighbours) > centre
    assert line.ctl('start') == 'feeding: on'
    line.wait(lambda: line.event_of(centre) is not None, TIMEOUT, 'the hemmed-in part\'s event')
    assert line.ctl('stop') == 'feeding: off'
    event = line.event_of(centre)
    assert event.outcome == FeederEvent.RECIRCULATED
    assert event.reason.code == Status.JAWS_BLOCKED, event.reason.message
    blocker = int(event.reason.message.split()[1])
    assert blocker in neighbours and 'where the open jaws would go' in event.reason.message
    assert event.grasps == 0
