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
Soak benchmark (not a test): a long stream of parts through the four-process cell.

Reports each process's resident memory after the first part and at the end, whether every
part got its one outcome, and the throughput. `python bench/bench_soak.py --parts 500`.
"""

import argparse
import os
import time

from pivot_bringup.demo import DemoRun


def resident_mb(pid):
    try:
        with open(f'/proc/{pid}/status', encoding='utf-8') as status:
            for line in status:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return float('nan')
    return float('nan')


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--parts', type=int, default=500)
    parser.add_argument('--out', default='out/soak')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    demo_args = argparse.Namespace(parts=args.parts, part_type='notched_block', target=None,
                                   seed=11, out=args.out, video=False,
                                   timeout=60.0 * args.parts, namespace='/soak')
    demo = DemoRun(demo_args)
    try:
        begin = time.monotonic()
        memory_start = None
        # Sample the memory once the first outcome is in (all nodes warmed up).
        original_run = demo.run

        def sampled_run():
            nonlocal memory_start
            import threading

            def sample():
                while memory_start is None:
                    with demo.lock:
                        ready = bool(demo.events)
                    if ready:
                        return {role: resident_mb(p.pid) for role, p in
                                demo.cell.processes.items()}
                    time.sleep(0.5)
            holder = {}
            thread = threading.Thread(target=lambda: holder.update(sample() or {}), daemon=True)
            thread.start()
            result = original_run()
            thread.join(timeout=5)
            memory_start = holder
            return result
        statistics, wall = sampled_run()
        memory_end = {role: resident_mb(p.pid) for role, p in demo.cell.processes.items()}
        code = demo.report(statistics, wall)
        lines = ['| process | RSS after the first part [MB] | RSS at the end [MB] |',
                 '|---|---:|---:|']
        for role in memory_end:
            lines.append(f'| {role} | {memory_start.get(role, float("nan")):.0f} | '
                         f'{memory_end[role]:.0f} |')
        table = '\n'.join(lines)
        print(table)
        print(f'{args.parts} parts in {time.monotonic() - begin:.0f} s of wall time; '
              f'{"every part accounted for" if code == 0 else "PARTS UNACCOUNTED"}')
        with open(os.path.join(args.out, 'soak_memory.md'), 'w', encoding='utf-8') as out:
            out.write(table + '\n')
        return code
    finally:
        demo.close()


if __name__ == '__main__':
    raise SystemExit(main())
