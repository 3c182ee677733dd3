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
Physics check of optimal pivot grasps in PyBullet.

The part, hinged on the planned grasp axis and lifted, swings until gravity points along the
goal normal f in the part frame, and set down it rests on face f.

The hinge is two point-to-point constraints at the planned contacts (pybullet.md, model B);
the part body (pivot_workcell_sim.part_body) collides as its convex hull, or as its convex
decomposition when non-convex, with the mesh's exact mass, COM and principal inertia.

Every grasp that hangs the COG at most 8 % of the part's size below the axis is run too:
the small-hang case of the executor README's known limitation. A hinge cannot slip, so these
swing onto the goal like the others: the limitation (a grasp slipping while the part still
drags on the table) is one of the friction pads, not of the plan; the pads on such a grasp
are tested in src/pivot_executor/test/test_pivot_in_workcell.py.
"""

import os

from ament_index_python.packages import get_package_share_directory
import numpy as np
import pytest

from physics_harness import Table, angle_deg
from pivot_planner.core import load_part, stable_poses, transition_matrix

pytestmark = pytest.mark.slow

PARTS_DIR = os.path.join(get_package_share_directory('pivot_planner'), 'parts')
SMALL_HANG = 0.08    # of the part's size: the hang distances of the known limitation
SMALL_HANG_GRASPS = {'notched_block': 0, 'chamfered_block': 8, 'motor_cover': 3}


def simulate_pivot(part, poses, transition, density):
    """
    Rest on the start pose, hinge at the planned contacts, lift, settle, set down, release.

    Returns the hang error [deg] (gravity in the part frame against the goal normal) and the
    gravity direction in the part frame at the end.
    """
    table = Table(part, density)
    try:
        goal = poses[transition.to_id]
        table.rest_on(poses[transition.from_id])
        grasp = transition.grasp
        table.hinge([grasp.contact_positive, grasp.contact_negative])
        lift = 1.5 * part.size + grasp.hang_distance
        table.move_hinge(lift, 240)
        table.step(240 + 1200)
        hang_error = angle_deg(table.down_in_part(), goal.normal)
        # Set down: lower the axis until the part touches the table in pose f, then release.
        axis_height = goal.com_height + grasp.hang_distance + 0.0005
        table.move_hinge(axis_height - table.anchors[0][2], 240)
        table.release()
        table.step(480)
        return hang_error, table.down_in_part()
    finally:
        table.close()


@pytest.mark.parametrize('name, density', [('notched_block', 2700.0),
                                           ('chamfered_block', 1050.0),
                                           ('motor_cover', 1150.0)])
def test_optimal_grasps_end_on_the_goal_face(name, density):
    part = load_part(os.path.join(PARTS_DIR, f'{name}.stl'), scale=0.001)
    poses = stable_poses(part, min_margin=5e-4)
    # Robust poses only: ones that tip over beyond 5 degrees of tilt, so the hinge's
    # settling error (about 1 degree of bearing-less damping) cannot tip it.
    robust = {pose.id for pose in poses if pose.margin > np.tan(np.radians(5.0)) * pose.com_height}
    matrix = transition_matrix(part, poses, mu=np.inf)
    arcs = [item for row in matrix.transitions for item in row
            if item is not None and item.accessible and item.to_id in robust and
            item.from_id in robust]
    small = [arc for arc in arcs if arc.grasp.hang_distance <= SMALL_HANG * part.size]
    large = [arc for arc in arcs if arc.grasp.hang_distance > SMALL_HANG * part.size]
    rng = np.random.default_rng(23)
    chosen = [large[k] for k in sorted(rng.choice(len(large), size=min(6, len(large)),
                                                  replace=False))]
    assert len(chosen) >= 3, (name, len(large))
    # The chamfered block 8 such grasps (0.3 to 4.7 mm), the motor cover 3 (2.0 to 3.0 mm).
    assert len(small) == SMALL_HANG_GRASPS[name], (name, len(small))
    for arc in small + chosen:
        hang_error, resting = simulate_pivot(part, poses, arc, density)
        assert hang_error < 3.0, (name, arc.from_id, arc.to_id, hang_error)
        faces = [angle_deg(resting, pose.normal) for pose in poses]
        assert int(np.argmin(faces)) == arc.to_id, (name, arc.from_id, arc.to_id, faces)
        assert min(faces) < 2.0
