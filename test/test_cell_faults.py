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
The cell under faults and sharing: every part is still accounted for exactly once.

- two cells in separate namespaces share one planner, each feeding its own stream on its own
  sim clock, and each feeds every part;
- the planner process is killed while parts are being fed (with 20 % of the detections
  dropped): the waiting part is recirculated with PLANNER_UNAVAILABLE, and once the planner
  is back parts are fed again;
- a target pose with no plan at the planning friction: the parts dropped onto the poses
  without one are recirculated with that reason, the others fed;
- set-downs that the camera refuses after the arm has moved on to the next part.
"""

import os
import threading
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from pivot_bringup.cell_launcher import Cell
from pivot_bringup.supply import part_cog, supply_pitch
from pivot_msgs.msg import ExecutorState, FeederEvent, PartStateArray, Status
from pivot_msgs.srv import FeederControl, SetTargetPose, SpawnPart
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import matrix_to_quaternion, rest_rotation
from pivot_planner.ros_support import default_parts_dir

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = [pytest.mark.integration, pytest.mark.slow]

WALL_LIMIT = 300.0
DROP_X = -0.2       # [m] where the stream drops its parts on the belt


class Feeder:
    """
    Spawns a singulated stream of parts into one cell and collects its feeder events.

    The next part is dropped once every waiting part's COG has ridden the demo's pitch (twice
    the part's bounding radius plus JAW_ROOM) from the drop point: parts dropped closer can
    roll against each other, and the executor then rightly recirculates one as JAWS_BLOCKED.
    """

    def __init__(self, context, namespace, part_type, count, rest_on=None):
        """
        Create the stream's node, subscribed to the cell's feeder events and part states.

        ``rest_on``: the stable pose id each part in turn is dropped resting on (yaw 0; default:
        uniformly random orientations).
        """
        self.node = rclpy.create_node('stream', namespace=namespace, context=context)
        self.events = []
        self.node.create_subscription(FeederEvent, 'feeder_events',
                                      self.events.append, FEEDER_EVENTS_QOS)
        self.poses = {}         # instance id -> world <- part Pose, ground truth
        self.node.create_subscription(PartStateArray, 'part_states', self._on_states, 10)
        self.part_type, self.count, self.spawned = part_type, count, []
        parts_dir = default_parts_dir()
        self.part = load_library_part(read_definition(
            os.path.join(parts_dir, f'{part_type}.yaml'), parts_dir))
        assert rest_on is None or len(rest_on) == count
        self.rest_on = rest_on
        self.dropped_on = {}    # instance id -> the stable pose it was dropped resting on
        self.spawn = self.node.create_client(SpawnPart, 'spawn_part')
        self.control = self.node.create_client(FeederControl, 'feeder_control')
        self.target = self.node.create_client(SetTargetPose, 'set_target_pose')

    def start(self):
        assert self.spawn.wait_for_service(timeout_sec=60)
        assert self.control.wait_for_service(timeout_sec=60)
        self.control.call(FeederControl.Request(command=FeederControl.Request.START),
                          timeout_sec=30)

    def _on_states(self, message):
        for state in message.parts:
            self.poses[state.instance_id] = state.pose

    def centre(self, instance_id):
        """Return the world COG (3,) of a part from its last ground-truth pose, or None."""
        pose = self.poses.get(instance_id)
        return None if pose is None else part_cog(self.part, pose)

    def drop_point(self, open_parts):
        """Return where to drop the next part (x, y), or None while the drop point is not clear."""
        pitch = supply_pitch(self.part)
        centres = [self.centre(i) for i in open_parts]
        if any(c is None or c[0] < DROP_X + pitch for c in centres):
            return None
        return DROP_X, 0.0

    def feed(self):
        """Keep at most two parts waiting; return when all have an event or at the limit."""
        open_parts = [i for i in self.spawned if i not in {e.instance_id for e in self.events}]
        if len(self.spawned) < self.count and len(open_parts) < 2:
            point = self.drop_point(open_parts)
            if point is None:
                return False
            pose = Pose(position=Point(x=point[0], y=point[1]))
            pose_id = None if self.rest_on is None else self.rest_on[len(self.spawned)]
            if pose_id is not None:
                x, y, z, w = matrix_to_quaternion(rest_rotation(self.part.poses[pose_id].normal))
                pose.orientation = Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))
            response = self.spawn.call(SpawnPart.Request(
                part_type=self.part_type, pose=pose, random_orientation=pose_id is None),
                timeout_sec=30)
            if response is not None and response.status.code == Status.SUCCESS:
                self.spawned.append(response.instance_id)
                self.dropped_on[response.instance_id] = pose_id
        return len(self.spawned) == self.count and not open_parts

    def check_accounting(self):
        ids = [e.instance_id for e in self.events]
        assert sorted(ids) == sorted(self.spawned), 'each part exactly one event'
        fed = [e for e in self.events if e.outcome == FeederEvent.FED]
        recirculated = [e for e in self.events if e.outcome == FeederEvent.RECIRCULATED]
        assert len(fed) + len(recirculated) == len(self.spawned)
        assert all(e.reason.message for e in recirculated)
        return fed, recirculated


class PickZoneFeeder(Feeder):
    """
    Drops the next part straight into the pick zone once the parts before it have left the belt.

    Leaving the belt clear for the output: a part is waiting whenever a set-down is refused.
    """

    PICK_X = 0.5             # [m] inside the executor's default pick zone, x 0.42 to 0.58
    BELT_HALF_WIDTH = 0.1    # [m]

    def drop_point(self, open_parts):
        if not open_parts:
            return super().drop_point(open_parts)
        centres = [self.centre(i) for i in open_parts]
        if any(c is None or abs(c[1]) <= self.BELT_HALF_WIDTH + 0.02 for c in centres):
            return None
        return self.PICK_X, 0.0


class ClockWatch:
    """
    What one cell's nodes see as time.

    Its sim clock topic and its executor's state stamps (the executor's use_sim_time clock), both
    of which must only move forward.
    """

    def __init__(self, context, namespace):
        self.node = rclpy.create_node('clock_watch', namespace=namespace, context=context)
        self.lock = threading.Lock()
        self.clock, self.executor = [], []
        self.node.create_subscription(Clock, f'{namespace}/clock', self._on_clock, 100)
        self.node.create_subscription(ExecutorState, 'executor_state', self._on_state, 100)

    def _on_clock(self, message):
        with self.lock:
            self.clock.append(message.clock.sec + message.clock.nanosec * 1e-9)

    def _on_state(self, message):
        with self.lock:
            self.executor.append(message.header.stamp.sec + message.header.stamp.nanosec * 1e-9)

    def check(self):
        with self.lock:
            clock, executor = list(self.clock), list(self.executor)
        assert len(clock) > 100 and len(executor) > 20, (len(clock), len(executor))
        backwards = [(a, b) for a, b in zip(clock, clock[1:]) if b < a]
        assert not backwards, f'the cell clock went back: {backwards[:5]}'
        backwards = [(a, b) for a, b in zip(executor, executor[1:]) if b < a]
        assert not backwards, f"the executor's sim time went back: {backwards[:5]}"
        return clock[-1]


@pytest.fixture
def ros():
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    nodes = []

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node
    spinner.start()
    yield context, add
    executor.shutdown()
    spinner.join(timeout=10)
    for node in nodes:
        node.destroy_node()
    rclpy.shutdown(context=context)


def _feed_one_stream(ros, namespace, part_type, count, feeder_type=Feeder):
    """
    Feed ``count`` parts into the cell in ``namespace``; return (fed, recirculated).

    Each part has its one outcome.
    """
    context, add = ros
    feeder = feeder_type(context, namespace, part_type, count)
    add(feeder.node)
    feeder.start()
    _run([feeder])
    return feeder.check_accounting()


def _run(feeders, during=None):
    deadline = time.monotonic() + WALL_LIMIT
    while time.monotonic() < deadline:
        done = [feeder.feed() for feeder in feeders]
        if during is not None:
            during()
        if all(done):
            return
        time.sleep(0.2)
    raise AssertionError('not every part got its outcome in time')


def test_two_cells_share_one_planner_each_on_its_own_clock(tmp_path, ros):
    context, add = ros
    planner = Cell('/shared', str(tmp_path / 'planner'), roles=('planner',))
    cells = []
    try:
        for name in ('cell_a', 'cell_b'):
            # Each cell's executor reaches the shared planner by remapping its plan service;
            # each cell has its own clock (on one /clock both sims' times would interleave,
            # and the executors take a clock going back for a new world).
            cells.append(Cell(f'/{name}', str(tmp_path / name),
                              roles=('sim', 'sensor', 'executor'),
                              remap={'plan_reorientation': '/shared/plan_reorientation'}))
        watches = [ClockWatch(context, '/cell_a'), ClockWatch(context, '/cell_b')]
        for watch in watches:
            add(watch.node)
        feeders = [Feeder(context, '/cell_a', 'notched_block', 3),
                   Feeder(context, '/cell_b', 'chamfered_block', 3)]
        for feeder in feeders:
            add(feeder.node)
            feeder.start()
        _run(feeders)
        for feeder in feeders:
            fed, recirculated = feeder.check_accounting()
            assert len(fed) == feeder.count, \
                (feeder.part_type, [(e.instance_id, e.reason.message) for e in recirculated])
            assert {e.part_type for e in feeder.events} == {feeder.part_type}
        ends = [watch.check() for watch in watches]
        # No node publishes or listens to the shared '/clock': each cell's sim time is its own.
        graph = watches[0].node
        assert graph.count_publishers('/clock') == 0 and graph.count_subscribers('/clock') == 0
        for name in ('cell_a', 'cell_b'):
            assert graph.count_publishers(f'/{name}/clock') == 1
            assert graph.count_subscribers(f'/{name}/clock') >= 3   # sensor, executor, watch
        assert ends[0] != ends[1]
    finally:
        for cell in cells:
            cell.close()
        planner.close()


def test_planner_killed_mid_run_with_dropped_detections(tmp_path, ros):
    context, add = ros
    # Without the executor's plan cache every part needs the planner, down or not.
    cell = Cell('/faulty', str(tmp_path / 'logs'), sensor=['miss_probability:=0.2'],
                executor=['plan_cache_time:=0.0'])
    try:
        feeder = Feeder(context, '/faulty', 'notched_block', 6)
        add(feeder.node)
        feeder.start()
        state = {'killed': None, 'restarted': None}

        def chaos():
            if state['killed'] is None and len(feeder.events) >= 1:
                cell.stop('planner')
                state['killed'] = len(feeder.events)
            elif state['killed'] is not None and state['restarted'] is None and any(
                    e.reason.code == Status.PLANNER_UNAVAILABLE for e in feeder.events):
                # The executor has given a waiting part up for the outage: the planner
                # comes back.
                cell.start('planner', 'pivot_planner', 'planner_node', [])
                state['restarted'] = len(feeder.events)
        _run([feeder], during=chaos)
        fed, recirculated = feeder.check_accounting()
        reasons = [(e.instance_id, e.reason.code, e.reason.message) for e in feeder.events]
        assert state['killed'] is not None and state['restarted'] is not None, reasons
        unavailable = [e for e in recirculated if e.reason.code == Status.PLANNER_UNAVAILABLE]
        assert all(e.reason.message == 'planner unavailable' for e in unavailable), reasons
        assert unavailable and all(e.reason.code != Status.PLANNER_UNAVAILABLE
                                   for e in feeder.events[:state['killed']]), reasons
        # Each part is fed but for the outage (at most one more for the physics).
        assert len(fed) >= len(feeder.spawned) - len(unavailable) - 1, reasons
        # Once the planner is back, parts are fed again.
        assert any(e.outcome == FeederEvent.FED for e in feeder.events[state['restarted']:]), \
            reasons
    finally:
        cell.close()


def test_target_without_a_plan_is_recirculated_with_the_reason(tmp_path, ros):
    # Standing on an end (poses 4 and 5) the notched block reaches its target pose 0 only in
    # two grasps (the direct one needs mu = 1): with max_steps 1 and mu 0.01 the parts dropped
    # resting on those poses have no plan and are recirculated with that reason. The ones on
    # poses 0 (a transfer), 2, 3 and 1 (upside down: one capturing grasp) are fed. Dropped
    # from 5 mm, each lands on the pose it was released on.
    cell = Cell('/no_plan', str(tmp_path / 'logs'), sim=['drop_height:=0.005'],
                executor=['max_steps:=1', 'mu:=0.01'])
    try:
        context, add = ros
        feeder = Feeder(context, '/no_plan', 'notched_block', 6, rest_on=[1, 0, 4, 2, 5, 3])
        add(feeder.node)
        feeder.start()
        _run([feeder])
        fed, recirculated = feeder.check_accounting()
        outcomes = {e.instance_id: (feeder.dropped_on[e.instance_id], e.outcome,
                                    e.reason.code, e.reason.message) for e in feeder.events}
        for instance_id, (pose_id, outcome, code, message) in outcomes.items():
            if pose_id in (4, 5):
                assert outcome == FeederEvent.RECIRCULATED and \
                    code == Status.UNREACHABLE_GOAL and 'no plan' in message, outcomes
            else:
                assert outcome == FeederEvent.FED, outcomes
    finally:
        cell.close()


@pytest.mark.parametrize('corrections', [0, 1])
def test_a_set_down_refused_by_the_camera_takes_the_arm_back(tmp_path, ros, corrections):
    # No set-down meets a yaw tolerance of 0: each is refused by the camera after the arm
    # has moved on to the next part (the executor does not wait at the output). The arm must
    # come back for the refused part before that next part's jaws close, put the next part
    # back, and lose neither: every part ends recirculated after max_attempts, with the reason.
    # The stream drops each next part into the pick zone while the one before is carried, so
    # that a part is waiting there when a set-down is refused. With max_yaw_corrections 0 a
    # set-down in the target pose off the yaw is at once a failed attempt; with 1 it is first
    # turned by one transfer, and never by a second.
    log_dir = tmp_path / 'logs'
    cell = Cell('/refused', str(log_dir), executor=['yaw_tolerance:=0.0', 'max_attempts:=2',
                                                    f'max_yaw_corrections:={corrections}'])
    try:
        fed, recirculated = _feed_one_stream(ros, '/refused', 'notched_block', 3,
                                             PickZoneFeeder)
        assert not fed
        assert all(e.reason.code == Status.GRASP_LOST and '2 failed attempts' in
                   e.reason.message for e in recirculated), \
            [(e.instance_id, e.reason.message) for e in recirculated]
        assert any('off the target yaw' in e.reason.message for e in recirculated)
    finally:
        cell.close()
    log = (log_dir / 'executor.log').read_text()
    assert 'put back for part' in log, 'no part was waiting when a set-down was refused'
    assert ('(yaw correction 1)' in log) == (corrections == 1)
    assert '(yaw correction 2)' not in log
