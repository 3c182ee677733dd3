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
Throughput benchmark (not a test): predicted from the geometry against measured in the cell.

For each sample part a stream of parts runs through the four-process cell (pivot-feeder-demo's
DemoRun). Each part gets grasp cycles: one per pivot grasp of its plan, the last of which sets
it down at the output, or one transfer (pick and place) when it already rests in the target
pose, plus any repeated after a failure. The executor's state (executor_state: active part,
phase) gives each part's arm time, from the moment the executor takes it on to its outcome,
and the time spent in each phase. A least-squares fit of arm time against grasp cycles gives
the time per part outside the cycles (T0: seeing the part at rest, planning) and per cycle
(T_c).

The prediction uses only the geometry and those two cycle times: the exact drop probability
P(s) of each stable pose, the fewest pivot grasps L(s) from s to the target at the part's
friction as the cell's planner plans (the cell gripper with the pads picked for the part; no
pass through a pose in a well shallower than
1 mm, where another plan exists; capturing pivot grasps where no pivot grasp holds, as the
executor asks for them; unreachable: recirculated at once), and

    cycles per fed part = sum over reachable s of P(s) max(L(s), 1) / P(reachable),
    parts per minute while busy = 60 / (T0 + T_c * cycles per fed part)
(an unreachable part costs the arm nothing: it rides on to recirculation).

The measured figures: fed parts per minute of sim time over the run (first drop to last
outcome) and while the arm is busy (fed / the sum of the parts' arm times).
"""

import argparse
from collections import Counter, defaultdict
import json
import os

import numpy as np

from pivot_bringup.demo import DemoRun
from pivot_msgs.msg import ExecutorState, FeederEvent
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.ros_support import default_parts_dir

PHASES = {getattr(ExecutorState, name): name.lower() for name in (
    'IDLE', 'WAITING_FOR_PART', 'PLANNING', 'APPROACH', 'GRASP', 'PIVOT', 'ROTATE', 'PLACE',
    'RELEASE')}


def geometry(part_type):
    """(P(s), fewest cycles L(s) to the default target or UNREACHABLE) as the node plans."""
    library = PartsLibrary(PlannerSettings(
        parts_dir=default_parts_dir(), gripper=cell_gripper()))
    target = library.part(part_type).definition.default_target_pose
    # The executor plans capturing pivot grasps too (its allow_capturing default).
    matrix = library.planning_matrix(part_type, 0.0, allow_capturing=True)
    lengths = library.plan_lengths(part_type, matrix)[:, target]
    return library.tumbling(part_type).gauss.probabilities(), lengths


def run(part_type, parts, seed, out):
    args = argparse.Namespace(parts=parts, part_type=part_type, target=None, seed=seed,
                              out=out, video=False, timeout=60.0 * parts,
                              namespace=f'/throughput_{part_type}', slip_grasps='',
                              drop_rate=0.0)
    demo = DemoRun(args)
    states = []
    demo.node.create_subscription(ExecutorState, 'executor_state', lambda state: states.append(
        (state.header.stamp.sec + 1e-9 * state.header.stamp.nanosec, state.phase,
         state.active_instance_id)), 100)
    try:
        demo.run()
        with demo.lock:
            events = [event for _, event in demo.events.values()]
            times = [t for t, _ in demo.events.values()]
            spawned = list(demo.spawned.values())
        return events, max(times) - min(spawned), states
    finally:
        demo.close()


def arm_times(states):
    """Sim time with each part active, and the time in each phase while a part is active."""
    per_part, per_phase = defaultdict(float), Counter()
    for (t0, phase, active), (t1, _, _) in zip(states, states[1:]):
        if active:
            per_part[active] += t1 - t0
            per_phase[PHASES.get(phase, str(phase))] += t1 - t0
    return per_part, per_phase


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--parts', type=int, default=20)
    parser.add_argument('--out', default='out/bench/throughput')
    parser.add_argument('--report', default=None)
    parser.add_argument('--part-types', default='notched_block,chamfered_block,motor_cover',
                        help='comma-separated sample parts (each keeps its seed)')
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rows = ['| part | fed / parts | P(reachable) | cycles per fed part: predicted | measured | '
            'T0 [s] | T_c [s] | ppm predicted (busy) | measured (busy) | measured (run) |',
            '|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|']
    phase_rows = []
    for seed, part_type in enumerate(('notched_block', 'chamfered_block', 'motor_cover')):
        if part_type not in args.part_types.split(','):
            continue
        probability, lengths = geometry(part_type)
        reachable = lengths >= 0
        cycles = np.where(reachable, np.maximum(lengths, 1), 0)
        predicted_grasps = float((probability * cycles).sum() / probability[reachable].sum())
        events, span, states = run(part_type, args.parts, 20 + seed,
                                   os.path.join(args.out, part_type))
        per_part, per_phase = arm_times(states)
        with open(os.path.join(args.out, f'{part_type}_events.json'), 'w',
                  encoding='utf-8') as stream:
            json.dump([{'instance': e.instance_id, 'outcome': int(e.outcome),
                        'grasps': int(e.grasps), 'arm_time': per_part.get(e.instance_id, 0.0),
                        'reason': e.reason.message} for e in events], stream, indent=1)
        fed = [e for e in events if e.outcome == FeederEvent.FED]
        grasps = np.array([e.grasps for e in fed], float)
        busy = np.array([per_part.get(e.instance_id, 0.0) for e in fed])
        design = np.column_stack([np.ones_like(grasps), grasps])
        (t0, tg), *_ = np.linalg.lstsq(design, busy, rcond=None)
        predicted = 60.0 / (t0 + tg * predicted_grasps)
        measured_busy = 60.0 * len(fed) / max(sum(per_part.values()), 1e-9)
        measured_run = 60.0 * len(fed) / max(span, 1e-9)
        rows.append(f'| {part_type} | {len(fed)} / {len(events)} | '
                    f'{probability[reachable].sum():.3f} | '
                    f'{predicted_grasps:.2f} | {grasps.mean():.2f} | {t0:.2f} | {tg:.2f} | '
                    f'{predicted:.1f} | {measured_busy:.1f} | {measured_run:.1f} |')
        total_grasps = sum(e.grasps for e in events)
        phase_rows.append(f'| {part_type} | ' + ' | '.join(
            f'{per_phase[name] / max(total_grasps, 1):.2f}' for name in PHASES.values()
            if name not in ('idle', 'waiting_for_part')) + ' |')
        print(rows[-1], flush=True)
    header = [name for name in PHASES.values() if name not in ('idle', 'waiting_for_part')]
    text = '\n'.join(rows) + '\n\nSim time per grasp cycle in each executor phase [s]:\n\n' + \
        '| part | ' + ' | '.join(header) + ' |\n|---|' + '---:|' * len(header) + '\n' + \
        '\n'.join(phase_rows) + '\n'
    print(text)
    if args.report:
        with open(args.report, 'w', encoding='utf-8') as stream:
            stream.write(text)


if __name__ == '__main__':
    main()
