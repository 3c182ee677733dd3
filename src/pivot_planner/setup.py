from glob import glob

from setuptools import find_packages, setup

package_name = 'pivot_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/parts', glob('parts/*.yaml') + glob('parts/*.stl')),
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
