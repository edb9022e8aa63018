"""docs/interface.md says what the code declares: every node's parameter list as generated
from its Spec rows (tools/parameter_tables.py), every topic name of interface.py."""

import importlib.util
import re

from helpers import ROOT
from orthowrist_ros import interface

DOC = (ROOT / 'docs' / 'interface.md').read_text()


def _tables():
    spec = importlib.util.spec_from_file_location('parameter_tables',
                                                  ROOT / 'tools' / 'parameter_tables.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_node_parameter_list_is_in_the_interface_doc(capsys):
    _tables().main()
    generated = capsys.readouterr().out
    parts = re.split(r'^### ', generated, flags=re.M)[1:]
    assert len(parts) >= 9
    for part in parts:
        head, _, body = part.partition('\n')
        if head.startswith('Shared'):
            continue
        assert body.strip() in DOC, f'docs/interface.md: the {head} list is out of date ' \
            '(regenerate it with tools/parameter_tables.py)'


def test_every_topic_name_is_documented():
    for name in ('TOOL_SETPOINT', 'TOOL_DIRECTION_GOAL', 'JOINT_COMMANDS', 'TOOL_WRENCH',
                 'TORQUE_COMMANDS', 'JOINT_STATES', 'DIAGNOSTICS', 'DRIVE_STATE',
                 'MODEL_PARAMETERS'):
        assert f'`{getattr(interface, name)}`' in DOC, name
    for topic in ('wrist_markers', 'tool_pose', 'robot_description', '/tf', '/tf_static'):
        assert f'`{topic}`' in DOC, topic
    # trajectory_node's joint_trajectory_controller names, each with its full name.
    for name in ('FOLLOW_JOINT_TRAJECTORY', 'JOINT_TRAJECTORY', 'CONTROLLER_STATE'):
        private = getattr(interface, name)
        assert f'**`{private}`** (`/trajectory_node/{private[2:]}`)' in DOC, name


README = (ROOT / 'README.md').read_text()


def _sections(text):
    """{heading: body} of the ### sections of a markdown text."""
    parts = re.split(r'^### ', text, flags=re.M)[1:]
    return {p.partition('\n')[0]: p.partition('\n')[2].split('\n## ')[0] for p in parts}


def test_each_parameter_is_listed_once_per_node():
    # A second, hand-written list drifts from the generated one (the player's did).
    for head, body in _sections(DOC).items():
        names = re.findall(r'^- `([a-z_.0-9]+)` = ', body, flags=re.M)
        twice = sorted({n for n in names if names.count(n) > 1})
        assert not twice, f'docs/interface.md, {head}: {twice} listed twice'


def test_the_nodes_that_declare_the_wrist_parameters_are_named():
    from orthowrist_ros.bringup.wrist_bringup import node_specs
    shared = sorted(s.name for s in node_specs() if s.shared)
    text = re.sub(r'\s+', ' ', _sections(DOC)['The wrist: `config/wrist.yaml`'])
    said = text.split(' declare all of these')[0]
    assert sorted(re.findall(r'[a-z]+_node', said)) == shared, said


def test_every_service_named_exists():
    # `~/name` in the docs: the nodes' own services (create_service) or rclpy's lifecycle ones.
    source = '\n'.join(p.read_text() for p in (ROOT / 'orthowrist_ros').rglob('*.py'))
    served = set(re.findall(r"create_service\(\w+, '~/(\w+)'", source))
    # trajectory_node's action and JTC's topics, private names too (interface.py).
    served |= {getattr(interface, name)[2:] for name in (
        'FOLLOW_JOINT_TRAJECTORY', 'JOINT_TRAJECTORY', 'CONTROLLER_STATE')}
    lifecycle = {'change_state', 'get_state', 'get_available_states',
                 'get_available_transitions', 'get_transition_graph'}
    assert {'start', 'stop', 'pause', 'resume', 'reset_safe_stop'} <= served
    for where, text in (('docs/interface.md', DOC), ('README.md', README)):
        named = set(re.findall(r'`~/(\w+)`', text))
        assert named - served - lifecycle == set(), where


def test_every_launch_argument_is_documented():
    text = ''.join((ROOT / p).read_text() for p in (
        'launch/wrist.launch.py', 'launch/bringup.launch.py',
        'orthowrist_ros/runtime/launch_description.py'))
    arguments = set(re.findall(r"DeclareLaunchArgument\(\s*'(\w+)'", text))
    assert {'autostart', 'visualization', 'duration', 'namespace'} <= arguments
    for name in arguments:
        assert f'`{name}`' in DOC, name
        assert f'`{name}`' in README, name


def test_the_foxglove_layout_is_installed():
    setup = (ROOT / 'setup.py').read_text()
    assert "['docs/foxglove-layout.json']" in setup
    assert 'share/orthowrist_ros/docs' in DOC


def test_every_status_the_chain_nodes_publish_is_documented(ros_context):
    from orthowrist_ros.nodes.dynamics_node import DynamicsNode
    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.nodes.motor_node import MotorNode
    from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

    nodes = [TrajectoryNode(context=ros_context), IkNode(context=ros_context),
             DynamicsNode(context=ros_context), MotorNode(context=ros_context)]
    try:
        nodes[3].trigger_configure()  # its statuses exist while configured
        names = set()
        for node in nodes:
            statuses = list(node._statuses(0.0)) + node.diagnostics.graph.statuses()
            statuses.append(node.timing_report())
            names |= {s.name for s in statuses}
    finally:
        for node in nodes:
            node.destroy_node()
    assert len(names) > 20
    for name in sorted(names):
        node, _, what = name.partition(': ')
        what = re.sub(r'actuator_[12]', 'actuator_N', what)
        assert f'`{node}: {what}`' in DOC or f'`<node>: {what}`' in DOC, name


def test_the_ros2_param_set_lines_are_what_ros2_param_prints(ros_context):
    # ros2param's `set` verb: 'Set parameter successful' or 'Setting parameter failed', then
    # ': ' and the result's reason if any; the value read as YAML, as it does.
    import yaml
    from rclpy.parameter import Parameter

    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

    calls = re.findall(r'^ *\$ ros2 param set (/\w+) (\S+) (\S+)\n *(.+)$', DOC, flags=re.M)
    assert len(calls) >= 3
    nodes = {'/ik_node': IkNode(context=ros_context),
             '/trajectory_node': TrajectoryNode(context=ros_context)}
    try:
        for node, name, value, printed in calls:
            result = nodes[node].set_parameters_atomically(
                [Parameter(name, value=yaml.safe_load(value))])
            line = 'Set parameter successful' if result.successful \
                else 'Setting parameter failed'
            if result.reason:
                line += ': ' + result.reason
            assert printed == line, (node, name, value)
    finally:
        for n in nodes.values():
            n.destroy_node()


def _anchors(text):
    """The anchors GitHub gives a markdown text's headings (duplicates get -1, -2, ...)."""
    seen = {}
    anchors = set()
    for heading in re.findall(r'^#+ (.+)$', re.sub(r'^    .*$', '', text, flags=re.M), re.M):
        slug = re.sub(r'[^\w\- ]', '', heading.strip().lower()).replace(' ', '-')
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        anchors.add(slug if count == 0 else f'{slug}-{count}')
    return anchors


def test_every_relative_link_and_its_section_exist():
    # The README points into docs/ by link and section: a moved or renamed section breaks it.
    pages = [ROOT / 'README.md', ROOT / 'bags' / 'README.md', *(ROOT / 'docs').glob('*.md')]
    links = 0
    for page in pages:
        text = page.read_text()
        for target in re.findall(r'\]\(([^)\s]+)\)', text):
            if re.match(r'[a-z]+:', target):
                continue
            path, _, anchor = target.partition('#')
            where = (page.parent / path).resolve() if path else page
            assert where.is_file(), f'{page.relative_to(ROOT)}: {target}'
            if anchor:
                assert anchor in _anchors(where.read_text()), f'{page.relative_to(ROOT)}: {target}'
            links += 1
    assert links >= 20
