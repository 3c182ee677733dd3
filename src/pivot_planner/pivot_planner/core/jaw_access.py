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
Where the real jaws can take a grasp of a family: the pads seat, the open jaws come down.

A grasp family (grasp_plane) holds every grasp line of one axis direction, by its hang
distance lambda; the paper's optimum is the least-friction one. The real jaws come down open
beside the part and close on it, so a grasp they can take must also leave room for that
(core.pad_seating): the pads seat on their contact faces (transfer grasps, GripperLimits.
pad_half_size), and the open pads and fingers come down without landing on the part (pivot
and transfer grasps, GripperLimits.open_jaws; not yet the capturing grasps).
``best_grasp_where`` tries the family's hang distances on a grid and keeps the best that
passes; ``jaws_clear`` is the descent test of one grasp.
"""

from typing import Callable, Optional

import numpy as np

from .grasp_plane import Grasp, GraspFamily, GraspInterval
from .pad_seating import SPACING_OF_REACH, OpenJaws, jaws_come_down
from .part_model import PartModel
from .tolerances import Tolerances

__all__ = ['GRID_SAMPLES', 'best_grasp_where', 'hang_grid', 'jaws_clear']

GRID_SAMPLES = 24   # at most this many hang distances tried per family


def jaws_clear(part: PartModel, contact_positive, contact_negative, axis, up,
               jaws: OpenJaws, tolerance: float) -> bool:
    """Tell whether both open jaws come down beside the contacts (pad_seating.jaws_come_down)."""
    return jaws_come_down(part, contact_positive, axis, up, jaws, tolerance) and \
        jaws_come_down(part, contact_negative, -np.asarray(axis, dtype=np.float64), up, jaws,
                       tolerance)


def hang_grid(family: GraspFamily, half_size: float):
    """
    Return the hang distances a family's grasps are tried at: (grid, intervals, inside, step).

    A quarter of the pads' half size apart (at most GRID_SAMPLES; ``step`` apart) over the
    family's accessible intervals from lambda = 0 up, each point's interval index and whether
    it lies in one; None if the family has none.
    """
    if not family.accessible:
        return None
    bounds = family.interval_bounds
    low, high = max(float(bounds[0, 0]), 0.0), float(bounds[-1, 1])
    if high <= low:
        return None
    step = max(SPACING_OF_REACH * half_size, (high - low) / GRID_SAMPLES)
    grid = low + step * (np.arange(int(np.ceil((high - low) / step))) + 0.5)
    where = np.searchsorted(bounds[:, 1], grid)
    inside = (where < len(bounds))
    inside[inside] = grid[inside] >= bounds[where[inside], 0]
    return grid, where, inside, step


def best_grasp_where(family: GraspFamily, half_size: float,
                     fits: Callable[[float, np.ndarray], bool],
                     tolerances: Tolerances) -> Optional[Grasp]:
    """
    Return the family's best grasp whose hang passes ``fits(hang, faces)``, or None.

    Hang distances on hang_grid; of those that fit, those of least friction (tied within
    friction_tie), and of their runs of neighbouring grid points the longest (the higher of
    equal ones); the grasp is at the run's middle point, its interval the run. ``faces``: the
    (+, -) contact faces at that hang.
    """
    grid_of = hang_grid(family, half_size)
    if grid_of is None:
        return None
    grid, where, inside, step = grid_of
    mu = family.interval_mu
    least = float(mu.min())
    tie = tolerances.friction_tie * max(1.0, least)
    tier = np.full(len(grid), np.inf)
    for k in np.flatnonzero(inside):
        if fits(float(grid[k]), family.interval_faces[where[k]]):
            value = float(mu[where[k]])
            tier[k] = least if value <= least + tie else value
    best = float(tier.min())
    if not np.isfinite(best):
        return None
    chosen = None     # (length, last index) of the longest run of the best tier, higher on ties
    run = 0
    for k in range(len(grid)):
        run = run + 1 if tier[k] == best else 0
        if run and (chosen is None or run >= chosen[0]):
            chosen = (run, k)
    run, last = chosen
    first = last - run + 1
    middle = (first + last) // 2 if run % 2 else (first + last + 1) // 2
    hang = float(grid[middle])
    interval = int(where[middle])
    positive, negative = family.contacts_at(hang)
    faces = family.interval_faces[interval]
    required = float(mu[interval])
    return Grasp(contact_positive=positive, contact_negative=negative, axis=family.axis,
                 configuration=family.configuration, hang_distance=hang,
                 interval=GraspInterval(float(grid[first] - 0.5 * step),
                                        float(grid[last] + 0.5 * step), int(faces[0]),
                                        int(faces[1]), required),
                 required_mu=required)
