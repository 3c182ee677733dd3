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

"""Regenerate the bundled sample meshes of src/pivot_planner/parts (run once; files committed)."""
import os
import shutil

import pybullet_data
import shapely.geometry
import trimesh

PARTS = os.path.join(os.path.dirname(__file__), '..', 'src', 'pivot_planner', 'parts')

# Like the paper's Fig. 3: a 9-gon extruded, 18 vertices, 11 faces, 27 edges [mm].
NOTCHED_OUTLINE = [(0, 0), (60, 0), (60, 40), (45, 40), (40, 20), (30, 30), (20, 20), (15, 40),
                   (0, 40)]

# A convex chamfered block [mm]: a 50 x 30 x 20 box with one long edge cut at 45 degrees.
CHAMFER_OUTLINE = [(0, 0), (30, 0), (30, 10), (20, 20), (0, 20)]


def main():
    notched = trimesh.creation.extrude_polygon(shapely.geometry.Polygon(NOTCHED_OUTLINE), 30.0)
    notched.export(os.path.join(PARTS, 'notched_block.stl'))
    chamfer = trimesh.creation.extrude_polygon(shapely.geometry.Polygon(CHAMFER_OUTLINE), 50.0)
    chamfer.export(os.path.join(PARTS, 'chamfered_block.stl'))
    shutil.copy(os.path.join(pybullet_data.getDataPath(), 'differential', 'diff_motor_cover.stl'),
                os.path.join(PARTS, 'motor_cover.stl'))


if __name__ == '__main__':
    main()
