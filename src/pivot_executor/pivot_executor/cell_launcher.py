"""Start the cell's nodes as separate processes, as `ros2 run` would on a workcell PC (used
by the demo and the integration tests; ros2 launch is not available as a wheel).

The planner, the sim and the executor all get the run's fingertip pads (the `pads`
parameter): one tool change for the run, so that the plans' grasps fit the jaws that do them.
"""

import os
import subprocess

from ament_index_python.packages import get_package_prefix

from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.ros_support import default_parts_dir

# The camera sees the belt's pick zone and the output table.
SENSOR_VIEW = ['fov_x_min:=0.2', 'fov_x_max:=1.0', 'fov_y_min:=-0.65', 'fov_y_max:=0.12']
GRIPPER_ROLES = ('planner', 'sim', 'executor')


def cell_pads(part_type, parts_dir=None):
    """The cell gripper's pads for a run feeding ``part_type`` (core.pad_choice, as the
    planner node picks them with its default settings): a PadChoice."""
    library = PartsLibrary(PlannerSettings(parts_dir=parts_dir or default_parts_dir(),
                                           gripper=cell_gripper()))
    return library.pad_choice(part_type)


def executable(package, name):
    """The installed executable that `ros2 run package name` runs."""
    return os.path.join(get_package_prefix(package), 'lib', package, name)


ROLES = ('planner', 'sim', 'sensor', 'executor')


def cell_clock_topic(namespace):
    """The sim-time topic of the cell in ``namespace`` ('/cell_a' -> '/cell_a/clock')."""
    return '/' + '/'.join(part for part in (namespace.strip('/'), 'clock') if part)


class Cell:
    """planner, pose_sensor, workcell_sim and executor (or some of them) in one namespace.

    ``remap`` maps names for every node, e.g. {'plan_reorientation':
    '/shared/plan_reorientation'} for cells sharing one planner. ``pads``: the gripper's pads
    mounted for the run (None: the cell gripper's mounted pads; cell_pads picks them for a
    part type). ``parts_dir`` (default: the installed library) is every node's parts library.

    Each cell has its own sim time: the sim publishes the absolute '/clock' (where every
    use_sim_time node's time source listens), and every node of the cell has '/clock' remapped
    to ``clock_topic``, '<namespace>/clock', so that two cells on one domain do not see each
    other's clocks.
    """

    def __init__(self, namespace, log_dir, sim=(), sensor=(), executor=(), planner=(),
                 roles=ROLES, remap=None, pads=None, parts_dir=None):
        self.namespace = namespace
        self.clock_topic = cell_clock_topic(namespace)
        self.pads = pads or cell_gripper().mounted
        self.remap = dict(remap or {})
        if self.clock_topic != '/clock':
            self.remap.setdefault('/clock', self.clock_topic)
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
        if role in GRIPPER_ROLES:
            parameters = [f'pads:={self.pads}'] + list(parameters)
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
