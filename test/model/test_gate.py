"""The safety gate (model/gate.py): each rule refusing; a fuzz in which nothing unsafe passes."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model import identification as idf
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.command_envelope import smallest_inertia
from orthowrist_ros.model.estimator import (
    BaseParameters, full_theta, RecursiveLeastSquares)
from orthowrist_ros.model.gate import floor_reason, GateLimits, judge, prediction_spread
from orthowrist_ros.model.parameters import (
    default_parameters, MIN_JOINT_INERTIA, reasons, WristParameters)
from orthowrist_ros.model.plant import plant_model, PlantSpec

PARAMS = default_parameters()
BASE = BaseParameters.structural(PARAMS)
NOMINAL = full_theta(PARAMS, (0.05, 0.05, 0.3, 0.3))
SPEC = PlantSpec(mass_scale=(1.1, 0.9, 1.1, 0.9), inertia_scale=(1.3, 0.7, 1.3, 0.7),
                 payload_mass=0.5, payload_distance=0.1, friction=(0.1, 0.6))


def _theta(model, friction):
    out = []
    for b in range(4):
        i = model.inertia_o[b]
        out += [model.masses[b], *model.first_moment[b],
                i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    return np.array(out + [model.actuator_inertia] + list(friction))


TRUE = _theta(plant_model(dyn.WristModel.from_parameters(PARAMS), SPEC), (0.1, 0.1, 0.6, 0.6))


def _rows(n, seed, still=False):
    rng = np.random.default_rng(seed)
    if still:
        qa = np.tile(rng.uniform(-0.5, 0.5, (1, 2)), (n, 1))
        q, qd, qdd = kin.actuator_motion(qa, np.zeros((n, 2)), np.zeros((n, 2)))
    else:
        # A random Fourier series of four harmonics per actuator (a rich excitation).
        t = np.arange(n) * 0.004
        w = 2 * np.pi * 0.4 * np.arange(1, 5)
        a, b = rng.uniform(-0.15, 0.15, (2, 4, 2))
        arg = np.einsum('n,h->nh', t, w)
        qa = np.einsum('nh,ha->na', np.sin(arg), a) + np.einsum('nh,ha->na', np.cos(arg), b)
        qad = (np.einsum('nh,ha->na', np.cos(arg) * w, a)
               - np.einsum('nh,ha->na', np.sin(arg) * w, b))
        qadd = -(np.einsum('nh,ha->na', np.sin(arg) * w ** 2, a)
                 + np.einsum('nh,ha->na', np.cos(arg) * w ** 2, b))
        q, qd, qdd = kin.actuator_motion(qa, qad, qadd)
    return BASE.reduce(idf.full_regressor(idf.regressor_fast(q, qd, qdd, PARAMS.gravity), qd))


def _fit(y, tau, forgetting=1.0):
    rls = RecursiveLeastSquares(BASE.size, forgetting)
    rls.add_batch(y, tau)
    return rls.estimate()


def _good(noise=0.02, seed=1):
    rng = np.random.default_rng(seed)
    y, h = _rows(1500, seed), _rows(400, seed + 100)
    tau = y @ BASE.beta(TRUE) + noise * rng.standard_normal((1500, 2))
    tau_h = h @ BASE.beta(TRUE) + noise * rng.standard_normal((400, 2))
    return _fit(y, tau), h, tau_h


NO_FLOOR = {'floor_relative': 0.0, 'floor_absolute': 0.0}  # the floor rule off


def _judge(est, h, tau_h, in_force=NOMINAL, **limits):
    return judge(est, BASE, in_force, PARAMS, h, tau_h, GateLimits(**limits))


def test_a_good_estimate_is_accepted_and_predicts_the_plant():
    est, h, tau_h = _good()
    d = _judge(est, h, tau_h)
    assert d.accepted and d.rule == '' and d.params is not None, d.reason
    assert d.numbers['holdout_rms'] < 0.2 * d.numbers['in_force_rms']
    # It carries the estimate's precision: what its refinements are judged against.
    np.testing.assert_array_equal(d.precision, est.precision)
    np.testing.assert_allclose(d.friction, (0.1, 0.1, 0.6, 0.6), atol=0.02)
    assert reasons(d.params.to_flat()) == []


def test_an_estimate_from_holding_still_is_refused_as_not_exciting_enough():
    y = _rows(800, 2, still=True)
    est = _fit(y, y @ BASE.beta(TRUE))
    d = _judge(est, *_good()[1:])
    assert not d.accepted and d.rule == 'excitation' and 'not exciting enough' in d.reason


def test_a_non_finite_estimate_is_refused():
    est, h, tau_h = _good()
    bad = dataclasses.replace(est, values=np.where(np.arange(BASE.size) == 3, math.nan,
                                                   est.values))
    assert _judge(bad, h, tau_h).rule == 'finite'


def test_base_values_no_physical_set_has_are_refused():
    # Every inertia negative: no physical set, whatever the dependent parameters.
    est, h, tau_h = _good()
    d = _judge(dataclasses.replace(est, values=-est.values), h, tau_h, **NO_FLOOR)
    assert not d.accepted and d.rule == 'physical'
    assert 'not physically consistent' in d.reason


@pytest.mark.parametrize('scale', [1e100, -1e150, 1e200])
def test_finite_base_values_beyond_any_physical_scale_are_refused_not_raised(scale):
    # One effort sample far beyond any torque (a glitch of the drive's report, 1e200 N m)
    # puts estimates of such values through: the projection onto the physical sets does not
    # converge on them; that is a refusal, not an exception out of the gate.
    est, h, tau_h = _good()
    with np.errstate(all='ignore'):
        d = _judge(dataclasses.replace(est, values=scale * est.values), h, tau_h, **NO_FLOOR)
    assert not d.accepted and d.rule == 'physical' and d.reason


def test_a_mass_matrix_below_the_margin_is_refused():
    est, h, tau_h = _good()
    d = _judge(est, h, tau_h, min_inertia=0.05)
    assert not d.accepted and d.rule == 'mass_matrix' and 'least eigenvalue' in d.reason


def test_a_step_beyond_the_bound_is_refused():
    est, h, tau_h = _good()
    d = _judge(est, h, tau_h, max_step=0.05)
    assert not d.accepted and d.rule == 'step' and 'magnitude' in d.reason


def test_an_estimate_no_better_than_the_set_in_force_is_refused():
    est, h, tau_h = _good()
    d = _judge(est, h, tau_h, in_force=TRUE, **NO_FLOOR)
    assert not d.accepted and d.rule == 'better' and 'does not beat' in d.reason
    d = _judge(est, h[:40], tau_h[:40])
    assert not d.accepted and d.rule == 'holdout'


def test_floor_reason_keeps_a_set_the_estimate_changes_little():
    limits = GateLimits(floor_relative=0.004, floor_absolute=5e-4)
    # Floor 0.004 x 1 + 5e-4 = 4.5e-3 N m; a predicted change of 3.1e-3 N m RMS is within.
    why = floor_reason(0.0031, 1.0, limits)
    assert why is not None and 'within the floor' in why and '0.0045' in why
    assert floor_reason(0.006, 1.0, limits) is None
    # The absolute part alone: a torque RMS of zero (holding still) still has a floor.
    assert floor_reason(4e-4, 0.0, limits) is not None
    assert floor_reason(6e-4, 0.0, limits) is None
    # Off with both zero; nothing to judge by (not finite, negative): the other rules decide.
    assert floor_reason(0.0, 1.0, GateLimits(**NO_FLOOR)) is None
    assert floor_reason(math.nan, 1.0, limits) is None
    assert floor_reason(0.0032, -1.0, limits) is None


def test_the_gate_keeps_the_plants_own_set_and_replaces_a_wrong_one():
    # On held-out data of the plant, the plant's own parameters in force: a fit of the
    # noise predicts the held-out torques no better (refused); a change it makes within a
    # floor is not worth a replacement (the floor); the nominal set in force is replaced.
    est, h, tau_h = _good()
    kept = _judge(est, h, tau_h, in_force=TRUE)
    assert not kept.accepted and kept.rule == 'better', kept.reason
    floor = _judge(est, h, tau_h, in_force=TRUE, floor_relative=0.05)
    assert not floor.accepted and floor.rule == 'floor', floor.reason
    assert floor.params is None and 'within the floor' in floor.reason
    assert floor.numbers['predicted_change'] < 0.05 * floor.numbers['torque_rms'] + 2e-4
    replaced = _judge(est, h, tau_h, in_force=NOMINAL)
    assert replaced.accepted, replaced.reason


def _refine(rows_in_force, rows_now, held_out_bias=0.0, seed=3, **limits):
    # The set in force an estimate of `rows_in_force` rows of the plant, the estimate one of
    # `rows_now` (a superset: the same stream, further on); held_out_bias [N m] offsets
    # the held-out torques where the estimate predicts more than the set in force.
    rng = np.random.default_rng(seed)
    y = _rows(rows_now + 400, seed)
    y, h = y[:rows_now], y[rows_now:]  # held out: the 400 rows that follow
    tau = y @ BASE.beta(TRUE) + 0.01 * rng.standard_normal((rows_now, 2))
    old, new = _fit(y[:rows_in_force], tau[:rows_in_force]), _fit(y, tau)
    tau_h = h @ BASE.beta(TRUE) + 0.01 * rng.standard_normal((400, 2))
    tau_h -= held_out_bias * np.sign(h @ (new.values - old.values))
    in_force = BASE.full(old.values, NOMINAL)
    return judge(new, BASE, in_force, PARAMS, h, tau_h, GateLimits(**limits), old.precision)


def test_a_refinement_of_the_estimate_in_force_is_taken_without_significance():
    # More data of the same plant: better in expectation, not significantly so on 400
    # held-out rows; taken as a refinement (its predicted torques more certain).
    d = _refine(600, 3000, **NO_FLOOR)
    assert d.accepted and 'refinement' in d.reason, d.reason
    assert d.numbers['spread'] <= 0.8 * d.numbers['in_force_spread']
    assert d.numbers['significance'] < 3.0
    # The same estimate against a set in force of no known precision: the significance test.
    rng = np.random.default_rng(3)
    y = _rows(3400, 3)
    y, h = y[:3000], y[3000:]
    tau = y @ BASE.beta(TRUE) + 0.01 * rng.standard_normal((3000, 2))
    old = _fit(y[:600], tau[:600])
    tau_h = h @ BASE.beta(TRUE) + 0.01 * rng.standard_normal((400, 2))
    plain = judge(_fit(y, tau), BASE, BASE.full(old.values, NOMINAL), PARAMS, h, tau_h,
                  GateLimits(**NO_FLOOR))
    assert not plain.accepted and plain.rule == 'better', plain.reason


def test_a_refinement_the_held_out_data_find_worse_or_not_more_certain_is_refused():
    worse = _refine(600, 3000, held_out_bias=0.01, **NO_FLOOR)
    assert not worse.accepted and worse.rule == 'better', worse.reason
    assert worse.numbers['holdout_rms'] > worse.numbers['in_force_rms']
    alike = _refine(2800, 3000, **NO_FLOOR)  # hardly more data: hardly more certain
    assert not alike.accepted and alike.rule == 'better', alike.reason
    assert alike.numbers['spread'] > 0.8 * alike.numbers['in_force_spread']


def test_prediction_spread_is_the_rms_of_the_rows_standard_deviations():
    rng = np.random.default_rng(0)
    y = rng.standard_normal((50, 3))
    a = rng.standard_normal((3, 3))
    cov = a @ a.T + np.eye(3)
    want = math.sqrt(np.mean([row @ cov @ row for row in y]))
    assert prediction_spread(y, np.linalg.inv(cov)) == pytest.approx(want, rel=1e-12)
    # No covariance to compare (singular, not finite): NaN, which refines nothing.
    assert math.isnan(prediction_spread(y, np.zeros((3, 3))))
    assert math.isnan(prediction_spread(y, np.full((3, 3), math.inf)))


def _safe(params: WristParameters) -> None:
    assert reasons(params.to_flat()) == []
    low, _ = smallest_inertia(PointDynamics(dyn.WristModel.from_parameters(params)),
                              params.max_tilt)
    assert low >= MIN_JOINT_INERTIA


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), noise=st.floats(0.0, 0.5),
       outliers=st.floats(0.0, 0.2), outlier_size=st.floats(1.0, 500.0),
       nans=st.floats(0.0, 0.1), stall=st.floats(0.0, 1.0), still=st.booleans(),
       wrench=st.floats(-20.0, 20.0), forgetting=st.sampled_from([1.0, 0.999, 0.99]))
def test_fuzz_every_accepted_set_passes_the_validators_and_the_mass_matrix_check(
        seed, noise, outliers, outlier_size, nans, stall, still, wrench, forgetting):
    rng = np.random.default_rng(seed)
    n = 1500
    y = _rows(n, seed, still=still)
    tau = y @ BASE.beta(TRUE) + noise * rng.standard_normal((n, 2))
    # Outliers, NaN, a stall (the same sample repeated: a frozen sensor) and an unannounced
    # wrench (a constant torque the model does not know of).
    hit = rng.random((n, 2)) < outliers
    tau[hit] += outlier_size * rng.choice([-1.0, 1.0], hit.sum())
    tau[rng.random((n, 2)) < nans] = math.nan
    k = int(stall * n)
    if k:
        y[n - k:] = y[n - k]
        tau[n - k:] = tau[n - k]
    tau += wrench * np.array([0.3, -0.2])
    h = _rows(300, seed + 1, still=still)
    tau_h = h @ BASE.beta(TRUE) + noise * rng.standard_normal((300, 2))
    tau_h += wrench * np.array([0.3, -0.2])
    tau_h[rng.random((300, 2)) < nans] = math.nan
    d = judge(_fit(y, tau, forgetting), BASE, NOMINAL, PARAMS, h, tau_h)
    # And against an estimate in force of the first half of the data (a refinement).
    part = _fit(y[:n // 2], tau[:n // 2], forgetting)
    in_force = BASE.full(part.values, NOMINAL) if part.excited else NOMINAL
    refined = judge(_fit(y, tau, forgetting), BASE, in_force, PARAMS, h, tau_h,
                    GateLimits(), part.precision)
    for d in (d, refined):
        if d.accepted:
            _safe(d.params)
            assert all(x >= 0.0 for x in d.friction)
        else:
            assert d.rule and d.reason
