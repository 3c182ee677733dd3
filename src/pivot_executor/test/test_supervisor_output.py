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
Test what pivot-feeder-ctl prints for each response, on hand-built pivot_msgs messages.

What pivot-feeder-ctl prints for each response, on hand-built pivot_msgs messages (no cell,
no DDS): the README's example lines from the numbers behind them (its matrix from the
planner's library), every column of a transition matrix, empty and NaN fields, malformed
messages, and error statuses with the status name as pivot_msgs/Status.msg defines it.
"""

import math
import os
import re

from ament_index_python.packages import get_package_share_directory
import pytest

from pivot_executor.supervisor_cli import (SupervisorError, checked, feeding_text, matrix_text,
                                           parts_text, status_error, status_name,
                                           statistics_text, target_text)
from pivot_executor.validation import target_problem
from pivot_msgs.msg import FeederStatistics, PartInfo, Status, TransitionEntry, TransitionMatrix
from pivot_msgs.srv import FeederControl, SetTargetPose
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.core.transition_graph import plan_lengths
from pivot_planner.message_conversions import transition_matrix_message
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.ros_support import default_parts_dir

README = os.path.join(os.path.dirname(__file__), '..', '..', '..', 'README.md')
UNREACHABLE = 4294967295     # TransitionMatrix.msg's constant, written out


def _readme_session():
    """Return the README's example session of the line supervisor: {command: printed lines}."""
    with open(README, encoding='utf-8') as stream:
        text = stream.read()
    block = text[text.index('## Line supervisor'):]
    block = block[block.index('```\n') + 4:]
    block = block[:block.index('```')]
    session, command = {}, None
    for line in block.splitlines():
        if line.startswith('$ pivot-feeder-ctl '):
            command = line[len('$ pivot-feeder-ctl '):]
            session[command] = []
        else:
            session[command].append(line)
    return session


def _part(part_id, mu, target, poses, grams):
    return PartInfo(part_id=part_id, mu=mu, default_target_pose_id=target, loaded=True,
                    n_stable_poses=poses, mass=grams / 1000.0)


def test_the_readme_s_parts_and_statistics_lines_from_their_numbers():
    session = _readme_session()
    parts = [_part('chamfered_block', 0.6, 0, 7, 29.0), _part('motor_cover', 0.6, 0, 6, 8.0),
             _part('notched_block', 0.5, 0, 6, 162.0)]
    assert parts_text(parts).splitlines() == session['parts']
    # 8 grasps for the 3 fed and 1 recirculated parts: 2 per part that left the pick zone.
    statistics = FeederStatistics(
        arrived=4, fed=3, recirculated=1, failed=0, grasps=8, parts_per_minute=1.3,
        real_time_factor=4.2, recirculation_reasons=[
            '3 failed attempts; last: missed grasp: the jaws closed without the part'],
        recirculation_counts=[1])
    assert statistics_text(statistics).splitlines() == session['stats']
    assert [target_text('notched_block', 0, 0.5)] == session['target notched_block 0 --yaw 0.5']
    assert [feeding_text(True)] == session['start']
    assert [feeding_text(False)] == session['stop']


def test_the_readme_s_matrix_is_the_one_the_cell_s_planner_library_answers():
    """
    Check the README's matrix of notched_block at mu 0.5 against the planner's library.

    The README's matrix of notched_block at mu 0.5, from the library the planner node
    serves (the cell's gripper and pads) through the message the node sends.
    """
    library = PartsLibrary(PlannerSettings(parts_dir=default_parts_dir(), gripper=cell_gripper(),
                                           request_timeout=None))   # however loaded the CPU
    matrix = library.matrix('notched_block', 0.5)
    message = transition_matrix_message('notched_block', matrix, plan_lengths(matrix))
    printed = [line.rstrip() for line in matrix_text(message).splitlines()]
    assert printed == _readme_session()['matrix notched_block --mu 0.5']


def test_the_readme_s_error_line_is_the_executor_s_refusal_with_the_status_name():
    """
    Check the README's error line: the executor's refusal of an unknown part type.

    The executor answers set_target_pose for an unknown part type with UNKNOWN_PART and
    target_problem's message (executor_node._set_target_pose).
    """
    pose_counts = {'chamfered_block': 7, 'motor_cover': 6, 'notched_block': 6}
    status = Status(code=Status.UNKNOWN_PART,
                    message=target_problem('nope', 1, 0.0, pose_counts))
    assert ['pivot-feeder-ctl: ' + status_error('set_target_pose', status)] == \
        _readme_session()['target nope 1']


def test_parts_rounds_the_mass_to_grams_and_tells_why_a_part_did_not_load():
    broken = PartInfo(part_id='bracket', mu=0.45, default_target_pose_id=3, loaded=False,
                      status=Status(code=Status.PART_LOAD_FAILED,
                                    message='mesh bracket.stl is not watertight'))
    lines = parts_text([_part('a_rather_long_part_name', 1.25, 2, 11, 1234.56), broken])
    assert lines.splitlines() == [
        'a_rather_long_part_name mu 1.25  target 2  11 stable poses, 1235 g',
        'bracket              mu 0.45  target 3  not loaded: mesh bracket.stl is not '
        'watertight']


def test_an_empty_library_says_so():
    assert parts_text([]) == "no part types in the planner's library"


def test_statistics_of_a_fresh_cell_and_of_nan_rates():
    fresh = statistics_text(FeederStatistics())
    # No part left the pick zone: no division by zero, and no reason lines.
    assert fresh.splitlines() == [
        'arrived 0, fed 0, recirculated 0, failed 0',
        'grasps 0 (0.00 per part), 0.0 parts/min (sim time), real-time factor 0.0']
    odd = statistics_text(FeederStatistics(arrived=7, fed=2, recirculated=3, failed=2,
                                           grasps=11, parts_per_minute=math.nan,
                                           real_time_factor=math.inf))
    assert odd.splitlines()[1] == \
        'grasps 11 (2.20 per part), nan parts/min (sim time), real-time factor inf'


def test_statistics_list_every_reason_with_its_count_in_order():
    text = statistics_text(FeederStatistics(
        arrived=9, fed=5, recirculated=4, grasps=13, parts_per_minute=12.345,
        real_time_factor=0.96, recirculation_reasons=['no plan: x', 'part lost: y'],
        recirculation_counts=[3, 1]))
    assert text.splitlines() == [
        'arrived 9, fed 5, recirculated 4, failed 0',
        'grasps 13 (1.44 per part), 12.3 parts/min (sim time), real-time factor 1.0',
        '  recirculated 3: no plan: x', '  recirculated 1: part lost: y']


def test_statistics_with_reasons_and_counts_of_different_lengths_are_refused():
    statistics = FeederStatistics(recirculation_reasons=['a', 'b'], recirculation_counts=[1])
    with pytest.raises(SupervisorError, match='2 recirculation reasons but 1 counts'):
        statistics_text(statistics)


def _matrix(part_id, mu, m, cells, lengths):
    """Return cells[(i, j)] = (accessible, feasible, required_mu); lengths: m*m plan lengths."""
    entries = []
    for i in range(m):
        for j in range(m):
            accessible, feasible, required = cells.get((i, j), (False, False, 0.0))
            entries.append(TransitionEntry(from_pose_id=i, to_pose_id=j, accessible=accessible,
                                           feasible=feasible, required_mu=required))
    return TransitionMatrix(part_id=part_id, mu=mu, m=m, entries=entries,
                            plan_lengths=lengths)


def test_matrix_marks_the_diagonal_inaccessible_and_infeasible_entries():
    # 0 -> 1 needs mu 0.25 (feasible at 0.5), 1 -> 0 needs 1.0 (infeasible), 2 is cut off.
    matrix = _matrix('widget', 0.5, 3, {(0, 1): (True, True, 0.25),
                                        (1, 0): (True, False, 1.0),
                                        (0, 2): (True, True, 0.0)},
                     [0, 1, 1, 2, 0, 3, UNREACHABLE, UNREACHABLE, 0])
    assert matrix_text(matrix).splitlines() == [
        'widget: 3 stable poses, mu = 0.5 (required friction; - no single grasp; '
        '* infeasible)',
        'from\\to        0       1       2',
        '      0        .  0.250   0.000 ',
        '      1   1.000*       .       -',
        '      2        -       -       .',
        'fewest grasps: 0->1: 1; 0->2: 1; 1->0: 2; 1->2: 3; 2->0: x; 2->1: x']


def test_matrix_prints_nan_friction_and_an_empty_part():
    matrix = _matrix('odd', math.inf, 2, {(0, 1): (True, False, math.nan)}, [0, 1, 1, 0])
    lines = matrix_text(matrix).splitlines()
    assert lines[0].startswith('odd: 2 stable poses, mu = inf ')
    assert lines[2:4] == ['      0        .    nan*', '      1        -       .']
    assert matrix_text(_matrix('none', 0.5, 0, {}, [])).splitlines()[1:] == \
        ['from\\to ', 'fewest grasps: ']


@pytest.mark.parametrize('entries, lengths', [(3, 4), (4, 3), (0, 0)])
def test_a_matrix_whose_entries_do_not_fill_m_by_m_is_refused(entries, lengths):
    matrix = TransitionMatrix(part_id='p', m=2, entries=[TransitionEntry()] * entries,
                              plan_lengths=[0] * lengths)
    with pytest.raises(SupervisorError, match=f'2 stable poses need 4 entries and plan '
                                              f'lengths, got {entries} and {lengths}'):
        matrix_text(matrix)


def _status_codes():
    """{name: code} of the constants in the installed Status.msg, read as text."""
    path = os.path.join(get_package_share_directory('pivot_msgs'), 'msg', 'Status.msg')
    with open(path, encoding='utf-8') as stream:
        return {m.group(1): int(m.group(2)) for m in
                re.finditer(r'^uint16 ([A-Z_]+) = (\d+)', stream.read(), re.MULTILINE)}


def test_every_status_code_prints_its_name_from_the_interface_definition():
    codes = _status_codes()
    assert len(codes) == 22 and codes['JAWS_BLOCKED'] == 307
    for name, code in codes.items():
        assert status_name(code) == name
    assert status_name(999) == 'unknown code'


@pytest.mark.parametrize('response, name, line', [
    (SetTargetPose.Response(status=Status(code=102, message='target pose 17 must be in 0..5')),
     'set_target_pose', 'set_target_pose: target pose 17 must be in 0..5 '
                        '(status 102 INVALID_REQUEST)'),
    (FeederControl.Response(status=Status(code=301, message='a job is under way')),
     'feeder_control', 'feeder_control: a job is under way (status 301 FEEDER_BUSY)'),
    (FeederControl.Response(status=Status(code=399, message='')),
     'feeder_control', 'feeder_control: no message (status 399 FEEDER_INTERNAL_ERROR)'),
    (FeederControl.Response(status=Status(code=250, message='new band')),
     'feeder_control', 'feeder_control: new band (status 250 unknown code)'),
])
def test_an_error_status_raises_its_one_line(response, name, line):
    with pytest.raises(SupervisorError) as raised:
        checked(name, response)
    assert str(raised.value) == line and '\n' not in str(raised.value)


def test_a_successful_response_passes_unchanged():
    response = FeederControl.Response(status=Status(code=Status.SUCCESS, message='ok'),
                                      feeding=True)
    assert checked('feeder_control', response) is response
