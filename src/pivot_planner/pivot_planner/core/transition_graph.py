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
The transition graph of pivot grasps and multi-step plans (paper Sec. V, VI, VII).

Nodes are stable poses; the arc (s, f) carries every accessible single pivot grasp from s to
f. An arc is feasible at friction mu when its least-friction grasp needs at most mu.
The augmented graph (augmented_matrix) adds the capturing pivot grasp of each arc; an arc
uses it only where no exact pivot grasp holds at mu, so plans prefer exact pivot grasps.
Plans minimise the number of grasps first, then the largest required friction along the
plan (bottleneck), then the number of capturing grasps; remaining ties go to the lower next
pose id, so every query returns the same canonical plan.
"""

from dataclasses import dataclass, replace
import time
from typing import Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

from .capturing_grasps import CaptureGrasp
from .errors import InvalidArgumentError, UnknownPoseError
from .grasp_plane import NO_LIMITS, Grasp, GraspFamily, GripperLimits, grasp_family
from .jaw_access import best_grasp_where, jaws_clear
from .part_model import PartModel
from .stable_poses import StablePose
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ['Transition', 'TransitionMatrix', 'Plan', 'transition', 'transition_matrix',
           'plan_lengths', 'shortest_plan', 'plans_to_goal', 'UNREACHABLE', 'check_mu',
           'augmented_matrix']

UNREACHABLE = -1


@dataclass(frozen=True)
class Transition:
    """One ordered pair of stable poses and its family of single pivot grasps."""

    from_id: int
    to_id: int
    family: Optional[GraspFamily]   # None for parallel / anti-parallel normals
    grasp: Optional[Grasp]          # the least-friction grasp, None if none is accessible
    capture: Optional[CaptureGrasp] = None   # the optimal capturing grasp (augmented graph)
    use_capture: bool = False       # the arc is taken by its capturing grasp

    @property
    def accessible(self) -> bool:
        return self.grasp is not None or self.use_capture

    @property
    def step_grasp(self) -> Optional[Grasp]:
        """Return the grasp this arc is executed with."""
        return self.capture.grasp if self.use_capture else self.grasp

    @property
    def required_mu(self) -> float:
        step = self.step_grasp
        return step.required_mu if step is not None else float('inf')

    def feasible(self, mu: float) -> bool:
        return self.step_grasp is not None and self.required_mu <= mu


@dataclass(frozen=True)
class TransitionMatrix:
    """The m x m matrix of single pivot grasps of a part at friction ``mu``."""

    part: PartModel
    poses: Tuple[StablePose, ...]
    mu: float
    transitions: Tuple[Tuple[Optional[Transition], ...], ...]   # [i][j], None on the diagonal
    seconds: float

    @property
    def m(self) -> int:
        return len(self.poses)

    def required_mu(self) -> np.ndarray:
        """(m, m) required friction, inf where no single grasp exists, nan on the diagonal."""
        result = np.full((self.m, self.m), np.inf)
        np.fill_diagonal(result, np.nan)
        for i, row in enumerate(self.transitions):
            for j, item in enumerate(row):
                if item is not None and item.accessible:
                    result[i, j] = item.required_mu
        return result

    def feasible(self) -> np.ndarray:
        """(m, m) bool: a single pivot grasp from i to j holds at mu."""
        required = self.required_mu()
        with np.errstate(invalid='ignore'):
            return required <= self.mu


@dataclass(frozen=True)
class Plan:
    """A sequence of pivot grasps from ``start`` to ``goal``; empty when start == goal."""

    start: int
    goal: int
    steps: Tuple[Transition, ...]

    @property
    def worst_required_mu(self) -> float:
        return max((step.required_mu for step in self.steps), default=0.0)

    @property
    def poses(self) -> Tuple[int, ...]:
        return (self.start,) + tuple(step.to_id for step in self.steps)


def check_mu(mu) -> float:
    """Validate a static friction coefficient (inf allowed)."""
    try:
        value = float(mu)
    except (TypeError, ValueError):
        raise InvalidArgumentError(f'friction coefficient must be a number, got {mu!r}') from None
    if np.isnan(value) or value < 0.0:
        raise InvalidArgumentError(f'friction coefficient must be >= 0, got {mu!r}')
    return value


def transition(part: PartModel, poses: Sequence[StablePose], from_id: int, to_id: int,
               limits: GripperLimits = NO_LIMITS, method: str = 'auto',
               tolerances: Tolerances = DEFAULT_TOLERANCES) -> Transition:
    """Return the single-pivot-grasp arc from pose ``from_id`` to pose ``to_id``."""
    start, goal = _pose(poses, from_id), _pose(poses, to_id)
    family = grasp_family(part, start.normal, goal.normal, limits=limits,
                          start_com_height=start.com_height, method=method,
                          tolerances=tolerances)
    grasp = family.optimal_grasp(tolerances) if family is not None else None
    jaws = limits.open_jaws
    if grasp is not None and jaws is not None:
        # The open jaws come down with the part resting on the start pose: up is -s.
        up = -np.asarray(start.normal, dtype=np.float64)
        tolerance = tolerances.coplanar_distance * part.size
        if not jaws_clear(part, grasp.contact_positive, grasp.contact_negative, family.axis,
                          up, jaws, tolerance):
            grasp = best_grasp_where(
                family, jaws.pad_half_size,
                lambda hang, faces: jaws_clear(part, *family.contacts_at(hang), family.axis, up,
                                               jaws, tolerance), tolerances)
    return Transition(from_id, to_id, family, grasp)


def transition_matrix(part: PartModel, poses: Sequence[StablePose], mu: float,
                      limits: GripperLimits = NO_LIMITS, method: str = 'auto',
                      tolerances: Tolerances = DEFAULT_TOLERANCES,
                      skip_goals: Iterable[int] = ()) -> TransitionMatrix:
    """
    Compute every arc of the transition graph.

    O(m^2 n log n), O(m^2 n) for star-shaped parts (see grasp_family's ``method``).
    ``skip_goals``: poses no arc is computed into (each such arc has no grasp): the transient
    poses, which a plan neither passes nor ends on. For a tessellated gear (the pinion: 109 of
    112 poses transient) that is nearly all of the matrix's time and memory, each arc keeping
    its grasp family.
    """
    mu = check_mu(mu)
    skip = _pose_set(poses, skip_goals)
    begin = time.perf_counter()
    rows = []
    for i in range(len(poses)):
        rows.append(tuple(None if i == j else
                          Transition(i, j, None, None) if j in skip else
                          transition(part, poses, i, j, limits, method, tolerances)
                          for j in range(len(poses))))
    return TransitionMatrix(part, tuple(poses), mu, tuple(rows), time.perf_counter() - begin)


def augmented_matrix(matrix: TransitionMatrix,
                     captures: Mapping[Tuple[int, int], Optional[CaptureGrasp]]
                     ) -> TransitionMatrix:
    """
    Return the transition matrix with capturing grasps added (paper Sec. VI).

    Each arc keeps its exact pivot grasp when that holds at the matrix's mu; otherwise it is
    taken by its capturing grasp when that one holds.
    """
    rows = []
    for i, row in enumerate(matrix.transitions):
        out = []
        for j, item in enumerate(row):
            if item is None:
                out.append(None)
                continue
            capture = captures.get((i, j))
            pivot_holds = item.grasp is not None and item.grasp.required_mu <= matrix.mu
            use = capture is not None and not pivot_holds and \
                capture.required_mu <= matrix.mu
            out.append(replace(item, capture=capture, use_capture=use))
        rows.append(tuple(out))
    return replace(matrix, transitions=tuple(rows))


def plan_lengths(matrix: TransitionMatrix, avoid: Iterable[int] = ()) -> np.ndarray:
    """
    Return the fewest grasps (m, m) int from i to j at the matrix's mu.

    UNREACHABLE if none, with no pose of ``avoid`` in between (as in shortest_plan).
    """
    avoid = _pose_set(matrix.poses, avoid)
    result = np.full((matrix.m, matrix.m), UNREACHABLE, dtype=int)
    for goal in range(matrix.m):
        distance, _ = _backward_search(matrix.m, goal, _matrix_arc(matrix), matrix.mu, avoid)
        result[:, goal] = distance
    return result


def shortest_plan(matrix: TransitionMatrix, start: int, goal: int,
                  max_steps: Optional[int] = None, avoid: Iterable[int] = ()) -> Optional[Plan]:
    """
    Return the canonical plan from ``start`` to ``goal``, or None.

    None when no plan exists within ``max_steps`` grasps. No pose of ``avoid`` is passed through
    on the way (it may still be the start or the goal): e.g. poses in so shallow an energy well
    that a part set down on them rolls on (CaptureRegions.well_depths).
    """
    _pose(matrix.poses, start)
    _pose(matrix.poses, goal)
    avoid = _pose_set(matrix.poses, avoid)
    arc = _matrix_arc(matrix)
    distance, bottleneck = _backward_search(matrix.m, goal, arc, matrix.mu, avoid)
    return _extract(start, goal, distance, bottleneck, arc, matrix.mu, max_steps, avoid)


def plans_to_goal(part: PartModel, poses: Sequence[StablePose], goal: int, mu: float,
                  limits: GripperLimits = NO_LIMITS,
                  tolerances: Tolerances = DEFAULT_TOLERANCES,
                  max_steps: Optional[int] = None) -> Tuple[Dict[int, Optional[Plan]], int]:
    """
    Plan from every pose to one goal without the whole matrix.

    The paper's Sec. VII open question. Arcs are computed only from a pose not yet reached into
    the last layer reached, so arcs between poses of one layer and arcs away from the goal are
    never computed. Returns the plans (None where unreachable) and the arcs computed.
    """
    mu = check_mu(mu)
    _pose(poses, goal)
    cache = {}

    def arc(i, j):
        if (i, j) not in cache:
            cache[(i, j)] = transition(part, poses, i, j, limits, tolerances=tolerances)
        return cache[(i, j)]

    distance, bottleneck = _backward_search(len(poses), goal, arc, mu)
    plans = {start: _extract(start, goal, distance, bottleneck, arc, mu, max_steps)
             for start in range(len(poses))}
    return plans, len(cache)


def _pose(poses, pose_id) -> StablePose:
    if isinstance(pose_id, bool) or not isinstance(pose_id, (int, np.integer)) or \
            not 0 <= int(pose_id) < len(poses):
        raise UnknownPoseError(f'stable pose id {pose_id!r} is out of range 0..{len(poses) - 1}')
    return poses[int(pose_id)]


def _pose_set(poses, pose_ids) -> frozenset:
    return frozenset(int(_pose(poses, pose_id).id) for pose_id in pose_ids)


def _matrix_arc(matrix) -> Callable[[int, int], Transition]:
    return lambda i, j: matrix.transitions[i][j]


def _backward_search(m, goal, arc, mu, avoid=frozenset()):
    """
    Search towards ``goal`` layer by layer: distance and best bottleneck friction to it.

    Poses of ``avoid`` get a distance but are not searched on from (no path passes them).
    """
    distance = np.full(m, UNREACHABLE, dtype=int)
    bottleneck = np.full(m, np.inf)
    distance[goal] = 0
    bottleneck[goal] = 0.0
    layer = [goal]
    level = 0
    while layer:
        level += 1
        next_layer = []
        for u in range(m):
            if distance[u] != UNREACHABLE:
                continue
            best = np.inf
            for v in layer:
                step = arc(u, v)
                if step.feasible(mu):
                    best = min(best, max(step.required_mu, bottleneck[v]))
            if best < np.inf:
                next_layer.append(u)
                bottleneck[u] = best
        for u in next_layer:
            distance[u] = level
        layer = [u for u in next_layer if u not in avoid]
    return distance, bottleneck


def _extract(start, goal, distance, bottleneck, arc, mu, max_steps, avoid=frozenset()):
    if distance[start] == UNREACHABLE:
        return None
    if max_steps is not None and distance[start] > max_steps:
        return None
    steps = []
    current = start
    while current != goal:
        level = distance[current]
        options = []
        for v in np.flatnonzero(distance == level - 1):
            if int(v) in avoid and int(v) != goal:
                continue
            step = arc(current, int(v))
            if step.feasible(mu):
                options.append((max(step.required_mu, bottleneck[v]), step.use_capture,
                                int(v), step))
        _, _, current, step = min(options, key=lambda item: item[:3])
        steps.append(step)
    return Plan(start, goal, tuple(steps))
