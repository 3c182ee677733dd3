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
workcell_sim node: the PyBullet feeding cell as a simulator node.

Steps the ROS-free Workcell as fast as the CPU allows (or at `real_time_factor`), publishes
/clock, joint_states and the ground truth of every part; it serves the arm as ros2_control's
joint trajectory controller named arm_controller does (trajectory_msgs/JointTrajectory on
arm_controller/joint_trajectory, replayed against sim time) and executes gripper commands,
reporting each one's completion or failure on motion_status.
Parts whose COG leaves the belt's downstream end, or falls to the floor, go to
recirculation: they leave the world and the part_states.

A managed node (pivot_planner.managed_node): configure builds the world (gripper, belt, an
empty table) and creates the topics and services; activate starts stepping it; deactivate
pauses it (no step, no motion: sim time, /clock, joint_states and part_states stop, a part in
the jaws stays there; commands and spawns are still taken and run on activation); cleanup
closes the world (its parts are gone: the executor ends their jobs when the new world's
clock starts again at 0, as after reset_world).
"""

import math
import os
import time

from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
import numpy as np
from pivot_msgs.msg import (FeederEvent, GripperCommand, LockstepAck, MotionStatus, PartState,
                            PartStateArray, Status)
from pivot_msgs.srv import RemovePart, ResetWorld, SpawnPart
import rclpy
from rclpy.duration import Duration
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

from pivot_planner.core import (PivotPlannerError, check_library_dir, load_definition_part,
                                read_definition)
from pivot_planner.core.gripper import default_gripper_file, read_gripper
from pivot_planner.core.orientation import matrix_to_quaternion, quaternion_to_matrix
from pivot_planner.diagnostics import sim_health
from pivot_planner.managed_node import ManagedNode
from pivot_planner.ros_support import (declare_bounded, default_parts_dir, latched_qos,
                                       publish_diagnostics, run_node, service_qos,
                                       spin_once_guarded)

from pivot_executor.arm_trajectory import JOINT_NAMES as ARM_JOINTS
from pivot_executor.feeding import REMOVED_PARTS_KEPT
from pivot_executor.validation import InvalidInput

from .belt import BeltConfig, BeltWatchdog
from .command_validation import (gripper_command_problem, spawn_problem, trajectory_arrays,
                                 trajectory_problem)
from .instance_ids import InstanceIds
from .lockstep import Acknowledgement, LockstepBarrier
from .workcell import Workcell, WorkcellConfig
from .world_journal import WorldJournal, WorldJournalError

JOINT_NAMES = ('j1', 'j2', 'j3', 'j4', 'jf_l', 'jf_r', 'jp_l', 'jp_r')
OPEN_TIMEOUT = 0.5         # the jaws not at the commanded opening by then: blocked [s]
LOCKSTEP_SPIN = 0.002      # [s of wall time] the longest wait for an acknowledgement
LOCKSTEP_RESEND = 0.25     # [s of wall time] a held state not yet acknowledged is sent again
# [s of wall time] the longest the world waits at one state for participants that are alive
# (beyond the executor's 30 s for a plan)
LOCKSTEP_STALL = 60.0
PAUSED_SPIN = 0.05         # [s of wall time] the longest wait for a callback while not active
# Read at configure (the world is built from them): refused while configured.
CONFIGURE_TIME = ('parts_dir', 'gripper_file', 'pads', 'gui', 'world_journal')
RESET_ACK_WAIT = 2.0       # reset_world waits this long for its parts' events to be taken [s]


class WorkcellSimNode(ManagedNode):
    """The simulated cell; see the package README for topics, services and parameters."""

    def __init__(self, **kwargs):
        super().__init__('workcell_sim', configure_time=CONFIGURE_TIME, **kwargs)

        def number(name, default, low, high, description):
            declare_bounded(self, name, default, low, high, description)

        self.declare_parameter('parts_dir', default_parts_dir(), ParameterDescriptor(
            description="the planner's parts library: meshes, densities and friction"))
        self.declare_parameter('gripper_file', default_gripper_file(), ParameterDescriptor(
            description="the gripper description YAML the arm's jaws are built from"))
        self.declare_parameter('pads', '', ParameterDescriptor(
            description="the pads of the gripper's set mounted for this run (a tool change "
                        "per part type); '' = the description's mounted pads"))
        self.declare_parameter('seed', 0, ParameterDescriptor(
            description='seed of the random drop orientations'))
        self.declare_parameter('gui', False, ParameterDescriptor(
            description='open the PyBullet GUI instead of running headless'))
        self.declare_parameter('world_journal', '', ParameterDescriptor(
            description="SQLite file of the parts in the world, read at configure: the parts a "
                        "killed sim's world held get their outcome (removed_parts) from the "
                        "restarted one; '' = none"))
        self.declare_parameter('record_dir', '', ParameterDescriptor(
            description="write PNG frames of the run into this directory ('' = none)"))
        number('state_rate', 50.0, 1.0, 240.0, 'rate of joint_states and part_states [Hz]')
        number('clock_rate', 120.0, 10.0, 240.0, 'rate of /clock in sim time [Hz]; every node '
               'on sim time handles each tick, so a high rate costs them CPU')
        number('real_time_factor', 0.0, 0.0, 100.0,
               'sim seconds per wall second; 0 runs as fast as the CPU allows')
        self.declare_parameter('lockstep', False, ParameterDescriptor(
            description='lockstep mode (the integration tests): after each state published, '
                        'the world waits until the executor and the pose sensor have handled '
                        'it (lockstep_ack), so that a seed reproduces a run; false runs free'))
        self.declare_parameter('lockstep_wait_for', Parameter.Type.STRING_ARRAY,
                               ParameterDescriptor(description=(
                                   'lockstep: the fully qualified node names (e.g. '
                                   '/cell/executor) the world waits for, at its first state, '
                                   'until each has acknowledged once; unset: it steps as '
                                   'soon as it is active; read at configure')))
        number('lockstep_timeout', 2.0, 0.1, 60.0, 'lockstep: a participant silent this long '
               '[s of wall time] (killed, hung) is not waited for')
        number('belt_speed', 0.05, 0.0, 0.5, 'initial belt speed along +x [m/s]')
        number('belt_command_timeout', 2.0, 0.0, 60.0, 'the belt stops when no belt_speed '
               'command has come for this long [s of sim time] (its controller is down), and '
               'runs again on the next; armed by the first command; 0: never stops by itself')
        number('drop_height', 0.06, 0.0, 0.3, 'height of a spawned part above the belt [m]')
        number('record_period', 0.2, 0.01, 10.0, 'sim time between recorded frames [s]')
        self.declare_parameter('slip_grasps', Parameter.Type.INTEGER_ARRAY, ParameterDescriptor(
            description='fault injection: the gripper closes (counted from 1) whose grasp '
                        'slips, with pad friction slip_friction until the jaws open'))
        number('slip_friction', 0.05, 0.0, 1.0, 'pad friction of a slipping grasp [1]')
        self._closes = 0
        self._next_frame = 0.0
        self._frame_index = 0
        self._cell = None
        self._ids = None
        self._pace = None
        self._journal = None           # a WorldJournal, while configured with a world_journal
        self._lockstep = None          # the LockstepBarrier, while configured
        self._published_at = None      # sim time [s] of the last state published
        self._held_since = None        # [wall s] the world has waited for the lockstep since
        self._lockstep_live = []       # the participants it waited for at the last state
        self._lockstep_lost = (0, 0)   # the lost commands and frames logged
        self._joints_pending = None    # lockstep: joint_states held until part_states is done
        self._held_part_states = None  # lockstep: the state's messages, sent again if need be
        self._held_joints = None
        self._resent_at = None         # [wall s] the held state was last sent
        self._with_states = []         # lockstep: (publisher, message) for the next state
        self._stepping = False         # between the states a lockstep world steps through
        publish_diagnostics(self, self.managed_health(self._health, self._paused_values))
        self.start_managed()

    # -- lifecycle ---------------------------------------------------------------------------
    def _configure(self):
        """
        Build the gripper, the world, the topics and services.

        A bad gripper file or parts_dir fails the configure: no jaws to build, or no parts to
        spawn.
        """
        check_library_dir(self.get_parameter('parts_dir').value)
        self._gripper_model = read_gripper(self.get_parameter('gripper_file').value)
        pads = self.get_parameter('pads').value
        if pads:
            self._gripper_model = self._gripper_model.with_pads(pads)
        self.get_logger().info(f'gripper {self._gripper_model.name}: pads '
                               f'{self._gripper_model.mounted}')
        self._build_world()
        # Not self._clock: that is rclpy's Node clock (set_parameters reads it).
        # The periodic outputs publish only while active (the world steps only then, too).
        self._clock_publisher = self.create_lifecycle_publisher(Clock, '/clock', 10)
        self._joints = self.create_lifecycle_publisher(JointState, 'joint_states', 10)
        self._states = self.create_lifecycle_publisher(PartStateArray, 'part_states', 10)
        # Not managed: a command's status and a part's recirculation must get out in every
        # configured state (a command refused while paused still gets its status).
        self._status = self.create_publisher(MotionStatus, 'motion_status', 10)
        # Parts the world itself sends to recirculation (off the belt's end, onto the floor).
        # Latched: a part can fall off before the executor's subscription has matched (the sim
        # runs far faster than the executor starts), and it must still get its outcome.
        self._removed = self.create_publisher(FeederEvent, 'removed_parts',
                                              latched_qos(REMOVED_PARTS_KEPT))
        self._open_journal()
        # As ros2_control's JointTrajectoryController named arm_controller (~/joint_trajectory).
        self.create_subscription(JointTrajectory, 'arm_controller/joint_trajectory',
                                 self._on_trajectory, 10)
        self.create_subscription(GripperCommand, 'gripper_command', self._on_gripper_command, 10)
        self.create_subscription(Float64, 'belt_speed', self._on_belt_speed, 10)
        expected = self.get_parameter_or('lockstep_wait_for',
                                         Parameter('lockstep_wait_for', value=[])).value
        self._lockstep = LockstepBarrier(self.get_parameter('lockstep_timeout').value,
                                         expected or ())
        self._published_at = None
        self.create_subscription(LockstepAck, 'lockstep_ack', self._on_lockstep_ack, 50)
        # Deep request queues (service_qos): rclpy's default of 10 lost requests under load.
        self.create_service(SpawnPart, 'spawn_part', self._spawn_part, qos_profile=service_qos())
        self.create_service(RemovePart, 'remove_part', self._remove_part,
                            qos_profile=service_qos())
        self.create_service(ResetWorld, 'reset_world', self._reset_world,
                            qos_profile=service_qos())

    def _activate(self):
        self._pace = (time.monotonic(), self._cell.time)   # (wall, sim) at the last report

    def _release(self):
        if self._cell is not None:
            self._cell.close()
        self._cell = None
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        self._definitions = {}

    def _paused_values(self):
        """/diagnostics while inactive: the paused world."""
        return (('parts', str(len(self._cell.parts))), ('sim_time', f'{self._cell.time:.3g}'))

    def _health(self):
        """/diagnostics: the real-time factor achieved since the last report, the parts."""
        wall, sim = time.monotonic(), self._cell.time
        (last_wall, last_sim), self._pace = self._pace, (wall, sim)
        factor = max(sim - last_sim, 0.0) / max(wall - last_wall, 1e-9)
        return sim_health(factor, self.get_parameter('real_time_factor').value,
                          len(self._cell.parts), sim)

    # -- world -------------------------------------------------------------------------------
    def _build_world(self, seed=None):
        if self._cell is not None:
            self._cell.close()
        self._cell = Workcell(WorkcellConfig(belt=BeltConfig()),
                              gui=self.get_parameter('gui').value, gripper=self._gripper_model)
        self._cell.belt.speed = self.get_parameter('belt_speed').value
        self._belt_watchdog = BeltWatchdog(self.get_parameter('belt_command_timeout').value)
        self._rng = np.random.default_rng(self.get_parameter('seed').value if seed is None
                                          else seed)
        # Ids of the new world never repeat an earlier world's (sim restarts included).
        self._ids = InstanceIds(previous_run=self._ids.run if self._ids else None)
        self._definitions = {}
        self._gripper_command = None   # (command_id, action, done time)
        self._steps_since_state = 0
        self._steps_since_clock = 0

    def _open_journal(self):
        """
        Open the world journal and give the parts a killed run's world held their outcome.

        Those parts went with that world; an unreadable journal is reported and not used.
        """
        path = self.get_parameter('world_journal').value
        if not path:
            return
        try:
            self._journal = WorldJournal(os.path.expanduser(path))
            lost = self._journal.parts()
            for instance_id, part_type in lost:
                self._publish_removed(instance_id, part_type, 'the sim restarted: the part '
                                      'was lost with its world')
            self._journal.clear()
        except WorldJournalError as error:
            self.get_logger().error(f'{error}; running without a world journal')
            self._journal = None
            return
        if lost:
            self.get_logger().warning(f'{len(lost)} parts of the last run\'s world sent to '
                                      f'recirculation (the sim restarted)')

    def _journal_do(self, operation, *arguments):
        """Write to the journal; a failing write is reported, the world goes on."""
        if self._journal is None:
            return
        try:
            getattr(self._journal, operation)(*arguments)
        except WorldJournalError as error:
            self.get_logger().error(f'{error}', throttle_duration_sec=10.0)

    def _publish_removed(self, instance_id, part_type, reason):
        event = FeederEvent(instance_id=instance_id, part_type=part_type,
                            outcome=FeederEvent.RECIRCULATED,
                            reason=Status(code=Status.NO_DETECTION, message=reason))
        event.header.stamp = self._now()
        self._publish_with_states(self._removed, event)

    def _flush_outcomes(self):
        """Publish the outcomes kept for the next state (lockstep) now: the world is held."""
        self._stepping = False
        outcomes, self._with_states = self._with_states, []
        for publisher, message in outcomes:
            publisher.publish(message)

    def _publish_with_states(self, publisher, message):
        """
        Publish an outcome of the world (a command's status, a part removed).

        In lockstep, while the world steps, it goes out with the next state instead: what the
        executor does about it then starts at that state, as in every run.
        """
        if self._stepping and self.get_parameter('lockstep').value:
            self._with_states.append((publisher, message))
        else:
            publisher.publish(message)

    def _definition(self, part_type):
        if part_type not in self._definitions:
            parts_dir = self.get_parameter('parts_dir').value
            if not isinstance(part_type, str) or '/' in part_type or part_type.startswith('.'):
                raise PivotPlannerError(f'bad part type {part_type!r}')
            definition = read_definition(os.path.join(parts_dir, f'{part_type}.yaml'),
                                         parts_dir)
            self._definitions[part_type] = (definition,
                                            load_definition_part(definition, to_metres=True))
        return self._definitions[part_type]

    def step(self):
        """Run one physics step, command bookkeeping, recirculation, and the periodic topics."""
        cell = self._cell
        cell.step()
        now = cell.time
        if self._belt_watchdog.expired(now) and cell.belt.speed != 0.0:
            self.get_logger().warning(
                f'no belt_speed command for {now - self._belt_watchdog.commanded_at:.1f} s '
                f'(its controller is down?): the belt stops')
            cell.belt.speed = 0.0
        if self._gripper_command is not None:
            command_id, action, done_at = self._gripper_command
            if action == GripperCommand.CLOSE and not cell.gripper_busy:
                self._gripper_command = None
                held = cell.gripper_result
                self._report(MotionStatus.GRIPPER, command_id, Status.SUCCESS,
                             'holding a part' if held else 'closed on nothing',
                             held or 0)
            elif action == GripperCommand.OPEN and (cell.gripper_open or now >= done_at):
                self._gripper_command = None
                # Like a position-controlled gripper, it reports done where the fingers
                # stopped if something blocks them.
                self._report(MotionStatus.GRIPPER, command_id, Status.SUCCESS,
                             'open' if cell.gripper_open else
                             f'open, blocked at {1000 * cell.gripper_opening:.1f} mm')
        for instance_id in list(cell.parts):
            _, body = cell.parts[instance_id]
            position, rotation, _, _ = cell.part_state(instance_id)
            centre = position + rotation @ body.com
            if cell.belt.past_end(centre) or centre[2] < -0.2:
                part_type = cell.parts[instance_id][0]
                cell.remove_part(instance_id)
                self._journal_do('remove', instance_id)
                reason = 'passed the belt end' if centre[2] >= -0.2 else 'fell off the belt'
                self._publish_removed(instance_id, part_type, reason)
                self.get_logger().info(f'part {instance_id} went to recirculation: {reason}')
        self._steps_since_clock += 1
        if self._steps_since_clock * cell.config.time_step >= \
                1.0 / self.get_parameter('clock_rate').value - 1e-9:
            self._steps_since_clock = 0
            self._clock_publisher.publish(Clock(clock=self._now()))
        record_dir = self.get_parameter('record_dir').value
        if record_dir and now >= self._next_frame:
            self._record(record_dir)
            self._next_frame = now + self.get_parameter('record_period').value
        self._steps_since_state += 1
        period = 1.0 / self.get_parameter('state_rate').value
        if self._steps_since_state * cell.config.time_step >= period - 1e-9:
            self._steps_since_state = 0
            self._publish_states()

    def _record(self, record_dir):
        """Write the next frame of the run (frame_000000.png, ...)."""
        import matplotlib
        matplotlib.use('Agg')
        from matplotlib import pyplot
        os.makedirs(record_dir, exist_ok=True)
        pyplot.imsave(os.path.join(record_dir, f'frame_{self._frame_index:06d}.png'),
                      self._cell.render())
        self._frame_index += 1

    def _now(self):
        nanoseconds = int(round(self._cell.time * 1e9))
        stamp = rclpy.time.Time(nanoseconds=nanoseconds).to_msg()
        return stamp

    def _publish_states(self):
        """
        Publish part_states and joint_states of this step.

        In lockstep mode joint_states waits until the camera (and every participant that takes
        part_states) has acknowledged part_states: the frames the camera publishes for this
        state then reach the executor before the state does, in every run the same.
        """
        self._flush_outcomes()
        self._publish_part_states()
        self._published_at = self._cell.time
        if self.get_parameter('lockstep').value:
            self._joints_pending = self._joint_state_message()
        else:
            self._joints.publish(self._joint_state_message())

    def _joint_state_message(self):
        cell = self._cell
        joints = JointState(name=list(JOINT_NAMES))
        joints.header.stamp = self._now()
        for name in JOINT_NAMES:
            position, velocity, effort = cell.joint_state(name)
            joints.position.append(position)
            joints.velocity.append(velocity)
            joints.effort.append(effort)
        return joints

    def _publish_part_states(self):
        cell = self._cell
        stamp = self._now()
        message = PartStateArray()
        message.header.stamp = stamp
        message.header.frame_id = 'world'
        held = cell.held_part()
        for instance_id, (part_type, _) in sorted(cell.parts.items()):
            position, rotation, linear, angular = cell.part_state(instance_id)
            x, y, z, w = matrix_to_quaternion(rotation)
            message.parts.append(PartState(
                instance_id=instance_id, part_type=part_type,
                pose=Pose(position=Point(x=float(position[0]), y=float(position[1]),
                                         z=float(position[2])),
                          orientation=Quaternion(x=float(x), y=float(y), z=float(z),
                                                 w=float(w))),
                twist=Twist(linear=Vector3(x=float(linear[0]), y=float(linear[1]),
                                           z=float(linear[2])),
                            angular=Vector3(x=float(angular[0]), y=float(angular[1]),
                                            z=float(angular[2]))),
                grasped=held == instance_id))
        self._states.publish(message)
        self._held_part_states = message

    def _report(self, source, command_id, code, message, grasped=0):
        status = MotionStatus(source=source, command_id=command_id, done=True,
                              status=Status(code=code, message=message),
                              grasped_instance_id=int(grasped))
        status.header.stamp = self._now()
        self._publish_with_states(self._status, status)

    # -- commands ----------------------------------------------------------------------------
    def _on_trajectory(self, trajectory):
        """
        Replay a joint trajectory as a joint trajectory controller does.

        It replaces the one in flight, starting at header.stamp (sim time; zero: on receipt); no
        points stop the arm. A malformed one is refused with an error naming the problem, the arm
        holds (JointTrajectory has no status: the commander watches joint_states).
        """
        self._lockstep.command_received()
        try:
            cell = self._cell
            geometry = cell.config.geometry
            problem = trajectory_problem(trajectory, ARM_JOINTS, geometry.lower, geometry.upper)
            if problem is not None:
                self.get_logger().error(f'trajectory refused, the arm holds: {problem}')
                return
            if not trajectory.points:
                cell.stop_arm()
                return
            times, positions = trajectory_arrays(trajectory, ARM_JOINTS)
            stamp = trajectory.header.stamp
            start = stamp.sec + stamp.nanosec * 1e-9 if stamp.sec or stamp.nanosec else None
            cell.follow_trajectory(times, positions, start)
        except InvalidInput as error:
            self.get_logger().error(f'trajectory refused, the arm holds: {error}')
        except Exception as error:
            self.get_logger().error(f'trajectory failed: {type(error).__name__}: {error}')

    def _on_gripper_command(self, command):
        """Open or close the jaws; the result comes on motion_status."""
        self._lockstep.command_received()
        problem = gripper_command_problem(command)
        if problem is not None:
            self._report(MotionStatus.GRIPPER, command.command_id, Status.INVALID_REQUEST,
                         problem)
            return
        try:
            self._gripper(command)
        except InvalidInput as error:
            self._report(MotionStatus.GRIPPER, command.command_id, Status.INVALID_REQUEST,
                         str(error))
        except Exception as error:
            self._report(MotionStatus.GRIPPER, command.command_id, Status.SIM_INTERNAL_ERROR,
                         f'{type(error).__name__}: {error}')

    def _gripper(self, command):
        cell = self._cell
        if command.action == GripperCommand.CLOSE:
            self._closes += 1
            slips = self.get_parameter_or('slip_grasps', Parameter('slip_grasps', value=[]))
            if self._closes in (slips.value or ()):
                friction = self.get_parameter('slip_friction').value
                self.get_logger().warning(f'fault injection: grasp {self._closes} slips (pad '
                                          f'friction {friction})')
                cell.set_pad_friction(friction)
            cell.command_close(command.squeeze_force if command.squeeze_force > 0 else None,
                               bearing_damping=command.bearing_damping
                               if command.bearing_damping > 0 else None)
            self._preempt(MotionStatus.GRIPPER, self._gripper_command, command.command_id)
            self._gripper_command = (command.command_id, command.action, None)
        elif command.action == GripperCommand.OPEN:
            cell.set_pad_friction(None)
            cell.open_gripper(command.opening, wait=False)
            self._preempt(MotionStatus.GRIPPER, self._gripper_command, command.command_id)
            self._gripper_command = (command.command_id, command.action,
                                     cell.time + OPEN_TIMEOUT)

    def _preempt(self, source, pending, command_id):
        """
        Report a command still running when the next one starts as preempted.

        It gets its status now: every command gets one.
        """
        if pending is not None:
            self._report(source, pending[0], Status.MOTION_FAILED,
                         f'preempted by command {command_id} before it was done')

    def _on_belt_speed(self, message):
        """Set the belt speed [m/s] (0 stops it)."""
        self._lockstep.command_received()
        if math.isfinite(message.data) and 0.0 <= message.data <= 0.5:
            watchdog = self._belt_watchdog
            if watchdog.expired(self._cell.time):
                self.get_logger().info('belt speed commands are back: the belt runs')
            self._cell.belt.speed = float(message.data)
            # Read here, at the command rate, rather than at every physics step.
            watchdog.timeout = self.get_parameter('belt_command_timeout').value
            watchdog.command(self._cell.time)
        else:
            self.get_logger().warning(f'belt speed {message.data} refused (0..0.5 m/s)')

    def _on_lockstep_ack(self, message):
        """Take a lockstep participant's acknowledgement (a malformed one is dropped)."""
        stamp, published, handled = (t.sec + t.nanosec * 1e-9 for t in (
            message.header.stamp, message.frame_published, message.frame_handled))
        if not message.participant or len(message.participant) > 256:
            self.get_logger().warning('lockstep_ack dropped: the participant must be a node '
                                      'name of 1..256 characters', throttle_duration_sec=2.0)
            return
        if self._lockstep.acknowledge(message.participant,
                                      Acknowledgement(stamp, published,
                                                      bool(message.handles_frames), handled,
                                                      int(message.commands_sent)),
                                      time.monotonic()) and self.get_parameter('lockstep').value:
            self.get_logger().info(f'lockstep: the world waits for {message.participant} '
                                   f'after each state')

    def _lockstep_hold(self):
        """
        Tell whether the world must wait for a lockstep participant (lockstep mode only).

        A wait longer than a second is logged with its reason (once a second).
        """
        if not self.get_parameter('lockstep').value:   # (set off while a state was held)
            if self._joints_pending is not None:
                self._joints.publish(self._joints_pending)
                self._joints_pending = None
            self._held_since = None
            return False
        if self._published_at is None:
            # The world's first state goes out before it steps: the participants it waits
            # for (lockstep_wait_for) join on it.
            self._publish_states()
        wall = time.monotonic()
        live = self._lockstep.participants(wall)
        for name in sorted(set(self._lockstep_live) - set(live)):
            self.get_logger().warning(f'lockstep: {name} silent for '
                                      f'{self._lockstep.timeout:g} s: the world no longer '
                                      f'waits for it')
        self._lockstep_live = live
        lost = (self._lockstep.lost_commands, self._lockstep.lost_frames)
        if lost != self._lockstep_lost:
            self.get_logger().warning(f'lockstep: {lost[0]} command(s) counted and {lost[1]} '
                                      f'frame(s) published in all never reached the sim or the '
                                      f'executor: not waited for')
            self._lockstep_lost = lost
        # First the participants that take part_states (the camera), then joint_states to
        # all, then all of them.
        reason = self._lockstep.waiting_for(self._published_at, wall,
                                            before_joint_states=self._joints_pending is not None)
        if reason is None and self._joints_pending is not None:
            self._publish_held_joints(wall)
            reason = self._lockstep.waiting_for(self._published_at, wall)
        if reason is None:
            self._held_since = None
            return False
        if self._held_since is None:
            self._held_since = self._resent_at = wall
        elif wall - self._held_since > LOCKSTEP_STALL:
            # Never for ever: whatever holds it (a participant that beats but never gets on),
            # the world steps on, as it would run free.
            self.get_logger().warning(f'lockstep: the world waited {LOCKSTEP_STALL:g} s at '
                                      f'{self._published_at:.3f} s ({reason}): it steps on')
            if self._joints_pending is not None:
                self._publish_held_joints(wall)
            self._held_since = None
            return False
        elif wall - self._resent_at > LOCKSTEP_RESEND:
            # A state can be lost (a subscription not yet matched to the publisher): sent again,
            # it is handled as the same state.
            self._resent_at = wall
            self._states.publish(self._held_part_states)
            if self._joints_pending is None:
                self._joints.publish(self._held_joints)
            if wall - self._held_since > 1.0:
                self.get_logger().warning(f'lockstep: the world waits at '
                                          f'{self._published_at:.3f} s: {reason}',
                                          throttle_duration_sec=1.0)
        return True

    def _publish_held_joints(self, wall):
        """Publish the held joint_states: the second phase of the state's wait begins."""
        self._joints.publish(self._joints_pending)
        self._held_joints, self._joints_pending = self._joints_pending, None
        self._held_since = self._resent_at = wall

    # -- services ----------------------------------------------------------------------------
    def _spawn_part(self, request, response):
        """Drop a part of a library type onto the belt."""
        problem = spawn_problem(request)
        if problem is not None:
            response.status = Status(code=Status.INVALID_REQUEST, message=problem)
            return response
        try:
            definition, part = self._definition(request.part_type)
            if request.random_orientation:
                from scipy.spatial.transform import Rotation
                rotation = Rotation.random(random_state=int(self._rng.integers(1 << 31))
                                           ).as_matrix()
            else:
                o = request.pose.orientation
                rotation = quaternion_to_matrix([o.x, o.y, o.z, o.w])
            # The requested position is the COG's; it starts drop_height above the belt top.
            low = float(np.min((part.vertices - part.com) @ rotation.T[:, 2]))
            centre = np.array([request.pose.position.x, request.pose.position.y,
                               self.get_parameter('drop_height').value - low])
            instance_id = self._ids.next()
            self._cell.add_part(instance_id, request.part_type, part, definition.density,
                                definition.mu, centre - rotation @ part.com, rotation)
            self._journal_do('add', instance_id, request.part_type)
            response.instance_id = instance_id
            response.status = Status(code=Status.SUCCESS, message=f'part {instance_id}')
        except InvalidInput as error:
            response.status = Status(code=Status.INVALID_REQUEST, message=str(error))
        except PivotPlannerError as error:
            response.status = Status(code=Status.SPAWN_FAILED, message=str(error))
        except Exception as error:
            response.status = Status(code=Status.SIM_INTERNAL_ERROR,
                                     message=f'{type(error).__name__}: {error}')
        return response

    def _remove_part(self, request, response):
        """Take a part out of the world (to assembly, or to recirculation)."""
        # A change of the world like a command: lockstep waits for it as for one.
        self._lockstep.command_received()
        if request.instance_id not in self._cell.parts:
            response.status = Status(code=Status.UNKNOWN_INSTANCE,
                                     message=f'no part {request.instance_id} in the world')
        else:
            self._cell.remove_part(request.instance_id)
            self._journal_do('remove', request.instance_id)
            response.status = Status(code=Status.SUCCESS, message='removed')
        return response

    def _reset_world(self, request, response):
        """Rebuild the world: no parts, arm home, sim time 0, reseeded."""
        try:
            # The old world's parts go to recirculation with an event each, on the old world's
            # history before it is dropped: a part the executor had not yet seen would
            # otherwise vanish with no outcome (the fault benchmark lost one so). Now, with what
            # lockstep kept for the next state: that state never comes.
            self._flush_outcomes()
            for instance_id, (part_type, _) in list(self._cell.parts.items()):
                self._publish_removed(instance_id, part_type, 'world reset: removed from the sim')
            self._journal_do('clear')
            if self._cell.parts:
                self._removed.wait_for_all_acked(Duration(seconds=RESET_ACK_WAIT))
            self._build_world(seed=request.seed)
            self._lockstep.new_world()
            self._published_at = None
            self._joints_pending = None
            self._with_states, self._stepping = [], False
            # The latched history is of the old world's parts: a new subscriber must not
            # take it for this one's.
            self.destroy_publisher(self._removed)
            self._removed = self.create_publisher(FeederEvent, 'removed_parts',
                                                  latched_qos(REMOVED_PARTS_KEPT))
            response.status = Status(code=Status.SUCCESS, message='world reset')
        except Exception as error:
            response.status = Status(code=Status.SIM_INTERNAL_ERROR,
                                     message=f'{type(error).__name__}: {error}')
        return response

    def run(self, executor):
        """
        Step the world while active, serving callbacks between steps.

        While not active, only serve callbacks (the lifecycle services among them).
        """
        paced = None   # (factor, wall, sim) when stepping began
        while rclpy.ok(context=executor.context):
            if not self._is_active:
                paced = None
                spin_once_guarded(self, executor, timeout_sec=PAUSED_SPIN)
                continue
            factor = self.get_parameter('real_time_factor').value
            if paced is None or paced[0] != factor:   # activated, or a new factor set
                paced = (factor, time.monotonic(), self._cell.time)
            factor, begin_wall, begin_sim = paced
            spin_once_guarded(self, executor, timeout_sec=0.0)
            if not self._is_active:
                continue   # that callback was a deactivate, or a cleanup
            if self._lockstep_hold():
                spin_once_guarded(self, executor, timeout_sec=LOCKSTEP_SPIN)
                paced = None   # the pace counts from the release
                continue
            self._stepping = True    # until the next state (its outcomes go out with it)
            try:
                self.step()
            except Exception:
                # A shutdown signal between the check and a publish invalidates the context
                # mid-step: stop quietly then, and only then.
                if rclpy.ok(context=executor.context):
                    raise
                break
            if factor > 0.0:
                ahead = (self._cell.time - begin_sim) / factor - (time.monotonic() - begin_wall)
                if ahead > 0.0:
                    time.sleep(ahead)


def main(args=None):
    run_node(WorkcellSimNode, args, spin=lambda node, executor: node.run(executor))


if __name__ == '__main__':
    main()
