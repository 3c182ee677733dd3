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
The fast subset of the part set (bench/part_set.py) through the whole cell, as a user runs it.

Four part types none of the cell's tuning saw, each as a user brings it: a mesh and a YAML of
only mesh, units, mu, density and default_target_pose in a parts directory of its own
(`--parts-dir`), the pads picked by the planner. A thin plate (hinge_plate: 6 mm thick, a
transfer needs the 4 mm pads), a non-convex L-bracket, a round coupling (transient rim poses,
capturing grasps) and a symmetric cross-shaped plate. The four-process cell runs in lockstep
(the demo's DemoRun, its supply a lockstep participant). Every part is accounted for exactly
once, and every fed part's ground truth rests within 3 deg of the target pose and 5 deg of the
target yaw, modulo the part's symmetry. A part recirculated with "no plan" must have come to
rest on a start pose that the planner's feedability report, computed before the run, predicts
unreachable with these pads (the L-bracket's pose 3, 23.5 % of its drops), or a transient one;
of the others, all but one (the physics' margin) are fed. The bench feeds these 12, 10, 12
and 12 of 12 (docs/results.md).
"""

import argparse
import os
import re
import sys

import pytest

from pivot_bringup.cell_description import cell_result_store
from pivot_bringup.demo import fed_pose_errors, run_stream
from pivot_msgs.msg import FeederEvent
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.result_store import ResultStore

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'bench'))
from part_set import write_part_set  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.slow]

PARTS = 8
MARGIN = 1                 # parts from reachable starts the physics may lose
TOLERANCE_DEG = 3.0
YAW_TOLERANCE_DEG = 5.0


def _unreachable_poses(parts_dir, part_type):
    """
    Return the start poses the cell's planner predicts no plan from (feedability).

    Transient ones too: a part is not expected to rest there, but a thin plate dropped on its
    6 mm edge (hinge_plate's poses 2 and 3) stays balanced on it now and then in the physics
    (2 of 8 at seed 21), and the planner has no plan from there with these pads.
    """
    library = PartsLibrary(PlannerSettings(parts_dir=parts_dir, gripper=cell_gripper(),
                                           request_timeout=None),
                           store=ResultStore(cell_result_store()))
    try:
        report = library.feedability(part_type)
    finally:
        library.close()
    return {pose for start in report.classes if not start.reachable for pose in start.poses}


@pytest.mark.parametrize('part_type, seed', [('hinge_plate', 21), ('l_bracket', 22),
                                             ('coupling', 23), ('cross_plate', 24)])
def test_an_unseen_part_type_is_fed_from_its_own_parts_directory(tmp_path, part_type, seed):
    parts_dir = str(tmp_path / 'parts')
    assert write_part_set(parts_dir, [part_type]) == [part_type]
    unreachable = _unreachable_poses(parts_dir, part_type)
    spawned, log, truth, statistics = run_stream(argparse.Namespace(
        parts=PARTS, part_type=part_type, target=None, seed=seed, out=str(tmp_path / 'run'),
        video=False, timeout=600.0, namespace=f'/part_set_{part_type}', slip_grasps='',
        drop_rate=0.0, lockstep=True, parts_dir=parts_dir, prepare_timeout=300.0))
    assert len(spawned) == PARTS
    assert sorted(event.instance_id for event in log) == sorted(spawned), \
        'every part exactly one event'
    fed = [event for event in log if event.outcome == FeederEvent.FED]
    recirculated = [event for event in log if event.outcome == FeederEvent.RECIRCULATED]
    assert len(fed) + len(recirculated) == PARTS, 'no part failed or lost'
    assert all(event.reason.message for event in recirculated)
    assert (statistics.arrived, statistics.fed) == (PARTS, len(fed))
    reasons = [(e.instance_id, e.reason.message) for e in recirculated]
    predicted = []
    for _, reason in reasons:
        start = re.search(r'^no plan\b.* from pose (\d+) ', reason)
        if start is not None:
            assert int(start.group(1)) in unreachable, (reason, unreachable)
            predicted.append(reason)
    assert len(fed) >= PARTS - len(predicted) - MARGIN, reasons
    errors = fed_pose_errors(parts_dir, fed, truth)
    assert len(errors) == len(fed)
    assert max(error.tilt for error in errors.values()) < TOLERANCE_DEG, errors
    assert max(error.yaw for error in errors.values()) < YAW_TOLERANCE_DEG, errors
