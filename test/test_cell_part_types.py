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
The whole cell on streams of 20 parts of each of three types, through the real nodes.

The real nodes and topics run as four processes over DDS; the types are a convex part
(chamfered_block), a non-convex one (notched_block) and a real CAD mesh from pybullet_data
(motor_cover, differential/diff_motor_cover.stl). Every part is accounted for exactly once: fed
with the ground truth within 3 degrees of the target pose and 5 degrees of the target yaw, or
recirculated with a reason; none is lost or duplicated, and the fed parts are the arrivals minus
the recirculated ones. The README's runs feed every part (20 of 20, and 60 of 60 of each type in
the throughput bench; one motor cover in 60 and one chamfered block in 200 recirculated in other
runs): at least 19 of 20 must be fed, the one part of margin for the physics. Also a run in which
grasps slip (fault injection in the sim).
"""

import argparse

import pytest

from pivot_bringup.demo import fed_pose_errors, pose_classes_of, run_stream
from pivot_msgs.msg import FeederEvent
from pivot_planner.ros_support import default_parts_dir

pytestmark = [pytest.mark.integration, pytest.mark.slow]

PARTS = 20
LEAST_FED = 19             # of PARTS: the physics' margin on the README's 20 of 20
TOLERANCE_DEG = 3.0        # tilt: the fed part's down direction off the target pose's normal
YAW_TOLERANCE_DEG = 5.0    # the fed part's turn about the vertical off the target yaw


def _run(tmp_path, part_type, parts, namespace, seed, slip_grasps=''):
    return run_stream(argparse.Namespace(
        parts=parts, part_type=part_type, target=None, seed=seed, out=str(tmp_path),
        video=False, timeout=900.0, namespace=namespace, slip_grasps=slip_grasps,
        drop_rate=0.0, lockstep=True))


def _check_accounting(spawned, log, statistics, parts):
    assert len(spawned) == parts
    ids = [event.instance_id for event in log]
    assert sorted(ids) == sorted(spawned), 'every part exactly one event'
    fed = [e for e in log if e.outcome == FeederEvent.FED]
    recirculated = [e for e in log if e.outcome == FeederEvent.RECIRCULATED]
    assert len(fed) + len(recirculated) == parts, 'no part failed or lost'
    assert all(e.reason.message for e in recirculated)
    assert (statistics.arrived, statistics.fed, statistics.recirculated) == \
        (parts, len(fed), len(recirculated))
    assert statistics.fed == statistics.arrived - statistics.recirculated
    return fed, recirculated


@pytest.mark.parametrize('part_type, seed', [('chamfered_block', 3), ('notched_block', 4),
                                             ('motor_cover', 5)])
def test_a_stream_of_twenty_parts_is_fed_or_recirculated_exactly_once(tmp_path, part_type,
                                                                      seed):
    spawned, log, truth, statistics = _run(tmp_path, part_type, PARTS, f'/types_{part_type}',
                                           seed)
    fed, recirculated = _check_accounting(spawned, log, statistics, PARTS)
    assert len(fed) >= LEAST_FED, [(e.instance_id, e.reason.message) for e in recirculated]
    errors = fed_pose_errors(default_parts_dir(), fed, truth)
    assert len(errors) == len(fed)
    assert max(error.tilt for error in errors.values()) < TOLERANCE_DEG, errors
    assert max(error.yaw for error in errors.values()) < YAW_TOLERANCE_DEG, errors
    classes = pose_classes_of(default_parts_dir(), part_type)
    assert all(classes.class_of[e.final_pose_id] == classes.class_of[e.target_pose_id]
               for e in fed)


def test_slipping_grasps_lose_no_part(tmp_path):
    # The 1st, 2nd and 4th gripper closes slip: their parts fall out of the jaws.
    parts = 6
    spawned, log, truth, statistics = _run(tmp_path, 'notched_block', parts, '/slip', 6,
                                           slip_grasps='1,2,4')
    fed, recirculated = _check_accounting(spawned, log, statistics, parts)
    errors = fed_pose_errors(default_parts_dir(), fed, truth)
    assert len(errors) == len(fed)
    assert all(error.tilt < TOLERANCE_DEG and error.yaw < YAW_TOLERANCE_DEG
               for error in errors.values()), errors
    # The part that lost its grasps was re-planned: recirculated after its failed attempts,
    # or fed with more grasps than one plan.
    assert any('failed attempts' in e.reason.message or e.grasps >= 3 for e in log), \
        [(e.instance_id, e.grasps, e.reason.message) for e in log]
