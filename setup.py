"""ament_python package setup for tpp_ros."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'tpp_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='tpp_ros developers',
    maintainer_email='tpp_ros@example.com',
    description='Torque-limited time-optimal path parameterisation for manipulators, with a '
                'ROS 2 planning node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'tpp-plan = tpp_ros.cli:main',
        ],
    },
)
