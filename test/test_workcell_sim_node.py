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
The workcell_sim node as its own process.

Checked: the clock, part states on the moving belt, the arm as a joint trajectory controller
(replay, replacement, stop, delayed start, refusals), gripper commands with their status, spawn /
remove / reset services and their errors.
"""

import math
import os
import subprocess
import tempfile
import threading
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pivot_msgs.msg import GripperCommand, MotionStatus, PartStateArray, Status
from pivot_msgs.srv import RemovePart, ResetWorld, SpawnPart
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

pytestmark = pytest.mark.integration

TIMEOUT = 60.0
ARM = ('j1', 'j2', 'j3', 'j4')


class SimClient:
    def __init__(self, namespace):
        executable = os.path.join(os.environ['PIVOT_WS'], 'install', 'pivot_workcell_sim', 'lib',
                                  'pivot_workcell_sim', 'workcell_sim')
        self.log = tempfile.NamedTemporaryFile(mode='w+', suffix='.log')
        self.process = subprocess.Popen([executable, '--ros-args', '-r', f'__ns:={namespace}',
                                         '-p', 'seed:=4'], stdout=self.log,
                                        stderr=subprocess.STDOUT)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('sim_test', namespace=namespace, context=self.context)
        self.latest = {}
        self.status = []
        self.lock = threading.Lock()
        for kind, topic in ((Clock, '/clock'), (PartStateArray, 'part_states'),
                            (JointState, 'joint_states')):
            self.node.create_subscription(kind, topic, lambda m, t=topic: self._keep(t, m), 10)
        self.node.create_subscription(MotionStatus, 'motion_status', self.status.append, 10)
        self.arm = self.node.create_publisher(JointTrajectory, 'arm_controller/joint_trajectory',
                                              10)
        self.gripper = self.node.create_publisher(GripperCommand, 'gripper_command', 10)
        self.belt = self.node.create_publisher(Float64, 'belt_speed', 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _keep(self, topic, message):
        with self.lock:
            self.latest[topic] = message

    def call(self, kind, name, **fields):
        client = self.node.create_client(kind, name)
        assert client.wait_for_service(timeout_sec=TIMEOUT)
        return client.call(kind.Request(**fields), timeout_sec=TIMEOUT)

    def sim_time(self):
        clock = self.latest.get('/clock')
        return 0.0 if clock is None else clock.clock.sec + clock.clock.nanosec * 1e-9

    def wait_sim(self, seconds):
        deadline = time.monotonic() + TIMEOUT
        target = self.sim_time() + seconds
        while self.sim_time() < target and time.monotonic() < deadline:
            time.sleep(0.01)

    def wait_status(self, command_id, source):
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            for status in list(self.status):
                if status.command_id == command_id and status.source == source:
                    return status
            time.sleep(0.01)
        raise AssertionError(f'no status for command {command_id}')

    def arm_joints(self):
        joints = self.latest['joint_states']
        return np.array([dict(zip(joints.name, joints.position))[n] for n in ARM])

    def send_trajectory(self, points, names=ARM, start=None):
        """
        Publish a joint trajectory of points (time_from_start [s], j1..j4).

        The positions are sent in the order of ``names`` (a name not of the arm takes the value
        at its index); ``start`` [s] is the header stamp (None: zero, start on receipt).
        """
        message = JointTrajectory(joint_names=list(names))
        if start is not None:
            message.header.stamp = rclpy.time.Time(nanoseconds=int(start * 1e9)).to_msg()
        for t, positions in points:
            by_name = dict(zip(ARM, positions))
            message.points.append(JointTrajectoryPoint(
                positions=[float(by_name.get(n, positions[i])) for i, n in enumerate(names)],
                time_from_start=Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))
        self.arm.publish(message)

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.process.terminate()
        self.process.wait(timeout=20)
        self.log.close()


@pytest.fixture(scope='module')
def sim():
    client = SimClient('/sim_test')
    yield client
    client.close()


def test_spawned_parts_ride_the_belt_and_recirculate_at_its_end(sim):
    response = sim.call(SpawnPart, 'spawn_part', part_type='chamfered_block',
                        pose=Pose(position=Point(x=0.55, y=0.0)), random_orientation=True)
    assert response.status.code == Status.SUCCESS
    instance = response.instance_id
    sim.wait_sim(1.5)                          # dropped and settled, moving at 0.05 m/s
    states = {p.instance_id: p for p in sim.latest['part_states'].parts}
    first = states[instance].pose.position.x
    sim.wait_sim(1.0)
    states = {p.instance_id: p for p in sim.latest['part_states'].parts}
    assert states[instance].pose.position.x - first == pytest.approx(0.05, abs=0.01)
    sim.wait_sim(6.0)                          # past the belt's end at x = 0.8
    assert instance not in {p.instance_id for p in sim.latest['part_states'].parts}


def test_spawn_and_remove_errors(sim):
    assert sim.call(SpawnPart, 'spawn_part', part_type='no_such_part').status.code == \
        Status.SPAWN_FAILED
    assert sim.call(SpawnPart, 'spawn_part', part_type='../etc/passwd').status.code == \
        Status.SPAWN_FAILED
    assert sim.call(RemovePart, 'remove_part', instance_id=999).status.code == \
        Status.UNKNOWN_INSTANCE
    instance = sim.call(SpawnPart, 'spawn_part', part_type='notched_block',
                        pose=Pose(position=Point(x=0.0, y=0.0)),
                        random_orientation=True).instance_id
    assert sim.call(RemovePart, 'remove_part', instance_id=instance).status.code == \
        Status.SUCCESS


def test_the_arm_replays_a_trajectory_and_gripper_commands_report(sim):
    sim.wait_sim(0.2)
    here = sim.arm_joints()
    target = np.array([0.6, -1.2, 0.08, 1.5])
    # Joint names in any order; the first point after the start: from the setpoint there.
    sim.send_trajectory([(0.5, 0.5 * (here + target)), (1.0, target)],
                        names=('j3', 'j1', 'j4', 'j2'))
    sim.wait_sim(0.5)
    halfway = sim.arm_joints()
    assert np.abs(halfway - 0.5 * (here + target)).max() < 0.25, halfway
    sim.wait_sim(0.8)
    np.testing.assert_allclose(sim.arm_joints(), target, atol=0.01)
    sim.gripper.publish(GripperCommand(command_id=14, action=GripperCommand.CLOSE,
                                       squeeze_force=10.0))
    status = sim.wait_status(14, MotionStatus.GRIPPER)
    assert status.status.code == Status.SUCCESS and status.grasped_instance_id == 0
    sim.gripper.publish(GripperCommand(command_id=15, action=GripperCommand.OPEN, opening=0.1))
    assert sim.wait_status(15, MotionStatus.GRIPPER).status.code == Status.SUCCESS
    sim.gripper.publish(GripperCommand(command_id=16, action=GripperCommand.CLOSE,
                                       squeeze_force=5.0, bearing_damping=math.inf))
    status = sim.wait_status(16, MotionStatus.GRIPPER)
    assert status.status.code == Status.INVALID_REQUEST
    assert 'bearing_damping' in status.status.message
    joints = sim.latest['joint_states']
    assert list(joints.name[:4]) == ['j1', 'j2', 'j3', 'j4']
    opening = joints.position[4] + joints.position[5]
    # The gripper reports "open" once the fingers are there (within 1 mm), not after a fixed time.
    assert opening == pytest.approx(0.1, abs=0.002)


def test_reset_world_restarts_time_and_empties_the_belt(sim):
    sim.call(SpawnPart, 'spawn_part', part_type='motor_cover',
             pose=Pose(position=Point(x=0.1, y=0.0)), random_orientation=True)
    sim.wait_sim(0.5)
    before = sim.sim_time()
    assert sim.latest['part_states'].parts
    assert sim.call(ResetWorld, 'reset_world', seed=7).status.code == Status.SUCCESS
    deadline = time.monotonic() + TIMEOUT
    while sim.sim_time() >= before and time.monotonic() < deadline:
        time.sleep(0.01)
    assert sim.sim_time() < before             # sim time started again from 0
    sim.wait_sim(0.1)
    assert sim.latest['part_states'].parts == []


def test_frames_of_a_run_are_recorded(tmp_path):
    executable = os.path.join(os.environ['PIVOT_WS'], 'install', 'pivot_workcell_sim', 'lib',
                              'pivot_workcell_sim', 'workcell_sim')
    frames = tmp_path / 'frames'
    process = subprocess.Popen([executable, '--ros-args', '-r', '__ns:=/recording', '-p',
                                f'record_dir:={frames}', '-p', 'record_period:=0.5'],
                               stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline and len(list(frames.glob('*.png'))
                                                  if frames.exists() else []) < 3:
            time.sleep(0.2)
    finally:
        process.terminate()
        process.wait(timeout=20)
    pngs = sorted(frames.glob('frame_*.png'))
    assert len(pngs) >= 3 and pngs[0].stat().st_size > 5000


def test_set_parameters_keeps_the_sim_running(sim):
    # The sim's /clock publisher once shadowed rclpy's Node._clock: any parameter set,
    # even of state_rate to its own default, killed the process.
    before = sim.sim_time()
    for rate in (50.0, 25.0, 50.0):
        response = sim.call(SetParameters, 'workcell_sim/set_parameters', parameters=[
            Parameter(name='state_rate', value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=rate))])
        assert response is not None and response.results[0].successful
    sim.wait_sim(0.5)
    assert sim.process.poll() is None, 'the sim died'
    assert sim.sim_time() > before


def test_malformed_commands_are_refused_naming_the_field(sim):
    before = list(sim.latest['joint_states'].position)
    refused = [
        (sim.gripper, GripperCommand(command_id=21, action=GripperCommand.OPEN,
                                     opening=math.nan), MotionStatus.GRIPPER, 'opening'),
        (sim.gripper, GripperCommand(command_id=22, action=9), MotionStatus.GRIPPER,
         'action'),
    ]
    for publisher, command, source, field in refused:
        publisher.publish(command)
        status = sim.wait_status(command.command_id, source)
        assert status.status.code == Status.INVALID_REQUEST, status.status.message
        assert field in status.status.message
    # Refused trajectories (logged): the arm holds where it is.
    target = [0.3, 0.3, 0.05, 0.3]
    for names, points in [
            (ARM, [(0.0, before[:4]), (0.5, [0.0, math.nan, 0.05, 0.0])]),
            (ARM, [(0.0, before[:4]), (0.5, [0.0, 0.0, 0.5, 0.0])]),      # j3 past its limit
            (ARM, [(0.5, before[:4]), (0.5, target)]),                     # time not increasing
            (('j1', 'j2', 'j3', 'j9'), [(0.5, target)]),
            (('j1', 'j2', 'j3', 'j3'), [(0.5, target)])]:
        sim.send_trajectory(points, names)
    sim.wait_sim(0.8)
    with open(sim.log.name, encoding='utf-8') as stream:
        log = stream.read()
    for problem in ('points[1].positions (j2) must be finite',
                    'points[1].positions (j3) must be in 0..0.2',
                    'points[1].time_from_start must increase strictly',
                    "joint_names must be ['j1', 'j2', 'j3', 'j4'] in any order, each once, got "
                    "['j1', 'j2', 'j3', 'j9']", "got ['j1', 'j2', 'j3', 'j3']"):
        assert 'trajectory refused, the arm holds: ' in log and problem in log, (problem, log)
    after = list(sim.latest['joint_states'].position)
    assert all(math.isfinite(value) for value in after), after
    np.testing.assert_allclose(after[:4], before[:4], atol=0.01)
    # Still obeys, and reports where the jaws are.
    sim.gripper.publish(GripperCommand(command_id=26, action=GripperCommand.OPEN, opening=0.08))
    status = sim.wait_status(26, MotionStatus.GRIPPER)
    assert status.status.code == Status.SUCCESS and 'nan' not in status.status.message
    for x in (math.nan, math.inf, -1e30):
        response = sim.call(SpawnPart, 'spawn_part', part_type='notched_block',
                            pose=Pose(position=Point(x=x, y=0.0)), random_orientation=True)
        assert response.status.code == Status.INVALID_REQUEST
        assert 'pose.position.x' in response.status.message


def test_instance_ids_are_not_reused_after_a_reset(sim):
    def spawn():
        response = sim.call(SpawnPart, 'spawn_part', part_type='notched_block',
                            pose=Pose(position=Point(x=0.0, y=0.0)), random_orientation=True)
        assert response.status.code == Status.SUCCESS
        return response.instance_id
    before = {spawn(), spawn()}
    assert sim.call(ResetWorld, 'reset_world', seed=4).status.code == Status.SUCCESS
    after = {spawn(), spawn()}
    assert not before & after, (before, after)


def test_a_new_trajectory_replaces_the_one_in_flight_and_an_empty_one_stops(sim):
    far = np.array([-1.0, 1.5, 0.15, -2.0])
    sim.send_trajectory([(5.0, far)])                  # slow
    sim.wait_sim(0.5)
    other = np.array([0.4, 0.8, 0.02, 0.5])
    sim.send_trajectory([(0.0, sim.arm_joints()), (0.6, other)])
    sim.wait_sim(1.2)
    np.testing.assert_allclose(sim.arm_joints(), other, atol=0.01)
    sim.send_trajectory([(4.0, far)])
    sim.wait_sim(1.0)
    sim.arm.publish(JointTrajectory(joint_names=list(ARM)))   # no points: stop
    sim.wait_sim(0.3)
    stopped = sim.arm_joints()
    sim.wait_sim(1.0)
    np.testing.assert_allclose(sim.arm_joints(), stopped, atol=0.005)
    assert np.abs(stopped - other).max() > 0.2 and np.abs(stopped - far).max() > 0.2


def test_a_trajectory_stamped_later_starts_then(sim):
    sim.wait_sim(0.1)
    here = sim.arm_joints()
    target = here + np.array([0.3, -0.3, 0.03, 0.5])
    sim.send_trajectory([(0.3, target)], start=sim.sim_time() + 1.0)
    sim.wait_sim(0.8)
    np.testing.assert_allclose(sim.arm_joints(), here, atol=0.005)
    sim.wait_sim(1.0)
    np.testing.assert_allclose(sim.arm_joints(), target, atol=0.01)
