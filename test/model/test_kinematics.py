"""Closed-form kinematics: round trips, chain agreement, analytic vs finite differences."""

import math

import numpy as np
import pytest

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.body_kinematics import (
    body_jacobians, body_rotations, body_velocities, passive_axes)
from orthowrist_ros.model.terminal_orientation import (
    direction_motion, direction_motion_point, matrix_to_quaternion, quaternion_to_matrix,
    terminal_motion, terminal_point, terminal_point_of_direction)

MAX_TILT = math.radians(75.0)


def cone_directions(n: int, max_tilt: float = MAX_TILT, seed: int = 0) -> np.ndarray:
    """Random unit directions (n, 3) with tilt from -z in [0, max_tilt), plus the axis."""
    rng = np.random.default_rng(seed)
    tilt = np.arccos(rng.uniform(math.cos(max_tilt), 1.0, n))
    azim = rng.uniform(-math.pi, math.pi, n)
    v = np.stack([np.sin(tilt) * np.cos(azim), np.sin(tilt) * np.sin(azim), -np.cos(tilt)], 1)
    return np.vstack([[0.0, 0.0, -1.0], v])


def smooth_path(t: np.ndarray):
    """Return a smooth unit tool direction path v(t) in the cone, analytic dv/dt, d2v/dt2.

    Spherical angles a(t) (tilt from -z) and b(t) (azimuth), chain rule by hand.
    """
    a = 0.6 + 0.4 * np.sin(1.3 * t)
    a1 = 0.52 * np.cos(1.3 * t)
    a2 = -0.676 * np.sin(1.3 * t)
    b = 2.0 * t + 0.5 * np.sin(t)
    b1 = 2.0 + 0.5 * np.cos(t)
    b2 = -0.5 * np.sin(t)
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    z = np.zeros_like(t)
    v = np.stack([sa * cb, sa * sb, -ca], 1)
    va = np.stack([ca * cb, ca * sb, sa], 1)
    vb = np.stack([-sa * sb, sa * cb, z], 1)
    vab = np.stack([-ca * sb, ca * cb, z], 1)
    vbb = np.stack([-sa * cb, -sa * sb, z], 1)
    col = (lambda x: x[:, None])
    vd = col(a1) * va + col(b1) * vb
    vdd = (col(a2) * va + col(b2) * vb - col(a1 * a1) * v + 2.0 * col(a1 * b1) * vab
           + col(b1 * b1) * vbb)
    return v, vd, vdd


def smooth_actuators(t: np.ndarray):
    """Return a smooth actuator path qa(t) (N, 2) [rad] in the workspace, qa', qa''."""
    qa = np.stack([0.7 * np.sin(1.1 * t + 0.3), 0.6 * np.cos(1.7 * t) - 0.1], 1)
    qad = np.stack([0.77 * np.cos(1.1 * t + 0.3), -1.02 * np.sin(1.7 * t)], 1)
    qadd = np.stack([-0.847 * np.sin(1.1 * t + 0.3), -1.734 * np.cos(1.7 * t)], 1)
    return qa, qad, qadd


def fd(f, t, h):
    """Central difference of f at times t with step h."""
    return (f(t + h) - f(t - h)) / (2.0 * h)


def test_fk_of_ik_round_trip_over_the_cone():
    v = cone_directions(5000, math.radians(85.0))
    q = kin.inverse_kinematics(v)
    np.testing.assert_allclose(kin.forward_kinematics(q[:, :2]), v, rtol=0, atol=1e-12)
    # and the other way round: joint angles from the actuators
    np.testing.assert_allclose(kin.inverse_kinematics(kin.forward_kinematics(q[:, :2])), q,
                               rtol=0, atol=1e-12)


def test_zero_configuration():
    q = kin.inverse_kinematics([[0.0, 0.0, -1.0]])
    np.testing.assert_array_equal(q, np.zeros((1, 4)))
    np.testing.assert_allclose(body_rotations(q)[0], np.broadcast_to(np.eye(3), (4, 3, 3)))
    # a tilt towards +x turns actuator 1 and passive 4 only
    q = kin.inverse_kinematics([[math.sin(0.3), 0.0, -math.cos(0.3)]])[0]
    np.testing.assert_allclose(q, [0.3, 0.0, 0.0, 0.3], atol=1e-15)


def test_chain_one_and_chain_two_agree():
    v = cone_directions(3000)
    chain1, chain2 = kin.chain_directions(kin.inverse_kinematics(v))
    np.testing.assert_allclose(chain1, v, atol=1e-12)
    np.testing.assert_allclose(chain2, v, atol=1e-12)
    # a perturbed passive angle breaks the closure
    q = kin.inverse_kinematics(v)
    q[:, 2] += 1e-3
    chain1, chain2 = kin.chain_directions(q)
    assert np.abs(chain1 - chain2).max() > 5e-4


def test_body_rotations_carry_the_tool_axis():
    v = cone_directions(2000)
    rot = body_rotations(kin.inverse_kinematics(v))
    eye = np.broadcast_to(np.eye(3), rot.shape)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    np.testing.assert_allclose(rot[:, 2] @ kin.TOOL_AXIS_BODY, v, atol=1e-12)  # terminal
    np.testing.assert_allclose(rot[:, 3] @ kin.TOOL_AXIS_BODY, v, atol=1e-12)  # distal
    # the passive axes are the proximal frames' e3, e4, and both are orthogonal to v
    e3, e4 = passive_axes(kin.inverse_kinematics(v))
    np.testing.assert_allclose(rot[:, 0] @ kin.E3_BODY, e3, atol=1e-15)
    np.testing.assert_allclose(rot[:, 1] @ kin.E4_BODY, e4, atol=1e-15)
    np.testing.assert_allclose(np.sum(e3 * v, 1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(e4 * v, 1), 0.0, atol=1e-12)


def test_terminal_distal_relative_rotation_is_about_the_tool_axis():
    v = cone_directions(2000)
    rot = body_rotations(kin.inverse_kinematics(v))
    rel = np.swapaxes(rot[:, 2], -1, -2) @ rot[:, 3]
    np.testing.assert_allclose(rel @ kin.TOOL_AXIS_BODY,
                               np.broadcast_to(kin.TOOL_AXIS_BODY, (len(v), 3)), atol=1e-12)
    # a rotation about the body z axis: [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    np.testing.assert_allclose(rel[:, 2, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(rel[:, :2, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(rel[:, 0, 0], rel[:, 1, 1], atol=1e-12)
    np.testing.assert_allclose(rel[:, 0, 1], -rel[:, 1, 0], atol=1e-12)
    # and the spin is not trivially zero away from the axes
    assert np.abs(rel[:, 0, 1]).max() > 0.1


def test_smooth_path_derivatives_are_right():
    # the test paths' own analytic derivatives, against central differences
    t = np.linspace(0.0, 6.0, 301)
    h = 1e-5
    for path in (smooth_path, smooth_actuators):
        x, xd, xdd = path(t)
        np.testing.assert_allclose(xd, fd(lambda s: path(s)[0], t, h), atol=1e-9)
        np.testing.assert_allclose(xdd, fd(lambda s: path(s)[1], t, h), atol=1e-9)


def test_inverse_rates_and_accelerations_match_finite_differences():
    t = np.linspace(0.0, 6.0, 301)
    h = 1e-5
    v, vd, vdd = smooth_path(t)
    q, qd, qdd = kin.ik_motion(v, vd, vdd, max_tilt=MAX_TILT)
    qd_fd = fd(lambda s: kin.inverse_kinematics(smooth_path(s)[0]), t, h)
    np.testing.assert_allclose(qd, qd_fd, rtol=0, atol=1e-8)
    qdd_fd = fd(lambda s: kin.inverse_rates(*smooth_path(s)[:2]), t, h)
    np.testing.assert_allclose(qdd, qdd_fd, rtol=1e-8, atol=1e-8)
    assert np.abs(qdd).max() > 0.5 and np.abs(qd).max() > 0.5


def test_forward_motion_matches_finite_differences():
    t = np.linspace(0.0, 6.0, 301)
    h = 1e-5
    qa, qad, qadd = smooth_actuators(t)
    v, vd, vdd = kin.forward_motion(qa, qad, qadd)
    np.testing.assert_allclose(v, kin.forward_kinematics(qa), atol=1e-15)
    vd_fd = fd(lambda s: kin.forward_kinematics(smooth_actuators(s)[0]), t, h)
    np.testing.assert_allclose(vd, vd_fd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(vdd, fd(lambda s: kin.forward_motion(*smooth_actuators(s))[1],
                                       t, h), rtol=0, atol=1e-8)
    # the tool Jacobian maps actuator rates to dv/dt
    np.testing.assert_allclose(np.einsum('nij,nj->ni', kin.tool_jacobian(qa), qad), vd,
                               atol=1e-13)
    # and the motion stays on the sphere: v . v' = 0, v . v'' = -|v'|^2
    np.testing.assert_allclose(np.sum(v * vd, 1), 0.0, atol=1e-13)
    np.testing.assert_allclose(np.sum(v * vdd, 1), -np.sum(vd * vd, 1), atol=1e-12)


def test_forward_and_inverse_motion_round_trip():
    qa = smooth_actuators(np.linspace(0.0, 6.0, 200))[0]
    rng = np.random.default_rng(3)
    qad, qadd = rng.normal(size=(200, 2)), rng.normal(size=(200, 2)) * 10.0
    q, qd, qdd = kin.actuator_motion(qa, qad, qadd)
    np.testing.assert_allclose(q[:, :2], qa, atol=1e-12)
    np.testing.assert_allclose(qd[:, :2], qad, atol=1e-11)
    np.testing.assert_allclose(qdd[:, :2], qadd, atol=1e-10)
    # the passive rates follow the passive Jacobian
    np.testing.assert_allclose(np.einsum('nij,nj->ni', kin.passive_jacobian(qa), qad),
                               qd[:, 2:], atol=1e-12)
    # and back to the tool direction motion
    v, vd, vdd = kin.forward_motion(qa, qad, qadd)
    q2, qd2, qdd2 = kin.ik_motion(v, vd, vdd)
    np.testing.assert_allclose(qdd2, qdd, atol=1e-12)


def _skew_part(m):
    return np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                     m[..., 1, 0] - m[..., 0, 1]], -1) / 2.0


def test_body_velocities_and_accelerations_match_finite_differences():
    t = np.linspace(0.0, 6.0, 201)
    h = 1e-5

    def motion(s):
        return kin.actuator_motion(*smooth_actuators(s))

    q, qd, qdd = motion(t)
    w, a = body_velocities(q, qd, qdd)
    # [w]x = R' R^T for every body
    rdot = fd(lambda s: body_rotations(motion(s)[0]), t, h)
    rot = body_rotations(q)
    np.testing.assert_allclose(w, _skew_part(rdot @ np.swapaxes(rot, -1, -2)), atol=1e-8)
    a_fd = fd(lambda s: body_velocities(*motion(s))[0], t, h)
    np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-8)
    # body Jacobians map actuator rates to the body angular velocities
    np.testing.assert_allclose(np.einsum('nbij,nj->nbi', body_jacobians(q[:, :2]),
                                         qd[:, :2]), w, atol=1e-12)
    assert np.abs(a[:, 2:]).max() > 0.5


def test_traj_two_closed_form_peaks():
    # exact peaks of docs/model.md on a dense analytic sampling of the circle
    d = np.linspace(0.0, 2.0 * math.pi, 40001)
    for radius, gamma_deg in ((0.25, 30.0), (0.15, 45.0), (0.05, 60.0)):
        g, rate = math.radians(gamma_deg), 1.0 / radius
        v = np.stack([math.sin(g) * np.cos(d), math.sin(g) * np.sin(d),
                      np.full_like(d, -math.cos(g))], 1)
        vd = rate * np.stack([-math.sin(g) * np.sin(d), math.sin(g) * np.cos(d), 0 * d], 1)
        vdd = -rate ** 2 * np.stack([math.sin(g) * np.cos(d), math.sin(g) * np.sin(d),
                                     0 * d], 1)
        _, qd, qdd = kin.ik_motion(v, vd, vdd)
        peak_rate = np.abs(qd).max(axis=0)
        peak_acc = np.abs(qdd).max(axis=0)
        np.testing.assert_allclose(peak_rate[:2], rate * math.tan(g), rtol=1e-7)
        np.testing.assert_allclose(peak_rate[2:], rate * math.sin(g), rtol=1e-7)
        np.testing.assert_allclose(peak_acc[2:], rate ** 2 * math.tan(g), rtol=1e-7)


def test_ik_point_equals_batch():
    rng = np.random.default_rng(7)
    v = cone_directions(500, seed=7)
    vd = rng.normal(size=v.shape)
    vd -= v * np.sum(v * vd, 1, keepdims=True)
    vdd = rng.normal(size=v.shape) * 5.0
    q, qd, qdd = kin.ik_motion(v, vd, vdd)
    point = np.array([np.concatenate(kin.ik_point(tuple(a), tuple(b), tuple(c)))
                      for a, b, c in zip(v, vd, vdd)])
    np.testing.assert_allclose(point, np.hstack([q, qd, qdd]), rtol=1e-12, atol=1e-12)
    assert kin.check_direction_point(tuple(v[3]), MAX_TILT) is None


def test_terminal_motion_round_trip_and_quaternions():
    v, vd, vdd = smooth_path(np.linspace(0.0, 6.0, 101))
    rot, w, dw = terminal_motion(v, vd, vdd)
    v2, vd2, vdd2 = direction_motion(rot, w, dw)
    np.testing.assert_allclose(v2, v, atol=1e-12)
    np.testing.assert_allclose(vd2, vd, atol=1e-12)
    np.testing.assert_allclose(vdd2, vdd, atol=1e-11)
    quat = matrix_to_quaternion(rot)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    assert (quat[:, 3] >= 0).all()
    np.testing.assert_allclose(quaternion_to_matrix(quat), rot, atol=1e-12)


def test_point_direction_motion_and_tool_direction_equal_the_batch_forms():
    # The per-message forms (the codec's read, dynamics' wrench lever, the trajectory's start
    # point) against the vectorised ones on the same samples.
    v, vd, vdd = smooth_path(np.linspace(0.0, 6.0, 41))
    rot, w, dw = terminal_motion(v, vd, vdd)
    quat = matrix_to_quaternion(rot)
    for k in range(len(v)):
        pv, pvd, pvdd = direction_motion_point(tuple(quat[k]), tuple(w[k]), tuple(dw[k]))
        np.testing.assert_allclose(pv, v[k], atol=1e-12)
        np.testing.assert_allclose(pvd, vd[k], atol=1e-12)
        np.testing.assert_allclose(pvdd, vdd[k], atol=1e-11)
    q = kin.inverse_kinematics(v)
    for k in range(len(v)):
        np.testing.assert_allclose(kin.tool_direction_point(tuple(q[k])), v[k], atol=1e-12)
    np.testing.assert_allclose(kin.forward_kinematics(q[:, :2]), v, atol=1e-12)


# --------------------------------------------------------------------------------------------
# Bad input

@pytest.mark.parametrize('bad, what', [
    ([float('nan'), 0.0, -1.0], 'not finite'),
    ([0.0, float('inf'), -1.0], 'not finite'),
    ([0.0, 0.1, -1.0], 'not a unit vector'),
    ([0.0, 0.0, -0.5], 'not a unit vector'),
    ([math.sin(1.4), 0.0, -math.cos(1.4)], 'leaves the workspace'),
    ([0.0, -1.0, 0.0], 'leaves the workspace'),
    ([0.0, 0.0, 1.0], 'leaves the workspace'),
])
def test_check_directions_names_sample_and_direction(bad, what):
    v = cone_directions(9)
    v[4] = bad
    with pytest.raises(kin.WorkspaceError) as err:
        kin.check_directions(v, MAX_TILT)
    msg = str(err.value)
    assert 'sample 4' in msg and what in msg
    shown = [round(x, 6) for x in bad] if what == 'leaves the workspace' else bad
    assert str(shown[0])[:5] in msg and str(shown[2])[:4] in msg
    # the per-sample validator refuses the same direction, the batch one accepts the rest
    assert what.split()[-1] in kin.check_direction_point(tuple(bad), MAX_TILT)
    kin.check_directions(np.delete(v, 4, axis=0), MAX_TILT)


def test_check_directions_reports_the_first_offender_and_the_limit():
    v = cone_directions(20)
    v[[6, 11]] = [math.sin(1.35), 0.0, -math.cos(1.35)]
    with pytest.raises(kin.WorkspaceError, match=r'sample 6 .*77\.349 deg.*limit 75\.000 deg'):
        kin.check_directions(v, MAX_TILT)
    with pytest.raises(kin.WorkspaceError, match='sample 6'):
        kin.ik_motion(v, np.zeros_like(v), np.zeros_like(v), max_tilt=MAX_TILT)
    # inside a wider cone the same directions are fine
    kin.check_directions(v, math.radians(80.0))


def test_wrong_shapes_are_refused():
    with pytest.raises(ValueError, match=r'shape \(N, 3\)'):
        kin.inverse_kinematics(np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r'shape \(N, 2\)'):
        kin.forward_kinematics(np.zeros((5, 3)))


def test_scalar_forward_motion_matches_batch():
    rng = np.random.default_rng(11)
    qa = rng.uniform(-0.8, 0.8, (200, 2))
    qad = rng.normal(size=(200, 2)) * 4.0
    qadd = rng.normal(size=(200, 2)) * 40.0
    v, vd, vdd = kin.forward_motion(qa, qad, qadd)
    q, qd, qdd = kin.actuator_motion(qa, qad, qadd)
    for i in range(200):
        p = kin.forward_motion_point(tuple(qa[i]), tuple(qad[i]), tuple(qadd[i]))
        np.testing.assert_allclose(np.array(p), np.stack([v[i], vd[i], vdd[i]]), atol=1e-12)
        j = kin.actuator_motion_point(tuple(qa[i]), tuple(qad[i]), tuple(qadd[i]))
        np.testing.assert_allclose(np.array(j), np.stack([q[i], qd[i], qdd[i]]), atol=1e-10)


def test_terminal_point_of_direction_is_the_ik_and_terminal_point_bit_for_bit():
    # What trajectory_node encodes per tick: the same bits as the full IK's terminal point,
    # over random directions in the cone with random rates and accelerations, and over plans.
    from orthowrist_ros.model.limits import RampLimits
    from orthowrist_ros.model.path_laws import traj_two

    rng = np.random.default_rng(5)
    samples = []
    for _ in range(3000):
        tilt, azimuth = rng.uniform(0.0, 1.4), rng.uniform(-math.pi, math.pi)
        v = (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
             -math.cos(tilt))
        samples.append((v, tuple(rng.normal(0.0, 3.0, 3).tolist()),
                        tuple(rng.normal(0.0, 50.0, 3).tolist())))
    plan = traj_two(0.15, math.radians(45.0), ramp=RampLimits(5.0, 250.0))
    samples += [plan.sample_point(t) for t in np.linspace(0.0, plan.duration, 500)]
    for v, vd, vdd in samples:
        # repr: float for float, exact (-0.0 apart from 0.0).
        assert repr(terminal_point_of_direction(v, vd, vdd)) == repr(terminal_point(
            *kin.ik_point(v, vd, vdd)))
