"""motor_node: lifecycle, following commands, holding, controlled stop on command timeout."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from helpers import latest_status
from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model.watchdog import CommandWatchdog
from orthowrist_ros.interface import ERROR, STALE
from orthowrist_ros.runtime.diagnostics import level_of
from builders import stamp_seconds
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.drive_modes import FOLLOWING, HOLDING, STOPPED
from orthowrist_ros.nodes.motor_node import MotorNode

pytestmark = pytest.mark.ros
POINT = PointDynamics(dyn.WristModel.from_parameters())


def _reference(t, amp=0.25, freq=1.0):
    w = 2.0 * math.pi * freq
    q = (amp * math.sin(w * t), -0.6 * amp * math.sin(w * t))
    qd = (amp * w * math.cos(w * t), -0.6 * amp * w * math.cos(w * t))
    qdd = (-amp * w * w * math.sin(w * t), 0.6 * amp * w * w * math.sin(w * t))
    return q, qd, qdd


class _Harness:
    def __init__(self, ros_context, **overrides):
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.motor = MotorNode(context=ros_context, parameter_overrides=params)
        self.peer = Node('peer', context=ros_context)
        self.pub = self.peer.create_publisher(JointState, 'torque_commands', COMMAND_QOS)
        self.states, self.diagnostics, self.sent = [], [], {}
        self.peer.create_subscription(JointState, 'joint_states', self.states.append,
                                      COMMAND_QOS)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics',
                                      self.diagnostics.append, 10)
        self.executor = make_executor(ros_context)
        self.executor.add_node(self.motor)
        self.executor.add_node(self.peer)
        self.t0 = None
        self.sending = False
        self.peer.create_timer(0.001, self._send)

    def _send(self):
        if not self.sending:
            return
        now = self.peer.get_clock().now()
        t = now.nanoseconds * 1e-9
        if self.t0 is None:
            self.t0 = t
        q, qd, qdd = _reference(t - self.t0)
        msg = JointState()
        msg.header.stamp = now.to_msg()
        msg.name = ['actuator_1', 'actuator_2']
        msg.position, msg.velocity = q, qd
        msg.effort = POINT.inverse(*q, *qd, *qdd)
        self.sent[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = q
        self.pub.publish(msg)

    def latest(self, name):
        return latest_status(self.diagnostics, name)


def test_commands_refused_until_active(ros_context, spin):
    h = _Harness(ros_context, command_timeout=0.5)  # (see the next test)
    h.sending = True
    spin(h.executor, lambda: False, 0.1)
    assert h.motor.received == 0 and h.states == []
    h.motor.trigger_configure()
    spin(h.executor, lambda: False, 0.05)
    assert h.motor.received == 0 and h.states == []
    h.motor.trigger_activate()
    assert spin(h.executor, lambda: h.motor.received > 20, 5.0)
    h.motor.trigger_deactivate()
    n = h.motor.received
    spin(h.executor, lambda: False, 0.05)
    assert h.motor.received == n


def test_holds_at_rest_then_follows_commands_by_stamp(ros_context, spin):
    # A long timeout: this test follows commands by stamp; a stall of the test's own 1 ms
    # publisher (52 ms seen on a loaded VM) must not read as a gap that stops the drives.
    h = _Harness(ros_context, initial_position=[0.3, -0.2], command_timeout=0.5)
    h.motor.trigger_configure()
    h.motor.trigger_activate()
    assert spin(h.executor, lambda: len(h.states) > 100, 5.0)
    assert h.motor.mode == HOLDING
    last = h.states[-1]
    # Gravity feed-forward in the hold: the wrist stays where it was configured.
    assert np.allclose(last.position[:2], [0.3, -0.2], atol=1e-4)
    assert list(last.name) == ['actuator_1', 'actuator_2', 'passive_3', 'passive_4']
    h.states.clear()
    h.sending = True
    assert spin(h.executor, lambda: len(h.states) > 1000, 10.0)
    assert h.motor.mode == FOLLOWING and h.motor.modes.takeups == 1
    pairs = [(h.sent[(s.header.stamp.sec, s.header.stamp.nanosec)], s.position[:2])
             for s in h.states if (s.header.stamp.sec, s.header.stamp.nanosec) in h.sent]
    assert len(pairs) > 900  # joint_states carry the command stamps
    # The start blends from the held pose onto the sine (jerk-limited, ~0.45 s): skip it.
    err = np.array([np.subtract(a, b) for a, b in pairs[600:]])
    assert np.sqrt(np.mean(err ** 2)) < 2e-3
    assert max(abs(s.velocity[0]) for s in h.states) > 1.0  # it really moved


def test_command_timeout_brings_a_controlled_stop(ros_context, spin):
    h = _Harness(ros_context, command_timeout=0.05, diagnostics_rate=20.0,
                 stop_acceleration=15.0, stop_jerk=300.0)
    h.motor.trigger_configure()
    h.motor.trigger_activate()
    h.sending = True
    # Cut the commands while the first actuator moves fast (near the sine's zero crossing).
    assert spin(h.executor, lambda: h.t0 is not None and len(h.states) > 400
                and abs(h.states[-1].velocity[0]) > 1.2, 10.0)
    h.sending = False
    assert spin(h.executor, lambda: h.motor.mode == STOPPED, 5.0)
    assert h.motor.stops == 1
    spin(h.executor, lambda: False, 0.2)
    after = [s for s in h.states if s.header.stamp.sec * 1e9 + s.header.stamp.nanosec
             > max(k[0] * 1e9 + k[1] for k in h.sent)]
    t = np.array([stamp_seconds(s.header.stamp) for s in after])
    v = np.array([s.velocity[:2] for s in after])
    effort = np.array([s.effort[:2] for s in after])
    assert np.abs(v[-1]).max() < 1e-2  # at rest
    # Braking within the stop limit (or the 9.9 rad/s^2 of the motion it brakes from, ruckig
    # starts from the current acceleration), the servo tracking adding a little.
    # States are stamped on the node clock while the simulation advances in 0.2 ms substeps,
    # so difference over at least 5 ms to keep that quantisation out of the acceleration.
    later = np.searchsorted(t, t + 5e-3)
    ok = later < len(t)
    acc = (v[later[ok]] - v[ok]) / (t[later[ok]] - t[ok])[:, None]
    assert ok.sum() > 10
    assert np.abs(acc).max() < 1.3 * 15.0
    assert np.abs(effort).max() < 74.0
    assert h.motor.torque_saturated == [0, 0]
    assert spin(h.executor, lambda: h.latest('motor_node: state') is not None
                and level_of(h.latest('motor_node: state')) == ERROR, 5.0)
    assert level_of(h.latest('motor_node: torque_commands input')) == STALE


def test_silence_counts_afresh_after_a_stall_of_this_process_once_per_command():
    # The command-timeout clock, checked at chosen node times (s): a check over half a
    # timeout after the previous one means this process stalled, and the commands get a
    # fresh timeout from its end, but only once per command, so a process late at every
    # check still stops.
    watchdog = CommandWatchdog(0.05)
    assert watchdog.silence(9.975) == math.inf  # before the first command
    assert watchdog.silence(9.99) == math.inf
    watchdog.received(10.0)
    assert watchdog.silence(10.0) == 0.0  # the watchdog ran just before
    assert watchdog.silence(10.02) == pytest.approx(0.02)  # on time (checks every 12.5 ms
    assert watchdog.silence(10.04) == pytest.approx(0.04)  # at most 25 ms): from 10.0
    assert watchdog.silence(10.2) == 0.0  # a 0.16 s stall: listening since 10.2
    assert watchdog.silence(10.3) == pytest.approx(0.1)  # late again: not afresh twice
    watchdog.received(10.31)  # a command: a later stall may count afresh again
    assert watchdog.silence(10.5) == 0.0
    assert watchdog.silence(10.51) == pytest.approx(0.01)
    assert watchdog.silence(10.57) == pytest.approx(0.07)  # > timeout: the stop is due
    assert watchdog.expired(10.58)


def test_drive_state_says_each_mode_and_a_late_subscriber_gets_the_last(ros_context, spin):
    # The upstream nodes refuse starts and goals on it: one message per change (mode,
    # lifecycle state, safe-stop reason), reliable and transient local.
    from diagnostic_msgs.msg import DiagnosticStatus
    from orthowrist_ros.interface import DRIVE_STATE
    from orthowrist_ros.runtime.spin import DRIVE_STATE_QOS

    def modes(msgs):
        return [({kv.key: kv.value for kv in m.values}['mode'],
                 {kv.key: kv.value for kv in m.values}['reason']) for m in msgs]

    h = _Harness(ros_context)
    early = []
    h.peer.create_subscription(DiagnosticStatus, DRIVE_STATE, early.append, DRIVE_STATE_QOS)
    assert spin(h.executor, lambda: modes(early) == [('unconfigured', '')], 5.0)
    assert early[0].name == '/motor_node: state' and level_of(early[0]) == 0
    # Depth 1: a state is the last one; each transition is taken before the next.
    h.motor.trigger_configure()
    assert spin(h.executor, lambda: modes(early)[-1:] == [('inactive', '')], 5.0)
    h.motor.trigger_activate()
    assert spin(h.executor, lambda: modes(early)[-1:] == [('holding', '')], 5.0)
    h.sending = True
    assert spin(h.executor, lambda: modes(early)[-1:] == [('following', '')], 5.0)
    h.motor.trip('a test fault')
    assert spin(h.executor, lambda: modes(early)[-1:] == [('safe_stop', 'a test fault')], 5.0)
    assert level_of(early[-1]) == ERROR
    # A first command away from where the wrist rests is taken up by a blend (rejoining).
    assert [m for m in modes(early) if m != ('rejoining', '')] == [
        ('unconfigured', ''), ('inactive', ''), ('holding', ''), ('following', ''),
        ('safe_stop', 'a test fault')]
    late_node = Node('late', context=ros_context)
    late = []
    late_node.create_subscription(DiagnosticStatus, DRIVE_STATE, late.append, DRIVE_STATE_QOS)
    h.executor.add_node(late_node)
    try:
        assert spin(h.executor, lambda: late, 5.0)
        spin(h.executor, lambda: False, 0.1)
        assert modes(late) == [('safe_stop', 'a test fault')]  # the last only
        h.sending = False
        # The reason stays while the latch does (activate, reset or configure clear it).
        for trigger, mode in ((h.motor.trigger_deactivate, 'inactive'),
                              (h.motor.trigger_cleanup, 'unconfigured'),
                              (h.motor.trigger_shutdown, 'finalized')):
            trigger()
            assert spin(h.executor,
                        lambda: modes(late)[-1:] == [(mode, 'a test fault')], 5.0), mode
        assert [mode for mode, _ in modes(late)] == ['safe_stop', 'inactive', 'unconfigured',
                                                     'finalized']
    finally:
        late_node.destroy_node()


def test_unstable_servo_gains_are_refused_at_start_and_on_a_change(ros_context):
    # kp 1e5 N m/rad at 1 kHz with Heun chattered at the peak torque (issue 20, finding 4):
    # inside the declared range, outside the integrator's stable region.
    from rclpy.exceptions import InvalidParameterValueException

    with pytest.raises(InvalidParameterValueException, match='kp 100000 N m/rad with kd 5 '
                       r'N m s/rad is unstable for the Heun \(rk2\) step 1 ms.*kp at most'):
        MotorNode(context=ros_context, parameter_overrides=[Parameter('kp', value=1.0e5)])
    motor = MotorNode(context=ros_context, parameter_overrides=[
        Parameter('integrator', value='rk4'), Parameter('kp', value=30000.0)])
    try:
        result = motor.set_parameters([Parameter('kp', value=1.0e5)])[0]
        assert not result.successful and 'RK4 (rk4)' in result.reason
        # RK4's region holds kp 30000 at 1 ms, Heun's does not: the step changes under them.
        result = motor.set_parameters([Parameter('integrator', value='rk2')])[0]
        assert not result.successful and 'kp 30000 N m/rad' in result.reason
        assert 'Heun (rk2)' in result.reason
        assert (motor.params.kp, motor.params.integrator) == (30000.0, 'rk4')
        assert motor.set_parameters([Parameter('internal_rate', value=4000.0)])[0].successful
        assert motor.set_parameters([Parameter('integrator', value='rk2')])[0].successful
    finally:
        motor.destroy_node()


def test_an_inertia_change_that_makes_the_gains_unstable_is_refused(ros_context):
    # A heavy actuator admits a stiffer servo; going back to the light one must not keep it.
    motor = MotorNode(context=ros_context, parameter_overrides=[
        Parameter('actuators.inertia_at_joint', value=0.05), Parameter('kp', value=25000.0)])
    try:
        result = motor.set_parameters([Parameter('actuators.inertia_at_joint',
                                                 value=0.00262)])[0]
        assert not result.successful
        assert 'kp 25000 N m/rad' in result.reason
        assert 'actuators.inertia_at_joint' in result.reason
        assert motor.params.actuators.inertia_at_joint == 0.05
    finally:
        motor.destroy_node()
