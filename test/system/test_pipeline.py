"""The whole pipeline in one executor: Traj II tracked by the simulated drives; feed-forward."""

import math

import pytest
from rclpy.parameter import Parameter

from orthowrist_ros.bringup.wrist_bringup import format_summary, Suite
from orthowrist_ros.runtime.spin import make_executor
from orthowrist_ros.model.setpoint_stream import HOLDING

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _run(ros_context, spin, feed_forward):
    overrides = {
        'trajectory_node': [Parameter('trajectory', value='two'),
                            Parameter('radius', value=0.15),
                            Parameter('gamma', value=math.radians(45.0)),
                            Parameter('revolutions', value=1.0),
                            Parameter('autostart', value=True)],
        'motor_node': [Parameter('feed_forward', value=feed_forward)],
    }
    suite = Suite(context=ros_context, overrides=overrides, record=False)
    try:
        executor = make_executor(ros_context)
        for node in suite.nodes:
            executor.add_node(node)
        assert suite.trajectory.state != 'idle', suite.trajectory.preflight_error
        assert spin(executor, lambda: suite.trajectory.state == HOLDING, 30.0)
        # The source stops (its timer): then every set-point sent is answered, however loaded
        # the machine (the counts compare exactly).
        suite.trajectory._timer.cancel()
        counts = suite.summary_node.counts
        spin(executor, lambda: counts['tool_setpoint'] == counts['joint_commands']
             == counts['torque_commands'], 5.0)
        spin(executor, lambda: False, 0.05)
        summary = suite.summary()
        print(format_summary(summary))
        return summary
    finally:
        suite.destroy()


def test_traj_two_tracked_and_feed_forward_matters(ros_context, spin):
    s = _run(ros_context, spin, True)
    n = s['messages']
    # Every stage answered (set-points cover the approach, the ramps and one revolution).
    assert n['tool_setpoint'] > 1500
    assert n['tool_setpoint'] == n['joint_commands'] == n['torque_commands']
    assert s['tracking_pairs'] > 0.95 * n['torque_commands']
    # The commanded motion is Traj II's: peak actuator rate (V/R) tan(g) = 6.67 rad/s.
    assert s['peak_commanded_rate_rad_s']['actuator_1'] == pytest.approx(6.667, rel=2e-3)
    assert s['peak_measured_rate_rad_s']['actuator_1'] == pytest.approx(6.667, rel=2e-2)
    assert max(s['tracking_rms_rad'].values()) < 1e-4  # within 0.1 mrad
    assert s['motor_saturated_substeps']['torque'] == {'actuator_1': 0, 'actuator_2': 0}
    # The same run without the feed-forward torque, at the same (default) gains.
    off = _run(ros_context, spin, False)
    for joint in ('actuator_1', 'actuator_2'):
        e_off, e_on = off['tracking_rms_rad'][joint], s['tracking_rms_rad'][joint]
        print(f'{joint}: RMS tracking error {e_on * 1e3:.4f} mrad with feed-forward, '
              f'{e_off * 1e3:.4f} mrad without ({e_off / e_on:.1f}x)')
        assert e_off > 5.0 * e_on
