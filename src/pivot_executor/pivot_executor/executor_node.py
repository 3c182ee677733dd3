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
executor node: feeds parts with pivot grasps, acting only on the sensor's detections.

For each part that comes to rest in the pick zone it asks the planner for a plan from the
observed orientation, then drives the simulator (or a real cell with the same topics)
through each grasp: approach with the jaws along the grasp axis, close, lift and let the
part pivot, carry it while the wrist turns for the final yaw, set it down, release. After
each grasp it checks the next detection; on a mismatch it re-plans from what it sees, and
after max_attempts failures it sends the part to recirculation with the reason. Every
part ends with exactly one feeder event.

The feeding logic is feeding_machine.FeedingMachine (ROS-free); this node is its adapter:
it validates and converts the messages in (message_conversions), gives them to the machine,
and turns the machine's commands into messages and service calls.

A managed node (pivot_planner.managed_node): configure loads the gripper, the parts and the
ledger and creates the topics, services and the feed_part action; activate starts the picks
(the 20 Hz tick); deactivate pauses them: the belt stops, no new command goes out, the state
is kept (ledger, targets, the part in hand and its grasp sequence); cleanup ends every part
still open with its outcome and closes the ledger. See the package README.
"""

import functools
import math
import os
import threading
import time

from builtin_interfaces.msg import Time as TimeMessage
from pivot_msgs.action import FeedPart
from pivot_msgs.msg import (ExecutorState, FeederEvent, FeederStatistics, GripperCommand,
                            LockstepAck, MotionStatus, PartDetectionArray, Status)
from pivot_msgs.srv import (FeederControl, GetStablePoses, GetStatistics, PlanReorientation,
                            RemovePart, SetTargetPose)
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

from pivot_planner.core import (PivotPlannerError, check_library_dir, list_definitions,
                                load_library_part, read_definition)
from pivot_planner.core.gripper import read_gripper
from pivot_planner.diagnostics import RateMeter, dependency_faults, executor_health
from pivot_planner.managed_node import ManagedNode
from pivot_planner.ros_support import (latched_qos, publish_diagnostics, run_node,
                                       service_qos)

from .arm_trajectory import joint_vector
from .feed_part_server import FeedPartServer
from .feeding import (FAILED, FED, FEEDER_EVENTS_KEPT, RECIRCULATED, REMOVED_PARTS_KEPT,
                      FeedingLedger)
from .executor_parameters import CONFIGURE_TIME, declare_parameters, read_settings
from .feeding_io import (ArmMotion, BeltSpeed, GripperClose, GripperOpen, PartEnded,
                         PlanRequest, PlanWithdrawn)
from .feeding_machine import FeedingMachine
from .ledger_store import LedgerStoreError, open_ledger
from .lockstep_participant import TICK_PERIOD, LockstepParticipant
from .message_conversions import (STATUS_NAMES, feeder_event, phase_value,
                                  plan_answer, sighting, source_name, trajectory_message)
from .validation import (detection_problem, detections_problem, removed_problem,
                         target_problem)

TARGET_CHECK_WAIT = 60.0   # [s] set_target_pose waits this long for each planner answer
# Sim time never goes back in one world: a jump back by more than this [s] is a new world
# (the sim restarted, or reset_world).
WORLD_RESET_JUMP = 0.5
LOCKSTEP_HEARTBEAT = 0.5   # [s of wall time] lockstep: the acknowledgement repeated this often
# Lockstep: the inputs kept for the next state, in the order they are taken, and their bound
# (beyond it, with no state coming, they are taken as they come).
STATUS, REMOVED, FRAME = 0, 1, 2
INPUTS_KEPT = 1000
CLEANUP_REASON = 'feeding cancelled: the executor was cleaned up (lifecycle) before the ' \
                 'part was fed'


def _time_message(seconds):
    """Return a builtin_interfaces/Time of ``seconds`` (>= 0) of sim time."""
    whole = int(seconds)
    return TimeMessage(sec=whole, nanosec=min(int(round((seconds - whole) * 1e9)), 999999999))


def _callback(method):
    """
    Wrap a subscription, timer or future callback: under the lock, errors contained.

    After the check for a new world; an exception it lets out ends the parts in hand as
    failed (FeedingMachine.internal_error) instead of the node. The machine's commands go
    out afterwards in every case.
    """
    @functools.wraps(method)
    def guarded(self, *args):
        with self._lock:
            try:
                self._check_world()
                return method(self, *args)
            except Exception as error:  # a callback must not raise
                self._internal_error(error)
            finally:
                self._dispatch_safely()
                self._acknowledge()
    return guarded


def _service(method):
    """
    Wrap a service callback as _callback does, answering an exception with a status.

    An exception is answered with FEEDER_INTERNAL_ERROR (a client must never wait for an
    answer that does not come).
    """
    @functools.wraps(method)
    def guarded(self, request, response):
        with self._lock:
            try:
                self._check_world()
                return method(self, request, response)
            except Exception as error:  # a service must answer
                self.get_logger().error(f'{method.__name__}: {type(error).__name__}: {error}')
                response.status = Status(code=Status.FEEDER_INTERNAL_ERROR,
                                         message=f'{type(error).__name__}: {error}')
                return response
            finally:
                self._dispatch_safely()
    return guarded


class ExecutorNode(ManagedNode):
    """The feeding state machine over topics; see the package README."""

    def __init__(self, **kwargs):
        super().__init__('executor', configure_time=CONFIGURE_TIME, **kwargs)

        declare_parameters(self)
        self._lock = threading.RLock()
        self.machine = None            # the FeedingMachine, while configured
        self._memory_ledger = None     # the ledger without a file, kept over a cleanup
        # The outcome channel lives in every state: cleanup's own outcomes must get out
        # (a publisher destroyed right after a publish can lose the message). Latched, so that
        # a subscriber that matches late still gets the latest outcomes.
        self._events = self.create_publisher(FeederEvent, 'feeder_events',
                                             latched_qos(FEEDER_EVENTS_KEPT))
        self._remove_client = self.create_client(RemovePart, 'remove_part',
                                                 qos_profile=service_qos())
        self._tick_timer = None        # the picks, while active
        self._lockstep = None          # LockstepParticipant, while configured in lockstep mode
        self._inputs = []              # lockstep: (kind, message) kept for the next state
        # The machine reads its settings from a snapshot, taken again after every change.
        self.add_post_set_parameters_callback(lambda _: self._refresh_settings())
        # Health on the wall clock (pivot_planner.diagnostics): a stopped sim clock is a fault.
        publish_diagnostics(self, self.managed_health(self._health, self._paused_values))
        self.start_managed()

    @property
    def ledger(self):
        """Return the machine's feeding.FeedingLedger while configured, else None."""
        return self.machine.ledger if self.machine is not None else None

    def _settings(self):
        return read_settings(self)

    def _refresh_settings(self):
        with self._lock:
            if self.machine is not None:
                self.machine.settings = self._settings()

    # -- lifecycle ---------------------------------------------------------------------------
    def _configure(self):
        """
        Load the gripper, the parts and the ledger; create the topics, services and action.

        No gripper to drive or no parts library fails the configure (PivotPlannerError).
        """
        gripper = read_gripper(self.get_parameter('gripper_file').value)
        pads = self.get_parameter('pads').value
        self._gripper_model = gripper.with_pads(pads) if pads else gripper
        check_library_dir(self.get_parameter('parts_dir').value)
        parts = self._load_parts()
        ledger = self._open_ledger()
        # Deep request / reply queues (service_qos): a shared planner's replies to every
        # client reach each client, and rclpy's default of 10 lost them under load.
        self._plan_client = self.create_client(PlanReorientation, 'plan_reorientation',
                                               qos_profile=service_qos())
        self._plan_futures = {}        # PlanRequest token -> its Future
        self.machine = FeedingMachine(
            parts, self._gripper_model, ledger, self._settings(), log=self.get_logger(),
            feeding=self.get_parameter('feeding').value,
            # Restarted on a ledger file: the cell goes on as the last run left it.
            restarted=ledger.store is not None,
            planner_ready=self._plan_client.service_is_ready)
        self._feed_part = FeedPartServer(lambda: self.machine, self._lock, self._now,
                                         lambda: self._is_active, self.get_logger(),
                                         CLEANUP_REASON)
        self._wall_start = None
        self._sim_start = None
        # Times are sim time plus the sim time of the worlds before the last reset, so that
        # they never go back (see _check_world).
        self._time_offset = 0.0
        self._last_sim_time = None
        # The sim's lockstep: acknowledge each state handled; the states are the clock.
        self._lockstep = LockstepParticipant() if self.get_parameter('lockstep').value \
            else None
        self._ack = None
        self._inputs = []
        if self._lockstep is not None:
            self._ack = self.create_publisher(LockstepAck, 'lockstep_ack', 10)
            # A heartbeat on the wall clock: the sim waits for a busy executor (awaiting the
            # planner), not for a dead one.
            self._ack_heartbeat = self.create_timer(
                LOCKSTEP_HEARTBEAT, self._acknowledge,
                clock=Clock(clock_type=ClockType.STEADY_TIME))

        # Served by ros2_control's JointTrajectoryController named arm_controller (its
        # ~/joint_trajectory topic), or the sim; completion comes from joint_states. The
        # motion commands are managed publishers: nothing moves while inactive.
        self._arm = self.create_lifecycle_publisher(JointTrajectory,
                                                    'arm_controller/joint_trajectory', 10)
        self._gripper = self.create_lifecycle_publisher(GripperCommand, 'gripper_command', 10)
        self._belt = self.create_lifecycle_publisher(Float64, 'belt_speed', 10)
        self._state = self.create_publisher(ExecutorState, 'executor_state', 10)
        self._detections = self.create_subscription(PartDetectionArray, 'part_detections',
                                                    self._on_detections, 10)
        self.create_subscription(MotionStatus, 'motion_status', self._on_motion_status, 50)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, 10)
        # Latched by the sim: parts removed before this subscription matched arrive too (the
        # ledger takes each part's outcome once, so a repeat is harmless).
        self.create_subscription(FeederEvent, 'removed_parts', self._on_removed,
                                 latched_qos(REMOVED_PARTS_KEPT))
        # set_target_pose awaits the planner: its service, clients and timeout timers are in a
        # reentrant group, so that the answers are taken while it waits (in the default,
        # mutually exclusive group they never would be) and the cell's loop goes on.
        self._target_group = ReentrantCallbackGroup()
        self._poses_client = self.create_client(GetStablePoses, 'get_stable_poses',
                                                callback_group=self._target_group,
                                                qos_profile=service_qos())
        self._target_plan_client = self.create_client(PlanReorientation, 'plan_reorientation',
                                                      callback_group=self._target_group,
                                                      qos_profile=service_qos())
        self.create_service(SetTargetPose, 'set_target_pose', self._set_target_pose,
                            callback_group=self._target_group, qos_profile=service_qos())
        self.create_service(FeederControl, 'feeder_control', self._feeder_control,
                            qos_profile=service_qos())
        self.create_service(GetStatistics, 'get_statistics', self._get_statistics,
                            qos_profile=service_qos())
        self._action = ActionServer(self, FeedPart, 'feed_part', self._feed_part.execute,
                                    goal_callback=self._feed_part.check_goal,
                                    cancel_callback=lambda _: CancelResponse.ACCEPT)
        self._started_wall = time.monotonic()
        self._heard = {'clock': None, 'joint_states': None, 'part_detections': None}
        self._clock_seen = None         # the sim time the health check saw last
        self._camera_rate, self._joints_rate = RateMeter(), RateMeter()
        self._faults, self._last_fault = (), ''

    def _activate(self):
        """Start the picks (again): the machine's waits start again now (resume)."""
        with self._lock:
            self._check_world()
            self._started_wall = time.monotonic()    # dependency timeouts count from here
            self._heard = dict.fromkeys(self._heard)
            self.machine.resume(self._now())
            self._dispatch_safely()
            if self._lockstep is None:   # in lockstep the states tick the machine
                self._tick_timer = self.create_timer(TICK_PERIOD, self._tick)

    def _deactivate(self):
        """
        Pick pause: the belt stops, the tick stops, no command goes out.

        A motion already sent ends as the controller runs it (it is not recalled); a part in the
        jaws stays there, its job and grasp sequence kept for the activation.
        """
        with self._lock:
            if self._tick_timer is not None:
                self.destroy_timer(self._tick_timer)
            self._tick_timer = None
            self._send(BeltSpeed(0.0))
            self._faults = ()   # no dependency is needed while paused (_activate watches anew)
            job = self.machine.job
            if job is not None:
                self.get_logger().info(f'part {job.instance_id} kept in hand (phase '
                                       f'{self.machine.phase}): its grasp goes on at '
                                       f'activation')
            self._publish_state()

    def _release(self):
        """
        End every open part, abort pending goals and close the ledger's file.

        Every part still open ends now, recirculated with the reason, and is taken off the
        belt (remove_part: a part the ledger has closed must not come back as a new arrival);
        pending feed_part goals are aborted; the ledger's file is closed (a memory ledger is
        kept for the next configure: the records are what makes each outcome once).
        """
        with self._lock:
            machine = self.machine
            if machine is None:
                return
            machine.end_all(self._now(), CLEANUP_REASON, 'CANCELLED')
            self._dispatch_safely()
            self._feed_part.abort_all()
            if machine.ledger.store is not None:
                machine.ledger.store.close()   # read again at the next configure
            self._memory_ledger = machine.ledger if machine.ledger.store is None else None
            self.machine = None
            self._lockstep = None   # its publisher and heartbeat go with the configure's
            self._inputs = []

    def _paused_values(self):
        """/diagnostics while inactive: what the executor keeps."""
        with self._lock:
            ledger, job = self.machine.ledger, self.machine.job
            return (('parts_in_flight', str(len(ledger.open_parts()))),
                    ('fed', str(ledger.count(FED))),
                    ('recirculated', str(ledger.count(RECIRCULATED))),
                    ('failed', str(ledger.count(FAILED))),
                    ('part_in_hand', str(job.instance_id) if job is not None else 'none'))

    # -- set-up ------------------------------------------------------------------------------
    def _load_parts(self):
        parts = {}
        parts_dir = self.get_parameter('parts_dir').value
        try:
            files = list_definitions(parts_dir)
        except PivotPlannerError as error:
            self.get_logger().error(str(error))
            return parts
        for path in files:
            try:
                definition = read_definition(path, parts_dir)
                parts[definition.part_id] = load_library_part(definition)
            except PivotPlannerError as error:
                self.get_logger().warning(f'{os.path.basename(path)} skipped: {error}')
        return parts

    def _open_ledger(self):
        path = self.get_parameter('ledger_file').value
        if not path:
            # After a cleanup, the same records: the sim's latched removed_parts repeats its
            # history to the new subscription, and a closed part must not close twice.
            return self._memory_ledger or FeedingLedger()
        try:
            ledger = open_ledger(path)
        except LedgerStoreError as error:
            self.get_logger().error(f'{error}; the ledger is kept in memory only')
            return FeedingLedger()
        self.get_logger().info(f'ledger {path}: {len(ledger.records)} parts, '
                               f'{len(ledger.open_parts())} of them open')
        return ledger

    def _stamp(self):
        """Return the sim time of now as a message stamp (in lockstep: the newest state's)."""
        lockstep = self._lockstep
        if lockstep is not None and lockstep.state_stamp is not None:
            return _time_message(lockstep.state_stamp)
        return self.get_clock().now().to_msg()

    def _now(self):
        lockstep = self._lockstep
        if lockstep is not None and lockstep.state_stamp is not None:
            return lockstep.state_stamp + self._time_offset
        return self.get_clock().now().nanoseconds * 1e-9 + self._time_offset

    def _check_world(self):
        """
        Notice a new world (sim time jumped back) before a callback acts.

        Sim time jumps back when the sim restarted, or on reset_world: the parts of the old
        world are gone, their open jobs end with that reason, and the new world's parts (new
        ids) are taken as they come.
        """
        if self.machine is None:
            return
        lockstep = self._lockstep
        sim_time = lockstep.state_stamp if lockstep is not None and \
            lockstep.state_stamp is not None else self.get_clock().now().nanoseconds * 1e-9
        last, self._last_sim_time = self._last_sim_time, sim_time
        if last is None or sim_time >= last - WORLD_RESET_JUMP:
            return
        self._time_offset += last - sim_time
        self.machine.world_reset(self._now(), f'world reset (sim time went back from '
                                 f'{last:.1f} s to {sim_time:.1f} s: the sim restarted or '
                                 f'reset_world): the part is gone')

    # -- the machine's commands --------------------------------------------------------------
    def _dispatch_safely(self):
        try:
            self._dispatch()
        except Exception as error:  # a callback must not raise
            self.get_logger().error(f'commands not sent: {type(error).__name__}: {error}')

    def _dispatch(self):
        """Turn the machine's commands into messages and service calls, in their order."""
        if self.machine is None:
            return
        while True:
            commands = self.machine.take_commands()
            if not commands:
                return
            for command in commands:
                self._send(command)

    def _command(self, publisher, message):
        """Publish a command to the cell (a managed publisher: only while active)."""
        if not publisher.is_activated:
            return
        publisher.publish(message)
        # Counted for the lockstep only if it can arrive: no subscriber matched, it is lost.
        if self._lockstep is not None and publisher.get_subscription_count() > 0:
            self._lockstep.command_sent()

    def _send(self, command):
        if isinstance(command, ArmMotion):
            self._command(self._arm, trajectory_message(command.trajectory))
        elif isinstance(command, GripperOpen):
            self._command(self._gripper, GripperCommand(command_id=command.command_id,
                                                        action=GripperCommand.OPEN,
                                                        opening=command.opening))
        elif isinstance(command, GripperClose):
            self._command(self._gripper, GripperCommand(
                command_id=command.command_id, action=GripperCommand.CLOSE,
                squeeze_force=command.squeeze_force, bearing_damping=command.bearing_damping))
        elif isinstance(command, BeltSpeed):
            self._command(self._belt, Float64(data=command.speed))
        elif isinstance(command, PlanRequest):
            self._ask_planner(command)
        elif isinstance(command, PlanWithdrawn):
            future = self._plan_futures.pop(command.token, None)
            if future is not None:
                self._plan_client.remove_pending_request(future)
        elif isinstance(command, PartEnded):
            event = feeder_event(command)
            event.header.stamp = self._stamp()
            self._events.publish(event)
            if command.remove and self._remove_client.service_is_ready():
                self._remove_client.call_async(
                    RemovePart.Request(instance_id=command.instance_id))
                # It changes the world (the other parts' contacts): lockstep waits for it.
                if self._lockstep is not None:
                    self._lockstep.command_sent()

    def _ask_planner(self, command):
        request = PlanReorientation.Request(
            part_id=command.part_type, start_kind=PlanReorientation.Request.START_ORIENTATION,
            goal_pose_id=command.goal_pose_id, goal_yaw=command.goal_yaw, mu=command.mu,
            max_steps=command.max_steps, allow_capturing=command.allow_capturing)
        o = request.start_orientation
        o.x, o.y, o.z, o.w = command.quaternion
        future = self._plan_client.call_async(request)
        self._plan_futures[command.token] = future
        future.add_done_callback(lambda f, token=command.token: self._on_plan(f, token))

    @_callback
    def _on_plan(self, future, token):
        if self._plan_futures.pop(token, None) is not future or self.machine is None:
            return
        response = future.result()
        self.machine.plan_answered(self._now(), token,
                                   None if response is None else plan_answer(response))

    def _connected(self):
        """
        Lockstep: whether the executor can take part (it joins the lockstep once it can).

        Its commands reach the sim and the camera's frames reach it: a world that waited for
        it would otherwise lose them while discovery is still matching its connections.
        """
        if self._lockstep.connected:
            return True
        self._lockstep.connected = self._detections.get_publisher_count() > 0 and all(
            publisher.get_subscription_count() > 0
            for publisher in (self._arm, self._gripper, self._belt))
        return self._lockstep.connected

    def _acknowledge(self):
        """
        Lockstep: tell the sim which state is handled (held while a plan is asked for).

        After the commands of the callback have gone out (they are counted in it).
        """
        lockstep = self._lockstep
        if lockstep is None:
            return
        with self._lock:
            try:
                self._publish_acknowledgement(lockstep)
            except Exception as error:  # a callback must not raise
                self.get_logger().error(f'lockstep_ack not sent: {type(error).__name__}: '
                                        f'{error}', throttle_duration_sec=2.0)

    def _publish_acknowledgement(self, lockstep):
        planning = bool(self._plan_futures) or (self.machine is not None and
                                                self.machine.awaiting_planner)
        stamp = lockstep.acknowledgement(planning, time.monotonic())
        if stamp is None or not self._connected():
            return
        ack = LockstepAck(participant=self.get_fully_qualified_name(), handles_frames=True,
                          commands_sent=lockstep.commands_sent % (1 << 32))
        ack.header.stamp = _time_message(stamp)
        ack.frame_handled = _time_message(lockstep.frame_handled)
        self._ack.publish(ack)

    # -- inputs ------------------------------------------------------------------------------
    @_callback
    def _on_detections(self, message):
        """
        Give the machine the frame's sightings; new parts are recorded as arrived.

        Malformed detections are dropped with a warning before they touch any state.
        """
        if not self._lockstep_defers(FRAME, message):
            self._take_detections(message)

    def _take_detections(self, message):
        if self._lockstep is not None:   # handled, if only by dropping it
            stamp = message.header.stamp
            self._lockstep.frame(stamp.sec + stamp.nanosec * 1e-9)
        problem = detections_problem(message.detections)
        if problem is not None:
            self.get_logger().warning(f'detection frame dropped: {problem}',
                                      throttle_duration_sec=2.0)
            return
        self._heard['part_detections'] = time.monotonic()
        self._camera_rate.tick(self._heard['part_detections'])
        sightings = []
        for detection in message.detections:
            problem, quaternion = detection_problem(detection, self.machine.pose_counts)
            if problem is not None:
                self.get_logger().warning(f'detection dropped: {problem}',
                                          throttle_duration_sec=2.0)
                continue
            sightings.append(sighting(detection, quaternion))
        self.machine.sighted(self._now(), sightings,
                             drive=self._is_active and self._sim_start is not None)

    @_callback
    def _on_removed(self, event):
        """
        Give a part the cell sent to recirculation by itself its one outcome.

        Off the belt's end, or onto the floor: even if the camera never saw it.
        """
        if not self._lockstep_defers(REMOVED, event):
            self._take_removed(event)

    def _take_removed(self, event):
        problem = removed_problem(event)
        if problem is not None:
            self.get_logger().warning(f'removed_parts event dropped: {problem}',
                                      throttle_duration_sec=2.0)
            return
        self.machine.removed(self._now(), event.instance_id, event.part_type,
                             STATUS_NAMES.get(event.reason.code, 'NO_DETECTION'),
                             event.reason.message)

    @_callback
    def _on_joint_states(self, message):
        """Give the machine the jaw yaw j1 + j2 + j4 + pi/2, the pads' turn, the arm joints."""
        self._heard['joint_states'] = time.monotonic()
        self._joints_rate.tick(self._heard['joint_states'])
        stamp = message.header.stamp
        tick_due = False
        if self._lockstep is not None:
            # The state's stamp is the executor's clock: a world that went back shows here.
            tick_due = self._lockstep.state_handled(
                stamp.sec + stamp.nanosec * 1e-9,
                holding=bool(self._plan_futures) or self.machine.awaiting_planner)
            self._check_world()
            self._take_inputs()
        values = dict(zip(message.name, message.position))
        speeds = dict(zip(message.name, message.velocity))
        jaw_yaw = values['j1'] + values['j2'] + values['j4'] + math.pi / 2 \
            if all(name in values and math.isfinite(values[name])
                   for name in ('j1', 'j2', 'j4')) else None
        # The pads turn about mirrored axes; their mean is the part's turn in the jaws (each
        # pad alone chatters as it sticks and slips).
        pad_turn = (speeds['jp_l'] - speeds['jp_r']) / 2 \
            if 'jp_l' in speeds and 'jp_r' in speeds else None
        positions = joint_vector(message.name, message.position)
        velocities = joint_vector(message.name, message.velocity) \
            if positions is not None else None
        self.machine.joint_state(self._now(),
                                 stamp.sec + stamp.nanosec * 1e-9 + self._time_offset,
                                 jaw_yaw, pad_turn, positions, velocities,
                                 active=self._is_active)
        if tick_due and self._is_active:
            self._tick()

    @_callback
    def _on_motion_status(self, status):
        """Give the machine the result of a gripper (or arm) command."""
        if not self._lockstep_defers(STATUS, status):
            self._take_motion_status(status)

    def _lockstep_defers(self, kind, message):
        """
        Lockstep: keep an input for the next state, and tell whether it was kept.

        The sim sends a state's statuses and removals, the camera its frames, before that
        state's joint_states, but over different connections: taken in a fixed order with the
        state (_take_inputs), they act on the same state in every run.
        """
        if self._lockstep is None or len(self._inputs) >= INPUTS_KEPT:
            return False
        self._inputs.append((kind, message))
        return True

    def _take_inputs(self):
        """Lockstep: take the inputs kept for this state, statuses, removals, then frames."""
        inputs, self._inputs = sorted(self._inputs, key=lambda entry: entry[0]), []
        take = {STATUS: self._take_motion_status, REMOVED: self._take_removed,
                FRAME: self._take_detections}
        for kind, message in inputs:
            try:
                take[kind](message)
            except Exception as error:  # one input must not drop the others
                self._internal_error(error)

    def _take_motion_status(self, status):
        source = source_name(status.source)
        if source is None:
            self.get_logger().warning(f'motion_status dropped: unknown source '
                                      f'{status.source}', throttle_duration_sec=2.0)
            return
        self.machine.command_result(self._now(), (source, status.command_id),
                                    status.status.code == Status.SUCCESS,
                                    status.status.message, status.grasped_instance_id,
                                    active=self._is_active)

    # -- the clock ---------------------------------------------------------------------------
    @_callback
    def _tick(self):
        """Drive the feeding state machine (20 Hz of sim time)."""
        now = self._now()
        if self._sim_start is None and now > 0:
            self._sim_start, self._wall_start = now, time.monotonic()
        self.machine.tick(now)
        self._publish_state()
        self._feed_part.serve(now)

    def _internal_error(self, error):
        """End the parts in hand as failed with the error; the loop goes on."""
        if self.machine is None:
            self.get_logger().error(f'internal error: {type(error).__name__}: {error}')
            return
        self.machine.internal_error(self._now(), error)

    def _publish_state(self):
        job, machine = self.machine.job, self.machine
        state = ExecutorState(phase=ExecutorState.FAULT if self._faults else
                              phase_value(machine.phase),
                              message='; '.join(self._faults) if self._is_active else
                              'inactive (lifecycle): picks paused', feeding=machine.feeding,
                              active_instance_id=job.instance_id if job else 0,
                              current_step=job.step if job else 0,
                              total_steps=len(job.plan) if job and job.plan else 0)
        state.header.stamp = self.get_clock().now().to_msg()
        self._state.publish(state)

    def _health(self):
        """/diagnostics once a second of wall time; enter or leave FAULT (executor_state)."""
        with self._lock:
            wall = time.monotonic()
            sim = self.get_clock().now().nanoseconds
            if sim != self._clock_seen and self._clock_seen is not None:
                self._heard['clock'] = wall
            self._clock_seen = sim
            faults = dependency_faults(wall, self._started_wall, self._heard,
                                       self.get_parameter('dependency_timeout').value,
                                       self._plan_client.service_is_ready())
            if faults and not self._faults:
                self.get_logger().error(f'FAULT: {"; ".join(faults)}')
            elif self._faults and not faults:
                self.get_logger().info(f'FAULT cleared (was: {"; ".join(self._faults)})')
            self._faults = faults
            if faults:
                self._last_fault = '; '.join(faults)
                # The tick (sim time) stops with the clock; the state must still say FAULT.
                self._publish_state()
            ledger = self.machine.ledger
            return executor_health(
                faults, self.machine.phase, self.machine.feeding, len(ledger.open_parts()),
                ledger.count(FED), ledger.count(RECIRCULATED), ledger.count(FAILED),
                self._camera_rate.rate(wall), self._joints_rate.rate(wall), self._last_fault)

    # -- line supervisor -------------------------------------------------------------------------
    async def _set_target_pose(self, request, response):
        """
        Set the stable pose and yaw parts of a type are fed into.

        A target that no start pose a dropped part lands on can reach (as the planner plans,
        with this executor's mu, max_steps and allow_capturing) is refused UNREACHABLE_GOAL
        with the planner's reasons; when the planner cannot tell (not available, busy), the
        target is set and the message says it was not checked.
        """
        try:
            with self._lock:
                self._check_world()
                problem = target_problem(request.part_type, request.target_pose_id,
                                         request.target_yaw, self.machine.pose_counts)
                known = request.part_type in self.machine.parts
            if not known:
                response.status = Status(code=Status.UNKNOWN_PART, message=problem)
                return response
            if problem is not None:
                response.status = Status(code=Status.INVALID_REQUEST, message=problem)
                return response
            refusal, note = await self._target_refusal(request.part_type,
                                                       request.target_pose_id)
            if refusal is not None:
                response.status = Status(code=Status.UNREACHABLE_GOAL, message=refusal)
                self.get_logger().warning(f'set_target_pose refused: {refusal}')
                return response
            with self._lock:
                self.machine.targets[request.part_type] = (request.target_pose_id,
                                                           request.target_yaw)
            response.status = Status(code=Status.SUCCESS,
                                     message='target set' + (f'; {note}' if note else ''))
        except Exception as error:  # a service must answer
            self.get_logger().error(f'_set_target_pose: {type(error).__name__}: {error}')
            response.status = Status(code=Status.FEEDER_INTERNAL_ERROR,
                                     message=f'{type(error).__name__}: {error}')
        return response

    async def _target_refusal(self, part_type, target):
        """
        Return why no start reaches ``target`` (or None), and a note when it was not checked.

        Asks the planner for the drop probabilities, then for a plan from each start pose a
        part lands on, most likely first, until one is found.
        """
        wait = TARGET_CHECK_WAIT
        if not (self._poses_client.service_is_ready() and
                self._target_plan_client.service_is_ready()):
            return None, 'reachability not checked: the planner is not available'
        poses = await self._answer_within(self._poses_client.call_async(
            GetStablePoses.Request(part_id=part_type)), wait)
        if poses is None or poses.status.code != Status.SUCCESS:
            why = 'no answer' if poses is None else poses.status.message
            return None, f'reachability not checked: stable poses: {why}'
        starts = sorted((p for p in poses.stable_poses if p.probability > 0.0),
                        key=lambda p: -p.probability)
        reasons = []
        for pose in starts:
            answer = await self._answer_within(self._target_plan_client.call_async(
                PlanReorientation.Request(
                    part_id=part_type, start_kind=PlanReorientation.Request.START_POSE_ID,
                    start_pose_id=pose.id, goal_pose_id=target, goal_yaw=0.0,
                    mu=float(self.get_parameter('mu').value),
                    max_steps=int(self.get_parameter('max_steps').value),
                    allow_capturing=bool(self.get_parameter('allow_capturing').value))), wait)
            if answer is None:
                return None, f'reachability not checked: no plan answer in {wait:g} s'
            if answer.status.code == Status.SUCCESS:
                return None, ''
            if answer.status.code != Status.UNREACHABLE_GOAL:
                return None, f'reachability not checked: {answer.status.message}'
            reasons.append(f'from pose {pose.id} ({100.0 * pose.probability:.1f} % of drops): '
                           f'{answer.status.message}')
        if not starts:
            return None, 'reachability not checked: no drop probabilities'
        return (f'no start pose reaches target pose {target} of {part_type!r}: '
                + '; '.join(reasons)), ''

    async def _answer_within(self, future, timeout):
        """
        Return the future's result, or None after ``timeout`` s of wall time.

        A steady timer: the sim clock may stand still.
        """
        done = Future()

        def finish(value):
            if not done.done():
                done.set_result(value)

        timer = self.create_timer(timeout, lambda: finish(None),
                                  callback_group=self._target_group,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        future.add_done_callback(lambda f: finish(f.result()))
        try:
            return await done
        finally:
            self.destroy_timer(timer)

    @_service
    def _feeder_control(self, request, response):
        """Start or stop feeding, or reset the statistics."""
        with self._lock:
            if request.command == FeederControl.Request.START:
                self.machine.set_feeding(True)
            elif request.command == FeederControl.Request.STOP:
                self.machine.set_feeding(False)
            elif request.command == FeederControl.Request.RESET_STATISTICS:
                self.ledger.reset_statistics()
            else:
                response.status = Status(code=Status.INVALID_REQUEST,
                                         message=f'unknown command {request.command}')
                response.feeding = self.machine.feeding
                return response
            response.status = Status(code=Status.SUCCESS, message='ok')
            response.feeding = self.machine.feeding
        return response

    @_service
    def _get_statistics(self, request, response):
        """Answer the statistics: grasps, parts per minute of sim time, real-time factor."""
        with self._lock:
            now = self._now()
            ledger = self.ledger
            reasons = ledger.reasons()
            rtf = 0.0
            if self._sim_start is not None and time.monotonic() > self._wall_start:
                rtf = (now - self._sim_start) / (time.monotonic() - self._wall_start)
            response.statistics = FeederStatistics(
                arrived=len(ledger.records), fed=ledger.count(FED),
                recirculated=ledger.count(RECIRCULATED), failed=ledger.count(FAILED),
                grasps=ledger.grasps(), parts_per_minute=ledger.parts_per_minute(now),
                real_time_factor=rtf, recirculation_reasons=list(reasons),
                recirculation_counts=[int(c) for c in reasons.values()])
            response.status = Status(code=Status.SUCCESS, message='ok')
        return response


def main(args=None):
    # One thread: rclpy's multi-threaded executor spends most of a core on its own
    # bookkeeping at this cell's message rates, and the action server is a coroutine.
    run_node(ExecutorNode, args)


if __name__ == '__main__':
    main()
