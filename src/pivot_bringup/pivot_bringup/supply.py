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
The demo's part supply: a singulated stream dropped upstream of the pick zone.

A part is dropped at DROP_X once no waiting part's COG is within the supply's pitch of the drop
point and fewer than QUEUE wait. Free running (a workcell), the demo checks this against the
ground truth as it comes. In the sim's lockstep mode (the integration tests) the supply is a
lockstep participant (LockstepSupply): it decides on each world state, from that state alone,
and the world waits until the part it drops is in, so that a seed reproduces the drops, and
with them the whole run, however loaded the machine is.
"""

import threading
from typing import Callable, Iterable

from geometry_msgs.msg import Point, Pose
import numpy as np

from pivot_msgs.msg import LockstepAck, PartStateArray, Status
from pivot_msgs.srv import SpawnPart

from pivot_planner.core.orientation import quaternion_to_matrix

__all__ = ['DROP_X', 'QUEUE', 'JAW_ROOM', 'LockstepSupply', 'drop_zone_clear', 'part_cog',
           'supply_pitch']

# Parts are dropped just upstream of the executor's default pick zone (x 0.42..0.58), up to
# QUEUE waiting at once, so that the arm, not the supply, sets the pace.
DROP_X = 0.28
QUEUE = 4
# A singulated supply: a part is dropped once no waiting part's COG is within its pitch of the
# drop point along the belt, twice the part's bounding radius r plus JAW_ROOM. The open jaws
# reach at most r + 22 mm from the grasp centre (half the largest contact distance, the jaw
# clearance, pad, finger and margin: pivot_motion), and the grasp centre lies up to about
# 17 mm from the COG (the largest hang distance of the sample parts' plans); a neighbour
# closer than that is recirculated by the executor (JAWS_BLOCKED).
JAW_ROOM = 0.04   # [m]


def supply_pitch(part) -> float:
    """[m] the least spacing of the singulated supply's COGs for ``part`` (a LibraryPart)."""
    return 2.0 * part.bounding_radius + JAW_ROOM


def part_cog(part, pose) -> np.ndarray:
    """
    Return the world COG (3,) [m] of ``part`` (a LibraryPart) at ``pose``.

    ``pose`` is a geometry_msgs/Pose, world <- part.
    """
    o = pose.orientation
    return np.array([pose.position.x, pose.position.y, pose.position.z]) + \
        quaternion_to_matrix([o.x, o.y, o.z, o.w]) @ part.model.com


def drop_zone_clear(part, poses: Iterable) -> bool:
    """Tell whether no part at ``poses`` (geometry_msgs/Pose) has its COG within the pitch."""
    pitch = supply_pitch(part)
    return all(abs(part_cog(part, pose)[0] - DROP_X) > pitch for pose in poses)


class LockstepSupply:
    """
    The supply as a participant of the sim's lockstep: ``parts`` parts of ``part_type`` in all.

    ``part`` is its LibraryPart.

    Once started, on each part_states it drops a part if the state allows it (fewer than QUEUE
    parts in the world, the drop zone clear) and acknowledges the state when the sim has
    answered the drop. ``spawned(instance_id)`` is called for each part dropped. Until
    start(), it acknowledges nothing: the sim's ``lockstep_wait_for`` should name this node, so
    that the world starts only once the supply (and the cell's feeding) has.
    """

    def __init__(self, node, part_type: str, part, parts: int,
                 spawned: Callable[[int], None]):
        self.node = node
        self.part_type = part_type
        self.part = part
        self.remaining = int(parts)
        self._spawned = spawned
        self.lock = threading.Lock()
        self._started = False
        self._pending = None        # the spawn call in flight
        self._stamp = None          # the newest state's
        self._decided = None        # the stamp of the last state decided on
        self._spawn = node.create_client(SpawnPart, 'spawn_part')
        self._ack = node.create_publisher(LockstepAck, 'lockstep_ack', 10)
        node.create_subscription(PartStateArray, 'part_states', self._on_state, 10)

    def start(self, timeout: float = 60.0):
        """Begin dropping parts (the world steps on from here); False if the sim is absent."""
        if not self._spawn.wait_for_service(timeout_sec=timeout):
            return False
        with self.lock:
            self._started = True
            if self._pending is None:
                self._acknowledge()
        return True

    def _on_state(self, message):
        with self.lock:
            if self._pending is not None:
                return      # the world waits
            if self._decided is not None and message.header.stamp == self._decided:
                # The held state, sent again: it was decided on (and lacks a part dropped on
                # it); only its acknowledgement may have been lost.
                self._acknowledge()
                return
            self._stamp = message.header.stamp
            if not self._started:
                return      # the world waits for the start
            self._decided = self._stamp
            if self.remaining > 0 and len(message.parts) < QUEUE and \
                    drop_zone_clear(self.part, (state.pose for state in message.parts)):
                self._pending = self._spawn.call_async(SpawnPart.Request(
                    part_type=self.part_type, pose=Pose(position=Point(x=DROP_X, y=0.0)),
                    random_orientation=True))
                self._pending.add_done_callback(self._on_spawned)
                return
            self._acknowledge()

    def _on_spawned(self, future):
        with self.lock:
            self._pending = None
            response = future.result()
            if response is not None and response.status.code == Status.SUCCESS:
                self.remaining -= 1
                self._spawned(response.instance_id)
            else:
                # Dropped again on a later state (as the free-running supply retries).
                self.node.get_logger().warning(
                    'spawn_part refused: ' + ('no answer' if response is None
                                              else response.status.message),
                    throttle_duration_sec=2.0)
            self._acknowledge()

    def _acknowledge(self):
        if self._stamp is None:
            return
        ack = LockstepAck(participant=self.node.get_fully_qualified_name())
        ack.header.stamp = self._stamp
        self._ack.publish(ack)
