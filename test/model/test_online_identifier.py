"""The online identifier (model/online_identifier.py) on the excitation, without ROS."""

import math

import numpy as np
import pytest

from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.estimator import BaseParameters
from orthowrist_ros.model.excitation import ExcitationTrajectory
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
    tr = ExcitationTrajectory(cycles=max(1.0, (seconds - 2.0) / 1.25))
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
    assert ident.applied >= 1 and decisions[0].rule == 'excitation'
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
