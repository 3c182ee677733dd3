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
Computations of the planner's service layer, each run once, with a bound on the wait.

A result that is not cached is computed in a background thread of its own; every request for
it waits for that one computation, at most ``timeout`` seconds. A request that waits longer
gets StillComputingError (the computation goes on and its result is cached for the next
request), so every request is answered within its timeout whatever the part. At most
``max_running`` computations are started by requests (those a computation starts itself, a
part load for its matrix say, are not limited); one more is refused with PlannerBusyError.
Only computations under way are tracked: none leaves a lock or an entry behind (a lock per
distinct request, never removed, once grew the node from 257 to 270 MB over 3,000 requests).

ROS-free.
"""

from concurrent.futures import Future, TimeoutError as FutureTimeout
from contextlib import contextmanager
import threading
import time
from typing import Callable, Dict, Hashable, Optional

from .core import PivotPlannerError

__all__ = ['Computations', 'StillComputingError', 'PlannerBusyError', 'MISSING']

MISSING = object()   # what a cache lookup returns when the value is not there


class StillComputingError(PivotPlannerError):
    """The result is still being computed after the request's timeout: ask again later."""


class PlannerBusyError(PivotPlannerError):
    """Too many computations are under way to start another one."""


class Computations:
    """Runs each keyed computation once, in the background; waits are bounded."""

    def __init__(self, lock: threading.Lock, timeout: Optional[float], max_running: int):
        self._lock = lock          # the cache owner's lock: lookups and starts are atomic
        self._timeout = timeout    # [s] None: wait as long as it takes
        self._max_running = max_running
        self._running: Dict[Hashable, Future] = {}
        self._started: Dict[Hashable, float] = {}
        self._local = threading.local()
        self._pause: Optional[Callable[[Hashable], None]] = None

    def yield_background_to(self, pause: Optional[Callable[[Hashable], None]]):
        """
        Have background computations call ``pause(part_id)`` at their checkpoints.

        ``pause`` returns once that part's background work may go on (readiness.Preparation
        blocks it while a request for another part is being answered); None: never pause.
        """
        self._pause = pause

    @contextmanager
    def background(self):
        """
        Mark what this thread does within this block as a warm-up's work.

        The computations it starts are background too, and wait at their checkpoints while
        the pause says so; a request that joins one is answered by it all the same, because
        the pause never holds the part a request names.
        """
        previous = getattr(self._local, 'background', False)
        self._local.background = True
        try:
            yield
        finally:
            self._local.background = previous

    def checkpoint(self, part_id: Hashable):
        """In background work for ``part_id``: wait while the pause says so."""
        pause = self._pause
        if pause is not None and getattr(self._local, 'background', False):
            pause(part_id)

    @property
    def running(self) -> int:
        """Count the computations under way."""
        with self._lock:
            return len(self._running)

    @contextmanager
    def unbounded(self):
        """
        Let this thread wait, within this block, as long as a computation takes.

        For a background warm-up, say.
        """
        previous = getattr(self._local, 'unbounded', False)
        self._local.unbounded = True
        try:
            yield
        finally:
            self._local.unbounded = previous

    def result(self, key: Hashable, find: Callable[[], object], make: Callable[[], object],
               describe: str, timeout: Optional[float] = MISSING):
        """
        Return the value ``find()`` returns, or else ``make()``'s, computed once for all.

        ``find()`` is called under the lock (MISSING when not cached); ``make()`` caches its
        value, computed once for all concurrent requests.

        ``timeout`` overrides the default wait [s]. Raises StillComputingError after the
        wait, PlannerBusyError when too many computations run, or make()'s error.
        """
        bounded = not getattr(self._local, 'unbounded', False)
        with self._lock:
            value = find()
            if value is not MISSING:
                return value
            future = self._running.get(key)
            start = future is None
            if start:
                if bounded and len(self._running) >= self._max_running:
                    raise PlannerBusyError(
                        f'{len(self._running)} computations are under way (the most the '
                        f'planner runs at once); not starting {describe}: ask again later')
                future = self._running[key] = Future()
                self._started[key] = time.monotonic()
        if start:
            background = getattr(self._local, 'background', False)
            threading.Thread(target=self._run, args=(key, future, make, background),
                             daemon=True, name=f'planner: {describe}'[:60]).start()
        wait = (self._timeout if timeout is MISSING else timeout) if bounded else None
        try:
            return future.result(timeout=wait)
        except FutureTimeout:
            with self._lock:
                began = self._started.get(key, time.monotonic())
            raise StillComputingError(
                f'{describe} is still being computed ({time.monotonic() - began:.1f} s so '
                f'far, longer than the {wait:g} s a request waits); it goes on in the '
                f'background: ask again later') from None

    def _run(self, key, future, make, background):
        # The computation's own waits (the part it needs, say) are not bounded: only the
        # requests are.
        self._local.unbounded = True
        self._local.background = background
        try:
            value = make()
        except BaseException as error:  # handed to every waiting request
            self._finish(key)
            future.set_exception(error)
        else:
            self._finish(key)
            future.set_result(value)

    def _finish(self, key):
        with self._lock:
            self._running.pop(key, None)
            self._started.pop(key, None)
