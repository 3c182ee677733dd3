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
pivot-plan precompute (cli.main): a process pool fills the store, later runs answer from it.

A process pool fills the store, a second run and a planner with the node's settings answer from
it, and bad input is one line and exit code 2.
"""

import os

import pytest

from pivot_planner.cli import main
from pivot_planner.core.gripper import default_gripper_file, read_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.result_store import ResultStore
from test_result_store import write_parts


@pytest.mark.slow
def test_precompute_fills_the_store_the_planner_reads(tmp_path, capsys):
    parts = write_parts(str(tmp_path / 'parts'))
    with open(os.path.join(parts, 'broken.yaml'), 'w', encoding='utf-8') as stream:
        stream.write('mesh: missing.stl\n')
    store = str(tmp_path / 'results.sqlite')
    summary = str(tmp_path / 'summary.json')
    assert main(['precompute', parts, '-j', '2', '--store', store, '--json', summary]) == 1
    out, err = capsys.readouterr()
    assert '3 parts: 2 computed, 0 from the store, 1 failed' in out
    assert "failed: broken: mesh file not found" in out and 'Traceback' not in out + err
    assert err.count('precompute [') == 3 and '3/3' in err      # the progress bar
    rows = ResultStore(store).count()
    assert rows >= 2 * 8

    assert main(['precompute', parts, '--store', store]) == 1
    out, _ = capsys.readouterr()
    assert '0 computed, 2 from the store, 1 failed' in out
    assert ResultStore(store).count() == rows

    # A planner with the node's default settings on the store computes nothing.
    library = PartsLibrary(PlannerSettings(parts_dir=parts,
                                           gripper=read_gripper(default_gripper_file()),
                                           result_store=store))
    for part_id in ('box', 'pyramid'):
        library.warm_up(part_id)
        library.feedability(part_id)
    library.plan('box', 0, 0.0, start_pose=1, allow_capturing=True)
    assert library.store.misses == 0 and library.store.hits > 0


def test_precompute_refuses_bad_input_in_one_line(tmp_path, capsys):
    assert main(['precompute', str(tmp_path / 'nowhere')]) == 2
    _, err = capsys.readouterr()
    assert err.strip().splitlines() == [
        f"pivot-plan: error: parts_dir '{tmp_path / 'nowhere'}' is not a directory"]
    assert main(['precompute', str(tmp_path)]) == 2           # no part definitions
    assert 'holds no part definitions' in capsys.readouterr()[1]
    parts = write_parts(str(tmp_path / 'parts'))
    assert main(['precompute', parts, '-j', '0', '--store', str(tmp_path / 's')]) == 2
    assert '-j must be at least 1' in capsys.readouterr()[1]
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    assert main(['precompute', parts, '--store', str(blocker / 'results.sqlite')]) == 2
    assert 'cannot be written' in capsys.readouterr()[1]
