"""Drive model: limits from the parameters, servo law, saturation, friction, RMS, stop."""

import math

import numpy as np
import pytest

from orthowrist_ros.model.actuators import (
    DriveLimits, DriveModel, Friction, ServoGains, stop_profile)
from orthowrist_ros.model.rms_window import RmsWindow
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.profiles import plan_to_rest, PositionProfile, VelocityProfile


def _drive(**kw) -> DriveModel:
    limits = DriveLimits.from_parameters(default_parameters().actuators)
    return DriveModel(limits, ServoGains(400.0, 4.0), **kw)


def test_limits_are_motor_speeds_through_the_gear():
    limits = DriveLimits.from_parameters(default_parameters().actuators)
    assert limits.max_speed == pytest.approx(6500.0 * 2.0 * math.pi / 60.0 / 80.0)
    assert limits.max_speed == pytest.approx(8.508, abs=1e-3)
    assert limits.nominal_speed == pytest.approx(3.272, abs=1e-3)
    assert (limits.max_torque, limits.continuous_torque) == (74.0, 23.0)


def test_servo_law_is_pd_plus_feed_forward():
    drive = _drive()
    tau, sat, lim = drive.servo(0.01, 0.5, 1.5, 0.0, 0.25)
    assert tau == pytest.approx(1.5 + 400.0 * 0.01 + 4.0 * 0.25)
    assert not sat and not lim
    no_ff = _drive(feed_forward=False)
    assert no_ff.servo(0.01, 0.5, 1.5, 0.0, 0.25)[0] == pytest.approx(4.0 + 1.0)


def test_servo_saturates_at_peak_torque_both_ways():
    drive = _drive()
    assert drive.servo(1.0, 0.0, 0.0, 0.0, 0.0) == (74.0, True, False)
    assert drive.servo(-1.0, 0.0, 0.0, 0.0, 0.0) == (-74.0, True, False)


def test_velocity_reference_clamped_and_speed_limiter():
    drive = _drive()
    vmax = drive.limits.max_speed
    # A reference rate above max speed is clamped before the servo law.
    tau, _, _ = drive.servo(0.0, 100.0, 0.0, 0.0, 0.0)
    assert tau == pytest.approx(4.0 * vmax)
    # Beyond max speed the outward torque becomes a braking one; braking always passes.
    tau, _, lim = drive.servo(1.0, vmax, 0.0, 0.0, vmax + 0.1)
    assert tau == pytest.approx(-0.1 * drive.speed_limit_gain) and lim
    tau, _, lim = drive.servo(-1.0, 0.0, 0.0, 0.0, vmax + 0.1)
    assert tau == -74.0 and not lim
    # Close to the limit the outward torque is capped by the limiter's velocity loop.
    tau, _, lim = drive.servo(1.0, vmax, 0.0, 0.0, vmax - 0.5)
    assert tau == pytest.approx(0.5 * drive.speed_limit_gain) and lim


def test_friction_opposes_motion_viscous_plus_coulomb():
    f = Friction(viscous=0.05, coulomb=0.3, smoothing_speed=0.01)
    assert f.torque(2.0) == pytest.approx(0.05 * 2.0 + 0.3, rel=1e-6)
    assert f.torque(-2.0) == pytest.approx(-(0.05 * 2.0 + 0.3), rel=1e-6)
    assert f.torque(0.0) == 0.0
    assert abs(f.torque(0.001)) < 0.3 * 0.11  # smoothed near rest
    with pytest.raises(ValueError):
        Friction(viscous=-1.0)


def test_gains_refuse_negative():
    with pytest.raises(ValueError):
        ServoGains(-1.0, 1.0)


def test_rms_constant_and_sine():
    w = RmsWindow(1.0)
    for k in range(2001):
        w.add(k * 1e-3, 3.0)
    assert w.value == pytest.approx(3.0)
    s = RmsWindow(1.0)
    for k in range(3001):
        t = k * 1e-3
        s.add(t, 10.0 * math.sin(2.0 * math.pi * 4.0 * t))
    assert s.value == pytest.approx(10.0 / math.sqrt(2.0), rel=1e-3)


def test_rms_window_forgets_old_samples():
    w = RmsWindow(0.5)
    for k in range(1000):
        w.add(k * 1e-3, 20.0)
    for k in range(1000, 1600):
        w.add(k * 1e-3, 1.0)
    assert w.value == pytest.approx(1.0)


def test_rms_weights_by_time_not_by_count():
    w = RmsWindow(10.0)
    w.add(0.0, 0.0)
    # 0.9 s of 2.0 in one sample, then 0.1 s of 0.0 sampled ten times.
    w.add(0.9, 2.0)
    for k in range(1, 11):
        w.add(0.9 + 0.01 * k, 0.0)
    assert w.value == pytest.approx(math.sqrt(0.9 * 4.0 / 1.0))


def test_rms_restarts_when_time_goes_back():
    w = RmsWindow(1.0)
    for k in range(100):
        w.add(5.0 + k * 1e-3, 7.0)
    w.add(0.0, 1.0)
    w.add(0.001, 1.0)
    assert w.value == pytest.approx(1.0)


@pytest.mark.parametrize('bad_t', [math.inf, math.nan, 1e18])
def test_rms_restarts_on_a_time_it_cannot_window(bad_t):
    # inf, or a time so large that t - window == t: every sample, the newest too, left the
    # window (IndexError on the empty deque); NaN: its sample never left, the window grew
    # without bound. Each restarts the window, as a time going back does.
    w = RmsWindow(1.0)
    for k in range(100):
        w.add(5.0 + k * 1e-3, 7.0)
    assert w.add(bad_t, 3.0) == 3.0
    for k in range(3000):
        w.add(10.0 + k * 1e-3, 1.0)
    assert w.value == pytest.approx(1.0) and len(w._samples) <= 1001


def test_stop_profile_is_jerk_limited_and_ends_at_rest():
    p0, v0, a0 = [0.2, -0.1], [6.0, -3.0], [30.0, 0.0]
    prof = stop_profile(p0, v0, a0, max_acceleration=40.0, max_jerk=800.0)
    t = np.linspace(0.0, prof.duration, 2001)
    states = np.array([np.concatenate(prof.at_time(float(x))) for x in t])
    pos, vel, acc = states[:, :2], states[:, 2:4], states[:, 4:]
    assert np.allclose(pos[0], p0) and np.allclose(vel[0], v0) and np.allclose(acc[0], a0)
    assert np.allclose(vel[-1], 0.0, atol=1e-9) and np.allclose(acc[-1], 0.0, atol=1e-9)
    assert np.abs(acc).max() <= 40.0 + 1e-6
    jerk = np.diff(acc, axis=0) / np.diff(t)[:, None]
    assert np.abs(jerk).max() <= 800.0 * 1.01
    # Both axes finish together and stay put afterwards.
    later = prof.at_time(prof.duration + 1.0)
    assert np.allclose(later[0], pos[-1]) and np.allclose(later[1], 0.0)
    # It never reverses: the stop is a brake, not a return.
    assert (vel[:, 0] >= -1e-9).all() and (vel[:, 1] <= 1e-9).all()


def test_velocity_profile_to_target_rate():
    prof = VelocityProfile([0.0], [0.0], [0.0], 2.0, 10.0, target_velocity=[1.0])
    p, v, a = prof.at_time(prof.duration)
    assert v[0] == pytest.approx(1.0) and a[0] == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError):
        VelocityProfile([0.0], [0.0], [0.0], 0.0, 10.0)


def test_tracking_error_rms_and_max():
    from orthowrist_ros.model.actuators import TrackingError
    acc = TrackingError()
    assert all(math.isnan(x) for x in acc.rms)
    for cmd, meas in (((0.0, 1.0), (0.3, 1.0)), ((1.0, 2.0), (0.6, 2.5))):
        acc.add(cmd, meas)
    assert acc.pairs == 2
    assert acc.rms == pytest.approx([math.sqrt((0.09 + 0.16) / 2), math.sqrt(0.25 / 2)])
    assert acc.max == pytest.approx([0.4, 0.5])
    acc.reset()
    assert acc.pairs == 0 and acc.max == [0.0, 0.0]


def test_rejoin_profile_from_a_rounding_offset():
    # A stop at rest left the wrist 1e-14 rad from the commands (wrist_bringup under load,
    # 2026-12-16): ruckig raised RuckigError on this input and took motor_node down.
    position = [2.398081733190338e-14, -2.40918396343659e-14]
    velocity = [-2.742429328361814e-13, 2.758062417318644e-13]
    profile = plan_to_rest(position, velocity, [-0.0, -0.0], 2.0, 20.0, 400.0)
    assert profile.duration == 0.0 and profile.fallback is None
    assert [list(x) for x in profile.at_time(0.0)] == [[0.0, 0.0]] * 3
    # Beside a real offset the rounding-size one is zero: the plan is that of the real one.
    mixed = plan_to_rest([position[0], 1e-3], [velocity[0], 0.0], [0.0, 0.0],
                         2.0, 20.0, 400.0)
    alone = PositionProfile([0.0, 1e-3], [0.0, 0.0], [0.0, 0.0], 2.0, 20.0, 400.0)
    assert mixed.fallback is None
    assert mixed.duration == alone.duration > 0.0
    assert list(mixed.at_time(0.5 * alone.duration)[0]) == \
        list(alone.at_time(0.5 * alone.duration)[0])


def test_rms_window_sheds_the_rounding_of_large_samples_that_left():
    # 2 s of 1e4 then 2 s of 1e-3 at 1 kHz in a 0.5 s window: the running sum subtracted
    # 1e8-sized squares; the renewed sum holds only the small ones, so the RMS is 1e-3 to
    # rounding (the subtractions alone would leave ~1e-5 of the large squares' rounding).
    w = RmsWindow(0.5)
    for k in range(2000):
        w.add(k * 1e-3, 1e4)
    values = [w.add((2000 + k) * 1e-3, 1e-3) for k in range(2000)]
    assert values[-1] == pytest.approx(1e-3, rel=1e-9)
    assert all(v == pytest.approx(1e-3, rel=1e-9) for v in values[1000:])


def _windowed_rms(times, values, t, window):
    # The RMS of the samples in (t - window, t], each weighted by the time since the one
    # before (at most the window), as RmsWindow keeps it without merging.
    times, values = np.asarray(times), np.asarray(values)
    dt = np.minimum(np.diff(times, prepend=times[0]), window)
    inside = times > t - window
    return math.sqrt(np.sum(dt[inside] * values[inside] ** 2) / np.sum(dt[inside]))


def test_rms_window_holds_one_entry_for_a_repeated_time():
    # A stuck stamp: each sample used to add an entry that never left (the time not
    # advancing), without end; it has no weight, so the RMS is that of the samples before.
    w, ref = RmsWindow(1.0), RmsWindow(1.0)
    for k in range(500):
        w.add(k * 1e-3, 2.0 + k % 3)
        ref.add(k * 1e-3, 2.0 + k % 3)
    held = len(w._samples)
    for k in range(20000):
        assert w.add(0.499, 5.0) == ref.value
    assert len(w._samples) == held
    w.add(0.5, 1.0)
    ref.add(0.5, 1.0)
    assert w.value == ref.value


def test_rms_window_merges_nothing_up_to_max_samples_per_window():
    w = RmsWindow(1.0)
    rate = RmsWindow.MAX_SAMPLES - 100  # [Hz]
    times = [k / rate for k in range(3 * rate)]
    values = [math.sin(0.7 * k) for k in range(len(times))]
    for t, x in zip(times, values):
        w.add(t, x)
    assert len(w._samples) == sum(1 for t in times if t > times[-1] - 1.0)
    assert w.value == pytest.approx(_windowed_rms(times, values, times[-1], 1.0), rel=1e-12)


def test_rms_window_holds_at_most_twice_max_samples_for_any_sample_times():
    # Stamps 1 us apart (a source whose stamps advance at any pace): ~1e6 samples a window.
    # Held, they grew with every sample for the window's 1e6; merged within a quantum of
    # window / MAX_SAMPLES, at most about 2 MAX_SAMPLES stay, and the RMS is within about
    # 1 / MAX_SAMPLES of the exact one.
    w = RmsWindow(0.1)
    n = 150_000
    times = [k * 1e-6 for k in range(n)]
    values = [1.0 + (k // 5000) % 2 for k in range(n)]  # 1 and 2 in 5 ms stretches
    most = 0
    for t, x in zip(times, values):
        w.add(t, x)
        most = max(most, len(w._samples))
    assert RmsWindow.MAX_SAMPLES < most <= 2 * RmsWindow.MAX_SAMPLES + 2
    exact = _windowed_rms(times, values, times[-1], 0.1)
    # A merged entry stays at most one quantum too long: 1 / MAX_SAMPLES of the window's
    # weight, of a square within 1..4 times the mean one.
    assert w.value == pytest.approx(exact, rel=2.0 / RmsWindow.MAX_SAMPLES)
