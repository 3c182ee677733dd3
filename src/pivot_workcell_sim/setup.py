from glob import glob

from setuptools import find_packages, setup

package_name = 'pivot_workcell_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
        ('share/' + package_name + '/urdf', glob('urdf/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pivot_feeder_ws maintainers',
    maintainer_email='maintainers@pivot-feeder.org',
    description='PyBullet feeding workcell (SCARA, pivoting gripper, conveyor belt) and its '
                'simulator node, standing in for the real cell.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'workcell_sim = pivot_workcell_sim.workcell_sim_node:main',
    ]},
)
