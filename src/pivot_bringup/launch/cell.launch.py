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
Launch the feeding cell.

`ros2 launch pivot_bringup cell.launch.py namespace:=cell1 part_type:=notched_block
[parts_dir:=DIR] [params_file:=FILE] [roles:=planner,sim]`.

The nodes, the parameter file, the run's parameters and the remappings come from
pivot_bringup.cell_description, which the wheel launcher (pivot_bringup.cell_launcher) builds
from as well.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from pivot_bringup.cell_description import LAUNCH_ARGUMENTS, cell_launch


def cell_nodes(context):
    """Return the cell's Node actions for the launch arguments' values."""
    values = {name: LaunchConfiguration(name).perform(context) for name in LAUNCH_ARGUMENTS}
    return [Node(**launch.launch_node_arguments()) for launch in cell_launch(**values)]


def generate_launch_description():
    arguments = [DeclareLaunchArgument(name, default_value=default, description=description)
                 for name, (default, description) in LAUNCH_ARGUMENTS.items()]
    return LaunchDescription(arguments + [OpaqueFunction(function=cell_nodes)])
