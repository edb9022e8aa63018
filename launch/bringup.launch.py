"""The whole suite in one process and one executor: wrist_bringup.

    ros2 launch orthowrist_ros bringup.launch.py [namespace:=left] [record:=false]
        [trajectory:=one|two|waypoints|none] [use_sim_time:=true] [duration:=S]
        [params_file:=FILE] [extra_params_file:=FILE|''] [bag_dir:=DIR]

The process reads `params_file` (default config/wrist.yaml), then `extra_params_file`
(default config/demo.yaml), then the launch arguments keyed `/**/NODE` (they win, under any
namespace). `duration` (default 0: until Ctrl-C, where demo.yaml says 3.5 s) bounds the run;
when the process ends, by itself or by Ctrl-C, the launch ends and the summary is printed.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from orthowrist_ros.nodes.launch_args import write_override_file

PACKAGE = 'orthowrist_ros'


def _config(name: str) -> str:
    return os.path.join(get_package_share_directory(PACKAGE), 'config', name)


def _flag(text: str, name: str) -> bool:
    if text.lower() not in ('true', 'false'):
        raise ValueError(f'launch argument {name}: expected true or false, got {text!r}')
    return text.lower() == 'true'


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name in (
        'namespace', 'params_file', 'extra_params_file', 'use_sim_time', 'record',
        'trajectory', 'duration', 'bag_dir')}
    try:
        duration = float(arg['duration'])
    except ValueError:
        raise ValueError('launch argument duration: expected seconds, got '
                         f"{arg['duration']!r}") from None
    files = [f for f in (arg['params_file'], arg['extra_params_file']) if f]
    files.append(write_override_file({
        '/**': {'use_sim_time': _flag(arg['use_sim_time'], 'use_sim_time')},
        '/**/wrist_bringup': {'record': _flag(arg['record'], 'record'), 'duration': duration},
        '/**/trajectory_node': {'trajectory': arg['trajectory']},
        '/**/recorder': {'output_dir': arg['bag_dir']},
    }))
    # No `name`: it would rename every node of the process (`-r __node:=`).
    return [Node(package=PACKAGE, executable='wrist_bringup', namespace=arg['namespace'],
                 parameters=files, output='screen', on_exit=Shutdown())]


def generate_launch_description() -> LaunchDescription:
    """Declare the launch arguments; the process is made from their values."""
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and topic'),
        DeclareLaunchArgument('params_file', default_value=_config('wrist.yaml'),
                              description='wrist parameters (interface.md schema)'),
        DeclareLaunchArgument('extra_params_file', default_value=_config('demo.yaml'),
                              description="parameter file read after params_file ('': none)"),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='every node follows /clock'),
        DeclareLaunchArgument('record', default_value='true',
                              description='record every topic (the recorder in the process)'),
        DeclareLaunchArgument('trajectory', default_value='two',
                              choices=['one', 'two', 'waypoints', 'none'],
                              description='plan of trajectory_node'),
        DeclareLaunchArgument('duration', default_value='0.0',
                              description='run time [s] of node time (0: until stopped)'),
        DeclareLaunchArgument('bag_dir', default_value='bags',
                              description="the recorder's output directory"),
        OpaqueFunction(function=_nodes),
    ])
