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
Test whether a flat pad seats at a contact (core.pad_seating) against analytic cases.

A 40 x 40 x 10 mm base with a 10 mm wide rib 6 mm high along its top (a pinion's stub shaft in
section): a
pad pressed on the rib's side at height z seats when its footprint (half side h, sides
vertical) stays above the base's top, z - h > 10 mm, and not otherwise; a frustum's inclined
flank seats on its own face; a box side seats up to its convex top edge, the pad overhanging.
"""

import math

import numpy as np
import pytest
from shapely.geometry import box
from shapely.ops import unary_union
import trimesh

from part_builders import mesh_part
from pivot_planner.core.pad_seating import jaws_come_down, OpenJaws, pad_seats, \
    surface_points

TOLERANCE = 1e-6
UP = np.array([0.0, 0.0, 1.0])
SIDE = np.array([1.0, 0.0, 0.0])    # the rib's side facing +x, at x = 5


def _stubbed_base():
    """Return the base with its rib: the profile (x, z), 40 mm long along y."""
    profile = unary_union([box(-20.0, 0.0, 20.0, 10.0), box(-5.0, 0.0, 5.0, 16.0)])
    mesh = trimesh.creation.extrude_polygon(profile, 40.0)
    turn = np.eye(4)
    turn[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]   # (x, -z, y)
    mesh.apply_transform(turn)
    mesh.apply_translation((0.0, 20.0, 0.0))
    return mesh_part(mesh)


@pytest.fixture(scope='module')
def stubbed():
    return _stubbed_base()


@pytest.mark.parametrize('height, half_size', [
    (13.0, 2.0), (12.2, 2.0), (15.0, 4.0), (11.6, 1.5), (12.0, 2.5), (13.0, 3.5), (15.5, 6.0)])
def test_a_pad_on_a_stub_seats_only_above_the_base(stubbed, height, half_size):
    contact = np.array([5.0, 0.0, height])
    seats = pad_seats(stubbed, contact, SIDE, UP, SIDE, half_size, 4.0, TOLERANCE)
    assert seats == (height - half_size > 10.0), (height, half_size)


def test_a_round_pad_is_a_disc(stubbed):
    contact = np.array([5.0, 0.0, 12.5])
    assert pad_seats(stubbed, contact, SIDE, UP, SIDE, 2.4, 4.0, TOLERANCE, square=False)
    assert not pad_seats(stubbed, contact, SIDE, UP, SIDE, 2.6, 4.0, TOLERANCE, square=False)


def test_material_beyond_the_pads_thickness_is_no_obstacle(stubbed):
    # The base's top is 15 mm in front of the stub's side at x = 5 (the base reaches x = 20).
    contact = np.array([5.0, 0.0, 12.0])
    assert not pad_seats(stubbed, contact, SIDE, UP, SIDE, 4.0, 20.0, TOLERANCE)
    # The base's top runs out from the contact plane at the rib's foot: however thin the
    # pad, it meets it.
    assert not pad_seats(stubbed, contact, SIDE, UP, SIDE, 4.0, 1e-3, TOLERANCE)
    # Material only beyond the pad's thickness: a pad on the base's own side (x = 20) at
    # z = 5 has the rib 15 mm behind it, and nothing in front.
    assert pad_seats(stubbed, np.array([20.0, 0.0, 5.0]), SIDE, UP, SIDE, 4.0, 4.0, TOLERANCE)


def test_an_inclined_flank_seats_on_its_own_face():
    inset = 15.0 * math.tan(math.radians(30.0))
    corners = [(x, y, 0.0) for x in (-20.0, 20.0) for y in (-20.0, 20.0)] + \
        [(x, y, 15.0) for x in (-20.0 + inset, 20.0 - inset)
         for y in (-20.0 + inset, 20.0 - inset)]
    part = mesh_part(trimesh.convex.convex_hull(np.array(corners)))
    normal = np.array([math.cos(math.radians(30.0)), 0.0, math.sin(math.radians(30.0))])
    contact = np.array([20.0 - 7.5 * math.tan(math.radians(30.0)), 0.0, 7.5])
    assert pad_seats(part, contact, SIDE, UP, normal, 3.0, 4.0, TOLERANCE)


def test_a_pad_overhangs_a_convex_edge():
    part = mesh_part(trimesh.creation.box((20.0, 20.0, 20.0)))
    contact = np.array([10.0, 0.0, 9.0])       # 1 mm below the top edge
    assert pad_seats(part, contact, SIDE, UP, SIDE, 6.0, 4.0, TOLERANCE)


def test_surface_points_cover_every_triangle_within_the_spacing(stubbed):
    points = surface_points(stubbed, 1.5)
    assert points is surface_points(stubbed, 1.5)       # cached
    probes, _ = trimesh.sample.sample_surface(
        trimesh.Trimesh(stubbed.vertices, stubbed.triangles), 500, seed=3)
    from scipy.spatial import cKDTree
    distances, _ = cKDTree(points).query(probes)
    assert distances.max() <= 1.5, distances.max()


def _jaws(clearance=12.0, half_size=2.0, finger_lowest=15.0):
    """Return open jaws of the cell's proportions in mm: 4 mm pad and finger, 12 mm finger."""
    return OpenJaws(clearance=clearance, pad_half_size=half_size, pad_thickness=4.0,
                    finger_half_width=6.0, finger_thickness=4.0, finger_lowest=finger_lowest)


@pytest.mark.parametrize('height, jaws, clear', [
    # The open pad 12 to 16 mm out from the rib's side, over the base (to x = 20): it comes
    # down clear of the base's top (z = 10) when its lower edge, z - h, is above it.
    (13.0, _jaws(), True), (11.5, _jaws(), False), (15.0, _jaws(half_size=4.5), True),
    (14.0, _jaws(half_size=4.5), False),
    # Opened 16 mm past the contact, the pad comes down beyond the base's edge.
    (11.0, _jaws(clearance=16.0), True),
    # A finger reaching 5 mm below the axis, 12 to 16 mm out: over the base, below its top.
    (13.0, _jaws(clearance=8.0, finger_lowest=-5.0), False),
    (13.0, _jaws(clearance=8.0), True)])
def test_the_open_jaws_come_down_beside_a_stub_only_above_the_base(stubbed, height, jaws,
                                                                   clear):
    contact = np.array([5.0, 0.0, height])
    assert jaws_come_down(stubbed, contact, SIDE, UP, jaws, TOLERANCE) is clear


def test_the_open_jaws_come_down_beside_a_box_anywhere():
    block = mesh_part(trimesh.creation.box((40.0, 30.0, 10.0)))
    for height in (-4.0, 0.0, 4.0):
        for side in (SIDE, -SIDE):
            contact = np.array([20.0 * side[0], 0.0, height])
            assert jaws_come_down(block, contact, side, UP, _jaws(half_size=6.0), TOLERANCE)
