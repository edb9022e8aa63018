"""The plant's per-message fast paths against a second method (issue 12).

Closed-form passive joints (kinematics.passive_motion_point, simulator.joint_state) against
the general path through the tool direction (actuator_motion_point) and finite differences;
the fused forward dynamics (PointDynamics.forward) against forward_general and the batch
numpy model; DriveModel.servo_function and RmsWindow bit for bit against their plain forms;
the simulator with the fast forward against the same simulator on forward_general.
Tolerances: 1e-12 rad (positions), 1e-12 relative (rates, accelerations, torques).
"""

import math
from collections import deque

import numpy as np
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.actuators import (
    DriveLimits, DriveModel, Friction, ServoGains)
from orthowrist_ros.model.rms_window import RmsPair, RmsWindow
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.simulator import CommandReference, joint_state, WristSimulator
from orthowrist_ros.runtime.drive_statistics import DriveStatistics

PARAMS = default_parameters()
MODEL = dyn.WristModel.from_parameters(PARAMS)
POINT = PointDynamics(MODEL)
# The envelope trips the state beyond max_tilt + state_margin (75 + 8.6 deg): test to 85 deg.
CONE = math.radians(85.0)
TOL = 1e-12

angles = st.floats(-1.45, 1.45)
rates = st.floats(-20.0, 20.0)
accelerations = st.floats(-2000.0, 2000.0)
torques = st.floats(-80.0, 80.0)
moments = st.one_of(st.none(), st.tuples(*[st.floats(-20.0, 20.0)] * 3))


def _inside(q1, q2):
    return kin.actuator_tilt(q1, q2) < CONE


def _close(a, b, tol=TOL):
    # |a - b| <= tol * max(1, |b|), elementwise.
    return all(abs(x - y) <= tol * max(1.0, abs(y)) for x, y in zip(a, b))


@settings(max_examples=400, deadline=None)
@given(angles, angles, rates, rates, accelerations, accelerations)
def test_passive_motion_point_matches_the_path_through_the_tool_direction(q1, q2, w1, w2,
                                                                          a1, a2):
    if not _inside(q1, q2):
        return
    th3, th4, d3, d4, b3, b4 = kin.passive_motion_point(q1, q2, w1, w2, a1, a2)
    q, qd, qdd = kin.actuator_motion_point((q1, q2), (w1, w2), (a1, a2))
    assert abs(th3 - q[2]) <= TOL and abs(th4 - q[3]) <= TOL
    # Rates and accelerations scale with the motion: relative to its size.
    scale = 1.0 + abs(w1) + abs(w2)
    assert abs(d3 - qd[2]) <= TOL * scale and abs(d4 - qd[3]) <= TOL * scale
    scale = 1.0 + abs(a1) + abs(a2) + (abs(w1) + abs(w2)) ** 2
    assert abs(b3 - qdd[2]) <= TOL * scale and abs(b4 - qdd[3]) <= TOL * scale
    # The closure the kernel relies on: s3 = s2 c4, s4 = s1 c3.
    assert abs(math.sin(th3) - math.sin(q2) * math.cos(th4)) <= TOL
    assert abs(math.sin(th4) - math.sin(q1) * math.cos(th3)) <= TOL


def test_passive_rates_and_accelerations_match_finite_differences():
    rng = np.random.default_rng(12)
    h = 1e-5
    for _ in range(200):
        q0 = rng.uniform(-1.0, 1.0, 2)
        w, a = rng.normal(size=2) * 3.0, rng.normal(size=2) * 30.0

        def at(t):
            q = q0 + w * t + 0.5 * a * t * t
            qd = w + a * t
            return kin.passive_motion_point(q[0], q[1], qd[0], qd[1], a[0], a[1])
        before, now, after = at(-h), at(0.0), at(h)
        for i in (0, 1):  # th3, th4 -> rates; rates -> accelerations
            rate = (after[i] - before[i]) / (2 * h)
            assert abs(rate - now[2 + i]) < 1e-6 * (1 + abs(now[2 + i]))
            assert abs((after[2 + i] - before[2 + i]) / (2 * h) - now[4 + i]) < 1e-5 * (
                1 + abs(now[4 + i]))


@settings(max_examples=300, deadline=None)
@given(angles, angles, rates, rates)
def test_joint_state_is_the_closed_form_and_matches_actuator_motion(q1, q2, w1, w2):
    pos, vel = joint_state(q1, q2, w1, w2)
    th3, th4, d3, d4, _, _ = kin.passive_motion_point(q1, q2, w1, w2)
    assert pos == (q1, q2, th3, th4) and vel == (w1, w2, d3, d4)  # the same bits
    if _inside(q1, q2):
        q, qd, _ = kin.actuator_motion_point((q1, q2), (w1, w2), (0.0, 0.0))
        assert all(abs(x - y) <= TOL for x, y in zip(pos, q))
        assert all(abs(x - y) <= TOL * (1.0 + abs(w1) + abs(w2)) for x, y in zip(vel, qd))


@settings(max_examples=400, deadline=None)
@given(angles, angles, rates, rates, torques, torques, moments)
def test_forward_matches_the_general_path(q1, q2, w1, w2, t1, t2, ext):
    if not _inside(q1, q2):
        return
    fast = POINT.forward(q1, q2, w1, w2, t1, t2, ext)
    general = POINT.forward_general(q1, q2, w1, w2, t1, t2, ext)
    # Relative to the largest term: the velocity products grow with w^2.
    scale = max(1.0, abs(general[0]), abs(general[1]), (abs(w1) + abs(w2)) ** 2)
    assert all(abs(x - y) <= TOL * scale for x, y in zip(fast, general)), (fast, general)


def test_forward_matches_the_batch_model_and_inverts_inverse():
    rng = np.random.default_rng(3)
    qa = rng.uniform(-0.9, 0.9, (100, 2))
    qad = rng.normal(size=(100, 2)) * 4.0
    tau = rng.normal(size=(100, 2)) * 20.0
    ext = rng.normal(size=3) * 5.0
    batch = dyn.forward_dynamics(MODEL, qa, qad, tau, ext)
    for i in range(100):
        acc = POINT.forward(*qa[i], *qad[i], *tau[i], tuple(ext))
        np.testing.assert_allclose(acc, batch[i], rtol=1e-9, atol=1e-9)
        back = POINT.inverse(*qa[i], *qad[i], *acc, tuple(ext))
        np.testing.assert_allclose(back, tau[i], rtol=1e-10, atol=1e-10)


def _drives():
    limits = DriveLimits.from_parameters(PARAMS.actuators)
    friction = Friction(0.05, 0.3, 0.01)
    return (DriveModel(limits, ServoGains(400.0, 5.0), friction, True, friction, 50.0),
            DriveModel(limits, ServoGains(120.0, 0.0), friction, False, Friction(), 0.0),
            DriveModel(limits, ServoGains(0.0, 40.0), Friction(), True, Friction(1.0, 2.0), 5.0))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(range(3)), st.floats(-3.0, 3.0), st.floats(-30.0, 30.0),
       st.floats(-200.0, 200.0), st.floats(-3.0, 3.0), st.floats(-30.0, 30.0))
def test_servo_function_is_servo_bit_for_bit(which, q_ref, qd_ref, tau_ff, q, qd):
    drive = _drives()[which]
    assert drive.servo_function()(q_ref, qd_ref, tau_ff, q, qd) == drive.servo(
        q_ref, qd_ref, tau_ff, q, qd)


class _General:
    """A PointDynamics whose forward is the general path (the simulator's second method)."""

    def __init__(self, point):
        self.inverse, self.forward = point.inverse, point.forward_general


def _traj(sim, n=400):
    # A sine command stream at 1 kHz, the acceleration from the last two commands as motor_node.
    states, ref = [], None
    for k in range(n):
        t = k * 1e-3
        q = (0.6 * math.sin(3.0 * t), -0.5 * math.sin(2.0 * t))
        qd = (1.8 * math.cos(3.0 * t), -1.0 * math.cos(2.0 * t))
        qdd = (-5.4 * math.sin(3.0 * t), 2.0 * math.sin(2.0 * t))
        tau = POINT.inverse(*q, *qd, *qdd)
        if ref is not None:
            report = sim.advance(t, ref, (0.5, -1.0, 2.0))
            states.append(sim.position + sim.velocity + sim.torque
                          + (report.substeps,) + report.torque_saturated + report.speed_limited)
        ref = CommandReference(t, q, qd, tau, (0.0, 0.0) if ref is None else
                               ((qd[0] - ref.qd[0]) * 1e3, (qd[1] - ref.qd[1]) * 1e3))
    return states


def test_simulator_fast_path_matches_the_general_forward_for_every_method():
    drive = _drives()[0]
    for method, rate in (('rk2', 1000.0), ('rk4', 1000.0), ('euler', 5000.0)):
        fast = WristSimulator(MODEL, drive, rate, method=method)
        general = WristSimulator(MODEL, drive, rate, method=method)
        general.point = _General(general.point)
        a, b = _traj(fast), _traj(general)
        assert [s[6:] for s in a] == [s[6:] for s in b]  # substeps and saturation counts
        worst = max(abs(x - y) for s, r in zip(a, b) for x, y in zip(s[:6], r[:6]))
        assert worst < 1e-11, (method, worst)


def _rms_reference(samples, t, window):
    # The zero-order-hold RMS over (t - window, t] from the raw samples, summed afresh.
    num = den = 0.0
    for (t0, _), (t1, x1) in zip(samples, samples[1:]):
        if t1 > t - window:
            dt = min(t1 - t0, window)
            num += dt * x1 * x1
            den += dt
    return math.sqrt(num / den) if den > 0.0 else abs(samples[-1][1])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 0.2), st.floats(-50.0, 50.0).map(
    lambda x: round(x, 6))), min_size=1, max_size=200), st.floats(0.05, 1.0))
def test_rms_window_matches_a_fresh_sum(steps, window):
    rms = RmsWindow(window)
    t, seen = 0.0, []
    for dt, x in steps:
        t += dt
        seen.append((t, x))
        got = rms.add(t, x)
        assert got == rms.value  # add returns the value property's bits
        # The running sum cancels to rounding of the largest x^2 seen: compare mean squares.
        big = max(x * x for _, x in seen)
        assert abs(got ** 2 - _rms_reference(seen, t, window) ** 2) <= 1e-12 * (1.0 + big)


_TIMES = st.one_of(st.floats(0.0, 0.2), st.just(0.0), st.floats(-0.05, 0.0),
                   st.sampled_from([1e-6, 5e-5, math.inf, math.nan]))
_VALUES = st.one_of(st.floats(-50.0, 50.0), st.sampled_from([math.inf, -math.inf, math.nan]))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(_TIMES, _VALUES, _VALUES), min_size=1, max_size=300),
       st.floats(0.001, 1.0), st.integers(2, 40))
def test_rms_pair_is_two_windows_bit_for_bit(steps, window, max_samples):
    # Time steps back, repeat, jump by inf or NaN; values inf and NaN; a small MAX_SAMPLES
    # so that entries merge: each RMS the pair returns, and its values, have the bits of
    # an RmsWindow fed the same times and that channel.
    class Pair(RmsPair):
        MAX_SAMPLES = max_samples

    class One(RmsWindow):
        MAX_SAMPLES = max_samples
    pair, one, two = Pair(window), One(window), One(window)
    t = 0.0
    for dt, x1, x2 in steps:
        t += dt
        got = pair.add(t, x1, x2)
        want = (one.add(t, x1), two.add(t, x2))
        assert repr(got) == repr(want)  # the bits, NaN included
        assert repr(pair.values) == repr((one.value, two.value))
        assert len(pair._samples) == len(one._samples)


def test_drive_statistics_counts_peaks_and_rms():
    stats = DriveStatistics(0.5)
    plain = [RmsWindow(0.5) for _ in range(2)]
    peaks = deque([0.0, 0.0])
    for k in range(300):
        t = k * 1e-3
        tau, w = (math.sin(t * 7.0) * 10.0, -3.0 + t), (math.cos(t) * 2.0, -k * 0.01)
        stats.add_step((k % 3 == 0, 0), (0, k % 5 == 0))
        stats.add_state(t, tau, w)
        for i in range(2):
            plain[i].add(t, tau[i])
            peaks[i] = max(peaks[i], abs(tau[i]))
    assert stats.torque_saturated == [100, 0] and stats.speed_limited == [0, 60]
    assert list(stats.rms.values) == [r.value for r in plain]
    assert stats._peak == list(peaks) and stats._speed == [2.0, 2.99]
