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
Physics checks of quasi-static tumbling in PyBullet.

- Capturing pivot grasps: hinged on the planned contacts and lifted, the part hangs in the
  planned configuration q; lowered until it first touches the table and released from rest
  (with small random perturbations of the release pose), it tumbles onto the goal pose f,
  with the yaw that the tumble's rotation (TumblePath.rotation) predicts.
- Pose probabilities: gentle releases (at rest, lowest point 0.1 mm above the table) from
  uniformly random orientations land on the stable poses with the exact quasi-static
  probabilities (total variation distance at most 0.05 over 2000 drops).
"""

import math
import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from physics_harness import Table, angle_deg
from pivot_planner.core import (capture_regions, capturing_grasps, gauss_map, load_part,
                                stable_poses, tumble)
from pivot_planner.core.orientation import DOWN, yaw_about_vertical

pytestmark = pytest.mark.slow

PARTS_DIR = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
TRIALS = 20
PERTURBATION_DEG = 0.5


def _robust_part(name):
    part = load_part(os.path.join(PARTS_DIR, f'{name}.stl'), scale=0.001)
    # Poses whose projected COG is within 1 mm of the edge do not stay put in a simulation
    # with 0.1 mm collision margins (the chamfered block's +x face: margin 0.6 mm, energy well
    # 0.01 mm deep); the Gauss map treats them as facets that tip.
    poses = stable_poses(part, min_margin=1e-3)
    return part, poses


def _final_pose(table, poses):
    down = table.down_in_part()
    return int(np.argmax([down @ pose.normal for pose in poses]))


@pytest.mark.parametrize('name, density', [('notched_block', 2700.0),
                                           ('chamfered_block', 1050.0),
                                           ('motor_cover', 1150.0)])
def test_every_capturing_grasp_tumbles_onto_its_goal(name, density):
    part, poses = _robust_part(name)
    gauss = gauss_map(part, poses)
    regions = capture_regions(gauss)
    captures = [c for c in capturing_grasps(part, poses, regions).values() if c is not None]
    assert len(captures) >= len(poses)
    rng = np.random.default_rng(7)
    failures = []
    worst_yaw = 0.0
    for capture in captures:
        grasp = capture.grasp
        table = Table(part, density)
        try:
            table.rest_on(poses[capture.from_id])
            table.hinge([grasp.contact_positive, grasp.contact_negative])
            lift = 1.2 * part.size + grasp.hang_distance
            # Lift briskly: a grasp below the COG starts its swing from an unstable balance.
            table.move_hinge(lift, 120)
            table.step(900)
            hang_error = angle_deg(table.down_in_part(), grasp.configuration)
            # The point-to-point hinge settles within a few degrees (no bearing friction).
            assert hang_error < 6.0, (name, capture.from_id, capture.to_id, hang_error)
            # Lower until the lowest point is 0.1 mm above the table, then release.
            table.move_hinge(-(table.lowest_point() - 1e-4), 360)
            table.step(120)
            _, rotation = table.pose()
            table.release()
            landed = 0
            for _ in range(TRIALS):
                tilt = Rotation.from_rotvec(np.radians(PERTURBATION_DEG) *
                                            Rotation.random(random_state=rng.integers(1 << 31))
                                            .apply([1.0, 0.0, 0.0])).as_matrix()
                released = tilt @ rotation
                table.place(released)
                table.settle()
                if _final_pose(table, poses) != capture.to_id:
                    continue
                landed += 1
                # Rolling without spin, the tumble leaves a known yaw.
                predicted = released @ tumble(gauss, released.T @ DOWN).rotation
                normal = poses[capture.to_id].normal
                yaw_error = abs(math.remainder(yaw_about_vertical(table.pose()[1], normal) -
                                               yaw_about_vertical(predicted, normal),
                                               2 * math.pi))
                worst_yaw = max(worst_yaw, math.degrees(yaw_error))
            if landed < 0.95 * TRIALS:
                failures.append((capture.from_id, capture.to_id, landed, capture.depth))
        finally:
            table.close()
    assert not failures, (name, len(captures), failures)
    # The executor turns the wrist by the predicted yaw; the cell's tolerance is 0.15 rad.
    assert worst_yaw < 3.0, (name, worst_yaw)


@pytest.mark.parametrize('name', ['notched_block', 'motor_cover'])
def test_pose_probabilities_match_gentle_drops(name):
    part, poses = _robust_part(name)
    probability = gauss_map(part, poses).probabilities()
    table = Table(part, density=1000.0, friction=1.0)
    rng = np.random.default_rng(5)
    counts = np.zeros(len(poses))
    try:
        for _ in range(2000):
            table.place(Rotation.random(random_state=rng.integers(1 << 31)).as_matrix())
            table.settle()
            counts[_final_pose(table, poses)] += 1
    finally:
        table.close()
    frequency = counts / counts.sum()
    distance = 0.5 * np.abs(frequency - probability).sum()
    assert distance <= 0.05, (name, distance, frequency.round(3), probability.round(3))
