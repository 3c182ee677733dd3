"""Throughput benchmark (not a test): predicted from the geometry against measured in the cell.

For each sample part a stream of parts runs through the four-process cell (pivot-feeder-demo's
DemoRun). Each part gets grasp cycles: one per pivot grasp of its plan, the last of which sets
it down at the output, or one transfer (pick and place) when it already rests in the target
pose, plus any repeated after a failure. From the FeederEvents (sim time from detection to
outcome, grasp cycles per part) a least-squares fit gives the time per part outside the
cycles (T0: detection, planning, waiting for rest) and per cycle (T_c).

The prediction uses only the geometry and those two cycle times: the exact drop probability
P(s) of each stable pose, the fewest pivot grasps L(s) from s to the target at the part's
friction (unreachable: recirculated at once), and

    cycles per fed part = sum over reachable s of P(s) max(L(s), 1) / P(reachable),
    parts per minute while busy = 60 / (T0 + T_c * cycles per fed part)
(an unreachable part costs the arm nothing: it rides on to recirculation).

The measured figures: fed parts per minute of sim time over the run (arrival to last outcome)
and while the arm is busy (fed / sum of the parts' detection-to-outcome times).
"""

import argparse
import json
import os

import numpy as np

from pivot_executor.demo import DemoRun
from pivot_msgs.msg import FeederEvent
from pivot_planner.core import (gauss_map, load_definition_part, plan_lengths, read_definition,
                                stable_poses, transition_matrix)
from pivot_planner.ros_support import default_parts_dir


def geometry(part_type, target):
    parts = default_parts_dir()
    definition = read_definition(os.path.join(parts, f'{part_type}.yaml'), parts)
    part = load_definition_part(definition, to_metres=True)
    poses = stable_poses(part, min_margin=definition.min_margin * definition.units)
    target = definition.default_target_pose if target is None else target
    probability = gauss_map(part, poses).probabilities()
    lengths = plan_lengths(transition_matrix(part, poses, definition.mu))[:, target]
    return probability, lengths, target


def run(part_type, parts, seed, out):
    args = argparse.Namespace(parts=parts, part_type=part_type, target=None, seed=seed,
                              out=out, video=False, timeout=60.0 * parts,
                              namespace=f'/throughput_{part_type}', slip_grasps='',
                              drop_rate=0.0)
    demo = DemoRun(args)
    try:
        demo.run()
        with demo.lock:
            events = [event for _, event in demo.events.values()]
            times = [t for t, _ in demo.events.values()]
            spawned = list(demo.spawned.values())
        return events, max(times) - min(spawned)
    finally:
        demo.close()


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--parts', type=int, default=20)
    parser.add_argument('--out', default='out/bench/throughput')
    parser.add_argument('--report', default=None)
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rows = ['| part | P(reachable) | cycles per fed part: predicted | measured | T0 [s] | '
            'T_c [s] | ppm predicted (busy) | measured (busy) | measured (run) |',
            '|---|---:|---:|---:|---:|---:|---:|---:|---:|']
    for seed, part_type in enumerate(('notched_block', 'chamfered_block', 'motor_cover')):
        probability, lengths, _ = geometry(part_type, None)
        reachable = lengths >= 0
        cycles = np.where(reachable, np.maximum(lengths, 1), 0)
        predicted_grasps = float((probability * cycles).sum() / probability[reachable].sum())
        events, span = run(part_type, args.parts, 20 + seed, os.path.join(args.out, part_type))
        with open(os.path.join(args.out, f'{part_type}_events.json'), 'w',
                  encoding='utf-8') as stream:
            json.dump([{'instance': e.instance_id, 'outcome': int(e.outcome),
                        'grasps': int(e.grasps), 'duration': e.duration,
                        'reason': e.reason.message} for e in events], stream, indent=1)
        fed = [e for e in events if e.outcome == FeederEvent.FED]
        grasps = np.array([e.grasps for e in fed], float)
        durations = np.array([e.duration for e in fed], float)
        design = np.column_stack([np.ones_like(grasps), grasps])
        (t0, tg), *_ = np.linalg.lstsq(design, durations, rcond=None)
        predicted = 60.0 / (t0 + tg * predicted_grasps)
        measured_busy = 60.0 * len(fed) / max(sum(e.duration for e in events), 1e-9)
        measured_run = 60.0 * len(fed) / max(span, 1e-9)
        rows.append(f'| {part_type} | {probability[reachable].sum():.3f} | '
                    f'{predicted_grasps:.2f} | {grasps.mean():.2f} | {t0:.2f} | {tg:.2f} | '
                    f'{predicted:.1f} | {measured_busy:.1f} | {measured_run:.1f} |')
        print(rows[-1], flush=True)
    text = '\n'.join(rows) + '\n'
    print(text)
    if args.report:
        with open(args.report, 'w', encoding='utf-8') as stream:
            stream.write(text)


if __name__ == '__main__':
    main()
