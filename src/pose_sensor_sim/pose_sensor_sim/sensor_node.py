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
pose_sensor node: a simulated overhead camera publishing part detections.

Subscribes to the simulator's ground truth (part_states), takes a frame at `rate` Hz of
sim time, and publishes the parts in its field of view, with noise and faults, `latency`
seconds after exposure (part_detections). Stable poses come from the planner's parts
library, through the ROS-free planner core.

A managed node (pivot_planner.managed_node): configure loads the stable poses and creates the
topics, activate starts the camera's frames, deactivate stops them (frames not yet published
are dropped: a camera that is off delivers nothing), cleanup forgets the library.

In lockstep mode (`lockstep`, with the sim's) the frames are taken as the states come rather
than on a timer: a frame exposes the first state at or after each 1/rate of sim time, the
frames due by a state's stamp are published on it, and then the state is acknowledged to the
sim (lockstep_ack, with the newest frame published), which waits for it before stepping on.
"""

from collections import deque
import os
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import numpy as np
from pivot_msgs.msg import LockstepAck, PartDetection, PartDetectionArray, PartStateArray
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType

from pivot_planner.core import (PivotPlannerError, check_library_dir, list_definitions,
                                load_library_part, read_definition)
from pivot_planner.core.orientation import matrix_to_quaternion, quaternion_to_matrix
from pivot_planner.diagnostics import RateMeter, sensor_health
from pivot_planner.managed_node import ManagedNode
from pivot_planner.ros_support import (declare_bounded, default_parts_dir, publish_diagnostics,
                                       run_node)

from .camera import NOT_AT_REST, CameraModel, PartShape, TruePart, observe

CAMERA_PARAMETERS = {
    # name: (default, low, high, description)
    'fov_x_min': (0.2, -5.0, 5.0, 'field of view on the belt, world x lower bound [m]'),
    'fov_x_max': (0.6, -5.0, 5.0, 'field of view, world x upper bound [m]'),
    'fov_y_min': (-0.15, -5.0, 5.0, 'field of view, world y lower bound [m]'),
    'fov_y_max': (0.15, -5.0, 5.0, 'field of view, world y upper bound [m]'),
    'position_sigma': (0.0, 0.0, 0.05, 'position noise in x and y, standard deviation [m]'),
    'yaw_sigma': (0.0, 0.0, 0.5, 'rotation noise about the vertical, standard deviation [rad]'),
    'tilt_sigma': (0.0, 0.0, 0.5, 'tilt noise about a horizontal axis, std deviation [rad]'),
    'miss_probability': (0.0, 0.0, 1.0, 'probability that a part in view is missed per frame'),
    'false_class_probability': (0.0, 0.0, 1.0,
                                'probability that a resting part gets a wrong pose id'),
    'classification_tolerance': (0.087, 0.0, 0.5,
                                 'largest angle off a pose normal that still counts as '
                                 'resting on it [rad]'),
    'rest_linear_speed': (0.002, 0.0, 1.0, 'faster parts are moving, not at rest [m/s]'),
    'rest_angular_speed': (0.02, 0.0, 10.0, 'faster parts are moving, not at rest [rad/s]'),
}
LOCKSTEP_HEARTBEAT = 0.5   # [s of wall time] lockstep: the acknowledgement repeated this often
TRUTH_TIMEOUT = 2.0   # [s of wall time] without part_states the camera sees nothing: ERROR
CAMERA_FIELDS = {'fov_x_min': 'x_min', 'fov_x_max': 'x_max', 'fov_y_min': 'y_min',
                 'fov_y_max': 'y_max'}


class PoseSensorNode(ManagedNode):
    """Publishes part_detections from part_states; see the package README."""

    def __init__(self, **kwargs):
        super().__init__('pose_sensor', configure_time=('parts_dir',), **kwargs)
        for name, (default, low, high, description) in CAMERA_PARAMETERS.items():
            declare_bounded(self, name, default, low, high, description)
        declare_bounded(self, 'rate', 10.0, 0.5, 200.0,
                        'camera frames per second of sim time [Hz]')
        declare_bounded(self, 'latency', 0.05, 0.0, 2.0, 'time from exposure to publication [s]')
        self.declare_parameter('seed', 0, ParameterDescriptor(
            description='seed of the noise and faults',
            integer_range=[IntegerRange(from_value=0, to_value=2 ** 31 - 1, step=1)]))
        self.declare_parameter('parts_dir', default_parts_dir(), ParameterDescriptor(
            description="the planner's parts library, for the stable poses; read at "
                        "configure"))
        self.declare_parameter('frame_id', 'world', ParameterDescriptor(
            description='frame of the published poses'))
        self.declare_parameter('lockstep', False, ParameterDescriptor(
            description="lockstep mode, with the sim's: frames are taken on the states and "
                        'each state is acknowledged (lockstep_ack); read at configure',
            read_only=True))
        self._camera = None
        self._normals = {}
        self._timer = None             # the frames, while active
        self._pending = deque()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._frames = RateMeter()     # published frames, on sim time
        self._truth_heard_at = None    # [wall s] last part_states
        publish_diagnostics(self, self.managed_health(self._health))
        self.start_managed()

    # -- lifecycle ---------------------------------------------------------------------------
    def _configure(self):
        """Make the camera model, load the library's stable poses, create the topics."""
        self._camera = self._camera_model({})
        # Refused (configure FAILURE; with autostart, one line and exit 1): a camera that
        # knows no parts.
        check_library_dir(self.get_parameter('parts_dir').value)
        self._normals = self._load_stable_poses(self.get_parameter('parts_dir').value)
        self._latest = None
        self._last_exposure = None
        self._pending = deque()
        self._publisher = self.create_lifecycle_publisher(PartDetectionArray,
                                                          'part_detections', 10)
        self._lockstep = self.get_parameter('lockstep').value
        self._next_exposure = 0             # [ns of sim time] lockstep: the next frame's
        self._published_stamp = 0           # [ns] the newest frame published
        self._ack = None
        self._acknowledged = None           # the stamp of the newest state handled
        self._joined = False                # lockstep: a subscriber has matched its frames
        if self._lockstep:
            self._ack = self.create_publisher(LockstepAck, 'lockstep_ack', 10)
            # A heartbeat on the wall clock: while the world waits for another participant
            # no state comes, and the sim must not take the camera for dead.
            self.create_timer(LOCKSTEP_HEARTBEAT, self._acknowledge,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_subscription(PartStateArray, 'part_states', self._on_part_states, 10)

    def _activate(self):
        if not self._lockstep:   # in lockstep the states time the frames
            self._timer = self.create_timer(1.0 / self.get_parameter('rate').value,
                                            self._on_frame)

    def _deactivate(self):
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = None
        self._pending.clear()

    def _release(self):
        self._normals = {}
        self._latest = None
        self._pending.clear()

    def _health(self):
        """/diagnostics: the frame rate [per s of sim time] and the ground truth's age."""
        heard = self._truth_heard_at
        return sensor_health(self._frames.rate(self.get_clock().now().nanoseconds * 1e-9),
                             self.get_parameter('rate').value,
                             None if heard is None else time.monotonic() - heard,
                             TRUTH_TIMEOUT)

    def _camera_model(self, overrides):
        values = {name: overrides.get(name, self.get_parameter(name).value)
                  for name in CAMERA_PARAMETERS}
        return CameraModel(**{CAMERA_FIELDS.get(name, name): float(value)
                              for name, value in values.items()})

    def _load_stable_poses(self, parts_dir):
        """
        Load the stable poses and COG of each part type.

        A part that fails to load is logged and its detections are reported NOT_AT_REST.
        """
        normals = {}
        try:
            definitions = list_definitions(parts_dir)
        except PivotPlannerError as error:
            self.get_logger().error(f'no parts library: {error}')
            return normals
        for path in definitions:
            try:
                part = load_library_part(read_definition(path, parts_dir))
                normals[part.definition.part_id] = PartShape(
                    np.array([pose.normal for pose in part.poses]), np.array(part.model.com))
            except PivotPlannerError as error:
                self.get_logger().warning(f'part {os.path.basename(path)} skipped: {error}')
        self.get_logger().info(f'stable poses of {", ".join(sorted(normals)) or "no parts"}')
        return normals

    def _on_set_parameters(self, parameters):
        """Validate a change: camera parameters together, rate restarts the timer."""
        overrides = {p.name: p.value for p in parameters}
        try:
            camera = self._camera_model(overrides)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._camera = camera
        if 'rate' in overrides and self._timer is not None:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / overrides['rate'], self._on_frame)
        return SetParametersResult(successful=True)

    def _on_part_states(self, message):
        """Keep the newest ground truth; a frame exposes it (in lockstep: now, if one is due)."""
        self._latest = message
        self._truth_heard_at = time.monotonic()
        if not self._lockstep:
            return
        stamp = message.header.stamp.sec * 10 ** 9 + message.header.stamp.nanosec
        try:
            if self._timer is None and self._is_active:
                period = int(round(1e9 / self.get_parameter('rate').value))
                if stamp < self._next_exposure - period:     # the world went back
                    self._next_exposure = 0
                if stamp >= self._next_exposure:
                    self._next_exposure = (stamp // period + 1) * period
                    self._expose(message)
                self._publish_due(stamp)
        except Exception as error:  # a bad truth message must not stop the camera
            self.get_logger().error(f'frame dropped: {type(error).__name__}: {error}')
        self._acknowledged = message.header.stamp
        self._acknowledge()

    def _acknowledge(self):
        """Lockstep: tell the sim the newest state handled and frame published."""
        # It joins the lockstep once its frames can reach a subscriber (discovery has matched
        # them): a world that waited for it would otherwise lose them.
        if self._acknowledged is None or (not self._joined and
                                          self._publisher.get_subscription_count() == 0):
            return
        self._joined = True
        ack = LockstepAck(participant=self.get_fully_qualified_name())
        ack.header.stamp = self._acknowledged
        ack.frame_published.sec, ack.frame_published.nanosec = divmod(self._published_stamp,
                                                                      10 ** 9)
        self._ack.publish(ack)

    def _on_frame(self):
        """Expose a frame of the newest truth and publish the frames that are due."""
        try:
            if self._latest is not None:
                self._expose(self._latest)
            self._publish_due(self.get_clock().now().nanoseconds)
        except Exception as error:  # a bad truth message must not stop the camera
            self.get_logger().error(f'frame dropped: {type(error).__name__}: {error}')

    def _expose(self, truth):
        """Take a frame of ``truth`` (once per state), due ``latency`` after its stamp."""
        exposure = truth.header.stamp.sec * 10 ** 9 + truth.header.stamp.nanosec
        if exposure == self._last_exposure:
            return
        if self._last_exposure is not None and exposure < self._last_exposure:
            # The world went back (the sim restarted, or reset_world): frames due at the old
            # world's times would wait that long for its clock.
            self._pending.clear()
        self._last_exposure = exposure
        due = exposure + int(self.get_parameter('latency').value * 1e9)
        self._pending.append((due, self._detections(truth, exposure)))

    def _publish_due(self, now):
        """Publish the frames due by ``now`` [ns of sim time]."""
        while self._pending and self._pending[0][0] <= now:
            frame = self._pending.popleft()[1]
            self._publisher.publish(frame)
            self._published_stamp = frame.header.stamp.sec * 10 ** 9 + frame.header.stamp.nanosec
            self._frames.tick(now * 1e-9)

    def _detections(self, truth, exposure):
        parts = []
        for state in truth.parts:
            if state.grasped:
                continue
            o = state.pose.orientation
            parts.append(TruePart(
                state.instance_id, state.part_type,
                np.array([state.pose.position.x, state.pose.position.y, state.pose.position.z]),
                quaternion_to_matrix([o.x, o.y, o.z, o.w]),
                np.array([state.twist.linear.x, state.twist.linear.y, state.twist.linear.z]),
                np.array([state.twist.angular.x, state.twist.angular.y,
                          state.twist.angular.z])))
        rng = np.random.default_rng([self.get_parameter('seed').value, exposure])
        message = PartDetectionArray()
        message.header.stamp = truth.header.stamp
        message.header.frame_id = self.get_parameter('frame_id').value
        for seen in observe(self._camera, parts, self._normals, rng):
            x, y, z, w = matrix_to_quaternion(seen.rotation)
            message.detections.append(PartDetection(
                instance_id=seen.instance_id, part_type=seen.part_type,
                pose=Pose(position=Point(x=float(seen.position[0]), y=float(seen.position[1]),
                                         z=float(seen.position[2])),
                          orientation=Quaternion(x=float(x), y=float(y), z=float(z),
                                                 w=float(w))),
                stable_pose_id=PartDetection.NOT_AT_REST if seen.stable_pose_id == NOT_AT_REST
                else seen.stable_pose_id,
                confidence=float(seen.confidence)))
        return message


def main(args=None):
    run_node(PoseSensorNode, args)


if __name__ == '__main__':
    main()
