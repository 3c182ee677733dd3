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
Test the feedability report (core.feedability, pivot-plan feedability).

Against cases worked by hand: a cube, a flat plate and its pads, an equilateral prism and its
friction.
"""

import json
import math

import numpy as np
import pytest
import trimesh
import yaml

from part_builders import extrusion, mesh_part
from pivot_planner.cli import main
from pivot_planner.core import GripperLimits, gauss_map, part_symmetry, pose_classes, stable_poses
from pivot_planner.core.feedability import DEFAULT_CYCLE_MODEL, CycleModel, feedability
from pivot_planner.core.gripper import (default_gripper_file, gripper_from_dict,
                                        gripper_limits)
from pivot_planner.core.transition_graph import UNREACHABLE

MM = 0.001


def _setup(part):
    poses = stable_poses(part)
    gauss = gauss_map(part, poses)
    return poses, gauss, pose_classes(part_symmetry(part), poses)


def _report(part, target_of, mu, limits):
    poses, gauss, classes = _setup(part)
    target = target_of(poses, classes)
    return feedability(part, poses, gauss.probabilities(), classes, target, mu, limits,
                       gauss.transient, gauss.rolls_into), poses, classes


def _class_along(axis):
    """Return the class whose poses rest on the faces with normal +-``axis``."""
    def find(poses, classes):
        for index, members in enumerate(classes.classes):
            if all(abs(abs(poses[i].normal[axis]) - 1.0) < 1e-9 for i in members):
                return index
        raise AssertionError(f'no class on the faces along axis {axis}')
    return find


def _cell_gripper_data(table_clearance):
    """
    Return the cell's gripper with round pads of its set's sizes.

    A round pad reaches no lower when it turns on its bearing, so the table clearance may be
    small.
    """
    with open(default_gripper_file(), encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    data['pads']['table_clearance'] = table_clearance
    for pad in data['pads']['set'].values():
        pad['shape'] = 'round'
    return data


def _gripper(table_clearance):
    return gripper_from_dict(_cell_gripper_data(table_clearance))


def test_cube_is_one_class_fed_without_a_reorientation():
    report, _, _ = _report(mesh_part(trimesh.creation.box((20.0, 20.0, 20.0))),
                           lambda poses, classes: 0, 0.5,
                           gripper_limits(_gripper(0.003).with_pads('12mm'), MM))
    (start,) = report.classes
    assert start.poses == tuple(range(6)) and start.grasps == 0 and start.reachable
    np.testing.assert_allclose(start.probability, 1.0, atol=1e-9)
    np.testing.assert_allclose(report.fraction_fed, 1.0, atol=1e-9)
    assert report.cycles_per_fed_part == pytest.approx(1.0)   # the transfer to the output
    model = DEFAULT_CYCLE_MODEL
    assert report.parts_per_minute == pytest.approx(60.0 / (model.t0 + model.tc))


# A 60 x 40 x 10 mm plate resting flat has its COG, and so any grasp axis to a side face
# (whose normal is horizontal then), 5 mm above the table. The least axis height is half the
# pad's height plus the table clearance (1 mm here): 12 mm round pads 7 mm, blocked; 6 mm
# pads 4 mm, free. On an edge (COG 20 or 30 mm up) nothing blocks.
PLATE = (60.0, 40.0, 10.0)


@pytest.mark.parametrize('pad, flat_reachable', [('12mm', False), ('6mm', True)])
def test_plate_flat_poses_are_blocked_by_the_axis_height_of_big_pads(pad, flat_reachable):
    limits = gripper_limits(_gripper(0.001).with_pads(pad), MM)
    report, poses, classes = _report(mesh_part(trimesh.creation.box(PLATE)), _class_along(1),
                                     0.5, limits)
    flat = report.classes[_class_along(2)(poses, classes)]
    end = report.classes[_class_along(0)(poses, classes)]
    target = report.classes[report.target_class]
    assert target.grasps == 0 and end.grasps == 1 and end.bottleneck_mu == pytest.approx(0.0)
    assert flat.reachable == flat_reachable
    if flat_reachable:
        assert flat.grasps == 1 and flat.bottleneck_mu == pytest.approx(0.0, abs=1e-9)
        assert flat.blocked_by is None
    else:
        assert flat.grasps == UNREACHABLE and flat.blocked_by == 'min_axis_height'
        assert 'axis height' in flat.block_reason and 'axis height' in report.summary()
    # The fraction fed is the drop mass of the reachable classes.
    assert report.fraction_fed == pytest.approx(
        sum(c.probability for c in report.classes if c.reachable))
    assert sum(c.probability for c in report.classes) == pytest.approx(1.0)
    expected = 1.0 if flat_reachable else 1.0 - flat.probability
    assert report.fraction_fed == pytest.approx(expected)
    cycles = sum(c.probability * max(c.grasps, 1) for c in report.classes
                 if c.reachable) / report.fraction_fed
    assert report.cycles_per_fed_part == pytest.approx(cycles)


# An equilateral prism (side 40 mm, 60 mm long) resting on a side face reaches an end cap
# only by an axis along the resting side's edge, through the two slanted faces: each normal
# is 30 deg off the axis, so the grasp needs mu = tan 30 deg = 0.577.
TRIANGLE = [(0.0, 0.0), (40.0, 0.0), (20.0, 20.0 * math.sqrt(3.0))]


@pytest.mark.parametrize('mu, reachable', [(0.5, False), (0.6, True), (math.inf, True)])
def test_prism_needs_friction_tan_30_degrees_to_stand_on_its_end(mu, reachable):
    report, poses, classes = _report(mesh_part(extrusion(TRIANGLE, 60.0)), _class_along(2), mu,
                                     GripperLimits())
    assert len(report.classes) == 2   # the three sides, the two ends
    (side,) = [c for c in report.classes if c.class_id != report.target_class]
    assert len(side.poses) == 3
    assert side.reachable == reachable
    if reachable:
        assert side.grasps == 1
        assert side.bottleneck_mu == pytest.approx(math.tan(math.radians(30.0)), rel=1e-6)
    else:
        assert side.blocked_by == 'friction'
        assert report.fraction_fed == pytest.approx(report.classes[report.target_class]
                                                    .probability)


@pytest.mark.parametrize('limits, blocked_by', [
    # No axis is 1 m above the table: lifting that limit alone frees every grasp.
    (GripperLimits(min_axis_height=1000.0), 'min_axis_height'),
    # No jaw opening either: no single relaxation is enough, only all of them together.
    (GripperLimits(min_axis_height=1000.0, max_opening=0.0), 'several'),
])
def test_the_first_relaxation_that_reaches_a_class_is_its_block(limits, blocked_by):
    part = mesh_part(extrusion(TRIANGLE, 60.0))
    poses, gauss, classes = _setup(part)
    report = feedability(part, poses, gauss.probabilities(), classes, 0, math.inf, limits,
                         gauss.transient, gauss.rolls_into)
    others = [c for c in report.classes if c.class_id != report.target_class]
    assert others and all(c.blocked_by == blocked_by for c in others)


def test_a_target_that_is_not_a_class_is_refused():
    part = mesh_part(trimesh.creation.box((20.0, 20.0, 20.0)))
    poses, gauss, classes = _setup(part)
    with pytest.raises(Exception, match='not one of the 1 pose classes'):
        feedability(part, poses, gauss.probabilities(), classes, 1, 0.5)
    with pytest.raises(Exception, match='non-negative'):
        CycleModel(t0=-1.0)


@pytest.fixture
def plate_files(tmp_path):
    mesh = tmp_path / 'plate.stl'
    trimesh.creation.box(PLATE).export(str(mesh))
    gripper = tmp_path / 'gripper.yaml'
    gripper.write_text(yaml.safe_dump(_cell_gripper_data(0.001)))
    part = mesh_part(trimesh.creation.box(PLATE))
    poses, _, classes = _setup(part)
    return mesh, gripper, _class_along(1)(poses, classes), _class_along(2)(poses, classes)


def test_cli_feedability_table_json_and_figure(plate_files, tmp_path, capsys):
    mesh, gripper, side, flat = plate_files
    out, figure = tmp_path / 'f.json', tmp_path / 'f.png'
    code = main(['feedability', str(mesh), '--length-unit', '0.001', '--gripper', str(gripper),
                 '--pads', '12mm', '--mu', '0.5', '--target', str(side), '--json', str(out),
                 '--figure', str(figure), '--transient-depth', '0'])
    printed = capsys.readouterr().out
    assert code == 0
    assert 'pads too big for the axis height' in printed and 'parts/min' in printed
    document = json.loads(out.read_text())
    assert document['schema'] == 'pivot_planner/feedability/1'
    report = document['feedability']
    assert report['target_class'] == side
    by_class = {c['class']: c for c in report['start_classes']}
    assert by_class[flat]['blocked_by'] == 'min_axis_height' and by_class[flat]['grasps'] is None
    assert by_class[side]['grasps'] == 0
    assert report['fraction_fed'] == pytest.approx(1.0 - by_class[flat]['probability'])
    assert report['cycle_model']['t0_s'] == DEFAULT_CYCLE_MODEL.t0
    # Mounted as asked, but the 6 mm pads feed every drop: the best of the set.
    assert document['gripper']['pads'] == '12mm' and document['gripper']['best_pads'] == '6mm'
    scores = {s['pad']: s['fed_probability'] for s in report['pads']['scores']}
    assert scores['6mm'] == pytest.approx(1.0) and scores['12mm'] < 1.0
    assert figure.stat().st_size > 10000


def test_cli_feedability_bad_target_and_missing_friction(plate_files, capsys):
    mesh, gripper, side, _ = plate_files
    code = main(['feedability', str(mesh), '--mu', '0.5', '--target', '7'])
    assert code == 2
    error = capsys.readouterr().err
    assert '--target 7 is not a pose class' in error and '3 classes 0..2' in error
    assert main(['feedability', str(mesh)]) == 2
    assert '--mu is needed' in capsys.readouterr().err
    # At the default transient depth the plate's edge poses roll on: not a target.
    assert main(['feedability', str(mesh), '--mu', '0.5', '--target', str(side)]) == 2
    assert f'target class {side} is transient' in capsys.readouterr().err


def test_cli_feedability_of_the_plate_at_the_default_transient_depth(plate_files, tmp_path):
    # The edge poses roll onto the flat ones: every drop ends flat, already in the target.
    mesh, gripper, _, flat = plate_files
    out = tmp_path / 'f.json'
    assert main(['feedability', str(mesh), '--mu', '0.5', '--target', str(flat), '--json',
                 str(out)]) == 0
    report = json.loads(out.read_text())['feedability']
    assert report['fraction_fed'] == pytest.approx(1.0)
    for start in report['start_classes']:
        if start['class'] != flat:
            assert start['transient'] and start['rolls_into_class'] == flat
            assert start['probability'] == pytest.approx(0.0)


def test_the_planner_reports_feedability_and_names_the_block_of_an_unreachable_plan(tmp_path):
    from pivot_planner.core import UnreachableGoalError
    from pivot_planner.planning_service import PartsLibrary, PlannerSettings
    trimesh.creation.box(PLATE).export(str(tmp_path / 'plate.stl'))
    definition = tmp_path / 'plate.yaml'

    def define(target):
        definition.write_text(f'mesh: plate.stl\nunits: 0.001\nmu: 0.5\n'
                              f'default_target_pose: {target}\n')

    define(0)
    library = PartsLibrary(PlannerSettings(str(tmp_path), gripper=_gripper(0.001),
                                           pads='12mm', transient_depth=0.0))
    poses = library.part('plate').poses
    side = next(p.id for p in poses if abs(abs(p.normal[1]) - 1.0) < 1e-9)
    flat = next(p.id for p in poses if abs(abs(p.normal[2]) - 1.0) < 1e-9)
    define(side)
    library.reload('plate')
    summary = library.feedability('plate').summary()
    assert 'blocked by pads too big for the axis height' in summary
    assert library.known_feedability('plate') is library.feedability('plate')
    with pytest.raises(UnreachableGoalError, match='blocked by pads too big for the axis '
                                                   'height'):
        library.plan('plate', goal_pose=side, start_pose=flat)
    # A goal reached from the start has a plan as before.
    assert len(library.plan('plate', goal_pose=flat, start_pose=side).plan.steps) == 1


@pytest.mark.slow
def test_cli_feedability_with_capturing_grasps_feeds_at_least_as_much(plate_files, tmp_path):
    mesh, gripper, side, _ = plate_files
    fractions = {}
    for flags in ((), ('--capture',)):
        out = tmp_path / f'f{len(flags)}.json'
        assert main(['feedability', str(mesh), '--length-unit', '0.001', '--gripper',
                     str(gripper), '--pads', '12mm', '--mu', '0.5', '--target', str(side),
                     '--transient-depth', '0', '--json', str(out), *flags]) == 0
        document = json.loads(out.read_text())
        assert document['capturing_grasps'] == bool(flags)
        fractions[bool(flags)] = document['feedability']['fraction_fed']
    assert fractions[True] >= fractions[False] - 1e-12


# A 50 x 22 x 6 mm plate (a hinge leaf) lying flat has its COG 3 mm up. A transfer grasp
# takes it to the output with the axis at least the neutral hang (1 mm) above the COG and
# below its top, 6 mm: the cell's square pads need the axis size / 2 + 3 mm up, so 6 mm pads
# (6 mm) and larger cannot transfer it, and 4 mm pads (5 mm) can. The plate lands flat (its
# target class) in most drops; counted as fed only when the transfer exists, as in the cell.
@pytest.mark.parametrize('pad, fed', [('4mm', True), ('6mm', False), ('12mm', False)])
def test_a_thin_plate_in_the_target_class_is_fed_only_by_a_transfer_grasp(pad, fed):
    from pivot_planner.core.feedability import NO_TRANSFER
    from pivot_planner.core.gripper import cell_gripper, transfer_grasp_limits
    gripper = cell_gripper().with_pads(pad)
    part = mesh_part(trimesh.creation.box((50.0, 22.0, 6.0)))
    poses, gauss, classes = _setup(part)
    flat_class = _class_along(2)(poses, classes)
    report = feedability(part, poses, gauss.probabilities(), classes, flat_class, 0.5,
                         gripper_limits(gripper, MM), gauss.transient, gauss.rolls_into,
                         transfer_limits=transfer_grasp_limits(gripper, MM))
    flat = report.classes[flat_class]
    assert flat.probability > 0.5
    assert flat.reachable == fed
    if fed:
        assert flat.grasps == 0 and flat.blocked_by is None
    else:
        assert flat.blocked_by == NO_TRANSFER and 'transfer' in flat.block_reason
        assert 'least axis height' in flat.block_reason, flat.block_reason
        assert report.fraction_fed <= 1.0 - flat.probability + 1e-9
    # Without the transfer check every flat drop would count as fed.
    unchecked = feedability(part, poses, gauss.probabilities(), classes, flat_class, 0.5,
                            gripper_limits(gripper, MM), gauss.transient, gauss.rolls_into)
    assert unchecked.classes[flat_class].reachable


# A square frustum 40 mm at the base, 15 mm high, its four flanks 30 deg off the vertical,
# resting on its base. A horizontal axis meets two flanks (the top and the base are
# horizontal), so every transfer grasp needs mu >= tan 30 deg = 0.577 whatever the pads: at
# mu 0.3 the report names the friction, not the pads; at mu 0.7 the transfer holds.
@pytest.mark.parametrize('mu, fed', [(0.3, False), (0.7, True)])
def test_a_transfer_blocked_by_steep_flanks_is_reported_as_friction(mu, fed):
    from pivot_planner.core.feedability import NO_TRANSFER
    from pivot_planner.core.gripper import cell_gripper, transfer_grasp_limits
    gripper = cell_gripper().with_pads('4mm')
    inset = 15.0 * math.tan(math.radians(30.0))
    corners = [(x, y, 0.0) for x in (-20.0, 20.0) for y in (-20.0, 20.0)] + \
        [(x, y, 15.0) for x in (-20.0 + inset, 20.0 - inset)
         for y in (-20.0 + inset, 20.0 - inset)]
    part = mesh_part(trimesh.convex.convex_hull(np.array(corners)))
    poses, gauss, classes = _setup(part)
    base_class = next(classes.class_of[p.id] for p in poses if p.normal[2] < -0.999)
    report = feedability(part, poses, gauss.probabilities(), classes, base_class, mu,
                         gripper_limits(gripper, MM), gauss.transient, gauss.rolls_into,
                         transfer_limits=transfer_grasp_limits(gripper, MM))
    base = report.classes[base_class]
    assert base.reachable == fed
    if not fed:
        assert base.blocked_by == NO_TRANSFER
        assert 'friction >= 0.577' in base.block_reason, base.block_reason
        assert 'pads' not in base.block_reason
        assert base.block_reason in report.summary()
