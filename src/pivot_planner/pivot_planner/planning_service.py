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
The planner's service logic, ROS-free: a thread-safe parts library with cached results.

The node translates messages to these calls and the core's exceptions to status codes.
Everything here is in metres (the part definitions' ``units`` scale the meshes on load).
"""

from collections import OrderedDict
from dataclasses import dataclass, field, fields, replace
import math
import os
import threading
import time
from typing import Dict, Optional, Tuple

import numpy as np

from .computations import MISSING, Computations, PlannerBusyError, StillComputingError
from .result_store import ResultStore, part_digest, result_key
from .core import (DEFAULT_TRANSIENT_DEPTH, CaptureGrasp, CaptureRegions, GaussMap, GripperLimits,
                   InvalidArgumentError, LibraryPart, PartDefinition, PartFileError,
                   PartTooLargeError, PivotPlannerError, TransitionMatrix, TumblingError,
                   UnknownPartError, UnreachableGoalError, augmented_matrix,
                   capture_regions, capturing_grasps, gauss_map, list_definitions,
                   load_library_part, read_definition, shortest_plan, stable_poses,
                   transition_matrix, tumble)
from .core.capturing_grasps import DEFAULT_RESOLUTION
from .core.feedability import (BLOCKING_LIMITS, Feedability, block_reason, blocking_limit,
                               feedability)
from .core.gripper import GripperModel, gripper_limits, transfer_grasp_limits
from .core.pad_choice import PadChoice, choose_pads, seat_scoring
from .core.transfer_grasps import transfer_reachable
from .core.symmetric_target import class_lengths, equivalent_yaw
from .core.symmetry import PoseClasses, SymmetryGroup, part_symmetry, pose_classes
from .core.tolerances import DEFAULT_TOLERANCES
from .core.orientation import (DOWN, check_yaw, classify_orientation, pivot_rotation,
                               quaternion_to_matrix, rest_rotation, yaw_about_vertical)
from .core.transition_graph import UNREACHABLE, Plan, check_mu, plan_lengths

__all__ = ['PlannerSettings', 'LoadedPart', 'PlanResult', 'PartsLibrary', 'PartStatus',
           'Tumbling', 'StillComputingError', 'PlannerBusyError']


@dataclass(frozen=True)
class PlannerSettings:
    """Settings of the planner (lengths in metres)."""

    parts_dir: str
    default_mu: float = 0.5
    # The limits of the gripper's pads mounted for each part (None: the paper's ideal point
    # fingers); a limit given in ``limits`` overrides the gripper's.
    gripper: Optional[GripperModel] = None
    limits: GripperLimits = field(default_factory=GripperLimits)
    # Mount these pads for every part; None: per part type, its definition's or the best
    # (pad_choice).
    pads: Optional[str] = None
    pad_choice_steps: int = 4                 # plan length the pad choice counts as fed
    cache_size: int = 64
    # [s] the longest a request waits for a result being computed (None: no limit); after
    # it the request gets StillComputingError and the computation goes on in the background.
    request_timeout: Optional[float] = 30.0
    max_computations: int = 8                 # computations started by requests at once
    # A part with more stable poses is refused: its m x m matrix would take hours (the
    # 112-pose pinion's takes 16 s; a tessellated sphere has a pose per triangle).
    max_stable_poses: int = 500
    classification_tolerance: float = 0.087   # [rad] ~5 degrees
    # A part set down on a pose in a shallower well than this rolls on too easily (the
    # chamfered block's 0.4 mm chamfer pose, say): plans avoid passing through such poses.
    min_well_depth: float = 0.001             # [m]
    # Poses in a well shallower than this fraction of the bounding radius are transient (the
    # rim facets of a round part): their parts roll on; never a goal nor passed through.
    transient_depth: float = DEFAULT_TRANSIENT_DEPTH
    # [s] an unreachable plan's error and the feedability report name the limit that blocks
    # it (the matrix recomputed with each limit lifted in turn) only when that is expected to
    # take at most this long.
    block_attribution_budget: float = 2.0
    # The result store file (result_store; '' = none): results computed once are read from
    # it by a restarted planner, another cell on the same file and pivot-plan precompute.
    result_store: str = ''


LoadedPart = LibraryPart   # a validated library part, in metres, with its stable poses


@dataclass(frozen=True)
class PartStatus:
    """A library entry: loaded, or the error that stopped it."""

    part_id: str
    definition: Optional[PartDefinition]
    loaded: Optional[LoadedPart]
    error: Optional[PivotPlannerError]


@dataclass(frozen=True)
class Tumbling:
    """A part's Gauss map (pose probabilities, tumble prediction) and capture regions."""

    gauss: GaussMap
    regions: CaptureRegions

    @property
    def probabilities(self) -> np.ndarray:
        return self.gauss.probabilities()


@dataclass(frozen=True)
class PlanResult:
    """A plan with the part orientation expected after each step (world <- part, (3, 3))."""

    part_id: str
    plan: Plan
    mu: float
    goal_yaw: float
    orientations: Tuple[np.ndarray, ...]
    classification_error: float
    start_at_rest: bool
    start_predicted: bool
    message: str
    # Per step: the tumble Q after a capturing set-down (part frame, (3, 3)); identity for a
    # pivot grasp.
    tumbles: Tuple[np.ndarray, ...]


class PartsLibrary:
    """
    Part definitions of one directory, loaded on demand, with an LRU cache of matrices.

    Thread-safe: a result is computed once (in the background, see computations) even when
    requested by several threads at once, requests for cached results never wait for a
    computation of another part, and no request waits longer than settings.request_timeout.
    Bounded: matrices (cache_size) and plans (64 cache_size) are LRU caches; the per-part
    results (part, Gauss map, capturing grasps) are kept for the library's parts only.
    """

    def __init__(self, settings: PlannerSettings, store: Optional[ResultStore] = None):
        """
        Set up the library of ``settings``, with its result store.

        ``store``: the result store to read and write (default: settings.result_store's,
        opened here; ResultStoreError if it is another application's database).
        """
        self.settings = settings
        if store is None and settings.result_store:
            store = ResultStore(settings.result_store)
        self.store = store
        self._digests: Dict[int, Tuple[object, str]] = {}   # id(model) -> (model, digest)
        self._lock = threading.Lock()
        self._parts: Dict[str, PartStatus] = {}
        self._matrices: 'OrderedDict[Tuple[str, float], TransitionMatrix]' = OrderedDict()
        self._plans: 'OrderedDict[tuple, Optional[Plan]]' = OrderedDict()
        self._tumbling: Dict[str, Tumbling] = {}
        self._captures: Dict[str, Dict[Tuple[int, int], Optional[CaptureGrasp]]] = {}
        self._pad_choices: Dict[str, PadChoice] = {}
        self._symmetries: Dict[str, SymmetryGroup] = {}
        self._pose_classes: Dict[str, PoseClasses] = {}
        self._feedability: Dict[str, Feedability] = {}
        # Per part: (mu, blocking_limit's relaxed matrices at it), for the last mu asked.
        self._relaxed: Dict[str, Tuple[float, dict]] = {}
        self._computations = Computations(self._lock, settings.request_timeout,
                                          settings.max_computations)
        self._closed = threading.Event()   # close(): long computations stop

    def close(self):
        """
        Stop the long computations under way (capturing grasps) at their next pose pair.

        Their requests get ComputationCancelledError; a planner shutting down (or replacing
        this library) leaves no thread computing for nobody.
        """
        self._closed.set()

    @property
    def computations(self) -> Computations:
        """Return the computations under way (``unbounded()`` lifts the request timeout)."""
        return self._computations

    # -- parts -----------------------------------------------------------------------------
    def part_ids(self) -> Tuple[str, ...]:
        definitions = list_definitions(self.settings.parts_dir)
        return tuple(os.path.splitext(os.path.basename(f))[0] for f in definitions)

    def _definition_file(self, part_id: str) -> str:
        if not isinstance(part_id, str) or part_id not in self.part_ids():
            raise UnknownPartError(f'unknown part {part_id!r}; the library '
                                   f'{self.settings.parts_dir!r} has {list(self.part_ids())}')
        for path in list_definitions(self.settings.parts_dir):
            if os.path.splitext(os.path.basename(path))[0] == part_id:
                return path
        raise UnknownPartError(f'unknown part {part_id!r}')

    def status(self, part_id: str, timeout=MISSING) -> PartStatus:
        """
        Load the part if needed; return its status.

        A failure is kept and reported, not raised, and so is a load still under way after
        ``timeout`` [s] (default: settings.request_timeout), or one not started as the planner
        is busy (neither is kept).
        """
        known = self._known_status(part_id)
        if known is not None:
            return known
        path = self._definition_file(part_id)

        def load():
            status = self._load(part_id, path)
            with self._lock:
                self._parts[part_id] = status
            return status

        try:
            return self._computations.result(
                ('part', part_id), lambda: self._parts.get(part_id, MISSING), load,
                f'the part {part_id!r}', timeout)
        except (StillComputingError, PlannerBusyError) as error:
            return PartStatus(part_id, None, None, error)

    def _known_status(self, part_id):
        with self._lock:
            return self._parts.get(part_id)

    def known_status(self, part_id: str) -> Optional[PartStatus]:
        """Return the part's load result if it has one (None: not loaded yet); starts no load."""
        return self._known_status(part_id)

    def _load(self, part_id, path):
        definition = None
        try:
            definition = read_definition(path, self.settings.parts_dir)
            if self.settings.gripper is not None and definition.pads is not None:
                try:
                    self.settings.gripper.pad(definition.pads)
                except PivotPlannerError as error:
                    raise PartFileError(f'{definition.definition_file}: "pads": {error}') \
                        from None
            if self.store is None:
                part = load_library_part(definition)
            else:
                part = load_library_part(definition, poses_of=lambda model, **kw: self._stored(
                    'poses', model, None, self._pose_params(definition),
                    lambda: stable_poses(model, **kw)))
            if len(part.poses) > self.settings.max_stable_poses:
                raise PartTooLargeError(
                    f'{part_id}: {len(part.poses)} stable poses, more than the '
                    f'{self.settings.max_stable_poses} the planner plans with '
                    f'(max_stable_poses); a tessellated round part: raise its min_margin to '
                    f'drop marginal facets')
            return PartStatus(part_id, definition, part, None)
        except PivotPlannerError as error:
            return PartStatus(part_id, definition, None, error)
        except Exception as error:  # one part's surprise must not fail the whole library
            return PartStatus(part_id, definition, None, PartFileError(
                f'{part_id}: loading failed unexpectedly: {type(error).__name__}: {error}'))

    def part(self, part_id: str) -> LoadedPart:
        """Return the loaded part; raises UnknownPartError or the load error."""
        status = self.status(part_id)
        if status.error is not None:
            raise status.error
        return status.loaded

    def reload(self, part_id: str) -> PartStatus:
        """Re-read a part from disk and drop every cached result of it."""
        self._definition_file(part_id)
        with self._lock:
            self._parts.pop(part_id, None)
            for key in [k for k in self._matrices if k[0] == part_id]:
                del self._matrices[key]
            for key in [k for k in self._plans if k[0] == part_id]:
                del self._plans[key]
            self._tumbling.pop(part_id, None)
            self._captures.pop(part_id, None)
            self._pad_choices.pop(part_id, None)
            self._symmetries.pop(part_id, None)
            self._pose_classes.pop(part_id, None)
            self._feedability.pop(part_id, None)
            self._relaxed.pop(part_id, None)
        return self.status(part_id)

    def tumbling(self, part_id: str) -> Tumbling:
        """Return the part's Gauss map and capture regions, computed once."""
        part = self.part(part_id)
        depth = self.settings.transient_depth
        return self._once(self._tumbling, part_id, part, lambda: self._persisted(
            'tumbling', part, {'transient_depth': depth},
            lambda: self._make_tumbling(part, depth)), 'the Gauss map and capture regions')

    @staticmethod
    def _make_tumbling(part, transient_depth=0.0):
        gauss = gauss_map(part.model, part.poses, transient_depth=transient_depth)
        return Tumbling(gauss, capture_regions(gauss))

    def warm_up(self, part_id: str):
        """
        Compute what a first plan of the part needs, so that it is answered at once.

        That is the part, Gauss map and capture regions, capturing grasps, the matrix at the
        part's friction, the symmetry and pose classes; waits as long as that takes. Raises the
        part's load error.
        """
        with self._computations.unbounded(), self._computations.background():
            self.tumbling(part_id)
            self.pose_classes(part_id)
            self.planning_matrix(part_id, 0.0, allow_capturing=True)

    def yield_background_to(self, pause):
        """
        Have warm_up's computations call ``pause(part_id)`` between their stages.

        readiness.Preparation's pause holds a part's background work while a request for
        another part is answered (one interpreter: they would share its lock).
        """
        self._computations.yield_background_to(pause)

    def _checkpoint(self, part_id: str) -> bool:
        """Pause background work for the part if asked to; whether the library is closing."""
        self._computations.checkpoint(part_id)
        return self._closed.is_set()

    def prepared(self, part_id: str) -> bool:
        """Tell whether warm_up's results are all cached (no load is started)."""
        with self._lock:
            return part_id in self._captures and part_id in self._tumbling

    def captures(self, part_id: str) -> Dict[Tuple[int, int], Optional[CaptureGrasp]]:
        """Return the optimal capturing grasp of every ordered pose pair (independent of mu)."""
        part = self.part(part_id)
        regions = self.tumbling(part_id).regions
        limits = self.limits(part_id)
        group = self.symmetry(part_id)   # one lattice search per class of start poses

        def compute():
            return capturing_grasps(part.model, part.poses, regions, limits=limits,
                                    stop=lambda: self._checkpoint(part_id), symmetry=group)

        def stored():
            return self._persisted('captures', part,
                                   {'transient_depth': self.settings.transient_depth,
                                    'limits': limits, 'resolution': DEFAULT_RESOLUTION},
                                   compute)
        return self._once(self._captures, part_id, part, stored, 'the capturing grasps')

    def symmetry(self, part_id: str) -> SymmetryGroup:
        """Return the part's rotational symmetry group (core.symmetry), computed once."""
        part = self.part(part_id)
        return self._once(self._symmetries, part_id, part, lambda: self._persisted(
            'symmetry', part, {}, lambda: part_symmetry(part.model)), 'the symmetry group')

    def pose_classes(self, part_id: str) -> PoseClasses:
        """Return the part's stable poses grouped by its symmetry, computed once."""
        part = self.part(part_id)
        group = self.symmetry(part_id)
        return self._once(self._pose_classes, part_id, part, lambda: self._persisted(
            'pose_classes', part, {}, lambda: pose_classes(group, part.poses)),
            'the pose classes')

    def goal_class(self, part_id: str, goal_pose: int) -> Tuple[int, ...]:
        """Return the poses equivalent to ``goal_pose`` (its class), ascending."""
        classes = self.pose_classes(part_id)
        return classes.classes[classes.class_of_pose(goal_pose)]

    # -- the gripper -------------------------------------------------------------------------
    def pad_choice(self, part_id: str, timeout=MISSING) -> Optional[PadChoice]:
        """
        Return the gripper pads mounted for the part (None without a gripper), computed once.

        The planner parameter's, the part definition's, or the best by the pivot-grasp plans at
        the part's friction (core.pad_choice).
        """
        gripper = self.settings.gripper
        if gripper is None:
            return None
        part = self.part(part_id)
        return self._once(self._pad_choices, part_id, part, lambda: self._persisted(
            'pad_choice', part, self._choice_params(part),
            lambda: self._choose_pads(part_id, part, gripper)), 'the pad choice', timeout)

    def _choose_pads(self, part_id, part, gripper):
        if self.settings.pads is not None:
            return choose_pads(gripper, (), None, 0, named=self.settings.pads,
                               named_by='planner parameter')
        if part.definition.pads is not None:
            return choose_pads(gripper, (), None, 0, named=part.definition.pads)
        target = part.definition.default_target_pose
        if not 0 <= target < len(part.poses):   # nothing to pick for; plans to others work
            return choose_pads(gripper, (), None, 0, named=gripper.mounted, named_by=(
                f'gripper description: default_target_pose {target} is not one of the '
                f'stable poses 0..{len(part.poses) - 1}'))
        try:
            probabilities = self.tumbling(part_id).probabilities
        except TumblingError as error:   # no drop prediction to pick by
            return choose_pads(gripper, (), None, 0, named=gripper.mounted, named_by=(
                f'gripper description: no drop prediction ({error})'))
        matrices = {}

        def lengths_for(mounted):
            self._checkpoint(part_id)
            limits = self._limits_of(mounted)
            skip = self._skipped_goals(part_id)
            matrix = self._persisted('matrix', part, {'mu': part.definition.mu, 'limits': limits,
                                                      'skip_goals': skip},
                                     lambda: transition_matrix(part.model, part.poses,
                                                               part.definition.mu, limits=limits,
                                                               skip_goals=skip))
            matrices[mounted.mounted, mounted.seated] = matrix
            # A part already in the target class still needs a transfer grasp to the output.
            return transfer_reachable(part.model, part.poses,
                                      self.plan_lengths(part_id, matrix)[:, target],
                                      part.definition.mu, self._transfer_limits_of(mounted),
                                      self.pose_classes(part_id))

        choice = choose_pads(gripper, probabilities, lengths_for,
                             self.settings.pad_choice_steps,
                             score_seated=seat_scoring(part.model))
        # The chosen pads' matrix is the one matrix() serves at the part's own friction.
        with self._lock:
            if self._parts.get(part_id) is not None and self._parts[part_id].loaded is part:
                self._matrices.setdefault((part_id, part.definition.mu),
                                          matrices[choice.pad, gripper.seated])
        return choice

    def known_pad_choice(self, part_id: str) -> Optional[PadChoice]:
        """Return the part's pad choice if it has been made (nothing is computed)."""
        with self._lock:
            return self._pad_choices.get(part_id)

    def gripper(self, part_id: str) -> Optional[GripperModel]:
        """Return the gripper with the part's pads mounted (None: ideal point fingers)."""
        choice = self.pad_choice(part_id)
        return None if choice is None else self.settings.gripper.with_pads(choice.pad)

    def limits(self, part_id: str) -> GripperLimits:
        """Return the grasp limits the part is planned with (metres)."""
        return self._limits_of(self.gripper(part_id))

    def _transfer_limits_of(self, mounted: GripperModel) -> GripperLimits:
        overrides = self.settings.limits
        given = {name: getattr(overrides, name) for name in ('max_opening', 'fingertip_radius',
                                                             'min_axis_height')
                 if getattr(overrides, name) is not None}
        return replace(transfer_grasp_limits(mounted), **given)

    def _limits_of(self, mounted: Optional[GripperModel]) -> GripperLimits:
        overrides = self.settings.limits
        if mounted is None:
            return overrides
        given = {f.name: getattr(overrides, f.name) for f in fields(overrides)
                 if getattr(overrides, f.name) is not None}
        return replace(gripper_limits(mounted), **given)

    def _once(self, store, part_id, part, make, describe, timeout=MISSING):
        def compute():
            self._checkpoint(part_id)
            value = make()
            with self._lock:
                if self._parts.get(part_id) is not None and self._parts[part_id].loaded is part:
                    store[part_id] = value
            return value

        return self._computations.result((id(store), part_id),
                                         lambda: store.get(part_id, MISSING), compute,
                                         f'{describe} of {part_id!r}', timeout)

    # -- the result store --------------------------------------------------------------------
    @staticmethod
    def _pose_params(definition: PartDefinition) -> dict:
        """
        Return what the stable poses depend on besides the part as loaded.

        And so every result that numbers them.
        """
        return {'min_margin': definition.min_margin * definition.units,
                'tolerances': DEFAULT_TOLERANCES}

    def _choice_params(self, part: LoadedPart) -> dict:
        """Return what the pad choice depends on (and the feedability report, made with it)."""
        settings, definition = self.settings, part.definition
        return {'transient_depth': settings.transient_depth,
                'min_well_depth': settings.min_well_depth, 'gripper': settings.gripper,
                'pads': settings.pads, 'definition_pads': definition.pads,
                'steps': settings.pad_choice_steps, 'mu': definition.mu,
                'target': definition.default_target_pose, 'limits': settings.limits}

    def _persisted(self, kind, part: LoadedPart, params: dict, make):
        """Return ``make()``'s result for the part, read from the store when it holds it."""
        return self._stored(kind, part.model, part, {**self._pose_params(part.definition),
                                                     **params}, make)

    def _stored(self, kind, model, part, params, make):
        store = self.store
        if store is None:
            return make()
        with self._lock:
            known = self._digests.get(id(model))
        if known is None or known[0] is not model:
            known = (model, part_digest(model))
            with self._lock:
                self._digests[id(model)] = known
        digest = known[1]
        key = result_key(kind, digest, params)
        refs = {'model': model}
        if part is not None:
            refs['poses'] = part.poses
            refs.update((f'pose{pose.id}', pose) for pose in part.poses)
        value = store.load(key, refs, MISSING)
        if value is MISSING:
            started = time.perf_counter()
            value = make()
            store.save(key, kind, digest, params, value, refs, time.perf_counter() - started)
        return value

    # -- feedability -------------------------------------------------------------------------
    def feedability(self, part_id: str, timeout=MISSING) -> Feedability:
        """
        Return the part's feedability report (core.feedability), computed once.

        To its default target pose's class, at its friction, with the pads mounted for it and
        capturing grasps where no pivot grasp holds (as the cell plans). ``timeout`` [s]
        overrides the request's wait (StillComputingError after it; the computation goes on).
        """
        part = self.part(part_id)

        def compute():
            value = self._persisted(
                'feedability', part, {**self._choice_params(part),
                                      'budget': self.settings.block_attribution_budget},
                lambda: self._make_feedability(part_id, part))
            with self._lock:
                if self._parts.get(part_id) is not None and self._parts[part_id].loaded is part:
                    self._feedability[part_id] = value
            return value

        return self._computations.result(('feedability', part_id),
                                         lambda: self._feedability.get(part_id, MISSING),
                                         compute, f'the feedability of {part_id!r}', timeout)

    def _make_feedability(self, part_id, part):
        target = part.definition.default_target_pose
        if not 0 <= target < len(part.poses):
            raise InvalidArgumentError(f'default_target_pose {target} is not one of the '
                                       f'stable poses 0..{len(part.poses) - 1}')
        gauss = self.tumbling(part_id).gauss
        classes = pose_classes(part_symmetry(part.model), part.poses)
        mu = part.definition.mu
        matrix = self.matrix(part_id, mu)
        affordable = matrix.seconds * (len(BLOCKING_LIMITS) + 1) <= \
            self.settings.block_attribution_budget
        mounted = self.gripper(part_id)
        transfer = None if mounted is None else self._transfer_limits_of(mounted)
        return feedability(part.model, part.poses, gauss.probabilities(), classes,
                           classes.class_of[target], mu, self.limits(part_id),
                           self.transient_poses(part_id), gauss.rolls_into,
                           self.shallow_poses(part_id), matrix=matrix,
                           pads=self.pad_choice(part_id), captures=self.captures(part_id),
                           attribute_blocks=affordable, transfer_limits=transfer)

    def known_feedability(self, part_id: str) -> Optional[Feedability]:
        """Return the part's feedability report if it has been made (nothing is computed)."""
        with self._lock:
            return self._feedability.get(part_id)

    def _blocking_reason(self, part_id, start, goal, mu) -> str:
        """
        Return words for what blocks every pivot-grasp plan from start to goal at mu.

        (The pinion's 112 poses take 16 s a matrix: too long for a request, then it says so.)
        """
        part = self.part(part_id)
        matrix = self.matrix(part_id, mu, negative_means_default=False)
        expected = matrix.seconds * (len(BLOCKING_LIMITS) + 1)
        if expected > self.settings.block_attribution_budget:
            return (f'what blocks it is not worked out here (~{expected:.0f} s of matrices; '
                    f'pivot-plan feedability names it)')
        with self._lock:
            if self._relaxed.get(part_id, (None,))[0] != mu:
                self._relaxed[part_id] = (mu, {})
            matrices = self._relaxed[part_id][1]
        key = blocking_limit(part.model, part.poses, start, [goal], mu, self.limits(part_id),
                             matrix,
                             self.shallow_poses(part_id), self.transient_poses(part_id),
                             matrices)
        return f'blocked by {block_reason(key)} (the first relaxation that gives a plan)'

    # -- results ---------------------------------------------------------------------------
    @staticmethod
    def resolve_mu(part: LoadedPart, mu: float, negative_means_default: bool = True) -> float:
        """Resolve mu: 0 (and, where allowed, mu < 0) means the part's default friction."""
        if mu is None or math.isnan(mu):
            raise InvalidArgumentError(f'friction coefficient must be a number, got {mu!r}')
        if mu == 0.0 or (mu < 0.0 and negative_means_default):
            return part.definition.mu
        return check_mu(mu)

    def matrix(self, part_id: str, mu: float, negative_means_default: bool = True
               ) -> TransitionMatrix:
        """Return the transition matrix at ``mu`` (<= 0: the part's default), cached."""
        part = self.part(part_id)
        mu = self.resolve_mu(part, mu, negative_means_default)
        key = (part_id, mu)

        def find():
            if key not in self._matrices:
                return MISSING
            self._matrices.move_to_end(key)
            return self._matrices[key]

        def compute():
            limits = self.limits(part_id)
            skip = self._skipped_goals(part_id)
            result = self._persisted('matrix', part, {'mu': mu, 'limits': limits,
                                                      'skip_goals': skip},
                                     lambda: transition_matrix(part.model, part.poses, mu,
                                                               limits=limits, skip_goals=skip))
            with self._lock:
                if self._parts.get(part_id) is not None and \
                        self._parts[part_id].loaded is part:
                    self._matrices[key] = result
                    while len(self._matrices) > self.settings.cache_size:
                        self._matrices.popitem(last=False)
            return result

        return self._computations.result(('matrix',) + key, find, compute,
                                         f'the transition matrix of {part_id!r} at mu = {mu:g}')

    def plan(self, part_id: str, goal_pose: int, goal_yaw: float = 0.0, mu: float = 0.0,
             start_pose: Optional[int] = None, start_orientation=None,
             max_steps: int = 0, allow_capturing: bool = False) -> PlanResult:
        """
        Plan from a stable pose id or an observed orientation to ``goal_pose``.

        The orientation as an x, y, z, w quaternion, world <- part; the final yaw ``goal_yaw``
        [rad].

        An observed orientation that is not at rest is tumbled (quasi-static) to the stable
        pose it will come to rest on, and the plan starts there (start_predicted).
        ``mu`` = 0 means the part's default; a negative mu is refused. ``allow_capturing``
        adds capturing pivot grasps where no exact pivot grasp holds.
        Raises InvalidArgumentError, UnknownPoseError, UnreachableGoalError.
        """
        part = self.part(part_id)
        m = len(part.poses)
        goal_yaw = check_yaw(goal_yaw, 'goal yaw')
        for name, value in (('goal pose', goal_pose), ('start pose', start_pose)):
            if value is not None and not 0 <= value < m:
                raise InvalidArgumentError(f'{name} id {value} is out of range 0..{m - 1} of '
                                           f'part {part_id!r}')
        if max_steps < 0:
            raise InvalidArgumentError(f'max_steps must be >= 0, got {max_steps}')
        error = 0.0
        at_rest, predicted = True, False
        if start_orientation is not None:
            rotation = quaternion_to_matrix(start_orientation)
            start_pose, error = classify_orientation(rotation, part.poses)
            nearest = start_pose
            if error > self.settings.classification_tolerance:
                at_rest, predicted = False, True
                start_pose = tumble(self.tumbling(part_id).gauss, rotation.T @ DOWN).pose_id
                rotation = rest_rotation(part.poses[start_pose].normal, 0.0)
        elif start_pose is None:
            raise InvalidArgumentError('give a start pose id or a start orientation')
        else:
            rotation = rest_rotation(part.poses[start_pose].normal, 0.0)
        transient = self.transient_poses(part_id)
        if goal_pose in transient:
            gauss = self.tumbling(part_id).gauss
            raise UnreachableGoalError(
                f'pose {goal_pose} of {part_id!r} is transient (its energy well is '
                f'{gauss.well_depths[goal_pose]:.3g} m deep, under {gauss.transient_depth:g} x '
                f'the bounding radius): a part set down on it rolls on to pose '
                f'{int(gauss.rolls_into[goal_pose])}')
        matrix = self.planning_matrix(part_id, mu, allow_capturing,
                                      negative_means_default=False)
        # A target is a class: plan to its pose with the fewest grasps (ties: the goal itself,
        # then the lowest id); a start already in the class needs none.
        members = [goal_pose] + [k for k in self.goal_class(part_id, goal_pose)
                                 if k != goal_pose and k not in transient]
        shallow = self.shallow_poses(part_id)
        plan = self._plan_to_class(part_id, matrix, start_pose, members, max_steps,
                                   allow_capturing, shallow | transient)
        through_shallow = ()
        if plan is None and shallow - transient:
            plan = self._plan_to_class(part_id, matrix, start_pose, members, max_steps,
                                       allow_capturing, transient)
            through_shallow = [p for p in plan.poses[1:-1] if p in shallow] if plan else ()
        if plan is None:
            fewest = self._class_min(part_id, plan_lengths(matrix))[start_pose, goal_pose]
            reason = 'at any number of grasps' if fewest < 0 else \
                f'within {max_steps} grasps (the fewest is {fewest})'
            kinds = 'pivot or capturing grasps' if allow_capturing else 'pivot grasps'
            equivalent = f' (or its equivalents {members[1:]})' if len(members) > 1 else ''
            blocked = ''
            if fewest < 0:
                blocked = '; ' + self._blocking_reason(part_id, start_pose, goal_pose, matrix.mu)
            raise UnreachableGoalError(f'no plan of {kinds} from pose {start_pose} to pose '
                                       f'{goal_pose}{equivalent} of {part_id!r} {reason} at '
                                       f'mu = {matrix.mu:g}{blocked}')
        orientations, tumbles = [], []
        for index, step in enumerate(plan.steps):
            goal_normal = part.poses[step.to_id].normal
            grasp = step.step_grasp
            rotation = pivot_rotation(rotation, grasp.axis,
                                      grasp.configuration if step.use_capture else goal_normal)
            tumble_turn = np.eye(3)
            if step.use_capture:
                # Set down hanging in q, the part tumbles onto the goal pose; rolling without
                # spin, the tumble fixes its yaw too.
                tumble_turn = tumble(self.tumbling(part_id).gauss, grasp.configuration).rotation
                rotation = rest_rotation(goal_normal, yaw_about_vertical(
                    rotation @ tumble_turn, goal_normal))
            if index == len(plan.steps) - 1:
                # The target's equivalent on the pose reached (rest_rotation(n_goal, yaw) g
                # for a symmetry g with g^T n_goal = n_reached), of those the one the wrist
                # turns least to, resting exactly on the planned pose.
                rotation = rest_rotation(goal_normal, equivalent_yaw(
                    self.symmetry(part_id), part.poses, goal_pose, goal_yaw, step.to_id,
                    yaw_about_vertical(rotation, goal_normal)))
            orientations.append(rotation)
            tumbles.append(tumble_turn)
        captured = sum(step.use_capture for step in plan.steps)
        message = (f'{len(plan.steps)} grasps ({captured} capturing) '
                   f'{" -> ".join(map(str, plan.poses))}, '
                   f'worst required mu {plan.worst_required_mu:.3f}')
        if plan.poses[-1] != goal_pose:
            message += (f'; pose {plan.poses[-1]} is the goal pose {goal_pose} under the '
                        f'symmetry {self.symmetry(part_id).name}')
        if through_shallow:
            message += (f'; only through pose(s) {", ".join(map(str, through_shallow))} of '
                        f'an energy well shallower than {self.settings.min_well_depth:g} m')
        if predicted:
            message += (f'; the part is not at rest ({math.degrees(error):.1f} deg from pose '
                        f'{nearest}): tumbling predicts pose {start_pose}')
        return PlanResult(part_id, plan, matrix.mu, goal_yaw, tuple(orientations), error,
                          at_rest, predicted, message, tuple(tumbles))

    def planning_matrix(self, part_id: str, mu: float, allow_capturing: bool,
                        negative_means_default: bool = True):
        """
        Return the graph plan() searches.

        The matrix at mu, with the capturing grasps where no pivot grasp holds when
        ``allow_capturing``.
        """
        matrix = self.matrix(part_id, mu, negative_means_default)
        return augmented_matrix(matrix, self.captures(part_id)) if allow_capturing else matrix

    def shallow_poses(self, part_id: str) -> frozenset:
        """Poses whose energy well is shallower than settings.min_well_depth."""
        if self.settings.min_well_depth <= 0.0:
            return frozenset()
        depths = self.tumbling(part_id).regions.well_depths()
        return frozenset(int(i) for i in np.flatnonzero(depths < self.settings.min_well_depth))

    def _skipped_goals(self, part_id: str) -> list:
        """
        Return the poses a matrix computes no arc into: the transient ones (never a goal).

        Empty when the part's tumbling cannot be computed: the matrix is then complete.
        """
        try:
            return sorted(self.transient_poses(part_id))
        except TumblingError:
            return []

    def transient_poses(self, part_id: str) -> frozenset:
        """Poses in a well shallower than settings.transient_depth x the bounding radius."""
        if self.settings.transient_depth <= 0.0:
            return frozenset()
        return frozenset(self.tumbling(part_id).gauss.transient)

    def plan_lengths(self, part_id: str, matrix) -> np.ndarray:
        """
        Return the (m, m) fewest grasps as plan() plans them, from pose i to the class of pose j.

        The class of j: any pose a symmetry makes equal to j (0 from within it). Avoiding the
        shallow poses where that still reaches the class, through them where nothing else does,
        never through or to a transient pose (UNREACHABLE: none).
        """
        transient = self.transient_poses(part_id)
        avoiding = self._class_min(part_id, plan_lengths(
            matrix, avoid=self.shallow_poses(part_id) | transient))
        lengths = np.where(avoiding != UNREACHABLE, avoiding, self._class_min(
            part_id, plan_lengths(matrix, avoid=transient)))
        lengths[:, sorted(transient)] = UNREACHABLE
        return lengths

    def _plan_to_class(self, part_id, matrix, start, members, max_steps, allow_capturing,
                       avoid):
        """
        Return the fewest-grasp plan from ``start`` to any pose of ``members``, or None.

        The goal first: it wins ties, then the order given.
        """
        if start in members:
            return self._cached_plan(part_id, matrix, start, start, max_steps,
                                     allow_capturing, avoid)
        best = None
        for member in members:
            plan = self._cached_plan(part_id, matrix, start, member, max_steps,
                                     allow_capturing, avoid)
            if plan is not None and (best is None or len(plan.steps) < len(best.steps)):
                best = plan
        return best

    def _class_min(self, part_id, lengths):
        """
        Return (m, m) lengths with column j the fewest over the (non-transient) poses of j's class.

        The whole class is the target.
        """
        return class_lengths(lengths, self.pose_classes(part_id), self.transient_poses(part_id))

    def _cached_plan(self, part_id, matrix, start, goal, max_steps, allow_capturing, avoid):
        key = (part_id, matrix.mu, start, goal, max_steps, allow_capturing, avoid)
        with self._lock:
            if key in self._plans:
                self._plans.move_to_end(key)
                return self._plans[key]
        plan = shortest_plan(matrix, start, goal, max_steps=max_steps if max_steps > 0 else None,
                             avoid=avoid)
        with self._lock:
            current = self._parts.get(part_id)
            if current is not None and current.loaded is not None and \
                    matrix.part is current.loaded.model:
                self._plans[key] = plan
                while len(self._plans) > 64 * self.settings.cache_size:
                    self._plans.popitem(last=False)
        return plan
