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
Test that the executor's ledger survives a SIGKILL and a restart.

The executor killed (SIGKILL) and restarted on the same ledger file: its statistics and
every part's outcome survive, and a part closed before the kill gets no second event when
the sim's latched removed_parts repeats its history. It goes on as it was (feeding), and the
part that was in hand is released (the jaws open, the arm goes clear) and taken on again.
"""

import sqlite3
import subprocess
import time

from geometry_msgs.msg import Point, Pose, Quaternion
import pytest

from pivot_bringup.cell_launcher import executable
from pivot_executor.feeding import REMOVED_PARTS_KEPT
from pivot_msgs.msg import (ExecutorState, FeederEvent, GripperCommand, MotionStatus,
                            PartDetection, PartDetectionArray, Status)
from pivot_msgs.srv import FeederControl, GetStatistics
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from pivot_planner.ros_support import latched_qos
from spinning_node import FEEDER_EVENTS_QOS, spinning_node

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/restarted_executor'
TIMEOUT = 60.0


def _start_executor(tmp_path, namespace, ledger):
    """Start the executor on ``ledger`` in ``namespace``, its log appended to executor.log."""
    return subprocess.Popen([executable('pivot_executor', 'executor'), '--ros-args', '-r',
                             f'__ns:={namespace}', '-p', f'ledger_file:={ledger}'],
                            stdout=open(tmp_path / 'executor.log', 'a'),
                            stderr=subprocess.STDOUT)


def _call(client, request):
    """
    Return the service's answer to ``request``.

    A request right after discovery can go unanswered (the server's reply writer not yet
    matched to this client): asked again after a while.
    """
    assert client.wait_for_service(timeout_sec=TIMEOUT)
    for _ in range(int(TIMEOUT / 2)):
        future = client.call_async(request)
        deadline = time.monotonic() + 2.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.02)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f'{client.srv_name} unanswered')


def _stop(process):
    process.terminate()
    process.wait(timeout=20)


def _wait(condition, what):
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.1)


def test_statistics_and_outcomes_survive_a_kill(tmp_path):
    ledger = tmp_path / 'ledger.sqlite'

    def start():
        return _start_executor(tmp_path, NAMESPACE, ledger)
    process = start()
    with spinning_node('restart_peer', NAMESPACE) as node:
        events = []
        node.create_subscription(FeederEvent, 'feeder_events', events.append, FEEDER_EVENTS_QOS)
        removed = node.create_publisher(FeederEvent, 'removed_parts',
                                        latched_qos(REMOVED_PARTS_KEPT))
        detections = node.create_publisher(PartDetectionArray, 'part_detections', 10)

        client = node.create_client(GetStatistics, 'get_statistics')

        def statistics():
            return _call(client, GetStatistics.Request()).statistics

        wait = _wait
        try:
            statistics()
            removed.publish(FeederEvent(instance_id=77, part_type='notched_block',
                                        outcome=FeederEvent.RECIRCULATED,
                                        reason=Status(code=Status.NO_DETECTION,
                                                      message='passed the belt end')))
            wait(lambda: any(e.instance_id == 77 for e in events), 'no event for part 77')
            seen = PartDetectionArray(detections=[PartDetection(
                instance_id=50, part_type='notched_block',
                pose=Pose(position=Point(x=0.5, y=0.0, z=0.01), orientation=Quaternion(w=1.0)),
                stable_pose_id=PartDetection.NOT_AT_REST, confidence=1.0)])
            wait(lambda: detections.publish(seen) or statistics().arrived == 2,
                 'part 50 did not arrive')
            process.kill()                      # no clean-up: as a crash
            process.wait(timeout=20)
            process = start()
            wait(lambda: node.count_publishers('executor_state') > 0, 'no restarted executor')
            after = statistics()
            assert after.arrived == 2 and after.recirculated == 1
            assert list(after.recirculation_reasons) == ['passed the belt end']
            time.sleep(2.0)                     # the latched history has reached the new one
            assert [e.instance_id for e in events].count(77) == 1, 'part 77 closed twice'
        finally:
            _stop(process)


def test_a_restarted_executor_goes_on_feeding_and_releases_the_part_in_hand(tmp_path):
    ledger = tmp_path / 'ledger.sqlite'
    namespace = '/restarted_in_hand'

    def start():
        return _start_executor(tmp_path, namespace, ledger)
    process = start()
    with spinning_node('in_hand_peer', namespace) as node:
        states, grippers, trajectories = [], [], []
        node.create_subscription(ExecutorState, 'executor_state', states.append, 10)
        node.create_subscription(GripperCommand, 'gripper_command', grippers.append, 10)
        node.create_subscription(JointTrajectory, 'arm_controller/joint_trajectory',
                                 trajectories.append, 10)
        detections = node.create_publisher(PartDetectionArray, 'part_detections', 10)
        joints = node.create_publisher(JointState, 'joint_states', 10)
        motion = node.create_publisher(MotionStatus, 'motion_status', 10)
        control = node.create_client(FeederControl, 'feeder_control')

        wait = _wait

        def call(request):
            return _call(control, request)

        # Part 60 upstream of the pick zone: the camera is live (the belt would hold otherwise).
        part = PartDetectionArray(detections=[PartDetection(
            instance_id=60, part_type='notched_block',
            pose=Pose(position=Point(x=0.0, y=0.0, z=0.01), orientation=Quaternion(w=1.0)),
            stable_pose_id=PartDetection.NOT_AT_REST, confidence=1.0)])
        arm = JointState(name=['j1', 'j2', 'j3', 'j4'], position=[0.3, 1.2, 0.1, 0.0],
                         velocity=[0.0] * 4)
        try:
            assert call(FeederControl.Request(command=FeederControl.Request.START)).feeding
            wait(lambda: detections.publish(part) or
                 any(s.feeding and s.phase == ExecutorState.WAITING_FOR_PART for s in states),
                 'the executor did not start feeding')
            process.kill()                      # as a crash in the middle of part 60's grasp:
            process.wait(timeout=20)
            with sqlite3.connect(ledger) as db:  # the jaws had closed on it (see below)
                db.execute("INSERT INTO parts VALUES (60, 'notched_block', 1.0, 1, 0, 0, NULL, "
                           "'', NULL)")
                db.execute("INSERT OR REPLACE INTO meta VALUES ('in_hand', 60)")
            states.clear()
            process = start()
            # It goes on feeding (no START after the restart); the jaws open first, then the arm
            # goes clear (its motion waits for the gripper's status).
            wait(lambda: joints.publish(arm) or any(g.action == GripperCommand.OPEN
                                                    for g in grippers), 'the jaws did not open')
            assert any(s.feeding for s in states), 'not feeding after the restart'
            release = [g for g in grippers if g.action == GripperCommand.OPEN][0]
            assert not trajectories, 'the arm moved before the jaws had opened'
            status = MotionStatus(source=MotionStatus.GRIPPER, command_id=release.command_id,
                                  status=Status(code=Status.SUCCESS, message='open'))
            wait(lambda: motion.publish(status) or joints.publish(arm) or trajectories,
                 'the arm did not go clear after the release')
            assert trajectories[0].points and len(trajectories[0].joint_names) == 4
            text = (tmp_path / 'executor.log').read_text()
            assert 'part 60 was in hand when the executor stopped' in text
            with sqlite3.connect(ledger) as db:  # the interrupted grasp is an attempt
                attempts, outcome = db.execute(
                    'SELECT attempts, outcome FROM parts WHERE instance_id = 60').fetchone()
            assert (attempts, outcome) == (1, None)
        finally:
            _stop(process)
