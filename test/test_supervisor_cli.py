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
Test pivot-feeder-ctl against a running cell.

pivot-feeder-ctl against a running cell: every command reaches its service and prints its
answer, and an error status of the executor and of the planner exits 1 with one line. What
each answer prints (every field, NaN, empty, every status name) is tested on hand-built
messages without a cell: src/pivot_executor/test/test_supervisor_output.py.
"""

import subprocess

import pytest

from pivot_bringup.cell_launcher import Cell, executable

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope='module')
def cell(tmp_path_factory):
    cell = Cell('/supervised', str(tmp_path_factory.mktemp('logs')))
    yield cell
    cell.close()


def ctl(*arguments):
    return subprocess.run([executable('pivot_executor', 'pivot-feeder-ctl'), '--namespace',
                           '/supervised', *arguments], capture_output=True, text=True,
                          timeout=180)


def test_commands(cell):
    parts = ctl('parts')
    assert parts.returncode == 0, parts.stderr
    assert 'notched_block' in parts.stdout and '6 stable poses' in parts.stdout
    assert ctl('target', 'notched_block', '2', '--yaw', '0.5').returncode == 0
    assert ctl('start').stdout.strip() == 'feeding: on'
    stats = ctl('stats')
    assert stats.returncode == 0 and stats.stdout.startswith('arrived 0, fed 0')
    matrix = ctl('matrix', 'notched_block', '--mu', '0.5')
    assert matrix.returncode == 0 and '1.000*' in matrix.stdout
    assert ctl('stop').stdout.strip() == 'feeding: off'


@pytest.mark.parametrize('arguments, message', [
    (('target', 'nope', '1'), "set_target_pose: part_type: unknown part type 'nope'; known: "
                              "chamfered_block, motor_cover, notched_block (status 101 "
                              "UNKNOWN_PART)"),   # the README's line
    (('matrix', 'nope'), 'get_transition_matrix: unknown part'),
])
def test_errors_are_one_line(cell, arguments, message):
    result = ctl(*arguments)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and 'Traceback' not in result.stderr
