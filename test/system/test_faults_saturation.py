"""Commands beyond the drives: the delivered torque clamps at the peak torque and the speed at
max speed, in the motor node, and its /diagnostics say ERROR with the limit."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from orthowrist_ros.model.actuators import DriveLimits
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.interface import ERROR
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.nodes.motor_node import MotorNode

pytestmark = pytest.mark.ros
LIMITS = DriveLimits.from_parameters(default_parameters().actuators)


def test_runaway_command_saturates_torque_and_speed(ros_context, spin):
    motor = MotorNode(context=ros_context, parameter_overrides=[
        # Long timeout: the commands are paced by this test, not by a clock.
        Parameter('command_timeout', value=5.0), Parameter('diagnostics_rate', value=0.1),
        # The envelope lets the runaway's rate rise in 0.2 ms: this is the drive's own clamp.
        Parameter('envelope.max_acceleration', value=1.0e5)])
    peer = Node('commander', context=ros_context)
    pub = peer.create_publisher(JointState, 'torque_commands', COMMAND_QOS)
    states, diags = [], []
    peer.create_subscription(JointState, 'joint_states', states.append, COMMAND_QOS)
    peer.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)
    executor = make_executor(ros_context)
    executor.add_node(motor)
    executor.add_node(peer)
    try:
        motor.trigger_configure()
        motor.trigger_activate()
        assert spin(executor, lambda: pub.get_subscription_count() > 0, 10.0)
        t0 = peer.get_clock().now().nanoseconds
        rate, ramp = 20.0, 0.99e5  # rad/s: 2.4 times the 8.51 rad/s max joint speed
        q0, q2 = motor.sim.position
        sent = 0
        # A runaway from where the wrist rests (the first command there, at rest, so there is
        # nothing to take up): the rate ramps to 20 rad/s in 0.2 ms; the first 2 ms every
        # 0.1 ms with a 200 N m feed-forward (the joint states sample the clamp before the
        # speed limiter takes over at ~7 rad/s), then one command per ms for 58 ms.
        offsets = [k * 100_000 for k in range(21)] + [2_000_000 + k * 1_000_000
                                                      for k in range(1, 59)]
        for dt in offsets:
            s = dt * 1e-9
            t_top = rate / ramp  # [s] at the top rate
            w = min(rate, ramp * s)
            q = q0 + (0.5 * ramp * s * s if s <= t_top
                      else 0.5 * rate * t_top + rate * (s - t_top))
            msg = JointState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + dt, 1_000_000_000)
            msg.name = ['actuator_1', 'actuator_2']
            msg.position, msg.velocity = [q, q2], [w, 0.0]
            msg.effort = [200.0 if 0 < dt <= 2_000_000 else 0.0, 0.0]
            pub.publish(msg)
            sent += 1
            assert spin(executor, lambda: motor.received == sent, 5.0), (dt, motor.received)
        assert spin(executor, lambda: len(states) >= sent, 5.0)
        motor.diagnostics.publish()
        assert spin(executor, lambda: any(
            s.name == 'motor_node: actuator_1 speed' for a in diags for s in a.status), 5.0)

        effort = [s.effort[0] for s in states]
        speed = [s.velocity[0] for s in states]
        print(f'actuator_1: peak delivered torque {max(map(abs, effort)):.3f} N m (limit '
              f'{LIMITS.max_torque}), peak speed {max(map(abs, speed)):.4f} rad/s (limit '
              f'{LIMITS.max_speed:.4f}), substeps saturated {motor.torque_saturated}, speed '
              f'limited {motor.speed_limited}')
        # Clamped at the drive: never beyond the peak torque, and at it while accelerating.
        assert max(map(abs, effort)) == pytest.approx(LIMITS.max_torque, rel=1e-12)
        assert motor.torque_saturated[0] > 0
        # The speed limiter holds the joint at max speed (a little over while it engages).
        assert max(speed) == pytest.approx(LIMITS.max_speed, rel=0.02)
        assert speed[-1] == pytest.approx(LIMITS.max_speed, rel=0.01)
        assert motor.speed_limited[0] > 0

        def reports(name):
            return [{kv.key: kv.value for kv in s.values}
                    | {'level': level_of(s), 'message': s.message}
                    for a in diags for s in a.status if s.name == name]
        torque = [r for r in reports('motor_node: actuator_1 torque') if r['level'] == ERROR]
        speed_reports = [r for r in reports('motor_node: actuator_1 speed')
                         if r['level'] == ERROR]
        assert torque and speed_reports
        t, s = torque[-1], speed_reports[-1]
        assert float(t['limit']) == LIMITS.max_torque
        assert float(t['value']) == pytest.approx(LIMITS.max_torque, rel=1e-5)
        assert int(t['saturated_substeps']) > 0
        assert f'{LIMITS.max_torque:.4g} N m' in t['message']
        assert float(s['limit']) == pytest.approx(LIMITS.max_speed, rel=1e-5)
        assert int(s['speed_limited_substeps']) > 0
        assert float(s['margin']) > -0.02 * LIMITS.max_speed
    finally:
        executor.remove_node(motor)
        executor.remove_node(peer)
        motor.destroy_node()
        peer.destroy_node()
