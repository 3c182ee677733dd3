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
``pivot-plan feedability``: the feedability report of a part.

The report (core.feedability) as a table, JSON and a one-page figure, with the gripper's
pads scored for the target class.
"""

from functools import partial
import json
import os
import time

import numpy as np

from .core import (GripperLimits, InvalidArgumentError, capture_regions, capturing_grasps,
                   gauss_map)
from .core.feedability import feedability, pad_scores
from .core.gripper import (default_gripper_file, gripper_limits, read_gripper,
                           transfer_grasp_limits)
from .core.pad_choice import PadChoice
from .core.symmetry import part_symmetry, pose_classes
from .core.transition_graph import check_mu
from .planning_service import PlannerSettings
from . import report

__all__ = ['add_parser', 'run', 'feedability_table', 'draw_feedability']


def add_parser(commands, common):
    """Add the ``feedability`` subcommand; ``common`` adds the part options every command has."""
    sub = commands.add_parser('feedability', help='per start class: drop probability, grasps '
                              'to the target class, what blocks it; fraction fed and ppm')
    common(sub)
    sub.add_argument('--target', type=int, metavar='CLASS',
                     help="target pose class (pivot-plan poses lists them; default: the part "
                          "definition's default_target_pose's class, class 0 for a mesh file)")
    sub.add_argument('--mu', type=float, help="static friction (default: the part "
                                              "definition's mu)")
    sub.add_argument('--gripper', metavar='FILE',
                     help="gripper description YAML (default: the cell's); 'none': ideal "
                          "point fingers")
    sub.add_argument('--pads', help="pads of the gripper's set to mount (default: the part "
                                    "definition's, else the best for the target class)")
    sub.add_argument('--length-unit', type=float, metavar='METRES',
                     help="metres per unit of a mesh file's coordinates, for the gripper's "
                          "limits (without it a mesh file gets ideal point fingers)")
    sub.add_argument('--capture', action='store_true',
                     help='plan with capturing pivot grasps where no pivot grasp holds, as the '
                          'cell does (seconds per gripper setting tried)')
    sub.add_argument('--figure', metavar='FILE.png',
                     help='draw drop probability per start class coloured by grasps needed')
    return sub


def _gripper(args, part, poses, probabilities, classes, target, mu, transient, shallow_of):
    """
    Return the gripper's side of the report.

    (limits in part units, PadChoice or None, the JSON of the gripper, shallow poses, the
    transfer grasps' limits or None).
    """
    from .cli import ideal_fingers
    definition = args.definition
    if ideal_fingers(args):
        return GripperLimits(), None, None, shallow_of(None), None
    unit = definition.units if definition is not None else args.length_unit
    path = args.gripper or default_gripper_file()
    gripper = read_gripper(path)
    shallow = shallow_of(unit)

    def limits_of(mounted):
        return gripper_limits(mounted, unit)

    def transfer_limits_of(mounted):
        return transfer_grasp_limits(mounted, unit)

    scored = pad_scores(gripper, limits_of, part, poses, probabilities, classes, target, mu,
                        PlannerSettings.pad_choice_steps, transient, shallow,
                        transfer_limits_of=transfer_limits_of)
    named = args.pads or (definition.pads if definition is not None else None)
    choice = scored if named is None else PadChoice(
        gripper.pad(named).name, 'command line' if args.pads else 'part definition',
        scored.scores)
    mounted = gripper.with_pads(choice.pad)
    return limits_of(mounted), choice, {'file': os.path.abspath(path), 'pads': choice.pad,
                                        'best_pads': scored.pad}, shallow, \
        transfer_limits_of(mounted)


def run(args, part, poses) -> int:
    """Print the report; write --json and --figure. Exit code 0."""
    begin = time.perf_counter()
    definition = args.definition
    if args.mu is None and definition is None:
        raise InvalidArgumentError('--mu is needed for a mesh file (a part definition gives '
                                   'its mu)')
    mu = check_mu(args.mu if args.mu is not None else definition.mu)
    gauss = gauss_map(part, poses, transient_depth=args.transient_depth)
    probabilities = gauss.probabilities()
    group = part_symmetry(part)
    classes = pose_classes(group, poses)
    if args.target is not None:
        target = args.target
        if not 0 <= target < len(classes.classes):
            raise InvalidArgumentError(
                f'--target {target} is not a pose class: the part has {len(classes.classes)} '
                f'classes 0..{len(classes.classes) - 1} ({report_classes(classes)})')
    elif definition is not None:
        if not 0 <= definition.default_target_pose < len(poses):
            raise InvalidArgumentError(f'default_target_pose {definition.default_target_pose} '
                                       f'is not one of the stable poses 0..{len(poses) - 1}')
        target = classes.class_of[definition.default_target_pose]
    else:
        target = 0
    regions = capture_regions(gauss)
    depths = regions.well_depths()

    def shallow_of(unit):
        if unit is None:
            return frozenset()
        limit = PlannerSettings.min_well_depth / unit
        return frozenset(int(i) for i in np.flatnonzero(depths < limit))

    limits, pads, gripper_json, shallow, transfer_limits = _gripper(
        args, part, poses, probabilities, classes, target, mu, gauss.transient, shallow_of)
    captures, captures_for = None, None
    if args.capture:
        # (limits): one lattice search per class of start poses
        captures_for = partial(capturing_grasps, part, poses, regions, symmetry=group)
        captures = captures_for(limits)
    result = feedability(part, poses, probabilities, classes, target, mu, limits,
                         gauss.transient, gauss.rolls_into, shallow, pads=pads,
                         captures=captures, captures_for=captures_for,
                         transfer_limits=transfer_limits)
    if pads is not None:
        print(f'gripper {gripper_json["file"]}: {pads.describe()}; best for class {target}: '
              f'{gripper_json["best_pads"]}')
    print('limits in part units: ' + (', '.join(
        f'{k} {v:g}' for k, v in vars(limits).items()
        if isinstance(v, (int, float)) and not isinstance(v, bool)) or
        'none (ideal point fingers)'))
    print(feedability_table(result))
    print(result.summary())
    if args.json:
        document = {'schema': 'pivot_planner/feedability/1', 'units': 'mesh file units',
                    'capturing_grasps': bool(args.capture),
                    'part': report.part_json(part), 'transient_depth': args.transient_depth,
                    'feedability': result.to_json(), 'summary': result.summary(),
                    'timing_s': time.perf_counter() - begin}
        if gripper_json is not None:
            document['gripper'] = gripper_json
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(document, stream, indent=1)
    if args.figure:
        draw_feedability(result, args.figure, title=os.path.basename(part.source))
    return 0


def report_classes(classes) -> str:
    return '; '.join(f'{i}: poses {",".join(map(str, c))}' for i, c in enumerate(classes.classes))


def feedability_table(result) -> str:
    """Return the per start class table."""
    lines = [f'target class {result.target_class} (poses '
             f'{",".join(map(str, result.target_poses))}), mu {result.mu:g}',
             f'{"class":>5}  {"poses":<14} {"P(drop)":>8}  {"grasps":>6}  {"worst mu":>8}  '
             f'{"plan":<20} blocked by']
    for c in result.classes:
        poses = ','.join(map(str, c.poses))
        if c.transient:
            grasps, worst, plan = '-', '-', f'rolls into {c.rolls_into}'
        elif c.reachable:
            grasps, worst, plan = str(c.grasps), f'{c.bottleneck_mu:.3f}', \
                ' -> '.join(map(str, c.plan))
        else:
            grasps, worst, plan = 'none', '-', ''
        lines.append(f'{c.class_id:>5}  {poses[:14]:<14} {c.probability:>8.4f}  {grasps:>6}  '
                     f'{worst:>8}  {plan[:20]:<20} {c.block_reason}')
    model = result.cycle_model
    lines.append(f'fraction fed {result.fraction_fed:.4f}; cycles per fed part '
                 f'{result.cycles_per_fed_part:.3f}; parts per minute '
                 f'{result.parts_per_minute:.1f} = 60 / (T0 {model.t0:g} s + Tc {model.tc:g} s '
                 f'x cycles) [{model.source}]')
    return '\n'.join(lines)


def draw_feedability(result, path: str, title: str = ''):
    """
    Draw one page: the drop probability per start class, coloured by the grasps it needs.

    Grey and hatched with the blocking limit where unreachable.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    starts = result.classes
    reach = [c.grasps for c in starts if c.reachable]
    most = max(reach, default=0)
    cmap = plt.get_cmap('viridis', most + 1)
    figure, axes = plt.subplots(figsize=(8.27, 5.8))
    handles = {}
    for index, c in enumerate(starts):
        if c.reachable:
            colour, hatch, label = cmap(c.grasps), None, f'{c.grasps} grasps'
        else:
            colour, hatch = '0.8', '//'
            label = 'transient (rolls on)' if c.transient else f'blocked: {c.blocked_by}'
        axes.bar(index, c.probability, color=colour, hatch=hatch, edgecolor='k')
        handles.setdefault(label, Patch(facecolor=colour, hatch=hatch, edgecolor='k',
                                        label=label))
        text = str(c.grasps) if c.reachable else ('t' if c.transient else 'x')
        axes.text(index, c.probability, text, ha='center', va='bottom')
    axes.set_xticks(range(len(starts)))
    axes.set_xticklabels([f'{c.class_id}\n({",".join(map(str, c.poses[:4]))}'
                          f'{"..." if len(c.poses) > 4 else ""})' for c in starts],
                         fontsize=8)
    axes.set_xlabel('start class (poses)')
    axes.set_ylabel('drop probability')
    axes.legend(handles=list(handles.values()), fontsize=8)
    axes.set_title(f'{title}: to class {result.target_class} at mu {result.mu:g}: '
                   f'{100 * result.fraction_fed:.1f} % fed, {result.parts_per_minute:.1f} '
                   f'parts/min predicted', fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
