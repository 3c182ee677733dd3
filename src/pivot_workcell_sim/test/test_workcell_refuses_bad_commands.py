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
The Workcell refuses a non-finite or out-of-cell command, naming the field.

Its joints stay what they were: a NaN opening once turned every joint of the arm NaN.
"""

import math
import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pytest

from pivot_workcell_sim.workcell import Workcell
from pivot_executor.validation import InvalidInput
from pivot_planner.core import load_part

PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
NAN, INF = math.nan, math.inf


@pytest.fixture(scope='module')
def cell():
    cell = Workcell()
    cell.step(60)
    yield cell
    cell.close()


def _joints(cell):
    return np.array([cell.joint_state(name)[0] for name in cell.joints])


@pytest.mark.parametrize('command, field', [
    (lambda c: c.open_gripper(NAN, wait=False), 'opening'),
    (lambda c: c.open_gripper(INF, wait=False), 'opening'),
    (lambda c: c.command_joints([0.0, NAN, 0.05, 0.0]), 'joint_targets'),
    (lambda c: c.command_joints([0.0, 0.0, 0.05]), 'joint_targets'),
    (lambda c: c.command_joints([0.0, 0.0, 0.05, 0.0], speed_scale=NAN), 'speed_scale'),
    (lambda c: c.exact_yaw_joints(0.6, -0.3, 0.1, INF), 'wrist_yaw'),
    (lambda c: c.turning_joints(NAN, -0.3, 0.1, 0.0), 'x'),
    (lambda c: c.command_close(NAN), 'squeeze_force'),
    (lambda c: c.follow_trajectory([0.5], [[0.0, NAN, 0.05, 0.0]]), 'points'),
    (lambda c: c.follow_trajectory([0.5, 0.5], [[0.0] * 4, [0.1] * 4]), 'time_from_start'),
    (lambda c: c.follow_trajectory([0.5], [[0.0, 0.0, 0.3, 0.0]]), 'positions'),
])
def test_a_bad_command_is_refused_and_the_joints_stay_finite(cell, command, field):
    before = _joints(cell)
    with pytest.raises(InvalidInput, match=field) as raised:
        command(cell)
    assert raised.value.field == field
    cell.step(120)
    after = _joints(cell)
    assert np.isfinite(after).all(), after
    np.testing.assert_allclose(after, before, atol=2e-3)
    assert not cell.arm_busy
    # The cell still obeys a good command afterwards.
    cell.open_gripper(0.1)
    assert cell.gripper_opening == pytest.approx(0.1, abs=2e-3)


@pytest.mark.parametrize('position, field', [
    ((NAN, 0.0, 0.05), 'position.x'), ((0.0, INF, 0.05), 'position.y'),
    ((-1e30, 0.0, 0.05), 'position.x'), ((0.0, 0.0, 1e6), 'position.z')])
def test_a_part_outside_the_cell_is_refused(cell, position, field):
    part = load_part(os.path.join(PARTS, 'notched_block.stl'), scale=0.001)
    with pytest.raises(InvalidInput, match=field):
        cell.add_part(1, 'notched_block', part, 1000.0, 0.5, np.array(position), np.eye(3))
    with pytest.raises(InvalidInput, match='rotation'):
        cell.add_part(1, 'notched_block', part, 1000.0, 0.5, np.zeros(3), np.full((3, 3), NAN))
    assert 1 not in cell.parts
