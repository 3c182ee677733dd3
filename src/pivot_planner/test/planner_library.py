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

"""A parts library for the planner node tests: good parts, a broken mesh, escaping paths."""

import os
import shutil

import numpy as np
import trimesh

from part_builders import DIFFERENTIAL, PARTS_DIR


def make_library(root):
    """Write the test library under ``root``; returns its directory."""
    library = os.path.join(root, 'parts')
    os.makedirs(library)
    for name in ('notched_block', 'chamfered_block'):
        for extension in ('yaml', 'stl'):
            shutil.copy(os.path.join(PARTS_DIR, f'{name}.{extension}'), library)
    vertices = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0], [0, 0, 30.0]])
    trimesh.convex.convex_hull(vertices).export(os.path.join(library, 'pyramid.stl'))
    _definition(library, 'pyramid', 'pyramid.stl', mu=0.3)
    box = trimesh.creation.box([10.0, 10.0, 10.0])
    trimesh.Trimesh(box.vertices, box.faces[2:]).export(os.path.join(library, 'open_box.stl'))
    _definition(library, 'broken', 'open_box.stl')
    trimesh.creation.box([10.0, 10.0, 10.0]).export(os.path.join(root, 'outside.stl'))
    _definition(library, 'escape', '../outside.stl')
    _definition(library, 'absolute', os.path.join(root, 'outside.stl'))
    os.symlink(os.path.join(root, 'outside.stl'), os.path.join(library, 'link.stl'))
    _definition(library, 'symlinked', 'link.stl')
    shutil.copy(os.path.join(DIFFERENTIAL, 'diff_pinion.stl'), library)
    _definition(library, 'pinion', 'diff_pinion.stl', min_margin=0.05)
    return library


def _definition(library, part_id, mesh, mu=0.5, min_margin=0.0):
    with open(os.path.join(library, f'{part_id}.yaml'), 'w', encoding='utf-8') as stream:
        stream.write(f'mesh: {mesh}\nunits: 0.001\nmu: {mu}\ndensity: 1000.0\n'
                     f'min_margin: {min_margin}\n')
