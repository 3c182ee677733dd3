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
pivot-plan: stable poses, transition matrices and plans of a part from the command line.

PART is a mesh file (STL, OBJ, PLY, OFF) or a part definition YAML of a parts library.
Coordinates stay in the mesh file's frame and units (``--units`` scales them). Grasps are
limited by the cell's gripper (``--gripper``) with the pads the cell mounts for the part.
"""

import argparse
from dataclasses import is_dataclass, replace
import functools
import json
import os
import sys
import time

import numpy as np

from .core import (DEFAULT_TRANSIENT_DEPTH, GripperLimits, InvalidArgumentError,
                   PivotPlannerError, augmented_matrix, capture_regions, capturing_grasps,
                   gauss_map, load_part, plan_lengths, shortest_plan, stable_poses,
                   transition_matrix)
from .core.capturing_grasps import DEFAULT_RESOLUTION
from .core.gripper import (default_gripper_file, gripper_limits, read_gripper,
                           transfer_grasp_limits)
from .core.pad_choice import choose_pads, seat_scoring
from .core.part_library import load_definition_part, read_definition
from .core.symmetric_target import class_lengths
from .core.symmetry import part_symmetry, pose_classes
from .core.transfer_grasps import transfer_reachable
from .core.transition_graph import UNREACHABLE, check_mu
from .planning_service import PlannerSettings
from . import feedability_report, precompute, report


def _triple(text):
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected X,Y,Z, got {text!r}') from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f'expected three numbers X,Y,Z, got {text!r}')
    return values


def _parser():
    parser = argparse.ArgumentParser(prog='pivot-plan', description=__doc__.strip().split('\n')[0])
    commands = parser.add_subparsers(dest='command', required=True)

    def common(sub):
        sub.add_argument('part', help='mesh file or part definition YAML')
        sub.add_argument('--com', type=_triple, help='centre of gravity X,Y,Z (mesh units)')
        sub.add_argument('--units', type=float, default=1.0,
                         help='scale applied to the mesh coordinates (default 1)')
        sub.add_argument('--min-margin', type=float, default=None,
                         help='drop stable poses with a smaller stability margin')
        sub.add_argument('--transient-depth', type=float, default=DEFAULT_TRANSIENT_DEPTH,
                         help='poses whose energy well is shallower than this fraction of '
                              'the bounding radius are transient: they roll on (default '
                              f'{DEFAULT_TRANSIENT_DEPTH:g}; 0: none)')
        sub.add_argument('--json', metavar='FILE', help='write the result as JSON')

    def gripper(sub):
        sub.add_argument('--mu', type=float, required=True, help='static friction coefficient')
        sub.add_argument('--max-opening', type=float, help='largest jaw opening')
        sub.add_argument('--fingertip-radius', type=float,
                         help='least distance of a contact from its face edges')
        sub.add_argument('--min-axis-height', type=float,
                         help='least height of the grasp axis above the table')
        sub.add_argument('--min-hang-distance', type=float,
                         help='least distance of the COG below the grasp axis')
        sub.add_argument('--min-start-lever', type=float,
                         help='for a turn of more than 90 deg, least lever of gravity about '
                              'the axis at the start, lambda sin(turn)')
        sub.add_argument('--gripper', metavar='FILE',
                         help="gripper description YAML whose pads, jaw opening and pivot "
                              "bearing limit the grasps (default: the cell's); 'none': the "
                              "paper's ideal point fingers. The limit options above override "
                              "its limits")
        sub.add_argument('--pads', help="pads of the gripper's set to mount (default: the "
                                        "part definition's, else the best for the part, as "
                                        "the cell picks them)")
        sub.add_argument('--length-unit', type=float, metavar='METRES',
                         help="metres per unit of a mesh file's coordinates (after --units), "
                              "for the gripper's limits; without it a mesh file is planned "
                              "with ideal point fingers (a part definition gives its units)")

    def capture(sub, flag):
        if flag:
            sub.add_argument('--capture', action='store_true',
                             help='add capturing pivot grasps (paper Sec. VI)')
        sub.add_argument('--resolution', type=float, default=float(np.degrees(DEFAULT_RESOLUTION)),
                         help='capturing grasps: sampling resolution of q [deg] (default 4)')

    poses = commands.add_parser('poses', help='list the stable poses')
    common(poses)
    poses.add_argument('--figure', metavar='FILE.png', help='draw the stable poses')
    matrix = commands.add_parser('matrix', help='the m x m transition matrix')
    common(matrix)
    gripper(matrix)
    matrix.add_argument('--figure', metavar='FILE.png', help='draw the matrix like Fig. 8')
    capture(matrix, True)
    path = commands.add_parser('path', help='the shortest plan between two stable poses')
    common(path)
    gripper(path)
    capture(path, True)
    regions = commands.add_parser(
        'capture', help='pose probabilities, capture regions and capturing pivot grasps')
    common(regions)
    gripper(regions)
    capture(regions, False)
    regions.add_argument('--figure', metavar='FILE.png',
                         help='draw basins and capture regions like Fig. 10')
    path.add_argument('--from', dest='start', type=int, required=True)
    path.add_argument('--to', dest='goal', type=int, required=True)
    feedability_report.add_parser(commands, common)
    precompute.add_parser(commands)
    return parser


def _load(args):
    args.definition = None
    if args.part.endswith(('.yaml', '.yml')):
        definition = read_definition(args.part, os.path.dirname(os.path.abspath(args.part)))
        args.definition = definition
        part = load_definition_part(definition)
        margin = definition.min_margin if args.min_margin is None else args.min_margin
        if args.com is not None:
            part = load_part(definition.mesh_file, com=args.com)
    else:
        part = load_part(args.part, scale=args.units, com=args.com)
        margin = args.min_margin or 0.0
    for warning in part.warnings:
        print(f'pivot-plan: warning: {warning}', file=sys.stderr)
    return part, stable_poses(part, min_margin=margin)


def _limits(args, part, poses, mu, symmetry):
    """
    Return the grasp limits in the part's units, one line saying where they come from, its JSON.

    The limits are the gripper's with the pads the cell mounts for the part, overridden by the
    limit flags. ``symmetry()``: the part's group (computed once, when first asked).
    """
    flags = GripperLimits(max_opening=args.max_opening, fingertip_radius=args.fingertip_radius,
                          min_axis_height=args.min_axis_height,
                          min_hang_distance=args.min_hang_distance,
                          min_start_lever=args.min_start_lever)
    given = {name: value for name, value in vars(flags).items() if value is not None}
    definition = args.definition
    if ideal_fingers(args):
        why = 'as asked' if args.gripper == 'none' else \
            'a mesh file has no length unit: give --length-unit or a part definition'
        return flags, f'gripper: none, ideal point fingers ({why})', None
    unit = definition.units if definition is not None else args.length_unit
    path = args.gripper or default_gripper_file()
    gripper = read_gripper(path)

    def limits_of(mounted):
        return replace(gripper_limits(mounted, unit), **given)

    named = args.pads or (definition.pads if definition is not None else None)
    if named is not None:
        choice = choose_pads(gripper, (), None, 0, named=named, named_by=(
            'command line' if args.pads else 'part definition'))
    elif definition is None:
        choice = choose_pads(gripper, (), None, 0, named=gripper.mounted,
                             named_by='gripper description (a mesh file has no target pose)')
    else:
        choice = choose_pads(gripper, *_pad_prediction(part, poses, mu, unit,
                                                       definition.default_target_pose,
                                                       limits_of, args.transient_depth,
                                                       symmetry()),
                             score_seated=seat_scoring(part))
    limits = limits_of(gripper.with_pads(choice.pad))
    line = (f'gripper {gripper.name} ({path}): {choice.describe()}; limits in part units: '
            + ', '.join(f'{name} {value:g}' for name, value in vars(limits).items()
                        if isinstance(value, (int, float)) and not isinstance(value, bool)))
    return limits, line, {'file': os.path.abspath(path), 'pads': choice.pad,
                          'limits_part_units': {k: vars(v) if is_dataclass(v) else v
                                                for k, v in vars(limits).items()}}


def ideal_fingers(args) -> bool:
    """
    Tell whether the gripper options plan with the paper's ideal point fingers.

    They do with --gripper none, or a mesh file without --length-unit; refuses options that
    contradict each other.
    """
    definition = args.definition
    if definition is not None and args.length_unit is not None:
        raise InvalidArgumentError('--length-unit is for a mesh file: the part definition '
                                   f'gives its units ({definition.units:g} m)')
    if args.gripper == 'none' or (definition is None and args.length_unit is None):
        if args.gripper not in (None, 'none') or args.pads:
            raise InvalidArgumentError('--gripper and --pads on a mesh file need --length-unit '
                                       '(metres per unit of its coordinates)')
        return True
    return False


def _pad_prediction(part, poses, mu, unit, target, limits_of, transient_depth, group):
    """
    Return choose_pads' inputs as the cell's planner predicts them.

    Drop probabilities (a transient pose's given to the pose it rolls into, ``transient_depth``
    as gauss_map's) and, per pads, the fewest pivot grasps to the target's pose class
    (core.symmetry), avoiding poses in shallow wells where it can.
    """
    if not 0 <= target < len(poses):
        raise InvalidArgumentError(f'default_target_pose {target} is not one of the part\'s '
                                   f'stable poses 0..{len(poses) - 1}')
    gauss = gauss_map(part, poses, transient_depth=transient_depth)
    depths = capture_regions(gauss).well_depths()
    shallow = set(np.flatnonzero(depths < PlannerSettings.min_well_depth / unit).tolist())

    classes = pose_classes(group, poses)

    # As the cell's planner: no pivot arc into a transient pose (a part does not rest there).
    transient = frozenset(int(i) for i in gauss.transient)

    def lengths_for(mounted):
        matrix = transition_matrix(part, poses, mu, limits=limits_of(mounted),
                                   skip_goals=transient)
        avoiding = class_lengths(plan_lengths(matrix, avoid=shallow), classes)
        lengths = np.where(avoiding != UNREACHABLE, avoiding,
                           class_lengths(plan_lengths(matrix), classes))[:, target]
        # A part already in the target class still needs a transfer grasp to the output.
        return transfer_reachable(part, poses, lengths, mu, transfer_grasp_limits(mounted, unit),
                                  classes)

    return gauss.probabilities(), lengths_for, PlannerSettings.pad_choice_steps


def _check_figure(path):
    """Refuse, before any work, a figure file of a format matplotlib cannot write."""
    if path is None:
        return
    extension = os.path.splitext(path)[1].lower().lstrip('.')
    from matplotlib.backend_bases import FigureCanvasBase
    formats = FigureCanvasBase.get_supported_filetypes()
    if extension and extension not in formats:
        raise InvalidArgumentError(f'--figure {path!r}: unsupported image format '
                                   f'{extension!r}; expected one of {", ".join(sorted(formats))}')


def _write(path, document, gripper=None):
    if gripper is not None:
        document['gripper'] = gripper
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(document, stream, indent=1)


def run(argv=None):
    args = _parser().parse_args(argv)
    if args.command == 'precompute':
        return precompute.run(args)
    _check_figure(getattr(args, 'figure', None))
    begin = time.perf_counter()
    part, poses = _load(args)
    print(f'{part.source}: {part.n_vertices} vertices, {part.n_faces} faces '
          f'({part.n_triangles} triangles), volume {part.volume:.6g}, COG '
          f'{[round(float(v), 6) for v in part.com]} (mesh units)')
    print(f'{len(poses)} stable poses'
          f'{"; star-shaped about the COG" if part.star_shaped else ""}')
    if args.command == 'feedability':
        return feedability_report.run(args, part, poses)
    if args.command == 'poses':
        group = part_symmetry(part)
        classes = pose_classes(group, poses)
        print(report.poses_table(poses, classes))
        print(report.symmetry_text(group, classes))
        regions = capture_regions(gauss_map(part, poses, transient_depth=args.transient_depth))
        print(report.transient_line(regions.gauss))
        if args.json:
            _write(args.json, {'schema': 'pivot_planner/poses/1', 'units': 'mesh file units',
                               'part': report.part_json(part),
                               'stable_poses': report.poses_json(part, poses, regions,
                                                                 classes=classes),
                               'transient_depth': args.transient_depth,
                               'symmetry': report.symmetry_json(group),
                               'pose_classes': [list(c) for c in classes.classes],
                               'timing_s': time.perf_counter() - begin})
        if args.figure:
            from .viz import draw_poses
            draw_poses(part, poses, args.figure)
        return 0
    mu = check_mu(args.mu)
    symmetry = functools.cache(lambda: part_symmetry(part))    # the pads' and the captures'
    limits, gripper_line, gripper_json = _limits(args, part, poses, mu, symmetry)
    print(gripper_line)
    regions = None
    if args.command == 'capture' or args.capture:
        started = time.perf_counter()
        gauss = gauss_map(part, poses, transient_depth=args.transient_depth)
        regions = capture_regions(gauss)
        print(f'pose probabilities and capture regions in '
              f'{(time.perf_counter() - started) * 1000:.1f} ms')
    # The capture command plans as the cell's planner does: no arc into a transient pose (a
    # part does not rest there); the matrix command and plans show the complete matrix.
    skip = frozenset(int(i) for i in regions.gauss.transient) \
        if args.command == 'capture' else frozenset()
    matrix = transition_matrix(part, poses, mu, limits=limits, skip_goals=skip)
    if regions is not None:
        started = time.perf_counter()
        captures = capturing_grasps(part, poses, regions, limits=limits,
                                    resolution=np.radians(args.resolution),
                                    symmetry=symmetry())
        print(f'capturing grasps at {args.resolution:g} deg resolution in '
              f'{time.perf_counter() - started:.2f} s')
        matrix = augmented_matrix(matrix, captures)
    lengths = plan_lengths(matrix)
    if args.command == 'capture':
        print(report.capture_table(poses, regions, matrix))
        if args.json:
            document = report.matrix_json(matrix, lengths, regions)
            document['schema'] = 'pivot_planner/capture/1'
            _write(args.json, document, gripper_json)
        if args.figure:
            from .viz import draw_capture_regions
            draw_capture_regions(regions.gauss, regions, args.figure)
        return 0
    if args.command == 'matrix':
        print(report.matrix_table(matrix, lengths))
        print(f'computed in {matrix.seconds * 1000:.1f} ms')
        if args.json:
            _write(args.json, report.matrix_json(matrix, lengths, regions), gripper_json)
        if args.figure:
            from .viz import draw_matrix, draw_poses
            draw_matrix(matrix, args.figure)
            root, extension = os.path.splitext(args.figure)
            draw_poses(part, poses, f'{root}_poses{extension or ".png"}')
        return 0
    plan = shortest_plan(matrix, args.start, args.goal)
    if plan is None:
        print(f'no plan from pose {args.start} to pose {args.goal} at mu = {mu:g}')
    else:
        captured = sum(step.use_capture for step in plan.steps)
        print(f'plan {" -> ".join(str(p) for p in plan.poses)}: {len(plan.steps)} grasps '
              f'({captured} capturing), worst required mu {plan.worst_required_mu:.4f}')
        for index, step in enumerate(plan.steps):
            g = step.step_grasp
            kind = 'capturing, q ' + str([round(float(v), 4) for v in g.configuration]) \
                if step.use_capture else 'pivot'
            print(f'  step {index}: {step.from_id} -> {step.to_id}  {kind}  required mu '
                  f'{g.required_mu:.4f}  lambda {g.hang_distance:.4g}  p1 '
                  f'{[round(float(v), 4) for v in g.contact_positive]}  p2 '
                  f'{[round(float(v), 4) for v in g.contact_negative]}')
    if args.json:
        _write(args.json, report.plan_json(part, plan, mu, args.start, args.goal,
                                           regions is not None), gripper_json)
    return 0 if plan is not None else 1


def main(argv=None):
    """Console entry point: bad input gets one line on stderr and exit code 2."""
    try:
        return run(argv)
    except PivotPlannerError as error:
        print(f'pivot-plan: error: {error}', file=sys.stderr)
        return 2
    except OSError as error:
        print(f'pivot-plan: error: {error}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
