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
The feeding ledger in an embedded SQLite file, ROS-free.

The statistics and every part's outcome (the event history) survive a restart of the
executor.

Each record is written when it changes (a part arrives, gets its outcome); a restarted
executor reads them back, so that a part closed before the restart is not closed twice (the
sim's latched removed_parts repeats its history to a new subscriber) and the parts still open
are accounted for by the usual rules. The cell's state goes with them: whether it was feeding
(a restarted executor goes on as it was) and which part was in the jaws (the restarted
executor releases it and takes it on again).
"""

import sqlite3
from typing import Optional

from .feeding import FeedingLedger, PartRecord

__all__ = ['LedgerStoreError', 'LedgerStore', 'open_ledger']

SCHEMA = """
CREATE TABLE IF NOT EXISTS parts (
    instance_id INTEGER PRIMARY KEY,
    part_type TEXT NOT NULL,
    arrived REAL NOT NULL,      -- [s] the executor's time of the first detection
    grasps INTEGER NOT NULL,
    attempts INTEGER NOT NULL,
    yaw_corrections INTEGER NOT NULL,
    outcome TEXT,               -- fed, recirculated, failed; NULL while open
    reason TEXT NOT NULL,
    finished REAL
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value REAL);
"""
FIELDS = ('instance_id', 'part_type', 'arrived', 'grasps', 'attempts', 'yaw_corrections',
          'outcome', 'reason', 'finished')


class LedgerStoreError(RuntimeError):
    """The ledger file cannot be opened, read or written; the message names the file."""


class LedgerStore:
    """One SQLite file holding a FeedingLedger's records and start time."""

    def __init__(self, path: str):
        self.path = path
        try:
            self._db = sqlite3.connect(path, isolation_level=None)
            self._db.executescript(SCHEMA)
        except sqlite3.Error as error:
            raise LedgerStoreError(f'ledger file {path!r}: {error}') from None

    def _run(self, statement, values=()):
        try:
            return self._db.execute(statement, values)
        except sqlite3.Error as error:
            raise LedgerStoreError(f'ledger file {self.path!r}: {error}') from None

    def load(self) -> FeedingLedger:
        rows = self._run(f'SELECT {", ".join(FIELDS)} FROM parts').fetchall()
        records = {row[0]: PartRecord(*row) for row in rows}
        meta = dict(self._run('SELECT key, value FROM meta').fetchall())
        in_hand = meta.get('in_hand')
        feeding = meta.get('feeding')
        return FeedingLedger(records=records, started=meta.get('started'), store=self,
                             feeding=None if feeding is None else bool(feeding),
                             in_hand=None if in_hand is None else int(in_hand))

    def save(self, record: PartRecord):
        self._run(f'INSERT OR REPLACE INTO parts ({", ".join(FIELDS)}) VALUES '
                  f'({", ".join("?" * len(FIELDS))})',
                  tuple(getattr(record, name) for name in FIELDS))

    def save_started(self, started: Optional[float]):
        self.save_meta('started', started)

    def save_meta(self, key: str, value: Optional[float]):
        """Keep ``value`` under ``key`` (started, feeding, in_hand); None deletes it."""
        if value is None:
            self._run('DELETE FROM meta WHERE key = ?', (key,))
        else:
            self._run('INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)',
                      (key, float(value)))

    def drop_finished(self):
        self._run('DELETE FROM parts WHERE outcome IS NOT NULL')

    def close(self):
        self._db.close()


def open_ledger(path: str) -> FeedingLedger:
    """Return the ledger kept in ``path`` (created if missing); raise LedgerStoreError."""
    return LedgerStore(path).load()
