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
Planner node benchmark (not a test): cross-process service latency.

Starts the installed planner_node as its own process, then from this process (client spun
by a background executor, requests with client.call) measures
- a cached plan request, 1,000 calls, once the planner has prepared its library: p50 and p99,
  from a client spun by a background thread (client.call: a hand-off between threads on the
  client's side too) and from one spun by the calling thread (call_async, as a node's callback
  asks);
- the first transition-matrix request of each sample part (load + matrix + message).
"""

import argparse
import os
import subprocess
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor

from pivot_msgs.srv import GetTransitionMatrix, ListParts, PlanReorientation


def _inline_call(executor, client, request, timeout=10.0):
    future = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done():
        if time.monotonic() > deadline:
            raise SystemExit(f'no answer in {timeout:g} s')
        executor.spin_once(timeout_sec=0.1)
    return future.result()


def _latency_row(client, call, calls):
    """Time ``calls`` calls after 20 to warm up; one markdown row of p50 / p99 / max [ms]."""
    for _ in range(20):
        call()
    samples = []
    for _ in range(calls):
        begin = time.perf_counter()
        call()
        samples.append(time.perf_counter() - begin)
    samples = np.array(samples) * 1e3
    return (f'| {client} | {np.percentile(samples, 50):.2f} | '
            f'{np.percentile(samples, 99):.2f} | {samples.max():.2f} |')


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--calls', type=int, default=1000)
    parser.add_argument('--out', default=None)
    parser.add_argument('--prepare-timeout', type=float, default=300.0,
                        help='[s] the longest to wait for the library to be prepared')
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    executable = os.path.join(os.environ['PIVOT_WS'], 'install', 'pivot_planner', 'lib',
                              'pivot_planner', 'planner_node')
    server = subprocess.Popen([executable, '--ros-args', '-r', '__ns:=/bench'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('planner_bench', namespace='/bench')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    lines = []
    try:
        listing = node.create_client(ListParts, 'list_parts')
        assert listing.wait_for_service(timeout_sec=60.0)
        parts = [p.part_id for p in listing.call(ListParts.Request()).parts]
        matrix = node.create_client(GetTransitionMatrix, 'get_transition_matrix')
        lines.append('| first get_transition_matrix (load + matrix + message) | ms |')
        lines.append('|---|---:|')
        for part_id in parts:
            begin = time.perf_counter()
            response = matrix.call(GetTransitionMatrix.Request(part_id=part_id, mu=0.0))
            lines.append(f'| {part_id} (m = {response.matrix.m}) | '
                         f'{(time.perf_counter() - begin) * 1e3:.1f} |')
        # The cached-plan latency is measured with the library prepared: during preparation
        # the worker thread shares the GIL with the service callbacks.
        begin = time.perf_counter()
        while not all(p.prepared for p in listing.call(ListParts.Request()).parts):
            if time.perf_counter() - begin > args.prepare_timeout:
                raise SystemExit('the planner did not prepare its library in '
                                 f'{args.prepare_timeout:.0f} s')
            time.sleep(0.5)
        lines.append('')
        lines.append(f'library prepared {time.perf_counter() - begin:.1f} s after the last '
                     'first matrix')
        plan = node.create_client(PlanReorientation, 'plan_reorientation')
        request = PlanReorientation.Request(part_id='notched_block', start_pose_id=4,
                                            goal_pose_id=0, max_steps=4)
        lines.append('')
        lines.append(f'| cached plan_reorientation, notched_block 4 -> 0 (2 steps), '
                     f'{args.calls} calls | p50 [ms] | p99 [ms] | max [ms] |')
        lines.append('|---|---:|---:|---:|')
        lines.append(_latency_row('the client spun by a thread, client.call',
                                  lambda: plan.call(request), args.calls))
        # Then this thread spins the client's node itself: no hand-off between threads on the
        # client's side (as a node's callback gets its answer).
        executor.shutdown()
        spinner.join()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        lines.append(_latency_row('the client spun by the caller, call_async',
                                  lambda: _inline_call(executor, plan, request), args.calls))
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        server.terminate()
        server.wait(timeout=20)
    table = '\n'.join(lines)
    print(table)
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(table + '\n')


if __name__ == '__main__':
    main()
