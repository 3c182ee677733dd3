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
Checks of the commands and requests the workcell sim serves, before anything moves.

A refused command is reported INVALID_REQUEST with the field and the problem (a refused
trajectory is logged as an error: JointTrajectory has no status), never raised.
"""

from typing import Optional, Sequence

import numpy as np

from pivot_executor.validation import (WORLD_EXTENT, InvalidInput, finite, name_field,
                                       unit_quaternion)

__all__ = ['MAX_TRAJECTORY_POINTS', 'trajectory_problem', 'trajectory_arrays',
           'gripper_command_problem', 'spawn_problem']


MAX_TRAJECTORY_POINTS = 10000   # a longer trajectory is refused (memory, replay cost)
LIMIT_SLACK = 1e-9              # rounding allowed past a joint limit [rad, m]


def trajectory_problem(trajectory, joint_names: Sequence[str], lower: Sequence[float],
                       upper: Sequence[float]) -> Optional[str]:
    """
    Return why a trajectory_msgs/JointTrajectory is refused, or None.

    A refused trajectory leaves the arm holding where it is. The joint names must be
    ``joint_names`` (in any order, each once), at most MAX_TRAJECTORY_POINTS points, each with a
    finite position per joint within [lower, upper], velocities and accelerations empty or one
    finite value per joint, and time_from_start increasing strictly from >= 0. (No points at
    all is valid: stop.)
    """
    try:
        names = list(trajectory.joint_names)
        if sorted(names) != sorted(joint_names) or len(set(names)) != len(names):
            raise InvalidInput('joint_names', f'joint_names must be {list(joint_names)} in any '
                                              f'order, each once, got {names}')
        if len(trajectory.points) > MAX_TRAJECTORY_POINTS:
            raise InvalidInput('points', f'at most {MAX_TRAJECTORY_POINTS} points, got '
                                         f'{len(trajectory.points)}')
        limits = {name: (low, high) for name, low, high in zip(joint_names, lower, upper)}
        previous = None
        for index, point in enumerate(trajectory.points):
            field = f'points[{index}]'
            if len(point.positions) != len(names):
                raise InvalidInput(f'{field}.positions', f'{field}.positions needs '
                                                         f'{len(names)} values, got '
                                                         f'{len(point.positions)}')
            for name, value in zip(names, point.positions):
                low, high = limits[name]
                label = f'{field}.positions ({name})'
                value = finite(label, value)
                if not low - LIMIT_SLACK <= value <= high + LIMIT_SLACK:
                    raise InvalidInput(label, f'{label} must be in {low:g}..{high:g} (the joint '
                                              f'limits), got {value:g}')
            for kind in ('velocities', 'accelerations'):
                values = list(getattr(point, kind))
                if values and len(values) != len(names):
                    raise InvalidInput(f'{field}.{kind}', f'{field}.{kind} needs 0 or '
                                                          f'{len(names)} values, got '
                                                          f'{len(values)}')
                for name, value in zip(names, values):
                    finite(f'{field}.{kind} ({name})', value)
            stamp = point.time_from_start
            time = stamp.sec + stamp.nanosec * 1e-9
            if time < 0.0 or (previous is not None and time <= previous):
                raise InvalidInput(f'{field}.time_from_start',
                                   f'{field}.time_from_start must increase strictly from >= 0, '
                                   f'got {time:.9f} s after {previous} s')
            previous = time
    except InvalidInput as error:
        return str(error)
    return None


def trajectory_arrays(trajectory, joint_names: Sequence[str]):
    """
    Return the times and positions of a trajectory that passed trajectory_problem.

    The result is (times (n,) [s], positions (n, len(joint_names)) in the order of
    ``joint_names``).
    """
    order = [list(trajectory.joint_names).index(name) for name in joint_names]
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                      for p in trajectory.points], dtype=np.float64)
    positions = np.array([[p.positions[i] for i in order] for p in trajectory.points],
                         dtype=np.float64).reshape(len(times), len(joint_names))
    return times, positions


GRIPPER_ACTIONS = {0: 'OPEN', 1: 'CLOSE'}
# Bounds of a well-formed gripper command, far beyond any gripper of the cell: a value past
# them is malformed and refused (the fault benchmark's opening of 1e300 was taken as a command
# and preempted the executor's).
OPENING_LIMIT = 1.0       # [m]
SQUEEZE_LIMIT = 1e4       # [N], either sign (<= 0: the gripper's default)
DAMPING_LIMIT = 1e3       # [N m s/rad], either sign (<= 0: the gripper's configured one)


def gripper_command_problem(command) -> Optional[str]:
    """Return why a GripperCommand is refused (INVALID_REQUEST), or None."""
    try:
        if command.action not in GRIPPER_ACTIONS:
            raise InvalidInput('action', f'action must be OPEN (0) or CLOSE (1), got '
                                         f'{command.action}')
        if command.action == 0:
            finite('opening', command.opening, 0.0, OPENING_LIMIT)
        else:
            finite('squeeze_force', command.squeeze_force, -SQUEEZE_LIMIT, SQUEEZE_LIMIT)
            finite('bearing_damping', command.bearing_damping, -DAMPING_LIMIT, DAMPING_LIMIT)
    except InvalidInput as error:
        return str(error)
    return None


def spawn_problem(request) -> Optional[str]:
    """
    Return why a SpawnPart request is refused (INVALID_REQUEST), or None.

    The drop point must be a finite point of the cell and, unless drawn at random, the
    orientation a quaternion.
    """
    try:
        name_field('part_type', request.part_type)
        for axis in 'xy':
            finite(f'pose.position.{axis}', getattr(request.pose.position, axis),
                   -WORLD_EXTENT, WORLD_EXTENT)
        if not request.random_orientation:
            unit_quaternion('pose.orientation', request.pose.orientation)
    except InvalidInput as error:
        return str(error)
    return None
