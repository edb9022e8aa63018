"""runtime/raw_publish.py: a raw send delivers what publish does, and keeps its rules."""

from contextlib import contextmanager

import pytest
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from orthowrist_ros.runtime.raw_publish import raw_sender
from orthowrist_ros.runtime.spin import make_executor
from helpers import spin_until


def _message(i: int) -> bytes:
    return serialize_message(JointState(name=['actuator_1'], position=[float(i)]))


@contextmanager
def _wired(node, publisher_of):
    # A reader of 'states' on `node`, the publisher publisher_of(node) makes, its raw send and
    # an executor spinning the node, matched; the executor and the node gone after.
    got = []
    node.create_subscription(JointState, 'states', got.append, 10, raw=True)
    publisher = publisher_of(node)
    ex = make_executor(node.context)
    ex.add_node(node)
    try:
        assert spin_until(ex, lambda: publisher.get_subscription_count() == 1, 10.0)
        yield got, raw_sender(publisher), ex
    finally:
        ex.shutdown()
        node.destroy_node()


def test_a_raw_send_arrives_as_the_bytes_published(ros_context, spin):
    node = Node('raw_sender_test', context=ros_context)
    with _wired(node, lambda n: n.create_publisher(JointState, 'states', 10)) as (got, send, ex):
        sent = [_message(i) for i in range(5)]
        for data in sent:
            send(data)
        assert spin(ex, lambda: len(got) == 5, 10.0)
        assert got == sent


def test_a_lifecycle_send_is_silent_unless_activated(ros_context, spin):
    node = LifecycleNode('raw_lifecycle_test', context=ros_context)
    with _wired(node, lambda n: n.create_lifecycle_publisher(JointState, 'states', 10)) as (
            got, send, ex):
        send(_message(0))  # not activated: dropped, as publish drops it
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
