"""Simulated wrist: float-only dynamics against the batch model, integration, drives, stop."""

import math

import numpy as np
import pytest

from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model.actuators import (
    DriveLimits, DriveModel, Friction, ServoGains, stop_profile)
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.simulator import (
    CommandReference, StopReference, WristSimulator)

MODEL = dyn.WristModel.from_parameters()
LIMITS = DriveLimits.from_parameters(default_parameters().actuators)


def _drive(kp=400.0, kd=5.0, **kw) -> DriveModel:
    return DriveModel(LIMITS, ServoGains(kp, kd), **kw)


def test_point_model_matches_batch_dynamics():
    point = PointDynamics(MODEL)
    rng = np.random.default_rng(7)
    for _ in range(20):
        qa, qad = rng.uniform(-0.9, 0.9, 2), rng.uniform(-8.0, 8.0, 2)
        qadd, ext = rng.uniform(-200.0, 200.0, 2), rng.uniform(-20.0, 20.0, 3)
        ref = dyn.inverse_dynamics(MODEL, qa[None], qad[None], qadd[None], ext[None])[0]
        assert np.allclose(point.inverse(*qa, *qad, *qadd, ext), ref, rtol=1e-9, atol=1e-9)
        assert np.allclose(point.inverse(*qa, *qad, *qadd),
                           dyn.inverse_dynamics(MODEL, qa[None], qad[None], qadd[None])[0])
        tau = rng.uniform(-5.0, 5.0, 2)
        ref_acc = dyn.forward_dynamics(MODEL, qa[None], qad[None], tau[None], ext[None])[0]
        assert np.allclose(point.forward(*qa, *qad, *tau, ext), ref_acc, rtol=1e-9, atol=1e-7)


def _free_sim(q0):
    # No servo, no friction, no speed limit: the bare mechanism under gravity.
    free = DriveModel(DriveLimits(74.0, 23.0, 1e6, 1e6), ServoGains(0.0, 0.0))
    return WristSimulator(MODEL, free, 5000.0, q=q0)


class _Zero:
    def at(self, t):
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


def test_free_motion_conserves_energy():
    sim = _free_sim((0.4, -0.3))
    qa = np.array([[0.4, -0.3]])
    e0 = sum(x[0] for x in dyn.energy(MODEL, qa, np.zeros((1, 2))))
    energies, kinetic = [], []
    for k in range(1, 201):
        sim.advance(k * 1e-3, _Zero())
        ek, ep = dyn.energy(MODEL, np.array([sim.position]), np.array([sim.velocity]))
        energies.append(ek[0] + ep[0])
        kinetic.append(ek[0])
    # It really moved (gravity swings it) and semi-implicit Euler kept the energy to a
    # small fraction of the kinetic energy it exchanged.
    assert np.hypot(*np.subtract(sim.position, (0.4, -0.3))) > 0.05
    assert np.abs(np.array(energies) - e0).max() < 1e-2 * max(kinetic)


def test_substeps_follow_internal_rate_and_time_is_explicit():
    sim = WristSimulator(MODEL, _drive(), 8000.0)
    report = sim.advance(0.001, _Zero())
    assert report.substeps == 8
    assert sim.t == 0.001
    assert sim.advance(0.001, _Zero()).substeps == 0  # no time, no motion
    assert sim.advance(0.0005, _Zero()).substeps == 0  # never backwards
    with pytest.raises(ValueError, match='internal rate'):
        WristSimulator(MODEL, _drive(), 500.0)
    with pytest.raises(ValueError, match='integration method'):
        WristSimulator(MODEL, _drive(), 1000.0, method='rk3')


def _sine_command(t, amp=0.3, freq=1.5):
    w = 2.0 * math.pi * freq
    q = (amp * math.sin(w * t), 0.5 * amp * math.sin(w * t + 0.7))
    qd = (amp * w * math.cos(w * t), 0.5 * amp * w * math.cos(w * t + 0.7))
    qdd = (-amp * w * w * math.sin(w * t), -0.5 * amp * w * w * math.sin(w * t + 0.7))
    return q, qd, qdd


def _track(drive, friction_ff=True, rate=1000.0, duration=1.5):
    point = PointDynamics(MODEL)
    q0, _, _ = _sine_command(0.0)
    sim = WristSimulator(MODEL, drive, 5000.0, q=q0, qd=_sine_command(0.0)[1])
    errors = []
    for k in range(int(duration * rate)):
        t = k / rate
        q, qd, qdd = _sine_command(t)
        tau = point.inverse(*q, *qd, *qdd)
        sim.advance((k + 1) / rate, CommandReference(t, q, qd, tau))
        errors.append(np.subtract(sim.position, _sine_command((k + 1) / rate)[0]))
    return np.sqrt(np.mean(np.square(errors)))


def test_feed_forward_tracks_far_better_than_pd_alone():
    friction = Friction(0.05, 0.3)
    with_ff = _track(_drive(friction=friction, compensation=friction))
    without = _track(_drive(friction=friction, compensation=friction, feed_forward=False))
    assert without > 1e-3  # PD alone lags by torque / kp: millirad
    assert with_ff < without / 5.0


def test_uncompensated_friction_costs_tracking():
    friction = Friction(0.05, 0.3)
    compensated = _track(_drive(friction=friction, compensation=friction))
    plain = _track(_drive(friction=friction))
    assert plain > 2.0 * compensated


def test_torque_saturation_and_speed_limit():
    sim = WristSimulator(MODEL, _drive(), 5000.0)
    # A 1 rad step: the servo asks for 400 N m, the drive gives 74 N m.
    step = CommandReference(0.0, (1.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    report = sim.advance(0.001, step)
    assert report.torque_saturated[0] == report.substeps
    assert sim.torque[0] == pytest.approx(74.0)
    peak = 0.0
    t = 0.001
    while t < 0.3:
        t += 0.001
        report = sim.advance(t, step)
        peak = max(peak, abs(sim.velocity[0]))
    # 74 N m on ~0.015 kg m^2 would reach far beyond 8.5 rad/s; the limiter holds it.
    assert peak <= LIMITS.max_speed * 1.02
    assert peak > 0.9 * LIMITS.max_speed


def test_controlled_stop_brings_the_wrist_to_rest_within_limits():
    point = PointDynamics(MODEL)
    drive = _drive(friction=Friction(0.05, 0.3), compensation=Friction(0.05, 0.3))
    q0, qd0 = (0.5, -0.2), (5.0, -3.0)
    sim = WristSimulator(MODEL, drive, 5000.0, q=q0, qd=qd0)
    profile = stop_profile(q0, qd0, (0.0, 0.0), 20.0, 400.0)
    ref = StopReference(0.0, profile, point)
    taus, rates = [], []
    t = 0.0
    while t < profile.duration + 0.3:
        t += 0.001
        report = sim.advance(t, ref)
        assert report.torque_saturated == (0, 0)
        taus.append(sim.torque)
        rates.append(sim.velocity)
    rates = np.abs(np.array(rates))
    assert np.abs(sim.velocity).max() < 1e-3
    final = profile.at_time(profile.duration)[0]
    assert np.allclose(sim.position, final, atol=1e-3)
    assert rates.max() <= max(abs(x) for x in qd0) * 1.01
    assert np.abs(taus).max() < LIMITS.max_torque


def test_joint_state_matches_actuator_motion():
    from orthowrist_ros.model import kinematics as kin
    from orthowrist_ros.model.simulator import joint_state
    qa, qad = np.array([[0.5, -0.3]]), np.array([[2.0, 4.0]])
    q, qd, _ = kin.actuator_motion(qa, qad, np.zeros((1, 2)))
    pos, vel = joint_state(0.5, -0.3, 2.0, 4.0)
    assert np.allclose(pos, q[0]) and np.allclose(vel, qd[0])


def test_rk4_with_one_substep_per_command_matches_fine_integration():
    # Second method: RK4 at 1 kHz (motor_node's default) against RK4 at 20 kHz and against
    # semi-implicit Euler, whose first-order error shrinks with its substeps towards it.
    from orthowrist_ros.model.actuators import Friction
    friction = Friction(0.05, 0.3, 0.01)
    drive = _drive(friction=friction, compensation=friction)
    finals = {}
    for rate, method in ((1000.0, 'rk4'), (20000.0, 'rk4'), (5000.0, 'euler'),
                         (20000.0, 'euler'), (1000.0, 'rk2')):
        sim = WristSimulator(MODEL, drive, rate, q=_sine_command(0.0)[0],
                             qd=_sine_command(0.0)[1], method=method)
        worst = 0.0
        for k in range(1, 401):
            t = k * 1e-3
            q, qd, qdd = _sine_command(t - 1e-3)
            tau = sim.point.inverse(*q, *qd, *qdd)
            sim.advance(t, CommandReference(t - 1e-3, q, qd, tau, qdd))
            worst = max(worst, float(np.abs(np.subtract(sim.position, _sine_command(t)[0])).max()))
        finals[(rate, method)] = (np.array(sim.position + sim.velocity), worst)
    rk4_fine = finals[(20000.0, 'rk4')][0]
    assert np.abs(finals[(1000.0, 'rk4')][0][:2] - rk4_fine[:2]).max() < 1e-6
    # Heun (motor_node's default) closer to it than 20 Euler substeps.
    e_rk2 = np.abs(finals[(1000.0, 'rk2')][0][:2] - rk4_fine[:2]).max()
    e5 = np.abs(finals[(5000.0, 'euler')][0][:2] - rk4_fine[:2]).max()
    e20 = np.abs(finals[(20000.0, 'euler')][0][:2] - rk4_fine[:2]).max()
    assert 2.5 < e5 / e20 < 5.5  # first order: 4x the substeps, ~1/4 of the error
    assert e_rk2 < e20
    # It really tracks the sine (to a fraction of a milliradian) with one substep per ms.
    assert finals[(1000.0, 'rk4')][1] < 1e-3


@pytest.mark.parametrize('method', ['rk2', 'rk4'])
def test_one_substep_per_command_settles_at_rest_without_ringing(method):
    # The Coulomb friction's tanh is stiff near rest (0.3 N m over 0.01 rad/s on ~0.015 kg m^2):
    # one RK step per ms there rings; the simulator takes more while a rate is near zero.
    from orthowrist_ros.model.actuators import Friction
    friction = Friction(0.05, 0.3, 0.01)
    drive = _drive(friction=friction, compensation=friction)
    sim = WristSimulator(MODEL, drive, 1000.0, q=(0.2, -0.1), qd=(0.5, -0.4), method=method)
    point = sim.point
    hold = (0.25, -0.15)
    tau = point.inverse(*hold, 0.0, 0.0, 0.0, 0.0)
    ref = CommandReference(0.0, hold, (0.0, 0.0), tau)
    substeps = [sim.advance(k * 1e-3, ref).substeps for k in range(1, 1001)]
    assert max(abs(w) for w in sim.velocity) < 1e-6  # at rest, not a limit cycle
    assert np.abs(np.subtract(sim.position, hold)).max() < 1e-3
    assert min(substeps) == 1 and max(substeps) > 1  # one while moving, more near rest


@pytest.mark.parametrize('method', ['rk2', 'rk4'])
def test_the_stiffness_substeps_are_bounded_for_any_friction_in_range(method):
    # Coulomb 100 N m over 1e-5 rad/s (both within motor_node's ranges) asked for ~8e5
    # substeps of one 1 ms command; the count is capped, the state stays finite and bounded.
    from orthowrist_ros.model.actuators import Friction
    from orthowrist_ros.model.simulator import MAX_STIFF_SUBSTEPS
    friction = Friction(0.05, 100.0, 1e-5)
    drive = _drive(friction=friction, compensation=friction)
    sim = WristSimulator(MODEL, drive, 1000.0, q=(0.2, -0.1), method=method)
    hold = (0.2, -0.1)
    ref = CommandReference(0.0, hold, (0.0, 0.0), sim.point.inverse(*hold, 0.0, 0.0, 0.0, 0.0))
    for k in range(1, 101):
        report = sim.advance(k * 1e-3, ref)
        assert 1 <= report.substeps <= MAX_STIFF_SUBSTEPS
    assert all(math.isfinite(x) for x in sim.position + sim.velocity + sim.torque)
    assert all(abs(x) <= LIMITS.max_torque for x in sim.torque)
