"""A plan's own time (model/path_time.py) on chosen clock times: steady, paused, resumed."""

import math

import pytest

from orthowrist_ros.model.path_time import PathTime


def test_steady_time_advances_with_the_clock():
    path = PathTime()
    assert path.advance(10.0) == (0.0, 1.0, 0.0, None)  # the first call sets the time base
    s, rate, acc, rested = path.advance(10.25)
    assert (s, rate, acc, rested) == (pytest.approx(0.25), 1.0, 0.0, None)


def test_a_pause_slows_to_rest_and_says_so_once_then_resume_speeds_up():
    path = PathTime()
    path.advance(0.0)
    path.advance(1.0)
    assert not path.change_rate(1.0, 0.0, 4.0, 40.0, 'pause')
    assert path.changing == 'pause'
    seen, t = [], 1.0
    while t < 3.0:
        t += 0.001
        s, rate, acc, rested = path.advance(t)
        assert -1e-9 <= rate <= 1.0 + 1e-9 and abs(acc) <= 4.0 + 1e-6
        if rested:
            seen.append((t, rested))
    assert [why for _, why in seen] == ['pause'] and path.rate == 0.0
    stopped_at = path.s
    assert 1.0 < stopped_at < 1.0 + 1.0  # slowed from s' = 1 at <= 4 /s^2: under 1 s more
    path.advance(t + 1.0)
    assert path.s == stopped_at  # at rest: the plan's time stands still
    assert not path.change_rate(t + 1.0, 1.0, 4.0, 40.0, 'resume')
    for k in range(1, 2000):
        path.advance(t + 1.0 + k * 0.001)
    assert path.rate == pytest.approx(1.0) and path.changing is None
    assert path.s > stopped_at


def test_a_change_ruckig_cannot_plan_falls_back_and_a_reset_starts_over():
    path = PathTime()
    path.advance(0.0)
    path.rate = float('nan')  # no state to plan from: the fallback starts from the target
    assert path.change_rate(0.0, 0.0, 4.0, 40.0, 'stop')
    s, rate, _, _ = path.advance(0.1)
    assert rate == 0.0 and math.isfinite(s)
    path.reset()
    assert (path.s, path.rate, path.changing) == (0.0, 1.0, None)


def test_a_change_asked_between_ticks_starts_at_the_last_tick():
    # The service call's clock is ahead of the tick grid: the ticks after it must carry on
    # from where the plan was, not stand still until the clock time of the call.
    path = PathTime()
    path.advance(10.0)
    path.advance(10.001)
    path.change_rate(10.0015, 0.0, 4.0, 40.0, 'pause')
    s, rate, _, _ = path.advance(10.002)
    assert s == pytest.approx(0.002, abs=1e-6) and rate == pytest.approx(1.0, abs=1e-4)
    before = path.s
    s, _, _, _ = path.advance(10.0015)  # a tick grid re-anchored behind: never backwards
    assert s >= before


def test_a_clock_that_jumps_back_is_rebased_and_the_plan_goes_on():
    # The node clock looped back to 0.13 s (a replay under use_sim_time): s held until the
    # clock passed the old times again, which a looping replay never does.
    path = PathTime()
    for k in range(2001):
        path.advance(k * 0.001)
    assert path.s == pytest.approx(2.0)
    path.rebase(0.129)
    for k in range(130, 631):
        path.advance(k * 0.001)
    assert path.s == pytest.approx(2.501)  # one period from the rebase, then 0.5 s


def test_a_rebase_keeps_a_pause_under_way_where_it_was():
    path, reference = PathTime(), PathTime()
    for p in (path, reference):
        p.advance(0.0)
        p.advance(1.0)
        p.change_rate(1.0, 0.0, 4.0, 40.0, 'pause')
        p.advance(1.2)
    path.rebase(50.0)  # far on
    for k in range(1, 1000):
        a = path.advance(50.0 + k * 0.001)
        b = reference.advance(1.2 + k * 0.001)
        assert a[:3] == pytest.approx(b[:3], abs=1e-9)  # s, s', s'' as without the jump
    assert path.rate == reference.rate == 0.0 and path.s == pytest.approx(reference.s)
