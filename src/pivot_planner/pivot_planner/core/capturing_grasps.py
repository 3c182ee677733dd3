"""Capturing pivot grasps (paper Sec. VI): pivot into the capture region of the goal pose.

A capturing grasp from start pose s to goal pose f uses an axis a orthogonal to s through the
point c - lambda q, with q in C(f): lifted, the part hangs in configuration q; lowered until it
first touches the table and released, it tumbles to f. Among all such grasps (the faces hit
from +-infinity along the axis, so accessibility holds for non-convex parts too) the optimal
one maximises O = min(|a . n_i|, |a . n_j|) (Eq. 5), i.e. minimises the required friction.

Completeness (resolution-complete): for each start pose the configurations q are sampled on a
spherical Fibonacci lattice whose points lie within ``resolution`` of every point of the sphere
(spacing about ``resolution``); for each sample the grasp line family over lambda is solved
exactly (grasp_plane.grasp_family). So every capturing transition whose feasible set of
configurations contains a spherical cap of angular radius ``resolution`` is found. The best
sample is then refined: exactly, on the great circles q . a = 0 of the candidate axis
directions of Eqs. 6 and 7 for the optimum's two faces (where an interior optimum lies), and
locally by a shrinking pattern search in q down to 1e-6 rad (optima on the boundary of the
valid set). Ties in friction go to the configuration deepest below the barrier u*(f).
"""

from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from .capture_regions import CaptureRegions
from .errors import InvalidArgumentError
from .grasp_plane import NO_LIMITS, Grasp, GripperLimits, grasp_family
from .part_model import PartModel
from .stable_poses import StablePose, cross3
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['CaptureGrasp', 'capturing_grasp', 'capturing_grasps', 'fibonacci_sphere',
           'DEFAULT_RESOLUTION']

DEFAULT_RESOLUTION = np.radians(4.0)
_REFINE_STOP = 1e-6


@dataclass(frozen=True)
class CaptureGrasp:
    """The optimal capturing pivot grasp from pose ``from_id`` into C(``to_id``).

    grasp.configuration is q (inside C(to_id)); grasp.hang_distance is lambda.
    depth: u*(to_id) - h(q) in part units, how far below the barrier the part is released.
    """

    from_id: int
    to_id: int
    grasp: Grasp
    depth: float

    @property
    def required_mu(self) -> float:
        return self.grasp.required_mu


def fibonacci_sphere(resolution: float) -> np.ndarray:
    """(N, 3) unit vectors, nearly uniform, with about ``resolution`` [rad] between neighbours."""
    if not np.isfinite(resolution) or not 1e-3 <= resolution <= 0.5:
        raise InvalidArgumentError(f'capture resolution must lie in [0.001, 0.5] rad, got '
                                   f'{resolution!r}')
    count = int(np.ceil(4.0 * np.pi / resolution ** 2))
    index = np.arange(count) + 0.5
    z = 1.0 - 2.0 * index / count
    radius = np.sqrt(1.0 - z * z)
    phi = np.pi * (3.0 - np.sqrt(5.0)) * index
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi), z])


class _StartEvaluator:
    """Optimal pivot grasps from one start pose into arbitrary configurations q (memoised)."""

    def __init__(self, part, start, limits, tolerances):
        self.part, self.start, self.limits, self.tolerances = part, start, limits, tolerances

    def grasp(self, q) -> Optional[Grasp]:
        family = grasp_family(self.part, self.start.normal, q, limits=self.limits,
                              start_com_height=self.start.com_height,
                              tolerances=self.tolerances)
        if family is None or not family.accessible:
            return None
        return family.optimal_grasp(self.tolerances)


def capturing_grasps(part: PartModel, poses: Sequence[StablePose], regions: CaptureRegions,
                     limits: GripperLimits = NO_LIMITS, resolution: float = DEFAULT_RESOLUTION,
                     pairs: Optional[Sequence[Tuple[int, int]]] = None,
                     tolerances: Tolerances = DEFAULT_TOLERANCES
                     ) -> Dict[Tuple[int, int], Optional[CaptureGrasp]]:
    """Optimal capturing grasps for every ordered pair of poses (or for ``pairs``).

    Each start pose's lattice of configurations is solved once and shared by all goals.
    """
    samples = fibonacci_sphere(resolution)
    wanted = [(i, j) for i in range(len(poses)) for j in range(len(poses)) if i != j] \
        if pairs is None else list(pairs)
    result: Dict[Tuple[int, int], Optional[CaptureGrasp]] = {}
    for start_id in sorted({i for i, _ in wanted}):
        start = poses[start_id]
        evaluator = _StartEvaluator(part, start, limits, tolerances)
        goals = [j for i, j in wanted if i == start_id]
        inside = {j: regions.contains(j, samples) for j in goals}
        useful = np.flatnonzero(np.any([inside[j] for j in goals], axis=0))
        sample_grasps = {int(k): evaluator.grasp(samples[k]) for k in useful}
        for goal_id in goals:
            candidates = [(g.required_mu, -float(regions.depth(goal_id, samples[k])[0]), k)
                          for k, g in sample_grasps.items() if inside[goal_id][k] and
                          g is not None]
            if not candidates:
                result[(start_id, goal_id)] = None
                continue
            _, _, best_k = min(candidates)
            result[(start_id, goal_id)] = _refine(evaluator, regions, start_id, goal_id,
                                                  samples[best_k], sample_grasps[best_k],
                                                  resolution, tolerances)
    return result


def capturing_grasp(part: PartModel, poses: Sequence[StablePose], regions: CaptureRegions,
                    from_id: int, to_id: int, limits: GripperLimits = NO_LIMITS,
                    resolution: float = DEFAULT_RESOLUTION,
                    tolerances: Tolerances = DEFAULT_TOLERANCES) -> Optional[CaptureGrasp]:
    """The optimal capturing grasp from ``from_id`` into C(``to_id``), or None."""
    return capturing_grasps(part, poses, regions, limits, resolution, [(from_id, to_id)],
                            tolerances)[(from_id, to_id)]


def _score(grasp, regions, goal_id, q):
    return (grasp.required_mu, -float(regions.depth(goal_id, q)[0]))


def _refine(evaluator, regions, start_id, goal_id, q, grasp, resolution, tolerances):
    best_q, best = q, grasp
    best_score = _score(grasp, regions, goal_id, q)

    def consider(candidate_q):
        nonlocal best_q, best, best_score
        candidate_q = candidate_q / np.linalg.norm(candidate_q)
        if not regions.contains(goal_id, candidate_q)[0]:
            return False
        found = evaluator.grasp(candidate_q)
        if found is None:
            return False
        score = _score(found, regions, goal_id, candidate_q)
        better = score[0] < best_score[0] - tolerances.friction * max(1.0, best_score[0]) or \
            (abs(score[0] - best_score[0]) <= tolerances.friction * max(1.0, best_score[0])
             and score[1] < best_score[1])
        if better:
            best_q, best, best_score = candidate_q, found, score
        return better

    # Exact directions: Eq. 6 (project a contact normal onto the support plane) and Eq. 7
    # (project the bisector) for the optimum's faces; q then runs on the circle q . a = 0.
    s = evaluator.start.normal
    normals = evaluator.part.face_normals
    n_i = normals[best.interval.face_positive]
    n_j = normals[best.interval.face_negative]
    directions = [(n_i @ s) * s - n_i, (n_j @ s) * s - n_j, cross3(s, n_i + n_j)]
    steps = int(np.ceil(2.0 * np.pi / (0.25 * resolution)))
    for direction in directions:
        norm = np.linalg.norm(direction)
        if norm < 1e-9:
            continue
        axis = direction / norm
        across = cross3(axis, s)
        theta = (np.arange(steps) + 0.5) * 2.0 * np.pi / steps
        circle = np.cos(theta)[:, None] * s + np.sin(theta)[:, None] * across
        inside = np.flatnonzero(regions.contains(goal_id, circle))
        for k in inside:
            consider(circle[k])
    # Local pattern search in the tangent plane of q.
    step = 0.5 * resolution
    for _ in range(400):
        if step <= _REFINE_STOP:
            break
        helper = np.eye(3)[int(np.argmin(np.abs(best_q)))]
        e1 = cross3(best_q, helper)
        e1 /= np.linalg.norm(e1)
        e2 = cross3(best_q, e1)
        moved = False
        for direction in (e1, -e1, e2, -e2):
            if consider(np.cos(step) * best_q + np.sin(step) * direction):
                moved = True
                break
        if not moved:
            step *= 0.5
    depth = float(regions.depth(goal_id, best_q)[0])
    return CaptureGrasp(start_id, goal_id, best, depth)
