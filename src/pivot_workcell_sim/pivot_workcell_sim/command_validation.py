"""Checks of the commands and requests the workcell sim serves, before anything moves: a
refused command is reported INVALID_REQUEST with the field and the problem, never raised."""

from typing import Optional

from pivot_executor.validation import (ANGLE_LIMIT, WORLD_EXTENT, InvalidInput, finite,
                                       name_field, point_field, unit_quaternion)

__all__ = ['arm_command_problem', 'gripper_command_problem', 'spawn_problem']


ARM_MODES = {0: 'CARTESIAN', 1: 'JOINTS'}


def arm_command_problem(command) -> Optional[str]:
    """Why an ArmCommand is refused before it moves a joint (INVALID_REQUEST), or None."""
    try:
        if command.mode not in ARM_MODES:
            raise InvalidInput('mode', f'mode must be CARTESIAN (0) or JOINTS (1), got '
                                       f'{command.mode}')
        finite('speed_scale', command.speed_scale)
        if command.mode == 1:
            targets = list(command.joint_targets)
            if len(targets) != 4:
                raise InvalidInput('joint_targets', f'joint_targets needs 4 values, got '
                                                    f'{len(targets)}')
            for index, value in enumerate(targets):
                finite(f'joint_targets[{index}]', value)
        else:
            point_field('tool_position', command.tool_position)
            finite('wrist_yaw', command.wrist_yaw, -ANGLE_LIMIT, ANGLE_LIMIT)
    except InvalidInput as error:
        return str(error)
    return None


GRIPPER_ACTIONS = {0: 'OPEN', 1: 'CLOSE'}
# Bounds of a well-formed gripper command, far beyond any gripper of the cell: a value past
# them is malformed and refused (the fault benchmark's opening of 1e300 was taken as a command
# and preempted the executor's).
OPENING_LIMIT = 1.0       # [m]
SQUEEZE_LIMIT = 1e4       # [N], either sign (<= 0: the gripper's default)
DAMPING_LIMIT = 1e3       # [N m s/rad], either sign (<= 0: the gripper's configured one)


def gripper_command_problem(command) -> Optional[str]:
    """Why a GripperCommand is refused (INVALID_REQUEST), or None."""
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
    """Why a SpawnPart request is refused (INVALID_REQUEST), or None: the drop point must be a
    finite point of the cell and, unless drawn at random, the orientation a quaternion."""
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
