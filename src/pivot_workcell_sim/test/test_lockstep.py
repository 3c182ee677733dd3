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
Test the sim's lockstep barrier: the world steps on exactly when every live participant is done.

The cases follow the barrier's contract written out by hand: a state is released once each
live participant has acknowledged its stamp, every command it counted has arrived, and the
executor has handled the newest frame the sensor published; a silent participant stops being
waited for after the timeout and joins again when it speaks.
"""

import pytest

from pivot_workcell_sim.lockstep import Acknowledgement, LockstepBarrier

SENSOR, EXECUTOR = '/cell/pose_sensor', '/cell/executor'


def test_no_participant_never_holds_the_world():
    assert LockstepBarrier(2.0).waiting_for(1.0, wall=0.0) is None


def test_the_state_is_held_until_each_participant_has_handled_it():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(SENSOR, Acknowledgement(0.98), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0), wall=0.0)
    assert 'pose_sensor has handled the state of 0.980 s, not 1.000 s' in \
        barrier.waiting_for(1.0, wall=0.1)
    barrier.acknowledge(SENSOR, Acknowledgement(1.0), wall=0.1)
    assert barrier.waiting_for(1.0, wall=0.1) is None
    # The next state is held again.
    assert barrier.waiting_for(1.02, wall=0.1) is not None


def test_the_state_is_held_until_the_executors_commands_have_arrived():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, commands_sent=0), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.02, commands_sent=2), wall=0.0)
    assert barrier.waiting_for(1.02, wall=0.0) == "2 of /cell/executor's commands have not " \
                                                  'arrived'
    barrier.command_received()
    assert barrier.waiting_for(1.02, wall=0.0).startswith('1 of')
    barrier.command_received()
    assert barrier.waiting_for(1.02, wall=0.0) is None


def test_commands_another_node_sent_do_not_count_for_the_executor():
    barrier = LockstepBarrier(2.0)
    barrier.command_received()          # before the executor started (a test's belt command)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, commands_sent=0), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.02, commands_sent=1), wall=0.0)
    assert barrier.waiting_for(1.02, wall=0.0) is not None
    barrier.command_received()
    assert barrier.waiting_for(1.02, wall=0.0) is None


def test_a_restarted_executor_counts_its_commands_anew():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, commands_sent=0), wall=0.0)
    for _ in range(5):
        barrier.command_received()
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, commands_sent=5), wall=0.0)
    assert barrier.waiting_for(1.0, wall=0.0) is None
    # Restarted: it counts from 0 again, and its first command has not arrived yet.
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.2, commands_sent=0), wall=0.5)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.2, commands_sent=1), wall=0.5)
    assert barrier.waiting_for(1.2, wall=0.5) is not None
    barrier.command_received()
    assert barrier.waiting_for(1.2, wall=0.5) is None


def test_the_executor_must_have_handled_the_newest_frame_published():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(SENSOR, Acknowledgement(1.0, frame_published=0.95), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, handles_frames=True,
                                                  frame_handled=0.85), wall=0.0)
    assert 'executor has handled the frame of 0.850 s, not 0.950 s' in \
        barrier.waiting_for(1.0, wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, handles_frames=True,
                                                  frame_handled=0.95), wall=0.0)
    assert barrier.waiting_for(1.0, wall=0.0) is None
    # A participant that handles no frames (a test harness) is not waited for on them.
    barrier.acknowledge('/cell/harness', Acknowledgement(1.0), wall=0.0)
    assert barrier.waiting_for(1.0, wall=0.0) is None


def test_a_silent_participant_is_not_waited_for_and_joins_again_when_it_speaks():
    barrier = LockstepBarrier(2.0)
    assert barrier.acknowledge(EXECUTOR, Acknowledgement(1.0), wall=0.0)       # joins
    assert not barrier.acknowledge(EXECUTOR, Acknowledgement(1.0), wall=1.0)
    assert barrier.waiting_for(1.02, wall=2.9) is not None
    assert barrier.participants(wall=3.1) == []
    assert barrier.waiting_for(1.02, wall=3.1) is None      # killed: the world goes on
    assert barrier.acknowledge(EXECUTOR, Acknowledgement(5.0), wall=10.0)      # restarted
    assert barrier.participants(wall=10.0) == [EXECUTOR]
    assert barrier.waiting_for(5.02, wall=10.0) is not None


def test_a_new_world_waits_for_the_participants_at_its_first_state():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(SENSOR, Acknowledgement(30.0, frame_published=29.95), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(30.0, handles_frames=True,
                                                  frame_handled=29.95), wall=0.0)
    barrier.new_world()                     # reset_world: sim time starts again at 0
    assert barrier.waiting_for(0.02, wall=0.1) is not None
    barrier.acknowledge(SENSOR, Acknowledgement(0.02), wall=0.1)
    barrier.acknowledge(EXECUTOR, Acknowledgement(0.02, handles_frames=True), wall=0.1)
    assert barrier.waiting_for(0.02, wall=0.1) is None


def test_the_timeout_must_be_positive():
    with pytest.raises(ValueError, match='lockstep timeout must be > 0 s'):
        LockstepBarrier(0.0)


def test_a_lost_command_is_waited_for_at_most_the_timeout():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, commands_sent=0), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.02, commands_sent=1), wall=0.0)
    assert barrier.waiting_for(1.02, wall=0.5) is not None
    for wall in (1.5, 2.4):       # the heartbeat: alive, the command still missing
        barrier.acknowledge(EXECUTOR, Acknowledgement(1.02, commands_sent=1), wall=wall)
    assert barrier.waiting_for(1.02, wall=2.4) is not None
    assert barrier.waiting_for(1.02, wall=2.6) is None
    assert barrier.lost_commands == 1
    # The next command counts again.
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.04, commands_sent=2), wall=2.6)
    assert barrier.waiting_for(1.04, wall=2.6) is not None
    barrier.command_received()
    assert barrier.waiting_for(1.04, wall=2.6) is None


def test_joint_states_wait_for_the_camera_only():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(SENSOR, Acknowledgement(0.98, frame_published=0.9), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(0.98, handles_frames=True,
                                                  frame_handled=0.9), wall=0.0)
    assert 'pose_sensor' in barrier.waiting_for(1.0, wall=0.0, before_joint_states=True)
    barrier.acknowledge(SENSOR, Acknowledgement(1.0, frame_published=1.0), wall=0.0)
    assert barrier.waiting_for(1.0, wall=0.0, before_joint_states=True) is None
    assert 'executor has handled the state of 0.980 s' in barrier.waiting_for(1.0, wall=0.0)


def test_commands_in_flight_when_the_executor_joins_are_waited_for():
    barrier = LockstepBarrier(2.0)
    barrier.command_received()       # 1 of the 3 belt commands it sent before its first state
    barrier.acknowledge(EXECUTOR, Acknowledgement(0.0, commands_sent=3), wall=0.0)
    assert barrier.waiting_for(0.0, wall=0.0) == "2 of /cell/executor's commands have not " \
                                                 'arrived'
    barrier.command_received()
    barrier.command_received()
    assert barrier.waiting_for(0.0, wall=0.0) is None


def test_a_lost_frame_is_waited_for_at_most_the_timeout():
    barrier = LockstepBarrier(2.0)
    barrier.acknowledge(SENSOR, Acknowledgement(1.0, frame_published=0.95), wall=0.0)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, handles_frames=True,
                                                  frame_handled=0.85), wall=0.0)
    assert barrier.waiting_for(1.0, wall=0.0) is not None
    for wall in (1.0, 2.0):
        barrier.acknowledge(SENSOR, Acknowledgement(1.0, frame_published=0.95), wall=wall)
        barrier.acknowledge(EXECUTOR, Acknowledgement(1.0, handles_frames=True,
                                                      frame_handled=0.85), wall=wall)
    assert barrier.waiting_for(1.0, wall=2.0) is not None
    assert barrier.waiting_for(1.0, wall=2.1) is None
    assert barrier.lost_frames == 1
    # The next frame is waited for again.
    barrier.acknowledge(SENSOR, Acknowledgement(1.1, frame_published=1.05), wall=2.1)
    barrier.acknowledge(EXECUTOR, Acknowledgement(1.1, handles_frames=True,
                                                  frame_handled=0.85), wall=2.1)
    assert 'frame' in barrier.waiting_for(1.1, wall=2.1)
