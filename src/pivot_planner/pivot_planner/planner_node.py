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
pivot_planner node: stable poses, transition matrices and reorientation plans as services.

A thin layer over planning_service: it declares and validates parameters, translates
messages, maps the core's exceptions to status codes, and publishes RViz markers.
"""

import contextlib
import threading
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from pivot_msgs.msg import Status
from pivot_msgs.srv import (GetStablePoses, GetTransitionMatrix, ListParts, LoadPart,
                            PlanReorientation)
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from . import message_conversions as convert
from .core import DEFAULT_TRANSIENT_DEPTH, GripperLimits, PivotPlannerError, check_library_dir
from .core.gripper import default_gripper_file, read_gripper
from .core.orientation import rest_rotation
from .core.transition_graph import plan_lengths
from .diagnostics import RateMeter, planner_health
from .marker_mesh import decimate
from .computations import PlannerBusyError, StillComputingError
from .planning_service import PartsLibrary, PlannerSettings
from .readiness import Preparation
from .result_store import ResultStore
from .ros_support import (default_parts_dir, latched_qos, leveled_log, publish_diagnostics,
                          run_node, service_qos)

LATCHED = latched_qos()
# Stable pose markers: the first (most stable) poses, and the triangles of all of them
# together (decimated, see marker_mesh).
MAX_POSE_MARKERS = 64
MAX_MARKER_TRIANGLES = 40000
PAD_CHOICE_WAIT = 1.0   # [s] load_part waits this long for the pad choice, then reports it later
# [s] the longest load_part waits for the part's feedability report (it needs the capturing
# grasps: seconds for the sample parts, minutes for the 112-pose pinion).
FEEDABILITY_WAIT = 5.0


class PlannerNode(Node):
    """
    The planner node: the planning service's services and its markers.

    Serves list_parts, load_part, get_stable_poses, get_transition_matrix and
    plan_reorientation; publishes stable_pose_markers and plan_markers (latched).
    """

    def __init__(self, **kwargs):
        super().__init__('pivot_planner', **kwargs)
        self._declare_parameters()
        # Refused at start-up (run_node: one line, exit 1): a node serving no parts.
        check_library_dir(self.get_parameter('parts_dir').value)
        self._library_lock = threading.Lock()
        try:
            settings = self._settings()
        except PivotPlannerError as error:   # a bad gripper description: nothing to plan with
            self.get_logger().fatal(str(error))
            raise SystemExit(2) from None
        # Refused at start-up too: another application's database as the store (a file it
        # cannot write is a warning: results in memory).
        path = self.get_parameter('result_store').value
        self._store = ResultStore(path, warn=self.get_logger().warning) if path else None
        if self._store is not None:
            self.get_logger().info(f'result store {self._store.path}: '
                                   f'{self._store.count()} results')
        self._library = PartsLibrary(settings, store=self._store)
        self._preparation = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Every request in its own thread: a cached answer never waits for a new matrix. The
        # request queues hold a burst of many clients (service_qos; rclpy's default lost
        # requests beyond 10 waiting).
        services = ReentrantCallbackGroup()
        for kind, name, callback in (
                (ListParts, 'list_parts', self._list_parts),
                (LoadPart, 'load_part', self._load_part),
                (GetStablePoses, 'get_stable_poses', self._get_stable_poses),
                (GetTransitionMatrix, 'get_transition_matrix', self._get_transition_matrix),
                (PlanReorientation, 'plan_reorientation', self._plan_reorientation)):
            self.create_service(kind, name, callback, qos_profile=service_qos(),
                                callback_group=services)
        self._pose_markers = self.create_publisher(MarkerArray, 'stable_pose_markers', LATCHED)
        self._plan_markers = self.create_publisher(MarkerArray, 'plan_markers', LATCHED)
        self._report_library()
        self._plan_requests = RateMeter()
        # What plan_markers (latched) holds now: a repeated plan is not published again.
        self._plan_markers_lock = threading.Lock()
        self._plan_markers_shown = None
        publish_diagnostics(self, self._health)
        self._start_preparation(self._library)

    def destroy_node(self):
        """Stop the warm-up and the long computations, then destroy the node."""
        if self._preparation is not None:
            self._preparation.stop()
        self._library.close()
        return super().destroy_node()

    def _start_preparation(self, library):
        """
        Prepare the library's parts in the background (readiness).

        A capturing plan's first request would otherwise take seconds. The prepare_first part
        types first, then those requests name; none when warm_up is off.
        """
        if self._preparation is not None:
            self._preparation.stop()
            self._preparation = None
        if not self.get_parameter('warm_up').value:
            return
        first = [p.strip() for p in self.get_parameter('prepare_first').value.split(',')
                 if p.strip()]
        self._preparation = Preparation(library, first, leveled_log(self.get_logger())).start()

    def _requested(self, part_id):
        """Prepare the part type a request names next (readiness)."""
        preparation = self._preparation
        if preparation is not None and isinstance(part_id, str):
            preparation.promote(part_id)

    def _serving(self, part_id):
        """Return the block a request for ``part_id`` is answered in (readiness.serving)."""
        preparation = self._preparation
        if preparation is None or not isinstance(part_id, str) or not part_id:
            return contextlib.nullcontext()
        return preparation.serving(part_id)

    def _health(self):
        """/diagnostics: the parts prepared (plan caches warm), load failures, request rate."""
        library = self.library
        ids = library.part_ids()
        known = {part_id: library.known_status(part_id) for part_id in ids}
        return planner_health([part_id for part_id in ids if library.prepared(part_id)],
                              {part_id: str(status.error) for part_id, status in known.items()
                               if status is not None and status.error is not None},
                              len(ids), self._plan_requests.rate(time.monotonic()))

    # -- parameters --------------------------------------------------------------------------
    def _declare_parameters(self):
        def length(description):
            return ParameterDescriptor(description=description, floating_point_range=[
                FloatingPointRange(from_value=0.0, to_value=2.0, step=0.0)])

        self.declare_parameter('parts_dir', default_parts_dir(), ParameterDescriptor(
            description='directory of part definition YAMLs and their meshes; read-only: '
                        'set at start-up only (a peer must not point the node at other files)',
            read_only=True))
        self.declare_parameter('default_mu', 0.5, ParameterDescriptor(
            description='friction when neither request nor part definition gives one [1]',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10.0, step=0.0)]))
        self.declare_parameter('gripper_file', default_gripper_file(), ParameterDescriptor(
            description='the gripper description YAML the grasp limits come from (pads, jaw '
                        "opening, pivot bearing); '' = the paper's ideal point fingers"))
        self.declare_parameter('pads', '', ParameterDescriptor(
            description="mount these pads of the gripper's set for every part; '' = per part "
                        "type, its definition's pads or the best for it"))
        # Each limit below, when > 0, overrides the gripper's (0: the gripper's; no limit
        # without a gripper).
        self.declare_parameter('max_jaw_opening', 0.0,
                               length('largest distance between the contacts [m]'))
        self.declare_parameter('fingertip_radius', 0.0,
                               length('least distance of a contact from its face edges [m]'))
        self.declare_parameter('min_axis_height', 0.0,
                               length('least grasp axis height above the table [m]'))
        self.declare_parameter('min_hang_distance', 0.0, length(
            'least distance of the COG below the grasp axis, so that gravity turns the part '
            'against the pivot bearing\'s friction [m]'))
        self.declare_parameter('min_start_lever', 0.0, length(
            'for a turn of more than 90 deg, least lever of gravity about the axis at the '
            'start, lambda sin(turn): near a half turn the part starts from its inverted '
            'balance [m]'))
        self.declare_parameter('cache_size', 64, ParameterDescriptor(
            description='transition matrices kept (least recently used dropped)',
            integer_range=[IntegerRange(from_value=1, to_value=10000, step=1)]))
        self.declare_parameter('request_timeout', 30.0, ParameterDescriptor(
            description='longest a request waits for a result being computed; then it is '
                        'answered PLANNER_BUSY and the computation goes on [s]',
            floating_point_range=[FloatingPointRange(from_value=0.1, to_value=3600.0,
                                                     step=0.0)]))
        self.declare_parameter('max_computations', 8, ParameterDescriptor(
            description='computations requests may start at once (more: PLANNER_BUSY)',
            integer_range=[IntegerRange(from_value=1, to_value=64, step=1)]))
        self.declare_parameter('max_stable_poses', 500, ParameterDescriptor(
            description='a part with more stable poses is refused (PART_LOAD_FAILED)',
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)]))
        self.declare_parameter('classification_tolerance', 0.087, ParameterDescriptor(
            description='largest angle between the observed down direction and a stable '
                        'pose normal for the part to count as resting on it [rad]',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=0.5, step=0.0)]))
        self.declare_parameter('min_well_depth', 0.001, length(
            'plans pass only through poses whose energy well is at least this deep (the COG '
            'rise to roll on), when such a plan exists [m]; 0: any pose'))
        self.declare_parameter('transient_depth', DEFAULT_TRANSIENT_DEPTH, ParameterDescriptor(
            description='poses whose energy well is shallower than this fraction of the '
                        'part\'s bounding radius are transient: their parts roll on, so they '
                        'are never a goal nor passed through [1]; 0: none',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1.0, step=0.0)]))
        self.declare_parameter('warm_up', True, ParameterDescriptor(
            description='prepare every library part at start-up, in the background'))
        self.declare_parameter('prepare_first', '', ParameterDescriptor(
            description='part types (comma-separated) prepared before the others: those the '
                        'cell feeds; then those requests name, then the rest'))
        self.declare_parameter('result_store', '', ParameterDescriptor(
            description="SQLite file of computed results, read at start-up and shared with "
                        "other planners and pivot-plan precompute ('~' expanded); '' = none; "
                        "read-only: set at start-up only",
            read_only=True))
        self.declare_parameter('marker_frame', 'world', ParameterDescriptor(
            description='frame_id of the published markers'))

    def _settings(self, overrides=None):
        values = {name: self.get_parameter(name).value for name in (
            'parts_dir', 'default_mu', 'max_jaw_opening', 'fingertip_radius', 'min_axis_height',
            'min_hang_distance', 'min_start_lever', 'cache_size', 'classification_tolerance',
            'min_well_depth', 'gripper_file', 'pads', 'request_timeout', 'max_computations',
            'max_stable_poses', 'transient_depth', 'result_store')}
        values.update(overrides or {})

        def limit(name):
            return values[name] if values[name] > 0.0 else None

        gripper = read_gripper(values['gripper_file']) if values['gripper_file'] else None
        if values['pads']:
            if gripper is None:
                raise convert.InvalidArgumentError(f'pads {values["pads"]!r} need a gripper_file')
            gripper.pad(values['pads'])
        return PlannerSettings(
            parts_dir=values['parts_dir'], default_mu=values['default_mu'],
            gripper=gripper, pads=values['pads'] or None,
            limits=GripperLimits(max_opening=limit('max_jaw_opening'),
                                 fingertip_radius=limit('fingertip_radius'),
                                 min_axis_height=limit('min_axis_height'),
                                 min_hang_distance=limit('min_hang_distance'),
                                 min_start_lever=limit('min_start_lever')),
            cache_size=values['cache_size'], request_timeout=values['request_timeout'],
            max_computations=values['max_computations'],
            max_stable_poses=values['max_stable_poses'],
            classification_tolerance=values['classification_tolerance'],
            min_well_depth=values['min_well_depth'],
            transient_depth=values['transient_depth'], result_store=values['result_store'])

    def _on_set_parameters(self, parameters):
        """Validate a parameter change; a new library (empty caches) on success."""
        overrides = {p.name: p.value for p in parameters}
        try:
            settings = self._settings(overrides)
        except PivotPlannerError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if 'prepare_first' in overrides:
            for part_id in str(overrides['prepare_first']).split(','):
                self._requested(part_id.strip())
        if set(overrides) - {'marker_frame', 'use_sim_time', 'warm_up', 'prepare_first'}:
            with self._library_lock:
                previous, self._library = self._library, PartsLibrary(settings,
                                                                      store=self._store)
            self._start_preparation(self._library)
            previous.close()      # its computations would serve nobody
            self.get_logger().info(f'parameters changed ({", ".join(sorted(overrides))}): '
                                   f'caches cleared')
        return SetParametersResult(successful=True)

    @property
    def library(self) -> PartsLibrary:
        with self._library_lock:
            return self._library

    def _report_library(self):
        try:
            ids = self.library.part_ids()
        except PivotPlannerError as error:
            self.get_logger().error(str(error))
            return
        self.get_logger().info(f'parts library {self.library.settings.parts_dir}: '
                               f'{", ".join(ids) or "empty"}')

    # -- services ----------------------------------------------------------------------------
    def _answer(self, response, work, part_id=None):
        """
        Run ``work(response)``; every failure becomes a status code and message.

        ``part_id``: the part the request names; it is prepared next, and the background
        preparation of other parts waits while the request is answered (readiness).
        """
        try:
            with self._serving(part_id):
                work(response)
            if not response.status.message:
                response.status = convert.status()
        except PivotPlannerError as error:
            response.status = convert.error_status(error)
        except Exception as error:  # never let a callback die and leave the caller waiting
            self.get_logger().error(f'internal error: {type(error).__name__}: {error}')
            response.status = convert.error_status(error)
        if response.status.code != Status.SUCCESS:
            self.get_logger().warning(f'request refused ({response.status.code}): '
                                      f'{response.status.message}')
        return response

    def _list_parts(self, request, response):
        """Return all part types of the library with their load status."""
        def work(response):
            library = self.library
            # One deadline for the whole list: a part still loading then is reported
            # PLANNER_BUSY, and the others are served.
            deadline = time.monotonic() + library.settings.request_timeout
            response.parts = [
                convert.part_info_message(
                    library.status(part_id, timeout=max(0.0, deadline - time.monotonic())),
                    library.prepared(part_id))
                for part_id in library.part_ids()]
            chosen = {part_id: library.known_pad_choice(part_id)
                      for part_id in library.part_ids()}
            pads = ', '.join(f'{part_id} {choice.pad}' for part_id, choice in chosen.items()
                             if choice is not None)
            # The feedability of the parts that have one (load_part makes it).
            feeds = [(part_id, library.known_feedability(part_id))
                     for part_id in library.part_ids()]
            feeds = '; '.join(f'{part_id}: {report.summary()}' for part_id, report in feeds
                              if report is not None)
            response.status = convert.status(message=f'{len(response.parts)} parts'
                                             + (f'; pads: {pads}' if pads else '')
                                             + (f' | {feeds}' if feeds else ''))
        return self._answer(response, work)

    def _load_part(self, request, response):
        """Load or reload one part; the core's error text on failure."""
        def work(response):
            library = self.library
            entry = library.reload(request.part_id) if request.reload else \
                library.status(request.part_id)
            response.part = convert.part_info_message(entry, library.prepared(request.part_id))
            if entry.error is not None:
                raise entry.error
            # The pads are chosen and the feedability report made from the part's plans
            # (seconds to minutes for a large part): reported when known, else made in the
            # background (list_parts carries them once made), never waited for long here.
            try:
                choice = library.pad_choice(request.part_id, timeout=PAD_CHOICE_WAIT)
                pads = f'; {choice.describe()}' if choice is not None else ''
            except (StillComputingError, PlannerBusyError):
                pads = '; pads: being chosen in the background'
            try:
                feeds = library.feedability(request.part_id,
                                            timeout=FEEDABILITY_WAIT).summary()
            except PivotPlannerError as error:   # the part is loaded all the same
                feeds = f'feedability: {error}'
            response.status = convert.status(
                message=f'{request.part_id}: {len(entry.loaded.poses)} stable poses' + pads
                        + f'; {feeds}'
                        + ''.join(f'; warning: {w}' for w in entry.loaded.model.warnings))
            self._publish_pose_markers(request.part_id, entry.loaded)
        return self._answer(response, work, request.part_id)

    def _get_stable_poses(self, request, response):
        """Return the part's stable poses in id order."""
        def work(response):
            part = self.library.part(request.part_id)
            probabilities = self.library.tumbling(request.part_id).probabilities
            response.stable_poses = [convert.stable_pose_message(p, probability)
                                     for p, probability in zip(part.poses, probabilities)]
        return self._answer(response, work, request.part_id)

    def _get_transition_matrix(self, request, response):
        """Return the m x m matrix at the requested friction (<= 0: the part's default)."""
        def work(response):
            matrix = self.library.matrix(request.part_id, request.mu)
            response.matrix = convert.transition_matrix_message(request.part_id, matrix,
                                                                plan_lengths(matrix))
        return self._answer(response, work, request.part_id)

    def _plan_reorientation(self, request, response):
        """Plan from a pose id or an observed orientation to the goal pose and yaw."""
        self._plan_requests.tick(time.monotonic())

        def work(response):
            library = self.library
            if request.start_kind == PlanReorientation.Request.START_ORIENTATION:
                o = request.start_orientation
                start = dict(start_orientation=(o.x, o.y, o.z, o.w))
            elif request.start_kind == PlanReorientation.Request.START_POSE_ID:
                start = dict(start_pose=request.start_pose_id)
            else:
                raise convert.InvalidArgumentError(
                    f'start_kind must be START_POSE_ID (0) or START_ORIENTATION (1), got '
                    f'{request.start_kind}')
            result = library.plan(request.part_id, request.goal_pose_id, request.goal_yaw,
                                  request.mu, max_steps=request.max_steps,
                                  allow_capturing=request.allow_capturing, **start)
            response.plan = convert.plan_message(result)
            response.classified_start_pose_id = result.plan.start
            response.classification_error = float(result.classification_error)
            response.start_at_rest = result.start_at_rest
            response.start_predicted = result.start_predicted
            response.status = convert.status(message=result.message)
            self._publish_plan_markers(library.part(request.part_id), result)
        return self._answer(response, work, request.part_id)

    # -- markers -----------------------------------------------------------------------------
    def _marker(self, namespace, index, kind):
        marker = Marker(ns=namespace, id=index, type=kind, action=Marker.ADD)
        marker.header.frame_id = self.get_parameter('marker_frame').value
        marker.header.stamp = self.get_clock().now().to_msg()
        marker.pose.orientation.w = 1.0
        marker.lifetime = Duration()
        return marker

    def _publish_pose_markers(self, part_id, part):
        """
        Publish the part mesh resting in each stable pose, in a row along x.

        A decimated mesh and at most MAX_POSE_MARKERS poses (the most stable), so that the
        message stays small whatever the part.
        """
        markers = MarkerArray()
        spacing = 1.5 * part.model.size
        shown = part.poses[:MAX_POSE_MARKERS]
        vertices, triangles = decimate(part.model.vertices, part.model.triangles,
                                       max(100, MAX_MARKER_TRIANGLES // max(1, len(shown))))
        corners = (vertices[triangles] - part.model.com).reshape(-1, 3)
        for pose in shown:
            marker = self._marker(f'{part_id}/stable_poses', pose.id, Marker.TRIANGLE_LIST)
            rotation = rest_rotation(pose.normal, 0.0)
            offset = [pose.id * spacing, 0.0, pose.com_height]
            marker.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in
                             (corners @ rotation.T + offset)]
            marker.scale.x = marker.scale.y = marker.scale.z = 1.0
            marker.color = ColorRGBA(r=0.6, g=0.65, b=0.75, a=1.0)
            markers.markers.append(marker)
        self._pose_markers.publish(markers)

    def _publish_plan_markers(self, part, result):
        """
        Publish the grasp points of the requested plan, each step's part in its start pose.

        Not again when the latched topic shows that plan already (a third of a cached plan
        request's time went into its markers).
        """
        shown = (id(part), self.get_parameter('marker_frame').value, result.part_id,
                 tuple((step.from_id, *step.step_grasp.contact_positive,
                        *step.step_grasp.contact_negative) for step in result.plan.steps))
        with self._plan_markers_lock:
            if shown == self._plan_markers_shown:
                return
            self._plan_markers_shown = shown
        markers = MarkerArray()
        spacing = 1.5 * part.model.size
        for index, step in enumerate(result.plan.steps):
            rotation = rest_rotation(part.poses[step.from_id].normal, 0.0)
            offset = [index * spacing, 2.0 * spacing, part.poses[step.from_id].com_height]
            marker = self._marker(f'{result.part_id}/plan', index, Marker.SPHERE_LIST)
            for contact in (step.step_grasp.contact_positive, step.step_grasp.contact_negative):
                x, y, z = rotation @ (contact - part.model.com) + offset
                marker.points.append(Point(x=float(x), y=float(y), z=float(z)))
            marker.scale.x = marker.scale.y = marker.scale.z = 0.05 * part.model.size
            marker.color = ColorRGBA(r=0.9, g=0.2, b=0.1, a=1.0)
            markers.markers.append(marker)
        self._plan_markers.publish(markers)


def main(args=None):
    run_node(PlannerNode, args, make_executor=lambda: MultiThreadedExecutor(num_threads=4))


if __name__ == '__main__':
    main()
