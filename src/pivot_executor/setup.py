from setuptools import find_packages, setup

package_name = 'pivot_executor'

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
    description='The pivot-grasp feeding executor (no simulator: see pivot_workcell_sim).',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'executor = pivot_executor.executor_node:main',
        'pivot-feeder-ctl = pivot_executor.supervisor_cli:main',
        'pivot-feeder-demo = pivot_bringup.demo:main',
    ]},
)
