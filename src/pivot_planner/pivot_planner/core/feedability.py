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
Feedability: whether, and how well, a part type feeds with a gripper, before running a cell.

Per start class (the stable poses grouped by the part's symmetry, core.symmetry): its drop
probability (the Gauss map's basins, a transient pose's mass given to the pose it rolls into),
the fewest pivot grasps to the target class, the bottleneck friction (the largest required mu
along the best plan: fewest grasps first, then the least bottleneck), and, where no plan
exists, which limit blocks it. The block is attributed by planning again with each gripper
limit lifted in turn and with mu = infinity (in the order of BLOCKING_LIMITS); the first
relaxation that makes the class reachable is the one reported.

Throughput follows a cycle-time model, T0 + T_c * cycles per fed part, with a part already in
the target class taking one cycle (its transfer to the output), as docs/results.md's
throughput section measures it. The defaults of CycleModel are its measured fits.

Plans use exact pivot grasps, and capturing grasps where no pivot grasp holds when given
``captures`` (as the cell plans; without them the report is the conservative one), and avoid
passing through transient poses and, where another plan exists, poses of a shallow well, as
the planner does. With a limit lifted the capturing grasps are recomputed only when
``captures_for`` is given (they take seconds each); else those relaxations use pivot grasps.
"""

from dataclasses import asdict, dataclass, fields, is_dataclass, replace
from typing import Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

from .capturing_grasps import CaptureGrasp
from .errors import InvalidArgumentError
from .grasp_plane import GripperLimits
from .part_model import PartModel
from .pad_choice import PadChoice
from .stable_poses import StablePose
from .symmetry import PoseClasses
from .transfer_grasps import transfer_problem, transfer_reachable
from .transition_graph import (UNREACHABLE, TransitionMatrix, augmented_matrix, shortest_plan,
                               transition_matrix)

Captures = Mapping[Tuple[int, int], Optional[CaptureGrasp]]

__all__ = ['BLOCKING_LIMITS', 'CycleModel', 'DEFAULT_CYCLE_MODEL', 'StartClass', 'Feedability',
           'feedability', 'blocking_limit', 'class_lengths', 'pad_scores', 'block_reason',
           'SEVERAL', 'GEOMETRY', 'UNATTRIBUTED', 'NO_TRANSFER']

# What may block a start class, in the order relaxations are tried: (key, the GripperLimits
# field lifted or 'friction' for mu = inf, how the report names it).
BLOCKING_LIMITS = (
    ('min_axis_height', 'pads too big for the axis height (min_axis_height)'),
    ('max_opening', 'jaw opening (max_opening)'),
    ('friction', 'friction (mu)'),
    ('min_hang_distance', 'hang distance (min_hang_distance)'),
    ('min_start_lever', 'start lever (min_start_lever)'),
    ('fingertip_radius', 'contact edge margin (fingertip_radius)'),
)
UNATTRIBUTED = 'unattributed'   # not worked out (feedability's attribute_blocks=False)
SEVERAL = 'several'     # only lifting every limit and the friction together reaches it
GEOMETRY = 'geometry'   # no pivot-grasp path even with ideal point fingers and mu = inf
# In the target class, but no transfer grasp takes it to the output (e.g. a plate thinner
# than the least axis height of the pads plus the neutral hang, or flanks steeper than the
# friction cone): the cell cannot feed it. StartClass.block_detail says which.
NO_TRANSFER = 'no_transfer'


@dataclass(frozen=True)
class CycleModel:
    """
    Arm time per fed part, T0 + T_c * cycles [s].

    Defaults: the mean of the least-squares fits of the notched and the chamfered block in
    docs/results.md's throughput table (T0 0.39 and 0.64 s, T_c 1.69 and 1.42 s of sim
    time; the motor cover's fit is left out: nearly all its parts take one cycle, so its T0
    against T_c means little, as the docs say).
    """

    t0: float = 0.515     # [s] per part outside the cycles: seeing it at rest, planning
    tc: float = 1.555     # [s] per grasp cycle (a pivot grasp or a transfer)
    source: str = ('docs/results.md, throughput: mean of the notched and chamfered blocks\' '
                   'fits (T0 0.39, 0.64 s; T_c 1.69, 1.42 s)')

    def __post_init__(self):
        for name in ('t0', 'tc'):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0.0:
                raise InvalidArgumentError(f'cycle model {name} must be a non-negative '
                                           f'number of seconds, got {value!r}')

    def parts_per_minute(self, cycles_per_part: float) -> float:
        """Parts fed per minute of arm time (nan when nothing feeds)."""
        if not np.isfinite(cycles_per_part):
            return float('nan')
        return 60.0 / (self.t0 + self.tc * cycles_per_part)


DEFAULT_CYCLE_MODEL = CycleModel()


@dataclass(frozen=True)
class StartClass:
    """One class of start poses and how it feeds."""

    class_id: int
    poses: Tuple[int, ...]
    probability: float                 # drop probability of the class (all its poses)
    grasps: int                        # fewest grasps to the target class; UNREACHABLE: none
    bottleneck_mu: float               # largest required mu along the best plan (nan: none)
    plan: Tuple[int, ...]              # pose ids of the best plan from the class's first pose
    blocked_by: Optional[str] = None   # a BLOCKING_LIMITS key, SEVERAL, GEOMETRY, NO_TRANSFER
    transient: bool = False            # a part dropped here rolls on (probability 0)
    rolls_into: Optional[int] = None   # the class a transient class rolls into
    block_detail: str = ''             # NO_TRANSFER: what rules every transfer grasp out

    @property
    def reachable(self) -> bool:
        return self.grasps != UNREACHABLE

    @property
    def block_reason(self) -> str:
        """Words for blocked_by ('' when reachable)."""
        return block_reason(self.blocked_by, self.block_detail)


@dataclass(frozen=True)
class Feedability:
    """The feedability report of a part type with one gripper setting."""

    target_class: int
    target_poses: Tuple[int, ...]
    mu: float
    limits: GripperLimits
    classes: Tuple[StartClass, ...]
    fraction_fed: float              # drop mass of the reachable start classes
    cycles_per_fed_part: float       # sum P max(L, 1) over the fed classes / fraction_fed
    parts_per_minute: float          # fed parts per minute of arm time (CycleModel)
    cycle_model: CycleModel
    pads: Optional[PadChoice] = None  # the gripper set's pads scored for this target

    def summary(self) -> str:
        """One line for status messages and logs."""
        blocked = [c for c in self.classes if not c.reachable and not c.transient]
        reasons = sorted({c.block_reason for c in blocked})
        text = (f'feedability to class {self.target_class} (poses '
                f'{",".join(map(str, self.target_poses))}) at mu {self.mu:g}: '
                f'{100.0 * self.fraction_fed:.1f} % of drops fed')
        if np.isfinite(self.cycles_per_fed_part):
            text += (f', {self.cycles_per_fed_part:.2f} cycles per fed part, '
                     f'{self.parts_per_minute:.1f} parts/min predicted')
        if blocked:
            text += (f'; {len(blocked)} start class(es) unreachable, blocked by '
                     + ', '.join(reasons))
        if self.pads is not None:
            text += f'; {self.pads.describe()}'
        return text

    def to_json(self) -> Dict:
        """Return a JSON-ready dict."""
        def number(value):
            return float(value) if np.isfinite(value) else None

        document = {
            'target_class': self.target_class, 'target_poses': list(self.target_poses),
            'mu': number(self.mu),
            'limits': {f.name: asdict(value) if is_dataclass(value) else value
                       for f in fields(self.limits)
                       for value in (getattr(self.limits, f.name),)},
            'start_classes': [{
                'class': c.class_id, 'poses': list(c.poses), 'probability': c.probability,
                'reachable': c.reachable, 'grasps': c.grasps if c.reachable else None,
                'bottleneck_mu': number(c.bottleneck_mu), 'plan': list(c.plan),
                'blocked_by': c.blocked_by, 'block_reason': c.block_reason,
                'transient': c.transient, 'rolls_into_class': c.rolls_into}
                for c in self.classes],
            'fraction_fed': self.fraction_fed,
            'cycles_per_fed_part': number(self.cycles_per_fed_part),
            'parts_per_minute': number(self.parts_per_minute),
            'cycle_model': {'t0_s': self.cycle_model.t0, 'tc_s': self.cycle_model.tc,
                            'formula': 'T0 + Tc * cycles', 'source': self.cycle_model.source},
        }
        if self.pads is not None:
            document['pads'] = {'chosen': self.pads.pad, 'named_by': self.pads.named_by,
                                'scores': [{'pad': s.pad, 'fed_probability': s.fed_probability,
                                            'expected_grasps': number(s.expected_grasps),
                                            'seated_probability': number(s.seated_probability)}
                                           for s in self.pads.scores]}
        return document


def block_reason(key: Optional[str], detail: str = '') -> str:
    """Words for a blocked_by key (``detail``: NO_TRANSFER's cause)."""
    if key is None:
        return ''
    if key == UNATTRIBUTED:
        return 'a limit not worked out (its relaxed matrices would take too long)'
    if key == SEVERAL:
        return 'several limits together (no single relaxation reaches it)'
    if key == GEOMETRY:
        return 'geometry (no pivot-grasp path even with ideal point fingers and mu = inf)'
    if key == NO_TRANSFER:
        return 'no transfer grasp to the output' + (f' ({detail})' if detail else '')
    return dict(BLOCKING_LIMITS)[key]


def _best_plan(matrix: TransitionMatrix, start: int, targets: Sequence[int],
               shallow: frozenset, transient: frozenset):
    """
    Return the best plan from ``start`` to any pose of ``targets`` (None: none).

    Fewest grasps, then least bottleneck friction; avoiding shallow poses where another plan
    exists.
    """
    best = None
    for avoid in (shallow | transient, transient):
        for goal in targets:
            plan = shortest_plan(matrix, start, goal, avoid=avoid)
            if plan is not None and (best is None or (len(plan.steps), plan.worst_required_mu)
                                     < (len(best.steps), best.worst_required_mu)):
                best = plan
        if best is not None:
            return best
    return None


def class_lengths(matrix: TransitionMatrix, targets: Sequence[int],
                  shallow: Iterable[int] = (), transient: Iterable[int] = ()) -> np.ndarray:
    """
    Return the fewest grasps (m,) from each pose to any pose of ``targets``.

    UNREACHABLE: none; for pad_choice.choose_pads.
    """
    shallow, transient = frozenset(shallow), frozenset(transient)
    result = np.full(matrix.m, UNREACHABLE, dtype=int)
    for start in range(matrix.m):
        plan = _best_plan(matrix, start, targets, shallow, transient)
        if plan is not None:
            result[start] = len(plan.steps)
    return result


def _relaxations(limits: GripperLimits, mu: float):
    """(key, limits, mu) for each limit that is set, lifted in turn, in BLOCKING_LIMITS order."""
    for key, _ in BLOCKING_LIMITS:
        if key == 'friction':
            if np.isfinite(mu):
                yield key, limits, float('inf')
        elif getattr(limits, key) is not None:
            yield key, replace(limits, **{key: None}), mu


def blocking_limit(part: PartModel, poses: Sequence[StablePose], start: int,
                   targets: Sequence[int], mu: float, limits: GripperLimits,
                   matrix: Optional[TransitionMatrix] = None, shallow: Iterable[int] = (),
                   transient: Iterable[int] = (), matrices: Optional[Dict] = None,
                   captures: Optional[Captures] = None,
                   captures_for: Optional[Callable[[GripperLimits], Captures]] = None) -> str:
    """
    Return what blocks every plan from ``start`` to ``targets``.

    The first key of BLOCKING_LIMITS whose relaxation alone (the limit lifted, or mu = inf)
    reaches a target, else SEVERAL when all of them together do, else GEOMETRY. ``matrix`` is
    the one of exact pivot grasps at ``mu`` with ``limits``, ``captures`` its capturing grasps;
    ``matrices`` caches the relaxed ones across calls (pass the same dict).
    """
    shallow, transient = frozenset(shallow), frozenset(transient)
    matrices = {} if matrices is None else matrices
    if matrix is None:
        matrix = transition_matrix(part, poses, mu, limits=limits, skip_goals=transient)

    def relaxed(key, relaxed_limits, relaxed_mu):
        if key not in matrices:
            if relaxed_limits == limits:   # only the friction changes: required mu does not
                found, capturing = replace(matrix, mu=relaxed_mu), captures
            else:
                found = transition_matrix(part, poses, relaxed_mu, limits=relaxed_limits,
                                          skip_goals=transient)
                capturing = captures_for(relaxed_limits) if captures_for is not None else None
            matrices[key] = found if capturing is None else augmented_matrix(found, capturing)
        return matrices[key]

    for key, relaxed_limits, relaxed_mu in _relaxations(limits, mu):
        if _best_plan(relaxed(key, relaxed_limits, relaxed_mu), start, targets, shallow,
                      transient) is not None:
            return key
    free = relaxed('all', GripperLimits(), float('inf'))
    return SEVERAL if _best_plan(free, start, targets, shallow, transient) is not None \
        else GEOMETRY


def feedability(part: PartModel, poses: Sequence[StablePose], probabilities: Sequence[float],
                classes: PoseClasses, target_class: int, mu: float,
                limits: GripperLimits = GripperLimits(), transient: Iterable[int] = (),
                rolls_into: Optional[Sequence[int]] = None, shallow: Iterable[int] = (),
                cycle_model: CycleModel = DEFAULT_CYCLE_MODEL,
                matrix: Optional[TransitionMatrix] = None,
                pads: Optional[PadChoice] = None, captures: Optional[Captures] = None,
                captures_for: Optional[Callable[[GripperLimits], Captures]] = None,
                attribute_blocks: bool = True,
                transfer_limits: Optional[GripperLimits] = None) -> Feedability:
    """
    Return the feedability report of ``part`` to ``target_class`` of ``classes``.

    probabilities : (m,) float   drop probability of each stable pose (GaussMap.probabilities)
    transient, rolls_into        GaussMap.transient and .rolls_into (transient poses are
                                 never passed through nor a target; they count as the class
                                 they roll into)
    shallow                      poses passed through only where no other plan exists
    matrix                       the matrix of exact pivot grasps at ``mu`` with ``limits``,
                                 if at hand
    captures                     capturing grasps (capturing_grasps with ``limits``): plans
                                 use them where no pivot grasp holds
    captures_for(limits)         capturing grasps with relaxed limits (None: relaxed limits
                                 are tried with pivot grasps only)
    attribute_blocks             False: unreachable classes are UNATTRIBUTED (no matrix is
                                 recomputed)
    transfer_limits              the transfer grasps' limits (core.gripper.
                                 transfer_grasp_limits): a part that lands in the target class
                                 is fed only if a transfer grasp takes it to the output, as in
                                 the cell (None: every such part counts as fed)
    """
    m = len(poses)
    p = np.asarray(probabilities, dtype=np.float64)
    if p.shape != (m,):
        raise InvalidArgumentError(f'expected {m} pose probabilities, got shape {p.shape}')
    n_classes = len(classes.classes)
    if isinstance(target_class, bool) or not isinstance(target_class, (int, np.integer)) \
            or not 0 <= target_class < n_classes:
        raise InvalidArgumentError(f'target class {target_class!r} is not one of the '
                                   f'{n_classes} pose classes 0..{n_classes - 1}')
    transient = frozenset(int(i) for i in transient)
    shallow = frozenset(int(i) for i in shallow)
    targets = [i for i in classes.classes[target_class] if i not in transient]
    if not targets:
        raise InvalidArgumentError(f'target class {target_class} is transient (its poses '
                                   f'{list(classes.classes[target_class])} roll on)')
    if matrix is None:
        matrix = transition_matrix(part, poses, mu, limits=limits, skip_goals=transient)
    planned = matrix if captures is None else augmented_matrix(matrix, captures)
    matrices = {}
    starts = []
    for class_id, members in enumerate(classes.classes):
        probability = float(p[list(members)].sum())
        if all(i in transient for i in members):
            onto = None if rolls_into is None else classes.class_of[int(rolls_into[members[0]])]
            starts.append(StartClass(class_id, tuple(members), probability, UNREACHABLE,
                                     float('nan'), (), None, True, onto))
            continue
        start = next(i for i in members if i not in transient)
        plan = _best_plan(planned, start, targets, shallow, transient)
        problem = transfer_problem(part, poses[start], mu, transfer_limits) \
            if plan is not None and not plan.steps and transfer_limits is not None else None
        if problem is not None:
            starts.append(StartClass(class_id, tuple(members), probability, UNREACHABLE,
                                     float('nan'), (), NO_TRANSFER, block_detail=problem))
            continue
        if plan is not None:
            starts.append(StartClass(class_id, tuple(members), probability, len(plan.steps),
                                     plan.worst_required_mu, plan.poses))
            continue
        blocked_by = UNATTRIBUTED if not attribute_blocks else blocking_limit(
            part, poses, start, targets, mu, limits, matrix, shallow, transient, matrices,
            captures, captures_for)
        starts.append(StartClass(class_id, tuple(members), probability, UNREACHABLE,
                                 float('nan'), (), blocked_by))
    fed = [c for c in starts if c.reachable]
    fraction = float(sum(c.probability for c in fed))
    cycles = float(sum(c.probability * max(c.grasps, 1) for c in fed) / fraction) \
        if fraction > 0.0 else float('nan')
    return Feedability(target_class, tuple(classes.classes[target_class]), float(mu), limits,
                       tuple(starts), fraction, cycles, cycle_model.parts_per_minute(cycles),
                       cycle_model, pads)


def pad_scores(gripper, limits_of: Callable, part: PartModel, poses: Sequence[StablePose],
               probabilities: Sequence[float], classes: PoseClasses, target_class: int,
               mu: float, max_steps: int, transient: Iterable[int] = (),
               shallow: Iterable[int] = (), named: Optional[str] = None,
               named_by: str = 'part definition',
               transfer_limits_of: Optional[Callable] = None) -> PadChoice:
    """
    Score each pad of ``gripper``'s set for a target class, for pad_choice.choose_pads.

    The score is the drop mass that reaches any pose of the class; ``limits_of(mounted
    gripper)`` gives the grasp limits in the part's units, ``transfer_limits_of(mounted
    gripper)`` those of its transfer grasps (a part landing in the target class then counts
    only if one exists).
    """
    from .pad_choice import choose_pads, seat_scoring
    transient = frozenset(int(i) for i in transient)
    targets = [i for i in classes.classes[target_class] if i not in transient]

    def lengths_for(mounted):
        matrix = transition_matrix(part, poses, mu, limits=limits_of(mounted),
                                   skip_goals=transient)
        lengths = class_lengths(matrix, targets, shallow, transient)
        if transfer_limits_of is None:
            return lengths
        return transfer_reachable(part, poses, lengths, mu, transfer_limits_of(mounted))

    return choose_pads(gripper, probabilities, lengths_for, max_steps, named=named,
                       named_by=named_by, score_seated=seat_scoring(part))
