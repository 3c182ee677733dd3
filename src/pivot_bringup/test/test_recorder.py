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
Test that the recorder's schemas are what rosbag2 writes and what MCAP readers decode.

The recorder's schemas (recorder.message_definition): CDR bytes serialized by rclpy decode,
with mcap_ros2's own parser of the schema text, into the fields they were made from. No DDS
graph.
"""

import io

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer
from mcap_ros2.reader import read_ros2_messages
from pivot_msgs.msg import FeederEvent, Status
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from pivot_bringup.recorder import MsgdefError, message_definition, recorded_topic


def _round_trip(full_type, message):
    stream = io.BytesIO()
    writer = Writer(stream)
    writer.start(profile='ros2', library='test')
    schema = writer.register_schema(full_type, SchemaEncoding.ROS2,
                                    message_definition(full_type).encode())
    channel = writer.register_channel('/t', MessageEncoding.CDR, schema)
    writer.add_message(channel, log_time=1, publish_time=1, data=serialize_message(message))
    writer.finish()
    stream.seek(0)
    (decoded,) = list(read_ros2_messages(stream))
    assert decoded.schema.name == full_type
    return decoded.ros_msg


def test_a_pivot_msgs_message_decodes_to_its_fields():
    event = FeederEvent(instance_id=7, part_type='notched_block',
                        outcome=FeederEvent.RECIRCULATED,
                        reason=Status(code=Status.JAWS_BLOCKED, message='part 8 in the way'),
                        target_pose_id=3, final_pose_id=2, grasps=2, duration=4.25)
    event.header.stamp.sec, event.header.stamp.nanosec = 12, 500
    decoded = _round_trip('pivot_msgs/msg/FeederEvent', event)
    assert (decoded.instance_id, decoded.part_type, decoded.outcome) == \
        (7, 'notched_block', FeederEvent.RECIRCULATED)
    assert (decoded.reason.code, decoded.reason.message) == (Status.JAWS_BLOCKED,
                                                             'part 8 in the way')
    assert (decoded.grasps, decoded.duration) == (2, 4.25)
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (12, 500)


def test_arrays_of_nested_messages_decode():
    array = DiagnosticArray(status=[
        DiagnosticStatus(level=DiagnosticStatus.WARN, name='executor', message='camera silent',
                         hardware_id='/demo', values=[KeyValue(key='parts_in_flight',
                                                               value='2')]),
        DiagnosticStatus(level=DiagnosticStatus.OK, name='planner', hardware_id='/demo')])
    decoded = _round_trip('diagnostic_msgs/msg/DiagnosticArray', array)
    assert [s.name for s in decoded.status] == ['executor', 'planner']
    assert decoded.status[0].level == 1   # WARN (a byte in rclpy, an int decoded)
    assert (decoded.status[0].values[0].key, decoded.status[0].values[0].value) == \
        ('parts_in_flight', '2')
    joints = JointState(name=['j1', 'j2'], position=[0.5, -1.25], velocity=[0.0, 2.0])
    decoded = _round_trip('sensor_msgs/msg/JointState', joints)
    assert list(decoded.name) == ['j1', 'j2'] and list(decoded.position) == [0.5, -1.25]


def test_schema_lists_each_dependency_once_after_its_delimiter():
    text = message_definition('pivot_msgs/msg/FeederEvent')
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert headers == ['MSG: std_msgs/msg/Header', 'MSG: builtin_interfaces/msg/Time',
                       'MSG: pivot_msgs/msg/Status']
    assert text.count('=' * 80) == 3


def test_unknown_type_names_the_problem():
    with pytest.raises(MsgdefError, match='no_such_pkg'):
        message_definition('no_such_pkg/msg/Thing')
    with pytest.raises(MsgdefError, match='NoSuchType.msg'):
        message_definition('pivot_msgs/msg/NoSuchType')


@pytest.mark.parametrize('name, recorded', [
    ('/demo/feeder_events', True), ('/demo/clock', True), ('/diagnostics', True),
    ('/demo/arm_controller/joint_trajectory', True),
    ('/demo/feed_part/_action/status', False), ('/demo/rosout', False),
    ('/demo/parameter_events', False), ('/other/feeder_events', False),
    ('/demo_b/clock', False), ('/clock', False),
])
def test_recorded_topics_are_the_cells_and_diagnostics(name, recorded):
    assert recorded_topic(name, '/demo') is recorded
