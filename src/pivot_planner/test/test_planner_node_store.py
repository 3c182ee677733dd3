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
The planner node on a result store over DDS.

A restarted node answers from the file the first one filled, faster and with the same plan.
"""

import time

import pytest
from rclpy.parameter import Parameter

from pivot_msgs.msg import Status
from pivot_msgs.srv import PlanReorientation
from planner_library import make_library
from test_planner_node import Graph

pytestmark = pytest.mark.integration


def _plan(graph):
    began = time.monotonic()
    response = graph.call(PlanReorientation, 'plan_reorientation', timeout=300.0,
                          part_id='notched_block', goal_pose_id=0, goal_yaw=0.3,
                          start_kind=PlanReorientation.Request.START_POSE_ID, start_pose_id=3,
                          allow_capturing=True)
    return response, time.monotonic() - began


def _summary(response):
    plan = response.plan
    return (response.status.code, response.status.message,
            [(s.pose_before, s.pose_after, s.grasp.capturing, s.grasp.required_mu,
              s.grasp.contact_positive.x, s.grasp.contact_negative.z,
              s.orientation_after.x, s.orientation_after.w) for s in plan.steps])


def test_a_restarted_planner_answers_from_the_store(tmp_path):
    library = make_library(str(tmp_path))
    parameters = [Parameter('parts_dir', value=library), Parameter('warm_up', value=False),
                  Parameter('request_timeout', value=300.0),
                  Parameter('result_store', value=str(tmp_path / 'results.sqlite'))]
    first = Graph(parameters, namespace='/store_test')
    try:
        cold, cold_seconds = _plan(first)
        assert cold.status.code == Status.SUCCESS, cold.status.message
        written = first.planner._store.writes
        assert written >= 6
    finally:
        first.close()
    second = Graph(parameters, namespace='/store_test')
    try:
        again, warm_seconds = _plan(second)
        store = second.planner._store
        assert store.misses == 0 and store.hits >= 6 and store.writes == 0
    finally:
        second.close()
    assert _summary(again) == _summary(cold)
    assert warm_seconds < cold_seconds / 3, (warm_seconds, cold_seconds)
    print(f'first plan: {cold_seconds:.2f} s computed, {warm_seconds:.3f} s from the store')
