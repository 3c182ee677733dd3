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
An rclpy executor whose threads run the callbacks they take, without a hand-off.

rclpy's MultiThreadedExecutor has one thread wait for ready callbacks and hand each to a
pool: every request then costs a thread wake-up, and the dispatching thread builds its next
wait set in Python while the pool thread runs the callback, both under the GIL. On the
2-core workcell PC that put the planner's cached-plan p99 at 6.6-7.3 ms where a
single-threaded node gives 3.4-4.2 ms (bench/bench_planner_node.py, 3,000 calls). A
single-threaded node, though, would make every request wait for any long one: a part's first
transition matrix takes seconds.

PromptExecutor is a leader/follower pool. One thread, the dispatcher, waits for the next ready
callback and runs it itself, then goes back to waiting: a short callback costs what it costs
single-threaded. One idle thread, the watcher, checks every ``prompt_wait``; when the
dispatcher has been running one callback for longer than that, the watcher becomes the
dispatcher, and the long callback finishes on its own thread. Callback groups are honoured
as by any rclpy executor (wait_for_ready_callbacks, called by one thread at a time).
"""

import threading
import time
import traceback
from typing import Callable, Optional

import rclpy
from rclpy.executors import (ConditionReachedException, Executor, ExternalShutdownException,
                             ShutdownException, TimeoutException)

__all__ = ['PROMPT_WAIT', 'PromptExecutor']

PROMPT_WAIT = 0.05   # [s] a callback running longer than this leaves dispatch to another thread
_NOT_READY = (ShutdownException, ExternalShutdownException, TimeoutException,
              ConditionReachedException)


def _log_error(error: BaseException):
    rclpy.logging.get_logger('prompt_executor').error(
        f'a callback failed, the node goes on: {type(error).__name__}: {error}\n'
        f'{"".join(traceback.format_exception(error))}')


class PromptExecutor(Executor):
    """A leader/follower thread pool: each callback runs on the thread that took it."""

    def __init__(self, num_threads: int = 4, prompt_wait: float = PROMPT_WAIT, *,
                 on_error: Optional[Callable[[BaseException], None]] = None, context=None):
        """
        Serve with ``num_threads`` threads (spin); ``on_error`` gets what a callback raises.

        The default logs it with its traceback: one bad request must not stop a node.
        """
        super().__init__(context=context)
        if not isinstance(num_threads, int) or num_threads < 1:
            raise ValueError(f'num_threads must be an integer >= 1, got {num_threads!r}')
        if not 0.0 < prompt_wait < float('inf'):
            raise ValueError(f'prompt_wait must be a positive time in s, got {prompt_wait!r}')
        self._num_threads = num_threads
        self._prompt_wait = prompt_wait
        self._on_error = on_error or _log_error
        self._front = threading.Condition()
        self._dispatcher = None   # the thread waiting for a callback, or running the one it took
        self._taken_at = None     # [s, monotonic] when the dispatcher took it; None: waiting
        self._watcher = None      # the idle thread that checks on the dispatcher

    def spin(self) -> None:
        """Serve callbacks on ``num_threads`` threads, this one among them, until shutdown."""
        others = [threading.Thread(target=self._serve, name=f'callbacks {k}', daemon=True)
                  for k in range(1, self._num_threads)]
        for thread in others:
            thread.start()
        try:
            self._serve()
        finally:
            with self._front:
                self._front.notify_all()

    def spin_once(self, timeout_sec: Optional[float] = None) -> None:
        """Run one ready callback on this thread (as SingleThreadedExecutor does)."""
        try:
            handler, _, _ = self.wait_for_ready_callbacks(timeout_sec=timeout_sec)
        except _NOT_READY:
            return
        handler()
        handler.result()

    def shutdown(self, timeout_sec: Optional[float] = None) -> bool:
        """Shut down, and wake the idle threads so that they end."""
        done = super().shutdown(timeout_sec)
        with self._front:
            self._front.notify_all()
        return done

    def _serving(self) -> bool:
        return self._context.ok() and not self._is_shutdown

    def _serve(self):
        me = threading.get_ident()
        while self._serving():
            if not self._take_dispatch(me):
                return
            try:
                handler, _, _ = self.wait_for_ready_callbacks()
            except _NOT_READY:
                with self._front:
                    self._dispatcher = None
                    self._front.notify_all()
                continue
            with self._front:
                self._taken_at = time.monotonic()
            handler()
            with self._front:
                if self._dispatcher == me:   # not taken over: back to dispatching at once
                    self._dispatcher = None
                    self._taken_at = None
            error = handler.exception()
            if error is not None:
                self._on_error(error)

    def _take_dispatch(self, me) -> bool:
        """Wait until this thread may dispatch: no dispatcher, or one stuck in a callback."""
        with self._front:
            while self._serving():
                stuck = (self._taken_at is not None and
                         time.monotonic() - self._taken_at >= self._prompt_wait)
                if self._dispatcher is None or stuck:
                    if self._watcher == me:
                        self._watcher = None
                        self._front.notify_all()   # another idle thread becomes the watcher
                    self._dispatcher, self._taken_at = me, None
                    return True
                if self._watcher is None:
                    self._watcher = me
                self._front.wait(self._prompt_wait if self._watcher == me else None)
            if self._watcher == me:
                self._watcher = None
            return False
