"""NodeBase.clock_ns: the node clock as get_clock().now() reads it, with and without sim time.

clock_ns reads the system clock itself while the ROS time override is off; these tests hold
it against rclpy's own read, across use_sim_time switched on and off at runtime.
"""

import pytest
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg

from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.runtime.spin import make_executor

pytestmark = pytest.mark.ros


def _bracketed(node) -> tuple:
    # (rclpy before, clock_ns, rclpy after): on one clock, before <= clock_ns <= after.
    before = node.get_clock().now().nanoseconds
    mine = node.clock_ns()
    after = node.get_clock().now().nanoseconds
    return before, mine, after


def test_clock_ns_is_the_node_clock_without_sim_time(ros_context):
    node = IkNode(context=ros_context)
    try:
        for _ in range(200):
            before, mine, after = _bracketed(node)
            assert before <= mine <= after
        assert node.clock_seconds() == pytest.approx(node.get_clock().now().nanoseconds * 1e-9,
                                                     abs=0.05)
    finally:
        node.destroy_node()


def test_clock_ns_follows_the_override_of_sim_time_and_leaves_it(ros_context):
    node = IkNode(context=ros_context)
    try:
        node.set_parameters([Parameter('use_sim_time', value=True)])
        clock = node.get_clock()
        assert clock.ros_time_is_active
        # Sim time before any /clock message reads zero; then exactly the override set.
        assert node.clock_ns() == clock.now().nanoseconds == 0
        for ns in (1, 5_000_000_123, 2**62):
            clock.set_ros_time_override(Time(nanoseconds=ns, clock_type=clock.clock_type))
            assert node.clock_ns() == ns == clock.now().nanoseconds
            assert node.clock_seconds() == ns * 1e-9
        node.set_parameters([Parameter('use_sim_time', value=False)])
        assert not clock.ros_time_is_active
        before, mine, after = _bracketed(node)
        assert before <= mine <= after and 10**18 < mine < 2**62  # the system clock again
    finally:
        node.destroy_node()


@pytest.mark.parametrize('clock_type', [ClockType.STEADY_TIME, ClockType.SYSTEM_TIME],
                         ids=['steady', 'system'])
def test_clock_ns_reads_a_replaced_clock_of_another_type(ros_context, clock_type):
    # rcl has no ROS time override to query on a steady or system clock (it raises): such a
    # clock is read as get_clock().now() reads it.
    node = IkNode(context=ros_context)
    try:
        node._clock = Clock(clock_type=clock_type)
        for _ in range(50):
            before, mine, after = _bracketed(node)
            assert before <= mine <= after
    finally:
        node.destroy_node()


def test_clock_ns_follows_a_peers_clock_topic_across_use_sim_time_off_and_on(ros_context, spin):
    node = IkNode(context=ros_context)
    peer = Node('clock_publisher', context=ros_context)
    executor = make_executor(ros_context)
    try:
        pub = peer.create_publisher(ClockMsg, '/clock', 10)
        executor.add_node(node)
        executor.add_node(peer)
        node.set_parameters([Parameter('use_sim_time', value=True)])

        def published(sec: int) -> bool:
            msg = ClockMsg()
            msg.clock.sec, msg.clock.nanosec = sec, 456
            ns = sec * 10**9 + 456
            return spin(executor, lambda: pub.publish(msg) or node.clock_ns() == ns,
                        timeout=10.0)

        assert published(123) and node.get_clock().now().nanoseconds == 123_000_000_456
        node.set_parameters([Parameter('use_sim_time', value=False)])
        before, mine, after = _bracketed(node)
        assert before <= mine <= after and mine > 10**18
        # On again: the last /clock time until the next message, as rclpy reads it.
        node.set_parameters([Parameter('use_sim_time', value=True)])
        assert node.clock_ns() == node.get_clock().now().nanoseconds == 123_000_000_456
        assert published(200) and node.get_clock().now().nanoseconds == 200_000_000_456
    finally:
        executor.shutdown()
        peer.destroy_node()
        node.destroy_node()
