"""The checks of pivot_workcell_sim.command_validation: each malformed field of an arm or
gripper command or a spawn request is named, and well-formed ones pass (no ROS graph)."""

import math

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest

from pivot_msgs.msg import ArmCommand, GripperCommand
from pivot_msgs.srv import SpawnPart
from pivot_workcell_sim.command_validation import (arm_command_problem, gripper_command_problem,
                                                   spawn_problem)

NAN, INF = math.nan, math.inf

@pytest.mark.parametrize('fields, named', [
    ({'mode': 7}, 'mode must be CARTESIAN (0) or JOINTS (1), got 7'),
    ({'wrist_yaw': INF}, 'wrist_yaw must be finite'),
    ({'wrist_yaw': 1e300}, 'wrist_yaw must be in'),
    ({'tool_position': Point(x=NAN, y=0.0, z=0.1)}, 'tool_position.x must be finite'),
    ({'speed_scale': NAN}, 'speed_scale must be finite'),
    ({'mode': 1, 'joint_targets': [0.0, NAN, 0.1, 0.0]}, 'joint_targets[1] must be finite'),
    ({'mode': 1, 'joint_targets': [0.0, 0.1]}, 'joint_targets needs 4 values, got 2'),
])
def test_a_bad_arm_command_is_refused_naming_the_field(fields, named):
    values = dict(command_id=1, tool_position=Point(x=0.5, y=-0.2, z=0.1))
    values.update(fields)
    problem = arm_command_problem(ArmCommand(**values))
    assert problem is not None and named in problem, problem


def test_good_arm_commands_pass():
    assert arm_command_problem(ArmCommand(tool_position=Point(x=0.5, y=-0.2, z=0.1),
                                          wrist_yaw=-3.0)) is None
    assert arm_command_problem(ArmCommand(mode=ArmCommand.JOINTS,
                                          joint_targets=[0.1, -0.2, 0.05, 1.0])) is None


@pytest.mark.parametrize('fields, named', [
    ({'action': GripperCommand.OPEN, 'opening': NAN}, 'opening must be finite'),
    ({'action': GripperCommand.CLOSE, 'squeeze_force': -INF}, 'squeeze_force must be finite'),
    ({'action': GripperCommand.CLOSE, 'bearing_damping': NAN}, 'bearing_damping'),
    ({'action': 5}, 'action must be OPEN (0) or CLOSE (1), got 5'),
    ({'action': GripperCommand.OPEN, 'opening': 1e300}, 'opening must be in 0..1'),
    ({'action': GripperCommand.OPEN, 'opening': -0.01}, 'opening must be in 0..1'),
    ({'action': GripperCommand.CLOSE, 'squeeze_force': -1e300}, 'squeeze_force must be in'),
    ({'action': GripperCommand.CLOSE, 'bearing_damping': 1e300}, 'bearing_damping must be in'),
])
def test_a_bad_gripper_command_is_refused_naming_the_field(fields, named):
    problem = gripper_command_problem(GripperCommand(**fields))
    assert problem is not None and named in problem, problem
    assert gripper_command_problem(GripperCommand(action=GripperCommand.OPEN,
                                                  opening=0.1)) is None


@pytest.mark.parametrize('x, named', [(NAN, 'must be finite'), (INF, 'must be finite'),
                                      (-1e30, 'must be in -10..10')])
def test_a_spawn_outside_the_cell_is_refused_naming_the_field(x, named):
    request = SpawnPart.Request(part_type='notched_block', random_orientation=True,
                                pose=Pose(position=Point(x=x, y=0.0)))
    problem = spawn_problem(request)
    assert problem is not None and 'pose.position.x' in problem and named in problem
    request.pose.position.x = 0.1
    assert spawn_problem(request) is None
    request.random_orientation = False
    request.pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    assert 'pose.orientation' in spawn_problem(request)
