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
The simulated workcell: a SCARA arm with a pivoting gripper over a table, in PyBullet.

Physics follows the recipes of pybullet.md: inertia from the URDF, the default joint motors
freed on the passive pad bearings (with a little bearing damping so the swing settles), a
gear constraint keeping the fingers centred, a constant squeeze by a force-limited velocity
motor. Whether a grasp holds comes from the contacts: pads and part meet with Bullet
friction, the product of the two bodies' coefficients, so the part's coefficient is given to
the part and 1.0 to the pads. The gripper (fingers, pads, stroke, squeeze limit, bearings) is
built from its description, pivot_planner.core.gripper, with the pads mounted for the run.
"""

from dataclasses import dataclass
import math
import os
import tempfile
from typing import Dict, Optional, Tuple

import numpy as np
import pybullet

from pivot_executor.arm_trajectory import ARM_BASE, turning_joints
from pivot_executor.kinematics import (ScaraGeometry, inverse_kinematics, jaw_yaw_choice,
                                       plan_joint_motion)
from pivot_executor.validation import WORLD_EXTENT, InvalidInput, finite
from pivot_planner.core.gripper import GripperModel, cell_gripper

from .belt import SAT_FEATURES, Belt, BeltConfig
from .gripper_urdf import gripper_urdf
from .part_body import PartBody, create_part_body, hull_shape, part_pose, part_velocity
from .trajectory_replay import TrajectoryReplay

__all__ = ['WorkcellConfig', 'Workcell', 'MotionError', 'default_urdf']

ARM_JOINTS = ('j1', 'j2', 'j3', 'j4')
ARM_FORCES = (300.0, 150.0, 300.0, 20.0)
FINGER_SPEED = 0.2    # [m/s] each finger, opening
CLOSING_SPEED = 0.1   # [m/s] each finger, closing until the pads press
GRIP_CONFIRM = 0.15   # [s] both pads pressing for this long: the close reports the part held
# (0.06 s saves 0.09 s a cycle but lifts before the squeeze has settled: fewer pivots land
# right, 34 of 44 in the bare cell against 36)


class MotionError(RuntimeError):
    """A motion did not reach its target within its time limit."""


def default_urdf() -> str:
    """Return the SCARA URDF installed with the package (or in the source tree)."""
    here = os.path.dirname(os.path.abspath(__file__))
    for candidate in (os.path.join(here, '..', '..', 'urdf', 'scara_pivot_gripper.urdf'),):
        if os.path.exists(candidate):
            return os.path.normpath(candidate)
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('pivot_workcell_sim'), 'urdf',
                        'scara_pivot_gripper.urdf')


@dataclass(frozen=True)
class WorkcellConfig:
    """Physical settings of the cell (SI units)."""

    time_step: float = 1.0 / 240.0        # [s]
    solver_iterations: int = 100
    pad_friction: float = 1.0             # pad coefficient; the contact uses pad x part
    contact_force_threshold: float = 0.5  # both pads above this: the part is held [N]
    table_friction: float = 0.6
    geometry: ScaraGeometry = ScaraGeometry()
    base_position: Tuple[float, float] = ARM_BASE      # SCARA base on the floor [m]
    belt: Optional[BeltConfig] = None                  # None: a table plane z = 0 only
    output_table: Tuple[Tuple[float, float], Tuple[float, float]] = ((0.3, -0.65),
                                                                     (1.0, -0.15))


class Workcell:
    """
    One PyBullet world: the arm, a table plane at z = 0, and parts.

    Motions are stepped synchronously here; the node and the executor drive the same
    methods from topics.
    """

    def __init__(self, config: WorkcellConfig = WorkcellConfig(), gui: bool = False,
                 urdf: Optional[str] = None, gripper: Optional[GripperModel] = None):
        """
        Connect a PyBullet world and build the arm, the table and the gripper in it.

        ``urdf``: the template (default_urdf) whose gripper is built as ``gripper`` describes it
        (None: the cell's, with its mounted pads).
        """
        self.config = config
        self.gripper = gripper or cell_gripper()
        self.client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        self.time = 0.0
        self._call(pybullet.setPhysicsEngineParameter, fixedTimeStep=config.time_step,
                   numSolverIterations=config.solver_iterations,
                   deterministicOverlappingPairs=1, enableSAT=1)
        self._call(pybullet.setGravity, 0, 0, -9.81)
        if config.belt is None:
            plane = self._call(pybullet.createCollisionShape, pybullet.GEOM_PLANE)
            self.table = self._call(pybullet.createMultiBody, 0, plane)
        else:
            # The output table beside the belt, its top level with the belt's; a floor far
            # below catches what falls off. A plane at the belt's height would hold parts
            # back against the belt.
            half = [(x - y) / 2 for x, y in zip(config.output_table[1], config.output_table[0])]
            centre = [(x + y) / 2 for x, y in zip(config.output_table[1], config.output_table[0])]
            corners = [[sx * half[0], sy * half[1], sz * 0.025] for sx in (-1, 1)
                       for sy in (-1, 1) for sz in (-1, 1)]
            shape = hull_shape(self.client, np.array(corners), SAT_FEATURES)
            self.table = self._call(pybullet.createMultiBody, 0, shape,
                                    basePosition=[centre[0], centre[1], -0.025])
            floor = self._call(pybullet.createCollisionShape, pybullet.GEOM_PLANE)
            self.floor = self._call(pybullet.createMultiBody, 0, floor,
                                    basePosition=[0.0, 0.0, -0.5])
        self._call(pybullet.changeDynamics, self.table, -1,
                   lateralFriction=config.table_friction, collisionMargin=1e-4)
        self.belt = Belt(self.client, config.belt) if config.belt is not None else None
        self.base = np.array([config.base_position[0], config.base_position[1], 0.0])
        with open(urdf or default_urdf(), encoding='utf-8') as stream:
            text = gripper_urdf(stream.read(), self.gripper)
        with tempfile.TemporaryDirectory(prefix='workcell_urdf_') as folder:
            path = os.path.join(folder, 'scara_pivot_gripper.urdf')
            with open(path, 'w', encoding='utf-8') as stream:
                stream.write(text)
            self.robot = self._call(pybullet.loadURDF, path, self.base.tolist(),
                                    useFixedBase=True,
                                    flags=pybullet.URDF_USE_INERTIA_FROM_FILE |
                                    pybullet.URDF_USE_IMPLICIT_CYLINDER)
        self.joints: Dict[str, int] = {}
        for index in range(self._call(pybullet.getNumJoints, self.robot)):
            info = self._call(pybullet.getJointInfo, self.robot, index)
            self.joints[info[1].decode()] = index
        self.arm = [self.joints[name] for name in ARM_JOINTS]
        self.pads = (self.joints['jp_l'], self.joints['jp_r'])
        self.fingers = (self.joints['jf_l'], self.joints['jf_r'])
        for pad in self.pads:
            # Free the passive bearing: the default motor would lock it.
            self._call(pybullet.setJointMotorControl2, self.robot, pad,
                       pybullet.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
            self._call(pybullet.changeDynamics, self.robot, pad,
                       lateralFriction=config.pad_friction, jointDamping=0.0)
        gear = self._call(pybullet.createConstraint, self.robot, self.fingers[0], self.robot,
                          self.fingers[1], pybullet.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0])
        self._call(pybullet.changeConstraint, gear, gearRatio=-1, maxForce=1000, erp=0.2)
        self.parts: Dict[int, Tuple[str, PartBody]] = {}
        self._arm_target = np.zeros(4)
        self._opening_target = 0.0
        self._motion = None          # (trajectory, start time) of the running arm motion
        self._closing = None         # (deadline, settle-until time) while the jaws close
        self.gripper_result = None   # instance id held after the last close, or None
        self.bearing_damping = self.gripper.bearing_damping   # [N m s/rad] set by each close
        self._hold_arm(np.zeros(4))
        self.open_gripper(self.gripper.max_opening / 2, wait=False)

    def _call(self, function, *args, **kwargs):
        return function(*args, physicsClientId=self.client, **kwargs)

    def close(self):
        pybullet.disconnect(self.client)

    # -- world -------------------------------------------------------------------------------
    def step(self, count: int = 1):
        """Advance the world: arm trajectory, gripper monitor, belt, physics."""
        for _ in range(count):
            if self._motion is not None:
                motion, begin = self._motion
                elapsed = self.time + self.config.time_step - begin
                if elapsed >= 0.0:   # a trajectory that starts later holds the arm until then
                    self._hold_arm(motion.sample(elapsed))
                if elapsed >= motion.duration:
                    self._motion = None
            if self.belt is not None:
                self.belt.before_step()
            self._damp_bearings()
            self._call(pybullet.stepSimulation)
            self.time += self.config.time_step
            if self._closing is not None:
                deadline, settle_until = self._closing
                held = self.held_part()
                if held is not None and settle_until is None:
                    self._closing = (deadline, self.time + GRIP_CONFIRM)
                elif settle_until is not None and self.time >= settle_until:
                    self._closing = None
                    self.gripper_result = self.held_part()
                elif self.time >= deadline:
                    self._closing = None
                    self.gripper_result = None

    def _damp_bearings(self):
        # The damper is a velocity motor towards rest whose force limit is the viscous torque
        # c |w|: the solver meets it implicitly, so even a damper stiff against the light
        # pads cannot overshoot, which explicit jointDamping (c dt / I_pad) does.
        pads = list(self.pads)
        rates = [state[1] for state in self._call(pybullet.getJointStates, self.robot, pads)]
        self._call(pybullet.setJointMotorControlArray, self.robot, pads,
                   pybullet.VELOCITY_CONTROL, targetVelocities=[0.0] * len(pads),
                   forces=[self.bearing_damping * abs(rate) for rate in rates])

    @property
    def arm_busy(self) -> bool:
        return self._motion is not None

    @property
    def gripper_busy(self) -> bool:
        return self._closing is not None

    def add_part(self, instance_id, part_type, part, density, mu, position, rotation):
        """
        Add a part body.

        Raises InvalidInput for a position outside the cell or a rotation that is not one (a NaN
        or a far-away body would wreck the physics).
        """
        for axis, value in zip('xyz', np.asarray(position, dtype=np.float64).reshape(3)):
            finite(f'position.{axis}', value, -WORLD_EXTENT, WORLD_EXTENT)
        rotation = np.asarray(rotation, dtype=np.float64)
        if rotation.shape != (3, 3) or not np.isfinite(rotation).all() or \
                not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6):
            raise InvalidInput('rotation', f'rotation must be a finite rotation matrix, got '
                                           f'{rotation.round(4).tolist()}')
        body = create_part_body(self.client, part, density, lateral_friction=mu,
                                position=position, rotation=rotation, flags=SAT_FEATURES)
        self.parts[instance_id] = (part_type, body)
        return body

    def remove_part(self, instance_id):
        _, body = self.parts.pop(instance_id)
        self._call(pybullet.removeBody, body.body_id)

    def part_state(self, instance_id):
        """Return (position, rotation world <- part, linear velocity, angular velocity)."""
        _, body = self.parts[instance_id]
        position, rotation = part_pose(body)
        linear, angular = part_velocity(body)
        return position, rotation, linear, angular

    # -- arm ---------------------------------------------------------------------------------
    def joint_state(self, name):
        """Return (position, velocity, applied effort) of a URDF joint."""
        state = self._call(pybullet.getJointState, self.robot, self.joints[name])
        return float(state[0]), float(state[1]), float(state[3])

    def joint_positions(self) -> np.ndarray:
        return np.array([self._call(pybullet.getJointState, self.robot, j)[0] for j in self.arm])

    def _hold_arm(self, target):
        self._arm_target = np.asarray(target, dtype=np.float64)
        self._call(pybullet.setJointMotorControlArray, self.robot, self.arm,
                   pybullet.POSITION_CONTROL, targetPositions=self._arm_target.tolist(),
                   forces=list(ARM_FORCES), positionGains=[0.3] * 4, velocityGains=[1.0] * 4)

    def command_joints(self, target, speed_scale: float = 1.0) -> float:
        """
        Start a synchronised trapezoidal motion to ``target``; returns its duration [s].

        Raises InvalidInput for a target that is not 4 finite joint values (the arm would be driven
        to NaN and never report), ValueError for a speed_scale outside (0, 1].
        """
        target = np.asarray(target, dtype=np.float64).reshape(-1)
        if target.shape != (4,) or not np.isfinite(target).all():
            raise InvalidInput('joint_targets', f'joint_targets must be 4 finite values, got '
                                                f'{target.tolist()}')
        finite('speed_scale', speed_scale, 0.0, 1.0)
        motion = plan_joint_motion(self.config.geometry, self._arm_target, target, speed_scale)
        self._motion = (motion, self.time)
        return motion.duration

    def follow_trajectory(self, times, positions, start: Optional[float] = None) -> float:
        """
        Replay joint trajectory points as a joint trajectory controller does.

        The replay replaces the motion in flight: from sim time ``start`` (None: now) the arm's
        setpoint is the points (times (n,) [s] strictly increasing from >= 0, positions (n, 4)
        j1..j4) linearly interpolated, then the last point held; before the first point it moves
        linearly from the current setpoint. Returns the sim time of the last point [s]. Raises
        InvalidInput for points that are not finite, not increasing in time, or outside the
        joint limits (the node checks the message first: command_validation.trajectory_problem).
        """
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        positions = np.asarray(positions, dtype=np.float64)
        geometry = self.config.geometry
        if times.size == 0 or positions.shape != (times.size, 4) or \
                not np.isfinite(times).all() or not np.isfinite(positions).all():
            raise InvalidInput('points', f'trajectory points need n >= 1 finite times and '
                                         f'n x 4 finite positions, got {times.size} times '
                                         f'and positions {positions.round(4).tolist()}')
        if times[0] < 0.0 or (np.diff(times) <= 0.0).any():
            raise InvalidInput('time_from_start', 'time_from_start must increase strictly '
                                                  'from >= 0')
        if (positions < np.asarray(geometry.lower) - 1e-9).any() or \
                (positions > np.asarray(geometry.upper) + 1e-9).any():
            raise InvalidInput('positions', 'trajectory positions outside the joint limits')
        begin = self.time if start is None else float(start)
        replay = TrajectoryReplay.from_points(times, positions, begin, self._arm_target)
        self._motion = (replay, begin)
        return replay.end

    def stop_arm(self):
        """Stop the motion in flight and hold where the joints are (an empty trajectory)."""
        self._motion = None
        self._hold_arm(self.joint_positions())

    def arm_error(self, target) -> np.ndarray:
        return np.abs(self.joint_positions() - np.asarray(target))

    def arm_reached(self, target) -> bool:
        error = self.arm_error(target)
        return bool(error[:2].max() <= 0.01 and error[2] <= 0.003 and error[3] <= 0.02)

    def move_joints(self, target, speed_scale: float = 1.0, settle: float = 0.1) -> float:
        """
        Drive the arm to ``target`` and wait; returns the motion time [s].

        Raises MotionError if the joints lag behind.
        """
        duration = self.command_joints(target, speed_scale)
        while self.arm_busy:
            self.step()
        self.step(int(settle / self.config.time_step))
        if not self.arm_reached(target):
            raise MotionError(f'arm stopped {self.arm_error(target).round(4).tolist()} '
                              f'from its target')
        return duration

    def tool_joints(self, x, y, z, jaw_yaw, elbow_left: bool = True) -> np.ndarray:
        """
        Return joint values putting the jaw centre at world (x, y, z) closing along ``jaw_yaw``.

        Of the two equivalent jaw angles, the one with the least wrist travel.
        """
        joints = inverse_kinematics(self.config.geometry, x - self.base[0], y - self.base[1],
                                    z, 0.0, elbow_left)
        # The palm's y axis is the closing direction: palm yaw = jaw_yaw - pi/2.
        joints[3] = jaw_yaw_choice(self.config.geometry, self._arm_target[3], joints[0],
                                   joints[1], jaw_yaw - math.pi / 2)
        return joints

    def exact_yaw_joints(self, x, y, z, jaw_yaw, elbow_left: bool = True) -> np.ndarray:
        """
        Return joint values with the jaws closing along exactly ``jaw_yaw``.

        No pi symmetry: a held part turns with the wrist. The wrist turn is the one of least
        travel.
        """
        finite('wrist_yaw', jaw_yaw)
        palm_yaw = jaw_yaw - math.pi / 2
        current = float(np.sum(self._arm_target[[0, 1, 3]]))
        turn = math.atan2(math.sin(palm_yaw - current), math.cos(palm_yaw - current))
        return self.turning_joints(x, y, z, turn, elbow_left)

    def turning_joints(self, x, y, z, wrist_turn, elbow_left: bool = True) -> np.ndarray:
        """
        Return joint values putting the jaw centre at (x, y, z), the held part turned.

        The held part is turned by exactly ``wrist_turn`` [rad] about the vertical (no jaw
        symmetry once held).
        """
        for field, value in (('x', x), ('y', y), ('z', z), ('wrist_turn', wrist_turn)):
            finite(field, value)
        return turning_joints(self.config.geometry, (x - self.base[0], y - self.base[1], z),
                              wrist_turn, self._arm_target, elbow_left)

    def move_tool(self, x, y, z, jaw_yaw, speed_scale: float = 1.0, elbow_left: bool = True
                  ) -> float:
        """Jaw centre to world (x, y, z), jaws closing along ``jaw_yaw`` [rad]; waits."""
        return self.move_joints(self.tool_joints(x, y, z, jaw_yaw, elbow_left), speed_scale)

    def move_tool_turning(self, x, y, z, wrist_turn, speed_scale: float = 1.0,
                          elbow_left: bool = True) -> float:
        """Jaw centre to (x, y, z) turning the held part by ``wrist_turn`` [rad]; waits."""
        return self.move_joints(self.turning_joints(x, y, z, wrist_turn, elbow_left),
                                speed_scale)

    def swing_rate(self) -> float:
        """
        Return how fast a held part turns in the jaws [rad/s].

        The mean of the two pad bearings, which turn about mirrored axes.
        """
        return 0.5 * (self.joint_state('jp_l')[1] - self.joint_state('jp_r')[1])

    def tool_point(self) -> np.ndarray:
        """World position of the jaw centre (midway between the pads)."""
        a = self._call(pybullet.getLinkState, self.robot, self.pads[0])[4]
        b = self._call(pybullet.getLinkState, self.robot, self.pads[1])[4]
        return 0.5 * (np.asarray(a) + np.asarray(b))

    def tool_yaw(self) -> float:
        j = self.joint_positions()
        return float(j[0] + j[1] + j[3] + math.pi / 2)

    # -- gripper -----------------------------------------------------------------------------
    def open_gripper(self, opening: float, wait: bool = True, timeout: float = 0.5):
        """
        Open the jaws to ``opening`` [m] (at most the gripper's max_opening).

        With ``wait``, step until the fingers are there (or ``timeout`` [s] has passed). Raises
        InvalidInput for a non-finite opening (a NaN finger target turns every joint of the arm
        NaN).
        """
        finite('opening', opening)
        self._closing = None
        half = min(max(opening / 2.0, 0.0), self.gripper.max_opening / 2)
        self._opening_target = 2.0 * half
        for finger in self.fingers:
            self._call(pybullet.setJointMotorControl2, self.robot, finger,
                       pybullet.POSITION_CONTROL, targetPosition=half, force=40.0,
                       maxVelocity=FINGER_SPEED)
        if wait:
            deadline = self.time + timeout
            while not self.gripper_open and self.time < deadline:
                self.step()

    @property
    def gripper_opening(self) -> float:
        """Distance the fingers have travelled apart from closed [m]."""
        return float(sum(self._call(pybullet.getJointState, self.robot, f)[0]
                         for f in self.fingers))

    @property
    def gripper_open(self) -> bool:
        """Tell whether the fingers have reached the last commanded opening (within 1 mm)."""
        return abs(self.gripper_opening - self._opening_target) <= 1e-3

    def set_pad_friction(self, coefficient: Optional[float] = None):
        """Set the pads' friction coefficient (None: the configured one), e.g. for a slip."""
        value = self.config.pad_friction if coefficient is None else float(coefficient)
        for pad in self.pads:
            self._call(pybullet.changeDynamics, self.robot, pad, lateralFriction=value)

    def command_close(self, force: Optional[float] = None, timeout: float = 1.0,
                      bearing_damping: Optional[float] = None):
        """
        Start squeezing with ``force`` [N] (limited by the gripper).

        The pad bearings are damped at ``bearing_damping`` [N m s/rad] (None: the gripper's own
        damping); gripper_result is the part both pads press on once the grasp has settled, None
        if the jaws met nothing.
        """
        if force is not None:
            finite('squeeze_force', force)
        if bearing_damping is not None and not 0.0 <= bearing_damping < math.inf:
            raise ValueError(f'bearing_damping must be finite and >= 0 N m s/rad, got '
                             f'{bearing_damping}')
        self.bearing_damping = self.gripper.bearing_damping if bearing_damping is None \
            else float(bearing_damping)
        force = min(force or self.gripper.max_squeeze, self.gripper.max_squeeze)
        for finger in self.fingers:
            self._call(pybullet.setJointMotorControl2, self.robot, finger,
                       pybullet.VELOCITY_CONTROL, targetVelocity=-CLOSING_SPEED, force=force)
        self.gripper_result = None
        self._closing = (self.time + timeout, None)

    def close_gripper(self, force: Optional[float] = None, timeout: float = 1.0,
                      bearing_damping: Optional[float] = None) -> Optional[int]:
        """Squeeze and wait (as command_close); returns the held part's instance id or None."""
        self.command_close(force, timeout, bearing_damping)
        while self.gripper_busy:
            self.step()
        return self.gripper_result

    def held_part(self) -> Optional[int]:
        """Return the part both pads press on with more than the contact threshold, or None."""
        for instance_id, (_, body) in self.parts.items():
            forces = []
            for pad in self.pads:
                contacts = self._call(pybullet.getContactPoints, self.robot, body.body_id, pad)
                forces.append(sum(c[9] for c in contacts))
            if min(forces) > self.config.contact_force_threshold:
                return instance_id
        return None

    def render(self, width=640, height=480):
        """
        Render an RGB image (height, width, 3) uint8 of the cell from a fixed camera.

        Works headless: PyBullet's software renderer.
        """
        view = self._call(pybullet.computeViewMatrix, cameraEyePosition=[1.3, 0.6, 0.8],
                          cameraTargetPosition=[0.45, -0.2, 0.0], cameraUpVector=[0, 0, 1])
        projection = self._call(pybullet.computeProjectionMatrixFOV, fov=50.0,
                                aspect=width / height, nearVal=0.05, farVal=5.0)
        _, _, rgba, _, _ = self._call(pybullet.getCameraImage, width, height, view, projection,
                                      renderer=pybullet.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

    def reach_check(self, x, y, z):
        """Raise UnreachableError if the jaw centre cannot reach world (x, y, z)."""
        inverse_kinematics(self.config.geometry, x - self.base[0], y - self.base[1], z, 0.0,
                           True)
