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
Test the executor against a stand-in joint trajectory controller.

The executor against a stand-in joint trajectory controller (issue 18): no PyBullet, only a
node written here that does what ros2_control's JointTrajectoryController named arm_controller
does for the executor: it takes trajectory_msgs/JointTrajectory on
arm_controller/joint_trajectory, replays it kinematically (linear interpolation against its
own /clock) into joint_states, and answers gripper commands; a camera stand-in shows one part
at rest in the pick zone. The real planner plans its reorientation. The camera stand-in does
not see the part while the jaws hold it; after each release it sees it at rest under the jaws
(forward kinematics of the arm's setpoint) on the pose the plan's step leaves it on, and after
the last one in the target pose at the target yaw (a kinematic world: the physics of the swing
is the sim's tests' subject). The executor must then give the part its one FED event.

The stand-in steps as the sim does in lockstep (pivot_workcell_sim.lockstep): after each
joint_states it holds its world until the executor has acknowledged that state, handled the
newest camera frame and every command it counted has arrived, so a loaded machine cannot put
the arm behind the executor's goal check. Until the executor joins it steps at twice real time.

The executor's trajectories must respect the arm's joint position, velocity and acceleration
limits (kinematics.ScaraGeometry), start where the arm is, and end where the grasp needs the
jaws: forward kinematics of the grasp motion's last point puts the jaw centre at the midpoint
of the plan's contacts on the part as the camera sees it, closing along the grasp axis
(computed here from the planner's answer, independently of the executor's waypoints).
"""

import math
import threading
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from pivot_bringup.cell_launcher import Cell
from pivot_executor.kinematics import ScaraGeometry
from pivot_msgs.msg import (FeederEvent, GripperCommand, LockstepAck, MotionStatus,
                            PartDetection, PartDetectionArray, Status)
from pivot_msgs.srv import PlanReorientation
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.orientation import matrix_to_quaternion, rest_rotation
from pivot_planner.ros_support import default_parts_dir
from pivot_workcell_sim.lockstep import Acknowledgement, LockstepBarrier
from std_msgs.msg import Float64

from spinning_node import FEEDER_EVENTS_QOS

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/stand_in'
ARM = ('j1', 'j2', 'j3', 'j4')
BASE = (0.4, -0.45)            # where the cell has the SCARA's joint 1 axis [m]
GEOMETRY = ScaraGeometry()
STEP_NS = 5_000_000            # stand-in controller period [ns of sim time]
STEP = STEP_NS * 1e-9
PART = 'chamfered_block'
INSTANCE = 7
TIMEOUT = 180.0
ARM_MOTIONS = 6                # approach, grasp, lift, carry, place, retreat
LOCKSTEP_TIMEOUT = 2.0         # [wall s] a silent executor is not waited for (as the sim's)
RESEND = 0.25                  # [wall s] a held state is sent again this often (as the sim)
CAMERA = 'stand_in_camera'     # the camera's frames, as a participant of the barrier


def _seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def _tool(joints):
    """Jaw centre (world) and jaw closing yaw of arm joints: SCARA forward kinematics."""
    j1, j2, j3, j4 = joints
    x = GEOMETRY.link1 * math.cos(j1) + GEOMETRY.link2 * math.cos(j1 + j2) + BASE[0]
    y = GEOMETRY.link1 * math.sin(j1) + GEOMETRY.link2 * math.sin(j1 + j2) + BASE[1]
    return np.array([x, y, GEOMETRY.tool_height - j3]), j1 + j2 + j4 + math.pi / 2


class StandInController:
    """The arm controller, gripper and camera of a cell, kinematic, on its own sim time."""

    def __init__(self, detection, library, definition):
        self.library, self.definition = library, definition
        self.set_downs = []            # the poses the plan's set-downs leave the part on
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('stand_in_controller', namespace=NAMESPACE,
                                      context=self.context)
        self.lock = threading.Lock()
        self.time, self.steps = 0.0, 0
        self.setpoint = np.array([0.0, 0.0, 0.0, 0.0])
        self.replay = None             # (start, times, positions)
        self.trajectories = []         # (receipt sim time, JointTrajectory, joints at receipt)
        self.gripper_commands = []
        self.detection = None          # shown once the plan is known (show)
        self.first_detection = detection
        self.held = False
        self.events = []
        self.barrier = LockstepBarrier(LOCKSTEP_TIMEOUT)
        self.frame_published = 0.0
        self.joined = threading.Event()    # the executor has acknowledged a state
        self.running = True
        self.node.create_subscription(FeederEvent, 'feeder_events',
                                      self.events.append, FEEDER_EVENTS_QOS)
        self.node.create_subscription(LockstepAck, 'lockstep_ack', self.on_ack, 10)
        self.node.create_subscription(Float64, 'belt_speed', self.on_belt, 10)
        self.clock = self.node.create_publisher(Clock, f'{NAMESPACE}/clock', 10)
        self.joints = self.node.create_publisher(JointState, 'joint_states', 10)
        self.status = self.node.create_publisher(MotionStatus, 'motion_status', 10)
        self.camera = self.node.create_publisher(PartDetectionArray, 'part_detections', 10)
        self.node.create_subscription(JointTrajectory, 'arm_controller/joint_trajectory',
                                      self.on_trajectory, 10)
        self.node.create_subscription(GripperCommand, 'gripper_command', self.on_gripper, 10)
        self.plan_client = self.node.create_client(PlanReorientation, 'plan_reorientation')
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.world = threading.Thread(target=self.run, daemon=True)
        self.world.start()

    def on_ack(self, message):
        stamp = _seconds(message.header.stamp)
        with self.lock:
            self.barrier.acknowledge(message.participant, Acknowledgement(
                stamp, _seconds(message.frame_published), message.handles_frames,
                _seconds(message.frame_handled), message.commands_sent), time.monotonic())
        if stamp > 0.0:
            self.joined.set()

    def on_belt(self, _):
        with self.lock:
            self.barrier.command_received()

    def on_trajectory(self, message):
        with self.lock:
            self.barrier.command_received()
            self.trajectories.append((self.time, message, self.setpoint.copy()))
            if not message.points:
                self.replay = None
                return
            order = [list(message.joint_names).index(name) for name in ARM]
            times = np.array([_seconds(p.time_from_start) for p in message.points])
            positions = np.array([[p.positions[i] for i in order] for p in message.points])
            if times[0] > 0.0:   # from the setpoint to the first point
                times = np.concatenate([[0.0], times])
                positions = np.vstack([self.setpoint, positions])
            start = _seconds(message.header.stamp) or self.time
            self.replay = (start, times, positions)

    def on_gripper(self, command):
        with self.lock:
            self.gripper_commands.append(command)
            if command.action == GripperCommand.CLOSE:
                self.held = True
            elif self.held:            # the release of a set-down
                self.held = False
                self.detection = self.set_down(self.set_downs.pop(0), not self.set_downs)
            reply = MotionStatus(source=MotionStatus.GRIPPER, command_id=command.command_id,
                                 done=True, status=Status(code=Status.SUCCESS, message='done'),
                                 grasped_instance_id=INSTANCE
                                 if command.action == GripperCommand.CLOSE else 0)
            reply.header.stamp = self.stamp()
        self.status.publish(reply)
        with self.lock:   # counted once its status is out: the next state comes after it
            self.barrier.command_received()

    def show(self, plan):
        """Show the part at rest in the pick zone; its set-downs follow ``plan``'s steps."""
        with self.lock:
            self.set_downs = [step.pose_after for step in plan.plan.steps] or \
                [self.definition.default_target_pose]
            self.detection = self.first_detection

    def set_down(self, pose_id, last):
        """Return the detection of the part at rest under the jaws on ``pose_id``."""
        yaw = self.definition.default_target_yaw if last else 0.0
        rotation = rest_rotation(self.library.poses[pose_id].normal, yaw)
        model = self.library.model
        centre, _ = _tool(self.setpoint)
        low = float((model.vertices @ rotation.T)[:, 2].min())
        com = rotation @ model.com
        x, y, z, w = matrix_to_quaternion(rotation)
        return PartDetection(instance_id=INSTANCE, part_type=PART, stable_pose_id=pose_id,
                             confidence=1.0,
                             pose=Pose(position=Point(x=centre[0] - com[0],
                                                      y=centre[1] - com[1], z=-low),
                                       orientation=Quaternion(x=x, y=y, z=z, w=w)))

    def stamp(self):
        nanoseconds = self.steps * STEP_NS
        return Time(sec=nanoseconds // 10 ** 9, nanosec=nanoseconds % 10 ** 9)

    def run(self):
        """Step the world: after each joint_states, hold it until the executor is done."""
        while self.running:
            state = self.step()
            if state is None:
                continue
            stamp, joints = state
            if not self.joined.is_set():
                time.sleep(4 * STEP / 2)          # twice real time until the executor joins
                continue
            resent = time.monotonic()
            while self.running:
                wall = time.monotonic()
                with self.lock:
                    # The frames published so far must have been handled.
                    self.barrier.acknowledge(CAMERA, Acknowledgement(
                        stamp, frame_published=self.frame_published), wall)
                    waiting = self.barrier.waiting_for(stamp, wall)
                if waiting is None:
                    break
                if wall - resent > RESEND:     # the executor ticks on a held state sent again
                    self.joints.publish(joints)
                    resent = wall
                time.sleep(0.0005)

    def step(self):
        """Advance one period; return (stamp [s], JointState) if joint_states went out."""
        with self.lock:
            self.steps += 1
            self.time = self.steps * STEP_NS * 1e-9
            previous = self.setpoint.copy()
            if self.replay is not None:
                start, times, positions = self.replay
                if self.time >= start:
                    self.setpoint = np.array([np.interp(self.time - start, times, positions[:, j])
                                              for j in range(4)])
            velocity = (self.setpoint - previous) / STEP
            stamp = self.stamp()
            frame = self.steps
            detections = PartDetectionArray()
            detections.header.stamp = stamp
            detections.header.frame_id = 'world'
            if not self.held and self.detection is not None:
                detections.detections = [self.detection]
            if frame % 20 == 0:
                self.frame_published = self.time
        self.clock.publish(Clock(clock=stamp))
        if frame % 20 == 0:    # before the state: the executor takes it with that state
            self.camera.publish(detections)
        if frame % 4 == 0:
            joints = JointState(name=list(ARM), position=self.setpoint.tolist(),
                                velocity=velocity.tolist())
            joints.header.stamp = stamp
            self.joints.publish(joints)
            return self.time, joints
        return None

    def close(self):
        self.running = False
        self.world.join(timeout=10)
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _resting_detection():
    """Return a detection of the part resting, in the pick zone, on its first non-target pose."""
    parts_dir = default_parts_dir()
    definition = read_definition(f'{parts_dir}/{PART}.yaml', parts_dir)
    library = load_library_part(definition)
    pose = next(p for p in library.poses if p.id != definition.default_target_pose)
    rotation = rest_rotation(pose.normal, 0.4)
    low = float((library.model.vertices @ rotation.T)[:, 2].min())
    position = np.array([0.5, 0.02, -low])
    x, y, z, w = matrix_to_quaternion(rotation)
    detection = PartDetection(instance_id=INSTANCE, part_type=PART, stable_pose_id=pose.id,
                              confidence=1.0,
                              pose=Pose(position=Point(x=position[0], y=position[1],
                                                       z=position[2]),
                                        orientation=Quaternion(x=x, y=y, z=z, w=w)))
    return detection, definition, library, position, rotation


@pytest.fixture(scope='module')
def fed_through_stand_in(tmp_path_factory):
    detection, definition, library, position, rotation = _resting_detection()
    cell = Cell(NAMESPACE, str(tmp_path_factory.mktemp('logs')),
                roles=('planner', 'executor'), planner=['warm_up:=false'],
                executor=['feeding:=true'])
    controller = StandInController(detection, library, definition)
    try:
        # The plan the executor will be given (the planner is deterministic): the camera
        # stand-in's set-downs follow its steps.
        assert controller.plan_client.wait_for_service(timeout_sec=30.0)
        plan = controller.plan_client.call(PlanReorientation.Request(
            part_id=PART, start_kind=PlanReorientation.Request.START_ORIENTATION,
            start_orientation=detection.pose.orientation,
            goal_pose_id=definition.default_target_pose,
            goal_yaw=definition.default_target_yaw, mu=0.0, max_steps=4,
            allow_capturing=True), timeout_sec=60.0)
        # In lockstep from here: the part appears once the executor steps the world.
        assert controller.joined.wait(timeout=60.0), 'the executor never acknowledged a state'
        controller.show(plan)
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            with controller.lock:
                if controller.events:
                    break
            time.sleep(0.2)
        with controller.lock:
            result = list(controller.trajectories), list(controller.gripper_commands), \
                list(controller.events)
    finally:
        controller.close()
        cell.close()
    yield result, plan, position, rotation


def test_the_executor_feeds_the_part_through_the_stand_in(fed_through_stand_in):
    (trajectories, grippers, events), plan, _, _ = fed_through_stand_in
    assert plan.status.code == Status.SUCCESS and plan.plan.steps, plan.status
    steps = len(plan.plan.steps)
    arm = [t for t in trajectories if t[1].points]
    assert len(arm) == ARM_MOTIONS * steps, (len(arm), [g.action for g in grippers])
    assert [g.action for g in grippers] == \
        [GripperCommand.OPEN, GripperCommand.CLOSE, GripperCommand.OPEN] * steps
    assert [(e.instance_id, e.outcome, e.grasps) for e in events] == \
        [(INSTANCE, FeederEvent.FED, steps)], [e.reason.message for e in events]


def test_trajectories_respect_the_joint_limits_and_start_where_the_arm_is(fed_through_stand_in):
    (trajectories, _, _), _, _, _ = fed_through_stand_in
    lower, upper = np.array(GEOMETRY.lower), np.array(GEOMETRY.upper)
    vmax, amax = np.array(GEOMETRY.max_velocity), np.array(GEOMETRY.max_acceleration)
    for _, message, at_receipt in (t for t in trajectories if t[1].points):
        assert sorted(message.joint_names) == sorted(ARM)
        order = [list(message.joint_names).index(name) for name in ARM]
        times = np.array([_seconds(p.time_from_start) for p in message.points])
        positions = np.array([[p.positions[i] for i in order] for p in message.points])
        velocities = np.array([[p.velocities[i] for i in order] for p in message.points])
        accelerations = np.array([[p.accelerations[i] for i in order]
                                  for p in message.points])
        assert times[0] == 0.0 and (np.diff(times) > 0).all()
        assert (positions >= lower - 1e-9).all() and (positions <= upper + 1e-9).all()
        # The arm stood at its last goal: the motion starts there, at rest, and stops (the
        # executor judges the goal reached from joint_states at the last point's time on its
        # clock: the replay, begun on receipt, may still be a few ms short of it).
        assert (np.abs(positions[0] - at_receipt) <= [2e-3, 2e-3, 5e-4, 2e-3]).all(), \
            (positions[0], at_receipt)
        np.testing.assert_array_equal(velocities[[0, -1]], 0.0)
        # The limits, in the points' own velocities and accelerations and in the motion that
        # linear interpolation of the positions makes (finite differences).
        assert (np.abs(velocities) <= vmax * (1 + 1e-6)).all()
        assert (np.abs(accelerations) <= amax * (1 + 1e-6)).all()
        if len(times) > 2:
            chords = np.diff(positions, axis=0) / np.diff(times)[:, None]
            assert (np.abs(chords) <= vmax * (1 + 1e-6)).all()
            # Velocity of the profile changes at most amax per second between points.
            dv = np.abs(np.diff(velocities, axis=0)) / np.diff(times)[:, None]
            assert (dv <= amax * (1 + 1e-6)).all()
            # Dense enough: no chord leaves the profile by more than about the 0.1 mm / 1 mrad
            # interpolation tolerance (the points' velocities predict the midpoint).
            middle = 0.5 * (positions[1:] + positions[:-1])
            predicted = positions[:-1] + velocities[:-1] * np.diff(times)[:, None] / 2 + \
                accelerations[:-1] * (np.diff(times)[:, None] / 2) ** 2 / 2
            assert (np.abs(middle - predicted) <= np.array([1e-3, 1e-3, 1e-4, 1e-3]) * 1.01
                    ).all()


def test_the_grasp_puts_the_jaws_on_the_plans_contacts(fed_through_stand_in):
    (trajectories, _, _), plan, position, rotation = fed_through_stand_in
    arm = [t[1] for t in trajectories if t[1].points]
    grasp = plan.plan.steps[0].grasp

    def vector(v):
        return np.array([v.x, v.y, v.z])

    contacts = [position + rotation @ vector(c)
                for c in (grasp.contact_positive, grasp.contact_negative)]
    centre = 0.5 * (contacts[0] + contacts[1])
    axis = rotation @ vector(grasp.axis)

    def goal(message):
        order = [list(message.joint_names).index(name) for name in ARM]
        return np.array([message.points[-1].positions[i] for i in order])

    approach, closing, lift = (_tool(goal(m)) for m in arm[:3])
    np.testing.assert_allclose(closing[0], centre, atol=1e-6)
    # Closing along the grasp axis (either way: parallel jaws).
    assert abs(math.sin(closing[1] - math.atan2(axis[1], axis[0]))) < 1e-6
    for above in (approach, lift):
        np.testing.assert_allclose(above[0][:2], centre[:2], atol=1e-6)
        assert above[0][2] > centre[2] + 0.01
        assert math.cos(above[1] - closing[1]) == pytest.approx(1.0, abs=1e-9)
    # Carried and set down at the regrasp spot or the output place (the cell's parameters).
    carry, place = (_tool(goal(m)) for m in arm[3:5])
    spots = [np.array([0.59, -0.22]), np.array([0.49, -0.22])]
    assert min(np.linalg.norm(place[0][:2] - s) for s in spots) < 1e-6
    np.testing.assert_allclose(carry[0][:2], place[0][:2], atol=1e-6)
    assert carry[0][2] > place[0][2]
