"""runtime/raw_publish.py: a raw send delivers what publish does, and keeps its rules."""

import pytest
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from orthowrist_ros.runtime.raw_publish import raw_sender
from orthowrist_ros.runtime.spin import make_executor


def _message(i: int) -> bytes:
    return serialize_message(JointState(name=['actuator_1'], position=[float(i)]))


def _reader(node, got):
    return node.create_subscription(JointState, 'states', got.append, 10, raw=True)


def test_a_raw_send_arrives_as_the_bytes_published(ros_context, spin):
    node = Node('raw_sender_test', context=ros_context)
    got = []
    _reader(node, got)
    publisher = node.create_publisher(JointState, 'states', 10)
    send = raw_sender(publisher)
    ex = make_executor(ros_context)
    ex.add_node(node)
    try:
        assert spin(ex, lambda: publisher.get_subscription_count() == 1, 10.0)
        sent = [_message(i) for i in range(5)]
        for data in sent:
            send(data)
        assert spin(ex, lambda: len(got) == 5, 10.0)
        assert got == sent
    finally:
        ex.shutdown()
        node.destroy_node()


def test_a_lifecycle_send_is_silent_unless_activated(ros_context, spin):
    node = LifecycleNode('raw_lifecycle_test', context=ros_context)
    got = []
    _reader(node, got)
    publisher = node.create_lifecycle_publisher(JointState, 'states', 10)
    send = raw_sender(publisher)
    ex = make_executor(ros_context)
    ex.add_node(node)
    try:
        assert spin(ex, lambda: publisher.get_subscription_count() == 1, 10.0)
        send(_message(0))  # configured, not active: dropped, as publish drops it
        node.trigger_configure()
        node.trigger_activate()
        send(_message(1))
        assert spin(ex, lambda: len(got) == 1, 10.0)
        node.trigger_deactivate()
        send(_message(2))
        node.trigger_activate()
        send(_message(3))
        assert spin(ex, lambda: len(got) == 2, 10.0)
        spin(ex, lambda: False, 0.2)  # nothing else is on the way
        assert got == [_message(1), _message(3)]
    finally:
        ex.shutdown()
        node.destroy_node()


def test_a_send_on_a_destroyed_publisher_raises_as_publish_does(ros_context):
    node = Node('raw_destroyed_test', context=ros_context)
    publisher = node.create_publisher(JointState, 'states', 10)
    send = raw_sender(publisher)
    node.destroy_publisher(publisher)
    with pytest.raises(Exception) as raw:
        send(_message(0))
    with pytest.raises(Exception) as plain:
        publisher.publish(_message(0))
    assert type(raw.value) is type(plain.value)
    node.destroy_node()
