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
Test the pose_sensor node on ground truth from PyBullet.

Exact detections without noise, the stable pose class right for every resting part of three
types (checked against the contact points of the physics), parameter-true noise and fault
statistics, field of view, moving and leaning parts, stable ids, latency.
"""

import os
import threading
import time

from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
import numpy as np
import pybullet as p
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from scipy.spatial.transform import Rotation

from pivot_workcell_sim.part_body import create_part_body, part_pose, part_velocity
from pivot_msgs.msg import PartDetection, PartDetectionArray, PartState, PartStateArray
from pivot_planner.core import load_definition_part, read_definition, stable_poses
from pivot_planner.core.orientation import quaternion_to_matrix
from pose_sensor_sim.sensor_node import PoseSensorNode

pytestmark = pytest.mark.integration

PARTS_DIR = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
TYPES = ('notched_block', 'chamfered_block', 'motor_cover')
TIMEOUT = 30.0


def _library_part(part_type):
    definition = read_definition(os.path.join(PARTS_DIR, f'{part_type}.yaml'), PARTS_DIR)
    part = load_definition_part(definition, to_metres=True)
    return definition, part, stable_poses(part, min_margin=definition.min_margin *
                                          definition.units)


def _resting_pose_from_contacts(client, handle, poses, ground):
    """Return the stable pose whose support plane holds every contact point (independent truth)."""
    contacts = p.getContactPoints(handle.body_id, ground, physicsClientId=client)
    if len(contacts) < 3:
        return None
    position, rotation = part_pose(handle)
    points = np.array([rotation.T @ (np.array(c[5]) - position) for c in contacts])
    for pose in poses:
        offset = pose.normal @ pose.polygon[0]
        # Margin 1e-4 m, and a non-convex part's convex pieces may stand up to 0.2 mm proud
        # of a face (CoACD cuts a piece a little off the face: 0.16 mm on the motor cover).
        if np.abs(points @ pose.normal - offset).max() < 3e-4:
            return pose.id
    return None


@pytest.fixture(scope='module')
def truth():
    """Parts of three types dropped at seeded random orientations and settled."""
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=client)
    ground = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client),
                               physicsClientId=client)
    rng = np.random.default_rng(11)
    handles = []
    for index in range(9):
        part_type = TYPES[index % 3]
        definition, part, poses = _library_part(part_type)
        x = 0.26 + 0.04 * index if index < 8 else 0.9    # the last one out of view
        y = 0.06 if index % 2 else -0.06
        rotation = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        handle = create_part_body(client, part, definition.density, lateral_friction=0.6,
                                  position=[x, y, 0.08], rotation=rotation)
        handles.append((index + 1, part_type, handle, poses))
    for _ in range(240 * 4):
        p.stepSimulation(physicsClientId=client)
    states = []
    for instance_id, part_type, handle, poses in handles:
        position, rotation = part_pose(handle)
        linear, angular = part_velocity(handle)
        states.append(dict(instance_id=instance_id, part_type=part_type, position=position,
                           centre=position + rotation @ handle.com,
                           rotation=rotation, linear=linear, angular=angular,
                           pose_id=_resting_pose_from_contacts(client, handle, poses, ground)))
    p.disconnect(client)
    return states


def _state_message(state):
    x, y, z, w = Rotation.from_matrix(state['rotation']).as_quat()
    return PartState(
        instance_id=state['instance_id'], part_type=state['part_type'],
        grasped=state.get('grasped', False),
        pose=Pose(position=Point(x=float(state['position'][0]), y=float(state['position'][1]),
                                 z=float(state['position'][2])),
                  orientation=Quaternion(x=x, y=y, z=z, w=w)),
        twist=Twist(linear=Vector3(x=float(state['linear'][0]), y=float(state['linear'][1]),
                                   z=float(state['linear'][2])),
                    angular=Vector3(x=float(state['angular'][0]),
                                    y=float(state['angular'][1]),
                                    z=float(state['angular'][2]))))


class SensorGraph:
    """The sensor node and a truth publisher / detection listener, spun in the background."""

    def __init__(self, parameters, namespace, publish_truth=True, states=()):
        """
        Start the sensor node, the truth publisher and the detection listener.

        ``states``: the truth published from the start (set before the first publication, so that
        no frame exposes an empty world).
        """
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.sensor = PoseSensorNode(context=self.context, namespace=namespace,
                                     parameter_overrides=parameters)
        self.peer = rclpy.create_node('truth_peer', context=self.context, namespace=namespace)
        self.truth_publisher = self.peer.create_publisher(PartStateArray, 'part_states', 10)
        self.frames = []
        self.lock = threading.Lock()
        self.peer.create_subscription(PartDetectionArray, 'part_detections', self._received, 50)
        self.states = list(states)
        if publish_truth:
            self.peer.create_timer(0.01, self._publish_truth)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.sensor)
        self.executor.add_node(self.peer)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _publish_truth(self):
        message = PartStateArray(parts=[_state_message(s) for s in self.states])
        message.header.stamp = self.peer.get_clock().now().to_msg()
        message.header.frame_id = 'world'
        self.truth_publisher.publish(message)

    def _received(self, message):
        with self.lock:
            self.frames.append((time.time(), message))

    def expose_in_sim_time(self, count):
        """
        Expose ``count`` frames of ``self.states`` on sim time (the sensor needs use_sim_time).

        A clock ticks 10 ms of sim time each 5 ms of wall time from 100 s, and the truth is
        stamped 1 s + k ms for the k-th frame, published once the frame before has come. The
        noise of a frame is drawn from (seed, exposure stamp): the same frames on every run.
        """
        from rosgraph_msgs.msg import Clock
        clock = self.peer.create_publisher(Clock, '/clock', 10)
        ticks = [10000]

        def tick():
            message = Clock()
            message.clock.sec, message.clock.nanosec = divmod(ticks[0] * 10 ** 7, 10 ** 9)
            ticks[0] += 1
            clock.publish(message)
        timer = self.peer.create_timer(0.005, tick)
        with self.lock:
            self.frames.clear()
        try:
            for k in range(1, count + 1):
                message = PartStateArray(parts=[_state_message(s) for s in self.states])
                message.header.stamp.sec, message.header.stamp.nanosec = 1, k * 10 ** 6
                message.header.frame_id = 'world'
                self.truth_publisher.publish(message)
                deadline = time.monotonic() + TIMEOUT
                while time.monotonic() < deadline:
                    with self.lock:
                        if self.frames and self.frames[-1][1].header.stamp == \
                                message.header.stamp:
                            break
                    time.sleep(0.002)
                else:
                    raise AssertionError(f'no frame of exposure {k} in {TIMEOUT} s')
        finally:
            self.peer.destroy_timer(timer)
        with self.lock:
            frames = [m for _, m in self.frames]
        assert [f.header.stamp.nanosec for f in frames] == \
            [k * 10 ** 6 for k in range(1, count + 1)], 'one frame per exposure'
        return frames

    def collect(self, count, fresh=True):
        if fresh:
            with self.lock:
                self.frames.clear()
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.frames) >= count:
                    return [m for _, m in self.frames[:count]]
            time.sleep(0.02)
        raise AssertionError(f'only {len(self.frames)} of {count} frames arrived')

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.sensor.destroy_node()
        self.peer.destroy_node()
        rclpy.shutdown(context=self.context)


def _rotation(detection):
    o = detection.pose.orientation
    return quaternion_to_matrix([o.x, o.y, o.z, o.w])


def test_without_noise_detections_equal_the_physics_truth(truth):
    graph = SensorGraph([Parameter('rate', value=50.0), Parameter('latency', value=0.0)],
                        '/sensor_exact', states=truth)
    try:
        frames = graph.collect(5)
        in_view = [s for s in truth if 0.2 <= s['centre'][0] <= 0.6 and
                   -0.15 <= s['centre'][1] <= 0.15]
        assert len(in_view) == 8
        resting = [s for s in in_view if s['pose_id'] is not None]
        assert {s['part_type'] for s in resting} == set(TYPES)
        for frame in frames:
            assert frame.header.frame_id == 'world'
            seen = {d.instance_id: d for d in frame.detections}
            assert set(seen) == {s['instance_id'] for s in in_view}
            for state in in_view:
                detection = seen[state['instance_id']]
                assert detection.part_type == state['part_type']
                np.testing.assert_allclose([detection.pose.position.x, detection.pose.position.y,
                                            detection.pose.position.z], state['position'],
                                           atol=1e-12)
                np.testing.assert_allclose(_rotation(detection), state['rotation'], atol=1e-9)
                if state['pose_id'] is not None:
                    assert detection.stable_pose_id == state['pose_id']
                    assert detection.confidence > 0.9
    finally:
        graph.close()


def test_a_part_held_in_the_jaws_is_not_detected(truth):
    # The jaws hide the part they hold (and a part in the jaws is no part to pick): the
    # truth marks two parts in view as grasped, one of them resting; the frames show exactly
    # the other parts in view, those two in none.
    in_view = [s for s in truth if 0.2 <= s['centre'][0] <= 0.6 and
               -0.15 <= s['centre'][1] <= 0.15]
    held = {in_view[0]['instance_id'], in_view[3]['instance_id']}
    states = [dict(s, grasped=s['instance_id'] in held) for s in truth]
    graph = SensorGraph([Parameter('rate', value=50.0), Parameter('latency', value=0.0)],
                        '/sensor_jaws', states=states)
    try:
        frames = graph.collect(5)
        for frame in frames:
            assert {d.instance_id for d in frame.detections} == \
                {s['instance_id'] for s in in_view} - held
    finally:
        graph.close()


def test_noise_and_faults_follow_the_parameters(truth):
    # On sim time, with every exposure stamp set by the test: the same noise on every run.
    graph = SensorGraph([Parameter('rate', value=100.0), Parameter('latency', value=0.0),
                         Parameter('position_sigma', value=0.002),
                         Parameter('yaw_sigma', value=0.01), Parameter('tilt_sigma', value=0.02),
                         Parameter('miss_probability', value=0.2),
                         Parameter('false_class_probability', value=0.1),
                         Parameter('seed', value=5), Parameter('use_sim_time', value=True)],
                        '/sensor_noise', publish_truth=False)
    try:
        graph.states = truth
        frames = graph.expose_in_sim_time(250)
        by_id = {s['instance_id']: s for s in truth}
        dx, yaw, tilt, wrong, seen = [], [], [], [], 0
        for frame in frames:
            for detection in frame.detections:
                state = by_id[detection.instance_id]
                seen += 1
                dx.append(detection.pose.position.x - state['position'][0])
                relative = _rotation(detection) @ state['rotation'].T
                yaw.append(np.arctan2(relative[1, 0] - relative[0, 1],
                                      relative[0, 0] + relative[1, 1]))
                tilt.append(np.arccos(np.clip(relative[2, 2], -1.0, 1.0)))
                if state['pose_id'] is not None and \
                        detection.stable_pose_id != PartDetection.NOT_AT_REST:
                    wrong.append(detection.stable_pose_id != state['pose_id'])
        assert seen / (8 * len(frames)) == pytest.approx(0.8, abs=0.03)
        assert np.std(dx) == pytest.approx(0.002, rel=0.08)
        assert np.std(yaw) == pytest.approx(0.01, rel=0.1)
        assert np.sqrt(np.mean(np.square(tilt))) == pytest.approx(0.02, rel=0.08)
        assert np.mean(wrong) == pytest.approx(0.1, abs=0.03)
    finally:
        graph.close()


def test_moving_and_leaning_parts_are_not_at_rest_and_latency_holds(truth):
    moving = dict(truth[0], linear=np.array([0.05, 0.0, 0.0]))
    tilt = Rotation.from_rotvec([0.4, 0.0, 0.0]).as_matrix()
    leaning = dict(truth[1], rotation=tilt @ truth[1]['rotation'])
    graph = SensorGraph([Parameter('rate', value=20.0), Parameter('latency', value=0.25)],
                        '/sensor_moving', states=[moving, leaning, truth[2]])
    try:
        frames = graph.collect(4)
        for frame in frames:
            seen = {d.instance_id: d for d in frame.detections}
            assert seen[moving['instance_id']].stable_pose_id == PartDetection.NOT_AT_REST
            assert seen[leaning['instance_id']].stable_pose_id == PartDetection.NOT_AT_REST
        with graph.lock:
            arrivals = list(graph.frames)
        assert arrivals
        for received, message in arrivals:
            # Published no earlier than latency after exposure (both on the system clock).
            stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
            assert received - stamp >= 0.25 - 1e-3
    finally:
        graph.close()


def test_bad_parameters_are_refused(truth):
    graph = SensorGraph([], '/sensor_parameters')
    try:
        result = graph.sensor.set_parameters([Parameter('fov_x_min', value=1.0)])
        assert not result[0].successful and 'field of view' in result[0].reason
        assert graph.sensor.set_parameters([Parameter('rate', value=25.0)])[0].successful
    finally:
        graph.close()


def test_latency_counts_in_sim_time(truth):
    from rosgraph_msgs.msg import Clock
    graph = SensorGraph([Parameter('rate', value=20.0), Parameter('latency', value=1.0),
                         Parameter('use_sim_time', value=True)], '/sensor_sim_time',
                        publish_truth=False)
    try:
        clock = graph.peer.create_publisher(Clock, '/clock', 10)

        def set_clock(seconds):
            message = Clock()
            message.clock.sec = seconds
            deadline = time.monotonic() + TIMEOUT
            while graph.sensor.get_clock().now().nanoseconds < seconds * 10 ** 9 and \
                    time.monotonic() < deadline:
                clock.publish(message)
                time.sleep(0.02)

        set_clock(100)
        message = PartStateArray(parts=[_state_message(truth[0])])
        message.header.stamp.sec = 100
        graph.truth_publisher.publish(message)
        time.sleep(0.5)      # 10 frames of wall time, but sim time stands still
        assert not graph.frames
        set_clock(102)
        frames = graph.collect(1, fresh=False)
        assert frames[0].header.stamp.sec == 100 and len(frames[0].detections) == 1
    finally:
        graph.close()
