"""Trajectories: paths against their formulas, timing laws and ruckig moves within limits."""

import math

import numpy as np
from hypothesis import given, settings, strategies as st
import pytest

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.terminal_orientation import direction_motion, quaternion_to_matrix
from orthowrist_ros.model.limits import JointLimits, RampLimits
from orthowrist_ros.model.moves import point_to_point, waypoints
from orthowrist_ros.model.path_laws import traj_one, traj_two
from orthowrist_ros.model.setpoint_tables import setpoint_table
from orthowrist_ros.model.tool_trajectory import MAX_CHECK_SAMPLES

MAX_TILT = math.radians(75.0)


def _dense(traj, n=40001):
    t = np.linspace(0.0, traj.duration, n)
    return t, traj.sample(t)


@pytest.mark.parametrize('gamma_deg, radius', [(30, 0.25), (45, 0.15), (60, 0.05)])
def test_traj_two_steady_peaks_match_closed_form(gamma_deg, radius):
    g = math.radians(gamma_deg)
    traj = traj_two(radius, g, ramp=RampLimits())
    t, (v, vd, vdd) = _dense(traj)
    q, qd, qdd = kin.ik_motion(v, vd, vdd, max_tilt=MAX_TILT)
    steady = traj.steady_mask(t)
    rate = 1.0 / radius
    np.testing.assert_allclose(np.abs(qd[steady, :2]).max(0), rate * math.tan(g), rtol=1e-6)
    np.testing.assert_allclose(np.abs(qd[steady, 2:]).max(0), rate * math.sin(g), rtol=1e-6)
    np.testing.assert_allclose(np.abs(qdd[steady, 2:]).max(0), rate ** 2 * math.tan(g),
                               rtol=1e-6)
    # The tool direction stays on the cone and the tip speed is V in the steady part.
    np.testing.assert_allclose(-v[:, 2], math.cos(g), atol=1e-12)
    tip_speed = radius * np.linalg.norm(vd[steady], axis=1) / math.sin(g)
    np.testing.assert_allclose(tip_speed, 1.0, rtol=1e-9)


def test_timing_law_derivatives_against_finite_differences():
    traj = traj_two(0.15, math.radians(45), ramp=RampLimits(acceleration=4.0, jerk=300.0))
    t, (v, vd, vdd) = _dense(traj)
    h = t[1] - t[0]
    inner = slice(3, -3)
    np.testing.assert_allclose(np.gradient(v, h, axis=0)[inner], vd[inner], atol=1e-5)
    np.testing.assert_allclose(np.gradient(vd, h, axis=0)[inner], vdd[inner], atol=5e-2)


def test_ramp_respects_its_limits_and_starts_and_stops_at_rest():
    ramp = RampLimits(acceleration=5.0, jerk=250.0)
    radius = 0.15
    traj = traj_two(radius, math.radians(45), ramp=ramp)
    t = np.linspace(0.0, traj.duration, 200001)
    d, dd, ddd = traj.timing.evaluate(t)
    assert dd[0] == pytest.approx(0.0, abs=1e-12) and dd[-1] == pytest.approx(0.0, abs=1e-12)
    assert ddd[0] == pytest.approx(0.0, abs=1e-9) and ddd[-1] == pytest.approx(0.0, abs=1e-9)
    assert dd.max() <= 1.0 / radius * (1 + 1e-9)
    assert np.abs(ddd).max() <= ramp.acceleration / radius * (1 + 1e-9)
    jerk = np.diff(ddd) / np.diff(t)
    assert np.abs(jerk).max() <= ramp.jerk / radius * 1.001
    assert np.all(np.diff(d) >= -1e-12)
    # Outside ramps: the whole revolution [0, 2 pi] is at constant speed.
    steady = traj.steady_mask(t)
    assert d[steady].min() <= 1e-3 and d[steady].max() >= 2 * math.pi - 1e-3
    np.testing.assert_allclose(dd[steady], 1.0 / radius)


def test_unramped_traj_two_is_the_papers_constant_speed_circle():
    traj = traj_two(0.25, math.radians(30))
    assert traj.duration == pytest.approx(2 * math.pi * 0.25)
    v, vd, _ = traj.sample(np.array([0.0]))
    np.testing.assert_allclose(v[0], [0.5, 0.0, -math.cos(math.radians(30))], atol=1e-15)
    np.testing.assert_allclose(vd[0], [0.0, 0.5 / 0.25, 0.0], atol=1e-12)


def test_traj_one_intended_sweeps_120_deg_and_stays_30_deg_clear():
    traj = traj_one(0.15, ramp=RampLimits(), max_tilt=MAX_TILT)
    t, (v, vd, vdd) = _dense(traj)
    margin = np.degrees(kin.singularity_margin(v))
    assert margin.min() == pytest.approx(30.0, abs=1e-6)
    assert np.degrees(kin.tilt_angle(v)).max() == pytest.approx(60.0, abs=1e-6)
    assert np.allclose(v[:, 0], 0.0)
    sweep = math.degrees(math.atan2(v[-1, 1], -v[-1, 2]) - math.atan2(v[0, 1], -v[0, 2]))
    assert abs(sweep) == pytest.approx(120.0, abs=1e-6)
    steady = traj.steady_mask(t)
    np.testing.assert_allclose(np.linalg.norm(vd[steady], axis=1), (2 / 3) / 0.15, rtol=1e-9)


def test_traj_one_literal_is_refused_with_where_it_leaves():
    with pytest.raises(kin.WorkspaceError) as err:
        traj_one(0.15, form='literal', max_tilt=MAX_TILT)
    text = str(err.value)
    assert 'sample' in text and 'd = 1.309' in text and 'psi' in text
    assert '(0, -1, 0)' in text and 'before any motion' in text


def test_traj_one_unknown_form_and_bad_radius():
    with pytest.raises(ValueError, match='form'):
        traj_one(0.1, form='upside-down')
    with pytest.raises(ValueError, match='radius'):
        traj_two(0.0, 0.5)
    with pytest.raises(ValueError, match='half-angle'):
        traj_two(0.1, math.radians(95))


def test_traj_one_too_short_for_its_ramps():
    with pytest.raises(ValueError, match='too short'):
        traj_one(0.01, speed=5.0, ramp=RampLimits(acceleration=0.5, jerk=10.0))


def test_point_to_point_is_synchronised_and_within_limits():
    limits = JointLimits(velocity=2.0, acceleration=30.0, jerk=1000.0)
    goal = np.array([0.4, -0.3, -math.sqrt(1 - 0.25)])
    move = point_to_point([0.0, 0.0, -1.0], goal, limits, max_tilt=MAX_TILT)
    t = np.linspace(0.0, move.duration, 20001)
    qa, qad, qadd = move.joint_sample(t)
    assert np.abs(qad).max() <= limits.velocity * (1 + 1e-9)
    assert np.abs(qadd).max() <= limits.acceleration * (1 + 1e-9)
    jerk = np.diff(qadd, axis=0) / np.diff(t)[:, None]
    assert np.abs(jerk).max() <= limits.jerk * 1.001
    np.testing.assert_allclose(qa[-1], kin.inverse_kinematics(goal)[0, :2], atol=1e-9)
    np.testing.assert_allclose(qad[[0, -1]], 0.0, atol=1e-9)
    # Time synchronisation: both actuators are still moving until just before the end.
    moving = np.abs(qad) > 1e-6
    last = [t[np.flatnonzero(moving[:, i])[-1]] for i in range(2)]
    assert min(last) > 0.99 * move.duration
    v, _, _ = move.sample(t[[-1]])
    np.testing.assert_allclose(v[0], goal, atol=1e-9)


def test_point_to_point_refuses_goals_outside_the_workspace():
    with pytest.raises(kin.WorkspaceError, match='sample 1'):
        point_to_point([0, 0, -1], [1.0, 0.0, 0.0], max_tilt=MAX_TILT)
    with pytest.raises(kin.WorkspaceError, match='not a unit vector'):
        point_to_point([0, 0, -1], [0.3, 0.0, -0.3], max_tilt=MAX_TILT)


def test_waypoints_chain_moves_through_each_direction():
    dirs = [[0, 0, -1], [0.5, 0, -math.sqrt(0.75)], [0, 0.5, -math.sqrt(0.75)]]
    seq = waypoints(dirs, max_tilt=MAX_TILT)
    v, _, _ = seq.sample(seq.starts)
    np.testing.assert_allclose(v, dirs, atol=1e-9)
    with pytest.raises(ValueError, match='at least two'):
        waypoints([[0, 0, -1]])


def test_a_plan_too_long_to_check_is_refused_unsampled(monkeypatch):
    # Traj II at 0.001 m/s and 1000 revolutions (each in range) is 9.4e8 set-points: its
    # pre-flight took 7.5 GB and minutes in the callback of ~/start. The bound refuses it
    # before a sample is taken; one within it is checked as before.
    plan = traj_two(0.15, math.radians(45), 0.001, 1000.0, RampLimits())
    monkeypatch.setattr(plan, 'sample', lambda t: pytest.fail('sampled'))
    with pytest.raises(ValueError, match='more than the 1000000 a pre-flight checks'):
        plan.check(MAX_TILT)
    plan = traj_two(0.15, math.radians(45), 1.0, 1.0, RampLimits())
    rate = (MAX_CHECK_SAMPLES - 1) / plan.duration  # [Hz] at which it is the bound
    plan.check(MAX_TILT, 0.999 * rate)
    with pytest.raises(ValueError, match='pre-flight'):
        plan.check(MAX_TILT, 1.001 * rate)


def test_setpoint_table_round_trips_to_the_direction_motion():
    traj = traj_two(0.15, math.radians(45), ramp=RampLimits())
    table = setpoint_table(traj, 1000.0, 0.15)
    assert table.time[-1] == pytest.approx(traj.duration)
    rot = quaternion_to_matrix(table.quaternion)
    v, vd, vdd = direction_motion(rot, table.angular_velocity, table.angular_acceleration)
    v0, vd0, vdd0 = traj.sample(table.time)
    np.testing.assert_allclose(v, v0, atol=1e-12)
    np.testing.assert_allclose(vd, vd0, atol=1e-9)
    np.testing.assert_allclose(vdd, vdd0, atol=1e-7)
    np.testing.assert_allclose(table.tool_tip, 0.15 * v0, atol=1e-12)


def test_point_to_point_without_the_path_check_still_checks_its_ends():
    # Two ends 0.01 mrad inside a 50 deg cone: the actuator-space move bulges out of it.
    max_tilt = math.radians(50.0)

    def at(tilt, azimuth):
        return (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
                -math.cos(tilt))

    a, b = at(max_tilt - 2e-4, 3.665), at(max_tilt - 2e-4, 3.403)
    with pytest.raises(kin.WorkspaceError, match='point-to-point move direction'):
        point_to_point(a, b, JointLimits(), max_tilt)
    move = point_to_point(a, b, JointLimits(), max_tilt, check_path=False)
    with pytest.raises(kin.WorkspaceError, match='sample'):
        move.check(max_tilt)  # what the node's pre-flight then finds
    with pytest.raises(kin.WorkspaceError, match='move end point'):
        point_to_point(a, at(max_tilt + 1e-3, 3.403), JointLimits(), max_tilt,
                       check_path=False)


_MOVE = point_to_point((0.0, 0.0, -1.0), (0.5, 0.0, -0.8660254037844386))
_TIMES = st.floats(-1.0, 2.0, allow_nan=False) | st.sampled_from([0.0, -0.0, _MOVE.duration])


@settings(max_examples=200, deadline=None)
@given(times=st.lists(_TIMES, max_size=50) | _TIMES)
def test_joint_sample_is_ruckigs_at_time_bit_for_bit(times):
    # Any times: none, one scalar, unsorted, repeated, before the start or after the end
    # (clamped), each sample ruckig's at_time exactly.
    q, qd, qdd = _MOVE.joint_sample(times)
    flat = np.clip(np.atleast_1d(np.asarray(times, dtype=float)), 0.0, _MOVE.duration)
    assert q.shape == qd.shape == qdd.shape == (flat.size, 2)
    for i, t in enumerate(flat.tolist()):
        p, v, a = _MOVE._traj.at_time(min(max(t, 0.0), _MOVE.duration))
        assert q[i].tolist() == list(p) and qd[i].tolist() == list(v)
        assert qdd[i].tolist() == list(a)
    v, vd, vdd = _MOVE.sample(flat)
    for i, t in enumerate(flat.tolist()):  # the node's per-tick path: the same motion
        np.testing.assert_allclose(np.array([v[i], vd[i], vdd[i]]),
                                   np.array(_MOVE.sample_point(t)), rtol=0, atol=1e-9)
