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
Test the executor's FAULT state: entered, named and left as its dependencies come and go.

ExecutorState.FAULT (issue 18): the executor started alone reports FAULT with the missing
dependencies named (no clock, no joint_states, camera silent, planner service absent) in
executor_state and as ERROR on /diagnostics; once the rest of the cell is up it leaves FAULT;
with the pose sensor stopped it is in FAULT again, for the camera alone.
"""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from pivot_bringup.cell_launcher import Cell
from pivot_msgs.msg import ExecutorState

pytestmark = [pytest.mark.integration, pytest.mark.slow]

NAMESPACE = '/fault'
TIMEOUT = 120.0


def test_executor_enters_and_leaves_fault_with_its_dependencies(tmp_path):
    executor_only = Cell(NAMESPACE, str(tmp_path / 'logs'), roles=('executor',),
                         executor=['dependency_timeout:=2.0'])
    rest = None
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('fault_watcher', namespace=NAMESPACE, context=context)
    lock = threading.Lock()
    states, diagnostics = [], []

    def on_diagnostics(message):
        with lock:
            diagnostics.extend(s for s in message.status if s.name == f'{NAMESPACE}/executor')

    def on_state(message):
        with lock:
            states.append(message)

    node.create_subscription(ExecutorState, 'executor_state', on_state, 10)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    spinner = SingleThreadedExecutor(context=context)
    spinner.add_node(node)
    thread = threading.Thread(target=spinner.spin, daemon=True)
    thread.start()

    def wait_for(predicate, what):
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            with lock:
                latest = states[-1] if states else None
                status = diagnostics[-1] if diagnostics else None
            if latest is not None and status is not None and predicate(latest, status):
                return latest, status
            time.sleep(0.2)
        pytest.fail(f'{what}: last state {latest}, last diagnostics {status}')

    try:
        state, status = wait_for(lambda s, d: s.phase == ExecutorState.FAULT and
                                 'planner service' in s.message, 'FAULT when alone')
        for reason in ('no clock', 'no joint_states', 'camera silent',
                       'planner service plan_reorientation absent'):
            assert reason in state.message, state.message
            assert reason in status.message, status.message
        assert status.level == b'\x02' and status.hardware_id == NAMESPACE
        rest = Cell(NAMESPACE, str(tmp_path / 'logs_rest'), roles=('planner', 'sim', 'sensor'))
        state, status = wait_for(lambda s, d: s.phase != ExecutorState.FAULT and
                                 d.level != b'\x02', 'FAULT left with the cell up')
        assert state.phase == ExecutorState.IDLE and state.message == ''
        assert dict((kv.key, kv.value) for kv in status.values)['last_fault'] != 'none'
        rest.stop('sensor')
        state, _ = wait_for(lambda s, d: s.phase == ExecutorState.FAULT, 'FAULT, camera down')
        assert state.message.startswith('camera silent: no part_detections for'), state.message
        assert 'clock' not in state.message and 'planner' not in state.message
    finally:
        spinner.shutdown()
        thread.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=context)
        if rest is not None:
            rest.close()
        executor_only.close()
