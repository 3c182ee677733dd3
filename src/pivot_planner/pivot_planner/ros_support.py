"""Small ROS helpers shared by the cell's nodes: where the parts library is, and declaring a
bounded floating-point parameter."""

import os

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor

__all__ = ['default_parts_dir', 'declare_bounded']


def default_parts_dir() -> str:
    """The planner's installed parts library (the source tree's when not installed)."""
    try:
        return os.path.join(get_package_share_directory('pivot_planner'), 'parts')
    except PackageNotFoundError:
        return os.path.join(os.path.dirname(os.path.dirname(__file__)), 'parts')


def declare_bounded(node, name, default, low, high, description):
    """Declare a float parameter with a description and an inclusive range."""
    return node.declare_parameter(name, float(default), ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=float(low), to_value=float(high),
                                                 step=0.0)]))
