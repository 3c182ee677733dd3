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
The executor's side of the sim's lockstep (ROS-free): what it acknowledges, and when it ticks.

In lockstep mode (the sim's `lockstep`, used by the integration tests) the sim holds the world
after each state until the executor has acknowledged it. The executor acknowledges a state once
it has handled it, with the last detection frame handled and every command sent so far; while
a plan it asked for is outstanding, or a part waits for the planner's service to come up, it
acknowledges only the state before the newest (the world waits for the planner as it waits for
the executor), up to ``hold_limit`` wall seconds for a planner that does not answer. Its clock
is the newest state's stamp, and its 20 Hz tick comes with the states (not a timer on /clock),
so that a seed reproduces the executor's decisions.
"""

import math
from typing import Optional

__all__ = ['LockstepParticipant', 'TICK_PERIOD']

TICK_PERIOD = 0.05   # [s of sim time] the feeding machine's tick (20 Hz)


class LockstepParticipant:
    """
    What the executor has handled, in sim time [s] as the sim stamps it.

    ``hold_limit`` [wall s]: the longest an outstanding plan holds the world.
    """

    def __init__(self, hold_limit: float = 30.0):
        self.hold_limit = float(hold_limit)
        self.state_stamp: Optional[float] = None   # the newest joint_states handled
        self._previous = -1.0                       # the one before it
        self.frame_handled = 0.0                    # the last detection frame handled
        self.commands_sent = 0
        self.connected = False      # its connections to the sim and camera matched (once)
        self._next_tick = None
        self._holding_since = None                  # [wall s] a plan is outstanding since

    def state_handled(self, stamp: float, holding: bool = False) -> bool:
        """
        Record joint_states stamped ``stamp`` as handled; return whether the tick is due.

        The tick is due at each multiple of TICK_PERIOD the states pass (once, however far
        they jump; a world that went back starts its ticks again). ``holding``: the executor
        holds the world for the planner (acknowledgement); then the held state, sent again,
        is due too, at the same sim time: the world and its ticks stand still, and without it
        the machine would see the planner's service come up, or a plan time out, only when
        the hold runs out (hold_limit).
        """
        if holding and stamp == self.state_stamp:
            return True
        if self._next_tick is None or stamp < self._next_tick - 2 * TICK_PERIOD:
            self._next_tick = stamp
        if self.state_stamp is not None and stamp != self.state_stamp:
            self._previous = self.state_stamp if stamp > self.state_stamp else -1.0
        self.state_stamp = stamp
        if stamp + 1e-9 < self._next_tick:
            return False
        self._next_tick = (math.floor(stamp / TICK_PERIOD + 1e-6) + 1) * TICK_PERIOD
        return True

    def frame(self, stamp: float):
        """Record the detection frame stamped ``stamp`` as handled."""
        self.frame_handled = float(stamp)

    def command_sent(self):
        """Count an arm, gripper or belt command published."""
        self.commands_sent += 1

    def acknowledgement(self, planning: bool, wall: float) -> Optional[float]:
        """
        Return the state stamp to acknowledge now (None: no state handled yet).

        ``planning``: a plan is outstanding; it holds the acknowledgement at the state before
        the newest (the world stays at the newest) for up to hold_limit.
        """
        if self.state_stamp is None:
            return None
        if planning:
            if self._holding_since is None:
                self._holding_since = wall
            if wall - self._holding_since <= self.hold_limit:
                return self._previous
        else:
            self._holding_since = None
        return self.state_stamp
