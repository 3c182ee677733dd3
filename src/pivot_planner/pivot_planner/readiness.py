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
The planner's background preparation of its part types, most urgent first (ROS-free).

One worker thread prepares one part type at a time (PartsLibrary.warm_up: its Gauss map and
capture regions, pose classes, capturing grasps and matrix; from the result store where it
has them): first the part types that have a target (the planner's prepare_first), then those a
request has named, in the order asked, then the rest in name order. A request never waits for
this queue: it computes what it needs itself, in its own computations, at once (see
computations), and the part it names moves to the front so that the worker, when it gets to
it, joins that computation instead of starting another part. So a cell is ready for the part it
feeds first, whatever the size of the library.

While a request for one part is being answered (``serving``), the worker's computations for
any other part wait at their next checkpoint (between the stages of a part's preparation, and
between the start poses of its capture search): in one interpreter they would share its lock
and slow the answer down, 1.9 s alone to 4.7 s with the warm-up running (session 13).
"""

from collections import Counter, deque
from contextlib import contextmanager
import threading
from typing import Callable, Iterable, List, Optional

from .core import PivotPlannerError

__all__ = ['Preparation']


class Preparation:
    """The preparation queue of one PartsLibrary and its worker thread."""

    def __init__(self, library, first: Iterable[str] = (),
                 log: Optional[Callable[[str, str], None]] = None):
        """
        Set up the preparation of the parts of ``library`` (started by ``start``).

        ``first``: the part types with a target, prepared first, in this order; ``log``
        (level, message) gets each part's outcome (default: nothing).
        """
        self.library = library
        self._log = log or (lambda level, message: None)
        self._condition = threading.Condition()
        self._urgent = deque()
        self._done: List[str] = []
        self._current: Optional[str] = None
        self._stopped = False
        self._serving = Counter()   # part type -> requests being answered for it
        library.yield_background_to(self.pause)
        try:
            known = set(library.part_ids())
        except PivotPlannerError:
            known = set()
        self._rest = sorted(known)
        for part_id in first:
            self._push(part_id)
        self._thread = threading.Thread(target=self._run, daemon=True,
                                        name='planner: preparation')

    def start(self) -> 'Preparation':
        self._thread.start()
        return self

    def stop(self):
        """Start no further part (the one under way finishes in the background)."""
        with self._condition:
            self._stopped = True
            self._condition.notify_all()

    def promote(self, part_id: str):
        """Prepare ``part_id`` next (if it is not prepared or under way): a request names it."""
        with self._condition:
            self._push(part_id)
            self._condition.notify_all()

    @contextmanager
    def serving(self, part_id):
        """
        Answer a request for ``part_id`` within this block: prepare it next, pause the rest.

        The worker's background work for other parts waits at its next checkpoint until no
        request is being answered; work for this part goes on (the request may be waiting
        for it).
        """
        self.promote(part_id)
        with self._condition:
            self._serving[part_id] += 1
        try:
            yield
        finally:
            with self._condition:
                self._serving[part_id] -= 1
                if self._serving[part_id] <= 0:
                    del self._serving[part_id]
                self._condition.notify_all()

    def pause(self, part_id):
        """Wait while a request for a part other than ``part_id`` is being answered."""
        with self._condition:
            while not self._stopped and any(other != part_id for other in self._serving):
                self._condition.wait(timeout=1.0)

    def _push(self, part_id):
        if part_id in self._done or part_id == self._current or part_id in self._urgent:
            return
        if part_id in self._rest:
            self._rest.remove(part_id)
            self._urgent.append(part_id)

    def queue(self) -> List[str]:
        """Return the part types still to prepare, in the order they will be."""
        with self._condition:
            return list(self._urgent) + list(self._rest)

    @property
    def current(self) -> Optional[str]:
        """Return the part type being prepared now."""
        with self._condition:
            return self._current

    @property
    def done(self) -> List[str]:
        """Return the part types prepared (or failed), in the order they were."""
        with self._condition:
            return list(self._done)

    def join(self, timeout: Optional[float] = None) -> bool:
        """Wait until every part type is prepared; whether they are."""
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _next(self):
        with self._condition:
            if self._current is not None:
                self._done.append(self._current)
                self._current = None
            if self._stopped:
                return None
            if self._urgent:
                self._current = self._urgent.popleft()
            elif self._rest:
                self._current = self._rest.pop(0)
            return self._current

    def _run(self):
        while True:
            part_id = self._next()
            if part_id is None:
                break
            try:
                self.library.warm_up(part_id)
            except PivotPlannerError as error:
                if not self._stopped:    # (stopped: the library's computations were too)
                    self._log('warning', f'preparing {part_id!r}: {error}')
            except Exception as error:  # a background thread must not die silently
                self._log('error', f'preparing {part_id!r}: {type(error).__name__}: {error}')
            else:
                self._log('debug', f'prepared {part_id!r}')
        if not self._stopped:
            self._log('info', f'prepared: {", ".join(self._done) or "no parts"}')
