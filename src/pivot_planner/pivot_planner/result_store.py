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
The planner's persistent result store: an embedded SQLite file of computed results (ROS-free).

A row holds one result (a part's stable poses, its Gauss map and capture regions, symmetry,
pose classes, capturing grasps, a transition matrix, the pad choice, the feedability report)
under a key that is the sha256 of

- the part as loaded: its vertices, triangles and centre of gravity in metres (part_digest),
- every parameter that changes the result, as canonical JSON (the planning service names them
  per kind of result: min_margin, mu, the transient threshold, the gripper limits, ...),
- the code: the store's format and a digest of the planner's source (code_version), so that a
  changed algorithm never answers from results of the old one.

So a restarted planner, a second cell on the same file and ``pivot-plan precompute`` share
results, and two parts with the same mesh and parameters share them too. The values are
result_codec bytes (no pickle).

Concurrency: WAL journal and a busy timeout, so processes read while one writes and writers
wait for each other; each write is one autocommitted statement. Within a process one
connection serves all threads, under a lock.

Files it does not trust (decided so, see docs/planner.md):
- a file that is not an SQLite database (torn, overwritten): moved aside to
  ``PATH.corrupt-<time>`` with a warning, and a new store is made;
- an SQLite database of another application (not this store's application_id, or tables of
  its own): refused with ResultStoreError, nothing is changed (it may be someone's data);
- this store with another schema version: its results are dropped with a warning (a cache);
- a row that does not decode: a warning, the result is computed again and replaces it;
- a location that cannot be written (read-only directory or file): a warning, and the
  results are kept in memory for this process only.
"""

import hashlib
import json
import logging
import os
import sqlite3
import threading
import time
from typing import Callable, List, Mapping, Optional

import numpy as np

from .core import PivotPlannerError
from .result_codec import FORMAT, ResultFormatError, decode, encode, jsonable

__all__ = ['ResultStore', 'ResultStoreError', 'MEMORY', 'SCHEMA_VERSION', 'part_digest',
           'result_key', 'code_version', 'default_store_path']

SCHEMA_VERSION = 1
APPLICATION_ID = 0x50565253          # 'PVRS': marks a file as this store
MEMORY = ':memory:'
BUSY_TIMEOUT = 30.0                  # [s] a writer waits this long for another's write
_LOG = logging.getLogger('pivot_planner.result_store')
_SCHEMA = """
CREATE TABLE results (
    key TEXT PRIMARY KEY,      -- result_key(): sha256 hex
    kind TEXT NOT NULL,        -- poses, tumbling, symmetry, pose_classes, captures, matrix, ...
    part TEXT NOT NULL,        -- part_digest() of the part
    params TEXT NOT NULL,      -- the canonical JSON the key was made of (for a reader)
    seconds REAL NOT NULL,     -- [s] how long the computation took
    created REAL NOT NULL,     -- [s] Unix time written
    data BLOB NOT NULL         -- result_codec bytes
);
CREATE INDEX results_part ON results (part);
"""


class ResultStoreError(PivotPlannerError):
    """The store file cannot be used (another application's database)."""


def default_store_path() -> str:
    """~/.cache/pivot_feeder/results.sqlite (XDG_CACHE_HOME if set)."""
    cache = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return os.path.join(cache, 'pivot_feeder', 'results.sqlite')


_code_version = None


def code_version() -> str:
    """
    Return the sha256 of the result format and the planner's source that computes results.

    The source: core/, the planning service, the codec. Another version's rows are never used.
    """
    global _code_version
    if _code_version is None:
        here = os.path.dirname(os.path.abspath(__file__))
        files = sorted(os.path.join(here, 'core', name)
                       for name in os.listdir(os.path.join(here, 'core'))
                       if name.endswith('.py'))
        files += [os.path.join(here, name)
                  for name in ('planning_service.py', 'result_codec.py', 'result_store.py')]
        digest = hashlib.sha256(f'format {FORMAT} schema {SCHEMA_VERSION}'.encode())
        for path in files:
            with open(path, 'rb') as stream:
                digest.update(os.path.basename(path).encode() + b'\0' + stream.read())
        _code_version = digest.hexdigest()
    return _code_version


def part_digest(model) -> str:
    """
    Return the sha256 of a part as loaded.

    Of its vertices, triangles and COG (float64 / int64, C order).
    """
    digest = hashlib.sha256()
    for name in ('vertices', 'triangles', 'com'):
        array = np.ascontiguousarray(getattr(model, name),
                                     dtype=np.int64 if name == 'triangles' else np.float64)
        digest.update(f'{name}{array.shape}'.encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


def canonical_params(params: Mapping) -> str:
    """Return the parameters as canonical JSON (sorted keys, exact floats)."""
    return json.dumps(jsonable(dict(params)), sort_keys=True, separators=(',', ':'))


def result_key(kind: str, digest: str, params: Mapping) -> str:
    """Return the store key of one result."""
    text = json.dumps({'kind': kind, 'part': digest, 'params': canonical_params(params),
                       'code': code_version()}, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


class ResultStore:
    """
    One store file (or MEMORY); thread-safe.

    ``warn`` gets every warning (default: the logging module); ``warnings`` keeps them too.
    """

    def __init__(self, path: str, warn: Optional[Callable[[str], None]] = None):
        self.requested_path = path
        self.warnings: List[str] = []
        self._warn_to = warn
        self._lock = threading.Lock()
        self.hits = self.misses = self.writes = 0
        self.path = path
        if path != MEMORY:
            self.path = os.path.abspath(os.path.expanduser(path))
            try:
                self._connection = self._open(self.path)
            except (OSError, sqlite3.OperationalError) as error:
                self._warn(f'result store {self.path!r} cannot be written ({error}): results '
                           f'are kept in memory for this run only')
                self.path = MEMORY
        if self.path == MEMORY:
            self._connection = self._connect(MEMORY)
            self._connection.executescript(_SCHEMA)

    @property
    def in_memory(self) -> bool:
        return self.path == MEMORY

    def _warn(self, message):
        self.warnings.append(message)
        (self._warn_to or _LOG.warning)(message)

    @staticmethod
    def _connect(path):
        connection = sqlite3.connect(path, timeout=BUSY_TIMEOUT, isolation_level=None,
                                     check_same_thread=False)
        connection.execute(f'PRAGMA busy_timeout = {int(BUSY_TIMEOUT * 1000)}')
        return connection

    def _open(self, path):
        os.makedirs(os.path.dirname(path) or '.', exist_ok=True)
        if os.path.exists(path) and not os.access(path, os.W_OK):
            raise OSError(f'{path} is read-only')
        try:
            connection = self._connect(path)
            application, version, tables = self._identify(connection)
        except sqlite3.DatabaseError as error:
            if isinstance(error, sqlite3.OperationalError) and \
                    'unable to open' in str(error):
                raise
            aside = f'{path}.corrupt-{time.strftime("%Y%m%dT%H%M%S")}'
            os.replace(path, aside)
            for suffix in ('-wal', '-shm'):
                if os.path.exists(path + suffix):
                    os.replace(path + suffix, aside + suffix)
            self._warn(f'result store {path!r} is not a readable SQLite database ({error}): '
                       f'moved aside to {aside!r}; starting an empty store')
            connection = self._connect(path)
            application, version, tables = self._identify(connection)
        if application not in (0, APPLICATION_ID) or (application == 0 and tables):
            connection.close()
            raise ResultStoreError(
                f'result store {path!r} is an SQLite database of another application '
                f'(application_id {application:#x}, tables {sorted(tables)}): not touched; '
                f'give result_store another file')
        connection.execute('PRAGMA journal_mode = WAL')
        connection.execute('PRAGMA synchronous = NORMAL')
        if application == APPLICATION_ID and version == SCHEMA_VERSION and 'results' in tables:
            return connection
        if application == APPLICATION_ID:
            self._warn(f'result store {path!r} has schema version {version}, this planner '
                       f'writes {SCHEMA_VERSION}: its results are dropped')
        connection.execute('BEGIN IMMEDIATE')
        try:
            application, version, tables = self._identify(connection)
            if not (application == APPLICATION_ID and version == SCHEMA_VERSION):
                for table in tables:   # only ever this store's own tables here
                    connection.execute(f'DROP TABLE IF EXISTS "{table}"')
                for statement in _SCHEMA.split(';'):
                    if statement.strip():
                        connection.execute(statement)
                connection.execute(f'PRAGMA application_id = {APPLICATION_ID}')
                connection.execute(f'PRAGMA user_version = {SCHEMA_VERSION}')
            connection.execute('COMMIT')
        except BaseException:
            connection.execute('ROLLBACK')
            raise
        return connection

    @staticmethod
    def _identify(connection):
        """
        Return (application_id, user_version, tables), read in one transaction.

        Another process may be making the store between two of the reads.
        """
        own = not connection.in_transaction
        if own:
            connection.execute('BEGIN')
        try:
            application = connection.execute('PRAGMA application_id').fetchone()[0]
            version = connection.execute('PRAGMA user_version').fetchone()[0]
            tables = {row[0] for row in connection.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            if own:
                connection.execute('COMMIT')
        return application, version, tables

    # -- results ---------------------------------------------------------------------------
    def load(self, key: str, refs: Mapping[str, object] = None, default=None):
        """
        Return the result stored under ``key``, or ``default``.

        ``default`` also for a row that does not decode (with a warning) or a database error.
        """
        try:
            with self._lock:
                row = self._connection.execute('SELECT data, kind FROM results WHERE key = ?',
                                               (key,)).fetchone()
        except sqlite3.DatabaseError as error:
            self._warn(f'result store {self.path!r}: reading failed ({error}): computing')
            return default
        if row is None:
            self.misses += 1
            return default
        try:
            value = decode(row[0], refs)
        except ResultFormatError as error:
            self._warn(f'result store {self.path!r}: a stored {row[1]} does not decode '
                       f'({error}): computing it again')
            self.misses += 1
            return default
        self.hits += 1
        return value

    def save(self, key: str, kind: str, digest: str, params: Mapping, value,
             refs: Mapping[str, object] = None, seconds: float = 0.0) -> bool:
        """Store ``value``; False (with a warning) when it cannot be encoded or written."""
        try:
            data = encode(value, refs)
        except (TypeError, ValueError) as error:
            self._warn(f'result store: a {kind} cannot be stored ({error})')
            return False
        try:
            with self._lock:
                self._connection.execute(
                    'INSERT OR REPLACE INTO results VALUES (?, ?, ?, ?, ?, ?, ?)',
                    (key, kind, digest, canonical_params(params), float(seconds), time.time(),
                     sqlite3.Binary(data)))
        except sqlite3.DatabaseError as error:
            self._warn(f'result store {self.path!r}: writing a {kind} failed ({error})')
            return False
        self.writes += 1
        return True

    def count(self, kind: Optional[str] = None) -> int:
        """Rows stored (of one kind)."""
        with self._lock:
            if kind is None:
                return self._connection.execute('SELECT COUNT(*) FROM results').fetchone()[0]
            return self._connection.execute('SELECT COUNT(*) FROM results WHERE kind = ?',
                                            (kind,)).fetchone()[0]

    def size_bytes(self) -> int:
        """Return the file's size with its WAL (0 in memory)."""
        if self.in_memory:
            return 0
        return sum(os.path.getsize(self.path + s) for s in ('', '-wal')
                   if os.path.exists(self.path + s))

    def close(self):
        with self._lock:
            self._connection.close()
