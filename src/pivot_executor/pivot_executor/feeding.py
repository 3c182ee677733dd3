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
Book-keeping of the feeding cell, ROS-free.

Every part that enters ends fed, recirculated with a reason, or failed, exactly once; and the
cell's statistics. A ledger with a store (ledger_store.LedgerStore) writes each arrival and
outcome through to it.
"""

from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

__all__ = ['PartRecord', 'FeedingLedger', 'FED', 'RECIRCULATED', 'FAILED', 'REMOVED_PARTS_KEPT',
           'FEEDER_EVENTS_KEPT']

FED, RECIRCULATED, FAILED = 'fed', 'recirculated', 'failed'
# removed_parts messages the sim keeps latched for an executor that matches late: the
# outcomes of the parts the world itself sent to recirculation.
REMOVED_PARTS_KEPT = 1000
# feeder_events the executor keeps latched: the latest outcomes reach a subscriber that
# matches late (a line supervisor restarted; a peer whose discovery of the executor came after
# the first part had ended: CI of session 14 lost exactly that part's event).
FEEDER_EVENTS_KEPT = 100


@dataclass
class PartRecord:
    """What happened to one part instance."""

    instance_id: int
    part_type: str
    arrived: float                  # sim time of its first detection [s]
    grasps: int = 0
    attempts: int = 0
    yaw_corrections: int = 0        # transfers that turned it after a set-down off the yaw
    outcome: Optional[str] = None
    reason: str = ''
    finished: Optional[float] = None


@dataclass
class FeedingLedger:
    """Parts seen and their outcomes; an outcome is recorded once and never changed."""

    records: Dict[int, PartRecord] = field(default_factory=dict)
    started: Optional[float] = None
    store: Any = field(default=None, repr=False, compare=False)   # a LedgerStore, or None
    # The cell's state as the last run left it (None: never set): feeding on or off, and the
    # part whose grasp was under way (in or near the jaws).
    feeding: Optional[bool] = None
    in_hand: Optional[int] = None

    def set_feeding(self, feeding: bool):
        self.feeding = bool(feeding)
        if self.store is not None:
            self.store.save_meta('feeding', float(self.feeding))

    def set_in_hand(self, instance_id: Optional[int]):
        """Note the part whose grasp sequence is under way (None: no part in hand)."""
        if instance_id == self.in_hand:
            return
        self.in_hand = instance_id
        if self.store is not None:
            self.store.save_meta('in_hand', instance_id)

    def arrive(self, instance_id, part_type, now) -> PartRecord:
        if self.started is None:
            self.started = now
            if self.store is not None:
                self.store.save_started(now)
        if instance_id not in self.records:
            self.records[instance_id] = PartRecord(instance_id, part_type, now)
            if self.store is not None:
                self.store.save(self.records[instance_id])
        return self.records[instance_id]

    def update(self, record: PartRecord):
        """Write an open record's counts (grasps, attempts) through to the store."""
        if self.store is not None:
            self.store.save(record)

    def finish(self, instance_id, outcome, reason, now) -> bool:
        """Record the outcome; False if the part already had one (no double counting)."""
        record = self.records[instance_id]
        if record.outcome is not None:
            return False
        record.outcome, record.reason, record.finished = outcome, reason, now
        if self.store is not None:
            self.store.save(record)
        return True

    def reset_statistics(self):
        """Forget the parts that have their outcome; the open ones stay."""
        self.records = {k: r for k, r in self.records.items() if r.outcome is None}
        self.started = None
        if self.store is not None:
            self.store.drop_finished()
            self.store.save_started(None)

    def open_parts(self):
        return [r for r in self.records.values() if r.outcome is None]

    def count(self, outcome) -> int:
        return sum(1 for r in self.records.values() if r.outcome == outcome)

    def grasps(self) -> int:
        return sum(r.grasps for r in self.records.values())

    def reasons(self) -> Counter:
        return Counter(r.reason for r in self.records.values() if r.outcome == RECIRCULATED)

    def parts_per_minute(self, now) -> float:
        if self.started is None or now <= self.started:
            return 0.0
        return self.count(FED) / ((now - self.started) / 60.0)
