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
Test that the planner's resources are bounded (issue 19 items 10 and 12).

Caches and bookkeeping do not grow with distinct requests, every request is answered within
request_timeout whatever the part, the computations started at once are limited, and the
stable pose markers have a bounded size. ROS-free: planning_service, computations,
marker_mesh, setup.py.
"""

import ast
from collections import OrderedDict
import os
import shutil
import sys
import threading
import time

import numpy as np
import pytest
import trimesh

from pivot_planner.computations import (MISSING, Computations, PlannerBusyError,
                                        StillComputingError)
from pivot_planner.core import PartTooLargeError, transition_matrix
from pivot_planner.core.part_model import SUPPORTED_FORMATS
from pivot_planner.marker_mesh import decimate
from pivot_planner.planning_service import PartsLibrary, PlannerSettings

from part_builders import PARTS_DIR

PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _library_dir(root, sphere_subdivisions=None):
    library = os.path.join(str(root), 'parts')
    os.makedirs(library)
    for name in ('notched_block', 'chamfered_block'):
        for extension in ('yaml', 'stl'):
            shutil.copy(os.path.join(PARTS_DIR, f'{name}.{extension}'), library)
    if sphere_subdivisions is not None:
        # A tessellated sphere rests on every triangle: one stable pose per triangle.
        trimesh.creation.icosphere(subdivisions=sphere_subdivisions, radius=20.0).export(
            os.path.join(library, 'sphere.stl'))
        with open(os.path.join(library, 'sphere.yaml'), 'w', encoding='utf-8') as stream:
            stream.write('mesh: sphere.stl\nunits: 0.001\n')
    return library


def _containers(library):
    """Every dict the library (and its computations) holds, by attribute name."""
    found = {}
    for owner, prefix in ((library, ''), (library.computations, 'computations.')):
        for name, value in vars(owner).items():
            if isinstance(value, (dict, OrderedDict)):
                found[prefix + name] = value
    return found


def test_distinct_requests_leave_nothing_behind_but_bounded_caches(tmp_path):
    """
    Check that distinct requests leave nothing behind but bounded caches.

    3,000 distinct-mu requests grew the node from 257 to 270 MB: a lock per key was never
    removed.
    """
    settings = PlannerSettings(_library_dir(tmp_path), cache_size=4)
    library = PartsLibrary(settings)
    for index in range(300):
        mu = 0.2 + index * 1e-3
        matrix = library.matrix('notched_block', mu)
        assert matrix.mu == pytest.approx(mu)
        library.plan('notched_block', goal_pose=0, start_pose=index % 6, mu=mu)
    sizes = {name: len(value) for name, value in _containers(library).items()}
    bound = 64 * settings.cache_size   # the plan cache; the others are smaller
    assert max(sizes.values()) <= bound, sizes
    assert sizes['_matrices'] == settings.cache_size
    assert library.computations.running == 0
    # The LRU keeps the most recent: the last mu is cached, the first is not.
    cached = [mu for _, mu in library._matrices]
    assert cached[-1] == pytest.approx(0.2 + 299e-3) and 0.2 not in cached


def test_a_cached_matrix_equals_a_fresh_one_after_lru_eviction(tmp_path):
    library = PartsLibrary(PlannerSettings(_library_dir(tmp_path), cache_size=1))
    first = library.matrix('notched_block', 0.3)
    library.matrix('notched_block', 0.4)   # evicts 0.3
    again = library.matrix('notched_block', 0.3)
    assert again is not first
    part = library.part('notched_block')
    direct = transition_matrix(part.model, part.poses, 0.3, limits=library.settings.limits)
    for i in range(direct.m):
        for j in range(direct.m):
            a, b = again.transitions[i][j], direct.transitions[i][j]
            assert (a is None) == (b is None)
            if a is not None:
                assert a.required_mu == pytest.approx(b.required_mu)


def test_an_unexpected_error_of_one_part_is_that_part_s_status(tmp_path, monkeypatch):
    """A Qhull error of one part escaped and failed list_parts for the whole library."""
    import pivot_planner.planning_service as service
    real = service.load_library_part

    def flaky(definition):
        if definition.part_id == 'chamfered_block':
            raise RuntimeError('QH6214 qhull input error')
        return real(definition)

    monkeypatch.setattr(service, 'load_library_part', flaky)
    library = PartsLibrary(PlannerSettings(_library_dir(tmp_path)))
    broken = library.status('chamfered_block')
    assert 'RuntimeError: QH6214' in str(broken.error) and broken.loaded is None
    assert library.status('notched_block').loaded is not None


def test_a_slow_part_is_answered_within_the_request_timeout_and_then_refused(tmp_path):
    """
    Answer a slow part within the request timeout, and then refuse it.

    A 1.3M-triangle sphere ran 5 minutes without an answer. A request now waits at most
    request_timeout; the load goes on in the background, and its result (here: too many stable
    poses for a matrix) is what the next request gets.
    """
    settings = PlannerSettings(_library_dir(tmp_path, sphere_subdivisions=4),
                               request_timeout=0.05, max_stable_poses=1000)
    library = PartsLibrary(settings)
    cached = library.status('notched_block', timeout=60.0)
    assert cached.loaded is not None
    begin = time.monotonic()
    status = library.status('sphere')
    waited = time.monotonic() - begin
    assert isinstance(status.error, StillComputingError), status
    assert 'still being computed' in str(status.error) and "'sphere'" in str(status.error)
    assert waited < 1.0
    # A cached part is answered meanwhile, whatever the timeout.
    assert library.status('notched_block', timeout=0.0) is cached
    with library.computations.unbounded():
        final = library.status('sphere')
    assert isinstance(final.error, PartTooLargeError), final
    assert '5120 stable poses, more than the 1000' in str(final.error)
    assert library.status('sphere') is final   # kept: not loaded again
    assert library.computations.running == 0


def test_too_many_computations_at_once_are_refused(tmp_path):
    settings = PlannerSettings(_library_dir(tmp_path, sphere_subdivisions=4),
                               request_timeout=0.01, max_computations=1)
    library = PartsLibrary(settings)
    assert isinstance(library.status('sphere').error, StillComputingError)
    busy = library.status('notched_block')
    assert isinstance(busy.error, PlannerBusyError), busy
    assert '1 computations are under way' in str(busy.error)
    deadline = time.monotonic() + 120.0
    while library.computations.running and time.monotonic() < deadline:
        time.sleep(0.05)
    # Once the sphere is done, the part loads (waiting longer than the 10 ms default).
    assert library.status('notched_block', timeout=60.0).loaded is not None


def test_concurrent_requests_share_one_computation():
    lock = threading.Lock()
    computations = Computations(lock, timeout=10.0, max_running=4)
    calls = []
    store = {}
    gate = threading.Event()

    def make():
        calls.append(1)
        gate.wait(5.0)
        with lock:
            store['key'] = 42
        return 42

    results = []
    threads = [threading.Thread(target=lambda: results.append(computations.result(
        'key', lambda: store.get('key', MISSING), make, 'the answer'))) for _ in range(8)]
    for thread in threads:
        thread.start()
    time.sleep(0.2)
    gate.set()
    for thread in threads:
        thread.join(10.0)
    assert results == [42] * 8 and len(calls) == 1
    assert computations.running == 0


def test_an_error_reaches_every_waiting_request_and_is_not_kept():
    computations = Computations(threading.Lock(), timeout=5.0, max_running=2)

    def fail():
        raise ValueError('no good')

    for _ in range(2):
        with pytest.raises(ValueError, match='no good'):
            computations.result('k', lambda: MISSING, fail, 'a failure')
    assert computations.running == 0


# -- markers ------------------------------------------------------------------------------------

@pytest.mark.parametrize('bound', [50, 500, 5000])
def test_decimation_bounds_the_triangles_and_keeps_the_shape(bound):
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=20.0)   # 20,480 triangles
    vertices, triangles = decimate(sphere.vertices, sphere.faces, bound)
    assert 0 < len(triangles) <= bound
    radii = np.linalg.norm(vertices, axis=1)
    # Cluster means lie inside the sphere, near it for a fine grid.
    assert radii.max() <= 20.0 + 1e-9
    assert radii.min() > (14.0 if bound >= 500 else 8.0)
    np.testing.assert_allclose(vertices.max(axis=0), 20.0, rtol=0.35)
    # Outward winding kept: the signed volume is positive and near the sphere's.
    corners = vertices[triangles]
    volume = np.einsum('ij,ij->i', corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6
    assert volume > (0.6 if bound >= 500 else 0.2) * 4.0 / 3.0 * np.pi * 20.0 ** 3


def test_a_small_mesh_is_shown_as_it_is():
    box = trimesh.creation.box([1.0, 2.0, 3.0])
    vertices, triangles = decimate(box.vertices, box.faces, 12)
    assert vertices is not None and np.array_equal(triangles, box.faces)


# -- installation -------------------------------------------------------------------------------

def test_setup_installs_every_mesh_format_of_the_parts_directory(tmp_path, monkeypatch):
    """
    Check that setup.py installs every mesh format of the parts directory.

    setup.py installed only *.stl and *.yaml: an OFF mesh the loader reads was missing after
    install.
    """
    source = open(os.path.join(PACKAGE_DIR, 'setup.py'), encoding='utf-8').read()
    tree = ast.parse(source)
    formats = next(ast.literal_eval(node.value) for node in tree.body
                   if isinstance(node, ast.Assign) and
                   getattr(node.targets[0], 'id', '') == 'MESH_FORMATS')
    assert tuple(formats) == tuple(SUPPORTED_FORMATS)
    os.makedirs(tmp_path / 'parts')
    names = ['a.yaml', 'b.yml', 'c.stl', 'd.obj', 'e.ply', 'f.off', 'G.OFF', 'notes.txt']
    for name in names:
        (tmp_path / 'parts' / name).write_text('x')
    captured = {}
    import setuptools
    monkeypatch.setattr(setuptools, 'setup', lambda **kwargs: captured.update(kwargs))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, 'argv', ['setup.py'])
    exec(compile(source, 'setup.py', 'exec'), {'__name__': '__main__'})
    installed = dict(captured['data_files'])['share/pivot_planner/parts']
    assert sorted(os.path.basename(p) for p in installed) == sorted(names[:-1])
