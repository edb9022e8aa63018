"""The direct chain's feedback hop with a second joint_states publisher on the topic.

wrist_bringup's direct chain (bringup.Suite) holding, no set-point streamed: motor_node's own
timer states reach trajectory_node handed on. A publisher of another participant appears on
joint_states: the link subscribes, takes each of its messages once (from_topic), and drops
this process's copies of the motor's states (echoes), none of them taken twice.
"""

import pytest
import rclpy
from rclpy.context import Context
from sensor_msgs.msg import JointState

from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.wire.codec import joint_state_bytes

pytestmark = pytest.mark.ros
SENT = 20  # joint_states the outsider publishes
STAMP = (7, 123)  # theirs: no motor state of this test carries it


def test_a_second_joint_states_publisher_is_taken_and_only_own_echoes_dropped(
        ros_context, domain_id, spin):
    from orthowrist_ros.bringup.wrist_bringup import Suite
    suite = Suite(ros_context, {}, record=False, chain='direct', visualization=False,
                  summary=False)
    feedback = suite.links[3]
    assert feedback.topic == '/joint_states' and feedback.consumer is suite.trajectory
    executor = make_executor(ros_context)
    for node in suite.nodes:
        executor.add_node(node)
    other = Context()
    rclpy.init(context=other, domain_id=domain_id)
    outsider = rclpy.create_node('outsider', context=other)
    pub = outsider.create_publisher(JointState, 'joint_states', COMMAND_QOS)
    taken = []
    follow = suite.trajectory.follow
    take = follow.take_measured
    follow.take_measured = lambda state, now: (taken.append(state.stamp), take(state, now))
    try:
        # Holding, uncommanded: the motor's timer states, handed on.
        assert spin(executor, lambda: feedback.handed >= 5, 10.0)
        assert not feedback.subscribed and feedback.from_topic == 0
        assert spin(executor, lambda: feedback.subscribed, 10.0)
        assert spin(executor, lambda: pub.get_subscription_count() >= 1, 10.0)
        handed = feedback.handed
        assert spin(executor, lambda: feedback.echoes >= 5, 10.0)  # its copies come, dropped
        data = joint_state_bytes(STAMP, (0.1, -0.1, 0.0, 0.0), (0.0,) * 4, (0.0,) * 4)
        for _ in range(SENT):
            pub.publish(data)
        assert spin(executor, lambda: feedback.from_topic == SENT, 10.0)
        spin(executor, lambda: False, 0.3)
        # Every one of theirs taken once; nothing of this process's taken from the topic.
        assert feedback.from_topic == SENT and taken.count(STAMP) == SENT
        assert feedback.handed > handed
        own = [s for s in taken if s != STAMP]
        assert len(own) == len(set(own)) == feedback.handed  # each of the motor's once
    finally:
        follow.take_measured = take
        executor.shutdown(timeout_sec=1.0)
        outsider.destroy_node()
        rclpy.shutdown(context=other)
        suite.destroy()
