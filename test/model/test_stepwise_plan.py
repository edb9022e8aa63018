"""StepwisePlan and check_steps: the pre-flight a chunk at a time, as check() does it whole.

A chunked pre-flight must refuse exactly what check() refuses, with the same words (the same
sample, time and value), whatever the chunk; pass exactly what check() passes; and take one
build step plus one step per chunk.
"""

import math

import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.limits import JointLimits, MotionLimits, RampLimits
from orthowrist_ros.model.moves import point_to_point, Sequence_, waypoints
from orthowrist_ros.model.path_laws import traj_one, traj_two
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.stepwise_plan import GOAL_CHECK_CHUNK, StepwisePlan

MAX_TILT = math.radians(50.0)
RATE = 1000.0


def _at(tilt, azimuth):
    return (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
            -math.cos(tilt))


def _limits(max_torque=None):
    params = default_parameters()
    act = params.actuators
    return MotionLimits(act.max_joint_speed, 1.0e4,
                        act.max_torque if max_torque is None else max_torque,
                        WristModel.from_parameters(params))


def _move(a, b):
    return point_to_point(a, b, JointLimits(), MAX_TILT, check_path=False)


INSIDE = (_at(0.3, 0.2), _at(0.6, 2.5))  # a move well inside the cone
BULGING = (_at(MAX_TILT - 2e-4, 3.665), _at(MAX_TILT - 2e-4, 3.403))  # leaves it between


def _steps(plan):
    count = 0
    while not plan.step():
        count += 1
        assert count < 100_000
    return count + 1


def test_a_passing_plan_takes_a_build_step_and_three_steps_per_chunk():
    move = _move(*INSIDE)
    n = max(2, math.ceil(move.duration * RATE) + 1)
    for chunk in (1, 7, GOAL_CHECK_CHUNK, n, 10 * n):
        plan = StepwisePlan(lambda: _move(*INSIDE), MAX_TILT, RATE, _limits(), chunk)
        assert plan.plan is None and plan.steps == 0
        # Build; then per chunk: sample + directions, IK + rate limits, inverse dynamics.
        assert _steps(plan) == 1 + 3 * math.ceil(n / chunk)
        assert plan.plan.duration == move.duration
        with pytest.raises(RuntimeError, match='already refused or done'):
            plan.step()
    # No limits: a step per chunk; limits without a model: two.
    plan = StepwisePlan(lambda: _move(*INSIDE), MAX_TILT, RATE, None, 7)
    assert _steps(plan) == 1 + math.ceil(n / 7)
    kinematic = MotionLimits(10.0, 1e4, 74.0, None)
    plan = StepwisePlan(lambda: _move(*INSIDE), MAX_TILT, RATE, kinematic, 7)
    assert _steps(plan) == 1 + 2 * math.ceil(n / 7)


def _refusal(call):
    with pytest.raises(ValueError) as info:
        call()
    return type(info.value), str(info.value)


@settings(max_examples=25, deadline=None)
@given(chunk=st.integers(1, 400))
def test_a_chunked_preflight_refuses_as_check_does(chunk):
    # The direction leaving the cone, and a torque limit no sample meets: same exception,
    # same words as the whole check.
    for ends, limits in ((BULGING, _limits()), (INSIDE, _limits(max_torque=1e-3))):
        whole = _refusal(lambda: _move(*ends).check(MAX_TILT, RATE, limits))
        plan = StepwisePlan(lambda: _move(*ends), MAX_TILT, RATE, limits, chunk)
        assert _refusal(lambda: _steps(plan)) == whole
        with pytest.raises(RuntimeError):
            plan.step()


def test_the_refusing_chunk_is_the_one_holding_the_sample():
    ends, limits = BULGING, _limits()
    message = _refusal(lambda: _move(*ends).check(MAX_TILT, RATE, limits))[1]
    sample = int(message.split('(sample ')[1].split()[0])
    chunk = 4
    plan = StepwisePlan(lambda: _move(*ends), MAX_TILT, RATE, limits, chunk)
    assert not plan.step() and plan.stage == 'built'
    for _ in range(sample // chunk):  # the chunks before it pass, three steps each
        assert not plan.step() and plan.stage == 'directions'
        assert not plan.step() and plan.stage == 'kinematics'
        assert not plan.step() and plan.stage == 'chunk'
    # Its steps: the sampling, then (the samples before it might fail a later check) the IK
    # and the inverse dynamics of those; the refusal comes before any step of the next chunk.
    with pytest.raises(kin.WorkspaceError, match=f'sample {sample} of the plan'):
        for _ in range(3):
            assert not plan.step() and plan.stage in ('directions', 'kinematics')
    assert plan.steps == 1 + 3 * (sample // chunk) + (1 if sample % chunk == 0 else 3)


def test_a_build_that_raises_refuses_at_the_first_step():
    def build():
        raise ValueError('ruckig could not plan the move')

    plan = StepwisePlan(build, MAX_TILT, RATE, None)
    with pytest.raises(ValueError, match='ruckig could not'):
        plan.step()
    with pytest.raises(RuntimeError):
        plan.step()


@pytest.mark.parametrize('chunk', [0, -3, 2.5, None, True])
def test_a_chunk_that_is_not_a_positive_count_is_refused(chunk):
    if chunk is True:  # a bool is an int: 1 sample a step, allowed
        StepwisePlan(lambda: _move(*INSIDE), MAX_TILT, RATE, None, chunk)
        return
    with pytest.raises(ValueError, match='chunk must be a positive number'):
        StepwisePlan(lambda: _move(*INSIDE), MAX_TILT, RATE, None, chunk)
    with pytest.raises(ValueError, match='chunk must be a positive number'):
        for _ in _move(*INSIDE).check_steps(MAX_TILT, RATE, None, chunk):
            pass


_RAMP = RampLimits(5.0, 250.0)
_WIDE = math.radians(89.0)


def _plan(kind):
    # Each plan type the node pre-flights: Traj I / II (with a start's approach: Sequence_),
    # the waypoints (a Sequence_ of moves) and a goal's JointMove.
    if kind == 'two':
        return traj_two(0.15, math.radians(45.0), 1.0, 1.0, _RAMP)
    if kind == 'one':
        return traj_one(0.15, 1.0, 'intended', _RAMP, max_tilt=_WIDE)
    if kind == 'waypoints':
        return waypoints([(0.0, 0.0, -1.0), _at(0.5, 0.0), _at(0.5, 1.6), (0.0, 0.0, -1.0)],
                         JointLimits(), _WIDE)
    if kind == 'move':
        return point_to_point(_at(0.1, 0.0), _at(0.7, 2.0), JointLimits(), _WIDE,
                              check_path=False)
    main = _plan(kind.split('+')[0])
    approach = point_to_point(_at(0.2, 1.0), main.sample_point(0.0)[0], JointLimits(),
                              _WIDE, check_path=False)
    return Sequence_([approach, main], name=main.name)


def _first_failure(plan, max_tilt, rate, limits):
    # The second method: the whole plan at once, every check on every sample; the first
    # failing (sample, check, actuator), checks in the order directions, rate, acceleration,
    # torque at one sample. None: it passes.
    from orthowrist_ros.model.dynamics import inverse_dynamics_joints
    import numpy as np
    n = max(2, int(math.ceil(plan.duration * rate)) + 1)
    v, vd, vdd = plan.sample(np.linspace(0.0, plan.duration, n))
    found = []
    try:
        kin.check_directions(v, max_tilt)
    except kin.WorkspaceError as exc:
        found.append((int(str(exc).split('sample ')[1].split()[0]), 0, 0))
    with np.errstate(all='ignore'):
        q, qd, qdd = kin.ik_motion(v, vd, vdd)
        tau = inverse_dynamics_joints(limits.model, q, qd, qdd)
    for stage, (values, bound) in enumerate(((qd[:, :2], limits.max_rate),
                                             (qdd[:, :2], limits.max_acceleration),
                                             (tau, limits.max_torque)), 1):
        bad = np.argwhere(~(np.abs(values) <= bound))
        if bad.size:
            found.append((int(bad[0][0]), stage, int(bad[0][1])))
    return min(found) if found else None


def _names(message, failure):
    # Whether a refusal's words name that failure: its sample, check and actuator.
    sample, stage, actuator = failure
    if stage == 0:
        return f'(sample {sample} of the plan)' in message and 'direction' in message
    what = ('rate', 'acceleration', 'torque')[stage - 1]
    return f'actuator_{actuator + 1} {what} ' in message and f'at sample {sample} (' in message


@settings(max_examples=60, deadline=None)
@given(kind=st.sampled_from(['two', 'one', 'waypoints', 'move', 'two+approach',
                             'one+approach']),
       rate=st.sampled_from([250.0, 1000.0, 2500.0]),
       tilt=st.floats(0.85, 1.1), fractions=st.tuples(*[st.floats(0.3, 1.3)] * 3),
       chunk=st.one_of(st.integers(1, 12), st.integers(13, 5000)))
def test_any_chunk_refuses_at_the_plans_first_failing_sample_as_check_does(
        kind, rate, tilt, fractions, chunk):
    # Limits below the plan's own peaks fail in several checks at different samples, often in
    # different chunks: check() and every chunking name the plan's first failing sample
    # (directions, then rate, acceleration, torque at one sample), not the first chunk's
    # first failing check. A chunk of 128 named an acceleration at sample 2 where check()
    # named a rate at sample 168 of the same move.
    import numpy as np
    plan = _plan(kind)
    base = _limits()
    n = max(2, int(math.ceil(plan.duration * rate)) + 1)
    t = np.linspace(0.0, plan.duration, n)
    v, vd, vdd = plan.sample(t)
    q, qd, qdd = kin.ik_motion(v, vd, vdd)
    from orthowrist_ros.model.dynamics import inverse_dynamics_joints
    tau = inverse_dynamics_joints(base.model, q, qd, qdd)
    max_tilt = min(float(np.arccos(-v[:, 2]).max()) * tilt, math.radians(89.9))
    limits = MotionLimits(float(np.abs(qd[:, :2]).max()) * fractions[0],
                          float(np.abs(qdd[:, :2]).max()) * fractions[1],
                          float(np.abs(tau).max()) * fractions[2], base.model)
    want = _first_failure(plan, max_tilt, rate, limits)
    if want is None:
        plan.check(max_tilt, rate, limits)
        steps = StepwisePlan(lambda: plan, max_tilt, rate, limits, chunk)
        _steps(steps)
        return
    whole = _refusal(lambda: plan.check(max_tilt, rate, limits))
    assert _names(whole[1], want), (whole, want)
    steps = StepwisePlan(lambda: plan, max_tilt, rate, limits, chunk)
    assert _refusal(lambda: _steps(steps)) == whole


@pytest.mark.parametrize('chunk', [128, 7000, 19999, 20000, 20001, 50000])
@pytest.mark.parametrize('fractions', [(1.3, 0.9, 1.3), (0.999, 0.6, 1.3), (1.3, 1.3, 0.9)])
def test_a_plan_over_one_check_chunk_refuses_at_its_first_failing_sample(chunk, fractions):
    # Traj II of 12 revolutions at 2500 Hz: ~33000 samples, two of check()'s own chunks.
    import numpy as np
    from orthowrist_ros.model.dynamics import inverse_dynamics_joints
    plan = traj_two(0.15, math.radians(45.0), 1.0, 12.0, _RAMP)
    rate = 2500.0
    n = max(2, int(math.ceil(plan.duration * rate)) + 1)
    assert n > 20000
    v, vd, vdd = plan.sample(np.linspace(0.0, plan.duration, n))
    q, qd, qdd = kin.ik_motion(v, vd, vdd)
    base = _limits()
    tau = inverse_dynamics_joints(base.model, q, qd, qdd)
    limits = MotionLimits(float(np.abs(qd[:, :2]).max()) * fractions[0],
                          float(np.abs(qdd[:, :2]).max()) * fractions[1],
                          float(np.abs(tau).max()) * fractions[2], base.model)
    want = _first_failure(plan, _WIDE, rate, limits)
    assert want is not None
    whole = _refusal(lambda: plan.check(_WIDE, rate, limits))
    assert _names(whole[1], want), (whole, want)
    steps = StepwisePlan(lambda: plan, _WIDE, rate, limits, chunk)
    assert _refusal(lambda: _steps(steps)) == whole
