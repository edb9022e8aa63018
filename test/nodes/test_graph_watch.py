"""The graph's statuses: a second node of one full name, several sources of a command topic,
and status names and hardware_id that carry the node's full name (issue 20, 3 and 12)."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from orthowrist_ros.interface import ERROR, OK
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.nodes.motor_node import MotorNode
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor

pytestmark = pytest.mark.ros


def _statuses(ros_context, spin, nodes, want, timeout=10.0):
    # The last status of each name from /diagnostics once `want(by_name)` holds (or timeout).
    peer = Node('graph_peer', context=ros_context)
    got = {}

    def take(msg):
        for s in msg.status:
            got[s.name] = s
    peer.create_subscription(DiagnosticArray, '/diagnostics', take, 50)
    executor = make_executor(ros_context)
    for node in [peer, *nodes]:
        executor.add_node(node)
    try:
        spin(executor, lambda: want(got), timeout=timeout)
    finally:
        executor.shutdown()
        peer.destroy_node()
    return got


def test_a_second_node_of_the_same_full_name_is_reported(ros_context, spin):
    first = IkNode(context=ros_context)
    second = IkNode(context=ros_context)
    other = IkNode(context=ros_context, namespace='left')
    try:
        got = _statuses(ros_context, spin, [first, second, other],
                        lambda g: 'ik_node: name' in g and level_of(g['ik_node: name']) == ERROR
                        and 'left/ik_node: name' in g)
        s = got['ik_node: name']
        assert level_of(s) == ERROR and 'other node(s) named /ik_node' in s.message
        assert dict((v.key, v.value) for v in s.values)['nodes_of_this_name'] == '2'
        assert s.hardware_id == '/ik_node'
        # The namespaced one is alone under its name, its statuses named by its full name.
        assert level_of(got['left/ik_node: name']) == OK
        assert got['left/ik_node: tool_setpoint input'].hardware_id == '/left/ik_node'
    finally:
        for node in (first, second, other):
            node.destroy_node()


def test_a_second_publisher_of_torque_commands_is_named(ros_context, spin):
    motor = MotorNode(context=ros_context)
    assert motor.trigger_configure() is not None
    one = Node('dynamics_node', context=ros_context)
    rogue = Node('rogue', context=ros_context)
    one.create_publisher(JointState, 'torque_commands', COMMAND_QOS)
    try:
        got = _statuses(ros_context, spin, [motor, one], lambda g: 'motor_node: sources' in g
                        and '1' == dict((v.key, v.value) for v in g['motor_node: sources']
                                        .values).get('publishers./torque_commands'))
        assert level_of(got['motor_node: sources']) == OK
        rogue.create_publisher(JointState, 'torque_commands', COMMAND_QOS)
        got = _statuses(ros_context, spin, [motor, one, rogue],
                        lambda g: 'motor_node: sources' in g
                        and level_of(g['motor_node: sources']) == ERROR)
        s = got['motor_node: sources']
        assert level_of(s) == ERROR
        assert '/torque_commands has 2 publishers: /dynamics_node (1), /rogue (1)' in s.message
        assert s.name == 'motor_node: sources' and s.hardware_id == '/motor_node'
    finally:
        for node in (motor, one, rogue):
            node.destroy_node()
