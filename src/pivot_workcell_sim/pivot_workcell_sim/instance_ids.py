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
Part instance ids that no restart of the simulator reuses.

An id is a uint32 (the message field): a run id in the high RUN_BITS, drawn at random for
each world (a start of the sim, a reset_world), and a counter in the low bits. An executor
that outlives the sim has closed the old world's ids; a new world's parts must not reuse
them, or they are ignored, or an open job latches onto a different physical part.
"""

import secrets
from typing import Callable, Optional

__all__ = ['RUN_BITS', 'COUNTER_BITS', 'InstanceIds', 'run_of']

RUN_BITS = 12          # 4095 run ids: two worlds share one with probability 1/4095
COUNTER_BITS = 32 - RUN_BITS   # about a million parts per world
_COUNTER_LIMIT = 1 << COUNTER_BITS
_RUN_LIMIT = 1 << RUN_BITS


def run_of(instance_id: int) -> int:
    """Return the run id an instance id was made in."""
    return int(instance_id) >> COUNTER_BITS


class InstanceIds:
    """
    Hands out the ids of one world: never 0 (the messages' 'no part'), never twice.

    ``draw_run(previous)`` picks a run id in 1..4095 other than ``previous``; the default draws
    from the operating system's randomness, so that the same seed on a restarted sim still
    gives new ids.
    """

    def __init__(self, previous_run: Optional[int] = None,
                 draw_run: Optional[Callable[[Optional[int]], int]] = None):
        self._draw = draw_run or _random_run
        self.run = self._new_run(previous_run)
        self._counter = 0

    def _new_run(self, previous):
        run = self._draw(previous)
        if not 0 < run < _RUN_LIMIT or run == previous:
            raise ValueError(f'run id must be in 1..{_RUN_LIMIT - 1} and differ from '
                             f'{previous}, got {run}')
        return run

    def next(self) -> int:
        """Return the next id; a world that has used up its counter goes on under a new run id."""
        self._counter += 1
        if self._counter >= _COUNTER_LIMIT:
            self.run, self._counter = self._new_run(self.run), 1
        return (self.run << COUNTER_BITS) | self._counter


def _random_run(previous: Optional[int]) -> int:
    while True:
        run = 1 + secrets.randbelow(_RUN_LIMIT - 1)
        if run != previous:
            return run
