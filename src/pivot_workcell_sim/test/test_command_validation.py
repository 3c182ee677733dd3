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
The checks of pivot_workcell_sim.command_validation (no ROS graph).

Each malformed field of a joint trajectory, a gripper command or a spawn request is named, and
well-formed ones pass.
"""

import math

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Quaternion
import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pivot_executor.kinematics import ScaraGeometry
from pivot_msgs.msg import GripperCommand
from pivot_msgs.srv import SpawnPart
from pivot_workcell_sim.command_validation import (MAX_TRAJECTORY_POINTS, gripper_command_problem,
                                                   spawn_problem, trajectory_arrays,
                                                   trajectory_problem)

NAN, INF = math.nan, math.inf
JOINTS = ('j1', 'j2', 'j3', 'j4')
GEOMETRY = ScaraGeometry()


def _trajectory(names=JOINTS,
                points=((0.0, (0.0, 0.0, 0.0, 0.0)), (0.5, (0.3, -0.2, 0.1, 1.0)))):
    return JointTrajectory(joint_names=list(names), points=[
        JointTrajectoryPoint(positions=list(positions),
                             time_from_start=Duration(sec=int(t), nanosec=int(round(
                                 (t - int(t)) * 1e9))))
        for t, positions in points])


def _problem(trajectory):
    return trajectory_problem(trajectory, JOINTS, GEOMETRY.lower, GEOMETRY.upper)


@pytest.mark.parametrize('trajectory, named', [
    (_trajectory(names=('j1', 'j2', 'j3')), "joint_names must be ['j1', 'j2', 'j3', 'j4']"),
    (_trajectory(names=('j1', 'j2', 'j3', 'j3')), 'each once'),
    (_trajectory(names=('j1', 'j2', 'j3', 'jx')), 'joint_names'),
    (_trajectory(points=((0.0, (0.0, NAN, 0.0, 0.0)),)),
     'points[0].positions (j2) must be finite'),
    (_trajectory(points=((0.0, (0.0, 0.0, 0.5, 0.0)),)),
     'points[0].positions (j3) must be in 0..0.2 (the joint limits), got 0.5'),
    (_trajectory(points=((0.0, (3.0, 0.0, 0.0, 0.0)),)), 'points[0].positions (j1)'),
    (_trajectory(points=((0.0, (0.0, 0.0, 0.0)),)), 'points[0].positions needs 4 values'),
    (_trajectory(points=((0.2, (0.0,) * 4), (0.2, (0.1, 0.0, 0.0, 0.0)))),
     'points[1].time_from_start must increase strictly'),
    (_trajectory(points=((0.3, (0.0,) * 4), (0.2, (0.1, 0.0, 0.0, 0.0)))),
     'points[1].time_from_start'),
    (_trajectory(points=[(0.001 * i, (0.0,) * 4) for i in range(MAX_TRAJECTORY_POINTS + 1)]),
     f'at most {MAX_TRAJECTORY_POINTS} points'),
])
def test_a_bad_trajectory_is_refused_naming_the_problem(trajectory, named):
    problem = _problem(trajectory)
    assert problem is not None and named in problem, problem


def test_bad_velocities_and_accelerations_are_refused():
    trajectory = _trajectory()
    trajectory.points[1].velocities = [0.0, 0.0, INF, 0.0]
    assert 'points[1].velocities (j3) must be finite' in _problem(trajectory)
    trajectory.points[1].velocities = [0.0, 0.0]
    assert 'points[1].velocities needs 0 or 4 values' in _problem(trajectory)
    trajectory.points[1].velocities = []
    trajectory.points[0].accelerations = [NAN, 0.0, 0.0, 0.0]
    assert 'points[0].accelerations (j1)' in _problem(trajectory)


def test_good_trajectories_pass_in_any_joint_order():
    assert _problem(_trajectory()) is None
    assert _problem(_trajectory(points=())) is None          # empty: stop
    shuffled = _trajectory(names=('j4', 'j3', 'j1', 'j2'),
                           points=((0.1, (1.0, 0.1, 0.3, -0.2)), (0.4, (2.0, 0.0, 0.0, 0.0))))
    assert _problem(shuffled) is None
    times, positions = trajectory_arrays(shuffled, JOINTS)
    np.testing.assert_allclose(times, [0.1, 0.4])
    np.testing.assert_array_equal(positions, [[0.3, -0.2, 0.1, 1.0], [0.0, 0.0, 0.0, 2.0]])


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
