"""Command-line parameter precedence for wrist_bringup (docs/interface.md: "Setting them").

rcl collects every --params-file and -p of the command line into one table keyed by node name,
in the order each node name first appears; `-p name:=value` belongs to `/**`. rclpy applies
every entry whose key matches the node's full name (the key with a leading '/', `/*` one name
part, `/**` any number of them) in that order, so with config/wrist.yaml (whose `/**` section
comes first) before config/demo.yaml (`/**/wrist_bringup:` section), a plain
`-p record:=false` lands in the earlier `/**` entry and demo.yaml's `record: true` wins.
`-p wrist_bringup:record:=false` (node-name prefix, after the files) makes the entry
`/wrist_bringup`, last, and wins at the root namespace; under a namespace it names no node
(a `-p` rule takes no wildcard), and a later file keyed `/**/wrist_bringup:` is the way.
"""

import pytest
from helpers import ROOT

pytestmark = pytest.mark.ros

CONFIG = ROOT / 'config'
FILES = ['--params-file', str(CONFIG / 'wrist.yaml'), '--params-file', str(CONFIG / 'demo.yaml')]


def _bringup_parameters(domain_id, *extra, files=FILES):
    import rclpy
    from rclpy.context import Context

    from orthowrist_ros.bringup.wrist_bringup import SummaryNode

    context = Context()
    rclpy.init(args=['wrist_bringup', '--ros-args', *files, *extra], context=context,
               domain_id=domain_id)
    try:
        node = SummaryNode(context=context)
        values = (node.params.record, node.params.duration)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return values


def test_demo_files_alone(domain_id):
    assert _bringup_parameters(domain_id) == (True, 3.5)


def test_plain_override_loses_against_the_node_section(domain_id):
    # the pitfall: '/**' was first created by wrist.yaml, so it is applied before the
    # wrist_bringup section of demo.yaml
    assert _bringup_parameters(domain_id, '-p', 'record:=false', '-p', 'duration:=1.0') == \
        (True, 3.5)


def test_node_prefixed_override_wins(domain_id):
    assert _bringup_parameters(domain_id, '-p', 'wrist_bringup:record:=false',
                               '-p', 'wrist_bringup:duration:=1.0') == (False, 1.0)


def test_demo_sections_apply_under_a_namespace(domain_id):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from orthowrist_ros.bringup.wrist_bringup import SummaryNode

    context = Context()
    rclpy.init(args=['wrist_bringup', '--ros-args', *FILES, '-r', '__ns:=/left'],
               context=context, domain_id=domain_id)
    try:
        node = SummaryNode(context=context)
        assert node.get_fully_qualified_name() == '/left/wrist_bringup'
        assert (node.params.record, node.params.duration) == (True, 3.5)
        node.destroy_node()
        # What reaches /left/trajectory_node: demo.yaml's section, over wrist.yaml's /**.
        probe = Node('trajectory_node', context=context,
                     automatically_declare_parameters_from_overrides=True)
        assert probe.get_fully_qualified_name() == '/left/trajectory_node'
        got = {n: probe.get_parameter(n).value for n in
               ('revolutions', 'autostart', 'trajectory', 'tool.length')}
        assert got == {'revolutions': 2.0, 'autostart': True, 'trajectory': 'two',
                       'tool.length': 0.15}
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_bare_node_keys_miss_a_namespaced_node(domain_id, tmp_path):
    # The silent failure, kept as the reason for the /**/ keys: a section keyed by the
    # bare node name applies at the root namespace only.
    bare = tmp_path / 'bare.yaml'
    bare.write_text('wrist_bringup:\n  ros__parameters:\n    duration: 7.0\n')
    files = ['--params-file', str(bare)]
    assert _bringup_parameters(domain_id, files=files) == (True, 7.0)
    assert _bringup_parameters(domain_id, '-r', '__ns:=/left', files=files) == (True, 0.0)


def test_overrides_under_a_namespace(domain_id, tmp_path):
    # `-p wrist_bringup:...` names /wrist_bringup, not /left/wrist_bringup: no effect there.
    assert _bringup_parameters(domain_id, '-r', '__ns:=/left',
                               '-p', 'wrist_bringup:duration:=1.0') == (True, 3.5)
    # A file after demo.yaml keyed /**/wrist_bringup merges into demo.yaml's entry: it wins.
    mine = tmp_path / 'mine.yaml'
    mine.write_text('/**/wrist_bringup:\n  ros__parameters:\n    record: false\n'
                    '    duration: 1.0\n')
    assert _bringup_parameters(domain_id, '-r', '__ns:=/left',
                               files=FILES + ['--params-file', str(mine)]) == (False, 1.0)


def test_node_prefixed_override_before_the_files_loses(domain_id):
    import rclpy
    from rclpy.context import Context

    from orthowrist_ros.bringup.wrist_bringup import SummaryNode

    context = Context()
    rclpy.init(args=['wrist_bringup', '--ros-args', '-p', 'wrist_bringup:record:=false',
                     *FILES], context=context, domain_id=domain_id)
    try:
        node = SummaryNode(context=context)
        # the entry /wrist_bringup comes first; demo.yaml's /**/wrist_bringup, later, wins
        assert node.params.record is True
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_suite_without_recorder(domain_id, tmp_path, monkeypatch):
    import rclpy
    from rclpy.context import Context

    from orthowrist_ros.bringup.wrist_bringup import Suite

    monkeypatch.chdir(tmp_path)  # a recorder would create bags/ here
    context = Context()
    rclpy.init(args=['wrist_bringup', '--ros-args', *FILES, '-p', 'wrist_bringup:record:=false'],
               context=context, domain_id=domain_id)
    try:
        suite = Suite(context=context)
        try:
            assert suite.recorder is None
            assert 'recorder' not in [n.get_name() for n in suite.nodes]
        finally:
            suite.destroy()
    finally:
        rclpy.shutdown(context=context)
    assert not (tmp_path / 'bags').exists()


def test_realtime_parameters_are_validated(domain_id):
    import rclpy
    from rclpy.context import Context
    from rclpy.exceptions import InvalidParameterValueException
    from rclpy.parameter import Parameter

    from orthowrist_ros.bringup.wrist_bringup import realtime_options, SummaryNode
    from orthowrist_ros.runtime.realtime import RealtimeOptions

    cpu = sorted(__import__('os').sched_getaffinity(0))[0]
    context = Context()
    rclpy.init(args=['wrist_bringup', '--ros-args', '-p', 'wrist_bringup:cpu:=4095'],
               context=context, domain_id=domain_id)
    try:
        with pytest.raises(InvalidParameterValueException, match='CPU .4095. not among'):
            SummaryNode(context=context)
    finally:
        rclpy.shutdown(context=context)
    context = Context()
    rclpy.init(args=['wrist_bringup', '--ros-args', '-p', f'wrist_bringup:cpu:={cpu}',
                     '-p', 'wrist_bringup:busy_poll:=true'], context=context,
               domain_id=domain_id)
    try:
        node = SummaryNode(context=context)
        assert realtime_options(node.params) == RealtimeOptions((cpu,), True, 0)
        # A runtime change is validated the same way and refused with the reason.
        result = node.set_parameters([Parameter('cpu', value=4095)])[0]
        assert not result.successful and 'not among the CPUs' in result.reason
        result = node.set_parameters([Parameter('helper_thread_priority', value=100)])[0]
        assert not result.successful and '100' in result.reason
        assert node.params.cpu == cpu
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
