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
Test the lifecycle of the managed nodes, driven by the line supervisor.

The managed nodes (issue 18): workcell_sim, pose_sensor and executor started with
autostart:=false wait unconfigured; the line supervisor (pivot-feeder-ctl lifecycle) drives
configure / activate / deactivate / cleanup / shutdown through each node's change_state and
get_state services, and each state shows in what the node does:

- the sim publishes /clock, joint_states and part_states only while active; deactivate pauses
  the world (sim time stops, the parts stay), activate goes on from there; cleanup removes the
  world's services; a gripper_file change is refused while configured.
- the sensor publishes part_detections only while active.
- the executor picks nothing while inactive (the arm's joints stay put) but keeps its ledger
  (a part that came into the pick zone is recorded; the statistics answer); active, it feeds
  the part; a part in the jaws at deactivation stays there and gets its one outcome after the
  activation; cleanup ends an open part with its event (recirculated, the reason named).
- configure on a bad parameter (a missing parts_dir, a gripper file that does not exist)
  answers FAILURE, the node stays unconfigured and /diagnostics says why; fixed, it configures.

Every /diagnostics report of a managed node carries its lifecycle_state.
"""

import subprocess
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from geometry_msgs.msg import Point, Pose
import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from pivot_bringup.cell_launcher import Cell, executable
from pivot_msgs.msg import (ExecutorState, FeederEvent, PartDetectionArray, PartState,
                            PartStateArray)
from pivot_msgs.srv import GetStatistics, SpawnPart
from pivot_planner.ros_support import default_parts_dir

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = pytest.mark.integration

TIMEOUT = 60.0
QUIET = 1.5      # [s of wall time] a topic silent this long is not published
ARM_JOINTS = ('j1', 'j2', 'j3', 'j4')


def ctl(namespace, *arguments):
    return subprocess.run([executable('pivot_executor', 'pivot-feeder-ctl'), '--namespace',
                           namespace, 'lifecycle', *arguments], capture_output=True, text=True,
                          timeout=120)


def transition(namespace, node, command, expected):
    """Run one lifecycle command through the CLI; it prints the state the node is in."""
    result = ctl(namespace, node, command)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip() == f'{node}: {expected}', result.stdout
    return result


class Watcher:
    """A test node in its own context: the newest messages per topic, with arrival counts."""

    def __init__(self, namespace, topics):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('lifecycle_test', namespace=namespace,
                                      context=self.context)
        self.lock = threading.Lock()
        self.count, self.latest, self.diagnostics = {}, {}, {}
        for kind, topic in topics:
            self.count[topic] = 0
            self.node.create_subscription(kind, topic, lambda m, t=topic: self._keep(t, m), 50)
        self.events = []
        self.node.create_subscription(FeederEvent, 'feeder_events',
                                      self.events.append, FEEDER_EVENTS_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _keep(self, topic, message):
        with self.lock:
            self.count[topic] += 1
            self.latest[topic] = message

    def _on_diagnostics(self, message):
        with self.lock:
            for status in message.status:
                self.diagnostics[status.name] = status

    def arrivals(self, topic):
        with self.lock:
            return self.count[topic]

    def newest(self, topic):
        with self.lock:
            return self.latest.get(topic)

    def silent(self, topic, seconds=QUIET):
        """Tell whether nothing arrives on ``topic`` for ``seconds`` (after a short drain)."""
        time.sleep(0.3)
        before = self.arrivals(topic)
        time.sleep(seconds)
        return self.arrivals(topic) == before

    def wait(self, predicate, what, timeout=TIMEOUT):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.05)
        pytest.fail(f'timed out waiting for {what}')

    def health(self, name, state, level=None):
        """
        Wait for the node's /diagnostics status in lifecycle_state ``state``; return it.

        The node's /diagnostics status once it reports lifecycle_state ``state`` (and
        ``level``, if given).
        """
        def reported():
            with self.lock:
                status = self.diagnostics.get(name)
            if status is not None and dict((kv.key, kv.value) for kv in status.values).get(
                    'lifecycle_state') == state and level in (None, status.level):
                return status
            return None
        return self.wait(reported, f'{name} on /diagnostics in state {state}')

    def call(self, kind, name, **fields):
        client = self.node.create_client(kind, name)
        assert client.wait_for_service(timeout_sec=TIMEOUT), f'{name} not available'
        response = client.call(kind.Request(**fields), timeout_sec=TIMEOUT)
        assert response is not None, f'{name} did not answer'
        return response

    def service_gone(self, name):
        client = self.node.create_client(SpawnPart, name)
        self.wait(lambda: not client.service_is_ready(), f'{name} to disappear', timeout=20)

    def set_string(self, node, name, value):
        return self.call(SetParameters, f'{node}/set_parameters', parameters=[Parameter(
            name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                            string_value=value))]).results[0]

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def _entities(node):
    return {kind: len(list(getattr(node, kind))) for kind in
            ('publishers', 'subscriptions', 'clients', 'services', 'timers', 'waitables')}


@pytest.fixture(scope='module')
def context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


@pytest.mark.parametrize('node_class', ['pivot_workcell_sim.workcell_sim_node.WorkcellSimNode',
                                        'pose_sensor_sim.sensor_node.PoseSensorNode',
                                        'pivot_executor.executor_node.ExecutorNode'])
def test_transitions_in_process(context, node_class):
    """
    Check cleanup, a failed configure and shutdown on each managed node, in-process.

    Cleanup gives back every entity configure and activate made (the node has what it had
    unconfigured); a configure on a missing parts_dir answers FAILURE and builds nothing;
    shutdown works from every primary state.
    """
    import importlib
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter as Value
    from pivot_planner.managed_node import lifecycle_state
    module, name = node_class.rsplit('.', 1)
    make = getattr(importlib.import_module(module), name)
    success = TransitionCallbackReturn.SUCCESS
    for shutdown_from in ('unconfigured', 'inactive', 'active'):
        node = make(context=context, namespace='/in_process',
                    parameter_overrides=[Value('autostart', value=False)])
        try:
            unconfigured = _entities(node)
            assert node.set_parameters([Value('parts_dir', value='/no/such/dir')])[0].successful
            assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
            assert lifecycle_state(node) == 'unconfigured' and _entities(node) == unconfigured
            node.set_parameters([Value('parts_dir', value=default_parts_dir())])
            assert node.trigger_configure() == success
            configured = _entities(node)
            assert configured['publishers'] > unconfigured['publishers']
            assert node.trigger_activate() == success
            assert node.trigger_deactivate() == success and _entities(node) == configured
            assert node.trigger_cleanup() == success and _entities(node) == unconfigured
            if shutdown_from != 'unconfigured':
                assert node.trigger_configure() == success
            if shutdown_from == 'active':
                assert node.trigger_activate() == success
            assert lifecycle_state(node) == shutdown_from
            assert node.trigger_shutdown() == success
            assert lifecycle_state(node) == 'finalized' and _entities(node) == unconfigured
        finally:
            node.destroy_node()


@pytest.mark.slow
def test_sim_lifecycle(tmp_path):
    namespace = '/life_sim'
    # The belt stands: the part stays in the world for the test's whole run.
    cell = Cell(namespace, str(tmp_path / 'logs'), roles=('sim',),
                sim=['autostart:=false', 'belt_speed:=0.0'])
    watcher = Watcher(namespace, ((Clock, cell.clock_topic), (JointState, 'joint_states'),
                                  (PartStateArray, 'part_states')))
    health_name = f'{namespace}/workcell_sim'
    try:
        transition(namespace, 'workcell_sim', 'get', 'unconfigured')
        # A transition the state does not have is answered (not left hanging), one line.
        refused = ctl(namespace, 'workcell_sim', 'activate')
        assert refused.returncode == 1 and refused.stderr.count('\n') == 1, refused.stderr
        assert 'activate refused or failed in state unconfigured' in refused.stderr
        assert 'from unconfigured: configure, shutdown' in refused.stderr, refused.stderr
        assert watcher.health(health_name, 'unconfigured').level == b'\x00'
        assert watcher.silent(cell.clock_topic) and watcher.arrivals('joint_states') == 0

        transition(namespace, 'workcell_sim', 'configure', 'inactive')
        # Configured: the world and its services exist, but it does not step.
        spawned = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                               pose=Pose(position=Point(x=0.3, y=0.0)))
        assert spawned.status.code == 0, spawned.status.message
        assert watcher.silent(cell.clock_topic) and watcher.silent('joint_states', 0.2)
        assert watcher.arrivals(cell.clock_topic) == 0
        refused = watcher.set_string('workcell_sim', 'gripper_file', '/elsewhere.yaml')
        assert not refused.successful and 'read at configure' in refused.reason

        transition(namespace, 'workcell_sim', 'activate', 'active')
        watcher.wait(lambda: watcher.arrivals('joint_states') > 5, 'joint_states when active')
        clock = watcher.wait(lambda: watcher.newest(cell.clock_topic), '/clock when active')
        watcher.wait(lambda: any(p.instance_id == spawned.instance_id for p in
                                 watcher.newest('part_states').parts), 'the spawned part')
        assert watcher.health(health_name, 'active').level == b'\x00'
        assert _seconds(clock.clock) >= 0.0

        transition(namespace, 'workcell_sim', 'deactivate', 'inactive')
        assert watcher.silent(cell.clock_topic) and watcher.silent('joint_states', 0.2)
        paused_at = _seconds(watcher.newest(cell.clock_topic).clock)
        status = watcher.health(health_name, 'inactive')
        assert dict((kv.key, kv.value) for kv in status.values)['parts'] == '1'

        transition(namespace, 'workcell_sim', 'activate', 'active')
        watcher.wait(lambda: _seconds(watcher.newest(cell.clock_topic).clock) > paused_at,
                     'sim time going on')
        # The world was kept: time goes on from the pause (not from 0), the part is there.
        first = watcher.newest(cell.clock_topic)
        assert _seconds(first.clock) >= paused_at
        assert [p.instance_id for p in watcher.newest('part_states').parts] == \
            [spawned.instance_id]

        transition(namespace, 'workcell_sim', 'deactivate', 'inactive')
        transition(namespace, 'workcell_sim', 'cleanup', 'unconfigured')
        watcher.service_gone('spawn_part')
        assert watcher.silent(cell.clock_topic)

        # A configure that fails stays unconfigured, with the reason on /diagnostics.
        good = watcher.call(GetParameters, 'workcell_sim/get_parameters',
                            names=['parts_dir']).values[0].string_value
        assert watcher.set_string('workcell_sim', 'parts_dir', '/no/such/dir').successful
        failed = ctl(namespace, 'workcell_sim', 'configure')
        assert failed.returncode == 1 and 'the node is unconfigured' in failed.stderr, \
            failed.stderr
        status = watcher.health(health_name, 'unconfigured', level=b'\x02')
        assert "'/no/such/dir' is not a directory" in status.message
        assert watcher.set_string('workcell_sim', 'parts_dir', good).successful
        transition(namespace, 'workcell_sim', 'configure', 'inactive')
        transition(namespace, 'workcell_sim', 'shutdown', 'finalized')
        assert watcher.silent(cell.clock_topic)
        again = ctl(namespace, 'workcell_sim', 'shutdown')
        assert again.returncode == 1 and 'cannot shut down from state finalized' in again.stderr
    finally:
        watcher.close()
        cell.close()
    log = (tmp_path / 'logs' / 'sim.log').read_text()
    assert 'Traceback' not in log, log


@pytest.mark.slow
def test_sensor_lifecycle(tmp_path):
    namespace = '/life_sensor'
    cell = Cell(namespace, str(tmp_path / 'logs'), roles=('sensor',),
                sensor=['autostart:=false', 'parts_dir:=/no/such/dir'])
    watcher = Watcher(namespace, ((PartDetectionArray, 'part_detections'),))
    health_name = f'{namespace}/pose_sensor'
    # Ground truth and the clock, as the sim would publish them: one resting part in view.
    clock = watcher.node.create_publisher(Clock, cell.clock_topic, 10)
    truth = watcher.node.create_publisher(PartStateArray, 'part_states', 10)
    running = threading.Event()
    running.set()

    def feed():
        start = time.monotonic()
        while running.is_set():
            stamp = rclpy.time.Time(seconds=time.monotonic() - start).to_msg()
            message = PartStateArray(parts=[PartState(
                instance_id=7, part_type='notched_block',
                pose=Pose(position=Point(x=0.5, y=0.0, z=0.01)))])
            message.header.stamp = stamp
            clock.publish(Clock(clock=stamp))
            truth.publish(message)
            time.sleep(0.02)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        failed = ctl(namespace, 'pose_sensor', 'configure')
        assert failed.returncode == 1 and 'unconfigured' in failed.stderr, failed.stderr
        status = watcher.health(health_name, 'unconfigured', level=b'\x02')
        assert 'is not a directory' in status.message
        assert watcher.set_string('pose_sensor', 'parts_dir', default_parts_dir()).successful
        transition(namespace, 'pose_sensor', 'configure', 'inactive')
        assert watcher.silent('part_detections', 2.0)
        assert watcher.arrivals('part_detections') == 0
        refused = watcher.set_string('pose_sensor', 'parts_dir', '/tmp')
        assert not refused.successful and 'read at configure' in refused.reason

        transition(namespace, 'pose_sensor', 'activate', 'active')
        frame = watcher.wait(lambda: watcher.newest('part_detections'), 'detections')
        assert [d.instance_id for d in frame.detections] == [7]

        transition(namespace, 'pose_sensor', 'deactivate', 'inactive')
        assert watcher.silent('part_detections', 2.0)
        watcher.health(health_name, 'inactive')
        transition(namespace, 'pose_sensor', 'activate', 'active')
        count = watcher.arrivals('part_detections')
        watcher.wait(lambda: watcher.arrivals('part_detections') > count, 'detections again')
        transition(namespace, 'pose_sensor', 'shutdown', 'finalized')
        assert watcher.silent('part_detections', 2.0)
    finally:
        running.clear()
        feeder.join(timeout=5)
        watcher.close()
        cell.close()
    log = (tmp_path / 'logs' / 'sensor.log').read_text()
    assert 'Traceback' not in log, log


def _arm(watcher):
    joints = watcher.newest('joint_states')
    positions = dict(zip(joints.name, joints.position))
    return [positions[name] for name in ARM_JOINTS]


def _statistics(watcher):
    response = watcher.call(GetStatistics, 'get_statistics')
    assert response.status.code == 0, response.status.message
    return response.statistics


@pytest.mark.slow
def test_executor_lifecycle(tmp_path):
    namespace = '/life_executor'
    # The sim at real time: a grasp's hold lasts long enough (seconds) to pause in it.
    cell = Cell(namespace, str(tmp_path / 'logs'),
                executor=['autostart:=false', 'feeding:=true'],
                sim=['belt_speed:=0.0', 'real_time_factor:=1.0'])
    watcher = Watcher(namespace, ((JointState, 'joint_states'),
                                  (PartStateArray, 'part_states'),
                                  (ExecutorState, 'executor_state')))
    health_name = f'{namespace}/executor'
    try:
        transition(namespace, 'executor', 'get', 'unconfigured')
        # A gripper file that does not exist: configure fails, the node stays unconfigured.
        assert watcher.set_string('executor', 'gripper_file', '/no/gripper.yaml').successful
        failed = ctl(namespace, 'executor', 'configure')
        assert failed.returncode == 1 and 'the node is unconfigured' in failed.stderr
        status = watcher.health(health_name, 'unconfigured', level=b'\x02')
        assert '/no/gripper.yaml' in status.message
        from pivot_planner.core.gripper import default_gripper_file
        assert watcher.set_string('executor', 'gripper_file', default_gripper_file()).successful
        transition(namespace, 'executor', 'configure', 'inactive')

        # Inactive: a part in the pick zone is recorded in the ledger, and not picked.
        first = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                             pose=Pose(position=Point(x=0.5, y=0.0)), random_orientation=True)
        assert first.status.code == 0
        watcher.wait(lambda: _statistics(watcher).arrived == 1, 'the part in the ledger')
        arm_before = _arm(watcher)
        time.sleep(3.0)
        assert max(abs(a - b) for a, b in zip(_arm(watcher), arm_before)) < 1e-4
        assert (_statistics(watcher).fed, _statistics(watcher).arrived) == (0, 1)
        state = watcher.newest('executor_state')
        assert state is None or 'inactive' in state.message
        values = dict((kv.key, kv.value) for kv in
                      watcher.health(health_name, 'inactive').values)
        assert values['parts_in_flight'] == '1'

        # Active: it feeds the part (one outcome); the arm has moved.
        transition(namespace, 'executor', 'activate', 'active')
        watcher.wait(lambda: [e for e in watcher.events if e.instance_id ==
                              first.instance_id], 'the first part fed', timeout=180)
        assert max(abs(a - b) for a, b in zip(_arm(watcher), arm_before)) > 1e-2

        # A part in the jaws at deactivation stays there and gets its outcome afterwards.
        second = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                              pose=Pose(position=Point(x=0.5, y=0.0)), random_orientation=True)

        def held():
            truth = watcher.newest('part_states')
            return any(p.instance_id == second.instance_id and p.grasped for p in truth.parts)
        watcher.wait(held, 'the second part in the jaws', timeout=180)
        # In-process, not the CLI: the pause must come while the part is held.
        assert watcher.call(ChangeState, 'executor/change_state', transition=Transition(
            id=Transition.TRANSITION_DEACTIVATE)).success
        assert held(), 'the part was set down before the pause began: no hold to test'
        transition(namespace, 'executor', 'get', 'inactive')
        state = watcher.wait(lambda: watcher.newest('executor_state'), 'executor_state')
        assert state.message == 'inactive (lifecycle): picks paused', state
        assert state.active_instance_id == second.instance_id
        time.sleep(4.0)        # the motion under way ends; nothing else is sent
        settled = _arm(watcher)
        time.sleep(2.0)
        assert max(abs(a - b) for a, b in zip(_arm(watcher), settled)) < 1e-4
        assert held(), 'the part in the jaws was lost during the pause'
        assert not [e for e in watcher.events if e.instance_id == second.instance_id]
        transition(namespace, 'executor', 'activate', 'active')
        [event] = watcher.wait(lambda: [e for e in watcher.events if e.instance_id ==
                                        second.instance_id], 'the second part ends',
                               timeout=180)
        assert event.outcome == FeederEvent.FED or event.reason.message, event

        # Cleanup ends an open part with its event and the reason, and takes it away.
        transition(namespace, 'executor', 'deactivate', 'inactive')
        third = watcher.call(SpawnPart, 'spawn_part', part_type='notched_block',
                             pose=Pose(position=Point(x=0.5, y=0.0)), random_orientation=True)
        watcher.wait(lambda: _statistics(watcher).arrived == 3, 'the third part in the ledger')
        transition(namespace, 'executor', 'cleanup', 'unconfigured')
        [event] = watcher.wait(lambda: [e for e in watcher.events if e.instance_id ==
                                        third.instance_id], 'the third part closed')
        assert event.outcome == FeederEvent.RECIRCULATED and 'cleaned up' in event.reason.message
        watcher.wait(lambda: all(p.instance_id != third.instance_id for p in
                                 watcher.newest('part_states').parts), 'the third part removed')
        ids = [e.instance_id for e in watcher.events]
        assert sorted(ids) == sorted({first.instance_id, second.instance_id,
                                      third.instance_id}), 'one event per part'
        # Configured again, the ledger is the one before the cleanup.
        transition(namespace, 'executor', 'configure', 'inactive')
        statistics = _statistics(watcher)
        assert (statistics.arrived, statistics.fed + statistics.recirculated +
                statistics.failed) == (3, 3)
        transition(namespace, 'executor', 'shutdown', 'finalized')
        time.sleep(1.0)
        assert len(watcher.events) == 3, 'a part got a second outcome'
    finally:
        watcher.close()
        cell.close()
    log = (tmp_path / 'logs' / 'executor.log').read_text()
    assert 'Traceback' not in log, log
