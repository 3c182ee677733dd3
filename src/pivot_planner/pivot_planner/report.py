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

"""JSON documents and text tables of planner results (ROS-free)."""

import math

import numpy as np

__all__ = ['part_json', 'poses_json', 'matrix_json', 'plan_json', 'matrix_table', 'poses_table',
           'capture_table', 'symmetry_json', 'symmetry_text']


def _vector(values):
    return [float(v) for v in np.asarray(values).reshape(-1)]


def part_json(part):
    return {'file': part.source, 'n_vertices': part.n_vertices, 'n_faces': part.n_faces,
            'n_triangles': part.n_triangles, 'volume': part.volume, 'com': _vector(part.com),
            'star_shaped': part.star_shaped, 'com_inside_part': part.com_inside_part,
            'warnings': list(part.warnings)}


def poses_json(part, poses, regions=None, classes=None):
    """
    Return the stable poses as JSON.

    With capture ``regions`` also each pose's drop probability and barrier, with symmetry
    ``classes`` (PoseClasses) its class, yaw fold and whether its yaw is free.
    """
    document = [{'id': pose.id, 'normal': _vector(pose.normal), 'com_height': pose.com_height,
                 'margin': pose.margin, 'polygon': [_vector(p) for p in pose.polygon]}
                for pose in poses]
    if classes is not None:
        for entry, class_id in zip(document, classes.class_of):
            entry.update({'class': class_id, 'yaw_fold': classes.yaw_folds[class_id],
                          'yaw_free': classes.yaw_free[class_id]})
    if regions is not None:
        gauss = regions.gauss
        probability = gauss.probabilities()
        transient = set(gauss.transient)
        for entry, p, barrier, depth, onto in zip(document, probability, regions.barriers,
                                                  regions.well_depths(), gauss.rolls_into):
            entry['probability'] = float(p)
            entry['barrier'] = _finite(float(barrier))
            # A transient pose: a well shallower than transient_depth x bounding radius;
            # its probability is 0, given to rolls_into, and it is never planned into.
            entry['well_depth'] = _finite(float(depth))
            entry['transient'] = entry['id'] in transient
            entry['rolls_into'] = int(onto)
    return document


def transient_line(gauss):
    """One line: which poses are transient and where they roll."""
    transient = gauss.transient
    if not transient:
        return (f'no transient pose (none in a well shallower than {gauss.transient_depth:g} '
                f'x the bounding radius {gauss.bounding_radius:.4g})')
    onto = sorted(set(int(gauss.rolls_into[p]) for p in transient))
    return (f'{len(transient)} transient poses (wells shallower than {gauss.transient_depth:g} '
            f'x the bounding radius {gauss.bounding_radius:.4g}), rolling into pose(s) '
            f'{", ".join(map(str, onto))}: {_ids(transient)}')


def _ids(ids, shown=12):
    text = ', '.join(map(str, ids[:shown]))
    return text + (f', ... ({len(ids)})' if len(ids) > shown else '')


def _finite(value):
    return None if value is None or not math.isfinite(value) else float(value)


def transition_json(item, mu, with_capture=False):
    """One arc; ``with_capture`` adds its capturing grasp (null when it has none)."""
    grasp = item.grasp
    intervals = [] if item.family is None else [
        {'lambda': [i.lambda_min, i.lambda_max], 'required_mu': _finite(i.required_mu),
         'faces': [i.face_positive, i.face_negative]} for i in item.family.intervals]
    return {'from': item.from_id, 'to': item.to_id, 'feasible': item.feasible(mu),
            'required_mu': _finite(grasp.required_mu) if grasp is not None else None,
            'grasp': None if grasp is None else {
                'p1': _vector(grasp.contact_positive), 'p2': _vector(grasp.contact_negative),
                'axis': _vector(grasp.axis), 'lambda': grasp.hang_distance,
                'lambda_interval': [grasp.interval.lambda_min, grasp.interval.lambda_max]},
            'intervals': intervals,
            **({} if not with_capture else {
                'uses_capture': item.use_capture,
                'capture_grasp': None if item.capture is None else capture_json(item.capture)})}


def capture_json(capture):
    grasp = capture.grasp
    return {'p1': _vector(grasp.contact_positive), 'p2': _vector(grasp.contact_negative),
            'axis': _vector(grasp.axis), 'lambda': grasp.hang_distance,
            'q': _vector(grasp.configuration), 'required_mu': _finite(grasp.required_mu),
            'depth': capture.depth}


def matrix_json(matrix, lengths=None, regions=None):
    document = {
        'schema': 'pivot_planner/matrix/1',
        'units': 'mesh file units',
        'part': part_json(matrix.part),
        'mu': matrix.mu,
        'stable_poses': poses_json(matrix.part, matrix.poses, regions),
        'transitions': [transition_json(item, matrix.mu, regions is not None)
                        for row in matrix.transitions
                        for item in row if item is not None],
        'timing_s': matrix.seconds,
    }
    if lengths is not None:
        document['plan_lengths'] = [[None if v < 0 else int(v) for v in row] for row in lengths]
    return document


def plan_json(part, plan, mu, start, goal, with_capture=False):
    return {
        'schema': 'pivot_planner/path/1', 'units': 'mesh file units', 'part': part_json(part),
        'capturing_steps': 0 if plan is None else sum(s.use_capture for s in plan.steps),
        'mu': mu, 'from': start, 'to': goal, 'reachable': plan is not None,
        'poses': None if plan is None else list(plan.poses),
        'worst_required_mu': None if plan is None else plan.worst_required_mu,
        'steps': [] if plan is None else [transition_json(step, mu, with_capture)
                                          for step in plan.steps],
    }


def poses_table(poses, classes=None):
    """One line per stable pose; with symmetry ``classes`` also its class."""
    lines = [f'{"id":>3}  {"normal":>26}  {"com_height":>11}  {"margin":>9}  vertices'
             + ('  class' if classes is not None else '')]
    for index, pose in enumerate(poses):
        normal = ' '.join(f'{v:8.4f}' for v in pose.normal)
        vertices = f'{len(pose.polygon)}' if classes is None else \
            f'{len(pose.polygon):>8}  {classes.class_of[index]:>5}'
        lines.append(f'{pose.id:>3}  {normal:>26}  {pose.com_height:11.4f}  {pose.margin:9.4f}'
                     f'  {vertices}')
    return '\n'.join(lines)


def symmetry_json(group):
    """
    Return the symmetry group (core.symmetry.SymmetryGroup) as JSON.

    Name, order, axes, its rotations as (x, y, z, w) quaternions about the COG.
    """
    document = {'name': group.name, 'order': group.order,
                'axes': [{'axis': _vector(a.axis), 'fold': a.fold, 'continuous': a.continuous}
                         for a in group.axes],
                'distance_tolerance': group.distance_tolerance,
                'rotations': [_vector(q) for q in group.rotation.as_quat()]}
    return document


def symmetry_text(group, classes):
    """Describe the group, its axes by fold (at most four directions each) and the pose classes."""
    by_fold = {}
    for axis in group.axes:
        by_fold.setdefault((axis.fold, axis.continuous), []).append(axis.axis)
    parts = []
    for (fold, continuous), axes in by_fold.items():
        shown = ', '.join(str([round(float(v), 4) + 0.0 for v in a]) for a in axes[:4])
        parts.append(f'{len(axes)} x {fold}-fold{" (continuous)" if continuous else ""} '
                     f'{shown}{", ..." if len(axes) > 4 else ""}')
    lines = [f'symmetry {group.name} (order {group.order})'
             + (': ' + '; '.join(parts) if parts else ': none')]
    lines.append(f'{len(classes.classes)} pose classes (poses a symmetry maps onto each other '
                 f'are one physical pose)')
    for index, members in enumerate(classes.classes):
        yaw = 'yaw free' if classes.yaw_free[index] else \
            f'yaw period {360.0 / classes.yaw_folds[index]:g} deg'
        lines.append(f'  class {index}: poses {" ".join(str(i) for i in members)}; {yaw}')
    return '\n'.join(lines)


def matrix_table(matrix, lengths):
    """
    Tabulate the required friction like the paper's Fig. 8, then the plan lengths.

    '-': no single grasp.
    """
    required = matrix.required_mu()
    m = matrix.m
    header = 'from\\to ' + ''.join(f'{j:>8}' for j in range(m))
    lines = [f'required friction coefficient (mu = {matrix.mu:g}; * = infeasible at mu)', header]
    for i in range(m):
        cells = []
        for j in range(m):
            value = required[i, j]
            if i == j:
                cells.append(f'{".":>8}')
            elif not np.isfinite(value):
                cells.append(f'{"-":>8}')
            else:
                mark = '' if value <= matrix.mu else '*'
                cells.append(f'{value:7.3f}{mark or " "}')
        lines.append(f'{i:>7} ' + ''.join(cells))
    lines.append('')
    lines.append('fewest pivot grasps (x = unreachable)')
    lines.append(header)
    for i in range(m):
        lines.append(f'{i:>7} ' + ''.join(f'{("x" if v < 0 else str(v)):>8}' for v in lengths[i]))
    return '\n'.join(lines)


def capture_table(poses, regions, matrix):
    """
    Tabulate per pose the probability and barrier, then the capturing grasps' friction.

    The capturing grasps' required friction next to the exact pivot grasps' ('-': none).
    """
    probability = regions.gauss.probabilities()
    lines = [f'{"id":>3}  {"probability":>11}  {"com_height":>11}  {"barrier":>11}']
    for pose, p, barrier in zip(poses, probability, regions.barriers):
        lines.append(f'{pose.id:>3}  {p:11.4f}  {pose.com_height:11.4f}  {barrier:11.4f}')
    m = matrix.m
    header = 'from\\to ' + ''.join(f'{j:>14}' for j in range(m))
    lines += ['', 'required friction: pivot / capturing grasp', header]
    for i in range(m):
        cells = []
        for j in range(m):
            item = matrix.transitions[i][j]
            if item is None:
                cells.append(f'{".":>14}')
                continue
            pivot = f'{item.grasp.required_mu:.3f}' if item.grasp is not None else '-'
            capture = f'{item.capture.required_mu:.3f}' if item.capture is not None else '-'
            cells.append(f'{pivot + " / " + capture:>14}')
        lines.append(f'{i:>7} ' + ''.join(cells))
    return '\n'.join(lines)
