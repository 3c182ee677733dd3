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
Catalogue benchmark (not a test): the result store for a library of N generated part types.

1. Writes N part types (seeded random dimensions of the part set's families: plates, blocks,
   L-brackets, T-profiles, holed blocks, crosses, prisms of 5-9 sides) plus the three bundled
   sample parts into one parts library.
2. ``pivot-plan precompute DIR -j J`` into an empty store (cold), then again (all from the
   store): wall time, per part preparation time, store rows and size.
3. Planner start-up to the first answer (a capturing plan of each sample part, as the cell
   asks it) from the filled store and from an empty one, two ways:
   - library: a fresh Python process builds a PartsLibrary on the store and plans; the time
     from its start (imports included) and from the library's construction;
   - node: the installed planner_node started as its own process (warm_up on, as in the cell);
     the time from the process start to the answer and the request's own latency.

    python bench/bench_catalogue.py --n 200 -j 2 --out out/bench/catalogue   (full)
    python bench/bench_catalogue.py --n 6 --out out/bench/catalogue_quick      (quick)
"""

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
from shapely.geometry import Point, Polygon, box
from shapely.ops import unary_union
import trimesh

SAMPLES = ('notched_block', 'chamfered_block', 'motor_cover')


def _polygon(sides, radius):
    angles = 2.0 * math.pi * np.arange(sides) / sides + math.pi / 2.0
    return Polygon(np.column_stack([radius * np.cos(angles), radius * np.sin(angles)]))


def generated_part(rng, index):
    """Return (name, mesh in mm, mu): one random part type of a family chosen by ``index``."""
    u = lambda low, high: float(rng.uniform(low, high))   # noqa: E731
    family = ('plate', 'block', 'l_bracket', 't_profile', 'holed_block', 'cross',
              'prism')[index % 7]
    if family == 'plate':
        length = u(25, 60)
        mesh = trimesh.creation.box([length, u(15, length), u(4, 12)])
    elif family == 'block':
        mesh = trimesh.creation.box([u(12, 50), u(12, 50), u(12, 50)])
    elif family == 'l_bracket':
        a, b, t = u(25, 50), u(20, 40), u(5, 10)
        mesh = trimesh.creation.extrude_polygon(
            unary_union([box(0, 0, a, t), box(0, 0, t, b)]), u(10, 30))
    elif family == 't_profile':
        a, b, t = u(25, 45), u(20, 35), u(5, 10)
        mesh = trimesh.creation.extrude_polygon(
            unary_union([box(-a / 2, b - t, a / 2, b), box(-t / 2, 0, t / 2, b)]), u(10, 25))
    elif family == 'holed_block':
        a, b = u(25, 45), u(20, 35)
        mesh = trimesh.creation.extrude_polygon(
            box(-a / 2, -b / 2, a / 2, b / 2).difference(
                Point(u(-3, 3), u(-3, 3)).buffer(u(3, min(a, b) / 4), 6)), u(10, 30))
    elif family == 'cross':
        a, t = u(18, 30), u(5, 10)
        mesh = trimesh.creation.extrude_polygon(
            unary_union([box(-a, -t, a, t), box(-t, -a * u(0.6, 1.0), t, a)]), u(5, 12))
    else:
        mesh = trimesh.creation.extrude_polygon(_polygon(int(rng.integers(5, 10)), u(10, 25)),
                                                u(8, 40))
    return f'{family}_{index:03d}', mesh, float(rng.choice([0.4, 0.5, 0.6]))


def write_catalogue(directory, n, seed=17):
    os.makedirs(directory, exist_ok=True)
    rng = np.random.default_rng(seed)
    for index in range(n):
        name, mesh, mu = generated_part(rng, index)
        mesh.export(os.path.join(directory, f'{name}.stl'))
        with open(os.path.join(directory, f'{name}.yaml'), 'w', encoding='utf-8') as stream:
            stream.write(f'mesh: {name}.stl\nunits: 0.001\nmu: {mu}\ndensity: 2700.0\n'
                         f'default_target_pose: 0\n')
    samples = os.path.join(os.environ['PIVOT_WS'], 'src', 'pivot_planner', 'parts')
    for name in SAMPLES:
        for extension in ('yaml', 'stl'):
            shutil.copy(os.path.join(samples, f'{name}.{extension}'), directory)
    return n + len(SAMPLES)


def _installed(program):
    return os.path.join(os.environ['PIVOT_WS'], 'install', 'pivot_planner', 'lib',
                        'pivot_planner', program)


def precompute(parts, store, jobs, summary):
    began = time.perf_counter()
    done = subprocess.run([_installed('pivot-plan'), 'precompute', parts, '-j', str(jobs),
                           '--store', store, '--json', summary], capture_output=True, text=True)
    seconds = time.perf_counter() - began
    if done.returncode not in (0, 1):
        raise RuntimeError(f'precompute failed ({done.returncode}): {done.stderr[-2000:]}')
    with open(summary, encoding='utf-8') as stream:
        document = json.load(stream)
    document['wall_seconds'] = seconds
    return document


LIBRARY_PROBE = r'''
import json, sys, time
began = time.perf_counter()
from pivot_planner.core.gripper import default_gripper_file, read_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
imported = time.perf_counter()
library = PartsLibrary(PlannerSettings(parts_dir=sys.argv[1], result_store=sys.argv[2],
                                       gripper=read_gripper(default_gripper_file()),
                                       request_timeout=None))
result = library.plan(sys.argv[3], 0, 0.0, start_pose=int(sys.argv[4]), allow_capturing=True)
answered = time.perf_counter()
print(json.dumps({'import_s': imported - began, 'answer_after_import_s': answered - imported,
                  'plan': result.message, 'hits': library.store.hits,
                  'misses': library.store.misses}))
'''


def library_first_answer(parts, store, part_id, start):
    began = time.perf_counter()
    done = subprocess.run([sys.executable, '-c', LIBRARY_PROBE, parts, store, part_id,
                           str(start)], capture_output=True, text=True, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result['process_s'] = time.perf_counter() - began
    return result


def node_first_answer(parts, store, part_id, start, namespace):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from pivot_msgs.srv import PlanReorientation
    executable = _installed('planner_node')
    began = time.perf_counter()
    server = subprocess.Popen([executable, '--ros-args', '-r', f'__ns:={namespace}',
                               '-p', f'parts_dir:={parts}', '-p', f'result_store:={store}',
                               '-p', 'request_timeout:=600.0'],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('catalogue_bench', namespace=namespace, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        client = node.create_client(PlanReorientation, 'plan_reorientation')
        assert client.wait_for_service(timeout_sec=120.0)
        available = time.perf_counter()
        response = client.call(PlanReorientation.Request(
            part_id=part_id, goal_pose_id=0, start_kind=PlanReorientation.Request.START_POSE_ID,
            start_pose_id=start, allow_capturing=True), timeout_sec=600.0)
        answered = time.perf_counter()
        return {'start_to_answer_s': answered - began, 'service_up_s': available - began,
                'request_s': answered - available, 'status': response.status.code,
                'plan': response.status.message}
    finally:
        server.terminate()
        server.wait(30)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--n', type=int, default=200, help='generated part types')
    parser.add_argument('-j', '--jobs', type=int, default=2)
    parser.add_argument('--out', default='out/bench/catalogue')
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = os.path.abspath(args.out)
    shutil.rmtree(out, ignore_errors=True)
    parts = os.path.join(out, 'parts')
    count = write_catalogue(parts, args.n)
    store = os.path.join(out, 'results.sqlite')
    cold = precompute(parts, store, args.jobs, os.path.join(out, 'precompute_cold.json'))
    warm = precompute(parts, store, args.jobs, os.path.join(out, 'precompute_warm.json'))
    seconds = [p['seconds'] for p in cold['per_part'] if p['outcome'] == 'computed']
    report = {'n_generated': args.n, 'parts': count, 'jobs': args.jobs,
              'precompute_cold_s': cold['wall_seconds'], 'precompute_warm_s': warm['wall_seconds'],
              'computed': cold['computed'], 'failed': cold['failed'],
              'failures': [p for p in cold['per_part'] if p['outcome'] == 'failed'],
              'from_store_second_run': warm['store'],
              'per_part_cold_s': {'mean': float(np.mean(seconds)) if seconds else None,
                                  'max': float(np.max(seconds)) if seconds else None},
              'store_rows': cold['results'], 'store_bytes': warm['store_bytes'],
              'first_answer': {}}
    empty = os.path.join(out, 'empty.sqlite')
    starts = {'notched_block': 3, 'chamfered_block': 1, 'motor_cover': 1}
    for part_id, start in starts.items():
        entry = report['first_answer'][part_id] = {}
        entry['library_store'] = library_first_answer(parts, store, part_id, start)
        entry['node_store'] = node_first_answer(parts, store, part_id, start, '/catalogue')
    for part_id in ('notched_block',):
        if os.path.exists(empty):
            os.remove(empty)
        report['first_answer'][part_id]['library_empty'] = library_first_answer(
            parts, empty, part_id, starts[part_id])
        os.remove(empty)
        report['first_answer'][part_id]['node_empty'] = node_first_answer(
            parts, empty, part_id, starts[part_id], '/catalogue_empty')
    with open(os.path.join(out, 'report.json'), 'w', encoding='utf-8') as stream:
        json.dump(report, stream, indent=1)
    print(json.dumps(report, indent=1))


if __name__ == '__main__':
    main()
