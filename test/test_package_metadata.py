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
package.xml of each ament_python package declares what its code imports, with rosdep keys.

ROS-free: the imports are read from the sources with `ast`, the dependencies from package.xml.
A module not in the table below fails the test, so a new import needs a decision here (and a
dependency there).
"""

import ast
import os
import sys
import xml.etree.ElementTree as ElementTree

import pytest

SRC = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src')

# Top-level module -> the package.xml key that provides it. ROS packages use their package
# name; third-party Python packages use the rosdep key that resolves on Debian/Ubuntu
# (rosdistro's rosdep/python.yaml: pip-only packages end in -pip).
PROVIDERS = {
    'rclpy': 'rclpy', 'ament_index_python': 'ament_index_python', 'pivot_msgs': 'pivot_msgs',
    'pivot_planner': 'pivot_planner', 'pivot_executor': 'pivot_executor',
    'pose_sensor_sim': 'pose_sensor_sim', 'pivot_workcell_sim': 'pivot_workcell_sim',
    'launch': 'launch', 'launch_ros': 'launch_ros',
    'builtin_interfaces': 'builtin_interfaces',
    'geometry_msgs': 'geometry_msgs', 'rcl_interfaces': 'rcl_interfaces',
    'std_msgs': 'std_msgs', 'visualization_msgs': 'visualization_msgs',
    'sensor_msgs': 'sensor_msgs', 'rosgraph_msgs': 'rosgraph_msgs',
    'trajectory_msgs': 'trajectory_msgs',
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'PIL': 'python3-pil', 'shapely': 'python3-shapely',
    'trimesh': 'python3-trimesh-pip', 'pybullet': 'python3-pybullet-pip',
    'numba': 'python3-numba',
    # No rosdep key exists for CoACD: scripts/requirements-core.txt installs it with pip, on
    # the wheels and on a system ROS alike (the sim falls back to PyBullet's V-HACD without it).
    'coacd': None,
    'diagnostic_msgs': 'diagnostic_msgs', 'lifecycle_msgs': 'lifecycle_msgs',
    # mcap-ros2-support's MCAP writer (pivot_bringup.recorder): pip only, like coacd.
    'mcap': None,
}
# Keys known not to resolve (issue 18): they must not come back.
UNRESOLVABLE = {'python3-trimesh', 'python3-pybullet'}
PACKAGES = ('pivot_planner', 'pivot_executor', 'pivot_workcell_sim', 'pose_sensor_sim',
            'pivot_bringup')


def imported_modules(package):
    """Top-level modules imported by the package's installed code (tests excluded)."""
    modules = set()
    root = os.path.join(SRC, package, package)
    for directory, _, files in os.walk(root):
        for name in files:
            if not name.endswith('.py'):
                continue
            with open(os.path.join(directory, name), encoding='utf-8') as stream:
                tree = ast.parse(stream.read())
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    modules.update(alias.name.split('.')[0] for alias in node.names)
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    modules.add(node.module.split('.')[0])
    return modules - set(sys.stdlib_module_names) - {package}


def declared(package):
    tree = ElementTree.parse(os.path.join(SRC, package, 'package.xml'))
    assert tree.getroot().get('format') == '3'
    return {element.text.strip() for tag in ('depend', 'exec_depend')
            for element in tree.getroot().iter(tag)}


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_an_exec_depend(package):
    modules = imported_modules(package)
    unknown = sorted(module for module in modules if module not in PROVIDERS)
    assert not unknown, f'{package} imports {unknown}: add them to PROVIDERS and package.xml'
    missing = sorted(PROVIDERS[module] for module in modules
                     if PROVIDERS[module] not in (None, *declared(package)))
    assert not missing, f'{package}/package.xml lacks exec_depends {missing}'


@pytest.mark.parametrize('package', PACKAGES)
def test_no_unresolvable_rosdep_keys(package):
    assert not declared(package) & UNRESOLVABLE


def test_the_executor_imports_no_simulator():
    """
    Check that the executor imports no simulator.

    A real workcell installs pivot_executor without PyBullet (issue 18): neither the executor's
    code nor its package.xml may reach the simulator.
    """
    modules = imported_modules('pivot_executor')
    assert not modules & {'pybullet', 'pybullet_data', 'coacd', 'pivot_workcell_sim'}, modules
    assert not declared('pivot_executor') & {'python3-pybullet-pip', 'pivot_workcell_sim'}
