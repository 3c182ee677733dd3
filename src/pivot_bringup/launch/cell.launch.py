"""The feeding cell: `ros2 launch pivot_bringup cell.launch.py namespace:=cell1
part_type:=notched_block [parts_dir:=DIR] [params_file:=FILE] [roles:=planner,sim]`.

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
    """The cell's Node actions for the launch arguments' values."""
    values = {name: LaunchConfiguration(name).perform(context) for name in LAUNCH_ARGUMENTS}
    return [Node(**launch.launch_node_arguments()) for launch in cell_launch(**values)]


def generate_launch_description():
    arguments = [DeclareLaunchArgument(name, default_value=default, description=description)
                 for name, (default, description) in LAUNCH_ARGUMENTS.items()]
    return LaunchDescription(arguments + [OpaqueFunction(function=cell_nodes)])
