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
Test the jaws' squeeze force (pivot_motion.squeeze_force) against Coulomb friction.

In PyBullet, at the chosen squeeze the notched block is lifted and carried without slipping
in the pads; at a squeeze whose pad friction 2 mu N is well below its weight m g it cannot be
lifted.
"""

import dataclasses
import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pytest

from pivot_executor.pivot_motion import (GRAVITY, bearing_damping, part_inertia,
                                         plan_pivot_motion, squeeze_force)
from pivot_workcell_sim.pivot_cycle import run_pivot_cycle
from pivot_workcell_sim.workcell import Workcell
from pivot_planner.core import load_part, stable_poses, transition_matrix
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.core.orientation import rest_rotation

MIN_SQUEEZE, MAX_SQUEEZE = cell_gripper().min_squeeze, cell_gripper().max_squeeze
PARTS = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
DENSITY, MU = 2700.0, 0.5      # the notched block's definition: aluminium on rubber pads


def _lift(squeeze):
    """
    Pivot the notched block from pose 0 to pose 2 with the jaws squeezing ``squeeze`` [N].

    Return the cycle's result and the part's mass [kg].
    """
    part = load_part(os.path.join(PARTS, 'notched_block.stl'), scale=0.001)
    poses = stable_poses(part, min_margin=5e-4)
    arc = transition_matrix(part, poses, mu=MU).transitions[0][2]
    assert arc.feasible
    mass = part.volume * DENSITY
    cell = Workcell()
    try:
        rotation = rest_rotation(poses[0].normal, 0.4)
        spot = np.array([0.82, -0.40, 0.0])
        position = spot + [0.0, 0.0, poses[0].com_height + 5e-4] - rotation @ part.com
        cell.add_part(1, 'notched_block', part, DENSITY, MU, position, rotation)
        cell.step(120)
        position, rotation, _, _ = cell.part_state(1)
        motion = plan_pivot_motion(position, rotation, arc.grasp, part, poses[2], 0.0,
                                   place_xy=(0.78, -0.57), squeeze=squeeze_force(mass, MU),
                                   damping=bearing_damping(part_inertia(part, DENSITY), mass,
                                                           arc.grasp))
        return run_pivot_cycle(cell, 1, dataclasses.replace(motion, squeeze=squeeze)), mass
    finally:
        cell.close()


@pytest.mark.slow
def test_the_chosen_squeeze_holds_the_part_and_one_below_its_weight_does_not():
    mass = load_part(os.path.join(PARTS, 'notched_block.stl'), scale=0.001).volume * DENSITY
    chosen = squeeze_force(mass, MU)
    # Independent truth, Coulomb: the two pads hold at most 2 mu N; lifting needs m g.
    assert 2.0 * MU * chosen > 4.0 * mass * GRAVITY
    held, _ = _lift(chosen)
    # Held, against the weak squeeze's drop (a slip of 0.19 m): the pads slip by millimetres as
    # they seat (1.6 mm on the convex hull, 4.7 mm on the convex decomposition's faces).
    assert held.held and not held.dropped and held.slip < 0.01, held
    weak = 0.6 * mass * GRAVITY / (2.0 * MU)     # friction 40 % short of the weight
    assert weak < chosen / 10.0
    slipped, _ = _lift(weak)
    assert not slipped.held or slipped.dropped or slipped.slip > 0.005, slipped


def test_a_light_part_gets_the_least_squeeze_and_a_heavy_one_the_gripper_limit():
    assert squeeze_force(0.0084, 0.6) == MIN_SQUEEZE
    assert squeeze_force(2.0, 0.5) == MAX_SQUEEZE


def test_the_squeeze_grows_with_the_weight_and_falls_with_the_friction():
    forces = [squeeze_force(mass, 0.5) for mass in (0.10, 0.12, 0.14, 0.16)]
    assert forces == sorted(forces) and len(set(forces)) == 4
    assert squeeze_force(0.15, 0.4) > squeeze_force(0.15, 0.6)


@pytest.mark.parametrize('mass, mu', [(0.0, 0.5), (-0.1, 0.5), (0.1, 0.0), (0.1, float('nan'))])
def test_a_massless_or_frictionless_part_is_refused_by_name(mass, mu):
    with pytest.raises(ValueError, match='mass .* and mu'):
        squeeze_force(mass, mu)


def test_the_limits_are_the_grippers():
    """Another gripper's squeeze limits bound the squeeze, not the cell's."""
    gentle = dataclasses.replace(cell_gripper(), min_squeeze=1.0, max_squeeze=3.0)
    assert squeeze_force(0.0084, 0.6, gentle) == 1.0
    assert squeeze_force(0.162, 0.5, gentle) == 3.0
    assert (MIN_SQUEEZE, MAX_SQUEEZE) == (5.0, 15.0)   # config/gripper.yaml
