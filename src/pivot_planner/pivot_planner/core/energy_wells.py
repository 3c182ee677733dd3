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
Energy wells of a part: the local minima of the COG height h and the passes between them.

Every hull facet with the COG projected strictly inside it is a local minimum of h on the
sphere of configurations (a *well*), and its basin is the set of configurations that descend
to it. Two basins meet at saddles (edge balance points). Not every well is a pose a part
stays in: a facet dropped by ``min_margin`` is too marginal to trust, and a *transient* well
(a rim facet of a tessellated round part) is so shallow that the part rolls out of it. Such
a well must still be a state the flow can leave consistently: the part leaves it over the
lowest pass out of it, into the basin on the other side, and its probability mass goes to
wherever it ends.

This is the merge tree of the basins (0-dimensional persistence, the watershed): passes are
taken in ascending height; the first pass out of a component of basins is its lowest way out.
When two components meet there, the younger (the one whose deepest kept well is higher)
dies: its well depth is the pass height minus its rest height. A component without a kept
well always dies at its first pass. A kept well that dies shallower than the transient depth
is transient: it and everything already merged into it roll on, over that pass, into the
basin beyond. The deepest kept well never dies (its depth is infinite).

Depths measured this way are those of the well a pose heads: the side of a tessellated
cylinder is many rim facets, each a shallow well of its own, but together one deep well (the
part lies on its side and rolls), headed by the lowest rim facet; the other rim facets give
their mass to it. All heights are in part units.
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from .errors import InvalidArgumentError, TumblingError

__all__ = ['EnergyWell', 'WellMerge', 'merge_wells', 'well_records', 'DEFAULT_TRANSIENT_DEPTH']

# A pose whose well is shallower than this fraction of the part's bounding radius is
# transient (chosen from the PyBullet drop study, docs/transient_poses.md).
DEFAULT_TRANSIENT_DEPTH = 0.02


@dataclass(frozen=True)
class EnergyWell:
    """
    One local minimum of h: the part at rest on hull facet ``facet``.

    height : COG height at rest;  depth : the lowest pass out of the well it heads minus
    ``height`` (inf for the deepest well);  pose_id : the stable pose it is (-1: not one of
    the poses, dropped by min_margin);  rolls_into : the pose a part in this well ends on
    (``pose_id`` itself for a pose that is not transient);  exit_configuration (3,) and
    exit_facet : the pass it leaves by and the facet just beyond it (None and -1 when it
    stays), exit_edge : the hull edge of that pass.
    """

    facet: int
    normal: np.ndarray
    height: float
    depth: float
    pose_id: int
    rolls_into: int
    exit_configuration: Optional[np.ndarray]
    exit_facet: int
    exit_edge: Tuple[int, ...] = ()       # the hull edge (corner ids) the pass balances on

    @property
    def stays(self) -> bool:
        """Whether a part in this well stays there (a pose that is not transient)."""
        return self.exit_configuration is None

    @property
    def transient(self) -> bool:
        """Tell whether this is a stable pose whose well is too shallow to keep the part."""
        return self.pose_id >= 0 and not self.stays


@dataclass(frozen=True)
class WellMerge:
    """
    The merge tree's outcome, per well (arrays of length w).

    target : the well a part in each well ends in (itself when it stays)
    depth : the well depth at which each well died (inf: never; see module docstring)
    exit_pass : the pass (index into the passes given) each leaving well leaves by, -1
    across : the well on the far side of that pass, -1
    """

    target: np.ndarray
    depth: np.ndarray
    exit_pass: np.ndarray
    across: np.ndarray


def merge_wells(heights, kept, pass_wells, pass_heights, transient_depth: float) -> WellMerge:
    """
    Merge the basins over their lowest passes (see the module docstring).

    heights : (w,) float rest heights;  kept : (w,) bool the wells that are poses;
    pass_wells : (s, 2) int the wells on the two sides of each pass (saddle);
    pass_heights : (s,) float;  transient_depth : absolute, a kept well that dies shallower
    than this is transient (0: none is).
    """
    heights = np.asarray(heights, dtype=np.float64)
    kept = np.asarray(kept, dtype=bool)
    pass_wells = np.asarray(pass_wells, dtype=np.int64).reshape(-1, 2)
    pass_heights = np.asarray(pass_heights, dtype=np.float64)
    if not np.isfinite(transient_depth) or transient_depth < 0.0:
        raise InvalidArgumentError(f'transient depth must be finite and >= 0, got '
                                   f'{transient_depth!r}')
    n = len(heights)
    if not kept.any():
        raise TumblingError('no well is a stable pose: nothing for the others to roll into')
    parent = np.arange(n)
    head = np.where(kept, np.arange(n), -1)          # per root: its deepest kept well
    lowest = heights.copy()                            # per root: its lowest well
    pending = {int(w): [int(w)] for w in np.flatnonzero(~kept)}   # per root: wells to move
    pointer = np.full(n, -1)
    exit_pass = np.full(n, -1)
    depth = np.full(n, np.inf)

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    # Equal heights (the rim facets of a round part, up to rounding) rank by index, as the
    # pose ids do, so that the lowest id heads a group of equal wells.
    rank = np.round(heights / max(float(np.abs(heights).max()), 1e-300), 9)

    def younger(a, b):
        """Return the root of the two that dies where they meet."""
        ha, hb = head[a], head[b]
        if (ha < 0) != (hb < 0):
            return a if ha < 0 else b
        key_a = (rank[ha], ha) if ha >= 0 else (lowest[a], a)
        key_b = (rank[hb], hb) if hb >= 0 else (lowest[b], b)
        return a if key_a > key_b else b

    for s in np.argsort(pass_heights, kind='stable').tolist():
        a, b = int(pass_wells[s, 0]), int(pass_wells[s, 1])
        ra, rb = find(a), find(b)
        if ra == rb:
            continue
        dying = younger(ra, rb)
        living = rb if dying == ra else ra
        across = b if dying == ra else a
        level = float(pass_heights[s])
        moving = pending.pop(dying, [])
        top = int(head[dying])
        if top >= 0:
            depth[top] = level - heights[top]
            if depth[top] < transient_depth:
                moving.append(top)
        for w in moving:
            pointer[w] = across
            exit_pass[w] = s
            depth[w] = level - heights[w]
        parent[dying] = living
        lowest[living] = min(lowest[living], lowest[dying])
    roots = {find(x) for x in range(n)}
    if any(head[r] < 0 for r in roots):
        raise TumblingError('a group of wells has no pass to a stable pose: the hull\'s '
                            'basins are not connected')
    target = np.arange(n)
    for w in range(n):
        x, steps = w, 0
        while pointer[x] >= 0:
            x = pointer[x]
            steps += 1
            if steps > n:
                raise TumblingError(f'well {w} rolls on in a cycle')
        target[w] = x
    across = np.where(exit_pass >= 0, pointer, -1)
    return WellMerge(target, depth, exit_pass, across)


def well_records(facets: Sequence[int], normals, heights, pose_ids, merge: WellMerge,
                 pass_wells, pass_configurations, pass_facets,
                 pass_edges) -> Tuple[EnergyWell, ...]:
    """
    Return the EnergyWell of each well from the merge.

    pass_wells, pass_facets : (s, 2) int the wells on the two sides of each pass and the facets
    at the pass's arc ends on those sides; pass_configurations : (s, 3) float the balance points.
    """
    records = []
    for w, facet in enumerate(facets):
        s = int(merge.exit_pass[w])
        configuration, far, edge = None, -1, ()
        if s >= 0:
            edge = tuple(int(i) for i in pass_edges[s])
            configuration = np.asarray(pass_configurations[s], dtype=np.float64)
            side = 1 if int(merge.across[w]) == int(pass_wells[s][1]) else 0
            far = int(pass_facets[s][side])
        records.append(EnergyWell(int(facet), np.asarray(normals[w]), float(heights[w]),
                                  float(merge.depth[w]), int(pose_ids[w]),
                                  int(pose_ids[int(merge.target[w])]), configuration, far,
                                  edge))
    return tuple(records)
