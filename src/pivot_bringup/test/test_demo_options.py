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
Test pivot-feeder-demo on one's own parts (issue 16 item 4).

--parts-dir reaches every node of the cell, and an unknown part type, a target pose that does
not exist or a library that is not there is one line and exit code 2, before any process
starts. ROS-free (no node is started: the cell's process launcher,
pivot_bringup.cell_launcher, is replaced by a recorder).
"""

import os
import shutil

import pytest

from pivot_bringup import cell_launcher
from pivot_bringup import demo
from pivot_planner.ros_support import default_parts_dir


def _library(root):
    library = os.path.join(str(root), 'my_parts')
    os.makedirs(library)
    for extension in ('yaml', 'stl'):
        shutil.copy(os.path.join(default_parts_dir(), f'notched_block.{extension}'),
                    os.path.join(library, f'bracket.{extension}'))
    with open(os.path.join(library, 'bracket.yaml'), encoding='utf-8') as stream:
        text = stream.read().replace('notched_block.stl', 'bracket.stl')
    with open(os.path.join(library, 'bracket.yaml'), 'w', encoding='utf-8') as stream:
        stream.write(text)
    return library


@pytest.mark.parametrize('argv, message', [
    (['--part-type', 'no_such_part'], "unknown part type 'no_such_part'; the parts library"),
    (['--part-type', 'notched_block', '--parts-dir', 'MINE'], "unknown part type"),
    (['--part-type', 'bracket', '--parts-dir', 'MINE', '--target', '6'],
     "--target 6: 'bracket' has 6 stable poses (0..5)"),
    (['--parts-dir', '/no/such/dir'], "parts_dir '/no/such/dir' is not a directory"),
])
def test_bad_demo_options_are_one_line(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.setattr(cell_launcher.subprocess, 'Popen', _no_process)
    library = _library(tmp_path)
    argv = [library if a == 'MINE' else a for a in argv]
    assert demo.main(argv + ['--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert lines[0].startswith('pivot-feeder-demo: error: ')
    if '--part-type' in argv and 'no_such_part' in argv:
        assert 'notched_block' in lines[0]   # names the types there are


def _no_process(*args, **kwargs):
    raise AssertionError('no cell process may start for bad options')


def test_parts_dir_reaches_every_node(tmp_path, monkeypatch):
    started = {}

    class Recorder:
        def __init__(self, arguments, **kwargs):
            started[os.path.basename(arguments[0])] = arguments

    monkeypatch.setattr(cell_launcher.subprocess, 'Popen', Recorder)
    monkeypatch.setattr(cell_launcher, 'get_package_prefix', lambda package: '/prefix')
    library = _library(tmp_path)
    args = demo._parser().parse_args(['--parts-dir', library, '--part-type', 'bracket'])
    assert demo.parts_dir_of(args) == os.path.abspath(library)
    part = demo.load_demo_part(demo.parts_dir_of(args), args.part_type)
    assert part.definition.part_id == 'bracket' and len(part.poses) == 6
    cell = cell_launcher.Cell('/mine', str(tmp_path / 'logs'), parts_dir=library)
    assert set(started) == {'planner_node', 'workcell_sim', 'pose_sensor', 'executor'}
    for name, arguments in started.items():
        values = [arguments[i + 1] for i, a in enumerate(arguments) if a == '-p']
        assert f'parts_dir:={os.path.abspath(library)}' in values, (name, arguments)
    cell.processes.clear()
    started.clear()
    cell_launcher.Cell('/default', str(tmp_path / 'logs2'))
    assert all(not any(v.startswith('parts_dir:=') for v in arguments)
               for arguments in started.values())
