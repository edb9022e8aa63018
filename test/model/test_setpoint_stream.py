"""SetpointStream: states, ticks, pause / resume / stop, goals, the hold, clock jumps, no ROS.

The stream runs on an explicit node clock here (integer ns, one period a tick), so every
set-point it owes is known: they lie on the grid without a gap, follow the plan at its own
time (the plan sampled directly is the second method), and their rates are the finite
differences of their directions.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings as hsettings, strategies as st

from orthowrist_ros.interface import Setpoint, stamp_pair_nanoseconds
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.setpoint_stream import (
    BUSY, CLOCK_JUMP, HOLDING, HOME, IDLE, MAX_REPLANS, MOVING, NOT_RUNNING, PAUSED,
    PLAN_REFUSED, PLAN_STARTED, PREFLIGHT, SCALING_FALLBACK, SetpointStream, START_WAIT_OVER,
    TRANSITIONS)
from orthowrist_ros.model.stream_settings import StreamSettings
from orthowrist_ros.model.limits import JointLimits
from orthowrist_ros.model.moves import point_to_point

PERIOD = 1_000_000  # [ns]: 1 kHz
T0 = 10 ** 12  # node clock at the grid's start [ns]
WRIST = default_parameters()
# trajectory_node's defaults (its SPECS), spelled out: the model knows no ROS parameters.
VALUES = {
    'trajectory': 'two', 'radius': 0.15, 'gamma': math.radians(45.0), 'speed': 1.0,
    'revolutions': 0.05, 'form': 'intended',
    'waypoints': [0.0, 0.0, -1.0, 0.5, 0.0, -0.8660254037844386, 0.0, 0.0, -1.0],
    'ramp_acceleration': 5.0, 'ramp_jerk': 250.0, 'move_velocity': 3.0,
    'move_acceleration': 40.0, 'move_jerk': 1500.0, 'pause_acceleration': 4.0,
    'pause_jerk': 40.0, 'max_backlog': 0.5, 'goal_interval': 0.02,
    'max_joint_acceleration': 1.0e4, 'start_subscribers': 0, 'start_wait': 2.0, 'rate': 1000.0,
}


def _settings(**changes) -> StreamSettings:
    return StreamSettings.from_values({**VALUES, **changes}, WRIST)


def _at_tilt(tilt: float, azimuth: float):
    return (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
            -math.cos(tilt))


class _Clock:
    """The stream ticked one period at a time on its own node clock; what it sent."""

    def __init__(self, stream: SetpointStream, now: int = T0) -> None:
        self.stream, self.now = stream, now
        self.sent = []  # every Setpoint
        self.states = [stream.state]

    def run(self, count: int = 1, until=None, step: int = PERIOD) -> bool:
        for _ in range(count):
            if until is not None and until():
                return True
            self.now += step
            self.sent += self.stream.tick(self.now)
            self.stream.plan_pending_goal(self.now)
            self.stream.plan_step()
            self.states.append(self.stream.state)
        return until is None or until()

    def stamps(self) -> np.ndarray:
        return np.array([stamp_pair_nanoseconds(p.stamp) for p in self.sent])

    def directions(self) -> np.ndarray:
        return np.array([p.v for p in self.sent])


def _stream(**changes) -> SetpointStream:
    return SetpointStream(_settings(**changes), PERIOD, T0, max_catch_up=5)


def _kinds(stream) -> list:
    return [e.kind for e in stream.take_events()]


def test_idle_streams_nothing_and_a_start_follows_the_plan_at_its_own_time():
    stream = _stream()
    clock = _Clock(stream)
    assert clock.run(10) and clock.sent == [] and stream.state == IDLE
    assert stream.start() is None and stream.state == MOVING
    assert _kinds(stream) == [PLAN_STARTED]
    plan = stream.plan
    clock.now += 7 * PERIOD  # a start from idle owes nothing: the last tick due only
    assert clock.run(20_000, lambda: stream.state == HOLDING)
    assert int(clock.stamps()[0]) == T0 + 18 * PERIOD  # the first tick after the start
    assert np.all(np.diff(clock.stamps()) == PERIOD)  # on the grid, no gap
    assert all(isinstance(p, Setpoint) and len(p.stamp) == 2 for p in clock.sent)
    # The set-point of tick k is the plan at k periods (the approach from HOME, then Traj II).
    k = np.arange(len(clock.sent) - 1)
    want = np.array([plan.sample_point(t)[0] for t in k * PERIOD * 1e-9])
    assert np.allclose(clock.directions()[:-1], want, rtol=0.0, atol=1e-9)
    assert np.allclose(clock.directions()[0], HOME, atol=1e-12)
    # Held at the end, with zero motion, for as long as it ticks.
    end = plan.sample_point(plan.duration)[0]
    clock.run(5)
    for p in clock.sent[-6:]:
        assert p.v == pytest.approx(end, abs=1e-12) and p.vd == p.vdd == (0.0, 0.0, 0.0)


def test_the_set_points_do_not_depend_on_when_the_clock_started():
    # A node clock of the wall (2026, 1.8e18 ns) and one near zero (sim time): the same plan
    # gives the same set-points to the bit. Float seconds of the epoch are 2^-22 s apart,
    # which moved the plan's time, and the joint set-points by up to ~3e-6 rad.
    def run(start, jump_to=None):
        stream = SetpointStream(_settings(), PERIOD, start, max_catch_up=5)
        clock = _Clock(stream, start)
        assert stream.start() is None
        clock.run(600)
        if jump_to is not None:  # sim time switched off: on to the wall clock
            clock.now = jump_to
        stream.pause(clock.now)  # a rate change, on the same time line
        clock.run(400)
        return [(p.v, p.vd, p.vdd) for p in clock.sent], clock.stamps() - clock.stamps()[0]
    wall, wall_stamps = run(1_798_182_000 * 10**9 + 123_457)
    near_zero, stamps = run(PERIOD)
    assert np.array_equal(wall_stamps, stamps) and len(wall) == 1000
    assert wall == near_zero
    # The same after a jump from sim time to the wall clock, whatever the wall's time.
    one = run(PERIOD, jump_to=1_798_182_000 * 10**9 + 77)[0]
    assert one == run(PERIOD, jump_to=1_798_999_000 * 10**9 + 312_345)[0]
    assert len(one) == 1000 and one[:600] == near_zero[:600]


def _rates_are_the_differences(sent) -> None:
    # vd of each set-point against the central difference of the directions (second method).
    v = np.array([p.v for p in sent])
    vd = np.array([p.vd for p in sent])
    diff = (v[2:] - v[:-2]) / (2 * PERIOD * 1e-9)
    assert np.allclose(vd[1:-1], diff, rtol=0.0, atol=2e-3 * max(1.0, np.abs(vd).max()))


def test_pause_resume_and_stop_on_the_path_are_smooth():
    stream = _stream(revolutions=3.0)
    clock = _Clock(stream)
    assert stream.stop(clock.now) == 'nothing to stop (idle)'
    assert stream.pause(clock.now).kind == NOT_RUNNING
    assert stream.resume(clock.now).kind == NOT_RUNNING
    assert stream.start() is None
    assert clock.run(5000, lambda: stream.path.s > 1.2)
    assert stream.start().kind == BUSY
    n = len(clock.sent)
    assert stream.pause(clock.now) is None and stream.state == MOVING  # slowing down
    assert clock.run(5000, lambda: stream.state == PAUSED)
    _rates_are_the_differences(clock.sent[n - 5:])
    rest = len(clock.sent)
    clock.run(20)
    held = clock.directions()[rest:]
    assert np.allclose(held, held[0], rtol=0.0, atol=1e-12)
    assert stream.path.rate == 0.0
    assert stream.resume(clock.now) is None and stream.state == MOVING
    assert clock.run(5000, lambda: stream.path.rate > 1.0 - 1e-9)
    _rates_are_the_differences(clock.sent[rest:])
    assert stream.stop(clock.now) is None
    assert clock.run(5000, lambda: stream.state == HOLDING)
    assert stream.path.s < stream.plan.duration  # stopped early, on the path
    _rates_are_the_differences(clock.sent[rest:])
    assert np.all(np.diff(clock.stamps()) == PERIOD)
    assert SCALING_FALLBACK not in _kinds(stream)


def test_every_change_of_state_is_one_of_the_transitions():
    assert all(IDLE not in targets for targets in TRANSITIONS.values())
    assert set(TRANSITIONS) == {IDLE, MOVING, PAUSED, HOLDING}
    stream = _stream(revolutions=0.2)
    clock = _Clock(stream)
    stream.start()
    clock.run(300)
    stream.pause(clock.now)
    clock.run(2000, lambda: stream.state == PAUSED)
    stream.stop(clock.now)  # from rest: holds at once, where it paused
    clock.run(2000, lambda: stream.state == HOLDING)
    states = clock.states
    assert states[0] == IDLE and HOLDING in states and PAUSED in states
    for a, b in zip(states, states[1:]):
        assert a == b or b in TRANSITIONS[a], (a, b)


def test_a_refused_plan_sends_nothing_and_says_why():
    stream = _stream(gamma=math.radians(80.0))
    clock = _Clock(stream)
    refusal = stream.start()
    assert refusal.kind == PREFLIGHT and 'leaves the workspace' in refusal
    events = stream.take_events()
    assert [e.kind for e in events] == [PLAN_REFUSED] and events[0].text == str(refusal)
    assert clock.run(50) and clock.sent == [] and stream.state == IDLE


def test_a_goal_is_taken_once_per_interval_planned_a_step_per_tick_and_reached():
    stream = _stream(trajectory='none', goal_interval=0.02)
    clock = _Clock(stream)
    assert stream.start().kind == PREFLIGHT  # no trajectory of its own
    start, a, b = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5), _at_tilt(0.5, -1.0)
    stream.hold(start)
    assert stream.state == HOLDING and stream.current_direction() == start
    stream.offer_goal(a)
    stream.offer_goal(b)  # the newest wins
    assert stream.goals.superseded_goals == 1
    n = len(clock.sent)
    assert clock.run(1) and stream.planning and stream.goals.goals_taken == 1
    assert clock.run(1000, lambda: stream.state == MOVING)
    planned = len(clock.sent) - n
    assert planned >= 3  # built, then checked in stages: ticks, not one call
    assert np.allclose(clock.directions()[n:-1], start, rtol=0.0, atol=0.0)  # held meanwhile
    want = point_to_point(start, b, JointLimits(3.0, 40.0, 1500.0), WRIST.max_tilt)
    assert stream.plan.duration == want.duration
    assert clock.run(10_000, lambda: stream.state == HOLDING)
    assert clock.sent[-1].v == pytest.approx(b, abs=1e-9)
    goals = stream.goals
    assert (goals.goals_started, goals.goals_refused, goals.pending) == (1, 0, None)
    # A goal while a plan runs: the plan stops on the path, the move is planned at rest.
    stream.offer_goal(a)
    assert clock.run(1000, lambda: stream.state == MOVING)
    stream.offer_goal(start)
    assert clock.run(1) and stream.goals.pending == start  # inside goal_interval: kept
    assert clock.run(30, lambda: stream.goals.pending is None)  # taken after goal_interval
    assert stream.goals.queued == start and stream.path.changing == 'goal'
    assert clock.run(20_000, lambda: stream.state == HOLDING and not stream.planning
                     and stream.goals.queued is None)
    assert clock.sent[-1].v == pytest.approx(start, abs=1e-9)
    assert np.all(np.diff(clock.stamps()) == PERIOD)
    assert (goals.goals_taken, goals.goals_started, goals.goals_refused) == (3, 3, 0)


def test_a_pause_drops_a_goal_queued_behind_its_stop():
    stream = _stream(trajectory='none', goal_interval=0.0)
    clock = _Clock(stream)
    stream.hold(_at_tilt(0.0, 0.0))
    stream.offer_goal(_at_tilt(0.6, 2.5))
    assert clock.run(1000, lambda: stream.state == MOVING)
    clock.run(20)
    stream.offer_goal(_at_tilt(0.3, 0.2))
    clock.run(1)
    assert stream.goals.queued is not None
    assert stream.pause(clock.now) is None
    assert stream.goals.queued is None and stream.goals.superseded_goals == 1
    assert clock.run(10_000, lambda: stream.state == PAUSED)


def test_a_drive_that_cannot_follow_pauses_a_plan_at_speed_only():
    stream = _stream(revolutions=3.0)
    clock = _Clock(stream)
    assert not stream.pause_for_drive(clock.now)  # idle: nothing to pause
    stream.start()
    clock.run(500)
    stream.offer_goal(_at_tilt(0.3, 0.0))
    assert stream.pause_for_drive(clock.now) and stream.goals.pending is None
    assert not stream.pause_for_drive(clock.now)  # pausing already
    assert clock.run(10_000, lambda: stream.state == PAUSED)


def test_a_clock_jump_re_anchors_the_grid_and_the_plan_goes_on_from_its_time():
    stream = _stream(revolutions=3.0)
    clock = _Clock(stream)
    stream.start()
    clock.run(1000)
    stream.take_events()
    s, sent = stream.path.s, len(clock.sent)
    for jump in (-5 * 10 ** 9, 60 * 10 ** 9):  # a replay started over; far on
        clock.now += jump
        clock.run(1)
        events = stream.take_events()
        assert [e.kind for e in events] == [CLOCK_JUMP]
        assert ('back' if jump < 0 else 'forward') in events[0].text
        assert stream.path.s == pytest.approx(s + PERIOD * 1e-9, abs=1e-12)  # one period on
        s = stream.path.s
        assert stamp_pair_nanoseconds(clock.sent[-1].stamp) <= clock.now
        sent = len(clock.sent)
        clock.run(10)
        assert len(clock.sent) == sent + 10 and stream.path.s == pytest.approx(
            s + 10 * PERIOD * 1e-9, abs=1e-9)
        s = stream.path.s
    assert stream.grid.jumps == 2 and stream.grid.skipped == 0


def test_a_stall_is_caught_up_a_burst_at_a_time_and_a_long_one_skipped():
    stream = _stream(revolutions=3.0, max_backlog=0.1)
    clock = _Clock(stream)
    stream.start()
    clock.run(10)
    n = len(clock.sent)
    clock.run(1, step=20 * PERIOD)  # a stall: 5 ticks a callback, oldest first
    assert len(clock.sent) == n + 5
    assert clock.run(100, lambda: stamp_pair_nanoseconds(clock.sent[-1].stamp) == clock.now)
    assert np.all(np.diff(clock.stamps()) == PERIOD) and stream.grid.skipped == 0
    clock.run(1, step=200 * PERIOD)  # beyond max_backlog: on to the last tick due, counted
    assert stream.grid.skipped > 0
    assert stamp_pair_nanoseconds(clock.sent[-1].stamp) == clock.now


def test_the_start_wait_holds_the_first_set_point_bounded():
    stream = _stream(start_subscribers=2, start_wait=0.01)
    have = [1]
    stream.start()
    now = T0
    for _ in range(5):
        now += PERIOD
        assert stream.tick(now, lambda: have[0]) == []
    have[0] = 2  # the second subscriber matched: the stream goes out
    now += PERIOD
    assert len(stream.tick(now, lambda: have[0])) == 1 and stream.start_wait_timeouts == 0
    stream = _stream(start_subscribers=2, start_wait=0.01)
    stream.start()
    stream.take_events()
    now, sent = T0, []
    while not sent:
        now += PERIOD
        sent = stream.tick(now, lambda: 1)
    assert now - T0 > 0.01e9 and stream.start_wait_timeouts == 1
    events = stream.take_events()
    assert [e.kind for e in events] == [START_WAIT_OVER] and '1 of 2' in events[0].text


def test_a_goal_replanned_past_max_replans_is_planned_whole():
    stream = _stream(trajectory='none')
    clock = _Clock(stream)
    start, goal = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5)
    stream.hold(start)
    stream.offer_goal(goal)
    clock.run(1)
    for change in range(MAX_REPLANS + 1):
        assert stream.planning and stream.state == HOLDING, change
        stream.configure(_settings(trajectory='none', move_velocity=0.4 + 0.01 * change))
        stream.replan_goal()
        if change < MAX_REPLANS:
            assert stream.planning and stream.goals.replans == change + 1
    assert not stream.planning and stream.state == MOVING
    want = point_to_point(start, goal, JointLimits(0.4 + 0.01 * MAX_REPLANS, 40.0, 1500.0),
                          WRIST.max_tilt)
    assert stream.plan.duration == want.duration
    assert stream.goals.goals_started == 1 and stream.goals.superseded_plans == 0


_OPS = st.lists(st.tuples(st.sampled_from(['goal', 'ticks', 'start', 'stop', 'pause',
                                           'resume', 'go_to', 'drive']),
                          st.integers(0, 300), st.floats(0.05, 0.9)), min_size=1, max_size=14)


@hsettings(max_examples=40, deadline=None)
@given(ops=_OPS)
def test_any_interleaving_keeps_the_grid_the_transitions_and_the_goals(ops):
    stream = _stream(goal_interval=0.005)
    clock = _Clock(stream)
    stream.hold(_at_tilt(0.2, 0.0))
    offered = 0
    for op, count, x in ops:
        if op == 'goal':
            stream.offer_goal(_at_tilt(x, 7.0 * x))
            offered += 1
        elif op == 'start':
            stream.start()
        elif op == 'stop':
            stream.stop(clock.now)
        elif op == 'pause':
            stream.pause(clock.now)
        elif op == 'resume':
            stream.resume(clock.now)
        elif op == 'go_to':
            stream.go_to(_at_tilt(x, -3.0 * x))
        elif op == 'drive':
            stream.pause_for_drive(clock.now)
        for _ in range(count if op == 'ticks' else 1):
            clock.run(1)
            if stream.planning:
                assert stream.state == HOLDING
                assert clock.sent[-1].v == stream.hold_point[0]
        g = stream.goals
        where = (g.pending is not None) + (g.queued is not None) + (g.planning is not None)
        assert offered == where + g.goals_started + g.goals_refused + g.superseded_goals \
            + g.superseded_plans
    if stream.running:
        stream.resume(clock.now)
    assert clock.run(20_000, lambda: stream.state == HOLDING and not stream.planning
                     and stream.goals.pending is None)
    assert np.all(np.diff(clock.stamps()) == PERIOD)
    states = clock.states
    for a, b in zip(states, states[1:]):
        assert a == b or b in TRANSITIONS[a], (a, b)


def test_play_starts_a_plan_checked_elsewhere_at_the_next_tick_and_drops_goals():
    # A FollowJointTrajectory goal's plan, checked by the action: played from any state.
    stream = _stream(revolutions=1.0)
    clock = _Clock(stream)
    assert stream.start() is None and clock.run(50)
    stream.offer_goal(_at_tilt(0.2, 0.0))  # kept for a tick to take
    move = point_to_point(stream.current_direction(), _at_tilt(0.3, 1.0), JointLimits())
    stream.play(move)
    assert stream.state == MOVING and stream.plan is move and stream.goals.pending is None
    assert _kinds(stream)[-1] == PLAN_STARTED
    n = len(clock.sent)
    clock.run(1)
    assert clock.sent[n].v == pytest.approx(move.sample_point(0.0)[0], abs=1e-12)
    assert clock.run(20_000, lambda: stream.state == HOLDING)
    assert clock.sent[-1].v == pytest.approx(move.sample_point(move.duration)[0], abs=1e-12)
    assert np.all(np.diff(clock.stamps()) == PERIOD)  # on the grid, no gap


class _Failing:
    """A plan whose sampling raises from `after` [s] of its time on (a numeric failure)."""

    name = 'failing'

    def __init__(self, plan, after: float) -> None:
        self.plan, self.after, self.duration = plan, after, plan.duration

    def sample_point(self, t: float):
        if t >= self.after:
            raise FloatingPointError('the plan cannot be sampled')
        return self.plan.sample_point(t)


def test_a_plan_that_raises_while_played_holds_at_the_last_set_point():
    stream = _stream()
    clock = _Clock(stream)
    move = point_to_point(HOME, _at_tilt(0.3, 1.0), JointLimits())
    stream.play(_Failing(move, 0.5 * move.duration))
    assert clock.run(20_000, lambda: stream.state == HOLDING)  # bounded, never raising
    last_moving = clock.sent[-2]
    held = clock.sent[-1]
    assert held.v == last_moving.v and held.vd == (0.0, 0.0, 0.0)
    kinds = _kinds(stream)
    assert PLAN_REFUSED in kinds
    clock.run(5)  # and it holds there
    assert all(p.v == held.v for p in clock.sent[-5:])
    states = clock.states
    for a, b in zip(states, states[1:]):
        assert a == b or b in TRANSITIONS[a], (a, b)


def _narrowed(max_tilt: float) -> StreamSettings:
    # trajectory_node's settings after a peer's change of workspace.max_tilt (model_sync).
    return StreamSettings.from_values(VALUES, dataclasses.replace(WRIST, max_tilt=max_tilt))


def _tilts(clock) -> np.ndarray:
    return np.arccos(np.clip(-clock.directions()[:, 2], -1.0, 1.0))


def test_a_cone_narrowed_under_a_running_plan_it_leaves_stops_it_inside_the_cone():
    stream = _stream()
    clock = _Clock(stream)
    target = _at_tilt(1.0, 0.5)  # inside the 75 deg cone, outside a 0.6 rad one
    assert stream.go_to(target) is None
    _kinds(stream)
    clock.run(50)  # under way, still near HOME
    assert _tilts(clock).max() < 0.05
    stream.configure(_narrowed(0.6))
    assert clock.run(20_000, lambda: stream.state == HOLDING)
    refused = [e.text for e in stream.take_events() if e.kind == PLAN_REFUSED]
    assert len(refused) == 1 and 'narrowed while it ran' in refused[0]
    assert 'limit 34.377 deg' in refused[0]  # the check's own words: where and the limit
    # Stopped on the path inside the narrower cone, well before the target.
    assert _tilts(clock).max() < 0.6
    _rates_are_the_differences(clock.sent)
    assert all(b == a or b in TRANSITIONS[a] for a, b in zip(clock.states, clock.states[1:]))


def test_a_cone_narrowed_or_widened_that_the_rest_of_the_plan_keeps_to_changes_nothing():
    stream, twin = _stream(), _stream()
    clocks = [_Clock(stream), _Clock(twin)]
    for s in (stream, twin):
        assert s.go_to(_at_tilt(0.5, 0.5)) is None
    for c in clocks:
        c.run(50)
    stream.configure(_narrowed(0.6))  # the plan ends at 0.5 rad: still inside
    stream.configure(_narrowed(1.4))
    stream.configure(_narrowed(0.3))  # outside, but widened again before the next tick
    stream.configure(_narrowed(1.3))
    for c in clocks:
        assert c.run(20_000, lambda: c.stream.state == HOLDING)
    assert PLAN_REFUSED not in _kinds(stream)
    assert np.array_equal(clocks[0].directions(), clocks[1].directions())
