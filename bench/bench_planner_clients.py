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
Planner node under concurrent clients (not a test): answered / lost requests, cached latency.

Measures the answered / lost plan requests and the latency of a cached plan.

Starts the installed planner_node as its own process, then N clients, spread over a few
worker processes (one rclpy context and node per process, one service client and one
calling thread per client), each of which calls plan_reorientation (a cached plan: the
notched block from pose 4 to 0) M times, one request outstanding at a time. A request with
no response within --timeout seconds is counted lost (and its pending future dropped). Each
client first makes one warm-up request, repeated until answered (a client's first request
right after discovery can go unanswered: the server's reply writer may not yet have matched
the new client's reader); then every client starts its M measured calls at once. Each
client's reply queue is --client-depth deep (default ros_support.SERVICE_QUEUE_DEPTH, as the
cell's clients; 10 is rclpy's default, with which a client loses its own replies among the
other clients', see ros_support).

    python bench/bench_planner_clients.py --clients 1 10 50 100 --calls 20 \
        --out out/bench/planner_clients.md

Prints (and with --out writes) a table: clients, calls, answered, lost, p50 / p99 / max
latency [ms] of the answered calls, wall time.
"""

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import threading
import time

import numpy as np

from pivot_planner.ros_support import SERVICE_QUEUE_DEPTH

PART_ID = 'notched_block'
START_POSE, GOAL_POSE = 4, 0
NAMESPACE = '/bench_clients'


def _request():
    from pivot_msgs.srv import PlanReorientation
    return PlanReorientation.Request(part_id=PART_ID, start_pose_id=START_POSE,
                                     goal_pose_id=GOAL_POSE, max_steps=4)


def _call(client, request, timeout):
    """Make one request; return its latency [s], or None if unanswered within ``timeout``."""
    done = threading.Event()
    begin = time.perf_counter()
    future = client.call_async(request)
    future.add_done_callback(lambda _: done.set())
    if done.wait(timeout) and future.result() is not None:
        return time.perf_counter() - begin
    client.remove_pending_request(future)
    return None


def worker(index, clients, calls, timeout, start_at, depth, queue):
    """
    Run one worker process: ``clients`` clients in one node, each calling from its own thread.

    Puts (latencies [s] of the answered calls, lost, warm-up retries) on ``queue``.
    """
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from pivot_msgs.srv import PlanReorientation
    from pivot_planner.ros_support import service_qos

    rclpy.init()
    node = rclpy.create_node(f'bench_client_{index}', namespace=NAMESPACE)
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    request = _request()
    latencies, lost, retries = [], [0], [0]
    lock = threading.Lock()

    def run(client):
        while _call(client, request, timeout) is None:     # warm-up, until answered
            with lock:
                retries[0] += 1
        # Every client of every worker starts its measured calls at the same moment.
        time.sleep(max(0.0, start_at - time.time()))
        for _ in range(calls):
            latency = _call(client, request, timeout)
            with lock:
                if latency is None:
                    lost[0] += 1
                else:
                    latencies.append(latency)

    try:
        handles = [node.create_client(PlanReorientation, 'plan_reorientation',
                                      qos_profile=service_qos(depth))
                   for _ in range(clients)]
        for handle in handles:
            if not handle.wait_for_service(timeout_sec=120.0):
                raise RuntimeError('plan_reorientation not available')
        threads = [threading.Thread(target=run, args=(handle,)) for handle in handles]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        queue.put((latencies, lost[0], retries[0]))
    except Exception as error:   # reported by the parent as a failed worker
        queue.put(error)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def measure(clients, calls, timeout, processes, depth):
    """Run ``clients`` clients x ``calls`` calls; a dict of the counts and percentiles."""
    processes = max(1, min(processes, clients))
    shares = [clients // processes + (1 if i < clients % processes else 0)
              for i in range(processes)]
    # Discovery and warm-up of up to 100 clients on a loaded machine take seconds.
    start_at = time.time() + 10.0 + 0.3 * clients
    context = multiprocessing.get_context('spawn')
    queue = context.Queue()
    workers = [context.Process(target=worker,
                               args=(i, share, calls, timeout, start_at, depth, queue))
               for i, share in enumerate(shares)]
    for process in workers:
        process.start()
    results = [queue.get(timeout=600.0 + calls * timeout) for _ in workers]
    for process in workers:
        process.join(timeout=60)
    failed = [r for r in results if isinstance(r, Exception)]
    if failed:
        raise RuntimeError(f'worker failed: {failed[0]}')
    latencies = np.array([t for r in results for t in r[0]]) * 1e3
    lost = sum(r[1] for r in results)
    row = dict(clients=clients, calls=clients * calls, answered=int(latencies.size), lost=lost,
               warm_up_retries=sum(r[2] for r in results),
               wall=time.time() - start_at)
    if latencies.size:
        row.update(p50=float(np.percentile(latencies, 50)),
                   p99=float(np.percentile(latencies, 99)), max=float(latencies.max()))
    return row


def start_planner():
    executable = os.path.join(os.environ['PIVOT_WS'], 'install', 'pivot_planner', 'lib',
                              'pivot_planner', 'planner_node')
    return subprocess.Popen([executable, '--ros-args', '-r', f'__ns:={NAMESPACE}'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def wait_until_prepared():
    """Block until the planner answers a plan request of the part (warm-up done)."""
    import rclpy
    from pivot_msgs.msg import Status
    from pivot_msgs.srv import PlanReorientation
    rclpy.init()
    node = rclpy.create_node('bench_clients_probe', namespace=NAMESPACE)
    try:
        client = node.create_client(PlanReorientation, 'plan_reorientation')
        if not client.wait_for_service(timeout_sec=120.0):
            raise RuntimeError('plan_reorientation not available')
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            future = client.call_async(_request())
            rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
            if future.done() and future.result().status.code == Status.SUCCESS:
                return
            client.remove_pending_request(future)
        raise RuntimeError('the planner never planned the cached request')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def table(rows, load, depth):
    lines = [f'client reply queue depth {depth}; load average (1 min) before each row: '
             f'{", ".join(f"{x:.1f}" for x in load)}',
             '',
             '| clients | calls | answered | lost | warm-up retries | p50 [ms] | p99 [ms] | '
             'max [ms] | wall [s] |',
             '|---:|---:|---:|---:|---:|---:|---:|---:|---:|']
    for row in rows:
        lines.append(f'| {row["clients"]} | {row["calls"]} | {row["answered"]} | {row["lost"]} '
                     f'| {row["warm_up_retries"]} | {row.get("p50", float("nan")):.2f} '
                     f'| {row.get("p99", float("nan")):.2f} | {row.get("max", float("nan")):.1f} '
                     f'| {row["wall"]:.1f} |')
    return '\n'.join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--clients', type=int, nargs='+', default=[1, 10, 50, 100])
    parser.add_argument('--calls', type=int, default=20, help='calls per client')
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='a request unanswered this long [s] is lost')
    parser.add_argument('--processes', type=int, default=5,
                        help='worker processes the clients are spread over')
    parser.add_argument('--client-depth', type=int, default=SERVICE_QUEUE_DEPTH,
                        help="each client's reply queue (rclpy's default: 10)")
    parser.add_argument('--out', default=None, help='also write the table (markdown) here')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if 'ROS_DOMAIN_ID' not in os.environ:
        sys.exit('set ROS_DOMAIN_ID to a domain of your own')
    server = start_planner()
    rows, load = [], []
    try:
        context = multiprocessing.get_context('spawn')
        probe = context.Process(target=wait_until_prepared)
        probe.start()
        probe.join()
        if probe.exitcode != 0:
            raise SystemExit('the planner did not come up')
        for clients in args.clients:
            load.append(os.getloadavg()[0])
            rows.append(measure(clients, args.calls, args.timeout, args.processes,
                                args.client_depth))
            print(json.dumps(rows[-1]), flush=True)
            if server.poll() is not None:
                raise SystemExit(f'the planner exited ({server.returncode})')
    finally:
        server.terminate()
        server.wait(timeout=20)
    text = table(rows, load, args.client_depth)
    print(text)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, 'w', encoding='utf-8') as stream:
            stream.write(text + '\n')


if __name__ == '__main__':
    main()
