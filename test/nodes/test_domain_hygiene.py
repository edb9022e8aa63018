"""A test's nodes leave its ROS domain once collected (conftest.py's domain_id teardown).

rclpy's Context.shutdown keeps the DDS participant while the context and its nodes are
referenced, and nodes hold reference cycles: without a collection a later test leasing the
domain saw the earlier test's /motor_node and its transient-local drive_state.
"""

import gc
import time

import pytest

from helpers import lease_domain_id

pytestmark = pytest.mark.ros


def _names(domain: int):
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        probe = rclpy.create_node('hygiene_probe', context=context)
        deadline = time.monotonic() + 3.0
        names = set()
        while time.monotonic() < deadline:  # discovery of what is there, bounded
            names = {n for n, _ in probe.get_node_names_and_namespaces()}
            if 'motor_node' in names:
                break
            time.sleep(0.1)
        probe.destroy_node()
        return names
    finally:
        rclpy.shutdown(context=context)


def test_a_destroyed_node_leaves_the_domain_once_collected():
    import rclpy
    from rclpy.context import Context

    from orthowrist_ros.nodes.motor_node import MotorNode

    domain, release = lease_domain_id()
    try:
        context = Context()
        rclpy.init(context=context, domain_id=domain)
        motor = MotorNode(context=context)
        motor.destroy_node()
        rclpy.shutdown(context=context)
        assert 'motor_node' in _names(domain)  # destroyed and shut down, still there
        del motor, context
        gc.collect()
        assert 'motor_node' not in _names(domain)
    finally:
        gc.collect()
        release()
