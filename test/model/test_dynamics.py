"""Dynamics: Newton-Euler vs virtual power, power balance, statics, mass matrix, the scalar path.

Most checks run with random (but physically valid) inertial parameters, so they cannot pass by
a lucky choice of the defaults.
"""

import math

import numpy as np
import pytest

from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics, tool_tip_moment_point
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.body_kinematics import (
    body_jacobians, body_rotations, body_velocities, passive_axes)
from orthowrist_ros.model.parameters import default_parameters, WristParameters
from orthowrist_ros.model.path_laws import traj_two


def random_parameters(seed: int, gravity=(0.0, 0.0, -9.81),
                      actuator_inertia: float = 0.00262) -> WristParameters:
    """Random valid parameters: masses, COMs, PD inertias obeying the triangle inequality."""
    rng = np.random.default_rng(seed)
    flat = {'gravity': list(gravity), 'actuators.inertia_at_joint': actuator_inertia}
    for body in kin.BODY_NAMES:
        a, b = rng.uniform(5e-4, 5e-3, 2)
        c = rng.uniform(abs(a - b), a + b)  # principal moments: each <= sum of the others
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        tensor = q @ np.diag([a, b, c]) @ q.T
        flat[f'{body}.mass'] = float(rng.uniform(0.2, 3.0))
        flat[f'{body}.com'] = rng.uniform(-0.08, 0.08, 3).tolist()
        flat[f'{body}.inertia'] = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1],
                                   tensor[0, 2], tensor[1, 2]]
    return WristParameters.from_flat(flat, source=f'random seed {seed}')


def random_state(n: int, seed: int, max_tilt: float = math.radians(70.0)):
    """Random actuator positions inside the cone, rates and accelerations (each (n, 2))."""
    rng = np.random.default_rng(seed)
    tilt = np.arccos(rng.uniform(math.cos(max_tilt), 1.0, n))
    azim = rng.uniform(-math.pi, math.pi, n)
    v = np.stack([np.sin(tilt) * np.cos(azim), np.sin(tilt) * np.sin(azim), -np.cos(tilt)], 1)
    qa = kin.inverse_kinematics(v)[:, :2]
    return qa, rng.normal(0.0, 5.0, (n, 2)), rng.normal(0.0, 100.0, (n, 2))


def rel_err(a, b):
    """Largest deviation relative to the largest magnitude of the reference."""
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(b).max())


SEEDS = (1, 2, 3)


@pytest.fixture(params=SEEDS)
def model(request) -> dyn.WristModel:
    """Build a WristModel from random valid inertial parameters."""
    return dyn.WristModel.from_parameters(random_parameters(request.param))


def test_random_parameters_differ():
    a, b = random_parameters(1), random_parameters(2)
    assert a.bodies[2].mass != b.bodies[2].mass
    assert not np.allclose(a.bodies[3].inertia, b.bodies[3].inertia)


@pytest.mark.parametrize('with_moment', [False, True])
def test_newton_euler_equals_virtual_power(model, with_moment):
    qa, qad, qadd = random_state(400, 11)
    ext = np.random.default_rng(5).normal(0.0, 20.0, (400, 3)) if with_moment else None
    tau_vp = dyn.inverse_dynamics(model, qa, qad, qadd, ext)
    tau_ne, reactions = dyn.newton_euler(model, qa, qad, qadd, ext)
    assert rel_err(tau_ne, tau_vp) < 1e-9
    # reaction moments of the passive joints have no component along their axes
    axes = dyn.joint_axes(kin.actuator_motion(qa, qad, qadd)[0])
    for j, (name, _, _) in enumerate(dyn.NE_JOINTS):
        along = np.sum(reactions[name] * axes[:, j], axis=1)
        if j < 2:
            np.testing.assert_allclose(along, tau_vp[:, j] - model.actuator_inertia * qadd[:, j],
                                       rtol=1e-9, atol=1e-9 * np.abs(tau_vp).max())
        else:
            np.testing.assert_allclose(along, 0.0, atol=1e-9 * np.abs(tau_vp).max())
    if with_moment:
        # the moment does change the torques
        assert rel_err(dyn.inverse_dynamics(model, qa, qad, qadd), tau_vp) > 1e-3


def test_kernel_equals_reference_body_matrices(model):
    qa, qad, qadd = random_state(300, 12)
    q, qd, qdd = kin.actuator_motion(qa, qad, qadd)
    ext = np.random.default_rng(6).normal(0.0, 10.0, (300, 3))
    for e in (None, ext, ext[0]):
        ref = dyn.inverse_dynamics_reference(model, q, qd, qdd, e)
        np.testing.assert_allclose(dyn.inverse_dynamics_joints(model, q, qd, qdd, e), ref,
                                   rtol=0, atol=1e-12 * np.abs(ref).max())


def test_point_dynamics_equals_batch(model):
    qa, qad, qadd = random_state(300, 13)
    q, qd, qdd = kin.actuator_motion(qa, qad, qadd)
    ext = np.random.default_rng(7).normal(0.0, 10.0, (300, 3))
    point = PointDynamics(model)
    for e in (None, ext):
        batch = dyn.inverse_dynamics_joints(model, q, qd, qdd, e)
        scalar = np.array([
            point.torques(tuple(q[i]), tuple(qd[i]), tuple(qdd[i]),
                          None if e is None else tuple(e[i])) for i in range(len(q))])
        np.testing.assert_allclose(scalar, batch, rtol=0, atol=1e-12 * np.abs(batch).max())
    # from the IK's lean path too, as the nodes use it
    v, vd, vdd = kin.forward_motion(qa, qad, qadd)
    tau = [point.torques(*kin.ik_point(tuple(v[i]), tuple(vd[i]), tuple(vdd[i])))
           for i in range(len(v))]
    np.testing.assert_allclose(tau, dyn.inverse_dynamics(model, qa, qad, qadd),
                               rtol=0, atol=1e-10 * np.abs(tau).max())
    assert isinstance(tau[0][0], float)


def test_tool_tip_moment_point_equals_batch():
    rng = np.random.default_rng(8)
    v, f, m = rng.normal(size=(3, 20, 3))
    for torque in (None, m):
        ref = dyn.tool_tip_moment(v, f, 0.13, torque)
        got = [tool_tip_moment_point(tuple(v[i]), tuple(f[i]), 0.13,
                                     None if torque is None else tuple(torque[i]))
               for i in range(20)]
        np.testing.assert_allclose(got, ref, rtol=1e-15, atol=1e-15)


def _traj_two_actuator_motion(t, radius=0.15, gamma=math.radians(45.0)):
    traj = traj_two(radius, gamma)
    d = traj.rate * t
    v, v1, v2 = traj.path(d)
    q, qd, qdd = kin.ik_motion(v, v1 * traj.rate, v2 * traj.rate ** 2)
    return q, qd, qdd, v


@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('load', [False, True])
def test_power_balance_along_traj_two(seed, load):
    """Check tau . qa' = dE/dt - P_ext, dE/dt by central differences in time."""
    model = dyn.WristModel.from_parameters(random_parameters(seed))
    period = 2.0 * math.pi * 0.15
    t = np.linspace(0.0, period, 181)
    h = 1e-5

    def moment(s):
        if not load:
            return None
        q, _, _, v = _traj_two_actuator_motion(s)
        e3, _ = passive_axes(q)
        return dyn.tool_tip_moment(v, dyn.machining_force(v, e3, 100.0), 0.15)

    def total_energy(s):
        _, qd, _, _ = _traj_two_actuator_motion(s)
        q, _, _, _ = _traj_two_actuator_motion(s)
        kinetic, potential = dyn.energy(model, q[:, :2], qd[:, :2])
        return kinetic + potential

    q, qd, qdd, _ = _traj_two_actuator_motion(t)
    ext = moment(t)
    tau = dyn.inverse_dynamics_joints(model, q, qd, qdd, ext)
    power = np.sum(tau * qd[:, :2], axis=1)
    de_dt = (total_energy(t + h) - total_energy(t - h)) / (2.0 * h)
    p_ext = 0.0 if ext is None else dyn.external_power(q[:, :2], qd[:, :2], ext)
    assert rel_err(power, de_dt - p_ext) < 1e-6
    # gravity does work: potential energy changes along the circle
    assert np.ptp(dyn.energy(model, q[:, :2], qd[:, :2])[1]) > 1e-3


def test_power_balance_detects_a_wrong_sign():
    # the same check with the external power's sign flipped must fail
    model = dyn.WristModel.from_parameters(random_parameters(4))
    t = np.linspace(0.0, 0.9, 50)
    q, qd, qdd, v = _traj_two_actuator_motion(t)
    e3, _ = passive_axes(q)
    ext = dyn.tool_tip_moment(v, dyn.machining_force(v, e3, 100.0), 0.15)
    tau = dyn.inverse_dynamics_joints(model, q, qd, qdd, ext)
    power = np.sum(tau * qd[:, :2], axis=1)
    tau0 = dyn.inverse_dynamics_joints(model, q, qd, qdd)
    p_ext = dyn.external_power(q[:, :2], qd[:, :2], ext)
    np.testing.assert_allclose(power, np.sum(tau0 * qd[:, :2], 1) - p_ext, rtol=1e-9,
                               atol=1e-9 * np.abs(power).max())
    assert rel_err(power, np.sum(tau0 * qd[:, :2], 1) + p_ext) > 0.1


def test_static_machining_torque_is_minus_jt_transpose_moment():
    params = random_parameters(5, gravity=(0.0, 0.0, 0.0))
    model = dyn.WristModel.from_parameters(params)
    qa, _, _ = random_state(200, 14)
    zeros = np.zeros_like(qa)
    q = kin.actuator_motion(qa, zeros, zeros)[0]
    v, _ = kin.chain_directions(q)
    e3, _ = passive_axes(q)
    for lc, fc in ((0.06, 25.0), (0.15, 150.0)):
        m_ext = dyn.tool_tip_moment(v, dyn.machining_force(v, e3, fc), lc)
        tau = dyn.inverse_dynamics(model, qa, zeros, zeros, m_ext)
        j_t = body_jacobians(qa)[:, 2]
        np.testing.assert_allclose(tau, -np.einsum('nik,ni->nk', j_t, m_ext), rtol=1e-12,
                                   atol=1e-12 * fc)
        # |L_c v x f_c| = sqrt(2) L_c F_c (e3 is orthogonal to v)
        np.testing.assert_allclose(np.linalg.norm(m_ext, axis=1), math.sqrt(2.0) * lc * fc,
                                   rtol=1e-12)
        # virtual work: tau . qa' = - M_ext . w_t for any actuator rate
        rates = np.random.default_rng(9).normal(size=qa.shape)
        np.testing.assert_allclose(np.sum(tau * rates, 1),
                                   -dyn.external_power(qa, rates, m_ext), rtol=1e-10,
                                   atol=1e-10 * fc)
    # no load, no gravity, no motion: no torque
    np.testing.assert_allclose(dyn.inverse_dynamics(model, qa, zeros, zeros), 0.0, atol=1e-15)


def test_gravity_torque_is_the_potential_gradient(model):
    qa, _, _ = random_state(100, 15)
    zeros = np.zeros_like(qa)
    tau = dyn.inverse_dynamics(model, qa, zeros, zeros)
    h = 1e-6
    grad = np.empty_like(qa)
    for k in range(2):
        step = np.zeros(2)
        step[k] = h
        grad[:, k] = (dyn.energy(model, qa + step, zeros)[1]
                      - dyn.energy(model, qa - step, zeros)[1]) / (2 * h)
    assert rel_err(tau, grad) < 1e-7


def test_mass_matrix_symmetric_positive_definite(model):
    qa, qad, _ = random_state(500, 16, max_tilt=math.radians(85.0))
    m = dyn.mass_matrix(model, qa)
    np.testing.assert_allclose(m, np.swapaxes(m, 1, 2), rtol=0, atol=1e-15)
    assert (np.linalg.eigvalsh(m)[:, 0] > 0.0).all()
    # it is the acceleration part of the inverse dynamics (columns from unit accelerations)
    zeros = np.zeros_like(qa)
    h = dyn.inverse_dynamics(model, qa, qad, zeros)
    for k in range(2):
        unit = np.zeros_like(qa)
        unit[:, k] = 1.0
        col = dyn.inverse_dynamics(model, qa, qad, unit) - h
        np.testing.assert_allclose(col, m[:, :, k], rtol=1e-9, atol=1e-12)
    # and the kinetic energy equals the sum of the bodies' 1/2 w . I_O w
    q, qd, _ = kin.actuator_motion(qa, qad, zeros)
    w, _ = body_velocities(q, qd, np.zeros_like(q))
    rot = body_rotations(q)
    i_world = np.einsum('nbij,bjk,nblk->nbil', rot, model.inertia_o, rot)
    kinetic = 0.5 * np.einsum('nbi,nbij,nbj->n', w, i_world, w)
    kinetic += 0.5 * model.actuator_inertia * np.sum(qad * qad, 1)
    np.testing.assert_allclose(dyn.energy(model, qa, qad)[0], kinetic, rtol=1e-12)


def test_forward_dynamics_inverts_inverse_dynamics(model):
    qa, qad, qadd = random_state(300, 17)
    ext = np.random.default_rng(10).normal(0.0, 10.0, (300, 3))
    for e in (None, ext):
        tau = dyn.inverse_dynamics(model, qa, qad, qadd, e)
        np.testing.assert_allclose(dyn.forward_dynamics(model, qa, qad, tau, e), qadd,
                                   rtol=1e-9, atol=1e-9 * np.abs(qadd).max())
        np.testing.assert_allclose(
            np.einsum('nij,nj->ni', dyn.mass_matrix(model, qa), qadd)
            + dyn.bias_torques(model, qa, qad, e), tau, rtol=1e-9,
            atol=1e-10 * np.abs(tau).max())


def test_default_model_torques_are_plausible():
    # Traj II R = 0.15 m, gamma = 45 deg with the representative defaults: around a newton
    # metre (the paper reports 1.23 and 2.37 N m with its own, unpublished, inertias)
    model = dyn.WristModel.from_parameters(default_parameters())
    q, qd, qdd, _ = _traj_two_actuator_motion(np.linspace(0.0, 2 * math.pi * 0.15, 500))
    peak = np.abs(dyn.inverse_dynamics_joints(model, q, qd, qdd)).max(axis=0)
    assert ((peak > 0.3) & (peak < 5.0)).all()


def test_inverse_dynamics_joints_refuses_wrong_shapes():
    model = dyn.WristModel.from_parameters(default_parameters())
    with pytest.raises(ValueError, match=r'shape \(N, 4\)'):
        dyn.inverse_dynamics_joints(model, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)))
