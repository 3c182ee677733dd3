"""JSON documents and text tables of planner results (ROS-free)."""

import math

import numpy as np

__all__ = ['part_json', 'poses_json', 'matrix_json', 'plan_json', 'matrix_table', 'poses_table']


def _vector(values):
    return [float(v) for v in np.asarray(values).reshape(-1)]


def part_json(part):
    return {'file': part.source, 'n_vertices': part.n_vertices, 'n_faces': part.n_faces,
            'n_triangles': part.n_triangles, 'volume': part.volume, 'com': _vector(part.com),
            'star_shaped': part.star_shaped, 'com_inside_part': part.com_inside_part,
            'warnings': list(part.warnings)}


def poses_json(part, poses):
    return [{'id': pose.id, 'normal': _vector(pose.normal), 'com_height': pose.com_height,
             'margin': pose.margin, 'polygon': [_vector(p) for p in pose.polygon]}
            for pose in poses]


def _finite(value):
    return None if value is None or not math.isfinite(value) else float(value)


def transition_json(item, mu):
    grasp = item.grasp
    intervals = [] if item.family is None else [
        {'lambda': [i.lambda_min, i.lambda_max], 'required_mu': _finite(i.required_mu),
         'faces': [i.face_positive, i.face_negative]} for i in item.family.intervals]
    return {'from': item.from_id, 'to': item.to_id, 'feasible': item.feasible(mu),
            'required_mu': _finite(item.required_mu) if grasp is not None else None,
            'grasp': None if grasp is None else {
                'p1': _vector(grasp.contact_positive), 'p2': _vector(grasp.contact_negative),
                'axis': _vector(grasp.axis), 'lambda': grasp.hang_distance,
                'lambda_interval': [grasp.interval.lambda_min, grasp.interval.lambda_max]},
            'intervals': intervals}


def matrix_json(matrix, lengths=None):
    document = {
        'schema': 'pivot_planner/matrix/1',
        'units': 'mesh file units',
        'part': part_json(matrix.part),
        'mu': matrix.mu,
        'stable_poses': poses_json(matrix.part, matrix.poses),
        'transitions': [transition_json(item, matrix.mu) for row in matrix.transitions
                        for item in row if item is not None],
        'timing_s': matrix.seconds,
    }
    if lengths is not None:
        document['plan_lengths'] = [[None if v < 0 else int(v) for v in row] for row in lengths]
    return document


def plan_json(part, plan, mu, start, goal):
    return {
        'schema': 'pivot_planner/path/1', 'units': 'mesh file units', 'part': part_json(part),
        'mu': mu, 'from': start, 'to': goal, 'reachable': plan is not None,
        'poses': None if plan is None else list(plan.poses),
        'worst_required_mu': None if plan is None else plan.worst_required_mu,
        'steps': [] if plan is None else [transition_json(step, mu) for step in plan.steps],
    }


def poses_table(poses):
    lines = [f'{"id":>3}  {"normal":>26}  {"com_height":>11}  {"margin":>9}  vertices']
    for pose in poses:
        normal = ' '.join(f'{v:8.4f}' for v in pose.normal)
        lines.append(f'{pose.id:>3}  {normal:>26}  {pose.com_height:11.4f}  {pose.margin:9.4f}'
                     f'  {len(pose.polygon)}')
    return '\n'.join(lines)


def matrix_table(matrix, lengths):
    """Required friction like the paper's Fig. 8 ('-': no single grasp), then plan lengths."""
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
