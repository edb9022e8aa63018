"""The whole suite in one process and one executor: wrist_bringup.

    ros2 launch orthowrist_ros bringup.launch.py [namespace:=left] [record:=false]
        [trajectory:=one|two|waypoints|excitation|none] [autostart:=false] [use_sim_time:=true]
        [duration:=S] [params_file:=FILE] [extra_params_file:=FILE|''] [bag_dir:=DIR]
        [identification:=true]

The process reads `params_file` (default config/wrist.yaml), then `extra_params_file`
(default config/demo.yaml), then the launch arguments keyed `/**/NODE` (they win, under any
namespace: `autostart`, and the tool_setpoint subscribers trajectory_node waits for).
`duration` (default 0: until Ctrl-C, where demo.yaml says 3.5 s) bounds the run; when the
process ends, by itself or by Ctrl-C, the launch ends and the summary is printed.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from orthowrist_ros.runtime.launch_args import write_override_file
from orthowrist_ros.runtime.launch_description import flag, PACKAGE, shared_arguments


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name in (
        'namespace', 'params_file', 'extra_params_file', 'use_sim_time', 'record',
        'trajectory', 'duration', 'bag_dir', 'autostart', 'identification')}
    try:
        duration = float(arg['duration'])
    except ValueError:
        raise ValueError('launch argument duration: expected seconds, got '
                         f"{arg['duration']!r}") from None
    record = flag(arg['record'], 'record')
    files = [f for f in (arg['params_file'], arg['extra_params_file']) if f]
    files.append(write_override_file({
        '/**': {'use_sim_time': flag(arg['use_sim_time'], 'use_sim_time')},
        '/**/wrist_bringup': {'record': record, 'duration': duration,
                              'identification': flag(arg['identification'],
                                                     'identification')},
        # tool_setpoint's subscribers in the process: ik_node, the summary, the recorder.
        '/**/trajectory_node': {'trajectory': arg['trajectory'],
                                'autostart': flag(arg['autostart'], 'autostart'),
                                'start_subscribers': 2 + int(record)},
        '/**/recorder': {'output_dir': arg['bag_dir']},
    }))
    # No `name`: it would rename every node of the process (`-r __node:=`).
    return [Node(package=PACKAGE, executable='wrist_bringup', namespace=arg['namespace'],
                 parameters=files, output='screen', on_exit=Shutdown())]


def generate_launch_description() -> LaunchDescription:
    """Declare the launch arguments; the process is made from their values."""
    return LaunchDescription(shared_arguments(
        'record every topic (the recorder in the process)',
        [DeclareLaunchArgument('duration', default_value='0.0',
                               description='run time [s] of node time (0: until stopped)')])
        + [OpaqueFunction(function=_nodes)])
