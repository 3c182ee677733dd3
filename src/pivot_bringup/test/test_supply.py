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
Test the demo's lockstep supply without a DDS graph: when it drops, and when it acknowledges.

A stand-in node records what the supply publishes and asks; the expected drops follow from the
singulated supply's rule worked out by hand (the drop zone is DROP_X +- the pitch, at most
QUEUE parts in the world).
"""

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose
import pytest

from pivot_bringup.demo import load_demo_part
from pivot_bringup.supply import DROP_X, LockstepSupply, QUEUE, drop_zone_clear, supply_pitch
from pivot_msgs.msg import PartState, PartStateArray, Status
from pivot_msgs.srv import SpawnPart
from pivot_planner.ros_support import default_parts_dir


class _Future:
    def __init__(self):
        self.callbacks, self.response = [], None

    def add_done_callback(self, callback):
        self.callbacks.append(callback)

    def result(self):
        return self.response

    def answer(self, response):
        self.response = response
        for callback in self.callbacks:
            callback(self)


class _Client:
    def __init__(self):
        self.requests = []

    def wait_for_service(self, timeout_sec=None):
        return True

    def call_async(self, request):
        future = _Future()
        self.requests.append((request, future))
        return future


class _Publisher:
    def __init__(self):
        self.messages = []

    def publish(self, message):
        self.messages.append(message)


class _Node:
    """What LockstepSupply uses of an rclpy node."""

    def __init__(self):
        self.client, self.publisher, self.on_state = _Client(), _Publisher(), None

    def create_client(self, kind, name):
        assert name == 'spawn_part'
        return self.client

    def create_publisher(self, kind, name, depth):
        assert name == 'lockstep_ack'
        return self.publisher

    def create_subscription(self, kind, name, callback, depth):
        assert name == 'part_states'
        self.on_state = callback

    def get_fully_qualified_name(self):
        return '/cell/pivot_feeder_demo'


@pytest.fixture(scope='module')
def part():
    return load_demo_part(default_parts_dir(), 'chamfered_block')


def _state(seconds, xs=(), part=None):
    message = PartStateArray()
    message.header.stamp = Time(sec=int(seconds), nanosec=int(round((seconds % 1) * 1e9)))
    for k, x in enumerate(xs):
        # The part frame at x with the COG's offset taken off: the COG lies at x.
        com = part.model.com
        message.parts.append(PartState(instance_id=k + 1, part_type='chamfered_block', pose=Pose(
            position=Point(x=x - com[0], y=-com[1], z=-com[2]))))
    return message


def _acknowledged(node):
    return [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in node.publisher.messages]


def _spawned(node, instance_id):
    """Answer the newest spawn request: the part is in the world."""
    _, future = node.client.requests[-1]
    future.answer(SpawnPart.Response(status=Status(code=Status.SUCCESS),
                                     instance_id=instance_id))


def _poses(xs, part):
    return [state.pose for state in _state(0.0, xs, part).parts]


def test_the_drop_zone_is_the_drop_point_plus_minus_the_pitch(part):
    pitch = supply_pitch(part)
    assert pitch == pytest.approx(2.0 * part.bounding_radius + 0.04)
    assert drop_zone_clear(part, [])
    assert drop_zone_clear(part, _poses([DROP_X + pitch + 1e-4, DROP_X - pitch - 1e-4], part))
    assert not drop_zone_clear(part, _poses([DROP_X + pitch - 1e-4], part))
    assert not drop_zone_clear(part, _poses([DROP_X - pitch + 1e-4], part))


def test_it_drops_on_a_state_and_acknowledges_once_the_part_is_in(part):
    node = _Node()
    dropped = []
    supply = LockstepSupply(node, 'chamfered_block', part, 2, dropped.append)
    node.on_state(_state(0.0))
    assert node.client.requests == [] and _acknowledged(node) == []   # not started
    assert supply.start()
    assert _acknowledged(node) == [0.0]                # the state it waited on
    node.on_state(_state(0.02))
    assert len(node.client.requests) == 1 and _acknowledged(node) == [0.0]   # world held
    request = node.client.requests[0][0]
    assert (request.part_type, request.pose.position.x, request.random_orientation) == \
        ('chamfered_block', DROP_X, True)
    node.on_state(_state(0.02))                        # held, sent again: still waiting
    assert len(node.client.requests) == 1
    _spawned(node, 7)
    assert dropped == [7] and _acknowledged(node) == [0.0, 0.02]


def test_the_held_state_sent_again_does_not_drop_a_second_part(part):
    # The held state lacks the part dropped on it: deciding on it again dropped parts onto
    # each other (seen in a run: four parts at once, one fell off the belt).
    node = _Node()
    supply = LockstepSupply(node, 'chamfered_block', part, 5, lambda instance_id: None)
    supply.start()
    node.on_state(_state(0.02))
    _spawned(node, 1)
    node.on_state(_state(0.02))                        # sent again after the acknowledgement
    assert len(node.client.requests) == 1
    assert _acknowledged(node)[-2:] == [0.02, 0.02]    # acknowledged again, nothing dropped
    node.on_state(_state(0.04, [DROP_X], part))        # the part is in: the zone is taken
    assert len(node.client.requests) == 1
    node.on_state(_state(0.06, [DROP_X + supply_pitch(part) + 0.01], part))   # moved on
    assert len(node.client.requests) == 2


def test_no_drop_with_the_queue_full_or_the_stream_done(part):
    node = _Node()
    supply = LockstepSupply(node, 'chamfered_block', part, 1, lambda instance_id: None)
    supply.start()
    far = [1.0 + 0.1 * k for k in range(QUEUE)]
    node.on_state(_state(0.02, far, part))             # QUEUE parts in the world
    assert node.client.requests == [] and _acknowledged(node)[-1] == 0.02
    node.on_state(_state(0.04, far[:-1], part))
    _spawned(node, 3)
    node.on_state(_state(0.06))                        # the one part of the stream is out
    assert len(node.client.requests) == 1
    assert _acknowledged(node)[-1] == pytest.approx(0.06)
