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
Test tumbling, pose probabilities and planning with poses filtered by min_margin.

On every pybullet_data mesh that loads as a part, against the unfiltered flow, the
event-driven tumble, a time-stepped gradient descent and brute-force passes on a fine
lattice.

A well (hull facet with the COG inside) dropped by the margin is left over the lowest pass out
of it (core/energy_wells.py). Before that, diff_pinion at min_margin 0.05 raised
TumblingError: tumbling cycle through ('facet', 332).
"""

import functools
import os

import numpy as np
import pybullet_data
import pytest
from scipy.spatial import cKDTree

from part_builders import random_extrusion, mesh_part
from pivot_planner.core import (gauss_map, load_part, plans_to_goal, settled_pose,
                                stable_poses, tumble)
from pivot_planner.core.capturing_grasps import fibonacci_sphere
from test_tumbling import _gradient_descent, _random_directions

DATA = pybullet_data.getDataPath()
# Every mesh of pybullet_data's differential and toys, and the other single closed meshes,
# that load_part accepts and that have a stable pose (the rest are refused with a clear
# error: open or non-manifold meshes, several bodies, a COG outside every facet).
MESHES = ['differential/diff_arm.stl', 'differential/diff_carrier.stl',
          'differential/diff_carrier_cover.stl', 'differential/diff_leftshaft.stl',
          'differential/diff_motor_cover.stl', 'differential/diff_pinion.stl',
          'differential/diff_rightshaft.stl', 'differential/diff_ring.stl',
          'differential/diff_side.stl', 'differential/diff_spider.stl',
          'differential/diff_spider_shaft.stl', 'differential/diff_stand.stl',
          'toys/concave_box.obj', 'toys/shape_sorter.obj', 'cube.obj', 'jenga/jenga.obj',
          'bunny.obj', 'torus/torus_textured.obj', 'stone.obj']
MARGINS = [0.0, 0.02, 0.05, 0.1]    # mesh units, as the part definitions' min_margin


@functools.lru_cache(maxsize=None)
def _part(name):
    return load_part(os.path.join(DATA, name))


@functools.lru_cache(maxsize=None)
def _poses(name, margin):
    return stable_poses(_part(name), min_margin=margin)


_MAPS = {}


def _gauss(name, margin):
    """Return the Gauss map of the poses at ``margin``, built once per distinct pose set."""
    poses = _poses(name, margin)
    key = (name, tuple(np.round([pose.normal for pose in poses], 9).ravel().tolist()))
    if key not in _MAPS:
        _MAPS[key] = gauss_map(_part(name), poses)
    return _MAPS[key]


def _well_of_pose(gauss):
    """(m,) the index in gauss.wells of each pose."""
    return np.array([gauss.facet_well[int(np.argmax(gauss.facet_normals @ pose.normal))]
                     for pose in gauss.poses])


def test_pinion_at_min_margin_five_hundredths_tumbles():
    """The issue's case: it raised TumblingError (a cycle through facet 332)."""
    gauss = _gauss('differential/diff_pinion.stl', 0.05)
    assert gauss.m == 112
    assert gauss.probabilities().sum() == pytest.approx(1.0, abs=1e-9)
    dropped = [well for well in gauss.wells if well.pose_id < 0]
    assert len(dropped) == 327 - 112
    assert all(well.exit_configuration is not None and 0 <= well.rolls_into < gauss.m
               for well in dropped)


@pytest.mark.parametrize('margin', MARGINS)
@pytest.mark.parametrize('name', MESHES)
def test_filtered_probabilities_are_the_unfiltered_basins_rolled_on(name, margin):
    """
    Check that filtered probabilities are the unfiltered basins rolled on.

    Each pose's probability is the unfiltered probability of the wells that roll into it; where
    the margin drops nothing they are the unfiltered probabilities.
    """
    gauss, full = _gauss(name, margin), _gauss(name, 0.0)
    probability, unfiltered = gauss.probabilities(), full.probabilities()
    # (the sector areas of a real CAD mesh's thousands of slivers sum to 4 pi within 1e-6)
    assert probability.sum() == pytest.approx(1.0, abs=1e-6)
    assert (probability >= 0.0).all()
    full_well = _well_of_pose(full)
    expected = np.zeros(gauss.m)
    np.add.at(expected, [gauss.wells[w].rolls_into for w in full_well], unfiltered)
    np.testing.assert_allclose(probability, expected, atol=1e-9)
    if gauss.m == full.m:
        np.testing.assert_allclose(probability, unfiltered, atol=1e-12)
    # A kept pose keeps its unfiltered basin; a dropped well's basin goes where it rolls.
    q = _random_directions(300, seed=5)
    before, after = settled_pose(full, q), settled_pose(gauss, q)
    rolled = np.array([gauss.wells[w].rolls_into for w in full_well])
    assert (after == rolled[before]).all()


@pytest.mark.parametrize('margin', MARGINS[1:])
@pytest.mark.parametrize('name', MESHES)
def test_tumble_ends_where_the_sectors_say(name, margin):
    """
    Check that the tumble ends where the sectors say.

    The event-driven tumble (which climbs out of a dropped well over its pass) ends on a kept
    pose, the one the exact sectors give.
    """
    gauss = _gauss(name, margin)
    q = _random_directions(40, seed=9)
    paths = [tumble(gauss, x) for x in q]
    ends = np.array([path.pose_id for path in paths])
    assert ((0 <= ends) & (ends < gauss.m)).all()
    assert (ends == settled_pose(gauss, q)).all()
    for path in paths:
        assert path.features[-1].kind == 'facet'
        assert gauss.facet_pose[path.features[-1].index[0]] == path.pose_id
        turn = path.rotation
        # (exact to 1e-9 on clean meshes; a CAD mesh's near-degenerate vertex contacts leave
        # up to 1e-5, with or without a filter)
        np.testing.assert_allclose(turn.T @ path.start, gauss.poses[path.pose_id].normal,
                                   atol=1e-5)


@pytest.mark.parametrize('margin', MARGINS)
@pytest.mark.parametrize('name', MESHES)
def test_drops_are_planned_to_the_most_likely_pose(name, margin):
    """
    Plan from where random drops come to rest to the most likely pose.

    Every start the tumble predicts is a pose of the filtered set, and each plan's steps are
    transitions that hold at the plan's friction.
    """
    part, poses, gauss = _part(name), _poses(name, margin), _gauss(name, margin)
    goal = int(np.argmax(gauss.probabilities()))
    plans, _ = plans_to_goal(part, poses, goal, mu=0.5)
    starts = {tumble(gauss, x).pose_id for x in _random_directions(20, seed=2)}
    assert plans[goal] is not None
    for start in starts:
        plan = plans[start]
        if plan is None:
            continue
        assert plan.poses[0] == start and plan.poses[-1] == goal
        for step in plan.steps:
            # A pivot about a = s x f (Eq. 1), held by friction, with contacts on the part.
            s, f = poses[step.from_id].normal, poses[step.to_id].normal
            grasp = step.grasp
            assert grasp.required_mu <= 0.5
            assert abs(grasp.axis @ s) < 1e-9 and abs(grasp.axis @ f) < 1e-9
            np.testing.assert_allclose(grasp.configuration, f, atol=1e-9)


# --- against independent references on small parts ----------------------------------------

DROPPING = {
    # random star extrusions whose marginal facets a min_margin drops (one, or two that
    # may neighbour each other), part units
    'one_dropped': (3, 1.0),
    'two_dropped': (3, 5.0),
    'another': (6, 3.0),
}


@functools.lru_cache(maxsize=None)
def _dropping(name):
    seed, margin = DROPPING[name]
    part = mesh_part(random_extrusion(seed))
    return part, gauss_map(part), gauss_map(part, stable_poses(part, min_margin=margin))


@pytest.mark.parametrize('name', sorted(DROPPING))
def test_dropped_wells_roll_over_the_lowest_lattice_pass(name):
    """
    Check that dropped wells roll over the lowest pass found on a lattice.

    Brute force: on a 0.5 deg lattice labelled by the unfiltered flow, the lowest point where a
    neighbour pair straddles the boundary between two basins is their pass; merging each group
    of dropped basins over its lowest pass out gives the filtered labels.
    """
    part, full, gauss = _dropping(name)
    assert gauss.m < full.m
    lattice = fibonacci_sphere(np.radians(0.5))
    labels = settled_pose(full, lattice)
    pairs = cKDTree(lattice).query_pairs(np.radians(0.5) * 1.6, output_type='ndarray')
    split = pairs[labels[pairs[:, 0]] != labels[pairs[:, 1]]]
    h = full.height(lattice)
    height = np.maximum(h[split[:, 0]], h[split[:, 1]])
    passes = {}
    for (i, j), level in zip(labels[split].tolist(), height.tolist()):
        key = (min(i, j), max(i, j))
        passes[key] = min(passes.get(key, np.inf), level)
    kept = np.array([full.wells[w].pose_id >= 0 and gauss.wells[w].stays
                     for w in _well_of_pose(full)])
    # Groups of dropped basins take their lowest lattice pass out until each has a kept one.
    group = list(range(full.m))
    goes_to = {}
    for (i, j), level in sorted(passes.items(), key=lambda item: item[1]):
        gi, gj = group[i], group[j]
        if gi == gj:
            continue
        has_i = any(kept[k] for k in range(full.m) if group[k] == gi)
        has_j = any(kept[k] for k in range(full.m) if group[k] == gj)
        if has_i and has_j:
            continue
        dying, living, across = (gi, gj, j) if not has_i else (gj, gi, i)
        for k in range(full.m):
            if group[k] == dying:
                goes_to.setdefault(k, across)
                group[k] = living
    final = np.arange(full.m)
    for k in range(full.m):
        while not kept[final[k]]:
            final[k] = goes_to[final[k]]
    new_id = {w: gauss.wells[w].pose_id for w in range(len(gauss.wells))}
    full_well = _well_of_pose(full)
    expected = np.array([new_id[full_well[k]] for k in final])
    assert (settled_pose(gauss, lattice) == expected[labels]).all()
    # The pass each dropped well leaves by is the lowest straddling pair, to lattice spacing.
    for k in np.flatnonzero(~kept):
        well = gauss.wells[full_well[k]]
        exit_height = float(full.height(well.exit_configuration)[0])
        lowest = min(level for key, level in passes.items() if k in key)
        assert exit_height <= lowest + 1e-9 * part.size
        assert lowest - exit_height <= np.radians(0.8) * part.size


@pytest.mark.parametrize('name', sorted(DROPPING))
def test_filtered_tumble_matches_gradient_descent_rolled_on(name):
    """
    Check the filtered tumble against a gradient descent rolled on.

    A time-stepped steepest descent ends in a well; rolled on over its pass it is the pose the
    event-driven tumble ends on; the exact areas match a dense sample.
    """
    _, full, gauss = _dropping(name)
    q = _random_directions(60, seed=13)
    stepped = _gradient_descent(full, q)
    assert (stepped >= 0).all()
    full_well = _well_of_pose(full)
    rolled = np.array([gauss.wells[w].rolls_into for w in full_well])[stepped]
    event_driven = np.array([tumble(gauss, x).pose_id for x in q])
    assert (event_driven == rolled).mean() >= 0.95
    dense = _random_directions(200000, seed=4)
    probability = gauss.probabilities()
    frequency = np.bincount(settled_pose(gauss, dense), minlength=gauss.m) / len(dense)
    sigma = np.sqrt(probability * (1 - probability) / len(dense))
    assert (np.abs(frequency - probability) <= 5 * sigma + 1e-4).all()
