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
Test the one gripper description (core.gripper) and the pad choice (core.pad_choice).

The cell's YAML read against hand-written values, round trips, refused descriptions naming
the field, the planner's limits derived from it, and the pads picked for a thin plate.
"""

import copy
from dataclasses import replace
import math
import os

import numpy as np
import pytest
from shapely.geometry import box
from shapely.ops import unary_union
import trimesh
import yaml

from part_builders import mesh_part
from pivot_planner.core import (GripperLimits, PartFileError, gauss_map, load_library_part,
                                read_definition, stable_poses, transition_matrix)
from pivot_planner.core.gripper import (FingerGeometry, GripperFileError, GripperModel, Pad,
                                        cell_gripper, default_gripper_file, gripper_from_dict,
                                        gripper_limits, gripper_to_dict, read_gripper,
                                        transfer_grasp_limits)
from pivot_planner.core.pad_choice import PadScore, choose_pads, score_pads
from pivot_planner.core.transfer_grasps import transfer_grasp
from pivot_planner.core.transition_graph import UNREACHABLE, plan_lengths
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

SOURCE_YAML = os.path.join(os.path.dirname(__file__), '..', 'config', 'gripper.yaml')

# config/gripper.yaml written out by hand.
CELL = GripperModel(
    name='scara_pivot_gripper', max_opening=0.14, opening_clearance=0.012, min_squeeze=5.0,
    max_squeeze=15.0, finger=FingerGeometry(width=0.012, thickness=0.004, length=0.06,
                                            lowest=0.015),
    pad_inertia=1e-5, bearing_damping=5e-4, min_hang_distance=0.004, min_start_lever=0.002,
    pad_thickness=0.004, pad_mass=0.005, table_clearance=0.003, contact_edge_margin=0.0,
    pads=(Pad('4mm', 'square', 0.004), Pad('6mm', 'square', 0.006),
          Pad('9mm', 'square', 0.009), Pad('12mm', 'square', 0.012)), mounted='12mm')


def _cell_dict():
    with open(SOURCE_YAML, encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def test_the_cell_gripper_is_the_hand_written_one():
    assert read_gripper(SOURCE_YAML) == CELL
    assert cell_gripper() == CELL            # the installed copy
    assert os.path.exists(default_gripper_file())


def test_round_trip_through_the_dict_and_yaml(tmp_path):
    document = gripper_to_dict(CELL)
    assert document == _cell_dict()
    path = tmp_path / 'g.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    assert read_gripper(str(path)) == CELL
    nine = CELL.with_pads('9mm')
    assert gripper_from_dict(gripper_to_dict(nine)) == nine != CELL


def _set(document, dotted, value):
    keys = dotted.split('.')
    for key in keys[:-1]:
        document = document[key]
    if value is KeyError:
        del document[keys[-1]]
    else:
        document[keys[-1]] = value


@pytest.mark.parametrize('dotted, value, message', [
    ('colour', 'red', r'unknown key\(s\) colour in the description'),
    ('jaws.max_openning', 0.14, r'unknown key\(s\) max_openning in jaws'),
    ('pads.set.9mm.colour', 'red', r'unknown key\(s\) colour in pads.set.9mm'),
    ('jaws.max_opening', KeyError, 'jaws misses max_opening'),
    ('fingers.lowest', KeyError, 'fingers misses lowest'),
    ('jaws.max_squeeze', 'strong', 'jaws.max_squeeze must be a number'),
    ('jaws.max_squeeze', True, 'jaws.max_squeeze must be a number'),
    ('jaws.min_squeeze', 20.0, 'jaws.min_squeeze 20.0 N exceeds jaws.max_squeeze'),
    ('bearing.inertia', -1e-5, 'bearing.inertia must be a positive'),
    ('bearing.damping', float('nan'), 'bearing.damping must be a non-negative finite'),
    ('jaws.opening_clearance', 0.08, 'leaves no room for jaws.opening_clearance'),
    ('pads.set.9mm.shape', 'hexagon', 'pads.set.9mm.shape must be one of square, round'),
    ('pads.set.9mm.size', 0.0, 'pads.set.9mm.size must be a positive'),
    ('pads.set', {}, 'pads.set must map pad names'),
    ('pads.mounted', '10mm', "no pads '10mm' in the set .* offers 4mm, 6mm, 9mm, 12mm"),
    # A 12 mm square pad turned 45 deg reaches 2.5 mm below its rest height.
    ('pads.table_clearance', 0.002, "less than pad '12mm' reaches .* when it turns"),
    ('pads.set.12mm', {'shape': 'round', 'size': 0.032}, "pad '12mm' .* would strike its "
                                                         "finger"),
    ('name', '', 'name must be a non-empty string'),
])
def test_bad_descriptions_are_refused_naming_the_field(tmp_path, dotted, value, message):
    document = copy.deepcopy(_cell_dict())
    _set(document, dotted, value)
    with pytest.raises(GripperFileError, match=message):
        gripper_from_dict(document, 'g.yaml')
    path = tmp_path / 'g.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    with pytest.raises(GripperFileError, match=f'{path}: '):
        read_gripper(str(path))


def test_unreadable_files_are_refused():
    with pytest.raises(GripperFileError, match='cannot read gripper description'):
        read_gripper('/no/such/gripper.yaml')
    with pytest.raises(GripperFileError, match='must be a mapping'):
        gripper_from_dict([1, 2], 'g.yaml')


def test_round_pads_reach_no_further_when_turned():
    document = _cell_dict()
    document['pads']['table_clearance'] = 0.0005
    for pad in document['pads']['set'].values():
        pad['shape'] = 'round'
    model = gripper_from_dict(document)
    assert model.mounted_pad.reach == model.mounted_pad.half_height == 0.006
    document['pads']['set']['12mm']['shape'] = 'square'
    with pytest.raises(GripperFileError, match="pad '12mm'"):
        gripper_from_dict(document)


@pytest.mark.parametrize('pads, unit, expected', [
    # max_opening: 0.14 - 2 x 0.012; min_axis_height: half the pad + 3 mm.
    ('12mm', 1.0, (0.116, None, 0.009, 0.004, 0.002)),
    ('9mm', 1.0, (0.116, None, 0.0075, 0.004, 0.002)),
    ('6mm', 1.0, (0.116, None, 0.006, 0.004, 0.002)),
    ('6mm', 0.001, (116.0, None, 6.0, 4.0, 2.0)),       # a part planned in mm
])
def test_the_planner_limits_derive_from_the_mounted_pads(pads, unit, expected):
    limits = gripper_limits(CELL.with_pads(pads), unit)
    got = (limits.max_opening, limits.fingertip_radius, limits.min_axis_height,
           limits.min_hang_distance, limits.min_start_lever)
    for value, want in zip(got, expected):
        assert value == pytest.approx(want, rel=1e-12) if want is not None else value is None
    margin = gripper_limits(gripper_from_dict({**_cell_dict(), 'pads': {
        **_cell_dict()['pads'], 'contact_edge_margin': 0.002}}), 0.001)
    assert margin.fingertip_radius == pytest.approx(2.0)
    with pytest.raises(GripperFileError, match='length unit'):
        gripper_limits(CELL, 0.0)


# -- the pad choice ---------------------------------------------------------------------------
def test_score_counts_the_start_poses_that_reach_the_target_within_the_plan_length():
    p = [0.4, 0.3, 0.2, 0.1]
    score = score_pads('x', p, [0, 1, UNREACHABLE, 5], max_steps=4)
    assert score.fed_probability == pytest.approx(0.7)
    assert score.expected_grasps == pytest.approx(0.3 / 0.7)
    assert math.isnan(score_pads('x', p, [UNREACHABLE] * 4, 4).expected_grasps)


def test_ties_go_to_fewer_grasps_then_to_the_larger_pads():
    p = [0.5, 0.3, 0.2]
    by_pad = {'4mm': [0, 1, 1], '6mm': [0, 1, 1], '9mm': [0, 1, 2],
              '12mm': [0, 1, UNREACHABLE]}
    choice = choose_pads(CELL, p, lambda g: by_pad[g.mounted], 4)
    # 12mm feeds less; 4mm and 6mm need fewer grasps than 9mm, and of those 6mm is larger.
    assert choice.pad == '6mm'
    assert choice.scores[3] == PadScore('12mm', pytest.approx(0.8), pytest.approx(0.375))
    same = choose_pads(CELL, p, lambda g: [0, 1, 1], 4)
    assert same.pad == '12mm' and same.named_by is None
    assert 'pads 12mm (picked: 100.0 % of drops fed' in same.describe()
    named = choose_pads(CELL, p, None, 4, named='9mm')
    assert named.pad == '9mm' and named.describe() == 'pads 9mm (named by the part definition)'
    with pytest.raises(GripperFileError, match="no pads '7mm'"):
        choose_pads(CELL, p, None, 4, named='7mm')


def test_pads_tied_on_the_fed_mass_go_to_those_that_seat():
    """
    Check the seated score: computed only for the pads tied for the most fed, and deciding.

    Seated (GripperModel.with_seated_pads), the 9 and 12 mm pads reach the target from pose 0
    only, the 4 and 6 mm from poses 0 and 1; 12mm is tied on the fed mass but loses.
    """
    p = [0.5, 0.3, 0.2]
    unseated = {'4mm': [0, 1, 2], '6mm': [0, 1, 2], '9mm': [0, 1, UNREACHABLE],
                '12mm': [0, 1, 2]}
    seated = {'4mm': [0, 1, UNREACHABLE], '6mm': [0, 1, UNREACHABLE],
              '9mm': [0, UNREACHABLE, UNREACHABLE], '12mm': [0, UNREACHABLE, UNREACHABLE]}
    asked = []

    def lengths_for(mounted):
        asked.append((mounted.mounted, mounted.seated))
        return (seated if mounted.seated else unseated)[mounted.mounted]
    choice = choose_pads(CELL, p, lengths_for, 4)
    scores = {score.pad: score for score in choice.scores}
    assert choice.pad == '6mm', choice.describe()   # 4mm and 6mm seat alike: the larger
    assert scores['12mm'].seated_probability == pytest.approx(0.5)
    assert scores['6mm'].seated_probability == pytest.approx(0.8)
    assert math.isnan(scores['9mm'].seated_probability)   # not tied: not scored again
    assert sorted(name for name, was_seated in asked if was_seated) == ['12mm', '4mm', '6mm']
    assert len(asked) == 4 + 3
    assert '80.0 % seated' in choice.describe()


def test_seated_pads_take_a_t_profile_to_the_output_clear_of_its_flange(tmp_path):
    """
    Check the transfer grasp of a T-profile lying on its side, and its pad choice.

    A 40 x 8 mm flange on a 10 mm wide, 22 mm stem, 18 mm long. Without the pads' footprint
    (pad_half_size None) the transfer grips the stem across its 10 mm at the axis height,
    2.1 mm below the flange, where a 12 mm pad would bear on the flange; with it
    (core.pad_seating, every transfer) and with the seated pads' concave-edge clearance
    (GripperModel.with_seated_pads) it grips the part from the stem's foot to the flange's top
    instead, both contacts clear of the concave edges by half the pad. The 4 mm pads feed every
    drop; the 12 mm ones not, their open jaws would come down on the flange.
    """
    root = tmp_path / 'parts'
    root.mkdir()
    outline = unary_union([box(-20.0, 22.0, 20.0, 30.0), box(-5.0, 0.0, 5.0, 30.0)])
    trimesh.creation.extrude_polygon(outline, 18.0).export(str(root / 't.stl'))
    (root / 't.yaml').write_text('mesh: t.stl\nunits: 0.001\nmu: 0.5\ndensity: 2700.0\n'
                                 'default_target_pose: 0\n', encoding='utf-8')
    library = PartsLibrary(PlannerSettings(parts_dir=str(root), gripper=CELL, pads='12mm'))
    part = library.part('t')
    lying = part.poses[0]
    assert abs(lying.normal[2]) == pytest.approx(1.0)   # on an end face
    reach = CELL.pad('12mm').half_height

    def clearance(grasp):
        contacts = np.array([grasp.contact_positive, grasp.contact_negative]) * 1e3   # mm
        return np.hypot(np.abs(contacts[:, 0]) - 5.0, contacts[:, 1] - 22.0).min() * 1e-3

    limits = transfer_grasp_limits(CELL.with_pads('12mm'))
    assert limits.pad_half_size == pytest.approx(reach)
    unseated = transfer_grasp(part.model, lying, 0.5, replace(limits, pad_half_size=None))
    footprint = transfer_grasp(part.model, lying, 0.5, limits)
    seated = transfer_grasp(part.model, lying, 0.5, transfer_grasp_limits(
        CELL.with_pads('12mm').with_seated_pads()))
    assert clearance(unseated) < reach - 1e-6
    assert clearance(footprint) >= reach - 1e-9
    assert seated is not None and clearance(seated) >= reach - 1e-9
    assert transfer_grasp_limits(CELL.with_pads('12mm').with_seated_pads()).pad_clearance == \
        pytest.approx(reach)
    choice = PartsLibrary(PlannerSettings(parts_dir=str(root), gripper=CELL)).pad_choice('t')
    scores = {score.pad: score for score in choice.scores}
    assert choice.pad == '4mm', choice.describe()
    assert scores['4mm'].fed_probability == pytest.approx(1.0)
    # Lying on the stem's foot, the part is turned onto its end face by a grasp across the stem
    # 2.1 mm below the flange: the open 12 mm pads, 12 to 16 mm out from the stem, would come
    # down on the flange (core.jaw_access), and no other grasp takes that pose on.
    assert scores['12mm'].fed_probability < 0.9


def test_pad_clearance_keeps_contacts_off_the_concave_edges_only():
    """
    Check GripperLimits.pad_clearance on the T-profile, against its edges' distances.

    With a clearance of 6 mm, no grasp of any pose pair has a contact within 6 mm of the two
    concave edges (where the stem meets the flange, x = +-5, y = 22 mm); without it, some
    grasps press the stem 2.1 mm from them. Convex edges stay usable:
    contacts within 6 mm of the part's outer corners remain.
    """
    outline = unary_union([box(-20.0, 22.0, 20.0, 30.0), box(-5.0, 0.0, 5.0, 30.0)])
    part = mesh_part(trimesh.creation.extrude_polygon(outline, 18.0))
    poses = stable_poses(part)
    near_concave, near_convex = [], []
    for limits in (GripperLimits(), GripperLimits(pad_clearance=6.0)):
        matrix = transition_matrix(part, poses, 0.5, limits=limits)
        contacts = np.array([c for row in matrix.transitions for t in row
                             if t is not None and t.grasp is not None
                             for c in (t.grasp.contact_positive, t.grasp.contact_negative)])
        # Distance to the concave edge lines x = +-5, y = 22 (along z), of the contacts on
        # the side faces (the end faces' edges are all convex).
        sides = contacts[np.minimum(contacts[:, 2], 18.0 - contacts[:, 2]) > 1e-6]
        concave = np.hypot(np.abs(sides[:, 0]) - 5.0, sides[:, 1] - 22.0)
        near_concave.append(concave.min())
        corners = np.array([(x, y) for x in (-20.0, 20.0) for y in (22.0, 30.0)] +
                           [(-5.0, 0.0), (5.0, 0.0)])
        near_convex.append(min(np.hypot(*(contacts[:, :2] - corner).T).min()
                               for corner in corners))
    assert near_concave[0] < 6.0 - 1e-6 and near_concave[1] >= 6.0 - 1e-6, near_concave
    assert near_convex[1] < 6.0, near_convex


def _plate_library(root, thickness, extra=''):
    """
    Write a parts library with a 60 x 40 x ``thickness`` mm plate.

    The plate rests on a flat face (its target pose 0, found below).
    """
    os.makedirs(root, exist_ok=True)
    trimesh.creation.box([60.0, 40.0, thickness]).export(os.path.join(root, 'plate.stl'))
    with open(os.path.join(root, 'plate.yaml'), 'w', encoding='utf-8') as stream:
        stream.write(f'mesh: plate.stl\nunits: 0.001\nmu: 0.5\ndensity: 2700.0\n'
                     f'default_target_pose: 0\n{extra}')
    return root


def test_a_thin_plate_gets_the_small_pads(tmp_path):
    """
    Check the pads picked for a thin plate.

    A 14 mm plate lying flat has its COG 7 mm up, and a pivot to a side face keeps the axis at
    the COG height (the side faces are square to the flat ones). 12 mm pads need the axis 6 + 3
    = 9 mm up, 9 mm pads 7.5 mm: neither grasps it lying flat, so no pivot grasp turns the flat
    pose opposite the target (pose 0, flat) over; 6 mm pads need 6 mm. But the plate's half turn
    makes that pose the target (one pose class): every pad set feeds all, and the larger pads
    win the tie.
    """
    library_dir = _plate_library(str(tmp_path / 'parts'), 14.0)
    library = PartsLibrary(PlannerSettings(parts_dir=library_dir, gripper=CELL))
    part = library.part('plate')
    flat = [i for i, pose in enumerate(part.poses) if abs(pose.com_height - 0.007) < 1e-9]
    assert 0 in flat and len(flat) == 2
    opposite = flat[1]
    probabilities = gauss_map(part.model, part.poses).probabilities()
    choice = library.pad_choice('plate')
    assert library.goal_class('plate', 0) == tuple(flat)
    assert choice.pad == '12mm' and choice.named_by is None
    scores = {score.pad: score for score in choice.scores}
    for pads in ('4mm', '6mm', '9mm', '12mm'):
        assert scores[pads].fed_probability == pytest.approx(1.0)
    # Without the symmetry the 12 mm pads would leave the opposite flat pose unfed.
    raw = plan_lengths(library.matrix('plate', 0.0))
    assert raw[opposite, 0] == UNREACHABLE and probabilities[opposite] > 0.1
    assert library.limits('plate').min_axis_height == pytest.approx(0.009)
    sides = [i for i in range(len(part.poses)) if i not in flat]
    six = PartsLibrary(PlannerSettings(parts_dir=library_dir, gripper=CELL, pads='6mm'))
    assert six.limits('plate').min_axis_height == pytest.approx(0.006)
    matrix = six.matrix('plate', 0.0)
    assert all(matrix.transitions[opposite][side].accessible for side in sides)
    # Named by the part definition, or by the planner for the run, it gets those pads.
    named_dir = _plate_library(str(tmp_path / 'named'), 14.0, 'pads: 12mm\n')
    named = PartsLibrary(PlannerSettings(parts_dir=named_dir, gripper=CELL))
    assert named.pad_choice('plate').named_by == 'part definition'
    assert not any(named.matrix('plate', 0.0).transitions[opposite][side].accessible
                   for side in sides)
    forced = PartsLibrary(PlannerSettings(parts_dir=library_dir, gripper=CELL, pads='9mm'))
    assert forced.pad_choice('plate').describe() == 'pads 9mm (named by the planner parameter)'


def test_pads_not_in_the_set_are_a_load_error(tmp_path):
    library_dir = _plate_library(str(tmp_path / 'parts'), 14.0, 'pads: 10mm\n')
    library = PartsLibrary(PlannerSettings(parts_dir=library_dir, gripper=CELL))
    status = library.status('plate')
    assert status.loaded is None
    assert 'plate.yaml: "pads": no pads \'10mm\'' in str(status.error)
    assert 'offers 4mm, 6mm, 9mm, 12mm' in str(status.error)
    definition = read_definition(os.path.join(library_dir, 'plate.yaml'), library_dir)
    assert definition.pads == '10mm'
    with open(os.path.join(library_dir, 'plate.yaml'), 'a', encoding='utf-8') as stream:
        stream.write('pads: [9]\n')
    with pytest.raises(Exception, match='"pads" must name pads'):
        load_library_part(read_definition(os.path.join(library_dir, 'plate.yaml'),
                                          library_dir))


def test_without_a_gripper_the_paper_s_ideal_fingers_plan(tmp_path):
    library_dir = _plate_library(str(tmp_path / 'parts'), 14.0)
    library = PartsLibrary(PlannerSettings(parts_dir=library_dir))
    assert library.pad_choice('plate') is None and library.gripper('plate') is None
    assert library.limits('plate') == PlannerSettings(parts_dir=library_dir).limits
    assert np.isfinite(library.matrix('plate', 0.0).required_mu()).sum() == 24


def test_a_target_that_is_not_a_pose_is_refused_before_any_pad_choice(tmp_path):
    """
    Refuse a target that is not a pose before any pad choice.

    A default_target_pose the part does not have is the definition's error (named), not a pad
    choice made for nothing.
    """
    library_dir = str(tmp_path / 'parts')
    _plate_library(library_dir, 14.0)
    path = os.path.join(library_dir, 'plate.yaml')
    with open(path, encoding='utf-8') as stream:
        text = stream.read().replace('default_target_pose: 0', 'default_target_pose: 9')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
    library = PartsLibrary(PlannerSettings(parts_dir=library_dir, gripper=CELL))
    status = library.status('plate')
    assert status.loaded is None
    assert '"default_target_pose: 9" does not exist: the part has 6 stable poses' in \
        str(status.error)
    with pytest.raises(PartFileError, match='default_target_pose'):
        library.pad_choice('plate')
