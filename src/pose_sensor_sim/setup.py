from setuptools import find_packages, setup

package_name = 'pose_sensor_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pivot_feeder_ws maintainers',
    maintainer_email='maintainers@pivot-feeder.org',
    description='Simulated overhead vision system publishing part poses.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['pose_sensor = pose_sensor_sim.sensor_node:main']},
)
