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

A managed node (pivot_planner.managed_node): configure loads the gripper, the parts and the
ledger and creates the topics, services and the feed_part action; activate starts the picks
(the 20 Hz tick); deactivate pauses them: the belt stops, no new command goes out, the state
is kept (ledger, targets, the part in hand and its grasp sequence); cleanup ends every part
still open with its outcome and closes the ledger. See the package README.
"""

from collections import OrderedDict
import functools
import math
import os
import threading
import time
from types import SimpleNamespace

from builtin_interfaces.msg import Duration
import numpy as np
from pivot_msgs.action import FeedPart
from pivot_msgs.msg import (ExecutorState, FeederEvent, FeederStatistics,
                            GripperCommand, MotionStatus, PartDetection, PartDetectionArray,
                            Plan, Status)
from pivot_msgs.srv import (FeederControl, GetStablePoses, GetStatistics, PlanReorientation,
                            RemovePart, SetTargetPose)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.task import Future
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pivot_planner.core import (NoTransferGraspError, PivotPlannerError, check_library_dir,
                                list_definitions, load_library_part, read_definition,
                                transfer_grasp)
from pivot_planner.core.gripper import default_gripper_file, read_gripper, transfer_grasp_limits
from pivot_planner.core.orientation import quaternion_to_matrix
from pivot_planner.core.symmetry import part_symmetry
from pivot_planner.diagnostics import RateMeter, dependency_faults, executor_health
from pivot_planner.managed_node import ManagedNode
from pivot_planner.ros_support import (declare_bounded, default_parts_dir, latched_qos,
                                       publish_diagnostics, run_node, service_qos)

from .arm_trajectory import (JOINT_NAMES, GoalTolerance, check_arrival, joint_vector,
                             plan_tool_motion)
from .feeding import FAILED, FED, RECIRCULATED, REMOVED_PARTS_KEPT, FeedingLedger
from .kinematics import ScaraGeometry, UnreachableError
from .ledger_store import LedgerStoreError, open_ledger
from .target_pose import final_set_down, set_down_yaw
from .pivot_motion import (CARRY_SPEED, SETTLED_FOR, SETTLED_SPEED, SWING_SETTLE,
                           bearing_damping, fingers_meet, part_inertia, plan_pivot_motion,
                           squeeze_force)
from .validation import (detection_problem, detections_problem, removed_problem,
                         target_problem)

MOTION_TIMEOUT = 8.0   # [s] a command without a status by then has failed
ARM_GEOMETRY = ScaraGeometry()
ARM_TOLERANCE = GoalTolerance()   # when a trajectory's goal is reached, from joint_states
# A service request can be lost (a response writer not yet matched right after discovery);
# one unanswered this long [s of wall time: planning is computation] is asked again.
PLAN_TIMEOUT = 10.0
TARGET_CHECK_WAIT = 60.0   # [s] set_target_pose waits this long for each planner answer
PLAN_CACHE_SIZE = 256   # plans kept (least recently used dropped)
# Sim time never goes back in one world: a jump back by more than this [s] is a new world
# (the sim restarted, or reset_world).
WORLD_RESET_JUMP = 0.5
VANISHED_AFTER = 3.0    # [s of camera watch] a part not handled and not seen has left the cell
OUTPUT_RADIUS = 0.05    # [m] a part at rest this near the output place was set down there
# Read at configure (the gripper, the parts, the ledger): refused while configured.
CONFIGURE_TIME = ('parts_dir', 'gripper_file', 'pads', 'ledger_file')
CLEANUP_REASON = 'feeding cancelled: the executor was cleaned up (lifecycle) before the ' \
                 'part was fed'


def _callback(method):
    """
    Wrap a subscription, timer or future callback: under the lock, errors contained.

    A subscription, timer or future callback: under the lock, after the check for a new
    world; an exception it lets out ends the parts in hand as failed (_internal_error)
    instead of the node.
    """
    @functools.wraps(method)
    def guarded(self, *args):
        with self._lock:
            try:
                self._check_world()
                return method(self, *args)
            except Exception as error:  # a callback must not raise
                self._internal_error(error)
    return guarded


def _service(method):
    """
    Wrap a service callback as _callback does, answering an exception with a status.

    A service callback: as _callback, but an exception is answered with
    FEEDER_INTERNAL_ERROR (a client must never wait for an answer that does not come).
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
    return guarded


class ExecutorNode(ManagedNode):
    """Feeding logic over topics; see the package README."""

    def __init__(self, **kwargs):
        super().__init__('executor', configure_time=CONFIGURE_TIME, **kwargs)

        def number(name, default, low, high, description):
            declare_bounded(self, name, default, low, high, description)

        number('pick_zone_x_min', 0.42, -2.0, 2.0, 'pick zone on the belt, x lower bound [m]')
        number('pick_zone_x_max', 0.58, -2.0, 2.0, 'pick zone, x upper bound [m]')
        number('belt_half_width', 0.1, 0.0, 1.0, 'the belt (and pick zone) spans |y| up to '
               'this [m]')
        number('belt_speed', 0.1, 0.0, 0.5, 'belt speed while it brings the next part [m/s]')
        number('place_x', 0.49, -2.0, 2.0, 'output place for fed parts, x [m]')
        number('place_y', -0.22, -2.0, 2.0, 'output place, y [m]')
        number('regrasp_x', 0.59, -2.0, 2.0, 'where a multi-step part is set down between '
               'grasps, x [m]')
        number('regrasp_y', -0.22, -2.0, 2.0, 'regrasp spot, y [m]')
        number('rest_timeout', 6.0, 0.5, 60.0, 'longest wait for a part to be seen at rest [s]')
        number('yaw_tolerance', 0.07, 0.0, 3.2, 'largest final yaw error of a fed part [rad] '
               '(modulo the part\'s symmetry)')
        number('tilt_tolerance', 0.087, 0.0, 0.5, 'largest tilt of a fed part off the normal of '
               'a pose of its target\'s class [rad] (the pose sensor\'s classification '
               'tolerance)')
        number('mu', 0.0, 0.0, 10.0, 'friction for planning; 0: the part definition\'s')
        number('plan_cache_time', 120.0, 0.0, 1e6, 'a plan is reused for parts arriving in '
               'the same stable pose for this long [s of sim time]; 0: always ask the planner')
        number('speed_scale', 1.0, 0.05, 1.0, 'fraction of the arm\'s velocity and '
               'acceleration limits for every motion (a hanging part: at most CARRY_SPEED)')
        self.declare_parameter('max_attempts', 3, ParameterDescriptor(
            description='failed grasps before a part goes to recirculation',
            integer_range=[IntegerRange(from_value=1, to_value=20, step=1)]))
        self.declare_parameter('max_yaw_corrections', 2, ParameterDescriptor(
            description='transfers (pick, turn about the vertical, place) that may correct a '
                        'part set down in the target pose but off the target yaw, before that '
                        'counts as a failed attempt',
            integer_range=[IntegerRange(from_value=0, to_value=20, step=1)]))
        self.declare_parameter('max_steps', 4, ParameterDescriptor(
            description='most pivot grasps in a plan',
            integer_range=[IntegerRange(from_value=1, to_value=10, step=1)]))
        self.declare_parameter('allow_capturing', True, ParameterDescriptor(
            description='also plan capturing pivot grasps (set down in the goal pose\'s '
                        'capture region, the part tumbles onto it): fewer grasps per part'))
        self.declare_parameter('parts_dir', default_parts_dir(), ParameterDescriptor(
            description="the planner's parts library (geometry for the tool clearances)"))
        number('camera_timeout', 1.0, 0.1, 60.0, 'no detections for this long [s of sim time]: '
               'the camera is down, the belt holds (and waits for sightings pause) until '
               'detections return')
        number('dependency_timeout', 5.0, 0.5, 600.0, 'an input (the clock, joint_states, '
               'part_detections) silent, or the planner service absent, this long [s of wall '
               'time] is a FAULT (executor_state, /diagnostics) until it is back')
        self.declare_parameter('ledger_file', '', ParameterDescriptor(
            description="SQLite file of the ledger (every part's outcome, the statistics), "
                        "read at configure so that they survive a restart; '' = memory only"))
        self.declare_parameter('feeding', False, ParameterDescriptor(
            description='start feeding at once (else wait for feeder_control START); on a '
                        'ledger_file that has kept a feeding state, that state instead'))
        self.declare_parameter('gripper_file', default_gripper_file(), ParameterDescriptor(
            description='the gripper description YAML (jaws, pads, squeeze limits, bearings)'))
        self.declare_parameter('pads', '', ParameterDescriptor(
            description="the pads of the gripper's set mounted for this run; '' = the "
                        "description's mounted pads"))
        self._lock = threading.RLock()
        self.ledger = None             # a FeedingLedger, while configured
        self._memory_ledger = None     # the ledger without a file, kept over a cleanup
        # The outcome channel lives in every state: cleanup's own outcomes must get out
        # (a publisher destroyed right after a publish can lose the message).
        self._events = self.create_publisher(FeederEvent, 'feeder_events', 50)
        self._remove_client = self.create_client(RemovePart, 'remove_part',
                                                 qos_profile=service_qos())
        self._configured = False       # _configure completed, until _release
        self._tick_timer = None        # the picks, while active
        # Health on the wall clock (pivot_planner.diagnostics): a stopped sim clock is a fault.
        publish_diagnostics(self, self.managed_health(self._health, self._paused_values))
        self.start_managed()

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
        self._parts = self._load_parts()
        # A target is a pose class and a yaw modulo the part's symmetry (target_pose).
        self._symmetries = {part_type: part_symmetry(info.model)
                            for part_type, info in self._parts.items()}
        self._inertias = {part_type: part_inertia(info.model, info.definition.density)
                          for part_type, info in self._parts.items()}
        self._targets = {part_type: (info.definition.default_target_pose,
                                     info.definition.default_target_yaw)
                         for part_type, info in self._parts.items()}
        self._pose_counts = {part_type: len(info.poses)
                             for part_type, info in self._parts.items()}
        self.ledger = self._open_ledger()
        self._detections = {}          # instance id -> (sim time seen, PartDetection)
        self._feeding = bool(self.get_parameter('feeding').value)
        # Restarted on a ledger file: the cell goes on as the last run left it (feeding or
        # not), the part that was in the jaws is released and taken on again, and every part
        # still open is taken on where the camera finds it at rest (_recover_in_hand,
        # _recovered_part).
        kept = self.ledger.store is not None    # a ledger file: what the last run left
        if kept and self.ledger.feeding is not None:
            self._feeding = self.ledger.feeding
        self.ledger.set_feeding(self._feeding)
        in_hand = self.ledger.records.get(self.ledger.in_hand) if kept else None
        self._in_hand_at_restart = in_hand if in_hand is not None and \
            in_hand.outcome is None else None
        self._recovering = {record.instance_id for record in self.ledger.open_parts()} \
            if kept else set()
        if self._in_hand_at_restart is not None:   # (kept in the file until its job ends)
            self._recovering.discard(in_hand.instance_id)
        self._phase = ExecutorState.IDLE
        self._job = None               # the part being fed (SimpleNamespace)
        # The part last set down at the output, until the camera has seen it there at rest
        # (see _hand_off).
        self._verifying = None
        self._queue = []               # remaining actions of the current grasp
        # ('command', {(source, id)}, deadline), ('settle', since, latest) or ('verified',):
        # see _run_action.
        self._waiting = None
        self._command_id = 0
        self._actions_goals = {}       # instance id -> (Future, goal handle, sim time given)
        self._wall_start = None
        self._sim_start = None
        # Times are sim time plus the sim time of the worlds before the last reset, so that
        # they never go back (see _check_world).
        self._time_offset = 0.0
        self._last_sim_time = None
        self._camera_heard_at = None   # last accepted detection frame
        self._camera_back_at = -math.inf   # when detections last came back after a silence
        self._camera_lost_at = None    # since when the camera is silent, while it is

        # Served by ros2_control's JointTrajectoryController named arm_controller (its
        # ~/joint_trajectory topic), or the sim; completion comes from joint_states. The
        # motion commands are managed publishers: nothing moves while inactive.
        self._arm = self.create_lifecycle_publisher(JointTrajectory,
                                                    'arm_controller/joint_trajectory', 10)
        self._arm_joints = None        # (positions, velocities or None) j1..j4 of joint_states
        self._arm_motion = None        # the trajectory in flight: see _send_trajectory
        self._arm_refused = None       # (command key, reason): an arm goal out of reach
        self._arm_goal = None          # the last trajectory's last point
        self._gripper = self.create_lifecycle_publisher(GripperCommand, 'gripper_command', 10)
        self._belt = self.create_lifecycle_publisher(Float64, 'belt_speed', 10)
        self._state = self.create_publisher(ExecutorState, 'executor_state', 10)
        self.create_subscription(PartDetectionArray, 'part_detections', self._on_detections, 10)
        self.create_subscription(MotionStatus, 'motion_status', self._on_motion_status, 50)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, 10)
        # Latched by the sim: parts removed before this subscription matched arrive too (the
        # ledger takes each part's outcome once, so a repeat is harmless).
        self.create_subscription(FeederEvent, 'removed_parts', self._on_removed,
                                 latched_qos(REMOVED_PARTS_KEPT))
        self._jaw_yaw = 0.0
        self._swinging_at = 0.0        # sim time the pads' encoders last showed a swing
        self._settled_speed = SETTLED_SPEED   # [rad/s] the current grasp's settle rule
        self._plan_cache = OrderedDict()  # plan key -> (sim time, Plan): see _request_plan
        # (part type, pose id, mu, least axis height) -> Grasp, or the reason there is none.
        self._transfers = {}
        # Deep request / reply queues (service_qos): a shared planner's replies to every
        # client reach each client, and rclpy's default of 10 lost them under load.
        self._plan_client = self.create_client(PlanReorientation, 'plan_reorientation',
                                               qos_profile=service_qos())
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
        self._action = ActionServer(self, FeedPart, 'feed_part', self._feed_part,
                                    goal_callback=self._check_goal,
                                    cancel_callback=lambda _: CancelResponse.ACCEPT)
        self._started_wall = time.monotonic()
        self._heard = {'clock': None, 'joint_states': None, 'part_detections': None}
        self._clock_seen = None         # the sim time the health check saw last
        self._camera_rate, self._joints_rate = RateMeter(), RateMeter()
        self._faults, self._last_fault = (), ''
        self._configured = True

    def _activate(self):
        """
        Start the picks (again).

        The waits of the part in hand start again now: a command sent before the pause gets
        MOTION_TIMEOUT from here, and if its status came while inactive the grasp sequence goes on
        with the next command.
        """
        with self._lock:
            self._check_world()
            now = self._now()
            self._started_wall = time.monotonic()    # dependency timeouts count from here
            self._heard = dict.fromkeys(self._heard)
            for job in (self._job, self._verifying):
                if job is not None:
                    job.since = now
            if self._waiting is not None and self._waiting[0] == 'command':
                if self._waiting[1]:
                    self._waiting = ('command', self._waiting[1], now + MOTION_TIMEOUT)
                elif self._job is not None:
                    self._next_action(now)
            self._tick_timer = self.create_timer(0.05, self._tick)

    def _deactivate(self):
        """
        Pick pause: the belt stops, the tick stops, no command goes out.

        A motion already sent ends as the controller runs it (it is not recalled); a part in the
        jaws stays there, its job and grasp sequence kept for the activation.
        """
        with self._lock:
            self.destroy_timer(self._tick_timer)
            self._tick_timer = None
            self._belt.publish(Float64(data=0.0))
            self._faults = ()   # no dependency is needed while paused (_activate watches anew)
            if self._job is not None:
                self.get_logger().info(f'part {self._job.instance_id} kept in hand (phase '
                                       f'{self._phase}): its grasp goes on at activation')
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
            if self.ledger is None:
                return
            if self._configured:
                for job in (self._job, self._verifying):
                    if job is not None:
                        self._finish(RECIRCULATED, CLEANUP_REASON, code=Status.CANCELLED,
                                     job=job if job is self._verifying else None)
                now = self._now()
                for record in self.ledger.open_parts():
                    self._close_unhandled(record, CLEANUP_REASON, now)
                    if self._remove_client.service_is_ready():
                        self._remove_client.call_async(
                            RemovePart.Request(instance_id=record.instance_id))
                for done, goal_handle, _ in self._actions_goals.values():
                    if not done.done():
                        goal_handle.abort()
                        done.set_result('released')
            if self.ledger.store is not None:
                self.ledger.store.close()   # read again at the next configure
            self._memory_ledger = self.ledger if self.ledger.store is None else None
            self.ledger, self._configured = None, False
            self._job, self._verifying, self._queue, self._waiting = None, None, [], None

    def _paused_values(self):
        """/diagnostics while inactive: what the executor keeps."""
        with self._lock:
            job = self._job
            return (('parts_in_flight', str(len(self.ledger.open_parts()))),
                    ('fed', str(self.ledger.count(FED))),
                    ('recirculated', str(self.ledger.count(RECIRCULATED))),
                    ('failed', str(self.ledger.count(FAILED))),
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

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9 + self._time_offset

    def _check_world(self):
        """
        Notice a new world (sim time jumped back) before a callback acts.

        Sim time jumps back when the sim restarted, or on reset_world: the parts of the old
        world are gone, their open jobs end with that reason, and the new world's parts (new
        ids) are taken as they come.
        """
        sim_time = self.get_clock().now().nanoseconds * 1e-9
        last, self._last_sim_time = self._last_sim_time, sim_time
        if last is None or sim_time >= last - WORLD_RESET_JUMP:
            return
        self._time_offset += last - sim_time
        reason = (f'world reset (sim time went back from {last:.1f} s to {sim_time:.1f} s: '
                  f'the sim restarted or reset_world): the part is gone')
        self.get_logger().warning(reason)
        for job in (self._job, self._verifying):
            if job is not None:
                self._finish(RECIRCULATED, reason, code=Status.NO_DETECTION,
                             job=job if job is self._verifying else None)
        now = self._now()
        for record in self.ledger.open_parts():
            self._close_unhandled(record, reason, now)
        self._detections.clear()
        self._phase = ExecutorState.IDLE if not self._feeding else \
            ExecutorState.WAITING_FOR_PART

    def _close_unhandled(self, record, reason, now):
        """Recirculate a part that no job holds, with its event."""
        if self.ledger.finish(record.instance_id, RECIRCULATED, reason, now):
            event = FeederEvent(instance_id=record.instance_id, part_type=record.part_type,
                                outcome=FeederEvent.RECIRCULATED,
                                reason=Status(code=Status.NO_DETECTION, message=reason),
                                final_pose_id=PartDetection.NOT_AT_REST,
                                grasps=record.grasps, duration=now - record.arrived)
            event.header.stamp = self.get_clock().now().to_msg()
            self._events.publish(event)
        self._detections.pop(record.instance_id, None)

    # -- the camera's health -----------------------------------------------------------------
    def _camera_live(self, now):
        return self._camera_heard_at is not None and \
            now - self._camera_heard_at <= self.get_parameter('camera_timeout').value

    def _watched(self, now, since):
        """
        Return how long the camera has watched since ``since`` [s].

        A wait for a sighting does not run out while the camera is silent, and starts again
        when it is back.
        """
        if not self._camera_live(now):
            return 0.0
        return now - max(since, self._camera_back_at)

    def _camera_heard(self, now):
        self._heard['part_detections'] = time.monotonic()
        self._camera_rate.tick(self._heard['part_detections'])
        if self._camera_lost_at is not None:
            self.get_logger().info(f'detections back after {now - self._camera_lost_at:.1f} s: '
                                   f'the belt resumes')
            self._camera_lost_at = None
        if not self._camera_live(now):
            self._camera_back_at = now
        self._camera_heard_at = now

    def _watch_camera(self, now):
        """
        Hold the belt (_set_belt) while the camera is silent.

        Parts it carried unseen would pass the pick zone and the belt's end.
        """
        if self._camera_heard_at is not None and self._camera_lost_at is None and \
                not self._camera_live(now):
            self._camera_lost_at = self._camera_heard_at
            self.get_logger().warning(f'no detections for {now - self._camera_heard_at:.1f} s '
                                      f'(the pose sensor is down?): the belt holds')

    # -- inputs ------------------------------------------------------------------------------
    @_callback
    def _on_detections(self, message):
        """
        Remember the newest detection of every part; new parts are recorded as arrived.

        Malformed detections are dropped with a warning before they touch any state.
        """
        with self._lock:
            now = self._now()
            problem = detections_problem(message.detections)
            if problem is not None:
                self.get_logger().warning(f'detection frame dropped: {problem}',
                                          throttle_duration_sec=2.0)
                return
            self._camera_heard(now)
            for detection in message.detections:
                problem, quaternion = detection_problem(detection, self._pose_counts)
                if problem is not None:
                    self.get_logger().warning(f'detection dropped: {problem}',
                                              throttle_duration_sec=2.0)
                    continue
                orientation = detection.pose.orientation
                orientation.x, orientation.y, orientation.z, orientation.w = quaternion
                self._detections[detection.instance_id] = (now, detection)
                if detection.instance_id not in self.ledger.records and \
                        self._in_pick_zone(detection):
                    self.ledger.arrive(detection.instance_id, detection.part_type, now)
            # What the camera sees now decides what the arm does next (take a part on, plan,
            # confirm a set-down): at once, rather than at the next tick (while active).
            if self._is_active and self._sim_start is not None and (
                    self._job is None or self._verifying is not None or
                    (self._waiting is None and not self._queue)):
                self._drive_safely(now)

    @_callback
    def _on_removed(self, event):
        """
        Give a part the cell sent to recirculation by itself its one outcome.

        The cell sent a part to recirculation by itself (off the belt's end, or onto the
        floor): it gets its one outcome here, even if the camera never saw it.
        """
        with self._lock:
            now = self._now()
            problem = removed_problem(event)
            if problem is not None:
                self.get_logger().warning(f'removed_parts event dropped: {problem}',
                                          throttle_duration_sec=2.0)
                return
            self.ledger.arrive(event.instance_id, event.part_type, now)
            if self._job is not None and self._job.instance_id == event.instance_id:
                self._finish(RECIRCULATED, event.reason.message, code=event.reason.code)
                return
            if self._verifying is not None and self._verifying.instance_id == event.instance_id:
                self._finish(RECIRCULATED, event.reason.message, code=event.reason.code,
                             job=self._verifying)
                return
            if self.ledger.finish(event.instance_id, RECIRCULATED, event.reason.message, now):
                event.header.stamp = self.get_clock().now().to_msg()
                self._events.publish(event)
            self._detections.pop(event.instance_id, None)

    @_callback
    def _on_joint_states(self, message):
        """Track the jaw yaw j1 + j2 + j4 + pi/2 (closing direction about the vertical)."""
        self._heard['joint_states'] = time.monotonic()
        self._joints_rate.tick(self._heard['joint_states'])
        values = dict(zip(message.name, message.position))
        speeds = dict(zip(message.name, message.velocity))
        with self._lock:
            if all(name in values and math.isfinite(values[name])
                   for name in ('j1', 'j2', 'j4')):
                self._jaw_yaw = values['j1'] + values['j2'] + values['j4'] + math.pi / 2
            # The pads turn about mirrored axes; their mean is the part's turn in the jaws
            # (each pad alone chatters as it sticks and slips).
            if 'jp_l' in speeds and 'jp_r' in speeds and \
                    abs(speeds['jp_l'] - speeds['jp_r']) / 2 > self._settled_speed:
                stamp = message.header.stamp
                self._swinging_at = max(self._swinging_at, stamp.sec + stamp.nanosec * 1e-9 +
                                        self._time_offset)
            if self._is_active and self._job is not None and self._waiting is not None and \
                    self._waiting[0] == 'settle':
                # At the encoders' rate rather than the tick's: the set-down starts as soon
                # as the swing has settled.
                self._end_settle(self._now())
            positions = joint_vector(message.name, message.position)
            if positions is not None:
                self._arm_joints = (positions, joint_vector(message.name, message.velocity))
                stamp = message.header.stamp
                self._check_arm_motion(stamp.sec + stamp.nanosec * 1e-9 + self._time_offset)

    @_callback
    def _on_motion_status(self, status):
        """Advance the grasp sequence when the awaited gripper command reports."""
        with self._lock:
            self._command_result((status.source, status.command_id),
                                 status.status.code == Status.SUCCESS, status.status.message,
                                 status.grasped_instance_id)

    def _command_result(self, key, succeeded, message, grasped=0):
        """
        Go on with the grasp sequence once the command ``key`` is done, or count the failure.

        The command ``key`` (source, command id) is done: go on with the grasp sequence if
        it was awaited, or count the failed attempt.
        """
        if self._waiting is None or self._waiting[0] != 'command':
            return
        pending = self._waiting[1]
        if key not in pending:
            return
        pending.discard(key)
        job = self._job
        if not succeeded:
            self._waiting = None
            self._grasp_failed(f'motion failed: {message}')
            return
        if key == job.close_command:
            if grasped != job.instance_id:
                self._waiting = None
                self._grasp_failed('missed grasp: the jaws closed without the part')
                return
            job.off_belt = True
        if not pending and self._is_active:
            # Send the next command now rather than on the next tick (while inactive the
            # activation does: _activate).
            self._next_action(self._now())

    def _check_arm_motion(self, now):
        """
        Return the result of the trajectory in flight: reached its goal, failed, or neither.

        Whether the trajectory in flight has reached its goal (joint_states at ``now``
        within the goal tolerance and still) or failed (not so past its end plus the goal
        time): its command's result.
        """
        motion = self._arm_motion
        if motion is None or self._arm_joints is None:
            return
        positions, velocities = self._arm_joints
        arrival = check_arrival(motion.goal, positions, velocities, now - motion.sent,
                                motion.duration, ARM_TOLERANCE)
        if arrival.done:
            self._arm_motion = None
            self._command_result(motion.key, arrival.reached, arrival.message)

    # -- the state machine -------------------------------------------------------------------
    @_callback
    def _tick(self):
        """Drive the feeding state machine (20 Hz of sim time)."""
        now = self._now()
        if self._sim_start is None and now > 0:
            self._sim_start, self._wall_start = now, time.monotonic()
        self._watch_camera(now)
        self._account_vanished(now)
        self._drive(now)
        self._publish_state()
        self._serve_action_goals(now)

    def _drive_safely(self, now):
        try:
            self._drive(now)
        except Exception as error:  # a callback must not raise
            self._internal_error(error)

    def _internal_error(self, error):
        """End the parts in hand as failed with the error; the loop goes on."""
        self.get_logger().error(f'internal error: {type(error).__name__}: {error}')
        try:
            if self._job is not None:
                self._finish(FAILED, f'internal error: {error}')
            if self._verifying is not None:
                self._finish(FAILED, f'internal error: {error}', job=self._verifying)
        except Exception as second:  # the book-keeping itself failed: drop the parts in hand
            self.get_logger().error(f'internal error ending the parts in hand: '
                                    f'{type(second).__name__}: {second}')
            self._job, self._verifying, self._queue, self._waiting = None, None, [], None

    def _drive(self, now):
        """
        Confirm the last set-down, take a part on, start its plan, send its first command.

        Confirm the last set-down, and take a part on, start its (cached) plan and send
        the first command in one go rather than one tick each: a tick is 0.05 s of sim time.
        (_advance also watches the settle and the command deadlines: once every tick.)
        """
        if self._verifying is not None:
            self._check_verifying(now)
        for attempt in range(4):
            if self._job is None:
                self._look_for_part(now)
            job = self._job
            if job is None or (attempt > 0 and self._waiting is not None):
                break
            before = (len(self._queue), job.planning, id(job.plan), job.step)
            self._advance(now)
            if self._job is job and \
                    (len(self._queue), job.planning, id(job.plan), job.step) == before:
                break

    def _centre(self, detection):
        info = self._parts.get(detection.part_type)
        position, rotation = self._pose(detection)
        return position + (rotation @ info.model.com if info else 0.0)

    def _on_belt(self, detection, centre=None):
        centre = self._centre(detection) if centre is None else centre
        return bool(abs(centre[1]) <= self.get_parameter('belt_half_width').value)

    def _in_pick_zone(self, detection):
        centre = self._centre(detection)
        return bool(self.get_parameter('pick_zone_x_min').value <= centre[0] <=
                    self.get_parameter('pick_zone_x_max').value and
                    self._on_belt(detection, centre))

    def _waiting_parts(self, now):
        """Return the detections (last second) of parts in the pick zone without an outcome."""
        return [d for seen, d in self._detections.values()
                if now - seen < 1.0 and self._in_pick_zone(d) and
                self.ledger.records.get(d.instance_id) is not None and
                self.ledger.records[d.instance_id].outcome is None]

    def _run_belt_behind(self, job, now):
        """
        Run the belt while the part being fed is off it, until a part is in the pick zone.

        While the part being fed is off the belt (in the jaws, or set down beside it), the
        belt brings the next part into the pick zone and stops when one is there.
        """
        waiting = any(d.instance_id != job.instance_id for d in self._waiting_parts(now))
        run = self._feeding and job.off_belt and not waiting
        self._set_belt(self.get_parameter('belt_speed').value if run else 0.0)

    @staticmethod
    def _pose(detection):
        p, o = detection.pose.position, detection.pose.orientation
        return np.array([p.x, p.y, p.z]), quaternion_to_matrix([o.x, o.y, o.z, o.w])

    def _new_job(self, record, since):
        return SimpleNamespace(instance_id=record.instance_id, part_type=record.part_type,
                               record=record, since=since, plan=None, step=0,
                               close_command=None, off_belt=False, planning=None,
                               expected_pose=None, final=False, give_up=None)

    def _recover_in_hand(self, now):
        """
        Release the part that was in hand when the last run stopped, and take it on again.

        The jaws may hold it (the camera does not report a held part): they open and the arm
        goes to the safe point, as after a failed grasp; the part is then planned from where
        it comes to rest. The interrupted grasp counts as a failed attempt.
        """
        record, self._in_hand_at_restart = self._in_hand_at_restart, None
        self._job = self._new_job(record, now)
        self._phase = ExecutorState.RELEASE
        self.get_logger().warning(f'part {record.instance_id} was in hand when the executor '
                                  f'stopped: releasing it and taking it on again')
        self._grasp_failed('grasp interrupted by an executor restart', release=True)

    def _recovered_part(self, now):
        """
        Take on a part open at the restart, found at rest off the pick zone; or confirm it fed.

        A part the last run had set down (at the output, or the regrasp spot) has no job that
        would find it there: at the output in its target it is fed, anywhere else it is taken
        on from where it lies. Parts in the pick zone come by the usual way.
        """
        for instance_id in sorted(self._recovering):
            seen = self._detections.get(instance_id)
            record = self.ledger.records.get(instance_id)
            if record is None or record.outcome is not None:
                self._recovering.discard(instance_id)
                continue
            if seen is None or now - seen[0] >= 1.0 or \
                    seen[1].stable_pose_id == PartDetection.NOT_AT_REST or \
                    self._in_pick_zone(seen[1]) or seen[1].part_type not in self._parts:
                continue
            self._recovering.discard(instance_id)
            job = self._new_job(record, seen[0])
            centre = self._centre(seen[1])
            at_output = math.hypot(centre[0] - self.get_parameter('place_x').value,
                                   centre[1] - self.get_parameter('place_y').value) <= \
                OUTPUT_RADIUS
            if at_output and self._final_outcome(seen[1]).failure is None:
                self._job = job
                self._finish(FED, '')
                continue
            self._job = job
            self._phase = ExecutorState.PLANNING
            self.get_logger().info(f'part {instance_id}: found at rest after the restart; '
                                   f'taken on again')
            return True
        return False

    def _look_for_part(self, now):
        if self._in_hand_at_restart is not None and \
                self._in_hand_at_restart.outcome is not None:   # closed meanwhile (a reset)
            self._in_hand_at_restart = None
        if self._in_hand_at_restart is not None:
            if self._arm_joints is not None:     # the release moves the arm
                self._recover_in_hand(now)
            return
        if self._recovering and self._recovered_part(now):
            return
        wanted = set(self._actions_goals)
        # A part awaiting confirmation may have fallen back into the pick zone (a grasp that
        # slipped): it stays with _check_verifying, which takes the arm back to it.
        confirming = self._verifying.instance_id if self._verifying is not None else None
        candidates = [d for d in self._waiting_parts(now)
                      if (self._feeding or d.instance_id in wanted) and
                      d.instance_id != confirming]
        if not candidates:
            self._phase = ExecutorState.WAITING_FOR_PART if self._feeding else \
                ExecutorState.IDLE
            run = self._feeding or self._brings_wanted_part(now)
            self._set_belt(self.get_parameter('belt_speed').value if run else 0.0)
            return
        self._set_belt(0.0)
        detection = min(candidates, key=lambda d: d.instance_id)
        record = self.ledger.records[detection.instance_id]
        # A part seen at rest was not riding the belt then: that sighting already tells its
        # pose, and saves waiting for the next camera frame.
        seen_at = self._detections[detection.instance_id][0]
        since = seen_at if detection.stable_pose_id != PartDetection.NOT_AT_REST else now
        self._job = self._new_job(record, since)
        self._phase = ExecutorState.PLANNING
        self.get_logger().debug(f'part {detection.instance_id}: taken on')

    def _advance(self, now):
        job = self._job
        if job.part_type not in self._parts:
            self._finish(RECIRCULATED, f'unknown part type {job.part_type!r}')
            return
        self._run_belt_behind(job, now)
        if self._waiting is not None:
            kind = self._waiting[0]
            if kind == 'settle':
                self._end_settle(now)
            elif kind == 'command' and now > self._waiting[2]:
                self._waiting = None
                self._grasp_failed('a motion command got no status in time')
            elif kind == 'verified' and self._verifying is None:
                self._next_action(now)
            return
        if self._queue:
            self._run_action(self._queue.pop(0), now)
            return
        if job.planning is not None:
            future, asked = job.planning
            if time.monotonic() - asked > PLAN_TIMEOUT:
                self.get_logger().warning(f'part {job.instance_id}: no answer from the planner '
                                          f'in {PLAN_TIMEOUT:.0f} s; asking again')
                self._plan_client.remove_pending_request(future)
                job.planning = None
                job.since = now
            return
        if job.give_up is not None:
            self._finish(RECIRCULATED, job.give_up[0], code=job.give_up[1])
            return
        if job.final and job.expected_pose is not None and self._verifying is None:
            self._hand_off(job)
            return
        # Nothing queued: observe, then plan or verify.
        seen = self._detections.get(job.instance_id)
        fresh = seen is not None and seen[0] >= job.since
        if not fresh or seen[1].stable_pose_id == PartDetection.NOT_AT_REST:
            if self._watched(now, job.since) > self.get_parameter('rest_timeout').value:
                if job.expected_pose is not None and seen is None:
                    self._finish(RECIRCULATED, 'part lost: not seen after the grasp')
                else:
                    self._finish(RECIRCULATED, 'part not seen at rest in time')
            return
        detection = seen[1]
        if not self._on_belt(detection):
            job.off_belt = True
        target, yaw = self._targets[job.part_type]
        if job.expected_pose is not None:
            if not job.final and detection.stable_pose_id == job.expected_pose:
                job.step += 1
                self._start_grasp(detection, now)
                return
            failure = self._set_down_failure(job, detection)
            if failure is None:
                self._finish(FED, '')
            else:
                self._set_down_went_wrong(detection, failure, now)
            return
        self._request_plan(detection, target, yaw)

    def _end_settle(self, now):
        """
        End the wait for the swing once it has settled (or the wait is over); send the set-down.

        End the wait for the swing once it has settled (or the wait is over), and send
        the set-down.
        """
        _, since, latest = self._waiting
        if now >= latest or now - max(since, self._swinging_at) >= SETTLED_FOR:
            self._next_action(now)

    def _set_down_failure(self, job, detection):
        """Return why the part's last set-down went wrong, seen at rest; None: it is fed."""
        if not job.final:
            return f'expected pose {job.expected_pose}, saw {detection.stable_pose_id}'
        return self._final_outcome(detection).failure

    def _final_outcome(self, detection):
        """Return the part seen at rest against its type's target, up to its symmetry."""
        target, yaw = self._targets[detection.part_type]
        _, rotation = self._pose(detection)
        return final_set_down(self._symmetries[detection.part_type],
                              self._parts[detection.part_type].poses, rotation,
                              detection.stable_pose_id, target, yaw,
                              self.get_parameter('tilt_tolerance').value,
                              self.get_parameter('yaw_tolerance').value)

    def _hand_off(self, job):
        """
        Move the arm on to the next part while the camera confirms this one.

        After the last set-down the arm moves on to the next part while the camera
        confirms this one (_check_verifying). The next part's jaws close only once it has:
        on a failed set-down the arm comes back, and the output place must be free.
        """
        self._verifying = job
        self._job = None
        self._queue = []
        self._waiting = None
        self.ledger.set_in_hand(None)   # set down and released: found at rest after a restart

    def _check_verifying(self, now):
        """
        Give the part set down at the output its outcome once the camera sees it at rest.

        The outcome of the part set down at the output, once the camera sees it at rest;
        a failed set-down takes the arm back from the next part (not yet grasped).
        """
        job = self._verifying
        seen = self._detections.get(job.instance_id)
        if seen is None or seen[0] < job.since or \
                seen[1].stable_pose_id == PartDetection.NOT_AT_REST:
            if self._watched(now, job.since) > self.get_parameter('rest_timeout').value:
                self._finish(RECIRCULATED, 'part lost: not seen after the grasp' if seen is None
                             else 'part not seen at rest in time', job=job)
            return
        failure = self._set_down_failure(job, seen[1])
        if failure is None:
            self._finish(FED, '', job=job)
            return
        if self._waiting is not None and self._waiting[0] == 'command':
            return   # the next part's approach is under way: take the arm back once it stops
        displaced = self._job
        if displaced is not None:
            # Its jaws have not closed (the 'verified' wait): it is taken on again later. Its
            # grasp is not counted if it had begun (it may still have been planning).
            if displaced.expected_pose is not None:
                displaced.record.grasps = max(displaced.record.grasps - 1, 0)
            self.get_logger().info(f'part {displaced.instance_id}: put back for part '
                                   f'{job.instance_id}')
        self._verifying = None
        self._job = job
        self._queue = []
        self._waiting = None
        self._set_down_went_wrong(seen[1], failure, now)

    def _set_down_went_wrong(self, detection, failure, now):
        """
        Handle the part being fed seen at rest, not as its last set-down should have left it.

        In the target pose but off the target yaw it is turned by a transfer (pick, turn about the
        vertical, place), up to max_yaw_corrections times, not counted as a failed attempt;
        anything else is one.
        """
        job = self._job
        if job.final and self._final_outcome(detection).correctable and \
                job.record.yaw_corrections < self.get_parameter('max_yaw_corrections').value:
            job.record.yaw_corrections += 1
            self.get_logger().info(f'part {job.instance_id}: {failure}; turning it by a '
                                   f'transfer (yaw correction {job.record.yaw_corrections})')
            job.plan, job.step = Plan(), 0   # no pivot grasp: a transfer (_start_grasp)
            self._start_grasp(detection, now)
            return
        self._grasp_failed(failure, replan=True)

    def _plan_key(self, part_type, start_pose_id, target, yaw):
        return (part_type, int(start_pose_id), int(target), float(yaw),
                float(self.get_parameter('mu').value),
                int(self.get_parameter('max_steps').value),
                bool(self.get_parameter('allow_capturing').value))

    def _request_plan(self, detection, target, yaw):
        job = self._job
        # A plan depends only on the stable pose a part rests on (its grasps are in the part
        # frame; the motions come from the observed pose), so one answer serves every part
        # that arrives in the same pose.
        key = self._plan_key(job.part_type, detection.stable_pose_id, target, yaw)
        cached = self._plan_cache.get(key)
        if cached is not None and self._now() - cached[0] <= \
                self.get_parameter('plan_cache_time').value:
            self._plan_cache.move_to_end(key)
            self._begin_plan(cached[1], detection)
            return
        if not self._plan_client.service_is_ready():
            if self._now() - job.since > self.get_parameter('rest_timeout').value:
                self._finish(RECIRCULATED, 'planner unavailable',
                             code=Status.PLANNER_UNAVAILABLE)
            return
        request = PlanReorientation.Request(
            part_id=job.part_type, start_kind=PlanReorientation.Request.START_ORIENTATION,
            start_orientation=detection.pose.orientation, goal_pose_id=target, goal_yaw=yaw,
            mu=self.get_parameter('mu').value, max_steps=self.get_parameter('max_steps').value,
            allow_capturing=self.get_parameter('allow_capturing').value)
        self._phase = ExecutorState.PLANNING
        future = self._plan_client.call_async(request)
        job.planning = (future, time.monotonic())
        future.add_done_callback(
            lambda f, d=detection, r=request: self._on_plan_safely(f, d, r))

    @_callback
    def _on_plan_safely(self, future, detection, request):
        self._on_plan(future, detection, request)

    def _on_plan(self, future, detection, request):
        with self._lock:
            job = self._job
            if job is None or job.planning is None or job.planning[0] is not future:
                return   # the answer to a request given up on, or for a part that has ended
            job.planning = None
            response = future.result()
            if response is None:
                job.since = self._now()
                return
            code = response.status.code
            if code == Status.NOT_AT_REST or (code == Status.SUCCESS and
                                              not response.start_at_rest):
                # Moving or leaning: plan again once the part is seen at rest.
                job.since = self._now()
                return
            if code != Status.SUCCESS:
                self._finish(RECIRCULATED, f'no plan: {response.status.message}',
                             code=code)
                return
            self._plan_cache[self._plan_key(request.part_id, response.classified_start_pose_id,
                                            request.goal_pose_id, request.goal_yaw)] = \
                (self._now(), response.plan)
            while len(self._plan_cache) > PLAN_CACHE_SIZE:
                self._plan_cache.popitem(last=False)
            self._begin_plan(response.plan, detection)

    def _begin_plan(self, plan, detection):
        job = self._job
        job.plan = plan
        job.step = 0
        self._start_grasp(detection, self._now())

    def _start_grasp(self, detection, now):
        """Queue the commands of the current plan step (or a transfer if none is left)."""
        job = self._job
        info = self._parts[job.part_type]
        position, rotation = self._pose(detection)
        target, yaw = self._targets[job.part_type]
        steps = job.plan.steps
        if job.step >= len(steps):
            # In the target's class (the planner's empty plan, or a yaw correction): a
            # transfer keeps it on the pose it rests on.
            resting = self._final_outcome(detection).check.pose_id
            grasp = self._transfer_grasp(job.part_type, resting)
            if isinstance(grasp, str):
                self._finish(RECIRCULATED, f'in the target pose, but {grasp}',
                             code=Status.UNREACHABLE_GOAL)
                return
            goal_pose, final, tumble = info.poses[resting], True, None
        else:
            message = steps[job.step].grasp
            vector = lambda v: np.array([v.x, v.y, v.z])  # noqa: E731
            grasp = SimpleNamespace(contact_positive=vector(message.contact_positive),
                                    contact_negative=vector(message.contact_negative),
                                    axis=vector(message.axis),
                                    hang_distance=message.hang_distance,
                                    configuration=vector(message.pivot_configuration))
            goal_pose = info.poses[steps[job.step].pose_after]
            turn = steps[job.step].tumble_rotation
            tumble = quaternion_to_matrix([turn.x, turn.y, turn.z, turn.w]) \
                if message.capturing else None
            final = job.step == len(steps) - 1
        gripper = self._gripper_model
        place = (self.get_parameter('place_x').value, self.get_parameter('place_y').value) \
            if final else (self.get_parameter('regrasp_x').value,
                           self.get_parameter('regrasp_y').value)
        # The last set-down turns to the target's equivalent on the goal pose (a pose of the
        # target's class) nearest the yaw it lands at: the least turn modulo the symmetry.
        final_yaw = lambda natural, pose=goal_pose.id, group=self._symmetries[  # noqa: E731
            job.part_type]: set_down_yaw(group, info.poses, target, yaw, pose, natural)
        motion = plan_pivot_motion(position, rotation, grasp, info.model, goal_pose,
                                   final_yaw if final else None, place, tumble,
                                   squeeze_force(info.mass, info.definition.mu, gripper),
                                   bearing_damping(self._inertias[job.part_type], info.mass,
                                                   grasp, gripper), gripper)
        speed = self.get_parameter('speed_scale').value
        # Parallel jaws: psi and psi + pi grasp alike; take the one nearer the wrist's yaw.
        jaw_yaw = motion.jaw_yaw
        if abs(math.remainder(jaw_yaw - self._jaw_yaw, 2 * math.pi)) > math.pi / 2:
            jaw_yaw += math.pi
        carried_yaw = jaw_yaw + motion.wrist_turn
        opening = min(motion.opening, self._gripper_model.max_opening)
        blocker = self._part_in_the_jaws_way(job.instance_id, motion.grasp_point, jaw_yaw,
                                             opening)
        if blocker is not None:
            self._finish(RECIRCULATED, f'part {blocker} lies where the open jaws would go',
                         code=Status.JAWS_BLOCKED)
            return
        self._queue = [
            ('together', [('open', opening), ('arm', motion.approach_point, jaw_yaw, speed)],
             ExecutorState.APPROACH),
            # The part set down before this one is confirmed before these jaws close.
            ('verified', ExecutorState.APPROACH),
            ('arm', motion.grasp_point, jaw_yaw, speed, ExecutorState.GRASP),
            ('close', motion.squeeze, motion.bearing_damping, ExecutorState.GRASP),
            # The lift clears the whole sweep of the swing (pivot_motion), so the part may
            # go on swinging while it is carried.
            ('arm', motion.approach_point, jaw_yaw, speed, ExecutorState.PIVOT),
            ('arm', motion.place_above, carried_yaw, min(speed, CARRY_SPEED),
             ExecutorState.ROTATE),
            ('settle', SWING_SETTLE, ExecutorState.ROTATE),
            ('arm', motion.place_point, carried_yaw, speed, ExecutorState.PLACE),
            ('open', opening, ExecutorState.RELEASE),
            ('arm', motion.retreat_point, carried_yaw, speed, ExecutorState.RELEASE),
        ]
        self._settled_speed = motion.settled_speed
        self.ledger.set_in_hand(job.instance_id)
        job.expected_pose = goal_pose.id
        job.final = final
        job.record.grasps += 1
        job.since = now

    def _transfer_grasp(self, part_type, pose_id):
        """
        Return the transfer grasp for a part of ``part_type`` in pose ``pose_id`` (cached).

        The transfer grasp (pivot_planner.core.transfer_grasp) that keeps a part of
        ``part_type`` in pose ``pose_id``, or the reason there is none (str); computed once.
        """
        info = self._parts[part_type]
        mu = self.get_parameter('mu').value or info.definition.mu
        key = (part_type, pose_id, mu)
        if key not in self._transfers:
            # The mounted pads' reach: the same limits as the planner's pivot grasps.
            limits = transfer_grasp_limits(self._gripper_model)
            try:
                self._transfers[key] = transfer_grasp(info.model, info.poses[pose_id], mu,
                                                      limits)
            except NoTransferGraspError as error:
                self._transfers[key] = str(error)
        return self._transfers[key]

    def _part_in_the_jaws_way(self, instance_id, grasp_point, jaw_yaw, opening):
        """
        Return another part a finger of the opened jaws would come down on, or None.

        Another part on the table (seen in the last second, without an outcome) that a
        finger of the jaws opened to ``opening`` would come down on at ``grasp_point``, or
        None.
        """
        now = self._now()
        for other, (seen, detection) in self._detections.items():
            info = self._parts.get(detection.part_type)
            record = self.ledger.records.get(other)
            if other == instance_id or info is None or now - seen >= 1.0 or \
                    (record is not None and record.outcome is not None):
                continue
            position, rotation = self._pose(detection)
            if fingers_meet(info.model.vertices @ rotation.T + position, grasp_point, jaw_yaw,
                            opening, self._gripper_model):
                return other
        return None

    def _next_action(self, now):
        """Start the next action of the grasp, if any, once the awaited step is done."""
        self._waiting = None
        if self._queue:
            self._run_action(self._queue.pop(0), now)

    def _run_action(self, action, now):
        kind = action[0]
        self._phase = action[-1]
        # Only detections after the last action began tell where the part is now: while it
        # is held the camera does not report it.
        self._job.since = now
        if kind == 'settle':
            self._waiting = ('settle', now, now + action[1])
        elif kind == 'verified':
            if self._verifying is not None:
                self._waiting = ('verified',)
            else:
                self._next_action(now)
        elif kind == 'together':
            self._waiting = ('command', {self._send(part) for part in action[1]},
                             now + MOTION_TIMEOUT)
        else:
            self._waiting = ('command', {self._send(action)}, now + MOTION_TIMEOUT)
        if self._arm_refused is not None and self._waiting is not None:
            # An arm goal out of reach: nothing was sent, the command has failed.
            (key, reason), self._arm_refused = self._arm_refused, None
            self._command_result(key, False, reason)

    def _send(self, action):
        """Publish one arm or gripper command; returns (source, command id) of its status."""
        kind = action[0]
        self._command_id += 1
        if kind == 'arm':
            key = (MotionStatus.ARM, self._command_id)
            self._send_trajectory(key, action[1], action[2], action[3])
            return key
        if kind == 'open':
            self._gripper.publish(GripperCommand(command_id=self._command_id,
                                                 action=GripperCommand.OPEN,
                                                 opening=float(action[1])))
            return MotionStatus.GRIPPER, self._command_id
        self._job.close_command = (MotionStatus.GRIPPER, self._command_id)
        self._gripper.publish(GripperCommand(command_id=self._command_id,
                                             action=GripperCommand.CLOSE,
                                             squeeze_force=float(action[1]),
                                             bearing_damping=float(action[2] or 0.0)))
        return MotionStatus.GRIPPER, self._command_id

    def _send_trajectory(self, key, point, jaw_yaw, speed):
        """
        Publish the joint trajectory that puts the jaw centre at ``point`` along ``jaw_yaw``.

        Publish the joint trajectory that puts the jaw centre at world ``point`` closing
        along exactly ``jaw_yaw`` (the wrist turn of least travel: a held part turns with the
        wrist; the jaw symmetry is chosen in _start_grasp), elbow left; it replaces the one in
        flight. An unreachable goal is refused here (nothing is published), as is a motion
        from joints not yet heard of.
        """
        self._arm_motion = None
        if self._arm_joints is None:
            self._arm_refused = (key, 'no joint_states yet: the arm position is unknown')
            return
        measured = self._arm_joints[0]
        previous = self._arm_goal
        # From the setpoint the controller holds (the last goal, once reached): a motion
        # from the measured joints would first jump by the tracking error.
        start = previous if previous is not None and bool(
            (np.abs(measured - previous) <= np.asarray(ARM_TOLERANCE.position)).all()) \
            else measured
        try:
            trajectory = plan_tool_motion(ARM_GEOMETRY, point, jaw_yaw, start, float(speed))
        except (UnreachableError, ValueError) as error:
            self._arm_refused = (key, f'unreachable pose: {error}')
            return
        message = JointTrajectory(joint_names=list(JOINT_NAMES))   # stamp 0: start on receipt
        for t, positions, velocities, accelerations in zip(
                trajectory.times, trajectory.positions, trajectory.velocities,
                trajectory.accelerations):
            seconds = int(t)
            message.points.append(JointTrajectoryPoint(
                positions=positions.tolist(), velocities=velocities.tolist(),
                accelerations=accelerations.tolist(),
                time_from_start=Duration(sec=seconds,
                                         nanosec=min(int(round((t - seconds) * 1e9)),
                                                     999999999))))
        self._arm.publish(message)
        self._arm_goal = trajectory.goal
        self._arm_motion = SimpleNamespace(key=key, goal=trajectory.goal,
                                           duration=trajectory.duration, sent=self._now())

    def _grasp_failed(self, reason, replan=True, release=None):
        """
        Count a failed attempt; re-plan from the next detection, or recirculate.

        ``release``: open the jaws and take the arm clear first (default: if the grasp
        sequence was under way).
        """
        job = self._job
        job.record.attempts += 1
        self.ledger.update(job.record)
        self.get_logger().warning(f'part {job.instance_id}: {reason} '
                                  f'(attempt {job.record.attempts})')
        release = bool(self._queue) if release is None else release
        self._queue = [('open', self._gripper_model.max_opening, ExecutorState.RELEASE),
                       ('arm', self._safe_point(), 0.0, self.get_parameter('speed_scale').value,
                        ExecutorState.RELEASE)] if release else []
        job.plan, job.expected_pose, job.step, job.final = None, None, 0, False
        job.off_belt = False   # until it is seen again: it may have fallen back on the belt
        job.since = self._now()
        if job.record.attempts >= self.get_parameter('max_attempts').value:
            self._give_up(f'{job.record.attempts} failed attempts; last: {reason}',
                          Status.GRASP_LOST)

    def _give_up(self, reason, code):
        """
        Recirculate the part being fed, once the arm is clear.

        A job must not end with the jaws where a motion stopped, in the belt's way.
        """
        if self._queue:
            self._job.give_up = (reason, code)
        else:
            self._finish(RECIRCULATED, reason, code=code)

    def _safe_point(self):
        return np.array([self.get_parameter('place_x').value,
                         self.get_parameter('place_y').value, 0.15])

    def _finish(self, outcome, reason, code=None, job=None):
        """
        Record the part's one outcome, publish its event, take it out of the cell.

        The part is the one being fed, or ``job``, the one awaiting confirmation at the
        output.
        """
        verifying = job is not None
        job = job if verifying else self._job
        now = self._now()
        if self.ledger.finish(job.instance_id, outcome, reason, now):
            target, _ = self._targets.get(job.part_type, (0, 0.0))
            seen = self._detections.get(job.instance_id)
            event = FeederEvent(instance_id=job.instance_id, part_type=job.part_type,
                                outcome={FED: FeederEvent.FED,
                                         RECIRCULATED: FeederEvent.RECIRCULATED,
                                         FAILED: FeederEvent.FAILED}[outcome],
                                reason=Status(code=code if code is not None else (
                                    Status.SUCCESS if outcome == FED else
                                    Status.FEEDER_INTERNAL_ERROR), message=reason),
                                target_pose_id=target,
                                final_pose_id=seen[1].stable_pose_id if seen else
                                PartDetection.NOT_AT_REST,
                                grasps=job.record.grasps, duration=now - job.record.arrived)
            event.header.stamp = self.get_clock().now().to_msg()
            self._events.publish(event)
            self.get_logger().info(f'part {job.instance_id} ({job.part_type}): {outcome}'
                                   f'{": " + reason if reason else ""}')
            if self._remove_client.service_is_ready():
                self._remove_client.call_async(RemovePart.Request(instance_id=job.instance_id))
        self._detections.pop(job.instance_id, None)
        if verifying:
            self._verifying = None
            return
        self._job = None
        self._queue = []
        self._waiting = None
        self.ledger.set_in_hand(None)

    def _account_vanished(self, now):
        """
        Account the parts the camera has lost for VANISHED_AFTER s as gone on the belt.

        A part not handled that the camera has not seen for VANISHED_AFTER s of its watch
        left the cell on the belt.
        """
        handled = {job.instance_id for job in (self._job, self._verifying,
                                               self._in_hand_at_restart) if job is not None}
        for record in self.ledger.open_parts():
            if record.instance_id in handled:
                continue
            seen = self._detections.get(record.instance_id)
            if self._watched(now, seen[0] if seen else -math.inf) > VANISHED_AFTER:
                self._close_unhandled(record, 'passed the pick zone unfed', now)

    def _set_belt(self, speed):
        """Command the belt; it holds while the camera is silent (_watch_camera)."""
        if not self._camera_live(self._now()):
            speed = 0.0
        self._belt.publish(Float64(data=float(speed)))

    def _publish_state(self):
        job = self._job
        state = ExecutorState(phase=ExecutorState.FAULT if self._faults else self._phase,
                              message='; '.join(self._faults) if self._is_active else
                              'inactive (lifecycle): picks paused', feeding=self._feeding,
                              active_instance_id=job.instance_id if job else 0,
                              current_step=job.step if job else 0,
                              total_steps=len(job.plan.steps) if job and job.plan else 0)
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
            names = {value: name for name, value in vars(ExecutorState).items()
                     if name.isupper() and isinstance(value, int)}
            return executor_health(
                faults, names.get(self._phase, str(self._phase)), self._feeding,
                len(self.ledger.open_parts()), self.ledger.count(FED),
                self.ledger.count(RECIRCULATED), self.ledger.count(FAILED),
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
                                         request.target_yaw, self._pose_counts)
            if request.part_type not in self._parts:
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
                self._targets[request.part_type] = (request.target_pose_id, request.target_yaw)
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
                self._feeding = True
                self.ledger.set_feeding(True)
            elif request.command == FeederControl.Request.STOP:
                self._feeding = False
                self.ledger.set_feeding(False)
            elif request.command == FeederControl.Request.RESET_STATISTICS:
                self.ledger.reset_statistics()
            else:
                response.status = Status(code=Status.INVALID_REQUEST,
                                         message=f'unknown command {request.command}')
                response.feeding = self._feeding
                return response
            response.status = Status(code=Status.SUCCESS, message='ok')
            response.feeding = self._feeding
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

    def _check_goal(self, goal):
        """
        Accept a feed_part goal only with a target the part type has, and only while active.

        Accept a feed_part goal only with a target the part type has (a bad one would
        stay the type's target for later parts), and only while active.
        """
        if not self._is_active:
            self.get_logger().warning(f'feed_part goal for part {goal.instance_id} rejected: '
                                      f'the executor is not active')
            return GoalResponse.REJECT
        with self._lock:
            problem = target_problem(goal.part_type, goal.target_pose_id, goal.target_yaw,
                                     self._pose_counts)
        if problem is not None:
            self.get_logger().warning(f'feed_part goal for part {goal.instance_id} rejected: '
                                      f'{problem}')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _feed_part(self, goal_handle):
        """
        Feed one detected part into the given target (action); the result once it has ended.

        A coroutine: it waits on a future that the tick sets (_serve_action_goals), so one
        thread serves the action and the feeding loop alike.
        """
        goal = goal_handle.request
        self.get_logger().info(f'feed_part goal: part {goal.instance_id} ({goal.part_type}) to '
                               f'pose {goal.target_pose_id}')
        done = Future()
        with self._lock:
            self._targets[goal.part_type] = (goal.target_pose_id, goal.target_yaw)
            self._actions_goals[goal.instance_id] = (done, goal_handle, self._now())
        await done
        if done.result() == 'released':   # cleanup aborted it (_release)
            return FeedPart.Result(status=Status(code=Status.CANCELLED,
                                                 message=CLEANUP_REASON))
        with self._lock:
            self._actions_goals.pop(goal.instance_id, None)
            record = self.ledger.records.get(goal.instance_id)
        if done.result() == 'cancelled':
            goal_handle.canceled()
            return FeedPart.Result(status=Status(code=Status.CANCELLED, message='cancelled'))
        if record is None or record.outcome is None:
            goal_handle.abort()
            return FeedPart.Result(status=Status(code=Status.NO_DETECTION,
                                                 message=done.result()))
        goal_handle.succeed()
        outcome = {FED: FeederEvent.FED, RECIRCULATED: FeederEvent.RECIRCULATED,
                   FAILED: FeederEvent.FAILED}[record.outcome]
        return FeedPart.Result(
            status=Status(code=Status.SUCCESS if record.outcome == FED else
                          Status.WRONG_FINAL_POSE, message=record.reason or 'fed'),
            event=FeederEvent(instance_id=record.instance_id, part_type=record.part_type,
                              outcome=outcome, grasps=record.grasps))

    def _serve_action_goals(self, now):
        """
        Give feedback to the goal being fed; end the goals that are over.

        Feedback for the goal whose part is being fed; end cancelled goals, goals whose
        part has its outcome, and goals whose part does not come into the pick zone within
        rest_timeout (it is not in the cell, or lies beyond the pick zone).
        """
        for instance_id, (done, goal_handle, given) in list(self._actions_goals.items()):
            if done.done():
                continue
            record = self.ledger.records.get(instance_id)
            job = self._job
            if goal_handle.is_cancel_requested:
                done.set_result('cancelled')
            elif record is not None and record.outcome is not None:
                done.set_result('ended')
            elif job is not None and job.instance_id == instance_id:
                goal_handle.publish_feedback(FeedPart.Feedback(
                    phase=self._phase, current_step=job.step,
                    total_steps=len(job.plan.steps) if job.plan else 0))
            elif record is None and now - given > self.get_parameter('rest_timeout').value:
                done.set_result(f'part {instance_id} did not come into the pick zone in '
                                f'{now - given:.1f} s')

    def _brings_wanted_part(self, now):
        """Tell whether a feed_part goal's part lies upstream of the pick zone (belt brings it)."""
        zone_start = self.get_parameter('pick_zone_x_min').value
        for instance_id in self._actions_goals:
            seen = self._detections.get(instance_id)
            if seen is None or now - seen[0] >= 1.0:
                continue
            centre = self._centre(seen[1])
            if centre[0] < zone_start and self._on_belt(seen[1], centre):
                return True
        return False


def main(args=None):
    # One thread: rclpy's multi-threaded executor spends most of a core on its own
    # bookkeeping at this cell's message rates, and the action server is a coroutine.
    run_node(ExecutorNode, args)


if __name__ == '__main__':
    main()
