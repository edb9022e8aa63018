"""model/joint_trajectory.py against adversarial goals: every bad one refused, none raises.

A goal goes through the model's steps as the action server takes it (actuator_points,
header_refusal, JointTrajectory, check). Hypothesis draws trajectories built to break them:
NaN and infinite values, unsorted or repeated times, no points, velocities and accelerations
of a wrong length, huge and tiny times and values, stamps far off. Each one ends either
refused, with a control_msgs code and an error_string naming where (a point, the start, the
joints), or accepted, and then every set-point the node would play (at its ticks k / rate)
is inside the cone and the limits; no exception and no numpy warning on the way. Targeted
cases: a cone touched between the check's samples, a segment whose interpolation overflows,
a duration whose sample count overflows.
"""

import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import given, HealthCheck, settings, strategies as st

from orthowrist_ros.model import joint_trajectory as jt
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.joint_trajectory import (
    ActuatorState, JointTrajectory, TrajectoryPoint as P)

ACTUATORS = ['actuator_1', 'actuator_2']
MAX_TILT = math.radians(75.0)
RATE = 1000.0
LIMITS = dict(max_tilt=MAX_TILT, rate=RATE, max_rate=6500.0 * 2 * math.pi / 60 / 80,
              max_acceleration=1.0e4, max_torque=74.0)
START_TOLERANCE = 0.1  # [rad]
MODEL = WristModel.from_parameters()
SETTINGS = settings(max_examples=300, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
# Where an error_string says the goal fails: a point, the start, the joints, the header.
WHERE = re.compile(r'point \d+|points \d+ and \d+|(the|its) start|no points|joint|stamped')


def goal_verdict(names, points, before=ActuatorState((0.0, 0.0)), stamp=0.0, now=100.0):
    """The model's verdict on a goal, as the action server reaches it; (refusal, trajectory).

    stamp, now [s] on the node clock (stamp 0: start now); the wrist measured at `before`.
    """
    refusal, actuator = jt.actuator_points(names, points)
    if refusal is not None:
        return refusal, None
    refusal = jt.header_refusal(stamp, actuator[-1].time_from_start, now)
    if refusal is not None:
        return refusal, None
    trajectory = JointTrajectory(actuator, before, stamp - now if stamp != 0.0 else 0.0)
    return trajectory.check(**LIMITS, model=MODEL, where=[('measured', before.q)],
                            start_tolerance=START_TOLERANCE), trajectory


def assert_verdict_holds(names, points, **kwargs):
    """Run goal_verdict with warnings as errors; check the refusal or the accepted plan."""
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        refusal, trajectory = goal_verdict(names, points, **kwargs)
    if refusal is not None:
        assert isinstance(refusal, jt.GoalRefusal)
        assert refusal.code in (jt.INVALID_GOAL, jt.INVALID_JOINTS, jt.OLD_HEADER_TIMESTAMP)
        assert WHERE.search(refusal.message), refusal.message
        return refusal
    # Accepted: what the node plays, set-point by set-point, keeps to the cone and the limits.
    ticks = np.arange(int(math.ceil(trajectory.duration * RATE)) + 1) / RATE
    q, qd, qdd = (np.array(x) for x in zip(*(trajectory.sample_point(t) for t in ticks)))
    v = kin.forward_kinematics(q)
    assert np.all(np.arccos(np.clip(-v[:, 2], -1.0, 1.0)) < MAX_TILT)
    assert np.all(np.abs(qd) <= LIMITS['max_rate'])
    assert np.all(np.abs(qdd) <= LIMITS['max_acceleration'])
    return None


# What an adversary puts in a value or a time: what a double can hold beyond reason.
SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-300, 5e-324, -1e-9, 1e306, 2e9]
FIELDS = ('positions', 'velocities', 'accelerations')
CORRUPTIONS = ('value', 'length', 'time', 'repeat', 'swap', 'drop', 'names', 'effort',
               'end_moving')


@st.composite
def adversarial_goals(draw):
    """(names, points, stamp): a goal inside every limit, then one to three corruptions."""
    names = list(draw(st.sampled_from([ACTUATORS, ACTUATORS[::-1]])))
    count = draw(st.integers(1, 4))
    t = np.cumsum(draw(st.lists(st.floats(1e-3, 0.5), min_size=count, max_size=count)))
    degree = draw(st.integers(0, 2))  # positions; with velocities; with accelerations
    small = st.floats(-0.3, 0.3)
    points = []
    for i in range(count):
        point = {'t': float(t[i]), 'positions': [draw(small), draw(small)],
                 'velocities': [], 'accelerations': [], 'effort': []}
        if degree:
            point['velocities'] = [0.0, 0.0] if i == count - 1 else [draw(small), draw(small)]
        if degree == 2:
            point['accelerations'] = [draw(small), draw(small)]
        points.append(point)
    stamp = 0.0
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(CORRUPTIONS))
        if not points:
            break
        i = draw(st.integers(0, len(points) - 1))
        field = draw(st.sampled_from(FIELDS))
        if kind == 'value' and points[i][field]:
            points[i][field][draw(st.integers(0, 1))] = draw(st.sampled_from(SPECIAL))
        elif kind == 'length':
            points[i][field] = [0.0] * draw(st.sampled_from([0, 1, 3]))
        elif kind == 'time':
            points[i]['t'] = draw(st.sampled_from(SPECIAL))
        elif kind == 'repeat':
            points[i]['t'] = points[i - 1]['t'] if i else 0.0
        elif kind == 'swap' and i + 1 < len(points):
            points[i]['t'], points[i + 1]['t'] = points[i + 1]['t'], points[i]['t']
        elif kind == 'drop':
            points = []
        elif kind == 'names':
            names = draw(st.lists(st.sampled_from(list(kin.JOINT_NAMES) + ['wrist_3']),
                                  max_size=4))
        elif kind == 'effort':
            points[i]['effort'] = [0.0, 0.0]
        elif kind == 'end_moving':
            points[-1]['velocities'] = [draw(st.sampled_from([1e-3, -0.2])), 0.0]
        if draw(st.booleans()):  # stamped far off, just in the past, or just ahead
            stamp = draw(st.sampled_from([1e306, -1e306, 99.5, 100.5, 1e-300]))
    return names, [P(p['t'], tuple(p['positions']), tuple(p['velocities']),
                     tuple(p['accelerations']), tuple(p['effort'])) for p in points], stamp


@SETTINGS
@given(goal=adversarial_goals())
def test_an_adversarial_goal_is_refused_with_a_code_and_where_or_played_inside(goal):
    names, points, stamp = goal
    assert_verdict_holds(names, points, stamp=stamp)


@st.composite
def plausible_goals(draw):
    """Goals on the actuators with small finite values: most pass, some leave the limits."""
    count = draw(st.integers(1, 4))
    gaps = draw(st.lists(st.floats(1e-4, 0.8), min_size=count, max_size=count))
    t = np.cumsum(gaps)
    points = []
    for i in range(count):
        q = tuple(draw(st.lists(st.floats(-1.3, 1.3), min_size=2, max_size=2)))
        degree = draw(st.integers(0, 2))
        qd = (0.0, 0.0) if i == count - 1 and degree else \
            tuple(draw(st.lists(st.floats(-9.0, 9.0), min_size=2, max_size=2)))
        qdd = tuple(draw(st.lists(st.floats(-100.0, 100.0), min_size=2, max_size=2)))
        points.append(P(float(t[i]), q, qd if degree else (), qdd if degree == 2 else ()))
    return ACTUATORS, points


@SETTINGS
@given(goal=plausible_goals())
def test_a_plausible_goal_is_refused_where_it_fails_or_played_inside(goal):
    names, points = goal
    assert_verdict_holds(names, points, before=ActuatorState(points[0].positions))


# --------------------------------------------------------------------------------------------
# Targeted cases

def _q_at_tilt(tilt: float, azimuth: float = 0.3):
    v = np.array([math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
                  -math.cos(tilt)])
    return tuple(float(x) for x in kin.inverse_kinematics(v)[0][:2])


def test_a_cone_touched_between_the_checks_samples_but_at_a_tick_is_refused():
    # 99.5 ms: the check's samples are not 1 ms apart everywhere unless it samples on the
    # ticks. The tool turns back 30 urad beyond the 75 deg rim at t = 50 ms, a tick.
    start = _q_at_tilt(MAX_TILT - 0.1)
    peak = _q_at_tilt(MAX_TILT + 3e-5)
    back = np.subtract(start, peak)
    back = tuple(2000.0 * back / np.linalg.norm(back))
    points = [P(0.05, peak, (0.0, 0.0), back), P(0.0995, start, (0.0, 0.0), (0.0, 0.0))]
    refusal = assert_verdict_holds(ACTUATORS, points, before=ActuatorState(start))
    assert refusal is not None and refusal.code == jt.INVALID_GOAL
    assert 'leaves the workspace cone' in refusal.message and 't = 0.0500 s' in refusal.message


@pytest.mark.parametrize('points, words', [
    # The first segment is 1e-300 s long: its cubic's coefficients overflow.
    ([P(1e-300, (0.01, 0.0), (0.0, 0.0))], 'between the start and point 0'),
    ([P(5e-324, (0.01, 0.0))], 'between the start and point 0'),
    # A velocity of 1e308 rad/s at point 1: the segments it bounds overflow.
    ([P(0.5, (0.1, 0.1), (0.0, 0.0)), P(1.0, (0.1, 0.1), (1e308, 0.0)),
      P(1.5, (0.1, 0.1), (0.0, 0.0))], 'between points 0 and 1'),
])
def test_a_segment_whose_interpolation_overflows_is_refused_naming_it(points, words):
    refusal = assert_verdict_holds(ACTUATORS, points)
    assert refusal.code == jt.INVALID_GOAL and words in refusal.message, refusal
    assert 'not finite' in refusal.message


@pytest.mark.parametrize('last, stamp', [(1e306, 0.0), (1.0, 1e306), (2e9, 0.0)])
def test_a_duration_whose_samples_overflow_is_refused_naming_the_last_point(last, stamp):
    refusal = assert_verdict_holds(ACTUATORS, [P(0.5, (0.1, 0.0)), P(last, (0.1, 0.0))],
                                   stamp=stamp)
    assert refusal.code == jt.INVALID_GOAL, refusal
    assert 'point 1' in refusal.message and 'more than the 1000000' in refusal.message
    assert len(refusal.message) < 300  # the count in words, not its 300 digits
