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
Convex decomposition of a part mesh for the simulator's collision shape.

Bullet collides a dynamic mesh only as convex hulls (pybullet.md section 4), so a single hull
fills a bracket's notch and the jaws close on air where the planner put contacts on the real
surface. A non-convex part therefore collides as a set of convex pieces from CoACD
(collision-aware approximate convex decomposition); PyBullet's V-HACD is the fallback when
CoACD is missing, fails or overruns its time budget, and a single hull the last resort.

Decomposing is slow (seconds to minutes), so it is done once per mesh and setting: results are
kept in memory and on disk (``$PIVOT_CACHE_DIR``, else ``~/.cache/pivot_feeder/decompositions``)
as an OBJ file with one ``o`` object per hull, keyed by a hash of the mesh (metres) and the
settings. CoACD runs in a child interpreter so that its time budget is enforced, and meshes above
a triangle budget are simplified first, so a new part type never stalls the cell unbounded.
"""

from dataclasses import asdict, dataclass
import hashlib
import importlib.util
import logging
import json
import os
import subprocess
import sys
import tempfile
import time
from typing import Dict, Tuple

import numpy as np
import trimesh

from pivot_planner.marker_mesh import decimate

__all__ = ['DecompositionSettings', 'DEFAULT_SETTINGS', 'Decomposition', 'decompose',
           'coacd_options',
           'is_convex', 'cache_dir', 'read_hulls', 'write_hulls', 'simplify', 'warm_cache']

_LOG = logging.getLogger(__name__)
_FORMAT = 1                 # bump when the cache file layout or the pipeline changes
CONVEX_TOLERANCE = 1e-6     # relative volume difference under which a mesh is its own hull
WORKER_THREADS = 2          # at most this many OpenMP threads in a decomposition worker


@dataclass(frozen=True)
class DecompositionSettings:
    """
    CoACD settings (its names) and the budgets that keep a decomposition bounded.

    Measured on the bundled parts and generated brackets, channels, crosses and holed plates
    (README of pivot_workcell_sim, "Collision shapes"): the defaults put every planned contact
    within 0.5 mm of the collision surface at a few seconds per part on a busy 2-core machine.
    """

    threshold: float = 0.05          # concavity (CoACD's normalised units) a hull may keep
    max_convex_hull: int = 32        # hulls are merged down to this many (-1: no limit)
    preprocess_mode: str = 'auto'    # manifold remeshing only for a non-manifold input
    preprocess_resolution: int = 50  # its voxel resolution
    resolution: int = 2000           # surface samples for the concavity metric
    mcts_nodes: int = 20
    mcts_iterations: int = 100
    mcts_max_depth: int = 3
    seed: int = 0                    # CoACD's plane search is random: fixed for determinism
    # A detailed mesh (a gear's teeth) gets a coarser search: at the settings above CoACD
    # ran past 4 min on the differential's 14.8k-triangle bevel pinion, even simplified to
    # 3,000 triangles, and V-HACD's shape then lost the planned tooth contacts; with these it
    # takes 41-45 s (docs/results.md).
    coarse_above: int = 5000         # meshes with more triangles get the coarse settings
    coarse_threshold: float = 0.1
    coarse_resolution: int = 1000
    coarse_mcts_nodes: int = 10
    coarse_mcts_iterations: int = 40
    coarse_mcts_max_depth: int = 2
    max_triangles: int = 20000       # larger meshes are simplified to this many first
    time_limit: float = 120.0        # [s] CoACD past this falls back to V-HACD
    fallback_time_limit: float = 60.0   # [s] V-HACD past this falls back to the hull


DEFAULT_SETTINGS = DecompositionSettings()


@dataclass(frozen=True)
class Decomposition:
    """Convex pieces of a mesh, in the mesh's frame and units (metres)."""

    hulls: Tuple[np.ndarray, ...]   # each (k, 3) float: one convex piece's vertices
    method: str                     # 'convex', 'coacd', 'vhacd' or 'hull'
    seconds: float                  # time spent decomposing (0 when read from the cache)
    path: str                       # the cache file ('' for a convex mesh)


_MEMORY: Dict[str, Decomposition] = {}


def cache_dir() -> str:
    """Return the decomposition cache directory (created as needed)."""
    directory = os.environ.get('PIVOT_CACHE_DIR') or os.path.join(
        os.path.expanduser('~'), '.cache', 'pivot_feeder', 'decompositions')
    os.makedirs(directory, exist_ok=True)
    return directory


def is_convex(vertices, triangles) -> bool:
    """Tell whether the closed mesh fills its convex hull (volumes within CONVEX_TOLERANCE)."""
    mesh = trimesh.Trimesh(vertices, triangles, process=False)
    hull = trimesh.convex.convex_hull(np.asarray(vertices))
    return abs(hull.volume - abs(mesh.volume)) <= CONVEX_TOLERANCE * hull.volume


_COARSE = ('threshold', 'resolution', 'mcts_nodes', 'mcts_iterations', 'mcts_max_depth')
_BUDGETS = ('max_triangles', 'time_limit', 'fallback_time_limit', 'coarse_above')


def coacd_options(settings: DecompositionSettings, triangle_count: int) -> Dict:
    """Return CoACD's keyword arguments for a mesh of ``triangle_count`` triangles."""
    options = asdict(settings)
    coarse = {name: options.pop(f'coarse_{name}') for name in _COARSE}
    if triangle_count > settings.coarse_above:
        options.update(coarse)
    for name in _BUDGETS:
        options.pop(name)
    return options


def mesh_key(vertices, triangles, settings: DecompositionSettings) -> str:
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(vertices, dtype='<f8').tobytes())
    digest.update(np.ascontiguousarray(triangles, dtype='<i8').tobytes())
    # What decides the result: the options CoACD is run with and the triangle budget (the
    # time budgets and the coarse settings of a mesh that does not get them do not).
    described = dict(coacd_options(settings, len(triangles)), format=_FORMAT,
                     max_triangles=settings.max_triangles)
    digest.update(repr(sorted(described.items())).encode())
    return digest.hexdigest()[:32]


def decompose(vertices, triangles, settings: DecompositionSettings = DEFAULT_SETTINGS
              ) -> Decomposition:
    """
    Return the convex pieces of a closed mesh (metres).

    From memory, the disk cache, or computed (and cached). A convex mesh is its own single hull,
    never decomposed.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    key = mesh_key(vertices, triangles, settings)
    if key in _MEMORY:
        return _MEMORY[key]
    if is_convex(vertices, triangles):
        result = Decomposition((trimesh.convex.convex_hull(vertices).vertices,), 'convex',
                               0.0, '')
        _MEMORY[key] = result
        return result
    path = os.path.join(cache_dir(), f'{key}.obj')
    if os.path.exists(path):
        try:
            hulls, method = read_hulls(path)
            result = Decomposition(hulls, method, 0.0, path)
            _MEMORY[key] = result
            return result
        except (OSError, ValueError) as error:
            _LOG.warning('unreadable decomposition cache %s (%s): decomposing again', path, error)
    begin = time.perf_counter()
    hulls, method = _compute(vertices, triangles, settings)
    seconds = time.perf_counter() - begin
    write_hulls(path, hulls, method)
    result = Decomposition(hulls, method, seconds, path)
    _MEMORY[key] = result
    _LOG.info('decomposed a %d-triangle mesh into %d hulls by %s in %.2f s',
              len(triangles), len(hulls), method, seconds)
    return result


def _compute(vertices, triangles, settings):
    """(hulls, method): CoACD, else V-HACD, else the single hull."""
    if len(triangles) > settings.max_triangles:
        vertices, triangles = simplify(vertices, triangles, settings.max_triangles)
    try:
        return _coacd_with_time_limit(vertices, triangles, settings), 'coacd'
    except Exception as error:    # missing, crashed or too slow: the fallback decides
        _LOG.warning('CoACD failed (%s): falling back to V-HACD', error)
    try:
        return _vhacd(vertices, triangles, settings.fallback_time_limit), 'vhacd'
    except Exception as error:
        _LOG.warning('V-HACD failed (%s): colliding as the convex hull', error)
    return (trimesh.convex.convex_hull(vertices).vertices,), 'hull'


def _clean_hulls(pieces):
    hulls = []
    for piece in pieces:
        piece = np.asarray(piece, dtype=np.float64)
        if len(piece) >= 4 and np.linalg.matrix_rank(piece - piece.mean(axis=0), tol=1e-9) == 3:
            hulls.append(trimesh.convex.convex_hull(piece).vertices)
    if not hulls:
        raise RuntimeError('the decomposition has no solid piece')
    return tuple(hulls)


# Run by a fresh interpreter (``python -c``), which needs nothing but numpy and coacd: unlike
# multiprocessing it never re-imports the caller's main module, and a time-out can kill it.
_WORKER = """
import json, sys
import numpy as np
import coacd
coacd.set_log_level('error')
source, target, options = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
with np.load(source) as mesh:
    vertices, triangles = mesh['vertices'], mesh['triangles'].astype(np.int32)
pieces = coacd.run_coacd(coacd.Mesh(vertices, triangles), **options)
np.savez(target, *[points for points, _ in pieces])
"""


def _coacd_with_time_limit(vertices, triangles, settings):
    # Fail here when it is not installed, without loading its library (and its OpenMP runtime)
    # into this process: only the child, whose time budget is enforced, runs it.
    if importlib.util.find_spec('coacd') is None:
        raise ModuleNotFoundError('coacd is not installed (pip install coacd)')
    options = coacd_options(settings, len(triangles))
    with tempfile.TemporaryDirectory(prefix='pivot_coacd_') as scratch:
        source = os.path.join(scratch, 'mesh.npz')
        target = os.path.join(scratch, 'hulls.npz')
        np.savez(source, vertices=vertices, triangles=triangles)
        _run_worker(_WORKER, [source, target, json.dumps(options)], settings.time_limit,
                    'CoACD')
        with np.load(target) as stored:
            pieces = [stored[name] for name in stored.files]
    return _clean_hulls(pieces)


_VHACD_WORKER = """
import sys
import pybullet
pybullet.vhacd(sys.argv[1], sys.argv[2], sys.argv[3], resolution=100000, concavity=0.0005,
               maxNumVerticesPerCH=64)
"""


def _vhacd(vertices, triangles, time_limit):
    with tempfile.TemporaryDirectory(prefix='pivot_vhacd_') as scratch:
        source = os.path.join(scratch, 'in.obj')
        target = os.path.join(scratch, 'out.obj')
        trimesh.Trimesh(vertices, triangles, process=False).export(source)
        _run_worker(_VHACD_WORKER, [source, target, os.path.join(scratch, 'log.txt')],
                    time_limit, 'V-HACD')
        hulls, _ = read_hulls(target)
    return _clean_hulls(hulls)


def _run_worker(script, arguments, time_limit, name):
    """
    Run ``script`` in a fresh interpreter, killed past ``time_limit`` seconds.

    Its output is captured: V-HACD prints its usage text and progress.
    """
    # OpenMP sizes its pool by the CPUs the host shows, not the share a container gets:
    # spinning threads beyond that share only slow the decomposition (and the cell) down.
    environment = dict(os.environ)
    environment.setdefault('OMP_NUM_THREADS', str(min(os.cpu_count() or 1, WORKER_THREADS)))
    try:
        run = subprocess.run([sys.executable, '-c', script] + list(arguments),
                             capture_output=True, text=True, timeout=time_limit, check=False,
                             env=environment)
    except subprocess.TimeoutExpired:
        raise TimeoutError(f'{name} took longer than {time_limit:g} s') from None
    if run.returncode != 0:
        last = (run.stderr.strip().splitlines() or ['no message'])[-1]
        raise RuntimeError(f'{name} exited with code {run.returncode}: {last}')


def simplify(vertices, triangles, max_triangles):
    """
    Return a coarser mesh of at most ``max_triangles`` triangles.

    By vertex clustering on a grid (bounded, linear time; the planner's pose markers are
    decimated the same way, by pivot_planner.marker_mesh.decimate); CoACD's preprocessing
    remeshes it if it is not manifold.
    """
    return decimate(vertices, triangles, max_triangles)


def write_hulls(path, hulls, method):
    """Write hulls as one OBJ object each (atomically: parallel cells may share the cache)."""
    lines = [f'# pivot_feeder convex decomposition, method {method}, format {_FORMAT}']
    offset = 1
    for index, points in enumerate(hulls):
        hull = trimesh.convex.convex_hull(points)
        lines.append(f'o hull_{index}')
        lines.extend('v %r %r %r' % tuple(map(float, point)) for point in hull.vertices)
        lines.extend('f %d %d %d' % tuple(int(i) + offset for i in face) for face in hull.faces)
        offset += len(hull.vertices)
    directory = os.path.dirname(path) or '.'
    handle, scratch = tempfile.mkstemp(dir=directory, suffix='.obj.part')
    with os.fdopen(handle, 'w', encoding='ascii') as stream:
        stream.write('\n'.join(lines) + '\n')
    os.replace(scratch, path)


def read_hulls(path):
    """(hulls, method) of an OBJ file: one hull per ``o`` object (vertices only)."""
    hulls, current, method = [], None, 'vhacd'
    with open(path, encoding='ascii', errors='replace') as stream:
        for line in stream:
            fields = line.split()
            if not fields:
                continue
            if fields[0] == '#' and 'method' in fields:
                method = fields[fields.index('method') + 1].rstrip(',')
            elif fields[0] in ('o', 'g'):
                current = []
                hulls.append(current)
            elif fields[0] == 'v':
                if current is None:
                    current = []
                    hulls.append(current)
                current.append([float(value) for value in fields[1:4]])
    hulls = tuple(np.array(points, dtype=np.float64) for points in hulls if len(points) >= 4)
    if not hulls:
        raise ValueError(f'{path} holds no hull')
    return hulls, method


def warm_cache(parts_dir: str) -> Tuple[str, ...]:
    """
    Decompose every part of a parts library into the disk cache; return one line per part.

    E.g. at setup, so that no first spawn waits.
    """
    from pivot_planner.core import list_definitions, load_definition_part, read_definition
    lines = []
    for definition_file in list_definitions(parts_dir):
        definition = read_definition(definition_file, parts_dir)
        part = load_definition_part(definition, to_metres=True)
        result = decompose(part.vertices, part.triangles)
        lines.append(f'{definition.part_id}: {len(result.hulls)} hulls by {result.method} '
                     f'in {result.seconds:.2f} s')
    return tuple(lines)
