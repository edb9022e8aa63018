"""The pipeline as separate processes: trajectory, ik, dynamics, motor, visualization, recorder.

    ros2 launch orthowrist_ros wrist.launch.py [namespace:=left] [record:=false]
        [trajectory:=one|two|waypoints|excitation|none] [autostart:=false] [visualization:=false]
        [use_sim_time:=true] [params_file:=FILE] [extra_params_file:=FILE|''] [bag_dir:=DIR]
        [identification:=true]

Every node reads `params_file` (the wrist parameters, default config/wrist.yaml) and then
`extra_params_file` (default config/demo.yaml: Traj II at 1 kHz); its sections are keyed
`/**/NODE`, so they apply under any namespace. The launch arguments come last, keyed the same
way, and win: `autostart` (trajectory_node starts its plan; whatever file replaces demo.yaml)
and the tool_setpoint subscribers trajectory_node waits for (ik_node, and the recorder when
`record`). motor_node configures and activates itself (its `autostart`). visualization_node
publishes robot_description, wrist_markers, tool_pose, /tf and /tf_static.
`identification:=true` adds identifier_node, its own process (online identification, a gated
update of dynamics_node's wrist parameters: docs/interface.md).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from orthowrist_ros.runtime.launch_args import write_override_file
from orthowrist_ros.runtime.launch_description import flag, PACKAGE, shared_arguments

PIPELINE = ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node')
VISUALIZATION = 'visualization_node'


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name in (
        'namespace', 'params_file', 'extra_params_file', 'use_sim_time', 'record',
        'trajectory', 'bag_dir', 'autostart', 'visualization', 'identification')}
    use_sim_time = flag(arg['use_sim_time'], 'use_sim_time')
    record = flag(arg['record'], 'record')
    names = PIPELINE + ((VISUALIZATION,) if flag(arg['visualization'], 'visualization') else ())
    sections = {f'/**/{name}': {'use_sim_time': use_sim_time} for name in names}
    sections['/**/trajectory_node'].update(
        trajectory=arg['trajectory'], autostart=flag(arg['autostart'], 'autostart'),
        # tool_setpoint's subscribers here: ik_node and the recorder (demo.yaml counts the
        # bringup's summary too).
        start_subscribers=1 + int(record))
    sections['/**/recorder'] = {'use_sim_time': use_sim_time, 'output_dir': arg['bag_dir']}
    sections['/**/identifier_node'] = {'use_sim_time': use_sim_time}
    files = [f for f in (arg['params_file'], arg['extra_params_file']) if f]
    files.append(write_override_file(sections))
    actions = [Node(package=PACKAGE, executable=name, name=name, namespace=arg['namespace'],
                    parameters=files, output='screen') for name in names]
    if flag(arg['identification'], 'identification'):
        actions.append(Node(package=PACKAGE, executable='identifier_node',
                            name='identifier_node', namespace=arg['namespace'],
                            parameters=files, output='screen'))
    if record:
        actions.append(Node(package=PACKAGE, executable='recorder_node', name='recorder',
                            namespace=arg['namespace'], parameters=files, output='screen'))
    return actions


def generate_launch_description() -> LaunchDescription:
    """Declare the launch arguments; the nodes are made from their values."""
    visualization = DeclareLaunchArgument(
        'visualization', default_value='true',
        description='start visualization_node (robot_description, markers, /tf)')
    return LaunchDescription(shared_arguments('start the recorder (every topic to an MCAP bag)',
                                              [visualization])
                             + [OpaqueFunction(function=_nodes)])
