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
Launch the cell's pose_sensor node alone.

`ros2 launch pivot_bringup pose_sensor.launch.py namespace:=cell1 [part_type:=...]
[parts_dir:=DIR] [params_file:=FILE]` (cell.launch.py with roles:=sensor: the same node
description, parameter file and remappings).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration

from pivot_bringup.cell_description import LAUNCH_ARGUMENTS

ROLE = 'sensor'


def generate_launch_description():
    passed = [name for name in LAUNCH_ARGUMENTS if name != 'roles']
    arguments = [DeclareLaunchArgument(name, default_value=LAUNCH_ARGUMENTS[name][0],
                                       description=LAUNCH_ARGUMENTS[name][1])
                 for name in passed]
    cell = os.path.join(get_package_share_directory('pivot_bringup'), 'launch',
                        'cell.launch.py')
    include = IncludeLaunchDescription(
        PythonLaunchDescriptionSource(cell),
        launch_arguments={**{name: LaunchConfiguration(name) for name in passed},
                          'roles': ROLE}.items())
    return LaunchDescription(arguments + [include])
