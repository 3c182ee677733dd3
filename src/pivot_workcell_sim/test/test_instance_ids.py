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

"""Instance ids of the sim: unique within a world and across worlds (restarts, resets)."""

import itertools

import pytest

from pivot_workcell_sim.instance_ids import COUNTER_BITS, InstanceIds, run_of


def test_ids_of_one_world_count_up_under_its_run_id():
    ids = InstanceIds()
    made = [ids.next() for _ in range(1000)]
    assert len(set(made)) == 1000
    assert all(0 < i < 2 ** 32 for i in made)          # a uint32, never 'no part'
    assert {run_of(i) for i in made} == {ids.run}
    assert [i & ((1 << COUNTER_BITS) - 1) for i in made] == list(range(1, 1001))


def test_a_new_world_never_reuses_the_last_worlds_ids():
    # Each world draws its run id from the OS (not the seed): 50 restarts in a row, each
    # new world told the previous one's run id, never share an id with the world before.
    previous = None
    worlds = []
    for _ in range(50):
        ids = InstanceIds(previous_run=previous.run if previous else None)
        worlds.append({ids.next() for _ in range(20)})
        previous = ids
    for before, after in zip(worlds, worlds[1:]):
        assert not before & after


def test_the_first_ids_of_two_sims_differ_even_with_the_same_seed():
    # A restarted sim knows nothing of the one before: the run ids are random, 1 in 4095
    # alike. Of 20 sims, the first ids are (almost surely) all different, which ids
    # restarting at 1 never are.
    firsts = {InstanceIds().next() for _ in range(20)}
    assert len(firsts) >= 19


def test_a_world_that_uses_up_its_counter_goes_on_under_a_new_run():
    runs = itertools.cycle([5, 9])
    ids = InstanceIds(draw_run=lambda previous: next(runs))
    ids._counter = (1 << COUNTER_BITS) - 2
    last_of_run, first_of_next = ids.next(), ids.next()
    assert run_of(last_of_run) == 5 and run_of(first_of_next) == 9
    assert first_of_next & ((1 << COUNTER_BITS) - 1) == 1


def test_a_bad_run_id_is_refused():
    with pytest.raises(ValueError, match='run id'):
        InstanceIds(draw_run=lambda previous: 0)
    with pytest.raises(ValueError, match='differ'):
        InstanceIds(previous_run=3, draw_run=lambda previous: 3)
