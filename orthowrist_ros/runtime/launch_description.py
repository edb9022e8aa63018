"""What both launch files share: the installed config files, boolean arguments, the arguments.

Imported by launch/wrist.launch.py and launch/bringup.launch.py only (it needs `launch`, which
no wheel provides: `make ros-tools` or a Jazzy install).
"""

import os
from typing import List, Sequence

PACKAGE = 'orthowrist_ros'


def config_path(name: str) -> str:
    """Return the installed config/NAME of the package (ament index)."""
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory(PACKAGE), 'config', name)


def flag(text: str, name: str) -> bool:
    """Read launch argument `name` as a boolean; anything but true / false is refused."""
    if text.lower() not in ('true', 'false'):
        raise ValueError(f'launch argument {name}: expected true or false, got {text!r}')
    return text.lower() == 'true'


def shared_arguments(record_description: str, extra: Sequence = ()) -> List:
    """Return the DeclareLaunchArgument actions of both launch files, `extra` before bag_dir."""
    from launch.actions import DeclareLaunchArgument
    return [
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and topic'),
        DeclareLaunchArgument('params_file', default_value=config_path('wrist.yaml'),
                              description='wrist parameters (interface.md schema)'),
        DeclareLaunchArgument('extra_params_file', default_value=config_path('demo.yaml'),
                              description="parameter file read after params_file ('': none)"),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='every node follows /clock'),
        DeclareLaunchArgument('record', default_value='true', description=record_description),
        DeclareLaunchArgument('trajectory', default_value='two',
                              choices=['one', 'two', 'waypoints', 'excitation', 'none'],
                              description='plan of trajectory_node'),
        DeclareLaunchArgument('autostart', default_value='true',
                              description='trajectory_node starts its plan by itself (over '
                              'any parameter file)'),
        DeclareLaunchArgument('identification', default_value='false',
                              choices=['true', 'false'],
                              description='add identifier_node: online identification, a '
                              "gated update of dynamics_node's wrist parameters"),
        *extra,
        DeclareLaunchArgument('bag_dir', default_value='bags',
                              description="the recorder's output directory"),
    ]
