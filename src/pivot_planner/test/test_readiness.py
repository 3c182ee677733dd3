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
The planner's preparation order (readiness, ROS-free).

The part types with a target first, then those requests name, then the rest; a request never
waits for another part's preparation.
"""

import os
import shutil
import threading
import time

import pytest

from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.readiness import Preparation
from test_result_store import write_parts


def library_of(tmp_path, **kwargs):
    parts = write_parts(str(tmp_path / 'parts'))
    shutil.copy(os.path.join(parts, 'box.yaml'), os.path.join(parts, 'zbox.yaml'))
    return PartsLibrary(PlannerSettings(parts_dir=parts, gripper=cell_gripper(),
                                        request_timeout=120.0, **kwargs))


def gate(library, part_id):
    """
    Hold ``part_id``'s Gauss map computation until the returned event is set.

    The computation is the first step of its preparation; the second event is set once it is
    being held.
    """
    release, held = threading.Event(), threading.Event()
    make = library._make_tumbling

    def held_make(part, depth=0.0):
        if part.definition.part_id == part_id:
            held.set()
            assert release.wait(300.0)
        return make(part, depth)

    library._make_tumbling = held_make
    return release, held


def test_targets_first_then_requested_then_the_rest(tmp_path):
    library = library_of(tmp_path)
    assert Preparation(library).queue() == ['box', 'pyramid', 'zbox']      # by name
    preparation = Preparation(library, first=['zbox', 'nonexistent'])
    assert preparation.queue() == ['zbox', 'box', 'pyramid']
    preparation.promote('pyramid')
    preparation.promote('zbox')               # already first: stays where it is
    assert preparation.queue() == ['zbox', 'pyramid', 'box']


@pytest.mark.slow
def test_a_request_for_b_is_answered_while_a_is_being_prepared(tmp_path):
    library = library_of(tmp_path)
    release, held = gate(library, 'box')
    preparation = Preparation(library).start()
    try:
        assert held.wait(120.0), 'the preparation of box did not start'
        assert preparation.current == 'box'
        preparation.promote('zbox')           # a request names it: it is prepared next
        assert preparation.queue() == ['zbox', 'pyramid']
        began = time.monotonic()
        result = library.plan('zbox', 0, 0.0, start_pose=1)
        answered = time.monotonic() - began
        # Answered while box is still held in its preparation: it waited for nothing of it.
        assert preparation.current == 'box' and not release.is_set()
        assert result.plan.poses[0] == 1 and result.plan.poses[-1] in \
            library.goal_class('zbox', 0)
        assert not library.prepared('box')
    finally:
        release.set()
    assert preparation.join(300.0)
    assert preparation.done == ['box', 'zbox', 'pyramid']
    assert all(library.prepared(p) for p in ('box', 'zbox', 'pyramid'))
    print(f'zbox answered in {answered:.2f} s while box was being prepared')


@pytest.mark.slow
def test_the_preparation_of_a_waits_while_a_request_for_b_is_answered(tmp_path):
    library = library_of(tmp_path)
    release, held = gate(library, 'box')
    preparation = Preparation(library).start()
    try:
        assert held.wait(120.0), 'the preparation of box did not start'
        with preparation.serving('zbox'):
            release.set()            # box's Gauss map ends; its next stage waits for zbox
            result = library.plan('zbox', 0, 0.0, start_pose=1)
            time.sleep(1.0)
            assert 'box' not in library._pose_classes and not library.prepared('box')
            assert preparation.current == 'box'
        assert result.plan.poses[0] == 1
        # A request for the part being prepared is never held: it may wait for that work.
        with preparation.serving('box'):
            assert library.plan('box', 0, 0.0, start_pose=1).plan.poses[0] == 1
    finally:
        release.set()
    assert preparation.join(300.0)
    assert preparation.done == ['box', 'zbox', 'pyramid']   # zbox: named by a request
    assert all(library.prepared(p) for p in ('box', 'zbox', 'pyramid'))
