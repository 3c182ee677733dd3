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
Test the treadmill belt.

It carries resting parts at the belt speed without spinning them, and stops them when it
stops.
"""

import math
import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pytest

from pivot_workcell_sim.belt import BeltConfig, BeltWatchdog
from pivot_workcell_sim.workcell import Workcell, WorkcellConfig
from pivot_planner.core import load_part, stable_poses
from pivot_planner.core.orientation import rest_rotation

PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')


@pytest.mark.parametrize('name', ['notched_block', 'chamfered_block', 'motor_cover'])
def test_parts_ride_the_belt_at_its_speed(name):
    part = load_part(os.path.join(PARTS, f'{name}.stl'), scale=0.001)
    pose = stable_poses(part, min_margin=5e-4)[0]
    cell = Workcell(WorkcellConfig(belt=BeltConfig()))
    try:
        rotation = rest_rotation(pose.normal, 0.3)
        start = np.array([0.0, 0.0, pose.com_height + 1e-3]) - rotation @ part.com
        cell.add_part(1, name, part, 1000.0, 0.6, start, rotation)
        cell.step(240)
        cell.belt.speed = 0.1
        cell.step(240)                            # accelerate
        origin, rotation_before, _, _ = cell.part_state(1)
        before = origin + rotation_before @ part.com
        cell.step(240)                            # one second at speed
        origin, rotation_after, linear, angular = cell.part_state(1)
        after = origin + rotation_after @ part.com
        assert after[0] - before[0] == pytest.approx(0.1, abs=0.003)
        assert abs(after[1] - before[1]) < 0.002
        assert np.linalg.norm(angular) < 0.05
        np.testing.assert_allclose(rotation_after, rotation_before, atol=0.02)
        cell.belt.speed = 0.0
        cell.step(240)
        stopped, _, linear, _ = cell.part_state(1)
        cell.step(240)
        assert np.linalg.norm(cell.part_state(1)[0] - stopped) < 1e-3
        assert not cell.belt.past_end(stopped) and cell.belt.on_belt(stopped + rotation @ part.com)
    finally:
        cell.close()


def test_same_seed_same_world():
    """Two worlds built and stepped alike end bit-identical (PyBullet is deterministic)."""
    from scipy.spatial.transform import Rotation

    def run(seed):
        part = load_part(os.path.join(PARTS, 'notched_block.stl'), scale=0.001)
        cell = Workcell(WorkcellConfig(belt=BeltConfig()))
        try:
            rng = np.random.default_rng(seed)
            for index in range(3):
                rotation = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
                cell.add_part(index + 1, 'notched_block', part, 2700.0, 0.5,
                              np.array([-0.2 + 0.1 * index, 0.0, 0.06]) - rotation @ part.com,
                              rotation)
            cell.belt.speed = 0.05
            cell.step(480)
            return np.concatenate([np.concatenate(cell.part_state(i)[:2], axis=None)
                                   for i in (1, 2, 3)])
        finally:
            cell.close()

    first, again, other = run(5), run(5), run(6)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_the_watchdog_stops_the_belt_only_after_commands_stop():
    watchdog = BeltWatchdog(1.0)
    assert not watchdog.expired(100.0)        # never commanded: the initial speed runs on
    watchdog.command(2.0)
    assert not watchdog.expired(3.0)          # within the timeout
    assert watchdog.expired(3.01)             # the controller went quiet
    watchdog.command(10.0)                    # and came back
    assert not watchdog.expired(10.5)
    assert not BeltWatchdog(0.0).expired(1e9)  # off
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match='timeout'):
            BeltWatchdog(bad)
