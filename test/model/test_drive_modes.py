"""The drive's mode machine alone (no ROS): hold, follow, stop, rejoin, gap, safe stop."""

import math

from hypothesis import given, settings, strategies as st
from hypothesis.stateful import invariant, rule, RuleBasedStateMachine
import pytest

from orthowrist_ros.model.actuators import DriveLimits, DriveModel, Friction, ServoGains
from orthowrist_ros.model.drive_envelope import DriveEnvelope
from orthowrist_ros.model.drive_modes import (
    DriveModes, FOLLOWING, HOLDING, INACTIVE, MODE_TEXT, ModeLimits, RESUMING, SAFE_STOP,
    STOPPED, STOPPING)
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.simulator import WristSimulator
from orthowrist_ros.interface import ERROR, OK, WARN

PARAMS = default_parameters()
MODEL = WristModel.from_parameters(PARAMS)
ACT = PARAMS.actuators
LIMITS = ModeLimits(timeout=0.05, max_step=0.1, max_command_age=1.0, rejoin_velocity=2.0,
                    stop_acceleration=20.0, stop_jerk=400.0)
ENVELOPE = DriveEnvelope(PARAMS.max_tilt, 0.05, 0.15, 2.5 * ACT.max_joint_speed, 2000.0,
                         4.0 * ACT.max_joint_speed, ACT.max_torque)
DT = 0.001


def _modes(q0=(0.0, 0.0), now=10.0) -> DriveModes:
    friction = Friction(0.05, 0.3, 0.01)
    drive = DriveModel(DriveLimits.from_parameters(ACT), ServoGains(400.0, 5.0), friction,
                       True, friction, 50.0)
    steps = []
    modes = DriveModes(WristSimulator(MODEL, drive, 1000.0, method='rk2'), ENVELOPE, LIMITS,
                       on_step=lambda sat, lim: steps.append((tuple(sat), tuple(lim))))
    modes.steps = steps
    modes.reset(now, q0)
    return modes


def _command(modes, t, q=(0.0, 0.0), qd=(0.0, 0.0), now=None):
    # Gravity feed-forward at q, as dynamics_node would send.
    tau = modes.sim.point.inverse(q[0], q[1], qd[0], qd[1], 0.0, 0.0)
    values = (q[0], q[1], qd[0], qd[1], tau[0], tau[1])
    refused, acc = modes.command_reason(t, values)
    assert refused is None, refused
    return modes.command(t, values, acc, t + 0.0002 if now is None else now)


class _Broken:
    # The wrist's point dynamics with another forward dynamics (a fault to provoke).
    def __init__(self, point, forward):
        self.point, self.forward = point, forward

    def __getattr__(self, name):
        return getattr(self.point, name)


def _follow(modes, t0, n, rate=0.5):
    # A ramp at `rate` rad/s on actuator 1, one command per ms from t0. A wrist at rest takes
    # it up with a blend (its rate is not the ramp's): that event is checked and dropped.
    first = modes.mode == HOLDING and rate != 0.0
    for k in range(n):
        t = t0 + k * DT
        assert _command(modes, t, (rate * (t - t0), 0.0), (rate, 0.0)) is not None
    if first:
        assert modes.takeups == 1 and 'taken up' in modes.events[0].text, modes.events
        del modes.events[0]
    return t0 + (n - 1) * DT


def test_inactive_until_activated_then_holds_against_gravity():
    modes = _modes(q0=(0.3, -0.2))
    assert modes.mode == INACTIVE
    assert modes.activate(10.0) is None
    assert modes.mode == HOLDING and modes.offset == pytest.approx(0.0)
    for k in range(1, 200):
        assert modes.tick(10.0 + k * DT) == pytest.approx(10.0 + k * DT)
    # The gravity feed-forward holds: the wrist has not sagged.
    assert modes.sim.position == pytest.approx((0.3, -0.2), abs=1e-6)
    assert modes.describe(10.2) == (OK, MODE_TEXT[HOLDING])
    modes.deactivate()
    assert modes.mode == INACTIVE


def test_first_command_rebases_and_is_marked_first():
    modes = _modes()
    modes.activate(10.0)
    modes.tick(10.05)  # the resting wrist ran on the node clock
    # The first command is stamped behind that (sent a little after its tick): re-based.
    assert _command(modes, 10.03) is True
    assert modes.mode == FOLLOWING and modes.sim.t == pytest.approx(10.03)
    assert _command(modes, 10.031) is False
    assert modes.tick(10.0312) is None  # commanded: the tick only watches the timeout


def test_timeout_stops_then_stopped_then_rejoins_and_follows():
    modes = _modes()
    modes.activate(10.0)
    last = _follow(modes, 10.0, 200)
    assert modes.mode == FOLLOWING and modes.sim.velocity[0] == pytest.approx(0.5, abs=0.02)
    # No command for over a timeout: the tick (at 1 kHz: a late check counts the silence
    # afresh, see the watchdog) starts a controlled stop.
    now = last + 0.0002
    while modes.tick(now) is None:
        now += DT
        assert now < last + 0.1
    assert now - (last + 0.0002) == pytest.approx(LIMITS.timeout, abs=1.5 * DT)
    assert modes.mode == STOPPING and modes.stops == 1
    (event,) = modes.events
    assert event.level == 'error' and 'no torque_commands' in event.text and event.throttled
    assert modes.describe(now)[0] == ERROR
    t = now
    while modes.mode == STOPPING:
        t += DT
        modes.tick(t)
        assert t < now + 1.0
    assert modes.mode == STOPPED
    for _ in range(100):  # the servo settles on the end of the stop
        t += DT
        modes.tick(t)
    # At rest on the stop's end.
    end = modes.reference.at(t - modes.offset)
    assert modes.mode == STOPPED and end[2:4] == (0.0, 0.0)
    assert modes.sim.position == pytest.approx(end[0:2], abs=2e-4)
    assert max(abs(w) for w in modes.sim.velocity) < 1e-3
    stopped_at = modes.sim.position
    # Commands resume elsewhere: rejoined from the offset, not stepped onto.
    t0 = t + 0.01 - modes.offset  # set-point time of the node clock t + 10 ms
    assert _command(modes, t0, (stopped_at[0] + 0.05, 0.0), now=t + 0.01) is False
    assert modes.mode == RESUMING and modes.resumes == 1
    assert modes.events[-1].level == 'warn' and 'rejoining' in modes.events[-1].text
    assert modes.describe(t + 0.01)[0] == WARN
    start = modes.reference.start
    k = 0
    while modes.mode == RESUMING:
        k += 1
        tk = t0 + k * DT
        _command(modes, tk, (stopped_at[0] + 0.05, 0.0), now=t + 0.01 + k * DT)
        assert k < 2000
    assert modes.mode == FOLLOWING and tk >= start
    assert modes.sim.position[0] == pytest.approx(stopped_at[0] + 0.05, abs=2e-3)


def test_a_gap_in_the_stamps_is_a_stop_and_a_rejoin_in_one_command():
    modes = _modes()
    modes.activate(10.0)
    last = _follow(modes, 10.0, 100)
    assert _command(modes, last + 0.3, (0.5 * 0.3, 0.0), (0.5, 0.0)) is False
    assert modes.stops == 1 and modes.resumes == 1 and modes.mode == RESUMING
    assert [e.level for e in modes.events] == ['error', 'warn']
    assert 'a gap of 0.300 s' in modes.events[0].text
    # The stop started a timeout after the last command, not at the new one.
    assert modes.sim.t == pytest.approx(last + 0.3)


def test_acceleration_and_step_rate_come_from_the_last_command():
    modes = _modes()
    modes.activate(10.0)
    last = _follow(modes, 10.0, 10)
    values = (0.5 * (last + DT - 10.0), 0.0, 0.6, 0.0, 0.0, 0.0)
    refused, acc = modes.command_reason(last + DT, values)
    assert refused is None and acc == pytest.approx((100.0, 0.0))
    # A position jump between two consecutive valid commands: refused as a rate.
    refused, _ = modes.command_reason(last + DT, (0.5, 0.0, 0.5, 0.0, 0.0, 0.0))
    assert refused is not None and refused.kind == 'beyond_bound'
    # While holding, no acceleration is implied.
    modes.deactivate()
    modes.activate(11.0)
    assert modes.command_reason(11.0, values) == (None, (0.0, 0.0))


def test_a_state_outside_the_envelope_latches_the_safe_stop_at_the_last_safe_position():
    modes = _modes()
    modes.activate(10.0)
    last = _follow(modes, 10.0, 50)
    safe = modes.sim.position
    modes.sim.point = _Broken(modes.sim.point, lambda *args: (math.nan, 0.0))
    assert _command(modes, last + DT, (0.5 * (last + DT - 10.0), 0.0), (0.5, 0.0)) is None
    assert modes.mode == SAFE_STOP and 'non-finite' in modes.safe_stop.reason
    assert modes.sim.position == safe and modes.sim.velocity == (0.0, 0.0)
    assert modes.events[-1].level == 'error' and not modes.events[-1].throttled
    level, text = modes.describe(last)
    assert level == ERROR and 'non-finite' in text
    # Braked: time passes, the wrist does not move, nothing is published.
    assert not modes.advance(last + 0.01, last)
    assert modes.sim.position == safe
    # A second trip keeps the first reason.
    assert modes.trip('another', last) is False and 'non-finite' in modes.safe_stop.reason
    modes.sim.point = modes.sim.point.point
    assert 'non-finite' in modes.reset_safe_stop(last + 0.02)
    assert modes.mode == STOPPED and not modes.safe_stop.latched


def test_a_failing_step_trips_instead_of_raising():
    modes = _modes()
    modes.activate(10.0)

    def singular(*args):
        raise ZeroDivisionError('singular mass matrix')
    modes.sim.point = _Broken(modes.sim.point, singular)
    assert modes.tick(10.001) is not None
    assert modes.mode == SAFE_STOP and 'ZeroDivisionError' in modes.safe_stop.reason


def test_a_long_gap_of_the_node_clock_is_a_time_jump():
    modes = _modes(q0=(0.2, 0.1))
    modes.activate(10.0)
    assert modes.tick(10.5) == pytest.approx(10.5)  # beyond max_step: held, not integrated
    assert modes.sim.t == pytest.approx(10.5) and modes.sim.position == (0.2, 0.1)


_VALUE = st.one_of(st.floats(-3.0, 3.0), st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, 1e-14, -1e-14, 1e6, -1e60, 1e308]))
_OPERATION = st.one_of(
    st.tuples(st.just('command'), st.floats(-0.2, 0.5),
              st.lists(_VALUE, min_size=6, max_size=6)),
    st.tuples(st.just('tick'), st.floats(0.0, 0.3), st.just(None)),
    st.tuples(st.just('reset'), st.floats(0.0, 0.1), st.just(None)))


@settings(max_examples=150, deadline=None)
@given(st.lists(_OPERATION, min_size=1, max_size=40))
def test_any_sequence_of_commands_and_ticks_keeps_the_wrist_bounded(operations):
    modes = _modes()
    modes.activate(10.0)
    now = 10.0
    for kind, dt, values in operations:
        now += abs(dt) if kind != 'command' else 0.0005
        if kind == 'command':
            t = now + dt
            refused, acc = modes.command_reason(t, values)
            if refused is None and not modes.safe_stop.latched:
                modes.command(t, values, acc, now)
        elif kind == 'tick':
            modes.tick(now)
        elif modes.safe_stop.latched:
            modes.reset_safe_stop(now)
        modes.events.clear()
        q, w = modes.sim.position, modes.sim.velocity
        assert all(math.isfinite(x) for x in q + w + modes.sim.torque)
        assert modes.mode in MODE_TEXT
        if modes.mode != SAFE_STOP:
            assert ENVELOPE.state_reason(q, w) is None
        assert all(abs(x) <= ACT.max_torque + 1e-9 for x in modes.sim.torque)


class DriveModesMachine(RuleBasedStateMachine):
    """Any sequence of what a node may do to the modes: nothing raises, the wrist stays bounded."""

    def __init__(self):
        super().__init__()
        self.modes = _modes()
        self.now = 10.0
        self.counts = (0, 0)

    @rule()
    def activate(self):
        self.modes.activate(self.now)
        assert self.modes.mode == HOLDING and not self.modes.safe_stop.latched

    @rule()
    def deactivate(self):
        self.modes.deactivate()

    @rule(dt=st.floats(0.0, 0.2), lead=st.floats(-0.3, 0.3), values=st.lists(
        _VALUE, min_size=6, max_size=6))
    def command(self, dt, lead, values):
        self.now += dt
        if self.modes.mode in (INACTIVE, SAFE_STOP):
            return  # the node refuses these before the modes see them
        t = self.now + lead
        refused, acc = self.modes.command_reason(t, values)
        if refused is None:
            assert all(math.isfinite(x) for x in values + list(acc))
            self.modes.command(t, values, acc, self.now)
        else:
            assert refused.kind and refused

    @rule(dt=st.floats(0.0, 0.3))
    def tick(self, dt):
        self.now += dt
        if self.modes.mode != INACTIVE:
            self.modes.ticks_due(self.now)
            self.modes.tick(self.now)

    @rule()
    def trip(self):
        latched = self.modes.safe_stop.latched
        assert self.modes.trip('a fault the node reports', self.now) is not latched
        assert self.modes.safe_stop.latched
        assert self.modes.mode == SAFE_STOP or latched  # (inactive stays so)

    @rule()
    def reset_safe_stop(self):
        if self.modes.safe_stop.latched:
            self.modes.reset_safe_stop(self.now)
            assert self.modes.mode == STOPPED

    @rule(timeout=st.floats(0.001, 1.0), stop_acceleration=st.floats(0.01, 1e4),
          stop_jerk=st.floats(0.01, 1e6), rejoin_velocity=st.floats(0.01, 100.0))
    def set_limits(self, timeout, stop_acceleration, stop_jerk, rejoin_velocity):
        self.modes.set_limits(LIMITS._replace(
            timeout=timeout, stop_acceleration=stop_acceleration, stop_jerk=stop_jerk,
            rejoin_velocity=rejoin_velocity))

    @invariant()
    def bounded(self):
        modes = self.modes
        sim = modes.sim
        assert all(math.isfinite(x) for x in sim.position + sim.velocity + sim.torque)
        assert modes.mode in MODE_TEXT
        assert (modes.mode == SAFE_STOP) == modes.safe_stop.latched or modes.mode == INACTIVE
        if modes.mode != SAFE_STOP:
            assert ENVELOPE.state_reason(sim.position, sim.velocity) is None
        assert all(abs(x) <= ACT.max_torque + 1e-9 for x in sim.torque)
        assert (modes.stops, modes.resumes) >= self.counts
        self.counts = (modes.stops, modes.resumes)
        level, text = modes.describe(self.now)
        assert level in (OK, WARN, ERROR) and text
        assert all(e.level in ('warn', 'error') and e.text for e in modes.events)
        modes.events.clear()


DriveModesMachine.TestCase.settings = settings(max_examples=100, stateful_step_count=40,
                                               deadline=None)
test_drive_modes_machine = DriveModesMachine.TestCase


def test_a_clock_that_jumps_back_holds_at_rest_and_the_next_command_starts_a_new_stream():
    # A replay's /clock looped from 100.3 s back to 5 s while the drives followed: their
    # node-clock times (offset, the watchdog's) were 95 s ahead, the states after the loop
    # went unpublished (stamps behind the last) and a silence would not have timed out.
    modes = _modes(now=100.0)
    modes.activate(100.0)
    last = _follow(modes, 100.0, 200)
    # A check that came late (a stall of the process): the silence counts from 100.3 s.
    assert modes.tick(last + 0.03) is None
    here = modes.sim.position
    modes.clock_jumped(5.0)
    assert modes.mode == HOLDING and modes.sim.t == 5.0 and modes.offset == 0.0
    assert modes.sim.position == here and modes.sim.velocity == (0.0, 0.0)
    assert modes.tick(5.001) == pytest.approx(5.001)  # the held states on the new time line
    assert modes.sim.position == pytest.approx(here, abs=1e-5)
    # The new stream, from where the wrist is: its first command, then followed.
    assert _command(modes, 5.002, here, now=5.0022) is True
    assert _command(modes, 5.003, here, now=5.0032) is False
    assert modes.mode == FOLLOWING and modes.events == []
    # Its silence times out a timeout later, on the new time line.
    now = 5.0032
    while modes.tick(now) is None:
        now += DT
        assert now < 5.2
    assert modes.stops == 1 and modes.mode in (STOPPING, STOPPED)  # (from rest: at once)
    assert now - 5.0032 == pytest.approx(LIMITS.timeout, abs=1.5 * DT)


def test_a_clock_jump_keeps_a_latched_safe_stop_and_inactive_as_they_are():
    modes = _modes(now=100.0)
    modes.activate(100.0)
    _follow(modes, 100.0, 50)
    assert modes.trip('a test', 100.06)
    braked = modes.sim.position
    modes.clock_jumped(3.0)
    assert modes.mode == SAFE_STOP and modes.safe_stop.latched
    assert modes.tick(3.01) == pytest.approx(3.01) and modes.sim.position == braked
    modes.deactivate()
    modes.clock_jumped(1.0)
    assert modes.mode == INACTIVE and modes.sim.t == 1.0
    assert modes.activate(1.0) == 'a test' and modes.mode == HOLDING
    assert modes.tick(1.001) == pytest.approx(1.001)


def test_the_modes_the_upstream_nodes_refuse_in_are_the_drive_modes_own():
    from orthowrist_ros.interface import CANNOT_FOLLOW_MODES, FINALIZED, UNCONFIGURED
    assert CANNOT_FOLLOW_MODES == {INACTIVE, SAFE_STOP, UNCONFIGURED, FINALIZED}
    assert not CANNOT_FOLLOW_MODES & set(MODE_TEXT) - {INACTIVE, SAFE_STOP}
