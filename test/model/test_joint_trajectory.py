"""model/joint_trajectory.py: JTC's checks, interpolation, tolerances and decisions."""

import math

import numpy as np
import pytest

from orthowrist_ros.interface import Refusal
from orthowrist_ros.model import joint_trajectory as jt
from orthowrist_ros.model import trajectory_tolerances as tt
from orthowrist_ros.model.trajectory_segments import segment_coefficients
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.joint_trajectory import (
    ActuatorState, JointTrajectory, TrajectoryPoint as P)

REST = ActuatorState((0.0, 0.0))
NAMES = ['actuator_1', 'actuator_2']
# The wrist's limits (default parameters): joint speed, max_joint_acceleration, peak torque.
LIMITS = dict(max_tilt=math.radians(75.0), rate=1000.0, max_rate=6500.0 * 2 * math.pi / 60 / 80,
              max_acceleration=1.0e4, max_torque=74.0)


def _quintic_by_solve(t_end, a, b):
    # The quintic with p, p', p'' given at both ends, by solving its 6 x 6 system.
    rows = []
    for t in (0.0, t_end):
        rows.append([t ** k for k in range(6)])
        rows.append([k * t ** (k - 1) if k else 0.0 for k in range(6)])
        rows.append([k * (k - 1) * t ** (k - 2) if k > 1 else 0.0 for k in range(6)])
    m = np.array(rows)
    return np.linalg.solve(m, np.array([a[0], a[1], a[2], b[0], b[1], b[2]]))


def test_quintic_segments_meet_their_boundary_conditions_and_the_solved_polynomial():
    a = P(0.5, (0.1, -0.2), (0.3, 0.0), (1.0, -2.0))
    b = P(1.3, (0.4, 0.1), (-0.2, 0.5), (0.0, 3.0))
    c = P(2.0, (0.2, 0.0), (0.0, 0.0), (0.0, 0.0))
    traj = JointTrajectory([a, b, c], REST)
    q, qd, qdd = traj.sample(np.array([0.5, 1.3 - 1e-12]))
    assert np.allclose(q, [a.positions, b.positions], atol=1e-9)
    assert np.allclose(qd, [a.velocities, b.velocities], atol=1e-9)
    assert np.allclose(qdd, [a.accelerations, b.accelerations], atol=1e-8)
    tau = np.linspace(0.0, 0.8, 9)
    for j in range(2):
        coef = _quintic_by_solve(0.8, (a.positions[j], a.velocities[j], a.accelerations[j]),
                                 (b.positions[j], b.velocities[j], b.accelerations[j]))
        got = traj.sample(0.5 + tau)[0][:, j]
        assert np.allclose(got[:-1], np.polyval(coef[::-1], tau)[:-1], atol=1e-12)


def test_cubic_segments_meet_positions_and_velocities_and_linear_ones_are_straight():
    a = P(1.0, (0.1, -0.2), (0.3, 0.0))
    b = P(3.0, (0.4, 0.1), (0.0, 0.0))
    traj = JointTrajectory([a, b], REST)
    q, qd, qdd = traj.sample(np.array([1.0, 3.0 - 1e-12]))
    assert np.allclose(q, [a.positions, b.positions], atol=1e-9)
    assert np.allclose(qd, [a.velocities, b.velocities], atol=1e-9)
    # The acceleration is the velocity's derivative (central differences, a second method).
    t, h = 1.7, 1e-6
    _, qd_m, _ = traj.sample(np.array([t - h]))
    _, qd_p, _ = traj.sample(np.array([t + h]))
    assert np.allclose((qd_p - qd_m) / (2 * h), traj.sample(np.array([t]))[2], atol=1e-6)
    lin = JointTrajectory([P(1.0, (0.2, -0.4)), P(2.0, (0.4, 0.0))], REST)
    q, qd, qdd = lin.sample(np.array([1.5]))
    assert np.allclose(q, [[0.3, -0.2]]) and np.allclose(qd, [[0.2, 0.4]]) and not qdd.any()


def test_the_first_segment_starts_from_the_state_before_with_the_first_points_degree():
    before = ActuatorState((0.05, -0.02), (0.2, 0.1), (1.0, 0.0))
    cubic = JointTrajectory([P(0.5, (0.2, 0.1), (0.0, 0.0))], before)
    q, qd, qdd = cubic.sample(np.array([0.0]))
    assert np.allclose(q, [before.q]) and np.allclose(qd, [before.qd])
    quintic = JointTrajectory([P(0.5, (0.2, 0.1), (0.0, 0.0), (0.0, 0.0))], before)
    assert np.allclose(quintic.sample(np.array([0.0]))[2], [before.qdd])
    linear = JointTrajectory([P(0.5, (0.2, 0.1))], before)
    assert np.allclose(linear.sample(np.array([0.0]))[1], [[0.3, 0.24]])  # not before.qd
    # Past the last point the last point holds, at rest.
    q, qd, qdd = cubic.sample(np.array([0.5, 7.0]))
    assert np.allclose(q, [(0.2, 0.1)] * 2) and not qd.any() and not qdd.any()


def test_a_stamped_trajectory_lies_where_its_stamp_puts_it():
    points = [P(0.5, (0.2, 0.0), (0.0, 0.0))]
    later = JointTrajectory(points, REST, start_offset=1.0)
    assert later.duration == pytest.approx(1.5)
    assert np.allclose(later.sample(np.array([1.5]))[0], [(0.2, 0.0)])
    # Stamped in the past, its first segment half over: time 0 falls inside the points.
    two = [P(0.0, (0.0, 0.0), (0.0, 0.0)), P(1.0, (0.2, 0.0), (0.0, 0.0))]
    past = JointTrajectory(two, REST, start_offset=-0.5)
    assert past.duration == pytest.approx(0.5)
    assert past.sample(np.array([0.0]))[0][0, 0] == pytest.approx(0.1)
    assert jt.header_refusal(100.0, 1.0, 101.5).code == jt.OLD_HEADER_TIMESTAMP
    assert jt.header_refusal(100.0, 2.0, 101.5) is None
    assert jt.header_refusal(0.0, 1.0, 101.5) is None  # unstamped: starts now


@pytest.mark.parametrize('names, points, code, words', [
    ([], [P(1.0, ())], jt.INVALID_JOINTS, 'no joints'),
    (['actuator_1', 'wrist_3'], [P(1.0, (0, 0))], jt.INVALID_JOINTS, "unknown joint 'wrist_3'"),
    (['actuator_1'], [P(1.0, (0,))], jt.INVALID_JOINTS, 'misses actuator_2'),
    (['actuator_1', 'actuator_1'], [P(1.0, (0, 0))], jt.INVALID_JOINTS, 'named twice'),
    (NAMES, [], jt.INVALID_GOAL, 'no points'),
    (NAMES, [P(1.0, (0.0,))], jt.INVALID_GOAL, 'point 0: 1 positions for 2'),
    (NAMES, [P(1.0, (0, 0)), P(1.0, (0, 0))], jt.INVALID_GOAL, 'not strictly increasing'),
    (NAMES, [P(1.0, (0, math.nan))], jt.INVALID_GOAL, 'not all finite'),
    (NAMES, [P(1.0, (0, 0), (), (), (1.0, 1.0))], jt.INVALID_GOAL, 'effort'),
    (NAMES, [P(1.0, (0, 0), (), (1.0, 1.0))], jt.INVALID_GOAL, 'accelerations without'),
    (NAMES, [P(1.0, (0, 0), (0.0, 0.1))], jt.INVALID_GOAL, 'actuator_2 velocity 0.1'),
    (NAMES + ['passive_3'], [P(1.0, (0.1, 0.2, 0.0))], jt.INVALID_GOAL, 'passive_3 at 0'),
])
def test_goals_are_refused_with_the_code_and_where(names, points, code, words):
    refusal, out = jt.actuator_points(names, points)
    assert refusal is not None and out == []
    assert refusal.code == code and words in refusal.message, refusal


def test_points_come_out_in_actuator_order_and_consistent_passive_joints_pass():
    q1, q2 = 0.3, -0.2
    th3, th4 = kin.passive_motion_point(q1, q2, 0.0, 0.0)[:2]
    names = ['passive_4', 'actuator_2', 'passive_3', 'actuator_1']
    refusal, out = jt.actuator_points(names, [P(1.0, (th4, q2, th3, q1), (0.0,) * 4)])
    assert refusal is None
    assert out == [P(1.0, (q1, q2), (0.0, 0.0))]


def _check(traj, **overrides):
    args = dict(LIMITS, model=WristModel.from_parameters())
    args.update(overrides)
    return traj.check(**args)


def test_a_trajectory_inside_every_limit_passes_and_each_limit_is_named():
    good = JointTrajectory([P(1.0, (0.3, -0.2), (0.0, 0.0)), P(2.0, (0.0, 0.0), (0.0, 0.0))],
                           REST)
    assert _check(good, where=[('measured', (0.0, 0.0))], start_tolerance=0.01) is None
    # 1.25 rad on both actuators: the tool tilted 76.8 deg at the end, past 75 on the way.
    out = JointTrajectory([P(1.0, (1.25, 1.25), (0.0, 0.0))], REST)
    refusal = _check(out)
    assert refusal.code == jt.INVALID_GOAL
    # The one refusal type: its kind the result's name, its text the error_string.
    assert isinstance(refusal, Refusal) and refusal.kind == 'invalid_goal'
    assert refusal == refusal.message
    assert 'between the start and point 0' in refusal.message
    assert 'workspace.max_tilt 75.000 deg' in refusal.message
    fast = JointTrajectory([P(0.1, (0.9, 0.0), (0.0, 0.0))], REST)  # 13.5 rad/s at mid-way
    assert 'actuator_1 rate' in _check(fast).message
    assert 'limit 8.50848 rad/s' in _check(fast).message
    refusal = _check(good, max_acceleration=0.5)
    assert 'acceleration' in refusal.message and 'limit 0.5 rad/s^2' in refusal.message
    refusal = _check(good, max_torque=0.5)
    assert 'torque (inverse dynamics, no load)' in refusal.message
    refusal = _check(good, where=[('measured', (0.02, 0.0))], start_tolerance=0.01)
    assert 'starts 0.02 rad from where the wrist is' in refusal.message
    assert 'start_tolerance 0.01 rad' in refusal.message


def test_a_rate_step_at_a_corner_is_an_acceleration_of_one_period():
    # Linear segments: 0.1 rad/s, then 0.2 rad/s from point 0 on, then rest at point 1: at
    # 1 kHz steps of 100 and 200 rad/s^2 (and 100 at the start, from rest).
    points = [P(1.0, (0.1, 0.0)), P(2.0, (0.3, 0.0))]
    refusal = _check(JointTrajectory(points, REST), max_acceleration=90.0)
    assert refusal.message.startswith('at the start (t = 0.0000 s): actuator_1 rate steps by '
                                      '0.1 rad/s, 100 rad/s^2')
    moving = ActuatorState((0.0, 0.0), (0.1, 0.0))  # at the first segment's rate already
    refusal = _check(JointTrajectory(points, moving), max_acceleration=90.0)
    assert refusal.message.startswith('at point 0 (t = 1.0000 s)')
    assert 'beyond the acceleration limit 90 rad/s^2' in refusal.message
    refusal = _check(JointTrajectory(points, moving), max_acceleration=150.0)
    assert refusal.message.startswith('at the last point, point 1 (t = 2.0000 s)')
    assert _check(JointTrajectory(points, moving), max_acceleration=250.0) is None


def test_tolerances_of_a_goal_override_erase_or_fall_back_as_jtc():
    base = tt.default_tolerances((0.05, 0.06), (0.01, 0.02), 0.01, 0.5)
    assert base.goal[1] == tt.StateTolerance(0.02, 0.01, 0.0)
    tol, why = tt.goal_tolerances(base, [('actuator_2', 0.1, 0.0, 0.0)],
                                  [('actuator_1', -1.0, 0.0, 0.0), ('passive_3', 9.0, 0, 0)],
                                  0.0)
    assert why is None and tol.goal_time == 0.5
    assert tol.path == (base.path[0], tt.StateTolerance(0.1, 0.0, 0.0))
    assert tol.goal[0] == tt.StateTolerance(0.0, 0.01, 0.0)  # position erased
    tol, why = tt.goal_tolerances(base, [('elbow', 0.1, 0.0, 0.0)], [], 2.0)
    assert tol is base and "joint 'elbow'" in why
    tol, why = tt.goal_tolerances(base, [('actuator_1', -0.5, 0.0, 0.0)], [], 2.0)
    assert tol is base and 'illegal tolerance -0.5' in why
    assert tt.goal_tolerances(base, [], [], -1.0)[0].goal_time == 0.0


@pytest.mark.parametrize('actual, past_end, code', [
    ((0.04, 0.0), None, None),  # inside the path tolerance: go on
    ((0.051, 0.0), None, jt.PATH_TOLERANCE_VIOLATED),
    ((0.009, 0.0), 0.0, jt.SUCCESSFUL),
    ((0.011, 0.0), 0.4, None),  # outside the goal tolerance within goal_time: wait
    ((0.011, 0.0), 0.6, jt.GOAL_TOLERANCE_VIOLATED),
    ((0.0, 0.0), 0.2, None),  # in position, still moving faster than stopped_velocity
])
def test_the_verdict_is_jtcs(actual, past_end, code):
    tol = tt.default_tolerances((0.05, 0.05), (0.01, 0.01), 0.01, 0.5)
    actual_qd = (0.02, 0.0) if actual == (0.0, 0.0) else (0.0, 0.0)
    verdict = tt.tolerance_verdict((0.0, 0.0), (0.0, 0.0), actual, actual_qd, past_end, tol,
                                   settle_timeout=5.0)
    assert verdict.code == code, verdict


def test_goal_time_zero_is_bounded_by_the_settle_timeout():
    tol = tt.default_tolerances((0.0, 0.0), (0.01, 0.01), 0.01, 0.0)
    far = (0.5, 0.0)
    assert tt.tolerance_verdict((0, 0), (0, 0), far, (0, 0), 4.9, tol, 5.0).code is None
    verdict = tt.tolerance_verdict((0, 0), (0, 0), far, (0, 0), 5.1, tol, 5.0)
    assert verdict.code == jt.GOAL_TOLERANCE_VIOLATED and 'settle_timeout' in verdict.message
    # No path tolerance (0): not checked on the way.
    assert tt.tolerance_verdict((0, 0), (0, 0), far, (0, 0), None, tol, 5.0).code is None


def test_the_plan_is_the_tool_direction_of_the_actuators_trajectory():
    traj = JointTrajectory([P(1.0, (0.3, -0.2), (0.0, 0.0)), P(2.0, (0.0, 0.1), (0.0, 0.0))],
                           REST)
    plan = jt.JointTrajectoryPlan(traj)
    assert plan.duration == 2.0 and plan.last_time is None
    t = np.linspace(0.0, 2.0, 41)
    v, vd, vdd = plan.sample(t)
    assert np.allclose(v, kin.forward_kinematics(traj.sample(t)[0]), atol=1e-12)
    h = 1e-5
    for ti in (0.4, 1.3):
        point = plan.sample_point(ti)
        ahead, behind = plan.sample_point(ti + h)[0], plan.sample_point(ti - h)[0]
        assert np.allclose((np.array(ahead) - behind) / (2 * h), point[1], atol=1e-6)
    assert plan.last_time == pytest.approx(1.3 - h)


def test_one_sampling_bound_for_both_pre_flights():
    # The follower's check and the node's pre-flight refuse the same plans unsampled.
    from orthowrist_ros.model import tool_trajectory
    assert jt.MAX_CHECK_SAMPLES is tool_trajectory.MAX_CHECK_SAMPLES
    assert jt.CHECK_CHUNK is tool_trajectory.CHECK_CHUNK


def test_the_per_point_path_is_the_batch_sample():
    before = ActuatorState((0.05, -0.02), (0.2, 0.1), (1.0, 0.0))
    traj = JointTrajectory([P(0.4, (0.2, 0.1), (0.1, 0.0), (0.0, 0.5)),
                            P(0.9, (0.3, 0.0), (0.0, -0.1)), P(1.5, (0.1, 0.1)),
                            P(2.0, (0.0, 0.0))], before, start_offset=0.1)
    for t in np.linspace(0.0, 2.5, 251):
        batch = traj.sample(np.array([t]))
        point = traj.sample_point(t)
        for b, p in zip(batch, point):
            assert np.allclose(b[0], p, rtol=1e-12, atol=1e-12), t


def test_the_check_takes_the_first_failure_in_time_across_chunks(monkeypatch):
    # Chunks of 7 samples: the refusal is the one of a single chunk (the first failure).
    monkeypatch.setattr(jt, 'CHECK_CHUNK', 7)
    traj = JointTrajectory([P(1.0, (0.3, -0.2), (0.0, 0.0)), P(2.0, (1.25, 1.25), (0.0, 0.0))],
                           REST)
    refusal = _check(traj, rate=100.0)
    assert refusal.message.startswith('between points 0 and 1 (t = 1.')
    with monkeypatch.context() as m:
        m.setattr(jt, 'CHECK_CHUNK', 20000)
        assert _check(traj, rate=100.0).message == refusal.message
    long = JointTrajectory([P(2000.0, (0.1, 0.0), (0.0, 0.0))], REST)
    refusal = _check(long)
    assert refusal.code == jt.INVALID_GOAL and 'more than the 1000000 a check samples' in \
        refusal.message


def test_a_goal_of_many_points_of_mixed_degrees_is_sampled_segment_by_segment():
    # 300 points, each linear, cubic or quintic: the segments built at once are those built one
    # by one, and a sample at any time is its segment's polynomial (numpy's polyval, a second
    # method) and the per-point path's value.
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.01, 0.05, 300))
    degrees = rng.integers(0, 3, 300)
    points = [P(float(t[i]), tuple(rng.uniform(-0.3, 0.3, 2)),
                tuple(rng.uniform(-1, 1, 2)) if degrees[i] else (),
                tuple(rng.uniform(-5, 5, 2)) if degrees[i] == 2 else ()) for i in range(300)]
    traj = JointTrajectory(points, ActuatorState((0.1, -0.1), (0.2, 0.0)), start_offset=-0.3)
    firsts = [traj.points[end - 1] for _, _, _, end in traj.segments[1:]]
    singles = [segment_coefficients(a, traj.points[end], d)
               for a, (_, d, _, end) in zip(firsts, traj.segments[1:])]
    assert np.array_equal(np.array(singles), np.array([c for _, _, c, _ in traj.segments[1:]]))
    times = np.sort(rng.uniform(0.0, traj.duration, 500))
    q, qd, qdd = traj.sample(times)
    for i, ti in enumerate(times):
        k = int(traj.segment_index(np.array([ti]))[0])
        t0, _, c, _ = traj.segments[k]
        for j in range(2):
            poly = c[::-1, j]
            assert q[i, j] == pytest.approx(np.polyval(poly, ti - t0), abs=1e-12)
            assert qd[i, j] == pytest.approx(np.polyval(np.polyder(poly), ti - t0), abs=1e-10)
            assert qdd[i, j] == pytest.approx(np.polyval(np.polyder(poly, 2), ti - t0),
                                              abs=1e-8)
        assert np.allclose(traj.sample_point(ti), (q[i], qd[i], qdd[i]), rtol=0, atol=1e-9)
