"""The workcell_sim node as its own process: clock, part states on the moving belt, arm and
gripper commands with their status, spawn / remove / reset services and their errors."""

import math
import os
import subprocess
import threading
import time

from geometry_msgs.msg import Point, Pose
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from pivot_msgs.msg import ArmCommand, GripperCommand, MotionStatus, PartStateArray, Status
from pivot_msgs.srv import RemovePart, ResetWorld, SpawnPart
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

pytestmark = pytest.mark.integration

TIMEOUT = 60.0


class SimClient:
    def __init__(self, namespace):
        executable = os.path.join(os.environ['PIVOT_WS'], 'install', 'pivot_workcell_sim', 'lib',
                                  'pivot_workcell_sim', 'workcell_sim')
        self.process = subprocess.Popen([executable, '--ros-args', '-r', f'__ns:={namespace}',
                                         '-p', 'seed:=4'], stdout=subprocess.DEVNULL,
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
        self.arm = self.node.create_publisher(ArmCommand, 'arm_command', 10)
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

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.process.terminate()
        self.process.wait(timeout=20)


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


def test_arm_and_gripper_commands_report_completion(sim):
    sim.arm.publish(ArmCommand(command_id=11, mode=ArmCommand.CARTESIAN,
                               tool_position=Point(x=0.75, y=-0.35, z=0.1), wrist_yaw=0.3,
                               elbow_left=True, speed_scale=1.0))
    assert sim.wait_status(11, MotionStatus.ARM).status.code == Status.SUCCESS
    sim.arm.publish(ArmCommand(command_id=12, mode=ArmCommand.CARTESIAN,
                               tool_position=Point(x=2.0, y=0.0, z=0.1), speed_scale=1.0))
    status = sim.wait_status(12, MotionStatus.ARM)
    assert status.status.code == Status.UNREACHABLE_POSE and 'reach' in status.status.message
    sim.arm.publish(ArmCommand(command_id=13, mode=ArmCommand.JOINTS,
                               joint_targets=[0.0, 0.0, 0.5, 0.0]))
    assert sim.wait_status(13, MotionStatus.ARM).status.code == Status.UNREACHABLE_POSE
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
        (sim.arm, ArmCommand(command_id=23, mode=ArmCommand.JOINTS,
                             joint_targets=[0.0, math.nan, 0.05, 0.0]), MotionStatus.ARM,
         'joint_targets[1]'),
        (sim.arm, ArmCommand(command_id=24, mode=7, tool_position=Point(x=0.6, y=-0.3, z=0.1)),
         MotionStatus.ARM, 'mode'),
        (sim.arm, ArmCommand(command_id=25, tool_position=Point(x=0.6, y=-0.3, z=0.1),
                             wrist_yaw=math.inf), MotionStatus.ARM, 'wrist_yaw'),
    ]
    for publisher, command, source, field in refused:
        publisher.publish(command)
        status = sim.wait_status(command.command_id, source)
        assert status.status.code == Status.INVALID_REQUEST, status.status.message
        assert field in status.status.message
    sim.wait_sim(0.3)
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


def test_a_preempted_command_still_gets_its_status(sim):
    # A slow motion away from where the arm is (the last one went to x 0.75, y -0.35).
    sim.arm.publish(ArmCommand(command_id=31, tool_position=Point(x=0.45, y=-0.1, z=0.15),
                               speed_scale=0.05))
    time.sleep(0.2)
    sim.arm.publish(ArmCommand(command_id=32, tool_position=Point(x=0.6, y=-0.3, z=0.1),
                               speed_scale=1.0))
    first = sim.wait_status(31, MotionStatus.ARM)
    assert first.status.code == Status.MOTION_FAILED and 'preempted by command 32' in \
        first.status.message
    assert sim.wait_status(32, MotionStatus.ARM).status.code == Status.SUCCESS
