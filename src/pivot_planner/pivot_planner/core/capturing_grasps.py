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
Capturing pivot grasps (paper Sec. VI): pivot into the capture region of the goal pose.

A capturing grasp from start pose s to goal pose f uses an axis a orthogonal to s through the
point c - lambda q, with q in C(f): lifted, the part hangs in configuration q; lowered until it
first touches the table and released, it tumbles to f. Among all such grasps (the faces hit
from +-infinity along the axis, so accessibility holds for non-convex parts too) the optimal
one maximises O = min(|a . n_i|, |a . n_j|) (Eq. 5), i.e. minimises the required friction.

Completeness (resolution-complete): for each start pose the configurations q are sampled on a
spherical Fibonacci lattice with about ``resolution`` between neighbours (plus rings of
samples close about every goal pose's normal, the deepest points of the regions); for each
sample the grasp line family over lambda is solved exactly (grasp_plane.grasp_family). So
every capturing transition whose set of valid configurations contains a spherical cap of
angular radius ``resolution`` is found. The best sample of each of the best few contact face
pairs is then refined: exactly on the great circles q . a = 0 of the candidate axis
directions of Eqs. 6 and 7 for its two faces (where an interior optimum lies), and by a
shrinking pattern search in q down to 1e-6 rad (optima on the boundary of the valid set).
Ties in friction go to the configuration deepest below the barrier.

Robustness: q is kept at least ``min_depth`` below the barrier u*(f) (default 2 % of the part's
size), so a release slightly off the planned configuration still ends on f; the optimum over
the closure of C(f) itself (min_depth = 0) can sit on the region's boundary.

Symmetry (per symmetry class): a rotation g of the part's group (core.symmetry) that carries
start pose s onto s' and goal f onto f' carries the capture problem (s, f) onto (s', f'): the
grasp from s' into C(f') at configuration g q is the grasp from s into C(f) at q, turned. So
only one start pose of each class is searched on the lattice; the pairs of the others are
carried over from it and solved again exactly at g q (one grasp family each, on the real
mesh, so their contacts lie on its surface even where the symmetry holds only within its
tolerance). A carried grasp that does not hold there (outside C(f') at the depth, or needing
more friction than the original) sends its pair back to the lattice, and so does a pair whose
original has no grasp: a small capture region can hold samples of one start's lattice and
none of another's, which a lattice of the pair's own start may find. A carried grasp needs
the friction of its original; a search of its own might refine to another local optimum, a
fraction of a percent apart (the cross plate's). Measured (docs/results.md, session 14): the
coupling's capturing grasps 14.5 s -> 0.8 s, a cube's 2.4 -> 0.4 s.
"""

from dataclasses import dataclass
from typing import Callable, Dict, Optional, Sequence, Tuple

import numpy as np

from .capture_regions import CaptureRegions
from .errors import ComputationCancelledError, InvalidArgumentError
from .grasp_plane import NO_LIMITS, Grasp, GripperLimits, grasp_family
from .part_model import PartModel
from .stable_poses import StablePose, cross3
from .symmetry import SymmetryGroup
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['CaptureGrasp', 'capturing_grasp', 'capturing_grasps', 'fibonacci_sphere',
           'DEFAULT_RESOLUTION', 'DEFAULT_DEPTH_FRACTION']

DEFAULT_RESOLUTION = np.radians(4.0)
_REFINE_STOP = 1e-6
_SEEDS = 6      # contact face pairs refined per transition
DEFAULT_DEPTH_FRACTION = 0.02


@dataclass(frozen=True)
class CaptureGrasp:
    """
    The optimal capturing pivot grasp from pose ``from_id`` into C(``to_id``).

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
    """Optimal pivot grasps from one start pose into arbitrary configurations q."""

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
                     min_depth: Optional[float] = None,
                     tolerances: Tolerances = DEFAULT_TOLERANCES,
                     stop: Optional[Callable[[], bool]] = None,
                     symmetry: Optional[SymmetryGroup] = None
                     ) -> Dict[Tuple[int, int], Optional[CaptureGrasp]]:
    """
    Optimal capturing grasps for every ordered pair of poses that are not transient.

    Or for ``pairs``. A part does not rest on a transient pose (regions.gauss.transient: it
    rolls on), so it is neither grasped from one nor aimed at one (its capture region is
    empty); the pairs left out are absent from the result, as pairs without a grasp are None.
    For a round part that is most of the cost: the coupling's 47 rim facets of 50 poses.
    Each start pose's lattice of configurations is solved once and shared by all goals.
    ``min_depth`` (part units) defaults to DEFAULT_DEPTH_FRACTION * part.size. ``stop``:
    asked before each pose pair; true stops the computation (ComputationCancelledError), for
    a planner that is shutting down. ``symmetry``: the part's group (part_symmetry); the pairs
    of a start pose that a symmetry carries from one already searched are carried over (module
    docstring). None: every start pose is searched.
    """
    if pairs is None:
        transient = set(regions.gauss.transient)
        resting = [i for i in range(len(poses)) if i not in transient]
        wanted = [(i, j) for i in resting for j in resting if i != j]
    else:
        wanted = list(pairs)
    # The lattice, plus rings about every goal's normal: f is the deepest point of C(f), and a
    # small capture region may hold no lattice point.
    rings = [_ring(poses[j].normal, fraction * resolution) for j in sorted({j for _, j in wanted})
             for fraction in (1.0 / 64.0, 1.0 / 16.0, 0.25, 0.5)]
    samples = np.vstack([fibonacci_sphere(resolution)] + rings)
    depth = DEFAULT_DEPTH_FRACTION * part.size if min_depth is None else float(min_depth)
    if not np.isfinite(depth) or depth < 0.0:
        raise InvalidArgumentError(f'min_depth must be a non-negative length, got {min_depth!r}')
    result: Dict[Tuple[int, int], Optional[CaptureGrasp]] = {}
    # Which samples lie in each goal's region, and how deep, does not depend on the start.
    inside = {j: regions.contains(j, samples, depth) for j in {j for _, j in wanted}}
    depths = {j: regions.depth(j, samples) for j in inside}

    def check_stop():
        if stop is not None and stop():
            raise ComputationCancelledError('the capturing grasps were stopped (the planner '
                                            'is closing its library)')

    images = None if symmetry is None else _pose_images(symmetry, poses)
    searched = []     # start poses searched on the lattice, in order
    for start_id in sorted({i for i, _ in wanted}):
        check_stop()
        start = poses[start_id]
        evaluator = _StartEvaluator(part, start, limits, tolerances)
        goals = [j for i, j in wanted if i == start_id]
        if images is not None:
            goals = _carry_over(evaluator, regions, symmetry, images, searched, start_id,
                                goals, depth, tolerances, result)
        if not goals:
            continue
        searched.append(start_id)
        useful = np.flatnonzero(np.any([inside[j] for j in goals], axis=0))
        sample_grasps = {int(k): evaluator.grasp(samples[k]) for k in useful}
        for goal_id in goals:
            check_stop()
            candidates = [(g.required_mu, -float(depths[goal_id][k]), k)
                          for k, g in sample_grasps.items() if inside[goal_id][k] and
                          g is not None]
            if not candidates:
                result[(start_id, goal_id)] = None
                continue
            # Refine the best sample of each contact face pair (the optimum of another pair
            # may beat this one's sample once refined).
            seeds = {}
            for item in sorted(candidates):
                interval = sample_grasps[item[2]].interval
                seeds.setdefault((interval.face_positive, interval.face_negative), item)
            refined = [_refine(evaluator, regions, start_id, goal_id, samples[k],
                               sample_grasps[k], resolution, depth, tolerances)
                       for _, _, k in sorted(seeds.values())[:_SEEDS]]
            result[(start_id, goal_id)] = min(refined, key=lambda c: (c.required_mu, -c.depth))
    return result


def capturing_grasp(part: PartModel, poses: Sequence[StablePose], regions: CaptureRegions,
                    from_id: int, to_id: int, limits: GripperLimits = NO_LIMITS,
                    resolution: float = DEFAULT_RESOLUTION, min_depth: Optional[float] = None,
                    tolerances: Tolerances = DEFAULT_TOLERANCES) -> Optional[CaptureGrasp]:
    """Return the optimal capturing grasp from ``from_id`` into C(``to_id``), or None."""
    return capturing_grasps(part, poses, regions, limits, resolution, [(from_id, to_id)],
                            min_depth, tolerances)[(from_id, to_id)]


def _pose_images(symmetry: SymmetryGroup, poses) -> np.ndarray:
    """(order, m) int: the pose each rotation carries each pose onto (-1: none)."""
    normals = np.array([pose.normal for pose in poses], dtype=np.float64)
    # [g, i, j] = (g n_i) . n_j
    cosines = (normals @ np.transpose(symmetry.rotations, (0, 2, 1))) @ normals.T
    best = np.argmax(cosines, axis=2)
    held = np.take_along_axis(cosines, best[:, :, None], axis=2)[:, :, 0] >= \
        np.cos(symmetry.angle_tolerance)
    return np.where(held, best, -1)


def _carry_over(evaluator, regions, symmetry, images, searched, start_id, goals, depth,
                tolerances, result):
    """
    Carry the pairs (start_id, goal) over from a searched start pose; return the goals left.

    From the first searched start pose s that some rotation g carries onto ``start_id``: the
    pair (s, f) with g f = goal gives (start_id, goal) at configuration g q, solved again there
    (module docstring). The pairs written into ``result``.
    """
    left = list(goals)
    for source in searched:
        for k in np.flatnonzero(images[:, source] == start_id):
            if not left:
                return left
            g = symmetry.rotations[k]
            inverse = {int(goal): int(f) for f, goal in enumerate(images[k]) if goal >= 0}
            still = []
            for goal_id in left:
                key = (source, inverse.get(goal_id, -1))
                if key not in result:
                    still.append(goal_id)
                    continue
                carried = _carried(evaluator, regions, g, result[key], start_id, goal_id,
                                   depth, tolerances)
                if carried is _NOT_CARRIED:
                    still.append(goal_id)
                else:
                    result[(start_id, goal_id)] = carried
            left = still
    return left


_NOT_CARRIED = object()


def _carried(evaluator, regions, g, original, start_id, goal_id, depth, tolerances):
    """Return the grasp of (start_id, goal_id) at g q from ``original``, or _NOT_CARRIED."""
    if original is None:
        return _NOT_CARRIED
    q = g @ original.grasp.configuration
    q = q / np.linalg.norm(q)
    if not regions.contains(goal_id, q, depth)[0]:
        return _NOT_CARRIED
    grasp = evaluator.grasp(q)
    if grasp is None or grasp.required_mu > original.required_mu + \
            tolerances.friction * max(1.0, original.required_mu):
        return _NOT_CARRIED
    return CaptureGrasp(start_id, goal_id, grasp, float(regions.depth(goal_id, q)[0]))


def _ring(centre, radius, count=8):
    """(count, 3) unit vectors at angle ``radius`` about ``centre``."""
    helper = np.eye(3)[int(np.argmin(np.abs(centre)))]
    e1 = cross3(centre, helper)
    e1 /= np.linalg.norm(e1)
    e2 = cross3(centre, e1)
    azimuth = 2.0 * np.pi * np.arange(count) / count
    return np.cos(radius) * centre + np.sin(radius) * (np.cos(azimuth)[:, None] * e1 +
                                                       np.sin(azimuth)[:, None] * e2)


def _score(grasp, regions, goal_id, q):
    return (grasp.required_mu, -float(regions.depth(goal_id, q)[0]))


def _refine(evaluator, regions, start_id, goal_id, q, grasp, resolution, depth, tolerances):
    best_q, best = q, grasp
    best_score = _score(grasp, regions, goal_id, q)

    def consider(candidate_q):
        nonlocal best_q, best, best_score
        candidate_q = candidate_q / np.linalg.norm(candidate_q)
        if not regions.contains(goal_id, candidate_q, depth)[0]:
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
        inside = np.flatnonzero(regions.contains(goal_id, circle, depth))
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
