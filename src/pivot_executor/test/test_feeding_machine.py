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
The feeding state machine without ROS: each fault of the cell as a millisecond test.

A scripted cell answers the machine's commands as the sim and the planner would: arm
motions arrive at their goal, the jaws close on the part, the planner answers with plans of
pivot_planner's PartsLibrary (the cell's gripper), the camera sees the part where the test
puts it. The expected outcomes follow from the rules the machine implements (one outcome per
part, max_attempts, the camera watch), counted by hand for each scenario.
"""

import logging
import os

import numpy as np
import pytest

from pivot_executor.feeding import FAILED, FED, RECIRCULATED, FeedingLedger
from pivot_executor.feeding_io import (ARM, GRIPPER, NOT_AT_REST, ArmMotion, BeltSpeed,
                                       CellSettings, GripperClose, GripperOpen, PartEnded,
                                       PlanAnswer, PlannedStep, PlanRequest, PlanWithdrawn,
                                       Sighting, StepGrasp)
from pivot_executor.camera_watch import BLIND_LIMIT
from pivot_executor.feeding_machine import (MOTION_TIMEOUT, PLAN_TIMEOUT, VANISHED_AFTER,
                                            FeedingMachine)
from pivot_executor.ledger_store import open_ledger
from pivot_planner.core import load_library_part, read_definition
from pivot_planner.core.gripper import default_gripper_file, read_gripper
from pivot_planner.core.orientation import matrix_to_quaternion, rest_rotation
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

PARTS_DIR = os.path.join(os.path.dirname(__file__), '..', '..', 'pivot_planner', 'parts')
PART = 'notched_block'
GRIPPER_MODEL = read_gripper(default_gripper_file())
LOG = logging.getLogger('test_feeding_machine')


@pytest.fixture(scope='module')
def part():
    return load_library_part(read_definition(os.path.join(PARTS_DIR, f'{PART}.yaml'),
                                             PARTS_DIR))


@pytest.fixture(scope='module')
def library():
    return PartsLibrary(PlannerSettings(PARTS_DIR, gripper=GRIPPER_MODEL))


def planned_steps(result):
    """Return the plan of a PartsLibrary PlanResult as the node hands it over."""
    steps = []
    for step, tumble in zip(result.plan.steps, result.tumbles):
        grasp = step.step_grasp
        steps.append(PlannedStep(
            StepGrasp(np.asarray(grasp.contact_positive), np.asarray(grasp.contact_negative),
                      np.asarray(grasp.axis), float(grasp.hang_distance),
                      np.asarray(grasp.configuration)),
            step.to_id, np.asarray(tumble) if step.use_capture else None))
    return tuple(steps)


class Cell:
    """The machine and a scripted world around it; ``ended``: every PartEnded given."""

    def __init__(self, part, library, ledger=None, settings=CellSettings(), restarted=False,
                 feeding=True):
        self.part, self.library = part, library
        self.wall = 0.0
        self.now = 0.0
        self.machine = FeedingMachine({PART: part}, GRIPPER_MODEL, ledger or FeedingLedger(),
                                      settings, log=LOG, feeding=feeding,
                                      restarted=restarted, wall=lambda: self.wall)
        self.ended, self.requests, self.withdrawn, self.belt = [], [], [], []
        self.pending = []          # arm and gripper commands not yet answered
        self.joints = np.zeros(4)
        self.machine.joint_state(0.0, 0.0, 0.0, 0.0, self.joints, np.zeros(4))

    def sighting(self, instance_id, pose_id, x=0.5, y=0.0, yaw=0.0):
        """Return the part at rest on ``pose_id`` with its centre of mass at (x, y)."""
        rotation = rest_rotation(self.part.poses[pose_id].normal, yaw)
        vertices = self.part.model.vertices @ rotation.T
        centre = rotation @ self.part.model.com
        position = np.array([x - centre[0], y - centre[1], -vertices[:, 2].min()])
        return Sighting(instance_id, PART, pose_id, position,
                        tuple(matrix_to_quaternion(rotation)), rotation)

    def take(self):
        for command in self.machine.take_commands():
            if isinstance(command, PartEnded):
                self.ended.append(command)
            elif isinstance(command, PlanRequest):
                self.requests.append(command)
            elif isinstance(command, PlanWithdrawn):
                self.withdrawn.append(command.token)
            elif isinstance(command, BeltSpeed):
                self.belt.append(command.speed)
            else:
                self.pending.append(command)

    def see(self, *sightings, dt=0.05):
        self.now += dt
        self.machine.sighted(self.now, list(sightings))
        self.take()

    def tick(self, dt=0.05):
        self.now += dt
        self.machine.tick(self.now)
        self.take()

    def answer_plan(self, start_pose, goal_pose=None):
        request = self.requests.pop(0)
        goal = request.goal_pose_id if goal_pose is None else goal_pose
        result = self.library.plan(PART, goal, request.goal_yaw, start_pose=start_pose,
                                   max_steps=request.max_steps,
                                   allow_capturing=request.allow_capturing)
        self.machine.plan_answered(self.now, request.token, PlanAnswer(
            'SUCCESS', 'ok', True, start_pose, planned_steps(result)))
        self.tick()                # the tick sends the first action
        return result

    def run_commands(self, grasped=None, fail_close=False, until_empty=True):
        """Answer the commands as a working cell would: arm arrives, jaws close on the part."""
        while self.pending:
            command = self.pending.pop(0)
            self.now += 0.1
            if isinstance(command, ArmMotion):
                self.now += command.trajectory.duration
                self.joints = command.trajectory.goal
                self.machine.joint_state(self.now, self.now, None, 0.0, self.joints,
                                         np.zeros(4))
            elif isinstance(command, GripperClose):
                self.machine.command_result(self.now, (GRIPPER, command.command_id),
                                            not fail_close, 'closed',
                                            0 if grasped is None else grasped)
            else:
                self.machine.command_result(self.now, (GRIPPER, command.command_id), True,
                                            'open')
            self.take()
            if not self.pending:      # a settle: the tick sends the set-down
                for _ in range(40):
                    self.tick()
                    if self.pending or not until_empty:
                        break


def test_a_part_at_rest_in_the_pick_zone_is_planned_from_its_orientation(part, library):
    cell = Cell(part, library)
    seen = cell.sighting(7, 3)
    cell.see(seen)
    assert cell.machine.ledger.records[7].outcome is None
    assert [r.quaternion for r in cell.requests] == [seen.quaternion]
    assert cell.requests[0].goal_pose_id == part.definition.default_target_pose
    assert cell.belt[-1] == 0.0            # the belt holds while a part is fed
    assert cell.machine.phase == 'PLANNING'


def test_a_part_upstream_of_the_pick_zone_is_not_taken(part, library):
    cell = Cell(part, library)
    cell.see(cell.sighting(7, 3, x=0.2))
    assert not cell.requests and 7 not in cell.machine.ledger.records
    assert cell.belt[-1] > 0.0             # the belt brings it


def test_a_part_in_the_target_is_transferred_to_the_output_and_fed_once(part, library):
    cell = Cell(part, library)
    target = part.definition.default_target_pose
    cell.see(cell.sighting(7, target))
    result = cell.answer_plan(target)
    assert not result.plan.steps           # already in the target: a transfer only
    kinds = [type(c) for c in cell.pending]
    assert kinds == [GripperOpen, ArmMotion]      # open and approach together
    cell.run_commands(grasped=7)
    assert cell.machine.ledger.records[7].grasps == 1
    settings = cell.machine.settings
    # The camera sees it at the output, in the target at the target's yaw.
    cell.see(cell.sighting(7, target, x=settings.place_x, y=settings.place_y,
                           yaw=part.definition.default_target_yaw))
    cell.tick()
    assert [(e.instance_id, e.outcome, e.code) for e in cell.ended] == [(7, FED, 'SUCCESS')]
    for _ in range(5):
        cell.tick()
    assert len(cell.ended) == 1
    assert cell.machine.ledger.count(FED) == 1


def test_a_two_step_plan_goes_through_the_intermediate_pose(part, library):
    cell = Cell(part, library)
    target = part.definition.default_target_pose
    start = next(k for k in range(len(part.poses))
                 if len(library.plan(PART, target, start_pose=k, max_steps=4,
                                     allow_capturing=False).plan.steps) == 2)
    cell.machine.settings = CellSettings(allow_capturing=False)
    cell.see(cell.sighting(3, start))
    result = cell.answer_plan(start)
    cell.run_commands(grasped=3)
    middle = result.plan.steps[0].to_id
    settings = cell.machine.settings
    cell.see(cell.sighting(3, middle, x=settings.regrasp_x, y=settings.regrasp_y))
    assert cell.machine.job.step == 1 and cell.pending      # the second grasp is under way
    cell.run_commands(grasped=3)
    cell.see(cell.sighting(3, target, x=settings.place_x, y=settings.place_y,
                           yaw=part.definition.default_target_yaw))
    cell.tick()
    assert [(e.outcome, e.grasps) for e in cell.ended] == [(FED, 2)]


def test_missed_grasps_end_in_recirculation_after_max_attempts(part, library):
    cell = Cell(part, library, settings=CellSettings(max_attempts=3))
    target = part.definition.default_target_pose
    for attempt in range(3):
        cell.see(cell.sighting(5, target))
        if cell.requests:
            cell.answer_plan(target)
        cell.run_commands(grasped=0)       # the jaws close on air
        assert cell.machine.ledger.records[5].attempts == attempt + 1
    cell.tick()
    assert [(e.instance_id, e.outcome, e.code) for e in cell.ended] == \
        [(5, RECIRCULATED, 'GRASP_LOST')]
    assert '3 failed attempts' in cell.ended[0].reason
    assert 'missed grasp' in cell.ended[0].reason


def test_a_command_without_a_status_fails_the_attempt_after_the_motion_timeout(part, library):
    cell = Cell(part, library)
    target = part.definition.default_target_pose
    cell.see(cell.sighting(5, target))
    cell.answer_plan(target)
    assert cell.pending                      # nothing answers
    cell.tick(dt=MOTION_TIMEOUT - 0.5)
    assert cell.machine.ledger.records[5].attempts == 0
    cell.tick(dt=1.0)
    assert cell.machine.ledger.records[5].attempts == 1
    assert cell.machine.job.plan is None      # re-planned from the next sighting


def test_a_planner_refusal_recirculates_with_its_code(part, library):
    cell = Cell(part, library)
    cell.see(cell.sighting(5, 2))
    request = cell.requests.pop()
    cell.machine.plan_answered(cell.now, request.token,
                               PlanAnswer('UNREACHABLE_GOAL', 'no grasp reaches pose 0'))
    cell.take()
    assert [(e.outcome, e.code, e.reason) for e in cell.ended] == \
        [(RECIRCULATED, 'UNREACHABLE_GOAL', 'no plan: no grasp reaches pose 0')]


def test_an_answer_for_a_part_not_at_rest_asks_again(part, library):
    cell = Cell(part, library)
    cell.see(cell.sighting(5, 2))
    first = cell.requests.pop()
    cell.machine.plan_answered(cell.now, first.token, PlanAnswer('NOT_AT_REST', 'moving'))
    cell.see(cell.sighting(5, 2))
    assert [r.token for r in cell.requests] == [first.token + 1]
    assert not cell.ended


def test_a_lost_plan_request_is_withdrawn_and_asked_again(part, library):
    cell = Cell(part, library)
    cell.see(cell.sighting(5, 2))
    first = cell.requests.pop()
    cell.wall += PLAN_TIMEOUT + 1.0
    cell.tick()
    assert cell.withdrawn == [first.token]
    cell.see(cell.sighting(5, 2))
    assert [r.token for r in cell.requests] == [first.token + 1]
    cell.machine.plan_answered(cell.now, first.token, PlanAnswer('SUCCESS', 'late'))
    cell.take()
    assert cell.machine.job.planning is not None      # the late answer is ignored


def test_a_world_reset_ends_every_open_part_once(part, library):
    cell = Cell(part, library)
    cell.see(cell.sighting(5, 2), cell.sighting(6, 2, x=0.56, y=0.08))
    assert set(cell.machine.ledger.records) == {5, 6}
    cell.machine.world_reset(cell.now, 'world reset')
    cell.take()
    assert sorted((e.instance_id, e.outcome, e.code) for e in cell.ended) == \
        [(5, RECIRCULATED, 'NO_DETECTION'), (6, RECIRCULATED, 'NO_DETECTION')]
    assert cell.machine.job is None
    cell.machine.world_reset(cell.now, 'again')
    cell.take()
    assert len(cell.ended) == 2


def test_a_part_the_world_removed_ends_once(part, library):
    cell = Cell(part, library)
    cell.see(cell.sighting(5, 2))
    for _ in range(2):                      # the latched topic repeats it
        cell.machine.removed(cell.now, 5, PART, 'NO_DETECTION', 'fell off the belt')
        cell.take()
    assert [(e.instance_id, e.reason, e.remove) for e in cell.ended] == \
        [(5, 'fell off the belt', False)]
    assert cell.machine.job is None
    cell.machine.removed(cell.now, 9, PART, 'NO_DETECTION', 'passed the belt end')   # unseen
    cell.take()
    assert [e.instance_id for e in cell.ended] == [5, 9]


def test_a_silent_camera_holds_the_belt_and_loses_no_part(part, library):
    cell = Cell(part, library, settings=CellSettings(camera_timeout=1.0))
    cell.see(cell.sighting(5, 2), cell.sighting(6, 2, x=0.56, y=0.08))
    cell.machine.plan_answered(cell.now, cell.requests.pop().token,
                               PlanAnswer('NOT_AT_REST', 'moving'))
    for _ in range(int(30 / 0.05)):          # 30 s without a frame
        cell.tick()
    assert cell.belt[-1] == 0.0
    assert not cell.ended                    # the waits do not run out while it is silent
    cell.see()                               # frames again, without part 6
    for _ in range(int((VANISHED_AFTER + 0.5) / 0.1)):
        cell.see(cell.sighting(5, 2))
        cell.tick()
    assert [(e.instance_id, e.reason) for e in cell.ended] == \
        [(6, 'passed the pick zone unfed')]


def test_empty_frames_while_parts_lay_in_view_hold_the_belt_like_a_silent_camera(part,
                                                                                 library):
    cell = Cell(part, library, settings=CellSettings(camera_timeout=1.0))
    cell.see(cell.sighting(5, 2), cell.sighting(6, 2, x=0.56, y=0.08))
    cell.machine.plan_answered(cell.now, cell.requests.pop().token,
                               PlanAnswer('NOT_AT_REST', 'moving'))
    for _ in range(int(5.0 / 0.05)):         # 5 s of empty frames: a blind camera
        cell.see()
        cell.tick()
    assert cell.belt[-1] == 0.0 and not cell.ended
    cell.see(cell.sighting(5, 2), cell.sighting(6, 2, x=0.56, y=0.08))   # it sees again
    cell.tick()
    assert cell.machine.camera.live(cell.now) and not cell.ended
    assert cell.requests                      # part 5 is planned again
    # Empty frames for longer than BLIND_LIMIT: the parts are taken as gone.
    for _ in range(int((BLIND_LIMIT + VANISHED_AFTER + 1.0) / 0.05)):
        cell.see()
        cell.tick()
    assert sorted(e.instance_id for e in cell.ended) == [6]    # (5 is in hand: planning)
    assert cell.ended[0].reason == 'passed the pick zone unfed'


def test_one_missed_part_in_a_frame_is_not_a_blind_camera(part, library):
    cell = Cell(part, library, settings=CellSettings(camera_timeout=1.0))
    cell.see(cell.sighting(6, 2, x=0.56, y=0.08))
    cell.see(cell.sighting(6, 2, x=0.56, y=0.08), cell.sighting(9, 2, x=0.2))
    for _ in range(int(3.0 / 0.05)):         # part 9 upstream is seen, part 6 missed
        cell.see(cell.sighting(9, 2, x=0.2))
        cell.tick()
    assert cell.machine.camera.live(cell.now)


def test_an_internal_error_fails_the_part_in_hand_and_the_machine_goes_on(part, library):
    cell = Cell(part, library)
    cell.see(cell.sighting(5, 2))
    cell.machine.internal_error(cell.now, RuntimeError('boom'))
    cell.take()
    assert [(e.instance_id, e.outcome, e.reason) for e in cell.ended] == \
        [(5, FAILED, 'internal error: boom')]
    cell.see(cell.sighting(6, 2))
    assert cell.machine.job.instance_id == 6


def test_a_restart_releases_the_part_in_hand_and_confirms_one_at_the_output(
        part, library, tmp_path):
    path = str(tmp_path / 'ledger.sqlite')
    target = part.definition.default_target_pose
    first = Cell(part, library, ledger=open_ledger(path))
    first.see(first.sighting(5, target), first.sighting(6, 2, x=0.56, y=0.08))
    first.answer_plan(target)
    assert first.machine.ledger.in_hand == 5
    first.machine.ledger.store.close()       # killed with part 5 in the jaws
    second = Cell(part, library, ledger=open_ledger(path), restarted=True, feeding=False)
    assert second.machine.feeding            # as the last run left it
    second.tick()
    kinds = [type(c) for c in second.pending]
    assert kinds == [GripperOpen]            # the jaws open first, then the arm goes clear
    assert second.machine.ledger.records[5].attempts == 1
    second.run_commands()
    settings = second.machine.settings
    # Part 5 fell back into the pick zone: it is planned again. Part 6 had been set down
    # at the output in its target meanwhile: once part 5 has ended, it is found there, fed.
    at_output = second.sighting(6, target, x=settings.place_x, y=settings.place_y,
                                yaw=part.definition.default_target_yaw)
    second.see(second.sighting(5, 2), at_output)
    assert second.machine.job.instance_id == 5 and second.requests
    second.machine.plan_answered(second.now, second.requests.pop().token,
                                 PlanAnswer('UNREACHABLE_GOAL', 'no grasp'))
    second.see(at_output)
    assert [(e.instance_id, e.outcome) for e in second.ended] == [(5, RECIRCULATED), (6, FED)]
    assert second.machine.ledger.count(FED) == 1


def test_commands_are_given_once_each(part, library):
    cell = Cell(part, library)
    target = part.definition.default_target_pose
    cell.see(cell.sighting(7, target))
    cell.answer_plan(target)
    ids = [c.command_id for c in cell.pending]
    assert len(set(ids)) == len(ids) == 2
    assert all(c.command_id not in ids for c in cell.machine.take_commands()
               if hasattr(c, 'command_id'))
    assert NOT_AT_REST == 4294967295 and ARM == 'arm'
