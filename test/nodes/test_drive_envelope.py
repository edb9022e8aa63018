"""motor_node's safety envelope: every break of issue 10 that reached the drive, and a
property test of random commands through the real node.

The callbacks are called directly with serialized commands stamped on the node's clock, so
each case is exact and needs no timing; what the node publishes is captured at its publisher.
"""

import math

import pytest
from hypothesis import given, HealthCheck, settings, strategies as st
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from orthowrist_ros.model.kinematics import actuator_tilt
from orthowrist_ros.model.references import stop_reference
from orthowrist_ros.model.simulator import CommandReference
from orthowrist_ros.wire.codec import read_joint_state_data, torque_command_bytes
from orthowrist_ros.interface import stamp_pair_nanoseconds
from orthowrist_ros.runtime.spin import make_executor
from orthowrist_ros.model.drive_modes import FOLLOWING, RESUMING, SAFE_STOP, STOPPED
from orthowrist_ros.nodes.motor_node import MotorNode

pytestmark = pytest.mark.ros


class _Drive:
    """A configured, active motor_node whose published joint_states are kept."""

    def __init__(self, ros_context, **overrides):
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.motor = MotorNode(context=ros_context, parameter_overrides=params)
        assert self.motor.trigger_configure() is not None
        self.motor.trigger_activate()
        self.states = []
        publish = self.motor._send_state

        def keep(data):
            self.states.append(read_joint_state_data(data))
            publish(data)
        self.motor._send_state = keep
        self.t = self.now()
        self.first_state = None  # index of the first command's state

    def now(self) -> float:
        return self.motor.get_clock().now().nanoseconds * 1e-9

    def send(self, t, q=(0.0, 0.0), qd=(0.0, 0.0), tau=(0.0, 0.0), nanosec=None):
        ns = int(round(t * 1e9))
        stamp = divmod(ns, 1_000_000_000)
        if nanosec is not None:
            stamp = (stamp[0], nanosec)
        before, received = len(self.states), self.motor.received
        self.motor.torque_commands_callback(torque_command_bytes(stamp, q, qd, tau))
        if self.first_state is None and self.motor.received > received and received == 0:
            self.first_state = before

    def follow(self, n=20, q=(0.0, 0.0), dt=0.001):
        # n commands at q, at rest with the gravity feed-forward, 1 ms apart, ending now.
        tau = self.motor.sim.point.inverse(q[0], q[1], 0.0, 0.0, 0.0, 0.0)
        start = self.now() - n * dt
        for k in range(n):
            self.send(start + k * dt, q, tau=tau)
        return start + (n - 1) * dt

    def rejected(self, kind):
        return self.motor.input.rejected_by.get(kind, 0)

    def assert_states_safe(self):
        # Safe, and in time order after the first command (its state may step back once).
        env = self.motor.envelope
        last = -1
        for k, (reason, stamp, pos, vel, eff) in enumerate(self.states):
            assert reason is None
            assert all(math.isfinite(x) for x in (*pos, *vel, *eff)), (pos, vel, eff)
            assert env.state_reason(pos[:2], vel[:2]) is None
            assert all(abs(x) <= env.max_torque for x in eff)
            ns = stamp_pair_nanoseconds(stamp)
            assert ns > last or k == self.first_state, 'joint_states went back in time'
            last = ns

    def close(self):
        self.motor.destroy_node()


class _Broken:
    """The model's point dynamics with a forward dynamics that fails."""

    def __init__(self, point, forward):
        self.inverse, self.forward = point.inverse, forward


@pytest.fixture
def drive(ros_context):
    d = _Drive(ros_context)
    yield d
    d.close()


def test_rejoin_from_rest_with_a_zero_offset_is_a_hold(ros_context):
    # Item 1: the drive holds on a resting command stream; a gap in the stamps (a stall)
    # stops it from rest and rejoins the same resting stream: an offset of ~1e-14 rad, on
    # which ruckig raises. Now the rejoin is a hold (or a short plan) and the node follows on.
    drive = _Drive(ros_context, initial_position=[0.0, 0.0])
    try:
        t = drive.follow(30)
        assert drive.motor.mode == FOLLOWING
        # A 90 ms gap in the stamps: more than the 50 ms timeout.
        drive.send(t + 0.09, tau=drive.motor.modes.reference.tau)
        m = drive.motor
        assert m.stops == 1 and m.resumes == 1 and m.faults == 0
        # Nothing to blend: the commands are where the wrist rests, followed at once.
        assert m.mode == FOLLOWING and not m.safe_stop.latched
        assert isinstance(m.modes.reference, CommandReference)
        drive.assert_states_safe()
    finally:
        drive.close()


def test_future_and_bad_stamps_are_refused_without_integrating(drive):
    # Item 2: a command stamped now + 1000 s made the drive integrate 1000 s in slices.
    drive.follow(5)
    sim_t = drive.motor.sim.t
    for ahead in (1000.0, 5.0):
        drive.send(drive.now() + ahead)
    sec = int(drive.now())
    drive.send(0.0, nanosec=4_000_000_000)  # nanosec of 4e9 (taken as +4 s before)
    drive.motor.torque_commands_callback(torque_command_bytes((sec, 4_000_000_000), (0, 0),
                                                              (0, 0), (0, 0)))
    drive.send(drive.now() - 30.0)  # far in the past
    assert drive.motor.sim.t == sim_t
    assert drive.motor.input.rejected == 5, drive.motor.input.rejected_by
    assert drive.motor.faults == 0 and drive.motor.mode == FOLLOWING


def test_a_changed_stamp_window_applies_to_the_next_command(drive):
    # The window is read per command from values kept per parameter change.
    last = drive.follow(5)
    drive.send(last + 0.3)  # 0.3 s ahead: beyond max_command_lead 0.1
    assert drive.rejected('stamp_window') == 1
    result = drive.motor.set_parameters([Parameter('max_command_lead', value=0.5)])
    assert result[0].successful
    received = drive.motor.received
    drive.send(last + 0.3)
    assert drive.rejected('stamp_window') == 1 and drive.motor.received == received + 1


def test_huge_rates_are_refused_and_the_stop_after_them_is_planned(drive, spin):
    # Item 3: w = 1e3 rad/s, then silence: the stop planning raised. A velocity step of
    # 11 rad/s within one command (11000 rad/s^2) was enough.
    t = drive.follow(10)
    drive.send(t + 0.001, qd=(0.0, 1e3))
    drive.send(t + 0.001, qd=(11.0, 0.0))
    drive.send(t + 0.001, q=(0.5, 0.0))  # a position step of 0.5 rad in 1 ms: 500 rad/s
    assert drive.rejected('beyond_bound') == 3, drive.motor.input.rejected_by
    executor = make_executor(drive.motor.context)
    executor.add_node(drive.motor)
    assert spin(executor, lambda: drive.motor.mode == STOPPED, 5.0), drive.motor.mode
    assert drive.motor.faults == 0 and not drive.motor.safe_stop.latched
    drive.assert_states_safe()


def test_the_stop_planner_is_bounded_for_any_reference():
    # Rates of 1e6 rad/s and accelerations of 1e9 rad/s^2 (a runaway reference): the stop
    # starts from the envelope's rate and twice the stop acceleration, and ends within 2 s.
    ref = CommandReference(0.0, (0.0, 0.0), (0.0, 1e6), (0.0, 0.0), (1e9, -1e9))
    stop = stop_reference(ref, 0.0, None, 21.3, 20.0, 400.0)
    p, v, a = stop.profile.at_time(0.0)
    assert max(abs(x) for x in v) <= 21.3 and max(abs(x) for x in a) <= 40.0
    assert stop.profile.duration < 2.0


def test_non_finite_and_outside_commands_are_refused(drive):
    # Items 4 and 5: a velocity of 1.7e308 (finite), positions outside the cone.
    t = drive.follow(5)
    drive.send(t + 0.001, qd=(1.7e308, 0.0))
    drive.send(t + 0.001, q=(0.0, 3.0))
    drive.send(t + 0.001, q=(0.0, 1.4))  # 80.2 deg tilt: beyond 75 + 2.9
    assert actuator_tilt(0.0, 1.4) > math.radians(77.9)
    drive.send(t + 0.001, tau=(1e298, 0.0))  # a feed-forward beyond the motor: clamped
    assert drive.rejected('beyond_bound') == 1 and drive.rejected('outside_workspace') == 2
    assert drive.motor.modes.reference.tau == (74.0, 0.0)
    drive.assert_states_safe()


def test_a_diverging_simulation_latches_a_safe_stop_until_reset(drive, ros_context, spin):
    # Item 4: NaN in joint_states for good, with OK diagnostics. A plant that diverges (here
    # a forward dynamics that returns NaN) now latches a safe stop at the last safe state.
    t = drive.follow(10, q=(0.2, 0.1))
    point = drive.motor.sim.point
    before = drive.motor.sim.position
    drive.motor.sim.point = _Broken(point, lambda *a: (math.nan, 0.0))
    drive.send(t + 0.001, q=(0.2, 0.1))
    assert drive.motor.mode == SAFE_STOP and 'non-finite' in drive.motor.safe_stop.reason
    # Braked at the state before the step that diverged, at rest.
    assert drive.motor.sim.position == before and drive.motor.sim.velocity == (0.0, 0.0)
    drive.send(t + 0.002, q=(0.2, 0.1))  # refused while latched
    assert drive.rejected('safe_stop') == 1
    state = [s for s in drive.motor._statuses(drive.now()) if s.name.endswith(': state')][0]
    assert state.level == b'\x02' and 'reset_safe_stop' in state.message
    # A ZeroDivisionError in a step (bodies of 1e-300 kg) is a second fault, not an exit.
    drive.motor.sim.point = _Broken(point, lambda *a: 1.0 / 0.0)
    drive.motor.timer_callback()
    drive.motor.sim.point = point
    # Reset by the service, through ROS.
    peer = Node('peer', context=ros_context)
    client = peer.create_client(Trigger, 'motor_node/reset_safe_stop')
    executor = make_executor(ros_context)
    executor.add_node(drive.motor)
    executor.add_node(peer)
    assert spin(executor, client.service_is_ready, 10.0)
    future = client.call_async(Trigger.Request())
    assert spin(executor, future.done, 10.0)
    assert future.result().success and 'non-finite' in future.result().message
    assert drive.motor.mode == STOPPED and not drive.motor.safe_stop.latched
    t = drive.follow(10, q=(0.2, 0.1))
    assert drive.motor.mode in (RESUMING, FOLLOWING) and drive.motor.faults == 0
    drive.assert_states_safe()
    peer.destroy_node()


def test_a_lifecycle_cycle_clears_the_safe_stop(drive):
    drive.motor.trip('test fault')
    assert drive.motor.mode == SAFE_STOP
    drive.motor.trigger_deactivate()
    drive.motor.trigger_activate()
    assert not drive.motor.safe_stop.latched and drive.motor.safe_stop.trips == 1


def test_invalid_lifecycle_transitions_are_answered(ros_context, spin):
    # Item 9: RCLError 'Transition is not registered' escaped the service callback.
    motor = MotorNode(context=ros_context)
    peer = Node('peer', context=ros_context)
    client = peer.create_client(ChangeState, 'motor_node/change_state')
    executor = make_executor(ros_context)
    executor.add_node(motor)
    executor.add_node(peer)
    try:
        assert spin(executor, client.service_is_ready, 10.0)
        for tid, label in ((Transition.TRANSITION_ACTIVATE, ''), (99, ''), (0, 'nosuch')):
            req = ChangeState.Request()
            req.transition.id, req.transition.label = tid, label
            future = client.call_async(req)
            assert spin(executor, future.done, 10.0), (tid, label)
            assert future.result().success is False
        req = ChangeState.Request()
        req.transition.id = Transition.TRANSITION_CONFIGURE
        future = client.call_async(req)
        assert spin(executor, future.done, 10.0) and future.result().success
    finally:
        peer.destroy_node()
        motor.destroy_node()


def test_joint_states_never_go_back_after_a_stop(drive, spin):
    # Item 10: after a controlled stop the timer's states ran ahead of resuming commands.
    drive.follow(10)
    executor = make_executor(drive.motor.context)
    executor.add_node(drive.motor)
    assert spin(executor, lambda: drive.motor.mode == STOPPED, 5.0)
    last = stamp_pair_nanoseconds(drive.states[-1][1]) * 1e-9
    drive.send(last - 0.01)  # older than the last state, newer than the last command
    assert drive.motor.unanswered == 1 and drive.motor.mode in (RESUMING, FOLLOWING)
    drive.follow(5)
    drive.assert_states_safe()


def test_rates_that_overload_the_host_are_refused(ros_context):
    # Item 8: internal_rate 100000 (20 substeps per ms at most now), tick rate 10 kHz.
    motor = MotorNode(context=ros_context)
    try:
        for name, value in (('internal_rate', 100000.0), ('rate', 10000.0)):
            result = motor.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and name in result.reason
    finally:
        motor.destroy_node()


@pytest.mark.parametrize('values', [
    {'workspace.max_tilt': 0.0},
    {'actuators.continuous_torque': 0.0, 'actuators.max_torque': 0.0},
    {'actuators.nominal_motor_speed_rpm': 0.0, 'actuators.max_motor_speed_rpm': 0.0},
])
def test_a_change_no_envelope_can_take_is_refused_over_the_service(ros_context, spin,
                                                                   values):
    # Each value in its range, but no envelope has a zero cone, torque or rate: the rebuild
    # raised in the post-set callback, out of the parameter service into the executor (the
    # spin ended) with the value set and the old envelope in force.
    drive = _Drive(ros_context)
    peer = Node('peer', context=ros_context)
    client = peer.create_client(SetParametersAtomically, 'motor_node/set_parameters_atomically')
    executor = make_executor(ros_context)
    executor.add_node(drive.motor)
    executor.add_node(peer)
    try:
        assert spin(executor, client.service_is_ready, 10.0)
        before = {name: drive.motor.params[name] for name in values}
        envelope = drive.motor.envelope
        future = client.call_async(SetParametersAtomically.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]))
        assert spin(executor, future.done, 10.0)
        result = future.result().result
        assert not result.successful and 'envelope' in result.reason
        assert {name: drive.motor.params[name] for name in values} == before
        assert drive.motor.envelope is envelope and drive.motor.faults == 0
        drive.follow(5)
        assert drive.motor.mode == FOLLOWING
    finally:
        peer.destroy_node()
        drive.close()


def test_a_silent_command_stream_is_not_reported_ok(ros_context):
    # Item 10: with command_timeout:=20 the drive waited 20 s with its state OK.
    drive = _Drive(ros_context, command_timeout=20.0)
    try:
        drive.follow(5)
        state = [s for s in drive.motor._statuses(drive.now() + 0.5)
                 if s.name.endswith(': state')][0]
        assert state.level == b'\x01' and 'no command for 0.5' in state.message
    finally:
        drive.close()


_VALUE = st.one_of(st.floats(-2.0, 2.0), st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, 1e308, -1e308, 1.7e308, 8.5, 21.3, 21.4]))


def test_random_commands_never_break_the_envelope(drive):
    # Property: whatever the commands, no exception, nothing non-finite or outside the
    # envelope published, and every command is either taken or refused under a reason.
    sent = [0]
    start = drive.now()

    @settings(max_examples=300, deadline=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(_VALUE, min_size=6, max_size=6),
           st.one_of(st.floats(0.0, 0.003), st.floats(-100.0, 100.0), st.just(1e8)))
    def check(values, dt):
        base = max(drive.now(), start + 0.001 * sent[0])
        t = base + dt if math.isfinite(base + dt) else base
        drive.send(t, values[0:2], values[2:4], values[4:6])
        sent[0] += 1

    check()
    m = drive.motor
    # A safe stop may latch (valid commands can still ask for more than the wrist can follow);
    # no exception may have been caught, and what was published stayed inside the envelope.
    assert m.faults == 0
    assert m.received + m.input.rejected == sent[0], m.input.rejected_by
    assert m.input.rejected > 0 and m.received > 0
    drive.assert_states_safe()


def test_a_raising_callback_of_any_chain_node_is_caught_counted_and_reported(ros_context):
    # Nothing on the control path may raise: ik, dynamics and trajectory callbacks are
    # guarded too (NodeBase); the fault shows on /diagnostics as `<node>: faults` ERROR.
    from orthowrist_ros.nodes.dynamics_node import DynamicsNode
    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

    nodes = [IkNode(context=ros_context), DynamicsNode(context=ros_context),
             TrajectoryNode(context=ros_context)]
    try:
        for node in nodes:
            node.get_clock = None  # every callback reads the clock first: now it raises
            # The model set's subscriptions (runtime/model_sync.py) are off the control path
            # and count their faults in `<node>: model`.
            model = {'/parameter_events', '/model_parameters'}
            callbacks = [s.callback for s in node.subscriptions if s.topic_name not in model]
            assert callbacks and all(getattr(c, '__wrapped__', None) for c in callbacks)
            for callback in callbacks:
                assert callback(b'\x00' * 8) is None
            own = [s.callback for s in node.subscriptions if s.topic_name in model]
            for callback in own:
                assert callback(b'\x00' * 8) is None
            del node.get_clock
            assert node.faults == len(callbacks), node.get_name()
            assert node.model_sync.faults == len(own) == 2, node.get_name()
            report = node.fault_report()
            assert report.level == b'\x02' and ' raised ' in report.message
            assert node.fault_report().level == b'\x00'  # reported once
    finally:
        for node in nodes:
            node.destroy_node()
