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
Test plans to a target up to the part's symmetry (planning_service with core.symmetry).

A start already equivalent to the goal needs no grasp, a plan may end on any pose of the
goal's class at the yaw equivalent to the goal's, and the plan lengths count the whole
class.
"""

import math
import os
import shutil

import numpy as np
import pytest
import shapely.geometry
import trimesh
from scipy.spatial import cKDTree

from pivot_planner.core.orientation import DOWN, matrix_to_quaternion, rest_rotation
from pivot_planner.core.transition_graph import UNREACHABLE, plan_lengths
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

from part_builders import PARTS_DIR


def _cross(span=48.0, width=14.0, thickness=10.0):
    a, w = span / 2, width / 2
    outline = [(-a, -w), (-w, -w), (-w, -a), (w, -a), (w, -w), (a, -w), (a, w), (w, w),
               (w, a), (-w, a), (-w, w), (-a, w)]
    return trimesh.creation.extrude_polygon(shapely.geometry.Polygon(outline), thickness)


SHAPES = {'square_prism': lambda: trimesh.creation.box([30.0, 30.0, 12.0]),
          'cross_plate': _cross}


@pytest.fixture(scope='module')
def library(tmp_path_factory):
    root = tmp_path_factory.mktemp('symmetric_parts')
    for name, build in SHAPES.items():
        build().export(os.path.join(root, f'{name}.stl'))
        with open(os.path.join(root, f'{name}.yaml'), 'w', encoding='utf-8') as stream:
            stream.write(f'mesh: {name}.stl\nunits: 0.001\nmu: 0.5\ndensity: 1000.0\n')
    # A sample part with a half turn (C2): its classes' poses lie at different distances.
    for extension in ('yaml', 'stl'):
        shutil.copy(os.path.join(PARTS_DIR, f'notched_block.{extension}'), root)
    # No shallow or transient poses: the raw plan lengths are then the truth to compare with.
    return PartsLibrary(PlannerSettings(str(root), min_well_depth=0.0, transient_depth=0.0))


def _flat_poses(part):
    """Return the ids of the poses resting on the two large faces (normals along the part's z)."""
    return [p.id for p in part.poses if abs(p.normal[2]) > 0.99]


def _same_points(part, first, second, tolerance):
    """
    Tell whether the mesh's vertices turned by both orientations are the same point set.

    Independent of the group; turned about the COG.
    """
    points = np.asarray(part.model.vertices) - np.asarray(part.model.com)
    a, b = points @ first.T, points @ second.T
    distances, _ = cKDTree(a).query(b)
    return distances.max() <= tolerance


@pytest.mark.parametrize('name', sorted(SHAPES))
def test_flipped_flat_face_is_the_target_with_no_grasp(library, name):
    part = library.part(name)
    up, down = _flat_poses(part)
    assert library.goal_class(name, up) == tuple(sorted((up, down)))
    for goal, start in ((up, down), (down, up)):
        result = library.plan(name, goal, 0.3, start_pose=start)
        assert len(result.plan.steps) == 0, result.message
        assert library.plan_lengths(name, library.matrix(name, 0.0))[start, goal] == 0
    # Without symmetry the flip is a real reorientation: at least one grasp.
    raw = plan_lengths(library.matrix(name, 0.0))
    assert raw[down, up] >= 1


@pytest.mark.parametrize('name', sorted(SHAPES) + ['notched_block'])
def test_plan_ending_on_an_equivalent_pose_is_the_target_up_to_symmetry(library, name):
    part = library.part(name)
    classes = library.pose_classes(name)
    size = float(np.linalg.norm(np.ptp(np.asarray(part.model.vertices), axis=0)))
    matrix = library.matrix(name, 0.0)
    raw = plan_lengths(matrix)
    lengths = library.plan_lengths(name, matrix)
    turned = 0
    for members in classes.classes:
        for goal in members:
            for start in range(len(part.poses)):
                if start in members or all(raw[start, k] == UNREACHABLE for k in members):
                    continue
                result = library.plan(name, goal, 0.7, start_pose=start, max_steps=6)
                reached = result.plan.poses[-1]
                assert reached in members
                fewest = min(raw[start, k] for k in members if raw[start, k] != UNREACHABLE)
                assert len(result.plan.steps) == fewest == lengths[start, goal]
                if raw[start, goal] == fewest:
                    assert reached == goal   # ties go to the goal itself
                final = result.orientations[-1]
                # It rests on the pose reached ...
                assert (final.T @ DOWN) @ part.poses[reached].normal > math.cos(1e-6)
                # ... and is the target's placement: the same points as the target's.
                target = rest_rotation(part.poses[goal].normal, 0.7)
                assert _same_points(part, final, target, 1e-3 * size)
                # The equivalent nearest the pivot's own yaw, not always the goal's orientation.
                turned += not np.allclose(final, target, atol=1e-6)
    if name != 'notched_block':
        assert turned > 0   # the quarter-turn yaw fold of the flat faces is used


def test_wrong_yaw_is_not_the_same_points(library):
    # The check above can fail: a square prism turned by 45 deg is another point set.
    part = library.part('square_prism')
    goal = _flat_poses(part)[0]
    target = rest_rotation(part.poses[goal].normal, 0.0)
    size = float(np.linalg.norm(np.ptp(np.asarray(part.model.vertices), axis=0)))
    assert not _same_points(part, rest_rotation(part.poses[goal].normal, math.pi / 4),
                            target, 1e-3 * size)
    assert _same_points(part, rest_rotation(part.poses[goal].normal, math.pi / 2), target,
                        1e-3 * size)


def test_observed_start_on_the_flipped_face_needs_no_grasp(library):
    part = library.part('cross_plate')
    up, down = _flat_poses(part)
    observed = matrix_to_quaternion(rest_rotation(part.poses[down].normal, 1.0))
    result = library.plan('cross_plate', up, 0.0, start_orientation=observed)
    assert result.plan.steps == () or len(result.plan.steps) == 0
    assert 'under the symmetry D4' in result.message
