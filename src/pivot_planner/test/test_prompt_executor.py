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
PromptExecutor: each callback on the thread that took it, long ones without blocking others.

In one process, on this session's DDS domain: timers and a service of a node served by a
PromptExecutor spinning in a background thread.
"""

import threading
import time

import pytest
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from pivot_planner.prompt_executor import PromptExecutor

WAIT = 0.02   # [s] the executor's prompt_wait in these tests


@pytest.fixture
def context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def _serve(context, node, errors=None, num_threads=3):
    executor = PromptExecutor(num_threads=num_threads, prompt_wait=WAIT, context=context,
                              on_error=None if errors is None else errors.append)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    return executor, spinner


def _client(context, node_name, service):
    """Return a client node spun by its own executor in a background thread."""
    node = rclpy.create_node(node_name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    client = node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=10.0)
    return node, executor, client


def test_short_callbacks_run_on_the_thread_that_took_them(context):
    """No hand-off: with nothing long running, every callback runs on one thread."""
    node = rclpy.create_node('prompt_short', context=context)
    threads = []
    node.create_service(Trigger, 'short', lambda request, response: (
        threads.append(threading.get_ident()), response)[1],
        callback_group=ReentrantCallbackGroup())
    executor, spinner = _serve(context, node)
    client_node, client_executor, client = _client(context, 'prompt_short_client', 'short')
    for _ in range(50):
        client.call(Trigger.Request())
    assert len(threads) == 50 and len(set(threads)) == 1, set(threads)
    executor.shutdown()
    client_executor.shutdown()
    spinner.join(timeout=5.0)
    assert not spinner.is_alive()


def test_a_long_callback_leaves_the_dispatch_to_another_thread(context):
    """A request answered while another request's callback runs for 1.5 s."""
    node = rclpy.create_node('prompt_long', context=context)
    group = ReentrantCallbackGroup()
    release = threading.Event()

    def slow(request, response):
        release.wait(timeout=1.5)
        response.message = 'slow'
        return response

    def fast(request, response):
        response.message = 'fast'
        return response
    node.create_service(Trigger, 'slow', slow, callback_group=group)
    node.create_service(Trigger, 'fast', fast, callback_group=group)
    executor, spinner = _serve(context, node)
    client_node, client_executor, slow_client = _client(context, 'prompt_long_client', 'slow')
    fast_client = client_node.create_client(Trigger, 'fast')
    assert fast_client.wait_for_service(timeout_sec=10.0)
    pending = slow_client.call_async(Trigger.Request())
    time.sleep(0.2)   # the slow callback has begun
    begin = time.monotonic()
    assert fast_client.call(Trigger.Request()).message == 'fast'
    answered = time.monotonic() - begin
    assert not pending.done()
    assert answered < 0.5, answered
    release.set()
    deadline = time.monotonic() + 5.0
    while not pending.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert pending.done() and pending.result().message == 'slow'
    executor.shutdown()
    client_executor.shutdown()
    spinner.join(timeout=5.0)


def test_a_mutually_exclusive_group_never_runs_two_callbacks_at_once(context):
    """Two 10 ms timers of one group on a three-thread executor: never overlapping."""
    node = rclpy.create_node('prompt_exclusive', context=context)
    group = MutuallyExclusiveCallbackGroup()
    running, overlaps, calls = [0], [0], [0]
    lock = threading.Lock()

    def tick():
        with lock:
            running[0] += 1
            overlaps[0] += running[0] > 1
            calls[0] += 1
        time.sleep(2.5 * WAIT)   # long enough that another thread takes over the dispatch
        with lock:
            running[0] -= 1
    node.create_timer(0.01, tick, callback_group=group)
    node.create_timer(0.01, tick, callback_group=group)
    executor, spinner = _serve(context, node)
    time.sleep(1.0)
    executor.shutdown()
    spinner.join(timeout=5.0)
    assert calls[0] >= 10 and overlaps[0] == 0, (calls[0], overlaps[0])


def test_a_failing_callback_is_reported_and_the_node_goes_on(context):
    """What a callback raises goes to on_error; the next requests are still answered."""
    node = rclpy.create_node('prompt_errors', context=context)
    count = [0]

    def flaky(request, response):
        count[0] += 1
        if count[0] == 1:
            raise RuntimeError('the first request fails')
        response.success = True
        return response
    node.create_timer(0.05, lambda: None)
    node.create_service(Trigger, 'flaky', flaky)
    errors = []
    executor, spinner = _serve(context, node, errors)
    client_node, client_executor, client = _client(context, 'prompt_errors_client', 'flaky')
    client.call_async(Trigger.Request())   # never answered: its callback raised
    deadline = time.monotonic() + 5.0
    while not errors and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [str(e) for e in errors] == ['the first request fails']
    assert client.call(Trigger.Request()).success
    executor.shutdown()
    client_executor.shutdown()
    spinner.join(timeout=5.0)
    assert not spinner.is_alive()


@pytest.mark.parametrize('threads, wait', [(0, WAIT), (2, 0.0), (2, float('nan')),
                                           (2, float('inf')), (1.5, WAIT)])
def test_bad_settings_are_refused(context, threads, wait):
    with pytest.raises(ValueError):
        PromptExecutor(num_threads=threads, prompt_wait=wait, context=context)
