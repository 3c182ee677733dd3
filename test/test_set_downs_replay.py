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
Set-downs of the sample parts replayed in a bare PyBullet cell, without ROS.

The executor's decisions (pivot_executor.target_pose: set_down_yaw for the last set-down,
final_set_down on the part seen at rest, a transfer for a part in the target's class off its yaw)
drive the sim's synchronous pivot cycle (pivot_workcell_sim.pivot_cycle) on a Workcell with its
belt, with the plans the cell's planner makes (the library with the cell's gripper, the pads it
picks per part, capturing grasps, from the observed orientation).

Judged against PyBullet's ground truth of the part after release, with the target's
equivalents found by brute force over the part's symmetry group (every T g, T the target's
orientation): the part rests on a pose of the target's class within the cell's stated 3 deg
and at the target yaw within its 5 deg (docs/testing.md) modulo the symmetry; the yaw the last
set-down asked for is one of the target's equivalents on the goal pose, the one nearest the
yaw the part would land at; the executor's verdict on the ground truth agrees with the brute
force; and the planned pose is reached before every grasp.

The whole-cell runs over DDS (test_cell_symmetric_part, test_cell_yaw_correction,
test_cell_part_types, ...) add the camera, the topics and the services to the same decisions.
"""

import math
from dataclasses import dataclass
from typing import List, Optional

import numpy as np
import pytest
import trimesh

from pivot_bringup.cell_description import node_parameters
from pivot_executor.pivot_motion import (bearing_damping, part_inertia, plan_pivot_motion,
                                         squeeze_force)
from pivot_executor.target_pose import final_set_down, set_down_yaw
from pivot_planner.core import load_definition_part, transfer_grasp
from pivot_planner.core.gripper import cell_gripper, transfer_grasp_limits
from pivot_planner.core.orientation import (DOWN, matrix_to_quaternion, rest_rotation,
                                            yaw_about_vertical)
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.ros_support import default_parts_dir
from pivot_workcell_sim.belt import BeltConfig
from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
from pivot_workcell_sim.workcell import Workcell, WorkcellConfig

EXECUTOR = node_parameters('executor')    # the cell's parameter file (config/cell.yaml)
CELL_TILT = math.radians(3.0)    # README: a fed part's ground truth within 3 deg of the
CELL_YAW = math.radians(5.0)     # target pose and 5 deg of the target yaw
SETTLE_STEPS = 120               # after the drop onto the belt, before the camera's look
EXACT = 1e-9


@pytest.fixture(scope='module')
def library():
    """
    Return the cell planner's library: the bundled parts, the cell's gripper, pads per part.

    No request timeout: on a loaded machine capture regions may take longer than a request
    waits, and a test waits for them.
    """
    return PartsLibrary(PlannerSettings(parts_dir=default_parts_dir(), gripper=cell_gripper(),
                                        request_timeout=None))


def _wrap(angle):
    return math.remainder(angle, 2 * math.pi)


def equivalents(group, normal, yaw):
    """
    Return every orientation (world <- part) that is the target up to the symmetry.

    The target is pose ``normal`` at ``yaw``; the orientations are T g for each g of the group,
    T = rest_rotation(normal, yaw).
    """
    target = rest_rotation(normal, yaw)
    return [target @ g for g in group.rotations]


def error_to_target(rotation, targets):
    """
    Return (tilt, yaw error) [rad] of ``rotation`` from the nearest of ``targets``.

    Nearest by the angle of the residual world rotation R E^T; the tilt of the residual's
    vertical, and its turn about the vertical (signed, measured minus target).
    """
    best = None
    for target in targets:
        residual = rotation @ target.T
        angle = math.acos(np.clip((np.trace(residual) - 1.0) / 2.0, -1.0, 1.0))
        if best is None or angle < best[0]:
            tilt = math.acos(np.clip(residual[2, 2], -1.0, 1.0))
            turn = math.atan2(residual[1, 0] - residual[0, 1], residual[0, 0] + residual[1, 1])
            best = (angle, tilt, turn)
    return best[1], best[2]


def equivalent_yaws_on(group, poses, target_pose, target_yaw, pose_id):
    """
    Return the yaws [rad] at which resting on ``pose_id`` is the target, by brute force.

    They are the yaws of the equivalents T g whose down direction is that pose's normal.
    """
    normal = np.asarray(poses[pose_id].normal)
    return [yaw_about_vertical(e, normal) for e in
            equivalents(group, poses[target_pose].normal, target_yaw)
            if e.T @ DOWN @ normal > math.cos(1e-6)]


def nearest_pose(poses, rotation):
    """Return the stable pose whose normal is nearest the part's down direction, and its tilt."""
    down = rotation.T @ DOWN
    cosines = [float(np.asarray(p.normal) @ down) for p in poses]
    best = int(np.argmax(cosines))
    return best, math.acos(min(1.0, cosines[best]))


@dataclass
class SetDown:
    """A last set-down (onto the target's class) and what the executor made of it."""

    goal_pose: int
    natural_yaw: float        # [rad] the yaw it would land at without a turn of the wrist
    asked_yaw: float          # [rad] set_down_yaw's choice ...
    asked_for: float          # [rad] ... for this target yaw
    target_yaw: float         # [rad] the target yaw it was judged against
    rotation: np.ndarray      # ground truth after release
    failure: Optional[str]    # final_set_down's verdict on the ground truth
    correctable: bool
    at_target: bool


@dataclass
class Replay:
    plan_poses: tuple
    grasps: int
    set_downs: List[SetDown]


def replay(library, part_type, start, start_yaw, target_yaw, spot=(0.45, 0.0),
           new_target_yaw=None):
    """
    Replay the executor's sequence on one part dropped on pose ``start`` at ``start_yaw``.

    Plan from the part's observed orientation, run the plan's grasps (each from the pose it
    planned), set down the last at set_down_yaw, judge it with final_set_down and correct a part
    in the target's class off its yaw by a transfer (twice at most). ``new_target_yaw``: the
    line supervisor moves the target yaw to it once the first last set-down is made.
    """
    info = library.part(part_type)
    definition = info.definition
    group = library.symmetry(part_type)
    gripper = library.gripper(part_type)
    target = definition.default_target_pose
    body = load_definition_part(definition, to_metres=True)
    inertia = part_inertia(info.model, definition.density)
    place = (EXECUTOR['place_x'], EXECUTOR['place_y'])
    regrasp = (EXECUTOR['regrasp_x'], EXECUTOR['regrasp_y'])
    tolerances = (EXECUTOR['tilt_tolerance'], EXECUTOR['yaw_tolerance'])
    cell = Workcell(WorkcellConfig(belt=BeltConfig()), gripper=gripper)
    try:
        rotation = rest_rotation(info.poses[start].normal, start_yaw)
        position = np.array([spot[0], spot[1], info.poses[start].com_height + 5e-4]) - \
            rotation @ body.com
        cell.add_part(1, part_type, body, definition.density, definition.mu, position,
                      rotation)
        cell.step(SETTLE_STEPS)
        _, seen, _, _ = cell.part_state(1)
        result = library.plan(part_type, target, target_yaw, EXECUTOR['mu'],
                              start_orientation=matrix_to_quaternion(seen),
                              max_steps=EXECUTOR['max_steps'],
                              allow_capturing=EXECUTOR['allow_capturing'])
        assert result.start_at_rest and result.plan.start == start, result.message
        steps = list(result.plan.steps)
        record = Replay(tuple(result.plan.poses), 0, [])
        index = 0
        while True:
            position, rotation, _, _ = cell.part_state(1)
            if index < len(steps):
                step = steps[index]
                assert nearest_pose(info.poses, rotation)[0] == step.from_id, \
                    f'grasp {index}: the part is not on the planned pose {step.from_id}'
                final = index == len(steps) - 1
                grasp = step.capture.grasp if step.use_capture else step.grasp
                goal = info.poses[step.to_id]
                tumble = result.tumbles[index] if step.use_capture else None
            else:
                # In the target's class: a transfer keeps the part on the pose it rests on.
                resting = final_set_down(group, info.poses, rotation,
                                         nearest_pose(info.poses, rotation)[0], target,
                                         target_yaw, *tolerances).check.pose_id
                goal, final, tumble = info.poses[resting], True, None
                grasp = transfer_grasp(info.model, goal, EXECUTOR['mu'] or definition.mu,
                                       transfer_grasp_limits(gripper))
            chosen = {}

            def final_yaw(natural, pose=goal.id, yaw=target_yaw):
                chosen.update(natural=natural, target=yaw, asked=set_down_yaw(
                    group, info.poses, target, yaw, pose, natural))
                return chosen['asked']

            motion = plan_pivot_motion(position, rotation, grasp, info.model, goal,
                                       final_yaw if final else None, place if final else regrasp,
                                       tumble, squeeze_force(info.mass, definition.mu, gripper),
                                       bearing_damping(inertia, info.mass, grasp, gripper),
                                       gripper)
            cycle = run_pivot_cycle(cell, 1, motion)
            record.grasps += 1
            assert cycle.held and not cycle.dropped, f'grasp {index} lost the part'
            index += 1
            if not final:
                continue
            _, truth, _, _ = cell.part_state(1)
            if new_target_yaw is not None and not record.set_downs:
                target_yaw = new_target_yaw
            outcome = final_set_down(group, info.poses, truth, nearest_pose(info.poses, truth)[0],
                                     target, target_yaw, *tolerances)
            record.set_downs.append(SetDown(goal.id, chosen['natural'], chosen['asked'],
                                            chosen['target'], target_yaw, truth,
                                            outcome.failure, outcome.correctable,
                                            outcome.check.at_target))
            if outcome.correctable and len(record.set_downs) < 3:
                continue
            return record
    finally:
        cell.close()


def check_set_downs(library, part_type, record):
    """Assert the claims of the module docstring on a replay's last set-downs."""
    info = library.part(part_type)
    poses = info.poses
    group = library.symmetry(part_type)
    target = info.definition.default_target_pose
    tilt_tolerance, yaw_tolerance = EXECUTOR['tilt_tolerance'], EXECUTOR['yaw_tolerance']
    for set_down in record.set_downs:
        # Asked: an equivalent of the target (as it was when the part was set down) on the
        # goal pose, the one nearest the natural yaw.
        yaws = equivalent_yaws_on(group, poses, target, set_down.asked_for, set_down.goal_pose)
        assert yaws, f'pose {set_down.goal_pose} is not in the target\'s class'
        offsets = [abs(_wrap(y - set_down.asked_yaw)) for y in yaws]
        assert min(offsets) < 1e-6, (set_down.asked_yaw, yaws)
        turn = abs(_wrap(set_down.asked_yaw - set_down.natural_yaw))
        assert turn <= min(abs(_wrap(y - set_down.natural_yaw)) for y in yaws) + 1e-6
        # Ground truth: on the goal pose at the asked yaw, modulo the pose's yaw fold.
        landed, tilt = nearest_pose(poses, set_down.rotation)
        assert landed == set_down.goal_pose and tilt < CELL_TILT, (landed, math.degrees(tilt))
        fold = 2 * math.pi / group.yaw_fold(poses[landed].normal)
        off = yaw_about_vertical(set_down.rotation, poses[landed].normal) - set_down.asked_yaw
        assert abs(math.remainder(off, fold)) < CELL_YAW, math.degrees(off)
        # The executor's verdict on the ground truth is the brute force's.
        tilt, yaw_error = error_to_target(set_down.rotation, equivalents(
            group, poses[target].normal, set_down.target_yaw))
        assert set_down.at_target == (tilt <= tilt_tolerance and abs(yaw_error) <= yaw_tolerance)
        assert (set_down.failure is None) == set_down.at_target
    # The part ends fed: at the target up to the symmetry, within the cell's claim.
    last = record.set_downs[-1]
    assert last.failure is None, last.failure
    tilt, yaw_error = error_to_target(last.rotation, equivalents(
        group, poses[target].normal, last.target_yaw))
    assert tilt < CELL_TILT and abs(yaw_error) < CELL_YAW, \
        (math.degrees(tilt), math.degrees(yaw_error))


# (part, start pose, start yaw, target yaw): three of the four pose classes of the notched
# block (C2: its target class is poses 0 and 1), by a transfer, a pivot and two pivots; a pivot
# and a capturing set-down of the chamfered block (C1); a capturing set-down of the motor
# cover (C2, its target face with a yaw fold of 2).
CASES = [
    ('notched_block', 1, 0.3, 0.6),      # in the target's class: one transfer
    ('notched_block', 2, 2.0, -0.8),     # one pivot grasp
    ('notched_block', 4, -1.0, 0.6),     # two, through the regrasp spot
    ('chamfered_block', 3, -2.0, 0.6),
    ('chamfered_block', 5, 0.5, 0.6),    # a capturing grasp from the chamfer
    ('motor_cover', 1, 0.0, 0.6),        # capturing, onto the face of yaw fold 2
]


@pytest.mark.slow
@pytest.mark.parametrize('part_type, start, start_yaw, target_yaw', CASES)
def test_a_replayed_set_down_ends_on_the_target_up_to_symmetry(library, part_type, start,
                                                               start_yaw, target_yaw):
    record = replay(library, part_type, start, start_yaw, target_yaw)
    assert record.plan_poses[0] == start
    assert len(record.set_downs) == 1, [s.failure for s in record.set_downs]
    check_set_downs(library, part_type, record)


def test_a_set_down_off_a_moved_target_yaw_is_corrected_by_a_transfer(library):
    """
    Check that a set-down off a target yaw moved meanwhile is corrected by a transfer.

    The line supervisor moves the target yaw by 0.5 rad while the part is being set down
    (test_cell_yaw_correction over DDS): the executor finds it in the target's class off the new
    yaw by that much, turns it by a transfer, and it is fed at the new yaw.
    """
    record = replay(library, 'notched_block', 2, 2.0, 0.6, new_target_yaw=1.1)
    first, last = record.set_downs[0], record.set_downs[-1]
    steps = len(record.plan_poses) - 1
    assert len(record.set_downs) == 2 and record.grasps == steps + 1   # the plan, a transfer
    assert first.asked_for == 0.6 and first.correctable and first.failure is not None
    info = library.part('notched_block')
    _, off = error_to_target(first.rotation, equivalents(
        library.symmetry('notched_block'), info.poses[0].normal, 1.1))
    assert abs(off + 0.5) < CELL_YAW, math.degrees(off)
    assert last.asked_for == 1.1
    check_set_downs(library, 'notched_block', record)


@pytest.fixture(scope='module')
def prism_library(tmp_path_factory):
    """
    Return the library of a user's parts directory with the square prism alone.

    The prism of test_cell_symmetric_part (30 x 30 x 12 mm, D4): its two flat faces are one
    class, its yaw repeats every quarter turn.
    """
    directory = tmp_path_factory.mktemp('parts')
    trimesh.creation.box([30.0, 30.0, 12.0]).export(str(directory / 'prism.stl'))
    (directory / 'prism.yaml').write_text('mesh: prism.stl\nunits: 0.001\nmu: 0.5\n'
                                          'density: 1100.0\ndefault_target_pose: 0\n'
                                          'default_target_yaw: 0.0\n')
    return PartsLibrary(PlannerSettings(parts_dir=str(directory), gripper=cell_gripper(),
                                        request_timeout=None))


@pytest.mark.parametrize('start_yaw', [0.5, -2.6])   # 29 and 31 deg off a quarter turn
def test_a_prism_on_its_flipped_face_is_fed_by_one_transfer(prism_library, start_yaw):
    library = prism_library
    poses = library.part('prism').poses
    flipped = next(p.id for p in poses if np.asarray(p.normal) @ poses[0].normal < -0.99)
    record = replay(library, 'prism', flipped, start_yaw, 0.0)
    assert record.plan_poses == (flipped,) and record.grasps == 1
    assert library.symmetry('prism').name == 'D4'
    check_set_downs(library, 'prism', record)
