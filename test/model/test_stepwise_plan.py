"""StepwisePlan and check_steps: the pre-flight a chunk at a time, as check() does it whole.

A chunked pre-flight must refuse exactly what check() refuses, with the same words (the same
sample, time and value), whatever the chunk; pass exactly what check() passes; and take one
build step plus one step per chunk.
"""

import math

import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model import trajectories as tr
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
    return tr.MotionLimits(act.max_joint_speed, 1.0e4,
                           act.max_torque if max_torque is None else max_torque,
                           WristModel.from_parameters(params))


def _move(a, b):
    return tr.point_to_point(a, b, tr.JointLimits(), MAX_TILT, check_path=False)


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
    kinematic = tr.MotionLimits(10.0, 1e4, 74.0, None)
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
    with pytest.raises(kin.WorkspaceError, match=f'sample {sample} of the plan'):
        plan.step()  # its sampling step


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
