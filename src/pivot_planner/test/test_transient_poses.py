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
Test transient poses: wells too shallow against the part's size to keep it.

The rim facets of a tessellated round part, against analytic truth for a cylinder and
prisms, the merge tree on hand-built wells, and the planner library's and CLI's handling of
them.
"""

import json

import numpy as np
import pytest
import trimesh

from part_builders import mesh_part
from pivot_planner import cli
from pivot_planner.core import (DEFAULT_TRANSIENT_DEPTH, InvalidArgumentError,
                                UnreachableGoalError, capture_regions, capturing_grasps,
                                gauss_map, settled_pose, transition_matrix, tumble)
from pivot_planner.core.energy_wells import merge_wells
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

RADIUS, HEIGHT, SECTIONS = 10.0, 30.0, 64


@pytest.fixture(scope='module')
def cylinder():
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=HEIGHT, sections=SECTIONS)
    part = mesh_part(mesh)
    return part, gauss_map(part), gauss_map(part, transient_depth=DEFAULT_TRANSIENT_DEPTH)


def _ends(gauss):
    return [pose.id for pose in gauss.poses if abs(pose.normal[2]) > 0.999]


def test_tessellated_cylinder_has_two_ends_and_one_side(cylinder):
    """
    Check that a tessellated cylinder has two ends and one side.

    64 rim facets and two ends are 66 wells; 63 rim facets are transient and give their mass to
    the lowest-id rim facet, which heads the side: one physical pose (the part lies on its side
    and rolls). The side's mass is the smooth cylinder's: an end's basin is the cone where the
    COG is inside the rim, of half-angle atan(r / (h / 2)).
    """
    _, full, gauss = cylinder
    assert full.m == gauss.m == SECTIONS + 2
    assert full.transient == ()
    ends = _ends(gauss)
    assert len(ends) == 2 and len(gauss.transient) == SECTIONS - 1
    side = sorted(set(range(gauss.m)) - set(ends) - set(gauss.transient))
    assert side == [0]
    assert set(gauss.rolls_into[list(gauss.transient)]) == {0}
    probability = gauss.probabilities()
    assert probability[list(gauss.transient)].max() == 0.0
    assert probability.sum() == pytest.approx(1.0, abs=1e-9)
    cone = np.cos(np.arctan2(RADIUS, HEIGHT / 2))
    assert probability[0] == pytest.approx(cone, abs=1e-3)
    for end in ends:
        assert probability[end] == pytest.approx((1 - cone) / 2, abs=1e-3)
    # The side collects exactly what the rim facets had without the threshold.
    rim = [pose.id for pose in full.poses if pose.id not in ends]
    assert probability[0] == pytest.approx(full.probabilities()[rim].sum(), abs=1e-12)


def test_cylinder_well_depths_are_the_analytic_rises(cylinder):
    """
    Check that the cylinder's well depths are the analytic rises.

    A rim facet lies r cos(pi/n) from the axis and its pass is the rim edge at r; the side's
    lowest pass is over a rim facet's edge on an end, sqrt(r cos(pi/n))^2 + (h/2)^2) from the
    COG.
    """
    _, _, gauss = cylinder
    inner = RADIUS * np.cos(np.pi / SECTIONS)
    depths = gauss.well_depths
    np.testing.assert_allclose(depths[list(gauss.transient)], RADIUS - inner, rtol=1e-6)
    assert (depths[list(gauss.transient)] < DEFAULT_TRANSIENT_DEPTH * gauss.bounding_radius).all()
    regions = capture_regions(gauss)
    assert regions.well_depths()[0] == pytest.approx(np.hypot(inner, HEIGHT / 2) - inner,
                                                     rel=1e-6)
    np.testing.assert_allclose(regions.well_depths()[list(gauss.transient)], RADIUS - inner,
                               rtol=1e-6)
    # A transient pose's capture region is empty.
    rim_normal = gauss.poses[gauss.transient[0]].normal
    assert not regions.contains(gauss.transient[0], rim_normal[None, :]).any()


def test_a_part_near_a_rim_facet_rolls_to_the_side_pose(cylinder):
    _, _, gauss = cylinder
    rng = np.random.default_rng(7)
    q = rng.normal(size=(300, 3))
    q /= np.linalg.norm(q, axis=1)[:, None]
    labels = settled_pose(gauss, q)
    assert not set(labels.tolist()) & set(gauss.transient)
    for x, label in zip(q[:60], labels[:60]):
        path = tumble(gauss, x)
        assert path.pose_id == label
        np.testing.assert_allclose(path.rotation.T @ x, gauss.poses[label].normal, atol=1e-9)
    for pose_id in gauss.transient[:8]:
        normal = gauss.poses[pose_id].normal
        assert tumble(gauss, normal).pose_id == 0


@pytest.mark.parametrize('sections', [6, 8])
def test_prism_faces_are_not_transient(sections):
    """
    Check that prism faces are not transient.

    A hexagonal or octagonal prism's side faces are wells of r (1 - cos(pi / n)), 5 to 9 % of
    the bounding radius: real poses.
    """
    gauss = gauss_map(mesh_part(trimesh.creation.cylinder(radius=RADIUS, height=HEIGHT,
                                                          sections=sections)),
                      transient_depth=DEFAULT_TRANSIENT_DEPTH)
    assert gauss.m == sections + 2 and gauss.transient == ()
    probability = gauss.probabilities()
    sides = [pose.id for pose in gauss.poses if abs(pose.normal[2]) < 1e-6]
    np.testing.assert_allclose(probability[sides], probability[sides[0]], atol=1e-9)


def test_capturing_grasps_leave_out_transient_starts_and_goals(cylinder):
    # The three resting poses (side, two ends): the same grasps as asked pair by pair, and no
    # grasp from or into a rim facet (the part rolls on from one; its capture region is
    # empty). The rim facets were 63 of the 66 starts' lattices.
    part, _, gauss = cylinder
    regions = capture_regions(gauss)
    resting = [0] + _ends(gauss)
    captures = capturing_grasps(part, gauss.poses, regions, resolution=np.radians(8.0))
    assert sorted(captures) == sorted((i, j) for i in resting for j in resting if i != j)
    for (i, j), capture in captures.items():
        alone = capturing_grasps(part, gauss.poses, regions, resolution=np.radians(8.0),
                                 pairs=[(i, j)])[(i, j)]
        assert (capture is None) == (alone is None)
        if capture is not None:
            assert capture.required_mu == pytest.approx(alone.required_mu, abs=1e-12)
    # Asked for, a pair with a transient goal has none (an empty capture region).
    rim = gauss.transient[0]
    assert capturing_grasps(part, gauss.poses, regions, resolution=np.radians(8.0),
                            pairs=[(resting[1], rim)])[(resting[1], rim)] is None


def test_a_matrix_skipping_transient_goals_keeps_every_other_arc(cylinder):
    # Arcs into the 63 rim facets are left out (no grasp); every other arc, from a rim facet
    # too, is the complete matrix's, grasp for grasp.
    part, _, gauss = cylinder
    full = transition_matrix(part, gauss.poses, 0.5)
    skipped = transition_matrix(part, gauss.poses, 0.5, skip_goals=gauss.transient)
    transient = set(gauss.transient)
    for i in range(gauss.m):
        for j in range(gauss.m):
            if i == j:
                assert skipped.transitions[i][j] is None
            elif j in transient:
                assert skipped.transitions[i][j].grasp is None
                assert not skipped.transitions[i][j].accessible
            else:
                a, b = full.transitions[i][j].grasp, skipped.transitions[i][j].grasp
                assert (a is None) == (b is None)
                if a is not None:
                    assert b.required_mu == a.required_mu
                    assert np.array_equal(b.axis, a.axis)
    required = full.required_mu()
    required[:, sorted(transient)] = np.inf
    np.fill_diagonal(required, np.nan)
    assert np.array_equal(skipped.required_mu(), required, equal_nan=True)


def test_transient_depth_is_checked():
    part = mesh_part(trimesh.creation.box(extents=(1.0, 2.0, 3.0)))
    for bad in (-0.1, float('nan'), float('inf'), True, '0.1'):
        with pytest.raises(InvalidArgumentError, match='transient_depth'):
            gauss_map(part, transient_depth=bad)


# --- the merge tree on hand-built wells -----------------------------------------------------

def test_merge_keeps_deep_wells_and_rolls_shallow_ones_over_their_lowest_pass():
    """
    Keep deep wells and roll shallow ones over their lowest pass.

    Wells 0 .. 3 (heights 0, 1.1, 1, 2) on a line, passes 0-1 at 5, 1-2 at 1.2, 2-3 at 3;
    threshold 0.5.
    """
    heights = [0.0, 1.1, 1.0, 2.0]
    passes = [(0, 1), (1, 2), (2, 3)]
    levels = [5.0, 1.2, 3.0]
    merge = merge_wells(heights, [True] * 4, passes, levels, transient_depth=0.5)
    # At 1.2 wells 1 and 2 meet: 1 is higher (younger) and dies with depth 0.1 -> into 2.
    assert merge.target.tolist() == [0, 2, 2, 3]
    assert merge.depth[1] == pytest.approx(0.1)
    # Well 3 dies at 3 into the {1, 2} group (depth 1.0, kept); {1, 2} at 5 (depth 4, kept).
    assert merge.depth[3] == pytest.approx(1.0) and merge.depth[2] == pytest.approx(4.0)
    assert np.isinf(merge.depth[0])


def test_merge_of_two_dropped_neighbours_leaves_by_their_lowest_pass_out():
    """
    Let two dropped neighbours leave by their lowest pass out.

    Dropped wells 1 and 2 share their lowest pass: together they leave by the lowest pass out of
    the pair, to well 3, not to well 0 (whose pass is higher).
    """
    heights = [0.0, 1.0, 1.0, 0.5]
    passes = [(0, 1), (1, 2), (2, 3)]
    levels = [4.0, 1.1, 2.0]
    kept = [True, False, False, True]
    merge = merge_wells(heights, kept, passes, levels, transient_depth=0.0)
    assert merge.target.tolist() == [0, 3, 3, 3]
    # Well 2 first joins 1 (pass 1); the pair then leaves by pass 2, to well 3.
    assert merge.exit_pass[2] == 1 and merge.exit_pass[1] == 2


def test_merge_needs_a_pose():
    with pytest.raises(Exception, match='no well is a stable pose'):
        merge_wells([0.0, 1.0], [False, False], [(0, 1)], [2.0], 0.0)


# --- the planner library and the CLI ----------------------------------------------------------

@pytest.fixture(scope='module')
def cylinder_library(tmp_path_factory):
    directory = tmp_path_factory.mktemp('parts')
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=HEIGHT, sections=SECTIONS)
    mesh.export(str(directory / 'roller.stl'))
    (directory / 'roller.yaml').write_text('mesh: roller.stl\nunits: 0.001\nmu: 0.6\n')
    return directory


@pytest.mark.slow
def test_library_refuses_a_transient_goal_and_never_passes_one(cylinder_library):
    library = PartsLibrary(PlannerSettings(str(cylinder_library), min_well_depth=0.0))
    gauss = library.tumbling('roller').gauss
    assert len(gauss.transient) == SECTIONS - 1
    transient = gauss.transient[0]
    with pytest.raises(UnreachableGoalError, match=f'pose {transient} .* is transient.*'
                                                   f'rolls on to pose 0'):
        library.plan('roller', transient, start_pose=0)
    end = _ends(gauss)[0]
    result = library.plan('roller', 0, start_pose=end)
    assert not set(result.plan.poses) & set(gauss.transient)
    # Without the threshold, the same rim facet is a goal like any other.
    plain = PartsLibrary(PlannerSettings(str(cylinder_library), min_well_depth=0.0,
                                         transient_depth=0.0))
    assert plain.plan('roller', transient, start_pose=end).plan.goal == transient


def test_cli_poses_reports_transient_poses(cylinder_library, tmp_path, capsys):
    out = tmp_path / 'poses.json'
    assert cli.main(['poses', str(cylinder_library / 'roller.stl'), '--json', str(out)]) == 0
    assert f'{SECTIONS - 1} transient poses' in capsys.readouterr().out
    document = json.loads(out.read_text())
    assert document['transient_depth'] == DEFAULT_TRANSIENT_DEPTH
    entries = document['stable_poses']
    assert sum(entry['transient'] for entry in entries) == SECTIONS - 1
    assert all(entry['rolls_into'] == 0 and entry['probability'] == 0.0
               and 0.0 < entry['well_depth'] < 0.02 for entry in entries if entry['transient'])
    assert cli.main(['poses', str(cylinder_library / 'roller.stl'), '--transient-depth', '0',
                     '--json', str(out)]) == 0
    assert not any(entry['transient'] for entry in json.loads(out.read_text())['stable_poses'])


def test_cli_refuses_a_bad_transient_depth(cylinder_library, capsys):
    assert cli.main(['poses', str(cylinder_library / 'roller.stl'),
                     '--transient-depth', '-1']) == 2
    assert 'transient_depth must be a finite number >= 0' in capsys.readouterr().err
