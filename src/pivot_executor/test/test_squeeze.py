"""The jaws' squeeze force from the part's weight and pad friction (pivot_motion.squeeze_force)."""

import dataclasses
import math

import pytest

from pivot_executor.pivot_motion import GRAVITY, SQUEEZE_SAFETY, squeeze_force
from pivot_planner.core.gripper import cell_gripper

MIN_SQUEEZE, MAX_SQUEEZE = cell_gripper().min_squeeze, cell_gripper().max_squeeze


def test_a_heavy_part_is_held_by_friction_with_the_safety_factor():
    # 162 g at mu 0.5 (the notched block): between the limits, so the two pads' friction
    # 2 mu N is exactly the safety factor times the weight.
    mass, mu = 0.162, 0.5
    force = squeeze_force(mass, mu)
    assert MIN_SQUEEZE < force < MAX_SQUEEZE
    assert math.isclose(2.0 * mu * force, SQUEEZE_SAFETY * mass * GRAVITY, rel_tol=1e-12)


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
