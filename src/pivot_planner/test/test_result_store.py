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
The planner's result store (ROS-free).

Every stored result equals a fresh computation, keys change with every parameter that changes a
result, two processes write one file at once, and corrupt, foreign, old and unwritable files are
handled as documented (result_store).
"""

import dataclasses
import json
import multiprocessing
import os
import sqlite3
import struct
import zlib

import numpy as np
import pytest
import trimesh

from pivot_planner.core import GripperLimits
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.result_codec import ResultFormatError, decode, encode
from pivot_planner.result_store import (MEMORY, ResultStore, ResultStoreError, part_digest,
                                        result_key)
from planner_library import _definition


def write_parts(directory):
    """Return a small library: a square pyramid and a box (mm), prepared in seconds."""
    os.makedirs(directory, exist_ok=True)
    apex = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0], [0, 0, 30.0]])
    trimesh.convex.convex_hull(apex).export(os.path.join(directory, 'pyramid.stl'))
    _definition(directory, 'pyramid', 'pyramid.stl', mu=0.3)
    trimesh.creation.box([40.0, 30.0, 20.0]).export(os.path.join(directory, 'box.stl'))
    _definition(directory, 'box', 'box.stl')
    return directory


def results(library, part_id):
    """Return every result the planner stores for a part, as the planner serves it."""
    return {'poses': library.part(part_id).poses, 'tumbling': library.tumbling(part_id),
            'symmetry': library.symmetry(part_id), 'classes': library.pose_classes(part_id),
            'pads': library.pad_choice(part_id), 'captures': library.captures(part_id),
            'matrix': library.matrix(part_id, 0.0), 'feedability': library.feedability(part_id)}


def assert_same(a, b, where=''):
    """
    Assert the deep equality of results.

    Arrays bit for bit (NaN equal), dataclasses field by field (a matrix's ``seconds`` is the
    time it took: not compared).
    """
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in 'fc'), where
    elif dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.name != 'seconds':
                assert_same(getattr(a, f.name), getattr(b, f.name), f'{where}.{f.name}')
    elif isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f'{where}[{i}]')
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f'{where}[{key}]')
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def settings(parts_dir, store='', **kwargs):
    return PlannerSettings(parts_dir=parts_dir, gripper=cell_gripper(), result_store=store,
                           request_timeout=None, **kwargs)


@pytest.fixture(scope='module')
def filled(tmp_path_factory):
    """Return (parts dir, store file, the results computed while filling it)."""
    root = tmp_path_factory.mktemp('store')
    parts = write_parts(str(root / 'parts'))
    path = str(root / 'results.sqlite')
    library = PartsLibrary(settings(parts, path))
    computed = {part_id: results(library, part_id) for part_id in library.part_ids()}
    assert library.store.misses > 0 and library.store.writes == library.store.misses
    assert library.store.warnings == []
    library.store.close()
    return parts, path, computed


@pytest.mark.slow
def test_every_stored_result_equals_a_fresh_computation(filled):
    parts, path, computed = filled
    library = PartsLibrary(settings(parts, path))
    for part_id in library.part_ids():
        stored = results(library, part_id)
        for kind in stored:
            assert_same(computed[part_id][kind], stored[kind], f'{part_id}: {kind}')
        # The shared objects are the loaded part's own, as in a computed result.
        part = library.part(part_id)
        assert stored['matrix'].part is part.model
        assert stored['tumbling'].gauss.poses is part.poses
        # And the plans made from them are the same.
        fresh = PartsLibrary(settings(parts))
        for start in range(len(part.poses)):
            try:
                expected = fresh.plan(part_id, 0, 0.0, start_pose=start,
                                      allow_capturing=True).message
            except Exception as error:  # noqa: BLE001 - an unreachable start, compared too
                expected = str(error)
            try:
                got = library.plan(part_id, 0, 0.0, start_pose=start,
                                   allow_capturing=True).message
            except Exception as error:  # noqa: BLE001
                got = str(error)
            assert got == expected
    assert library.store.misses == 0 and library.store.writes == 0, 'all read from the store'
    assert library.store.hits >= 2 * 8


@pytest.mark.slow
def test_a_changed_parameter_is_computed_not_read(filled):
    parts, path, _ = filled
    library = PartsLibrary(settings(parts, path, transient_depth=0.05))
    library.part('box')
    assert library.store.misses == 0          # the poses do not depend on it
    library.tumbling('box')
    assert library.store.misses == 1          # the Gauss map does
    library.pad_choice('box')
    assert library.store.misses == 2          # so does the pad choice (transient starts)
    library.matrix('box', 0.7)
    assert library.store.misses == 3          # a new mu
    library.matrix('box', 0.0)                # the part's own mu, the chosen pads: stored
    library.symmetry('box')
    assert library.store.misses == 3


def test_the_key_changes_with_every_parameter():
    base = {'min_margin': 0.0, 'mu': 0.5, 'transient_depth': 0.02,
            'limits': GripperLimits(max_opening=0.05, fingertip_radius=0.002),
            'gripper': cell_gripper(), 'pads': None, 'target': 0}
    digest = '0' * 64
    keys = {result_key('matrix', digest, base)}
    variants = [{'min_margin': 1e-12}, {'mu': 0.5000000001}, {'transient_depth': 0.03},
                {'limits': GripperLimits(max_opening=0.05, fingertip_radius=0.0021)},
                {'limits': GripperLimits(max_opening=0.05, fingertip_radius=0.002,
                                         min_axis_height=0.001)},
                {'gripper': cell_gripper().with_pads('6mm')}, {'pads': '9mm'}, {'target': 1}]
    for change in variants:
        keys.add(result_key('matrix', digest, {**base, **change}))
    keys.add(result_key('tumbling', digest, base))
    keys.add(result_key('matrix', '1' * 64, base))
    assert len(keys) == len(variants) + 3
    # Canonical: the order of the parameters does not matter.
    assert result_key('matrix', digest, dict(reversed(list(base.items())))) == \
        result_key('matrix', digest, base)


def test_the_part_digest_is_the_mesh_as_loaded(tmp_path):
    from pivot_planner.core import load_part
    box = trimesh.creation.box([40.0, 30.0, 20.0])
    box.export(str(tmp_path / 'a.stl'))
    box.export(str(tmp_path / 'b.stl'))
    a, b = load_part(str(tmp_path / 'a.stl')), load_part(str(tmp_path / 'b.stl'))
    assert part_digest(a) == part_digest(b)
    assert part_digest(load_part(str(tmp_path / 'a.stl'), scale=0.001)) != part_digest(a)
    assert part_digest(load_part(str(tmp_path / 'a.stl'), com=(1.0, 0.0, 0.0))) != \
        part_digest(a)
    moved = box.copy()
    moved.vertices[0] += 1e-6
    moved.export(str(tmp_path / 'c.stl'))
    assert part_digest(load_part(str(tmp_path / 'c.stl'))) != part_digest(a)


def _writer(path, worker, rows, queue):
    try:
        store = ResultStore(path)
        for index in range(rows):
            value = (worker, index, np.full(50, float(index)))
            assert store.save(f'key-{worker}-{index}', 'test', 'part', {'i': index}, value)
            assert store.save('shared', 'test', 'part', {}, (worker, index))
        queue.put((worker, store.writes, store.warnings))
    except BaseException as error:  # noqa: BLE001 - reported to the parent
        queue.put((worker, repr(error), []))


@pytest.mark.slow
def test_two_processes_write_one_store_at_once(tmp_path):
    path = str(tmp_path / 'shared.sqlite')
    context = multiprocessing.get_context('spawn')
    queue = context.Queue()
    rows = 150
    workers = [context.Process(target=_writer, args=(path, w, rows, queue)) for w in (1, 2)]
    for process in workers:
        process.start()
    reports = sorted(queue.get(timeout=120) for _ in workers)
    for process in workers:
        process.join(60)
    assert reports == [(1, 2 * rows, []), (2, 2 * rows, [])]
    store = ResultStore(path)
    assert store.count() == 2 * rows + 1
    for worker in (1, 2):
        for index in (0, rows // 2, rows - 1):
            got = store.load(f'key-{worker}-{index}')
            assert got[:2] == (worker, index) and np.array_equal(got[2], np.full(50, index))
    assert store.load('shared')[1] == rows - 1   # each writer's last is last


def test_a_corrupt_file_is_moved_aside_and_a_new_store_made(tmp_path):
    path = tmp_path / 'results.sqlite'
    path.write_bytes(b'not a database at all ' * 100)
    store = ResultStore(str(path))
    assert len(store.warnings) == 1 and 'moved aside' in store.warnings[0]
    aside = [p for p in os.listdir(tmp_path) if '.corrupt-' in p]
    assert len(aside) == 1 and (tmp_path / aside[0]).read_bytes().startswith(b'not a data')
    assert store.save('k', 'test', 'p', {}, (1.5, 2)) and store.load('k') == (1.5, 2)


def test_another_applications_database_is_refused_untouched(tmp_path):
    path = str(tmp_path / 'theirs.sqlite')
    connection = sqlite3.connect(path)
    connection.execute('CREATE TABLE customers (name TEXT)')
    connection.execute("INSERT INTO customers VALUES ('ada')")
    connection.commit()
    connection.close()
    with pytest.raises(ResultStoreError, match='another application'):
        ResultStore(path)
    connection = sqlite3.connect(path)
    assert connection.execute('SELECT name FROM customers').fetchall() == [('ada',)]


def test_an_older_schema_is_dropped_with_a_warning(tmp_path):
    path = str(tmp_path / 'old.sqlite')
    store = ResultStore(path)
    store.save('k', 'test', 'p', {}, 1)
    store.close()
    connection = sqlite3.connect(path)
    connection.execute('PRAGMA user_version = 0')
    connection.commit()
    connection.close()
    store = ResultStore(path)
    assert 'schema version 0' in store.warnings[0] and store.count() == 0


def test_an_unwritable_location_falls_back_to_memory(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('x')
    store = ResultStore(str(blocker / 'results.sqlite'))   # a directory that cannot be made
    assert store.in_memory and store.path == MEMORY
    assert 'kept in memory' in store.warnings[0]
    assert store.save('k', 'test', 'p', {}, 'v') and store.load('k') == 'v'


def test_a_corrupt_row_is_computed_again(filled, tmp_path):
    parts, path, computed = filled
    copy = str(tmp_path / 'copy.sqlite')
    source = sqlite3.connect(path)
    source.execute('PRAGMA wal_checkpoint(FULL)')
    target = sqlite3.connect(copy)
    source.backup(target)
    source.close()
    target.execute("UPDATE results SET data = substr(data, 1, 20) WHERE kind = 'symmetry'")
    target.commit()
    target.close()
    library = PartsLibrary(settings(parts, copy))
    assert_same(library.symmetry('box'), computed['box']['symmetry'])
    assert any('does not decode' in w for w in library.store.warnings)
    assert library.store.writes == 1     # the recomputed result replaces the bad row


def test_decoding_builds_only_the_planners_dataclasses_and_numbers():
    assert decode(encode({(1, 2): (np.arange(3), None, float('nan'), frozenset({3}))}))[
        (1, 2)][0].tolist() == [0, 1, 2]
    with pytest.raises(TypeError, match='cannot store'):
        encode(object())
    with pytest.raises(TypeError, match='cannot store'):
        encode(np.array(['a'], dtype=object))
    # A valid blob, then the same naming another module's class:
    forged = encode(GripperLimits(max_opening=0.1))
    assert decode(forged) == GripperLimits(max_opening=0.1)
    body = zlib.decompress(forged[6:])
    (length,) = struct.unpack('<Q', body[:8])
    document = json.loads(body[8:8 + length])
    document['tree']['$c'] = 'subprocess:Popen'
    text = json.dumps(document).encode()
    evil = forged[:6] + zlib.compress(struct.pack('<Q', len(text)) + text)
    with pytest.raises(ResultFormatError, match="not one of the planner's"):
        decode(evil)
    with pytest.raises(ResultFormatError):
        decode(b'garbage')
