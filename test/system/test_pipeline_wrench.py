"""A machining load on the whole pipeline: it acts on the simulated wrist, the feed-forward
compensates it, and without that compensation the drives track visibly worse."""

import math

import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from orthowrist_ros.bringup.wrist_bringup import Suite
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.setpoint_stream import HOLDING

pytestmark = [pytest.mark.ros, pytest.mark.slow]

FORCE = (20.0, 0.0, 40.0)  # [N] at the tool tip, wrist_base


def _run(ros_context, spin, dynamics_sees_wrench: bool):
    overrides = {
        'trajectory_node': [Parameter('trajectory', value='two'),
                            Parameter('radius', value=0.15),
                            Parameter('gamma', value=math.radians(45.0)),
                            Parameter('revolutions', value=1.0),
                            Parameter('autostart', value=False)],
        # A zero force bound makes dynamics_node refuse every wrench: no compensation.
        'dynamics_node': [] if dynamics_sees_wrench else [
            Parameter('max_tool_force', value=0.0)],
    }
    suite = Suite(context=ros_context, overrides=overrides, record=False)
    load = Node('machining_load', context=ros_context)
    pub = load.create_publisher(WrenchStamped, 'tool_wrench', COMMAND_QOS)
    msg = WrenchStamped()
    msg.header.frame_id = 'wrist_base'
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = FORCE
    load.create_timer(0.01, lambda: pub.publish(msg))
    try:
        executor = make_executor(ros_context)
        for node in suite.nodes + [load]:
            executor.add_node(node)
        # The load is on before the motion starts, in both the plant and (maybe) the model.
        model_sees = (lambda: suite.dynamics.wrench.value is not None) if dynamics_sees_wrench \
            else (lambda: suite.dynamics.wrench.monitor.rejected_by)
        assert spin(executor, lambda: suite.motor.wrench.value is not None and model_sees(), 5.0)
        assert suite.trajectory.start()[0]
        assert spin(executor, lambda: suite.trajectory.state == HOLDING, 30.0)
        spin(executor, lambda: False, 0.05)
        refused = suite.dynamics.wrench.monitor.rejected_by
        return suite.summary(), refused
    finally:
        suite.destroy()
        load.destroy_node()


def test_machining_load_acts_on_the_plant_and_the_feed_forward_compensates_it(
        ros_context, spin):
    on, refused_on = _run(ros_context, spin, True)
    off, refused_off = _run(ros_context, spin, False)
    assert not refused_on and refused_off  # the second run's model never saw the load
    for joint in ('actuator_1', 'actuator_2'):
        e_on, e_off = on['tracking_rms_rad'][joint], off['tracking_rms_rad'][joint]
        print(f'{joint}: RMS tracking error under a {FORCE} N load: {e_on * 1e3:.4f} mrad '
              f'compensated, {e_off * 1e3:.4f} mrad not ({e_off / e_on:.1f}x)')
        assert e_on < 1e-3  # within 1 mrad under a load of ~6 N m at the joints
        assert e_off > 5.0 * e_on
    # The delivered torque carries the load: well above the unloaded ~2 N m.
    assert max(on['peak_delivered_torque_Nm'].values()) > 4.0
