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
Test the cell's health rules (pivot_planner.diagnostics), ROS-free.

Rates over a window, the executor's dependency faults and the level each node reports,
table-driven.
"""

import pytest

from pivot_planner.diagnostics import (ERROR, OK, WARN, NodeHealth, RateMeter,
                                       dependency_faults, executor_health, managed_health,
                                       planner_health, sensor_health, sim_health)


def test_rate_meter_counts_the_window_only():
    meter = RateMeter(window=2.0)
    for k in range(40):            # 4 Hz for 10 s (binary-exact times)
        meter.tick(k * 0.25)
    assert meter.rate(9.75) == pytest.approx(9 / 2.0)   # events at 7.75 .. 9.75
    assert meter.rate(12.0) == 0.0
    with pytest.raises(ValueError, match='window'):
        RateMeter(window=0.0)


HEARD = {'clock': 9.5, 'joint_states': 9.0, 'part_detections': 8.0}


@pytest.mark.parametrize('now, heard, planner_ready, expected', [
    (10.0, HEARD, True, ()),
    (12.5, HEARD, True, ('camera silent: no part_detections for 4.5 s',)),
    (13.2, HEARD, True, ('no joint_states for 4.2 s',
                         'camera silent: no part_detections for 5.2 s')),
    (2.0, {'clock': None}, False, ()),                      # start-up grace
    (5.0, {'clock': None}, False, ('no clock for 5.0 s (never heard)',
                                   'planner service plan_reorientation absent')),
    (10.0, HEARD, False, ('planner service plan_reorientation absent',)),
])
def test_dependency_faults(now, heard, planner_ready, expected):
    assert dependency_faults(now, 0.0, heard, 4.0, planner_ready) == expected


def _executor(faults=(), feeding=True, camera_rate=10.0):
    return executor_health(faults, 'APPROACH', feeding, 2, 5, 1, 0, camera_rate, 100.0,
                           'camera silent')


def test_executor_levels_and_values():
    assert _executor().level == OK
    faulty = _executor(faults=('no clock for 5.0 s', 'planner service absent'))
    assert faulty.level == ERROR
    assert faulty.message == 'FAULT: no clock for 5.0 s; planner service absent'
    assert _executor(camera_rate=0.5).level == WARN
    assert _executor(feeding=False, camera_rate=0.0).level == OK
    values = dict(_executor().values)
    assert values['parts_in_flight'] == '2' and values['camera_frame_rate'] == '10'
    assert values['last_fault'] == 'camera silent'


@pytest.mark.parametrize('prepared, failed, count, level', [
    (('a', 'b'), {}, 2, OK), (('a',), {}, 2, WARN), ((), {}, 0, ERROR),
    (('a',), {'b': 'mesh not watertight'}, 2, ERROR),
])
def test_planner_levels(prepared, failed, count, level):
    health = planner_health(prepared, failed, count, 0.0)
    assert health.level == level
    assert dict(health.values)['prepared'] == str(len(prepared))


@pytest.mark.parametrize('rate, age, level', [
    (10.0, 0.1, OK), (4.0, 0.1, WARN), (10.0, 3.0, ERROR), (0.0, None, ERROR)])
def test_sensor_levels(rate, age, level):
    assert sensor_health(rate, 10.0, age, 2.0).level == level


@pytest.mark.parametrize('achieved, wanted, level', [
    (5.3, 0.0, OK), (0.9, 1.0, OK), (0.7, 1.0, WARN)])
def test_sim_levels(achieved, wanted, level):
    health = sim_health(achieved, wanted, 3, 12.0)
    assert health.level == level
    assert dict(health.values)['parts'] == '3'


@pytest.mark.parametrize('state, failure, extra, level, message', [
    ('active', '', (), WARN, 'the node\'s own'),
    ('inactive', '', (('parts', '2'),), OK, 'inactive: configured, feeding paused'),
    ('unconfigured', '', (), OK, 'unconfigured: waiting for configure'),
    ('unconfigured', "parts_dir '/x' is not a directory", (), ERROR,
     "unconfigured: configure failed: parts_dir '/x' is not a directory"),
    ('finalized', '', (), OK, 'finalized: shut down'),
    ('configuring', '', (), OK, 'configuring: in transition'),
])
def test_managed_levels_carry_the_lifecycle_state(state, failure, extra, level, message):
    def own():
        return NodeHealth(WARN, "the node's own", (('rate', '1'),))
    health = managed_health(state, own if state == 'active' else None, failure, extra)
    values = dict(health.values)
    assert (health.level, health.message, values['lifecycle_state']) == (level, message, state)
    assert set(dict(extra)) <= set(values)
    assert ('rate' in values) == (state == 'active')
