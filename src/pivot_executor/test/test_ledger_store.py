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
Test the feeding ledger in SQLite.

What a run recorded is what a restarted executor reads back (records, outcomes, statistics),
an outcome is still taken once, and a bad file is named.
"""

import pytest

from pivot_executor.feeding import FAILED, FED, RECIRCULATED, FeedingLedger
from pivot_executor.ledger_store import LedgerStoreError, open_ledger


def _run(ledger):
    """Record a short run: five parts, three with their outcome, one grasped twice."""
    for index, part_type in enumerate(['notched_block', 'motor_cover', 'notched_block',
                                       'chamfered_block', 'notched_block']):
        ledger.arrive(index + 1, part_type, 10.0 + index)
    ledger.records[1].grasps = 2
    ledger.finish(1, FED, '', 20.0)
    ledger.finish(2, RECIRCULATED, 'passed the pick zone unfed', 21.0)
    ledger.finish(3, FAILED, 'internal error: x', 22.0)


def test_a_restarted_ledger_has_the_runs_records_and_statistics(tmp_path):
    path = str(tmp_path / 'ledger.sqlite')
    memory = FeedingLedger()
    _run(memory)
    stored = open_ledger(path)
    _run(stored)
    stored.store.close()
    again = open_ledger(path)
    assert again.records == memory.records
    assert again.started == memory.started == 10.0
    assert again.count(FED) == 1 and again.grasps() == 2
    assert again.reasons() == memory.reasons()
    assert again.parts_per_minute(30.0) == pytest.approx(memory.parts_per_minute(30.0))
    assert [r.instance_id for r in again.open_parts()] == [4, 5]
    # An outcome is taken once, also after the restart (the sim's latched removed_parts
    # repeats its history to the new executor).
    assert not again.finish(2, RECIRCULATED, 'passed the belt end', 40.0)
    assert again.finish(4, FED, '', 41.0)
    again.store.close()
    assert open_ledger(path).records[4].outcome == FED


def test_reset_statistics_is_kept_in_the_file(tmp_path):
    path = str(tmp_path / 'ledger.sqlite')
    ledger = open_ledger(path)
    _run(ledger)
    ledger.reset_statistics()
    assert sorted(ledger.records) == [4, 5] and ledger.started is None
    ledger.store.close()
    again = open_ledger(path)
    assert sorted(again.records) == [4, 5] and again.started is None
    again.arrive(9, 'notched_block', 50.0)
    assert again.started == 50.0


def test_a_file_that_is_not_a_ledger_is_named(tmp_path):
    bad = tmp_path / 'not_a_database.sqlite'
    bad.write_bytes(b'this is not sqlite' * 100)
    with pytest.raises(LedgerStoreError, match='not_a_database.sqlite'):
        open_ledger(str(bad))
    with pytest.raises(LedgerStoreError, match='no_such_dir'):
        open_ledger(str(tmp_path / 'no_such_dir' / 'ledger.sqlite'))


def test_the_store_keeps_every_field_of_a_part_record():
    # A field added to PartRecord (yaw_corrections was) must be stored too, or a restarted
    # executor would read back a different record.
    from dataclasses import fields

    from pivot_executor.feeding import PartRecord
    from pivot_executor.ledger_store import FIELDS
    assert FIELDS == tuple(field.name for field in fields(PartRecord))


def test_the_cells_state_survives_a_restart(tmp_path):
    path = str(tmp_path / 'ledger.sqlite')
    fresh = open_ledger(path)
    assert (fresh.feeding, fresh.in_hand) == (None, None)   # never set: the parameters decide
    fresh.set_feeding(True)
    record = fresh.arrive(7, 'notched_block', 3.0)
    fresh.set_in_hand(7)
    record.attempts = 2
    fresh.update(record)
    fresh.store.close()
    again = open_ledger(path)
    assert (again.feeding, again.in_hand) == (True, 7)
    assert again.records[7].attempts == 2 and again.records[7].outcome is None
    again.set_feeding(False)
    again.set_in_hand(None)
    again.store.close()
    last = open_ledger(path)
    assert (last.feeding, last.in_hand) == (False, None)
