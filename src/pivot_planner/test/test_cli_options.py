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
Test pivot-plan's options through cli.main(argv), in this process.

On parts whose answers are worked out by hand: a 10 x 20 x 30 box centred on its COG and an
equilateral prism.

The box rests on its six faces; on the face with normal +-x (20 x 30) the COG is 5 high and
lies 10 from the nearest edge (the margin), on +-y (10 x 30) 10 high with margin 5, on +-z
(10 x 20) 15 high with margin 5. A pivot grasp from the face with normal s to an adjacent
face f turns about a = s x f, the third box axis: the contacts lie on the two faces normal to
a (the jaws open the box's extent along a), the axis stays at the start's COG height h_s (it
is parallel to the table), and the COG hangs at most half the extent along f below it (the
axis must cut the contact faces).
"""

import contextlib
import io
import json

import numpy as np
from PIL import Image
import pytest
import shapely.geometry
import trimesh

from pivot_planner import cli

EXTENTS = np.array([10.0, 20.0, 30.0])
HALF = EXTENTS / 2.0
AXES = {'x': 0, 'y': 1, 'z': 2}


@pytest.fixture(scope='module')
def box(tmp_path_factory):
    path = tmp_path_factory.mktemp('parts') / 'box.stl'
    trimesh.creation.box(extents=EXTENTS).export(path)
    return str(path)


@pytest.fixture(scope='module')
def prism(tmp_path_factory):
    """Equilateral triangle of side 30 extruded 40 along z."""
    path = tmp_path_factory.mktemp('parts') / 'prism.stl'
    side = 30.0
    outline = [(0.0, 0.0), (side, 0.0), (side / 2.0, side * np.sqrt(3.0) / 2.0)]
    trimesh.creation.extrude_polygon(shapely.geometry.Polygon(outline), 40.0).export(path)
    return str(path)


def pivot_plan(tmp_path, *argv):
    """(exit code, stdout, the --json document) of one pivot-plan run."""
    out = tmp_path / f'run{len(list(tmp_path.glob("run*.json")))}.json'
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = cli.main([*argv, '--json', str(out)])
    return code, stdout.getvalue(), json.loads(out.read_text()) if out.exists() else None


def axis_of(normal):
    """Return the box axis (0, 1, 2) a unit normal lies along."""
    index = int(np.argmax(np.abs(normal)))
    assert abs(normal[index]) == pytest.approx(1.0)
    return index


def feasible_arcs(document):
    """{(s axis, f axis, from, to)} of the feasible transitions of a box matrix."""
    normals = [pose['normal'] for pose in document['stable_poses']]
    return {(axis_of(normals[t['from']]), axis_of(normals[t['to']]), t['from'], t['to'])
            for t in document['transitions'] if t['feasible']}


def test_units_scale_the_reported_cog_heights_and_margins_exactly(tmp_path, box):
    code, _, unscaled = pivot_plan(tmp_path, 'poses', box)
    assert code == 0
    code, _, scaled = pivot_plan(tmp_path, 'poses', box, '--units', '0.001')
    assert code == 0
    for document, scale in ((unscaled, 1.0), (scaled, 0.001)):
        poses = document['stable_poses']
        assert len(poses) == 6
        for pose in poses:
            axis = axis_of(pose['normal'])
            others = [HALF[k] for k in range(3) if k != axis]
            assert pose['com_height'] == pytest.approx(HALF[axis] * scale, rel=1e-9)
            assert pose['margin'] == pytest.approx(min(others) * scale, rel=1e-9)
    assert scaled['part']['volume'] == pytest.approx(np.prod(EXTENTS) * 1e-9, rel=1e-9)


@pytest.mark.parametrize('min_margin, kept_axes', [(0.0, {0, 1, 2}), (4.9, {0, 1, 2}),
                                                   (5.1, {0}), (9.9, {0}), (10.1, set())])
def test_min_margin_drops_exactly_the_poses_with_a_smaller_margin(tmp_path, box, capsys,
                                                                  min_margin, kept_axes):
    # Margins by hand: 10 on the +-x faces, 5 on the +-y and +-z faces.
    code, _, document = pivot_plan(tmp_path, 'poses', box, '--min-margin', str(min_margin))
    if not kept_axes:    # no pose left: a one-line error naming the margin
        errors = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(errors) == 1 and 'min_margin=10.1' in errors[0], errors
        return
    assert code == 0
    axes = sorted(axis_of(pose['normal']) for pose in document['stable_poses'])
    assert axes == sorted(2 * list(kept_axes))


# The 24 grasps between adjacent faces need no friction (contact normals along the axis).
EVERY_ADJACENT = {(s, f) for s in range(3) for f in range(3) if s != f}


@pytest.mark.parametrize('flags, kept', [
    ([], EVERY_ADJACENT),
    # Opening 25: the turns about z (between +-x and +-y, 30 between the jaws) are dropped.
    (['--max-opening', '25'], {(s, f) for s, f in EVERY_ADJACENT if 3 - s - f != 2}),
    (['--max-opening', '30.5'], EVERY_ADJACENT),
    # Axis height 7: the axis is 5 high from +-x, 10 from +-y, 15 from +-z.
    (['--min-axis-height', '7'], {(s, f) for s, f in EVERY_ADJACENT if s != 0}),
    # Hang 7: the COG hangs at most 5 below the axis when f is +-x.
    (['--min-hang-distance', '7'], {(s, f) for s, f in EVERY_ADJACENT if f != 0}),
    # Fingertip 6: the contact sits h_s from the contact face's edge along s and less than
    # the half extent along f: neither s nor f may be +-x (half extent 5).
    (['--fingertip-radius', '6'], {(s, f) for s, f in EVERY_ADJACENT if 0 not in (s, f)}),
    # A turn of 90 deg has no start lever limit.
    (['--min-start-lever', '100'], EVERY_ADJACENT),
])
def test_each_gripper_limit_drops_exactly_the_box_grasps_it_rules_out(tmp_path, box, flags,
                                                                      kept):
    code, _, document = pivot_plan(tmp_path, 'matrix', box, '--mu', '0.3', *flags)
    assert code == 0
    arcs = feasible_arcs(document)
    assert {(s, f) for s, f, _, _ in arcs} == kept
    # Both faces along each axis: 4 arcs per (s axis, f axis) pair.
    assert len(arcs) == 4 * len(kept)


@pytest.mark.parametrize('lever, kept', [(14.0, 6), (16.0, 0)])
def test_min_start_lever_on_the_prism_s_120_degree_turns(tmp_path, prism, lever, kept):
    # Turning from one side face to the next is 120 deg. The COG (the triangle's centroid)
    # hangs at most the circumradius s / sqrt(3) below the axis (an axis through the far
    # edge), so the start lever lambda sin(120 deg) is at most s / 2 = 15.
    code, _, document = pivot_plan(tmp_path, 'matrix', prism, '--mu', '0.3',
                                   '--min-start-lever', str(lever))
    assert code == 0
    normals = np.array([pose['normal'] for pose in document['stable_poses']])
    sides = {i for i, n in enumerate(normals) if abs(n[2]) < 1e-9}
    assert len(sides) == 3 and len(normals) == 5
    feasible = [t for t in document['transitions'] if t['feasible']]
    # At mu 0.3 only the side -> side turns are feasible (side -> cap contacts the other two
    # sides at 30 deg off the axis: mu tan 30 = 0.58).
    assert all(t['from'] in sides and t['to'] in sides for t in feasible)
    assert len(feasible) == kept
    for t in feasible:
        assert t['grasp']['lambda'] * np.sin(np.radians(120.0)) >= lever - 1e-9


@pytest.mark.slow
def test_matrix_capture_takes_the_opposite_faces_in_one_capturing_grasp(tmp_path, box):
    # Opposite faces have no single pivot grasp (s x f = 0): two pivots, or one capturing
    # grasp released in the goal's capture region. Adjacent faces keep their pivot grasps.
    code, _, pivots = pivot_plan(tmp_path, 'matrix', box, '--mu', '0.3')
    assert code == 0
    code, stdout, captured = pivot_plan(tmp_path, 'matrix', box, '--mu', '0.3', '--capture')
    assert code == 0 and 'capturing grasps at 4 deg resolution' in stdout
    normals = np.array([pose['normal'] for pose in captured['stable_poses']])
    for i in range(6):
        for j in range(6):
            opposite = normals[i] @ normals[j] < -0.5
            expected = 0 if i == j else (2 if opposite else 1)
            assert pivots['plan_lengths'][i][j] == expected, (i, j)
            assert captured['plan_lengths'][i][j] == min(expected, 1), (i, j)
    uses = {(t['from'], t['to']) for t in captured['transitions'] if t['uses_capture']}
    assert uses == {(i, j) for i in range(6) for j in range(6)
                    if normals[i] @ normals[j] < -0.5}
    assert 'uses_capture' not in pivots['transitions'][0]


@pytest.mark.parametrize('degrees, code', [(28.0, 0), (29.0, 2)])
def test_resolution_is_in_degrees(tmp_path, box, capsys, degrees, code):
    # The sampler takes 0.001 to 0.5 rad: 28.65 deg is the coarsest.
    result, stdout, _ = pivot_plan(tmp_path, 'capture', box, '--mu', '0.3', '--resolution',
                                   str(degrees))
    assert result == code
    if code == 0:
        assert f'capturing grasps at {degrees:g} deg resolution' in stdout
    else:
        errors = capsys.readouterr().err.strip().splitlines()
        assert len(errors) == 1 and 'capture resolution' in errors[0]


def test_poses_figure_has_a_panel_per_pose(tmp_path, box, prism):
    sizes = {}
    for name, part in (('box', box), ('prism', prism)):
        figure = tmp_path / f'{name}.png'
        code, _, document = pivot_plan(tmp_path, 'poses', part, '--figure', str(figure))
        assert code == 0
        with Image.open(figure) as image:
            assert image.format == 'PNG'
            pixels = np.asarray(image.convert('L'), dtype=float)
        sizes[name] = (pixels.shape, len(document['stable_poses']))
        assert pixels.std() > 5.0, 'the figure is blank'
        # The part's outline is drawn in every panel: dark pixels in each column of panels.
        columns = np.array_split(pixels, len(document['stable_poses']), axis=1)
        assert all((column < 128).sum() > 100 for column in columns), name
    (box_shape, box_poses), (prism_shape, prism_poses) = sizes['box'], sizes['prism']
    assert (box_poses, prism_poses) == (6, 5)
    # One row of equal panels: the width is in proportion to the number of poses.
    assert box_shape[0] == prism_shape[0]
    assert box_shape[1] / prism_shape[1] == pytest.approx(6 / 5, rel=0.01)
