"""trajectory_node `trajectory: excitation`: the identification's Fourier excitation, planned."""

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from orthowrist_ros.model.excitation import ExcitationTrajectory
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode
from orthowrist_ros.runtime.spin import make_executor

pytestmark = pytest.mark.ros


def test_the_excitation_passes_the_preflight_and_starts(ros_context, spin):
    node = TrajectoryNode(context=ros_context,
                          parameter_overrides=[Parameter('trajectory', value='excitation')])
    peer = Node('peer', context=ros_context)
    executor = make_executor(ros_context)
    executor.add_node(node)
    executor.add_node(peer)
    try:
        client = peer.create_client(Trigger, '/trajectory_node/start')
        assert spin(executor, client.service_is_ready, 5.0)
        future = client.call_async(Trigger.Request())
        assert spin(executor, future.done, 30.0)
        reply = future.result()
        assert reply.success, reply.message
        # The plan is the excitation (from home, so without an approach) through its end.
        ref = ExcitationTrajectory()
        assert node.plan.duration == pytest.approx(ref.duration)
        for t in (0.5, 7.3, 20.0):
            assert np.allclose(node.plan.sample_point(t)[0], ref.sample_point(t)[0])
    finally:
        node.destroy_node()
        peer.destroy_node()
