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
Test that a closed PartsLibrary stops its long computations (no thread computes for nobody).

A planner that shuts down, or replaces its library after a parameter change, closes it: the
capturing grasps under way stop at their next pose pair with ComputationCancelledError, and
later ones do not start computing.
"""

import os
import threading
import time

import pytest

from pivot_planner.core import ComputationCancelledError, capturing_grasps
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

PARTS_DIR = os.path.join(os.path.dirname(__file__), '..', 'parts')


def _library():
    return PartsLibrary(PlannerSettings(PARTS_DIR, request_timeout=None))


def test_a_stop_ends_the_capturing_grasps_at_the_next_pose_pair():
    library = _library()
    part = library.part('notched_block')
    regions = library.tumbling('notched_block').regions
    asked = []

    def stop():
        asked.append(1)
        return len(asked) > 3        # three pose pairs, then stop
    with pytest.raises(ComputationCancelledError, match='stopped'):
        capturing_grasps(part.model, part.poses, regions, stop=stop)
    assert len(asked) == 4


def test_a_closed_library_cancels_its_capturing_grasps_and_leaves_no_thread():
    library = _library()
    library.tumbling('chamfered_block')        # what the captures need, computed first
    library.close()
    with pytest.raises(ComputationCancelledError):
        library.captures('chamfered_block')
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(
            t.name.startswith('planner: the capturing grasps') for t in threading.enumerate()):
        time.sleep(0.05)
    assert not [t.name for t in threading.enumerate()
                if t.name.startswith('planner: the capturing grasps')]
