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

"""Test the sim's world journal: what a killed sim's world held is read back by the next run."""

import pytest

from pivot_workcell_sim.world_journal import WorldJournal, WorldJournalError


def test_the_journal_keeps_the_parts_in_the_world_across_a_reopen(tmp_path):
    path = str(tmp_path / 'world.sqlite')
    journal = WorldJournal(path)
    assert journal.parts() == []
    journal.add(7, 'notched_block')
    journal.add(3, 'motor_cover')
    journal.add(9, 'notched_block')
    journal.remove(9)                       # fed or recirculated: out of the world
    journal.remove(42)                      # never there: nothing happens
    journal.close()                         # as a kill: the next run opens the file
    again = WorldJournal(path)
    assert again.parts() == [(3, 'motor_cover'), (7, 'notched_block')]
    again.clear()
    assert WorldJournal(path).parts() == []


def test_a_journal_that_cannot_be_opened_is_named(tmp_path):
    (tmp_path / 'not_a_db').write_text('x' * 4096)
    with pytest.raises(WorldJournalError, match='not_a_db'):
        WorldJournal(str(tmp_path / 'not_a_db')).parts()
    with pytest.raises(WorldJournalError, match='no_such_dir'):
        WorldJournal(str(tmp_path / 'no_such_dir' / 'world.sqlite'))
