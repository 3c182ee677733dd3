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

"""Each package's ROS-free core imports with rclpy and every message package unavailable."""

import subprocess
import sys

import pytest

BLOCKER = '''
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        root = name.split('.')[0]
        if root in ('rclpy', 'rcl_interfaces', 'pivot_msgs', 'geometry_msgs', 'std_msgs',
                    'visualization_msgs', 'sensor_msgs') or root.endswith('_msgs'):
            raise ImportError('blocked for the test: ' + name)
        return None
sys.meta_path.insert(0, Block())
import importlib
module = importlib.import_module(sys.argv[1])
assert not any(m.split('.')[0] == 'rclpy' for m in sys.modules), 'rclpy got imported'
print('ok', module.__name__)
'''


@pytest.mark.slow
@pytest.mark.parametrize('module', ['pivot_planner.core', 'pivot_planner.cli',
                                    'pivot_planner.report', 'pivot_planner.viz',
                                    'pivot_workcell_sim.workcell', 'pivot_executor.kinematics',
                                    'pivot_executor.validation', 'pivot_executor.pivot_motion',
                                    'pose_sensor_sim.camera'])
def test_core_imports_without_ros(module):
    result = subprocess.run([sys.executable, '-c', BLOCKER, module], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f'ok {module}'


def test_blocker_really_blocks_rclpy():
    result = subprocess.run([sys.executable, '-c', BLOCKER, 'rclpy'], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode != 0 and 'blocked for the test' in result.stderr
