"""The bounded planners (model/profiles.py) and the drive envelope (model/drive_envelope.py).

Every input a controlled stop or a rejoin can be asked to plan from, however degenerate or
extreme, gives a finite profile within its limits (or its start), never an exception.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.drive_envelope import DriveEnvelope, SafeStopLatch
from orthowrist_ros.model.kinematics import actuator_tilt
from orthowrist_ros.model.drive_envelope import stamp_window_reason
from orthowrist_ros.model.profiles import (
    ConstantAccelerationProfile, HoldProfile, plan_to_rest, plan_velocity_change,
    PositionProfile, QuinticToRest)

ENVELOPE = DriveEnvelope(math.radians(75.0), 0.05, 0.15, 21.3, 2000.0, 34.0, 74.0)


def _samples(profile, n=200):
    ts = np.linspace(0.0, profile.duration, n) if profile.duration > 0 else [0.0]
    return [profile.at_time(float(t)) for t in ts]


def test_the_rejoin_from_rest_that_crashed_the_motor_is_a_hold():
    # Issue 10, item 1: ruckig raises on offsets of 1e-14 rad.
    args = ([1.2046e-14, -2.387e-14], [-1.3794e-13, 2.7324e-13], [0, 0], 2, 20, 400)
    with pytest.raises(ValueError):
        PositionProfile(*args)
    profile = plan_to_rest(*args)
    assert isinstance(profile, HoldProfile) and profile.duration == 0.0
    assert profile.at_time(0.1) == ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0])


def test_a_stop_from_a_huge_rate_falls_back_to_constant_deceleration():
    # Issue 10, item 3: ruckig fails with a result code its enum lacks (-101).
    profile = plan_velocity_change([0.0, 0.0], [0.0, 1e6], [0.0, 0.0], 20.0, 400.0)
    assert isinstance(profile, ConstantAccelerationProfile) and '-101' in profile.fallback
    assert profile.duration == pytest.approx(1e6 / 20.0)
    p, v, a = profile.at_time(profile.duration + 1.0)
    assert v == [0.0, 0.0] and a == [0.0, 0.0] and all(map(math.isfinite, p))
    # Halfway: half the rate, the position of a constant deceleration.
    p, v, a = profile.at_time(profile.duration / 2)
    assert v[1] == pytest.approx(5e5) and a[1] == pytest.approx(-20.0)
    assert p[1] == pytest.approx(1e6 * profile.duration / 2 - 10.0 * (profile.duration / 2) ** 2)


def test_non_finite_starts_are_holds_not_plans():
    stop = plan_velocity_change([0.0, math.nan], [math.inf, 0.0], [0.0, 0.0], 20.0, 400.0)
    assert stop.duration == 0.0 and 'non-finite' in stop.fallback
    assert all(math.isfinite(x) for part in stop.at_time(1.0) for x in part)
    rejoin = plan_to_rest([math.nan, 0.0], [0.0, 0.0], [0.0, 0.0], 2.0, 20.0, 400.0)
    assert isinstance(rejoin, HoldProfile) and 'non-finite' in rejoin.fallback


def test_the_quintic_fallback_meets_its_boundary_conditions_and_limits():
    q = QuinticToRest([0.4, -1.0], [3.0, 0.5], [10.0, -5.0], 2.0, 20.0, 'test')
    p, v, a = q.at_time(0.0)
    assert p == pytest.approx([0.4, -1.0]) and v == pytest.approx([3.0, 0.5])
    assert a == [0.0, 0.0]  # the initial acceleration is the fallback's one step
    p, v, a = q.at_time(q.duration * (1 - 1e-9))
    assert np.allclose(p, 0.0, atol=1e-9) and np.allclose(v, 0.0, atol=1e-6)
    for p, v, a in _samples(q, 400):
        assert max(abs(x) for x in v) <= 1.05 * 3.0 * (1 + 1e-6)  # max(limit, start)
        assert max(abs(x) for x in a) <= 20.0 * (1 + 1e-6)
    # Its rate is the derivative of its position (central differences).
    h = 1e-6
    for t in np.linspace(0.01, q.duration - 0.01, 7):
        fd = (np.array(q.at_time(t + h)[0]) - np.array(q.at_time(t - h)[0])) / (2 * h)
        assert np.allclose(fd, q.at_time(t)[1], atol=1e-5)


finite = st.floats(-1e6, 1e6, allow_nan=False)
anything = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.lists(anything, min_size=6, max_size=6),
       st.floats(1e-3, 1e4), st.floats(1e-3, 1e6), st.floats(1e-3, 1e3))
def test_planners_never_raise_and_stay_finite(values, amax, jmax, vmax):
    p, v, a = values[0:2], values[2:4], values[4:6]
    for profile in (plan_velocity_change(p, v, a, amax, jmax), plan_to_rest(p, v, a, vmax,
                                                                            amax, jmax)):
        assert math.isfinite(profile.duration) and profile.duration >= 0.0
        for t in (0.0, 0.5 * profile.duration, profile.duration, profile.duration + 1.0):
            sample = profile.at_time(t)
            if all(math.isfinite(x) for x in (*p, *v)):
                assert all(math.isfinite(x) for part in sample for x in part)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.lists(finite, min_size=6, max_size=6))
def test_rejoins_end_at_rest_on_the_commands(values):
    p, v, a = values[0:2], values[2:4], values[4:6]
    profile = plan_to_rest(p, v, a, 2.0, 20.0, 400.0)
    end = profile.at_time(profile.duration + 1e-3)
    assert end == ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0])


def test_actuator_tilt_is_the_fk_tilt():
    rng = np.random.default_rng(3)
    qa = rng.uniform(-1.4, 1.4, (200, 2))
    v = kin.forward_kinematics(qa)
    expect = kin.tilt_angle(v)
    got = [actuator_tilt(*q) for q in qa]
    assert np.allclose(got, expect, atol=1e-9)
    assert actuator_tilt(math.pi / 2, math.pi / 2) == math.pi  # parallel singularity
    assert actuator_tilt(math.nan, 0.0) == math.pi
    assert actuator_tilt(0.0, 3.0) > math.radians(170.0)  # issue 10, item 5


def test_envelope_reasons_name_the_value_and_the_bound():
    assert ENVELOPE.command_reason((0.1, 0.2), (1.0, -1.0), (3.0, 4.0), (10.0, 0.0)) is None
    why = ENVELOPE.command_reason((0.1, 0.2), (1.7e308 * 10, 0.0), (0, 0))
    assert why.kind == 'non_finite' and 'non-finite' in why
    why = ENVELOPE.command_reason((0.0, 3.0), (0.0, 0.0), (0.0, 0.0))
    assert why.kind == 'outside_workspace' and '75.00 + 2.86 deg' in why
    why = ENVELOPE.command_reason((0.0, 0.0), (0.0, 1e3), (0.0, 0.0))
    assert why.kind == 'beyond_bound' and 'actuator_2 rate 1000' in why and '21.3' in why
    why = ENVELOPE.command_reason((0.0, 0.0), (1.0, 0.0), (0.0, 0.0), (11000.0, 0.0))
    assert why.kind == 'beyond_bound' and 'actuator_1 acceleration 11000' in why
    why = ENVELOPE.command_reason((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), None, (500.0, 0.0))
    assert why.kind == 'beyond_bound' and 'position steps at 500' in why
    assert 'cone' in ENVELOPE.state_reason((0.0, 1.6), (0.0, 0.0))
    assert 'non-finite' in ENVELOPE.state_reason((math.nan, 0.0), (0.0, 0.0))
    assert 'moves at' in ENVELOPE.state_reason((0.0, 0.0), (0.0, 40.0))
    assert ENVELOPE.clamp_torque(1e298) == 74.0 and ENVELOPE.clamp_torque(-80.0) == -74.0


def test_stamp_window_and_latch():
    assert stamp_window_reason(100.0, 100.0, 0.1, 1.0) is None
    assert 'ahead' in stamp_window_reason(1100.0, 100.0, 0.1, 1.0)
    assert 'in the past' in stamp_window_reason(98.0, 100.0, 0.1, 1.0)
    latch = SafeStopLatch()
    assert not latch.latched and latch.trip('first') and not latch.trip('second')
    assert latch.reason == 'first' and latch.trips == 1
    assert latch.reset() == 'first' and not latch.latched and latch.reset() is None
