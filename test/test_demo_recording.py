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
Test pivot-feeder-demo --record (issue 18).

A 3-part demo run of the real cell writes an MCAP file that mcap_ros2 reads back, every cell
topic in it with its rosbag2-style schema, counts consistent with the demo's report (one
feeder event per part with an outcome), decodable messages; and the same run's
/diagnostics, as the recorder subscribed to them, carry each of the four nodes' status with
the cell's namespace as hardware_id.
"""

from collections import Counter, defaultdict
import re
import subprocess
import sys

from mcap_ros2.reader import read_ros2_messages
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/recorded'
PARTS = 3
CELL_TOPICS = ('feeder_events', 'executor_state', 'part_detections', 'part_states',
               'motion_status', 'joint_states', 'gripper_command',
               'arm_controller/joint_trajectory', 'clock')
NODES = ('pivot_planner', 'pose_sensor', 'workcell_sim', 'executor')


@pytest.fixture(scope='module')
def recorded_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo')
    record = out / 'run.mcap'
    demo = subprocess.run(
        [sys.executable, '-m', 'pivot_bringup.demo', '--parts', str(PARTS), '--seed', '3',
         '--namespace', NAMESPACE, '--out', str(out), '--record', str(record),
         '--timeout', '400'],
        capture_output=True, text=True, timeout=600)
    assert demo.returncode == 0, demo.stdout[-3000:] + demo.stderr[-3000:]
    with open(out / 'demo_report.txt', encoding='utf-8') as stream:
        report = stream.read()
    messages = defaultdict(list)
    with open(record, 'rb') as stream:
        for message in read_ros2_messages(stream):
            messages[message.channel.topic].append(message)
    return report, messages


def _outcomes(report):
    found = re.search(r'parts: (\d+) dropped .*?, (\d+) fed into the target pose, (\d+) '
                      r'recirculated, (\d+) failed, (\d+) unaccounted', report)
    assert found, report
    return [int(n) for n in found.groups()]


def test_the_recording_has_every_cell_topic_and_the_reports_events(recorded_run):
    report, messages = recorded_run
    counts = {topic: len(found) for topic, found in messages.items()}
    for topic in CELL_TOPICS:
        assert counts.get(f'{NAMESPACE}/{topic}', 0) > 0, (topic, counts)
    dropped, fed, recirculated, failed, unaccounted = _outcomes(report)
    assert dropped == PARTS and unaccounted == 0
    events = [m.ros_msg for m in messages[f'{NAMESPACE}/feeder_events']]
    assert len(events) == fed + recirculated + failed == PARTS
    assert Counter(e.outcome for e in events)[0] == fed    # FeederEvent.FED
    assert len({e.instance_id for e in events}) == PARTS
    assert all(e.part_type == 'notched_block' for e in events)
    assert f'{sum(counts.values())} messages on {len(counts)} topics' in report
    assert messages[f'{NAMESPACE}/feeder_events'][0].schema.name == 'pivot_msgs/msg/FeederEvent'
    # The sim's clock runs forward; the ground truth lists the dropped parts by type.
    clock = [m.ros_msg.clock for m in messages[f'{NAMESPACE}/clock']]
    seconds = [c.sec + c.nanosec * 1e-9 for c in clock]
    assert seconds == sorted(seconds) and seconds[-1] > seconds[0]
    truth = messages[f'{NAMESPACE}/part_states'][-1].ros_msg
    assert {s.part_type for s in truth.parts} <= {'notched_block'}
    joints = messages[f'{NAMESPACE}/joint_states'][-1].ros_msg
    assert {'j1', 'j2', 'j4'} <= set(joints.name) and len(joints.position) == len(joints.name)


def test_every_node_publishes_diagnostics_with_the_cells_namespace(recorded_run):
    _, messages = recorded_run
    statuses = [status for m in messages['/diagnostics'] for status in m.ros_msg.status]
    ours = [s for s in statuses if s.hardware_id == NAMESPACE]
    names = Counter(s.name for s in ours)
    for node in NODES:
        assert names[f'{NAMESPACE}/{node}'] >= 2, names   # about 1 Hz over the run
    assert all(s.level in (0, 1, 2) for s in ours)
    executor = [s for s in ours if s.name == f'{NAMESPACE}/executor']
    keys = {kv.key for kv in executor[-1].values}
    assert {'parts_in_flight', 'camera_frame_rate', 'last_fault', 'fed'} <= keys
    # The run ended with every part fed or recirculated and the cell up: no fault at the end.
    assert executor[-1].level != 2, executor[-1].message
    planner = [s for s in ours if s.name == f'{NAMESPACE}/pivot_planner']
    assert dict((kv.key, kv.value) for kv in planner[-1].values)['prepared'] != '0'
