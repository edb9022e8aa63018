"""PolledSubscription: on the graph, no executor dispatch, its messages taken in one call."""

import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState

from orthowrist_ros.runtime.polled_subscription import PolledSubscription
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.wire.codec import joint_state_bytes, read_joint_state_data

pytestmark = pytest.mark.ros


def _data(k):
    return joint_state_bytes((1, k), (0.001 * k, 0.0, 0.0, 0.0), (0.0,) * 4, (0.0,) * 4)


def test_messages_wait_until_taken_oldest_first_and_none_after_destroy(ros_context, spin):
    reader = Node('reader', context=ros_context)
    writer = Node('writer', context=ros_context)
    polled = PolledSubscription(reader, JointState, 'joint_states', COMMAND_QOS)
    pub = writer.create_publisher(JointState, 'joint_states', COMMAND_QOS)
    executor = make_executor(ros_context)
    for node in (reader, writer):
        executor.add_node(node)
    try:
        # On the reader's graph entry, and not one of the node's executor entities.
        assert spin(executor, lambda: pub.get_subscription_count() == 1, 10.0)
        assert list(reader.subscriptions) == []
        assert 'joint_states' in {t.lstrip('/') for t, _ in
                                  writer.get_subscriber_names_and_types_by_node('reader', '/')}
        for k in range(30):
            pub.publish(_data(k))
        taken = []

        # The executor spins and dispatches nothing of it: the messages wait for take_all.
        def take(into, most):
            polled.take_all(into.append, most)
            return len(into)

        assert spin(executor, lambda: take(taken, 100) >= 30, 10.0)
        assert [read_joint_state_data(d)[1][1] for d in taken] == list(range(30))
        assert taken == [_data(k) for k in range(30)]
        # At most `most` a call.
        for k in range(5):
            pub.publish(_data(100 + k))
        got = []
        counts = []

        def take_two():
            counts.append(polled.take_all(got.append, 2))
            return len(got)

        assert spin(executor, lambda: take_two() >= 5, 10.0)
        assert max(counts) == 2 and got == [_data(100 + k) for k in range(5)]
        polled.destroy()
        pub.publish(_data(200))
        assert polled.take_all(got.append, 10) == 0 and len(got) == 5
        polled.destroy()  # twice: nothing
    finally:
        polled.destroy()
        reader.destroy_node()
        writer.destroy_node()
