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
Part-set benchmark (not a test): the whole cell on part types it was not tuned on.

Writes bench/part_set.py's parts (generated families and real CAD meshes, YAMLs with only mesh,
units, mu, density and default_target_pose) to a parts directory, then for each part type:
- the planner's prediction with the cell's gripper: stable poses, drop probability of the
  starts from which the target can be reached, and the planning time;
- a run of the four-process cell (pivot-feeder-demo's DemoRun with --parts-dir) feeding
  --parts parts: fed / recirculated by reason / failed / unaccounted, grasps per part and parts
  per minute of sim time.
Prints a markdown table (and writes it with --report); the held-out parts are marked.

    python bench/bench_part_set.py --parts 12 [--only ring,coupling] [--report out.md]
"""

import argparse
from collections import Counter
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from part_set import HELD_OUT, part_names, write_part_set  # noqa: E402

from pivot_msgs.msg import FeederEvent  # noqa: E402


def _reason_kind(message):
    """
    Return a recirculation reason without its numbers and ids, for counting.

    'N failed attempts; last: WHY' keeps the kind of the last failure.
    """
    if ' failed attempts; last: ' in message:
        last = message.split('; last: ', 1)[1]
        return f'failed attempts, last: {_reason_kind(last)}'
    kind = message.split(':')[0]
    if kind.startswith('expected pose'):
        return 'set down on another pose'
    if kind.startswith('in the target pose but') and 'off the target yaw' in kind:
        return 'off the target yaw'
    if kind.startswith('part ') and 'open jaws' in kind:
        return 'a neighbour in the jaws\' way'
    return kind


def run_cell(part_type, parts_dir, parts, seed, out, namespace):
    """One DemoRun of ``parts`` parts: (events, sim-time span [s], wall [s])."""
    from pivot_bringup.demo import DemoRun, _parser
    args = _parser().parse_args([
        '--parts', str(parts), '--part-type', part_type, '--parts-dir', parts_dir,
        '--seed', str(seed), '--out', out, '--namespace', namespace,
        '--timeout', str(90.0 * parts), '--prepare-timeout', '900'])
    demo = DemoRun(args)
    try:
        begin = time.monotonic()
        demo.run()
        wall = time.monotonic() - begin
        with demo.lock:
            events = [event for _, event in demo.events.values()]
            times = [t for t, _ in demo.events.values()]
            spawned = dict(demo.spawned)
        span = (max(times) - min(spawned.values())) if times and spawned else 0.0
        return events, len(spawned), span, wall
    finally:
        demo.close()


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--parts', type=int, default=12, help='parts dropped per type')
    parser.add_argument('--only', default='', help='comma-separated part types')
    parser.add_argument('--parts-dir', default='out/bench/part_set/parts')
    parser.add_argument('--out', default='out/bench/part_set')
    parser.add_argument('--report', default=None)
    parser.add_argument('--seed', type=int, default=7)
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    only = [name for name in args.only.split(',') if name] or part_names()
    unknown = sorted(set(only) - set(part_names()))
    if unknown:
        parser.error(f'unknown part type(s) {", ".join(unknown)}')
    rows = ['| part | fed / dropped | recirculated (reasons) | failed | unaccounted | '
            'grasps per part | ppm (run) |',
            '|---|---:|---|---:|---:|---:|---:|']
    totals = Counter()
    for index, part_type in enumerate(only):
        # One directory per type: each run prepares only its own part.
        parts_dir = os.path.abspath(os.path.join(args.parts_dir, part_type))
        write_part_set(parts_dir, [part_type])
        events, dropped, span, wall = run_cell(
            part_type, parts_dir, args.parts, args.seed + index,
            os.path.join(args.out, part_type), f'/part_set_{index}')
        outcome = Counter(event.outcome for event in events)
        reasons = Counter(_reason_kind(event.reason.message) for event in events
                          if event.outcome == FeederEvent.RECIRCULATED)
        fed = outcome[FeederEvent.FED]
        grasps = sum(event.grasps for event in events) / max(len(events), 1)
        unaccounted = dropped - len(events)
        totals.update(fed=fed, dropped=dropped, unaccounted=unaccounted)
        name = f'{part_type} (held out)' if part_type in HELD_OUT else part_type
        reason_text = '; '.join(f'{count} {reason}' for reason, count in reasons.most_common())
        rows.append(f'| {name} | {fed} / {dropped} | {outcome[FeederEvent.RECIRCULATED]}'
                    f'{" (" + reason_text + ")" if reason_text else ""} | '
                    f'{outcome[FeederEvent.FAILED]} | {unaccounted} | {grasps:.2f} | '
                    f'{60.0 * fed / max(span, 1e-9):.1f} |')
        print(rows[-1], f'({wall:.0f} s wall)', flush=True)
    rows.append(f'| **all** | {totals["fed"]} / {totals["dropped"]} '
                f'({100.0 * totals["fed"] / max(totals["dropped"], 1):.0f} %) | | | '
                f'{totals["unaccounted"]} | | |')
    text = '\n'.join(rows) + '\n'
    print(text)
    if args.report:
        with open(args.report, 'w', encoding='utf-8') as stream:
            stream.write(text)


if __name__ == '__main__':
    main()
