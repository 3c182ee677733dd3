"""Start the cell's nodes as separate processes, as `ros2 run` would on a workcell PC (used
by the demo and the integration tests; ros2 launch is not available as a wheel)."""

import os
import subprocess

from ament_index_python.packages import get_package_prefix

# The camera sees the belt's pick zone and the output table.
SENSOR_VIEW = ['fov_x_min:=0.2', 'fov_x_max:=1.0', 'fov_y_min:=-0.65', 'fov_y_max:=0.12']
# The sim gripper's pads are 12 mm square about the axis: grasps with the axis lower than
# this above the table would put a pad into the table (the planner's ideal point fingers
# do not care, so the node's own default is no limit).
MIN_AXIS_HEIGHT = 0.009   # [m]
PLANNER_GRIPPER = [f'min_axis_height:={MIN_AXIS_HEIGHT}']


def executable(package, name):
    """The installed executable that `ros2 run package name` runs."""
    return os.path.join(get_package_prefix(package), 'lib', package, name)


ROLES = ('planner', 'sim', 'sensor', 'executor')


class Cell:
    """planner, pose_sensor, workcell_sim and executor (or some of them) in one namespace.

    ``remap`` maps names for every node, e.g. {'plan_reorientation':
    '/shared/plan_reorientation'} for cells sharing one planner. ``parts_dir`` (default: the
    installed library) is every node's parts library.
    """

    def __init__(self, namespace, log_dir, sim=(), sensor=(), executor=(), planner=(),
                 roles=ROLES, remap=None, parts_dir=None):
        self.namespace = namespace
        self.remap = dict(remap or {})
        self.parts_dir = parts_dir
        self.log_dir = log_dir
        self.processes = {}
        os.makedirs(log_dir, exist_ok=True)
        if 'planner' in roles:
            self.start('planner', 'pivot_planner', 'planner_node', planner)
        if 'sim' in roles:
            self.start('sim', 'pivot_executor', 'workcell_sim', sim)
        if 'sensor' in roles:
            self.start('sensor', 'pose_sensor_sim', 'pose_sensor',
                       SENSOR_VIEW + ['use_sim_time:=true', *sensor])
        if 'executor' in roles:
            self.start('executor', 'pivot_executor', 'executor',
                       ['use_sim_time:=true', *executor])

    def start(self, role, package, name, parameters):
        if role == 'planner':
            parameters = PLANNER_GRIPPER + list(parameters)
        if self.parts_dir is not None:
            parameters = [f'parts_dir:={os.path.abspath(self.parts_dir)}', *parameters]
        arguments = [executable(package, name), '--ros-args', '-r', f'__ns:={self.namespace}']
        for source, target in self.remap.items():
            arguments += ['-r', f'{source}:={target}']
        for parameter in parameters:
            arguments += ['-p', parameter]
        log = open(os.path.join(self.log_dir, f'{role}.log'), 'w')
        self.processes[role] = subprocess.Popen(arguments, stdout=log, stderr=subprocess.STDOUT)

    def stop(self, role):
        process = self.processes.pop(role)
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()

    def close(self):
        for role in list(self.processes):
            self.stop(role)
