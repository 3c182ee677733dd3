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
The executor's parameters: their declarations (ranges, descriptions) and their snapshot.

The machine's settings (feeding_io.CellSettings, whose defaults are the parameters' defaults)
and the node's own (the health timeout, the files read at configure). The cell's parameter
file (pivot_bringup config/cell.yaml) sets the same names.
"""

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor

from pivot_planner.core.gripper import default_gripper_file
from pivot_planner.ros_support import declare_bounded, default_parts_dir

from .feeding_io import SETTING_NAMES, CellSettings

__all__ = ['declare_parameters', 'read_settings', 'CONFIGURE_TIME']

# Read at configure (the gripper, the parts, the ledger): refused while configured.
CONFIGURE_TIME = ('parts_dir', 'gripper_file', 'pads', 'ledger_file', 'lockstep')
DEFAULTS = CellSettings()


def declare_parameters(node):
    """Declare every parameter of the executor on ``node``."""
    def number(name, low, high, description):
        declare_bounded(node, name, getattr(DEFAULTS, name), low, high, description)

    def integer(name, low, high, description):
        node.declare_parameter(name, getattr(DEFAULTS, name), ParameterDescriptor(
            description=description,
            integer_range=[IntegerRange(from_value=low, to_value=high, step=1)]))

    number('pick_zone_x_min', -2.0, 2.0, 'pick zone on the belt, x lower bound [m]')
    number('pick_zone_x_max', -2.0, 2.0, 'pick zone, x upper bound [m]')
    number('belt_half_width', 0.0, 1.0, 'the belt (and pick zone) spans |y| up to this '
           '[m]')
    number('belt_speed', 0.0, 0.5, 'belt speed while it brings the next part [m/s]')
    number('place_x', -2.0, 2.0, 'output place for fed parts, x [m]')
    number('place_y', -2.0, 2.0, 'output place, y [m]')
    number('regrasp_x', -2.0, 2.0, 'where a multi-step part is set down between grasps, '
           'x [m]')
    number('regrasp_y', -2.0, 2.0, 'regrasp spot, y [m]')
    number('rest_timeout', 0.5, 60.0, 'longest wait for a part to be seen at rest [s]')
    number('yaw_tolerance', 0.0, 3.2, 'largest final yaw error of a fed part [rad] '
           '(modulo the part\'s symmetry)')
    number('tilt_tolerance', 0.0, 0.5, 'largest tilt of a fed part off the normal of a '
           'pose of its target\'s class [rad] (the pose sensor\'s classification '
           'tolerance)')
    number('mu', 0.0, 10.0, 'friction for planning; 0: the part definition\'s')
    number('plan_cache_time', 0.0, 1e6, 'a plan is reused for parts arriving in the same '
           'stable pose for this long [s of sim time]; 0: always ask the planner')
    number('speed_scale', 0.05, 1.0, 'fraction of the arm\'s velocity and acceleration '
           'limits for every motion (a hanging part: at most CARRY_SPEED)')
    integer('max_attempts', 1, 20, 'failed grasps before a part goes to recirculation')
    integer('max_yaw_corrections', 0, 20, 'transfers (pick, turn about the vertical, '
            'place) that may correct a part set down in the target pose but off the '
            'target yaw, before that counts as a failed attempt')
    integer('max_steps', 1, 10, 'most pivot grasps in a plan')
    node.declare_parameter('allow_capturing', DEFAULTS.allow_capturing, ParameterDescriptor(
        description='also plan capturing pivot grasps (set down in the goal pose\'s '
                    'capture region, the part tumbles onto it): fewer grasps per part'))
    node.declare_parameter('parts_dir', default_parts_dir(), ParameterDescriptor(
        description="the planner's parts library (geometry for the tool clearances)"))
    number('camera_timeout', 0.1, 60.0, 'no detections for this long [s of sim time]: the '
           'camera is down, the belt holds (and waits for sightings pause) until '
           'detections return')
    declare_bounded(node, 'dependency_timeout', 5.0, 0.5, 600.0,
                    'an input (the clock, joint_states, part_detections) silent, or the '
                    'planner service absent, this long [s of wall time] is a FAULT '
                    '(executor_state, /diagnostics) until it is back')
    node.declare_parameter('ledger_file', '', ParameterDescriptor(
        description="SQLite file of the ledger (every part's outcome, the statistics), "
                    "read at configure so that they survive a restart; '' = memory only"))
    node.declare_parameter('feeding', False, ParameterDescriptor(
        description='start feeding at once (else wait for feeder_control START); on a '
                    'ledger_file that has kept a feeding state, that state instead'))
    node.declare_parameter('gripper_file', default_gripper_file(), ParameterDescriptor(
        description='the gripper description YAML (jaws, pads, squeeze limits, bearings)'))
    node.declare_parameter('lockstep', False, ParameterDescriptor(
        description="the sim's lockstep mode (the integration tests): acknowledge each state "
                    'handled (lockstep_ack), the states tick the machine; read at '
                    'configure'))
    node.declare_parameter('pads', '', ParameterDescriptor(
        description="the pads of the gripper's set mounted for this run; '' = the "
                    "description's mounted pads"))


def read_settings(node) -> CellSettings:
    """Return the node's CellSettings as its parameters are now."""
    return CellSettings(**{name: node.get_parameter(name).value for name in SETTING_NAMES})
