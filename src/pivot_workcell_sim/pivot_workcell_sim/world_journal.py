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
The parts in the sim's world, kept in an embedded SQLite file, ROS-free.

A sim that is killed takes its world with it: every part in it is gone. The executor closes
the parts it has seen when it notices the new world (sim time goes back), but a part spawned
just before the kill, which the camera had not yet reported, is known to no other process of
the cell. The journal holds every part in the world (written at each spawn and removal); a
restarted sim reads what the last run left in it and gives each of those parts its outcome
(removed_parts: recirculated, the world was lost), so that no part is lost with the world.
"""

import sqlite3
from typing import List, Tuple

__all__ = ['WorldJournalError', 'WorldJournal']

SCHEMA = 'CREATE TABLE IF NOT EXISTS parts (instance_id INTEGER PRIMARY KEY, ' \
         'part_type TEXT NOT NULL)'


class WorldJournalError(RuntimeError):
    """The journal file cannot be opened, read or written; the message names the file."""


class WorldJournal:
    """The instance ids and types of the parts in the world, one SQLite file."""

    def __init__(self, path: str):
        self.path = path
        try:
            self._db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
            self._db.execute(SCHEMA)
        except sqlite3.Error as error:
            raise WorldJournalError(f'world journal {path!r}: {error}') from None

    def _run(self, statement, values=()):
        try:
            return self._db.execute(statement, values)
        except sqlite3.Error as error:
            raise WorldJournalError(f'world journal {self.path!r}: {error}') from None

    def parts(self) -> List[Tuple[int, str]]:
        """Return the (instance id, part type) of every part in the journal, by id."""
        return [(int(i), str(t)) for i, t in
                self._run('SELECT instance_id, part_type FROM parts ORDER BY instance_id')]

    def add(self, instance_id: int, part_type: str):
        self._run('INSERT OR REPLACE INTO parts VALUES (?, ?)', (int(instance_id), part_type))

    def remove(self, instance_id: int):
        self._run('DELETE FROM parts WHERE instance_id = ?', (int(instance_id),))

    def clear(self):
        self._run('DELETE FROM parts')

    def close(self):
        self._db.close()
