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
set_target_pose against the planner (both nodes their own processes).

A target that no start pose can reach is refused UNREACHABLE_GOAL with the planner's reason, a
reachable one is set, and without a planner the target is set with a note that it was not
checked.
"""

import subprocess
import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from pivot_bringup.cell_launcher import executable
from pivot_msgs.msg import Status
from pivot_msgs.srv import GetStablePoses, PlanReorientation, SetTargetPose

pytestmark = pytest.mark.integration

TIMEOUT = 120.0


class Peer:
    def __init__(self, namespace):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('target_peer', namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self.spinner.start()
        self.client = self.node.create_client(SetTargetPose, 'set_target_pose')
        assert self.client.wait_for_service(timeout_sec=TIMEOUT)

    def target(self, part_type, pose):
        response = self.client.call(SetTargetPose.Request(part_type=part_type,
                                                          target_pose_id=pose),
                                    timeout_sec=TIMEOUT)
        assert response is not None
        return response.status

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _start(package, program, namespace, log, *parameters):
    arguments = [executable(package, program), '--ros-args', '-r', f'__ns:={namespace}']
    for parameter in parameters:
        arguments += ['-p', parameter]
    return subprocess.Popen(arguments, stdout=log, stderr=subprocess.STDOUT)


def test_an_unreachable_target_is_refused_with_the_reason(tmp_path):
    namespace = '/target_check'
    with open(tmp_path / 'nodes.log', 'w') as log:
        planner = _start('pivot_planner', 'planner_node', namespace, log, 'warm_up:=false')
        # Pivot grasps only: each plan is answered in well under a second.
        executor = _start('pivot_executor', 'executor', namespace, log,
                          'allow_capturing:=false')
    peer = None
    try:
        peer = Peer(namespace)
        for kind, name in ((PlanReorientation, 'plan_reorientation'),
                           (GetStablePoses, 'get_stable_poses')):
            assert peer.node.create_client(kind, name).wait_for_service(timeout_sec=TIMEOUT)
        # The chamfered block's pose 2 is transient (its well is 0.4 mm deep): a part set
        # down on it rolls on, so no plan ends there. (Asked again while the executor has not
        # yet discovered the planner: then the target is set unchecked.)
        deadline = time.monotonic() + TIMEOUT
        status = peer.target('chamfered_block', 2)
        while 'planner is not available' in status.message and time.monotonic() < deadline:
            time.sleep(0.5)
            status = peer.target('chamfered_block', 2)
        assert status.code == Status.UNREACHABLE_GOAL, status.message
        assert 'no start pose reaches target pose 2' in status.message
        assert 'transient' in status.message and 'from pose 1 (' in status.message
        status = peer.target('chamfered_block', 0)
        assert status.code == Status.SUCCESS and status.message.startswith('target set')
        planner.terminate()
        planner.wait(30)
        status = peer.target('notched_block', 1)
        assert status.code == Status.SUCCESS
        assert 'not checked' in status.message
    finally:
        if peer is not None:
            peer.close()
        for process in (planner, executor):
            if process.poll() is None:
                process.terminate()
                process.wait(30)
    print((tmp_path / 'nodes.log').read_text()[-3000:])
