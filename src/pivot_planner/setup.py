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

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'pivot_planner'
# Mirrors pivot_planner.core.part_model.SUPPORTED_FORMATS (setup.py cannot import the package:
# test_setup_installs_every_mesh_format checks the two agree).
MESH_FORMATS = ('stl', 'obj', 'ply', 'off')
PART_FILES = ('.yaml', '.yml') + tuple('.' + extension for extension in MESH_FORMATS)

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        # Every part definition and every mesh format the loader reads
        # (pivot_planner.core.part_model.SUPPORTED_FORMATS), in either case.
        ('share/' + package_name + '/parts', sorted(
            path for path in glob('parts/*') if os.path.isfile(path)
            and os.path.splitext(path)[1].lower() in PART_FILES)),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pivot_feeder_ws maintainers',
    maintainer_email='maintainers@pivot-feeder.org',
    description='Stable poses, pivot-grasp transition matrices and reorientation plans.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'pivot-plan = pivot_planner.cli:main',
            'planner_node = pivot_planner.planner_node:main',
        ],
    },
)
