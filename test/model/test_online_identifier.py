"""The online identifier (model/online_identifier.py) on the excitation, without ROS."""

import math

import numpy as np
import pytest

from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model import identification as idf
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.estimator import BaseParameters
from orthowrist_ros.model.excitation import ExcitationTrajectory, PERIOD
from orthowrist_ros.model.online_identifier import (
    external_torques, IdentifierSettings, OnlineIdentifier)
from orthowrist_ros.model.parameters import default_parameters, reasons
from orthowrist_ros.model.plant import plant_model, PlantSpec

PARAMS = default_parameters()
BASE = BaseParameters.structural(PARAMS)
FRICTION = (0.05, 0.05, 0.3, 0.3)
PLANT = plant_model(dyn.WristModel.from_parameters(PARAMS), PlantSpec(
    mass_scale=(1.1, 0.9, 1.1, 0.9), inertia_scale=(1.3, 0.7, 1.3, 0.7), payload_mass=0.5,
    payload_distance=0.1))


def _stream(seconds, noise=0.02, seed=0, plant=PLANT):
    # The plant's exact torques along the excitation (and its gear friction, 0.1 / 0.6), with
    # noise: what joint_states would carry with a perfect servo.
    tr = ExcitationTrajectory(cycles=max(1.0, (seconds - 2.0) / PERIOD))
    t = np.arange(0.0, tr.duration, 0.001)
    q, qd, qdd = kin.ik_motion(*tr.sample(t))
    tau = dyn.inverse_dynamics_joints(plant, q, qd, qdd)
    tau += 0.1 * qd[:, :2] + 0.6 * np.tanh(qd[:, :2] / 0.01)
    tau += noise * np.random.default_rng(seed).standard_normal(tau.shape)
    return t, q[:, :2], qd[:, :2], tau


def _feed(ident, t, q, qd, tau, t0=0.0):
    decisions = []
    for k in range(t.size):
        d = ident.add(t0 + t[k], q[k], qd[k], tau[k])
        if d is not None:
            decisions.append(d)
            if d.accepted:
                ident.adopt(d)
    return decisions


def test_the_prediction_error_falls_and_every_applied_set_is_valid():
    ident = OnlineIdentifier(PARAMS, FRICTION, base=BASE)
    t, q, qd, tau = _stream(12.0)
    before = None
    decisions = []
    for k in range(t.size):
        d = ident.add(t[k], q[k], qd[k], tau[k])
        if d is None:
            continue
        if before is None and ident.holdout:
            before = ident.prediction()
        decisions.append(d)
        if d.accepted:
            assert reasons(d.params.to_flat()) == []
            ident.adopt(d)
    # The first decision (the first second, most of it the ramp) is refused: not exciting
    # enough, or a step too large from what so few rows give.
    assert ident.applied >= 1 and not decisions[0].accepted
    assert decisions[0].rule in ('excitation', 'step')
    assert ident.prediction() < 0.2 * before
    np.testing.assert_allclose(ident.friction, (0.1, 0.1, 0.6, 0.6), atol=0.03)


def test_bad_samples_are_dropped_and_holding_still_changes_nothing():
    ident = OnlineIdentifier(PARAMS, FRICTION, base=BASE)
    ident.add(0.0, (0.1, 0.0), (0.0, 0.0), (math.nan, 0.0))
    ident.add(0.001, (0.1, 0.0), (0.0, 0.0), (0.2, 0.0))
    ident.add(0.001, (0.1, 0.0), (0.0, 0.0), (0.2, 0.0))  # not later
    assert ident.dropped == 2 and ident.samples == 1
    tau = PointDynamics(PLANT).inverse(0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    for k in range(2, 5000):
        d = ident.add(k * 0.001, (0.1, 0.0), (0.0, 0.0), tau)
        assert d is None or (not d.accepted and d.rule == 'excitation')
    assert ident.applied == 0 and (ident.in_force == ident.configured_theta).all()


def test_a_payload_step_is_detected_and_learned_again_and_rollback_restores():
    settings = IdentifierSettings()
    ident = OnlineIdentifier(PARAMS, FRICTION, settings, base=BASE)
    _feed(ident, *_stream(10.0, seed=1))
    learned = ident.prediction()
    heavier = plant_model(dyn.WristModel.from_parameters(PARAMS), PlantSpec(
        mass_scale=(1.1, 0.9, 1.1, 0.9), inertia_scale=(1.3, 0.7, 1.3, 0.7), payload_mass=1.0,
        payload_distance=0.1))
    t, q, qd, tau = _stream(10.0, seed=2, plant=heavier)
    _feed(ident, t[:1500], q[:1500], qd[:1500], tau[:1500], 10.5)
    stepped = ident.prediction()
    _feed(ident, t[1500:], q[1500:], qd[1500:], tau[1500:], 10.5)
    assert ident.changes >= 1
    assert stepped > 2.0 * learned
    assert ident.prediction() < 0.5 * stepped
    ident.rollback()
    assert (ident.in_force == ident.configured_theta).all() and ident.params is PARAMS


def test_an_external_load_is_taken_off_the_efforts():
    q = kin.actuator_motion(np.array([[0.2, -0.1]]), np.zeros((1, 2)), np.zeros((1, 2)))[0][0]
    moment = (1.0, -2.0, 0.5)
    got = external_torques(tuple(q), moment)
    want = dyn.inverse_dynamics_joints(
        dyn.WristModel.from_parameters(PARAMS), q[None], np.zeros((1, 4)), np.zeros((1, 4)),
        moment) - dyn.inverse_dynamics_joints(
        dyn.WristModel.from_parameters(PARAMS), q[None], np.zeros((1, 4)), np.zeros((1, 4)))
    assert got == pytest.approx(tuple(want[0]), abs=1e-12)
    assert external_torques(tuple(q), None) == (0.0, 0.0)


class _Rows(OnlineIdentifier):
    # The filtered rows and efforts as the identifier would use them, none fitted or judged.
    def __init__(self, settings):
        super().__init__(PARAMS, FRICTION, settings, BASE)
        self.rows = []

    def _use(self, t, rows, tau):
        self.rows.append((t, rows, tau))


def _closed_loop(seconds):
    # The drives of motor_node (Heun at 1 kHz, each command held over its period, the effort
    # reported at its end; the reference's acceleration from successive commands) following
    # the excitation with the exact feed-forward of PLANT.
    from orthowrist_ros.model.actuators import DriveLimits, DriveModel, Friction, ServoGains
    from orthowrist_ros.model.simulator import CommandReference, WristSimulator

    gear = Friction(0.1, 0.6, 0.01)
    drive = DriveModel(DriveLimits.from_parameters(PARAMS.actuators), ServoGains(400.0, 5.0),
                       gear, True, gear, 50.0)
    model = dyn.WristModel.from_parameters(PARAMS)
    sim = WristSimulator(model, drive, 1000.0, method='rk2', plant=PLANT)
    ff = PointDynamics(PLANT)
    tr = ExcitationTrajectory(cycles=max(1.0, (seconds - 2.0) / PERIOD))
    q0 = kin.ik_point(*tr.sample_point(0.0))[0]
    sim.reset(0.0, (q0[0], q0[1]))
    out, ref = [], None
    for k in range(int(tr.duration * 1000.0)):
        t = k / 1000.0
        q, qd, qdd = kin.ik_point(*tr.sample_point(t))
        if ref is not None:
            sim.advance(t, ref)
            out.append((t, sim.position, sim.velocity, sim.torque))
        # The reference's acceleration from successive commands, as motor_node's.
        acc = (0.0, 0.0) if ref is None else ((qd[0] - ref.qd[0]) * 1000.0,
                                              (qd[1] - ref.qd[1]) * 1000.0)
        ref = CommandReference(t, (q[0], q[1]), (qd[0], qd[1]), ff.torques(q, qd, qdd), acc)
    return out


def _truth_residual(samples, settings):
    rows = _Rows(settings)
    for t, q, qd, tau in samples:
        rows.add(t, q, qd, tau)
    theta = np.concatenate([idf.theta_from_model(PLANT), (0.1, 0.1, 0.6, 0.6)])
    y = np.concatenate([r[1] for r in rows.rows])
    tau = np.concatenate([r[2] for r in rows.rows])
    keep = np.isfinite(tau)
    return math.sqrt(float(np.mean((tau[keep] - y[keep] @ BASE.beta(theta)) ** 2)))


@pytest.mark.slow
def test_the_efforts_of_held_commands_are_paired_half_a_period_later():
    # With the plant's own parameters, the rows predict the efforts of the closed loop (held
    # commands, the effort at the end of each period) far better when each sample's motion is
    # paired with the mean of its and the next effort than with its own: the feed-forward's
    # step at every command otherwise reads as half a period of lag.
    samples = _closed_loop(4.0)
    aligned = _truth_residual(samples, IdentifierSettings())
    own = _truth_residual(samples, IdentifierSettings(effort_alignment=0.0))
    assert aligned < 0.5 * own


def test_rows_are_left_out_around_a_rate_reversal_only():
    # Actuator 1 swings (its rate 0.5 cos(t) crosses zero at pi / 2 s); actuator 2 turns at
    # a constant 0.5 rad/s. Only actuator 1's rows whose window holds a rate within the band
    # of zero are left out.
    s = IdentifierSettings(update_period=1e9)
    rows = _Rows(s)
    t = np.arange(0.0, 3.0, 0.001)
    for k in range(t.size):
        rows.add(t[k], (0.5 * math.sin(t[k]), 0.5 * t[k]), (0.0, 0.0), (0.1, 0.2))
    times = np.array([r[0] for r in rows.rows])
    out1 = np.array([not math.isfinite(r[2][0]) for r in rows.rows])
    out2 = np.array([not math.isfinite(r[2][1]) for r in rows.rows])
    assert not out2.any() and out1.any()
    assert np.isnan(np.array([r[1][0] for r in rows.rows])[out1]).all()
    # |0.5 cos t| < band within asin(band / 0.5) of pi / 2; the window reaches half_window
    # samples either side of the row's time.
    reach = math.asin(s.reversal_band / 0.5) + (s.half_window + 1) * 0.001
    assert (np.abs(times[out1] - math.pi / 2) < reach).all()
    near = np.abs(times - math.pi / 2) < reach - 0.003
    assert out1[near].all()


def test_settings_refuse_an_alignment_outside_a_period_and_a_negative_band():
    with pytest.raises(ValueError, match='effort_alignment'):
        IdentifierSettings(effort_alignment=1.5)
    with pytest.raises(ValueError, match='reversal_band'):
        IdentifierSettings(reversal_band=-0.1)


@pytest.mark.parametrize('glitch', [1.0e6, -1.0e6])
def test_one_sample_stamped_far_off_does_not_blind_the_identifier(glitch):
    # One joint_states of another time base (a second publisher, a clock far ahead), or
    # the stream starting over (a replay restarted under use_sim_time): the samples after it
    # go back in time. They start a new sequence instead of being dropped for ever.
    ident = OnlineIdentifier(PARAMS, FRICTION, base=BASE)
    t, q, qd, tau = _stream(12.0)
    cut = 2000
    _feed(ident, t[:cut], q[:cut], qd[:cut], tau[:cut])
    before = ident.prediction()
    ident.add(t[cut] + glitch, q[cut], qd[cut], tau[cut])
    if glitch < 0.0:  # the stream starts over at its own earlier time
        t = t + glitch
    decisions = _feed(ident, t[cut + 1:], q[cut + 1:], qd[cut + 1:], tau[cut + 1:])
    assert ident.dropped == 0 and ident.restarts >= 1
    assert any(d.accepted for d in decisions)
    assert ident.prediction() < 0.2 * before
    # A late or repeated sample of the running stream is still dropped.
    last = ident._last_t
    ident.add(last, q[-1], qd[-1], tau[-1])
    ident.add(last - 0.5 * ident.settings.max_gap, q[-1], qd[-1], tau[-1])
    assert ident.dropped == 2


def _with_one_glitch(stream, glitch):
    # The stream fed whole to one identifier, and to another with sample `cut` replaced by
    # glitch(t, q, qd, tau) (dropped, counted): both, and the second's later decisions.
    t, q, qd, tau = stream
    cut = 1100  # after the first decision, before the first set is accepted
    clean = OnlineIdentifier(PARAMS, FRICTION, base=BASE)
    _feed(clean, t, q, qd, tau)
    ident = OnlineIdentifier(PARAMS, FRICTION, base=BASE)
    _feed(ident, t[:cut], q[:cut], qd[:cut], tau[:cut])
    assert ident.add(*glitch(t[cut], q[cut], qd[cut], tau[cut])) is None
    assert ident.dropped == 1
    return clean, ident, _feed(ident, t[cut + 1:], q[cut + 1:], qd[cut + 1:], tau[cut + 1:])


@pytest.mark.parametrize('effort', [1.0e6, -1.0e200])
def test_one_effort_beyond_any_drive_is_dropped_and_learning_goes_on(effort):
    # A glitch of the drive's report (or a second publisher's): an effort no drive delivers.
    # Fitted before the first set was learned, it held the estimator off for its whole
    # memory (every later set refused, the held-out error tens of times the clean run's).
    stream = _stream(12.0)
    clean, ident, decisions = _with_one_glitch(
        stream, lambda t, q, qd, tau: (t, q, qd, (effort, tau[1])))
    assert any(d.accepted for d in decisions)
    assert ident.prediction() <= 1.05 * clean.prediction()


@pytest.mark.parametrize('jump', [1.0, 1.0e3])
def test_one_position_no_drive_reaches_is_dropped_and_a_lasting_offset_taken_up(jump):
    # An encoder glitch (or a second publisher's sample): a position the wrist cannot reach
    # from the last within a period at any speed its drives make. Fitted, its accelerations
    # held the estimator off; a lasting offset (a re-homing) is taken up after max_gap.
    t, q, qd, tau = stream = _stream(12.0)
    clean, ident, _ = _with_one_glitch(
        stream, lambda t, q, qd, tau: (t, (q[0] + jump, q[1]), qd, tau))
    assert ident.applied >= 1 and ident.prediction() <= 1.05 * clean.prediction()
    # From now on the encoder reads `jump` more: dropped for max_gap, then a new window.
    last = ident._last_t
    for k in range(1, 40):
        ident.add(last + 1e-3 * k, (q[-1][0] + jump, q[-1][1]), qd[-1], tau[-1])
    gap = ident.settings.max_gap
    assert 1 + gap / 1e-3 - 1 <= ident.dropped <= 1 + gap / 1e-3 + 1


class _Logged(OnlineIdentifier):
    # Every filtered sample the identifier takes, logged (then held out or fitted as ever).
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.log = []

    def _use(self, t, rows, tau) -> None:
        self.log.append((t, rows, tau))
        super()._use(t, rows, tau)


def test_held_out_samples_are_fitted_once_they_age_out_and_never_while_held():
    # No forgetting to speak of (a memory of 1e9 s): the estimator's information is the sum
    # over the samples fitted, which must be every sample taken but those held out now.
    ident = _Logged(PARAMS, FRICTION, IdentifierSettings(memory=1e9), base=BASE)
    t, q, qd, tau = _stream(8.0)
    for k in range(t.size):
        ident.add(t[k], q[k], qd[k], tau[k])
    assert ident.holdout and ident.held > len(ident.holdout)  # some aged out
    held_now = {h[0] for h in ident.holdout}
    newest = ident.holdout[-1][0]
    assert all(newest - x <= ident.settings.holdout_span for x in held_now)
    info = np.zeros_like(ident.estimator.info)
    for when, rows, efforts in ident.log:
        keep = np.isfinite(efforts)
        if when not in held_now and keep.any():
            info += rows[keep].T @ rows[keep]
    np.testing.assert_allclose(ident.estimator.info, info, rtol=1e-6)


def test_the_rows_noise_correlation_is_the_kernels_at_the_rows_lags():
    # The Gaussian of standard deviation s = half_window / 4 samples: white noise through it
    # has the autocorrelation exp(-L^2 / (4 s^2)) at a lag of L samples (the continuous
    # kernel's, which the 4-sigma truncated discrete one matches closely).
    s = IdentifierSettings()
    ident = OnlineIdentifier(PARAMS, FRICTION, s, base=BASE)
    sd = s.half_window / 4.0
    lags = np.arange(s.decimation, 2 * s.half_window + 1, s.decimation)
    want = 1.0 + 2.0 * np.exp(-lags ** 2 / (4.0 * sd ** 2)).sum()
    assert ident.estimator.correlation == pytest.approx(want, rel=2e-3)


def test_the_precision_in_force_is_the_applied_estimates_until_rollback():
    ident = OnlineIdentifier(PARAMS, FRICTION, base=BASE)
    assert ident.in_force_precision is None
    decisions = _feed(ident, *_stream(6.0))
    applied = [d for d in decisions if d.accepted]
    assert applied and ident.in_force_precision is not None
    assert np.all(np.linalg.eigvalsh(ident.in_force_precision) > 0.0)
    ident.rollback()
    assert ident.in_force_precision is None
    # A set taken from another (ros2 param set) is no estimate of this identifier's.
    d = ident.decide()
    if d.accepted:
        ident.adopt(d)
    ident.take_in_force(PARAMS)
    assert ident.in_force_precision is None
