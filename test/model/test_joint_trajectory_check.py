"""JointTrajectory.check_steps and StepwisePlan.checked_by: a goal's check a chunk at a time.

The chunked check must give what the one-shot check() gives (the same verdict, the same
error_string naming segment, joint, value and limit) whatever the chunk, on random
trajectories that pass and that fail; and check() must refuse at the first failure in time
that a second method finds (every sample and every rate step evaluated at once, brute force).
A step costs one stage of one chunk: the sampling and the kinematic limits, the passive
joints' motion, the inverse dynamics.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from orthowrist_ros.model import joint_trajectory as jt
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.dynamics import inverse_dynamics, WristModel
from orthowrist_ros.model.joint_trajectory import (
    ActuatorState, JointTrajectory, TrajectoryPoint as P)
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.stepwise_plan import GOAL_CHECK_CHUNK, StepwisePlan

MODEL = WristModel.from_parameters(default_parameters())
# [Hz]: few samples a trajectory, many chunks of a few samples; a power of 2, so that points
# drawn on the sample grid fall on samples exactly (and on the chunks' ends).
RATE = 256.0


def _limits(max_tilt=math.radians(75.0), max_rate=8.5, max_acceleration=60.0,
            max_torque=74.0, model=MODEL):
    return dict(max_tilt=max_tilt, rate=RATE, max_rate=max_rate,
                max_acceleration=max_acceleration, max_torque=max_torque, model=model)


def _drain(steps):
    count = 0
    while True:
        try:
            next(steps)
        except StopIteration as end:
            return end.value, count + 1
        count += 1
        assert count < 100_000


def _stepwise(traj, chunk, **limits):
    plan = StepwisePlan.checked_by(lambda: traj, lambda t: t.check_steps(chunk=chunk, **limits))
    steps = 1
    while not plan.step():
        steps += 1
        assert steps < 100_000
    return plan.result, steps


@st.composite
def trajectories(draw):
    """Random goals: 1 - 5 points, linear, cubic or quintic, some beyond a limit."""
    n = draw(st.integers(1, 5))
    kind = draw(st.sampled_from(['linear', 'cubic', 'quintic']))
    if draw(st.booleans()):  # on the sample grid: a rate step at a sample, a chunk's end
        times = np.cumsum(draw(st.lists(st.integers(5, 384), min_size=n, max_size=n))) / RATE
    else:
        times = np.cumsum(draw(st.lists(st.floats(0.02, 1.5), min_size=n, max_size=n)))
    # Up to 1.4 rad: beyond the cone (75 deg) for some; short segments: beyond the rates.
    angle = st.one_of(st.floats(-0.4, 0.4), st.floats(-1.4, 1.4))
    points = []
    for i, t in enumerate(times):
        q = (draw(angle), draw(angle))
        last = i == n - 1
        qd = () if kind == 'linear' else (0.0, 0.0) if last else (
            draw(st.floats(-1.0, 1.0)), draw(st.floats(-1.0, 1.0)))
        qdd = (draw(st.floats(-5.0, 5.0)), draw(st.floats(-5.0, 5.0))) \
            if kind == 'quintic' else ()
        points.append(P(float(t), q, qd, qdd))
    rate = st.one_of(st.just(0.0), st.floats(-0.5, 0.5))
    before = ActuatorState((draw(st.floats(-0.3, 0.3)), draw(st.floats(-0.3, 0.3))),
                           (draw(rate), draw(rate)))
    offset = draw(st.sampled_from([0.0, 0.0, -8.0 / RATE, 16.0 / RATE]))
    return JointTrajectory(points, before, offset)


limit_sets = st.fixed_dictionaries({
    'max_acceleration': st.sampled_from([5.0, 60.0, 1.0e4]),
    'max_torque': st.sampled_from([0.5, 74.0, 1.0e3]),
    'max_rate': st.sampled_from([1.0, 8.5]),
    'max_tilt': st.sampled_from([math.radians(75.0), math.radians(20.0)]),
})


@settings(max_examples=150, deadline=None)
@given(traj=trajectories(), chunk=st.integers(1, 40), limits=limit_sets,
       start=st.sampled_from([None, 0.01, math.inf]))
def test_the_chunked_check_gives_the_one_shot_verdict_and_words(traj, chunk, limits, start):
    where = [] if start is None else [('measured', (0.0, 0.0)), ('streamed', traj.before.q)]
    kw = dict(_limits(**limits), where=where,
              start_tolerance=math.inf if start is None else start)
    whole = traj.check(**kw)
    chunked, _ = _drain(traj.check_steps(chunk=chunk, **kw))
    assert chunked == whole  # the same text (a Refusal is its error_string) or both None
    assert getattr(chunked, 'code', None) == getattr(whole, 'code', None)
    stepped, _ = _stepwise(traj, chunk, **kw)
    assert stepped == whole


def _first_failure_brute_force(traj, max_tilt, rate, max_rate, max_acceleration, max_torque,
                               model):
    # The second method: every sample at once, every rate step from its definition (the
    # rates just after a time less those just before it, by finite difference over
    # 1e-9 s); the time of the first failure and what failed, or None.
    n = traj.samples(rate)
    t = np.minimum(np.arange(n) / rate, traj.duration)  # the ticks, and the end
    q, qd, qdd = traj.sample(t)
    v = kin.forward_kinematics(q)
    tilt = np.arccos(np.clip(-v[:, 2], -1.0, 1.0))
    tau = inverse_dynamics(model, q, qd, qdd)
    bad = (~(tilt < max_tilt) | ~(np.abs(qd) <= max_rate).all(1)
           | ~(np.abs(qdd) <= max_acceleration).all(1) | ~(np.abs(tau) <= max_torque).all(1))
    failures = []
    if bad.any():
        failures.append((float(t[np.flatnonzero(bad)[0]]), 1, 'sample'))
    corners = [0.0] + [traj.times[i] for i in range(len(traj.points)) if 0.0 < traj.times[i]]
    h = 1e-9
    for c in corners:
        if c > traj.duration:
            continue
        after = traj.sample(np.array([c]))[1][0] if c < traj.duration else traj._end[1]
        before = np.asarray(traj.before.qd) if c == 0.0 else traj.sample(
            np.array([c - h]))[1][0] + h * traj.sample(np.array([c - h]))[2][0]
        if not (np.abs(after - before) * rate <= max_acceleration * (1 + 1e-6)).all():
            failures.append((c, 0, 'step'))
    return min(failures) if failures else None


@settings(max_examples=150, deadline=None)
@given(traj=trajectories(), limits=limit_sets)
def test_the_check_refuses_at_the_first_failure_a_second_method_finds(traj, limits):
    kw = _limits(**limits)
    refusal = traj.check(**kw)
    truth = _first_failure_brute_force(traj, **kw)
    if truth is None:
        assert refusal is None
        return
    # Near a limit the two methods may differ by rounding: only clear cases are compared.
    margin = dict(max_rate=kw['max_rate'] * (1 + 1e-6),
                  max_acceleration=kw['max_acceleration'] * (1 + 1e-3),
                  max_torque=kw['max_torque'] * (1 + 1e-6),
                  max_tilt=kw['max_tilt'] + 1e-9)
    assume(_first_failure_brute_force(traj, **dict(kw, **margin)) == truth)
    assert refusal is not None and refusal.code == jt.INVALID_GOAL
    t = float(refusal.message.split('t = ')[1].split(' s')[0])
    assert t == pytest.approx(truth[0], abs=1e-4), (refusal.message, truth)
    assert ('rate steps by' in refusal.message) == (truth[2] == 'step'), (refusal, truth)


def _long(seconds=3.0, q_end=(0.3, -0.2)):
    return JointTrajectory([P(seconds, q_end, (0.0, 0.0))], ActuatorState((0.0, 0.0)))


def test_a_step_is_one_stage_of_one_chunk():
    traj = _long()
    n = traj.samples(RATE)
    for chunk in (1, 7, GOAL_CHECK_CHUNK, n, 10 * n):
        chunks = math.ceil(n / chunk)
        # With a model: the sampling and kinematic limits, the passive joints, the dynamics.
        assert _drain(traj.check_steps(chunk=chunk, **_limits())) == (None, 3 * chunks)
        assert _drain(traj.check_steps(chunk=chunk, **_limits(model=None))) == (None, chunks)
        # checked_by: the build first.
        assert _stepwise(traj, chunk, **_limits()) == (None, 1 + 3 * chunks)


@pytest.mark.parametrize('chunk', [1, 2, 3, 128, 256, 257, 258, 1000])
def test_a_rate_step_at_a_chunks_last_sample_is_checked_with_that_chunk(chunk):
    # Linear segments from a wrist moving at the first one's rate: q' steps by 0.1 rad/s at
    # point 0 (t = 1 s, sample 256), 25.6 rad/s^2 over one period, beyond 20; then at the
    # last point. The chunk ending at sample 256 must see the step at point 0.
    moving = ActuatorState((0.0, 0.0), (0.1, 0.0))
    traj = JointTrajectory([P(1.0, (0.1, 0.0)), P(2.0, (0.3, 0.0))], moving)
    kw = _limits(max_acceleration=20.0)
    whole = traj.check(**kw)
    assert whole.startswith('at point 0 (t = 1.0000 s): actuator_1 rate steps by 0.1 rad/s')
    assert _drain(traj.check_steps(chunk=chunk, **kw))[0] == whole


def test_a_failure_in_a_late_chunk_ends_the_check_there_and_earlier_chunks_pass():
    # Out to 1.3 rad on both actuators: the cone (75 deg) is left late in the trajectory.
    traj = JointTrajectory([P(2.0, (1.3, 1.3), (0.0, 0.0))], ActuatorState((0.0, 0.0)))
    whole = traj.check(**_limits())
    assert whole is not None and 'leaves the workspace cone' in whole
    t = float(whole.message.split('t = ')[1].split(' s')[0])
    sample = round(t * RATE)
    chunk = 10
    refusal, steps = _drain(traj.check_steps(chunk=chunk, **_limits()))
    assert refusal == whole
    # The chunks before the failing sample's, three steps each; the failing chunk one step
    # (its failure at its first sample) or three (the samples before it checked for torque).
    before, at = divmod(sample, chunk)
    assert steps == 3 * before + (1 if at == 0 else 3)


def test_refusals_before_any_sample_take_one_step():
    traj = _long()
    refusal, steps = _drain(traj.check_steps(where=[('measured', (0.05, 0.0))],
                                             start_tolerance=0.01, **_limits()))
    assert steps == 1 and refusal.startswith('the trajectory starts 0.05 rad from')
    long = JointTrajectory([P(2000.0, (0.1, 0.0), (0.0, 0.0))], ActuatorState((0.0, 0.0)))
    refusal, steps = _drain(long.check_steps(**dict(_limits(), rate=1000.0)))
    assert steps == 1 and 'more than the 1000000 a check samples' in refusal


@pytest.mark.parametrize('chunk', [0, -3, 2.5, True])
def test_a_chunk_that_is_not_a_positive_count_is_refused(chunk):
    with pytest.raises(ValueError, match='chunk must be a positive number'):
        next(_long().check_steps(chunk=chunk, **_limits()))


def test_a_stepwise_check_done_or_refused_takes_no_further_step():
    plan = StepwisePlan.checked_by(_long, lambda t: t.check_steps(**_limits(max_torque=0.01)))
    while not plan.step():
        pass
    assert 'torque (inverse dynamics, no load)' in plan.result
    with pytest.raises(RuntimeError, match='already refused or done'):
        plan.step()

    def build():
        raise ValueError('no trajectory')
    plan = StepwisePlan.checked_by(build, lambda t: t.check_steps(**_limits()))
    with pytest.raises(ValueError, match='no trajectory'):
        plan.step()
    with pytest.raises(RuntimeError):
        plan.step()
