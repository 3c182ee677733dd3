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
Test the executor's side of the lockstep: ticks with the states, holds for the planner.

Expected values are the tick schedule and hold rule worked out by hand.
"""

import pytest

from pivot_executor.lockstep_participant import TICK_PERIOD, LockstepParticipant


def test_the_tick_is_due_once_at_each_multiple_of_its_period():
    participant = LockstepParticipant()
    stamps = [round(0.02 * k, 2) for k in range(11)]          # states at 50 Hz, 0 .. 0.2 s
    due = [stamp for stamp in stamps if participant.state_handled(stamp)]
    assert due == [0.0, 0.06, 0.1, 0.16, 0.2]
    assert TICK_PERIOD == pytest.approx(0.05)


def test_a_jump_ticks_once_and_a_world_that_went_back_ticks_again():
    participant = LockstepParticipant()
    assert participant.state_handled(1.0)
    assert participant.state_handled(3.0)          # the states jumped: one tick
    assert not participant.state_handled(3.02)
    assert participant.state_handled(0.02)         # a new world (reset)
    assert not participant.state_handled(0.04)
    assert participant.state_handled(0.06)


def test_a_held_state_sent_again_ticks_again_only_while_the_executor_holds_the_world():
    # The world stands at 0.06 s while the executor holds it for the planner: without a tick
    # on the state sent again, the machine would see the planner's service come up only when
    # the hold ran out, 30 s of wall time later (seen in a fresh clone's lockstep run).
    participant = LockstepParticipant()
    assert participant.state_handled(0.06)
    assert not participant.state_handled(0.06)                  # sent again, not holding
    assert participant.state_handled(0.06, holding=True)        # sent again while holding
    assert participant.state_handled(0.06, holding=True)
    assert not participant.state_handled(0.08, holding=True)    # a new state: the schedule
    assert participant.state_handled(0.1, holding=True)
    assert participant.acknowledgement(planning=True, wall=0.0) == 0.08


def test_the_acknowledgement_is_the_newest_state_unless_a_plan_is_outstanding():
    participant = LockstepParticipant(hold_limit=30.0)
    assert participant.acknowledgement(planning=False, wall=0.0) is None   # nothing handled
    participant.state_handled(1.0)
    assert participant.acknowledgement(planning=False, wall=0.0) == 1.0
    participant.state_handled(1.02)
    assert participant.acknowledgement(planning=False, wall=0.0) == 1.02
    # A plan asked for now (on a frame) holds the world at 1.02, although 1.02 was acknowledged.
    assert participant.acknowledgement(planning=True, wall=0.1) == 1.0
    assert participant.acknowledgement(planning=True, wall=20.0) == 1.0    # the heartbeat
    assert participant.acknowledgement(planning=False, wall=20.5) == 1.02  # answered


def test_a_planner_that_does_not_answer_holds_the_world_at_most_the_hold_limit():
    participant = LockstepParticipant(hold_limit=30.0)
    participant.state_handled(1.0)
    participant.acknowledgement(planning=False, wall=0.0)
    participant.state_handled(1.02)
    assert participant.acknowledgement(planning=True, wall=1.0) == 1.0
    assert participant.acknowledgement(planning=True, wall=31.5) == 1.02


def test_frames_and_commands_are_counted():
    participant = LockstepParticipant()
    participant.frame(0.95)
    participant.command_sent()
    participant.command_sent()
    assert (participant.frame_handled, participant.commands_sent) == (0.95, 2)


def test_the_first_state_of_a_new_world_is_held_for_a_plan_too():
    participant = LockstepParticipant()
    participant.state_handled(30.0)
    participant.state_handled(0.02)          # reset_world
    assert participant.acknowledgement(planning=True, wall=0.0) < 0.02
