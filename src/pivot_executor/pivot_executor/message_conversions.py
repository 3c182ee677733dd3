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
Conversions between pivot_msgs / trajectory_msgs and the feeding state machine's vocabulary.

The executor node's one place for them (feeding_io holds the ROS-free side).
"""

from builtin_interfaces.msg import Duration
import numpy as np
from pivot_msgs.msg import ExecutorState, FeederEvent, MotionStatus, PartDetection, Status
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pivot_planner.core.orientation import quaternion_to_matrix

from .arm_trajectory import JOINT_NAMES
from .feeding import FAILED, FED, RECIRCULATED
from .feeding_io import (ARM, GRIPPER, NOT_AT_REST, PlanAnswer, PlannedStep, Sighting,
                         StepGrasp)

__all__ = ['STATUS_NAMES', 'PHASE_NAMES', 'status_code', 'phase_value', 'source_name',
           'sighting', 'plan_answer', 'trajectory_message', 'feeder_event']

assert NOT_AT_REST == PartDetection.NOT_AT_REST


def _constants(message_class):
    """Return {value: name} of a message's integer constants."""
    return {getattr(message_class, name): name for name in dir(message_class)
            if name.isupper() and not name.endswith('__DEFAULT') and
            isinstance(getattr(message_class, name), int)}


STATUS_NAMES = _constants(Status)         # code -> name
PHASE_NAMES = _constants(ExecutorState)   # phase -> name
_SOURCES = {MotionStatus.ARM: ARM, MotionStatus.GRIPPER: GRIPPER}
_OUTCOMES = {FED: FeederEvent.FED, RECIRCULATED: FeederEvent.RECIRCULATED,
             FAILED: FeederEvent.FAILED}


def status_code(name: str) -> int:
    """Return the pivot_msgs/Status code named ``name``."""
    return getattr(Status, name)


def phase_value(name: str) -> int:
    """Return the pivot_msgs/ExecutorState phase named ``name``."""
    return getattr(ExecutorState, name)


def source_name(source: int):
    """Return ARM or GRIPPER for a MotionStatus source, or None for an unknown one."""
    return _SOURCES.get(source)


def sighting(detection, quaternion) -> Sighting:
    """Return the Sighting of a validated PartDetection with its unit ``quaternion`` (xyzw)."""
    p = detection.pose.position
    quaternion = tuple(float(q) for q in quaternion)
    return Sighting(int(detection.instance_id), detection.part_type,
                    int(detection.stable_pose_id), np.array([p.x, p.y, p.z]), quaternion,
                    quaternion_to_matrix(list(quaternion)))


def _vector(v):
    return np.array([v.x, v.y, v.z])


def _step(step) -> PlannedStep:
    grasp = step.grasp
    turn = step.tumble_rotation
    return PlannedStep(
        StepGrasp(_vector(grasp.contact_positive), _vector(grasp.contact_negative),
                  _vector(grasp.axis), float(grasp.hang_distance),
                  _vector(grasp.pivot_configuration)),
        int(step.pose_after),
        quaternion_to_matrix([turn.x, turn.y, turn.z, turn.w]) if grasp.capturing else None)


def plan_answer(response) -> PlanAnswer:
    """Return the PlanAnswer of a PlanReorientation response."""
    code = response.status.code
    steps = tuple(_step(s) for s in response.plan.steps) if code == Status.SUCCESS else ()
    return PlanAnswer(STATUS_NAMES.get(code, 'PLANNER_INTERNAL_ERROR'),
                      response.status.message, bool(response.start_at_rest),
                      int(response.classified_start_pose_id), steps)


def trajectory_message(trajectory) -> JointTrajectory:
    """Return the JointTrajectory of an arm_trajectory.ArmTrajectory (stamp 0: on receipt)."""
    message = JointTrajectory(joint_names=list(JOINT_NAMES))
    for t, positions, velocities, accelerations in zip(
            trajectory.times, trajectory.positions, trajectory.velocities,
            trajectory.accelerations):
        seconds = int(t)
        message.points.append(JointTrajectoryPoint(
            positions=positions.tolist(), velocities=velocities.tolist(),
            accelerations=accelerations.tolist(),
            time_from_start=Duration(sec=seconds,
                                     nanosec=min(int(round((t - seconds) * 1e9)), 999999999))))
    return message


def feeder_event(ended) -> FeederEvent:
    """Return the FeederEvent of a feeding_io.PartEnded (the header is the caller's)."""
    return FeederEvent(instance_id=ended.instance_id, part_type=ended.part_type,
                       outcome=_OUTCOMES[ended.outcome],
                       reason=Status(code=status_code(ended.code), message=ended.reason),
                       target_pose_id=int(ended.target_pose_id),
                       final_pose_id=int(ended.final_pose_id), grasps=int(ended.grasps),
                       duration=float(ended.duration))
