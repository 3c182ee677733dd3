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
Start the cell's nodes as separate processes, as `ros2 run` would on a workcell PC.

Used by the demo and the integration tests where ros2 launch is not installed; on a system
install launch/cell.launch.py starts the same nodes from the same cell_description.

Every node reads the cell's parameter file (`--params-file`, config/cell.yaml); the run's
values follow it as `-p` overrides: the fingertip pads for the planner, the sim and the
executor (one tool change for the run, so that the plans' grasps fit the jaws that do them),
the parts library when it is not the installed one, and the caller's extra parameters.
"""

import os
import subprocess

from ament_index_python.packages import get_package_prefix

from pivot_planner.core.gripper import cell_gripper

from .cell_description import ROLES, clock_topic, node, node_launch, run_pads

LOCKSTEP_ROLES = ('sim', 'sensor', 'executor')   # the planner answers; it is not stepped
cell_clock_topic = clock_topic
cell_pads = run_pads


def executable(package, name):
    """Return the installed executable that `ros2 run package name` runs."""
    return os.path.join(get_package_prefix(package), 'lib', package, name)


class Cell:
    """
    planner, pose_sensor, workcell_sim and executor (or some of them) in one namespace.

    ``sim``, ``sensor``, ``executor``, ``planner``: extra `-p` parameters ('name:=value') of
    that node, after the parameter file. ``remap`` maps names for every node, e.g.
    {'plan_reorientation': '/shared/plan_reorientation'} for cells sharing one planner.
    ``pads``: the gripper's pads mounted for the run (None: the cell gripper's mounted pads;
    cell_pads picks them for a part type). ``parts_dir`` (default: the installed library) is
    every node's parts library. ``params_file``: the cell's parameter file (default: the
    installed config/cell.yaml). ``lockstep`` (default): the sim, the sensor and the executor in
    lockstep mode (the world waits for the sensor and the executor after each state: no process
    falls behind sim time, whatever the machine's load), as the integration tests run; the demo
    and the benchmarks pass False and run free, as a workcell does.

    Each cell has its own sim time: every node of the cell has '/clock' remapped to
    ``clock_topic``, '<namespace>/clock' (cell_description.cell_remappings).
    """

    def __init__(self, namespace, log_dir, sim=(), sensor=(), executor=(), planner=(),
                 roles=ROLES, remap=None, pads=None, parts_dir=None, params_file=None,
                 lockstep=True):
        self.namespace = namespace
        self.clock_topic = cell_clock_topic(namespace)
        self.pads = pads or cell_gripper().mounted
        self.remap = dict(remap or {})
        self.parts_dir = parts_dir
        self.params_file = params_file
        self.log_dir = log_dir
        self.lockstep = lockstep
        self.processes = {}
        os.makedirs(log_dir, exist_ok=True)
        # The sim's world journal (workcell_sim world_journal): a restarted sim gives the
        # parts of the world it lost their outcome. A new cell is a new world.
        self.world_journal = os.path.join(log_dir, 'world_journal.sqlite')
        if os.path.exists(self.world_journal):
            os.remove(self.world_journal)
        extra = {'planner': planner, 'sim': sim, 'sensor': sensor, 'executor': executor}
        for role in ROLES:
            if role in roles:
                self.start(role, parameters=extra[role])

    def command(self, role, parameters=()):
        """
        Return the command line of ``role``'s process.

        The node's ros arguments from the cell description, then ``parameters`` ('name:=value') as
        further `-p` overrides.
        """
        launch = node_launch(role, self.namespace, pads=self.pads, parts_dir=self.parts_dir,
                             params_file=self.params_file, remap=self.remap)
        arguments = [executable(launch.description.package, launch.description.executable),
                     *launch.ros_arguments()]
        if role == 'sim' and not any(p.startswith('world_journal:=') for p in parameters):
            arguments += ['-p', f'world_journal:={self.world_journal}']
        if self.lockstep and role in LOCKSTEP_ROLES:
            arguments += ['-p', 'lockstep:=true']
        for parameter in parameters:
            arguments += ['-p', parameter]
        return arguments

    def start(self, role, package=None, name=None, parameters=()):
        """Start ``role``'s node (``package`` and ``name``, if given, must be the role's)."""
        description = node(role)
        if (package, name) not in ((None, None), (description.package,
                                                  description.executable)):
            raise ValueError(f'role {role!r} is {description.package} '
                             f'{description.executable}, not {package} {name}')
        log = open(os.path.join(self.log_dir, f'{role}.log'), 'w')
        self.processes[role] = subprocess.Popen(self.command(role, parameters), stdout=log,
                                                stderr=subprocess.STDOUT)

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
