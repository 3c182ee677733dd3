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
The sim's lockstep barrier (ROS-free): the world steps on only when its participants are done.

In lockstep mode the sim publishes the cell's state stamped T in two phases and holds the world
at T until every live participant has acknowledged T: part_states first, until the pose sensor
has exposed it and published the frames due by T (so they reach the executor before the state
does); then joint_states, until the executor has handled it and every frame the sensor
published, and every command the executor sent for it has arrived.
Then no process can fall behind sim time, whatever the machine's load, and a seed reproduces a
run (the free-running default lets the sim run ahead of a busy executor).

A participant is live while it acknowledges: one that has sent nothing for ``timeout`` wall
seconds (killed, hung) is not waited for, so a dead node delays the world by at most that long;
its next acknowledgement (restarted) makes it live again. A command it counted that has not
come within ``timeout`` is taken as lost (``lost_commands``) and not waited for either, nor is a
frame the executor has not handled within ``timeout`` (``lost_frames``).
"""

from dataclasses import dataclass, replace
from typing import Dict, Optional, Sequence

__all__ = ['LockstepBarrier', 'Acknowledgement']


@dataclass(frozen=True)
class Acknowledgement:
    """
    A participant's LockstepAck, in seconds.

    stamp: sim time of the newest state handled; frame_published: stamp of the newest detection
    frame published (the sensor; 0: none); handles_frames: the participant (the executor) must
    have handled the newest frame published, frame_handled: the last one it handled (0: none
    yet); commands_sent: the participant's commands published since it started.
    """

    stamp: float
    frame_published: float = 0.0
    handles_frames: bool = False
    frame_handled: float = 0.0
    commands_sent: int = 0


@dataclass
class _Participant:
    ack: Acknowledgement
    heard: float                   # [wall s] when its last acknowledgement came
    commands_before: int           # commands the sim had received before it started
    missing_since: Optional[float] = None   # [wall s] some of its commands have not arrived
    frames_missing_since: Optional[float] = None   # [wall s] it lacks the newest frame since
    frames_lost_up_to: float = -1.0         # frames published up to this stamp were lost


class LockstepBarrier:
    """
    Tell when the world may step past the state it published last.

    ``timeout`` [wall s]: a participant silent that long is not waited for; ``expected``: the
    participants to wait for until each has acknowledged once.
    """

    def __init__(self, timeout: float, expected: Sequence[str] = ()):
        if not timeout > 0.0:
            raise ValueError(f'lockstep timeout must be > 0 s, got {timeout}')
        self.timeout = float(timeout)
        # Named participants the world waits for until each has joined once (a start that does
        # not depend on which process came up first).
        self.expected = set(expected)
        self.commands_received = 0
        self.lost_commands = 0          # counted by a participant, never arrived
        self.lost_frames = 0            # published by the camera, never handled
        self._participants: Dict[str, _Participant] = {}

    def command_received(self):
        """Count a command (trajectory, gripper, belt) that reached the sim."""
        self.commands_received += 1

    def acknowledge(self, participant: str, ack: Acknowledgement, wall: float) -> bool:
        """
        Take ``participant``'s acknowledgement, heard at ``wall`` [s]; return whether it joins.

        It joins when heard for the first time or after it went silent.

        A participant heard for the first time, after it went silent, or counting fewer
        commands than before (it restarted) counts its commands from now: the commands received
        beyond the ones it says it sent were another's (an earlier run's, a test's).
        """
        self.expected.discard(participant)
        known = self._participants.get(participant)
        joins = known is None or not self._live(known, wall)
        if joins or ack.commands_sent < known.ack.commands_sent:
            # Never below 0: a participant that joins having sent more than the sim has
            # received has commands in flight (sent before it joined), and they are waited for.
            entry = _Participant(ack, float(wall),
                                 max(0, self.commands_received - ack.commands_sent))
        else:
            entry = replace(known, ack=ack, heard=float(wall))
        self._participants[participant] = entry
        return joins

    def new_world(self):
        """
        Start a new world (reset_world): its first state waits for every live participant.

        Their stamps and frames were of the old world; their liveness and commands stay.
        """
        for participant in self._participants.values():
            participant.ack = replace(participant.ack, stamp=-1.0, frame_published=0.0,
                                      frame_handled=0.0)

    def _live(self, participant: _Participant, wall: float) -> bool:
        return wall - participant.heard <= self.timeout

    def waiting_for(self, stamp: float, wall: float,
                    before_joint_states: bool = False) -> Optional[str]:
        """
        Return why the world may not yet step past the state stamped ``stamp`` [s], or None.

        ``before_joint_states``: only the participants that handle no frames (the camera, a
        test's drops) count; the sim publishes joint_states once they are done. The reason
        names the first live participant that is not done.
        """
        if self.expected and not before_joint_states:   # some take joint_states only
            return f'{", ".join(sorted(self.expected))} not yet there'
        live = {name: p for name, p in self._participants.items() if self._live(p, wall)}
        if before_joint_states:
            live = {name: p for name, p in live.items() if not p.ack.handles_frames}
        published = max((p.ack.frame_published for p in live.values()), default=0.0)
        for name, p in sorted(live.items()):
            ack = p.ack
            if ack.stamp < stamp - 1e-9:
                return f'{name} has handled the state of {ack.stamp:.3f} s, not {stamp:.3f} s'
            missing = ack.commands_sent - (self.commands_received - p.commands_before)
            if missing > 0:
                if p.missing_since is None:
                    p.missing_since = wall
                if wall - p.missing_since <= self.timeout:
                    return f'{missing} of {name}\'s commands have not arrived'
                # Lost on the way (a full queue, a publisher that was not matched yet): not
                # waited for any longer.
                p.commands_before -= missing
                self.lost_commands += missing
            p.missing_since = None
            if ack.handles_frames and ack.frame_handled < published - 1e-9 and \
                    published > p.frames_lost_up_to:
                if p.frames_missing_since is None:
                    p.frames_missing_since = wall
                if wall - p.frames_missing_since <= self.timeout:
                    return (f'{name} has handled the frame of {ack.frame_handled:.3f} s, not '
                            f'{published:.3f} s')
                # Lost on the way, as a command can be: not waited for any longer.
                p.frames_lost_up_to = published
                self.lost_frames += 1
            p.frames_missing_since = None
        return None

    def participants(self, wall: float):
        """Return the names of the live participants."""
        return sorted(name for name, p in self._participants.items() if self._live(p, wall))
