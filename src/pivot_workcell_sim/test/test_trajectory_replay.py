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
The Workcell follows joint trajectories as a joint trajectory controller does.

The setpoint is the points linearly interpolated against sim time, from the current setpoint
before the first point, the last point held after; a later start holds until then; a new
trajectory replaces the one in flight; stop_arm holds where the joints are (PyBullet, the real
arm).
"""

import numpy as np
import pytest

from pivot_workcell_sim.trajectory_replay import TrajectoryReplay
from pivot_workcell_sim.workcell import Workcell


def test_replay_interpolates_from_the_setpoint_and_holds_the_last_point():
    replay = TrajectoryReplay.from_points([0.5, 1.0], [[1.0, 2.0], [3.0, 2.0]], start=10.0,
                                          setpoint=[0.0, 0.0])
    assert replay.end == 11.0 and replay.duration == 1.0
    np.testing.assert_allclose(replay.sample(0.25), [0.5, 1.0])
    np.testing.assert_allclose(replay.sample(0.75), [2.0, 2.0])
    np.testing.assert_allclose(replay.sample(5.0), [3.0, 2.0])
    at_zero = TrajectoryReplay.from_points([0.0, 1.0], [[1.0, 1.0], [2.0, 2.0]], start=0.0,
                                           setpoint=[9.0, 9.0])
    np.testing.assert_allclose(at_zero.sample(0.0), [1.0, 1.0])   # the setpoint is not used


@pytest.fixture(scope='module')
def cell():
    cell = Workcell()
    cell.step(60)
    yield cell
    cell.close()


def _run_until(cell, time):
    while cell.time < time:
        cell.step()


def test_the_arm_follows_replaces_and_stops(cell):
    start, here = cell.time, cell.joint_positions()
    target = np.array([0.5, -0.8, 0.1, 1.0])
    end = cell.follow_trajectory([0.0, 1.0], [here, target])
    assert end == pytest.approx(start + 1.0)
    _run_until(cell, start + 0.5)
    # Halfway along (a position-controlled joint lags its setpoint a little).
    halfway = 0.5 * (target + here)
    assert np.abs(cell.joint_positions() - halfway).max() < 0.05
    _run_until(cell, end + 0.3)
    assert cell.arm_reached(target) and not cell.arm_busy
    # A later start: the arm holds until then.
    other = np.array([-0.3, 0.6, 0.05, -0.5])
    cell.follow_trajectory([0.5], [other], start=cell.time + 0.5)
    _run_until(cell, cell.time + 0.4)
    assert cell.arm_reached(target)
    _run_until(cell, cell.time + 1.0)
    assert cell.arm_reached(other)
    # Replaced in flight, then stopped.
    cell.follow_trajectory([3.0], [target])
    _run_until(cell, cell.time + 0.5)
    cell.follow_trajectory([0.5], [[0.0, 0.0, 0.0, 0.0]])
    _run_until(cell, cell.time + 0.9)
    assert cell.arm_reached([0.0, 0.0, 0.0, 0.0])
    cell.follow_trajectory([2.0], [target])
    _run_until(cell, cell.time + 0.8)
    cell.stop_arm()
    stopped = cell.joint_positions()
    _run_until(cell, cell.time + 1.0)
    np.testing.assert_allclose(cell.joint_positions(), stopped, atol=0.01)
    assert not cell.arm_reached(target) and not cell.arm_busy
