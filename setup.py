"""ament_python package setup for orthowrist_ros."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'orthowrist_ros'

# One line per executable: name -> module:function. `ros2 run orthowrist_ros NAME` resolves
# these under lib/orthowrist_ros (setup.cfg), `make` puts them in .venv/bin.
EXECUTABLES = {
    'trajectory_node': 'orthowrist_ros.nodes.trajectory_node:main',
    'ik_node': 'orthowrist_ros.nodes.ik_node:main',
    'dynamics_node': 'orthowrist_ros.nodes.dynamics_node:main',
    'motor_node': 'orthowrist_ros.nodes.motor_node:main',
    'recorder_node': 'orthowrist_ros.nodes.recorder_node:main',
    'player_node': 'orthowrist_ros.nodes.player_node:main',
    'wrist_bringup': 'orthowrist_ros.bringup.wrist_bringup:main',
    'visualization_node': 'orthowrist_ros.nodes.visualization_node:main',
    'identifier_node': 'orthowrist_ros.nodes.identifier_node:main',
    'orthowrist': 'orthowrist_ros.cli:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/urdf', glob('urdf/*.urdf')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/docs', ['docs/foxglove-layout.json']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='orthowrist_ros developers',
    maintainer_email='dev@orthowrist.invalid',
    description='ROS 2 node suite for the Orthoglide 5-axis spherical parallel wrist.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
    },
)
