"""The fast regressor and the recursive estimator (model/identification.py, estimator.py)."""

import math

import numpy as np
import pytest

from orthowrist_ros.analysis import identify
from orthowrist_ros.errors import InputError
from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model import identification as idf
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.estimator import (
    BaseParameters, full_theta, N_FULL, RecursiveLeastSquares)
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.plant import plant_model, PlantSpec

PARAMS = default_parameters()
RNG = np.random.default_rng(11)


def _motion(n, rng=RNG, rate=5.0, acc=50.0):
    qa = rng.uniform(-0.8, 0.8, (n, 2))
    return kin.actuator_motion(qa, rng.uniform(-rate, rate, (n, 2)),
                               rng.uniform(-acc, acc, (n, 2)))


@pytest.mark.parametrize('gravity', [(0.0, 0.0, -9.81), (1.5, -2.0, -9.0)])
def test_the_fast_regressor_equals_the_one_built_from_inverse_dynamics(gravity):
    q, qd, qdd = _motion(60)
    slow = identify.regressor(q, qd, qdd, gravity)
    fast = idf.regressor_fast(q, qd, qdd, gravity)
    assert np.abs(fast - slow).max() <= 1e-9
    for k in (0, 17, 59):
        point = idf.regressor_point(tuple(q[k]), tuple(qd[k]), tuple(qdd[k]), gravity)
        assert np.abs(point - slow[k]).max() <= 1e-9
    assert np.abs(slow).max() > 1.0  # not a regressor of zeros


def test_the_regressor_times_theta_is_the_plants_inverse_dynamics():
    # Second method: a plant unlike the defaults (scaled bodies and a payload), through the
    # batch inverse dynamics.
    plant = plant_model(dyn.WristModel.from_parameters(PARAMS), PlantSpec(
        mass_scale=(1.2, 0.8, 1.1, 0.9), inertia_scale=(1.3, 0.7, 1.2, 0.6),
        payload_mass=0.5, payload_distance=0.1))
    # theta built here by name, not with idf.theta_from_model: an independent construction,
    # so an order wrong alike in the regressor and theta_from_model still fails (and
    # theta_from_model is checked against it).
    value = {'actuators.inertia_at_joint': plant.actuator_inertia}
    for b, body in enumerate(kin.BODY_NAMES):
        (mx, my, mz), i = plant.first_moment[b], plant.inertia_o[b]
        value.update({f'{body}.mass': plant.masses[b], f'{body}.mc_x': mx, f'{body}.mc_y': my,
                      f'{body}.mc_z': mz, f'{body}.I_O_xx': i[0, 0], f'{body}.I_O_yy': i[1, 1],
                      f'{body}.I_O_zz': i[2, 2], f'{body}.I_O_xy': i[0, 1],
                      f'{body}.I_O_xz': i[0, 2], f'{body}.I_O_yz': i[1, 2]})
    assert len(value) == idf.N_PARAMS
    theta = np.array([value[name] for name in idf.PARAM_NAMES])
    np.testing.assert_array_equal(idf.theta_from_model(plant), theta)
    q, qd, qdd = _motion(40)
    tau = idf.regressor_fast(q, qd, qdd, PARAMS.gravity) @ theta
    np.testing.assert_allclose(tau, dyn.inverse_dynamics_joints(plant, q, qd, qdd),
                               rtol=1e-12, atol=1e-12)


def test_the_base_parameters_carry_every_torque_and_their_combinations_hold():
    base = BaseParameters.structural(PARAMS)
    assert 10 < base.size < N_FULL
    # Every mass is dependent and enters no torque.
    assert all(10 * b in base.dependent for b in range(4))
    q, qd, qdd = _motion(200, np.random.default_rng(5))
    y = idf.full_regressor(idf.regressor_fast(q, qd, qdd, PARAMS.gravity), qd)
    dep = y[..., list(base.dependent)]
    np.testing.assert_allclose(dep, base.reduce(y) @ base.combination, atol=1e-9)
    theta = full_theta(PARAMS, (0.05, 0.06, 0.3, 0.25))
    np.testing.assert_allclose(y @ theta, base.reduce(y) @ base.beta(theta), atol=1e-10)
    other = base.full(base.beta(theta) * 1.1, theta)
    np.testing.assert_allclose(base.beta(other), base.beta(theta) * 1.1, rtol=1e-12)
    np.testing.assert_allclose(y @ base.null(), 0.0, atol=1e-9)


def _data(n, rng, noise=0.01):
    base = BaseParameters.structural(PARAMS)
    q, qd, qdd = _motion(n, rng)
    y = base.reduce(idf.full_regressor(idf.regressor_fast(q, qd, qdd, PARAMS.gravity), qd))
    beta = base.beta(full_theta(PARAMS, (0.05, 0.05, 0.3, 0.3)))
    tau = y @ beta + noise * rng.standard_normal((n, 2))
    return base, y, tau, beta


def test_the_recursive_estimate_equals_batch_least_squares_without_forgetting():
    base, y, tau, beta = _data(400, np.random.default_rng(3))
    rls = RecursiveLeastSquares(base.size, 1.0)
    assert rls.add_batch(y, tau) == 400
    est = rls.estimate()
    batch = np.linalg.lstsq(y.reshape(-1, base.size), tau.reshape(-1), rcond=None)[0]
    assert est.excited and est.reason == ''
    np.testing.assert_allclose(est.values, batch, rtol=1e-8, atol=1e-10)
    # Its uncertainty: the batch covariance sigma^2 (Y^T Y)^-1.
    yy = y.reshape(-1, base.size)
    res = tau.reshape(-1) - yy @ batch
    sigma2 = res @ res / (yy.shape[0] - base.size)
    std = np.sqrt(np.diag(np.linalg.inv(yy.T @ yy)) * sigma2)
    np.testing.assert_allclose(est.std, std, rtol=1e-6)
    assert est.residual_rms == pytest.approx(math.sqrt(res @ res / yy.shape[0]), rel=1e-6)
    # And the truth lies within a few standard deviations.
    assert np.all(np.abs(est.values - beta) < 6.0 * est.std)


def test_forgetting_weighs_the_samples_as_weighted_least_squares():
    base, y, tau, _ = _data(300, np.random.default_rng(4))
    lam = 0.99
    rls = RecursiveLeastSquares(base.size, lam)
    rls.add_batch(y, tau)
    w = np.repeat(np.sqrt(lam ** np.arange(299, -1, -1)), 2)
    yy, tt = y.reshape(-1, base.size), tau.reshape(-1)
    batch = np.linalg.lstsq(yy * w[:, None], tt * w, rcond=None)[0]
    np.testing.assert_allclose(rls.estimate().values, batch, rtol=1e-7, atol=1e-10)


def test_holding_still_is_not_exciting_enough():
    base = BaseParameters.structural(PARAMS)
    q, qd, qdd = kin.actuator_motion(np.tile([[0.2, -0.1]], (500, 1)), np.zeros((500, 2)),
                                     np.zeros((500, 2)))
    y = base.reduce(idf.full_regressor(idf.regressor_fast(q, qd, qdd, PARAMS.gravity), qd))
    rls = RecursiveLeastSquares(base.size, 0.999)
    rls.add_batch(y, np.ones((500, 2)))
    est = rls.estimate()
    assert not est.excited and 'not exciting enough' in est.reason
    assert np.isnan(est.values).all()


def test_rows_that_are_not_finite_are_skipped():
    base, y, tau, _ = _data(100, np.random.default_rng(6))
    tau[10, 0] = math.nan
    y[20, 1, 3] = math.inf
    rls = RecursiveLeastSquares(base.size)
    assert rls.add_batch(y, tau) == 98 and rls.skipped == 2
    keep = np.ones(100, bool)
    keep[[10, 20]] = False
    batch = np.linalg.lstsq(y[keep].reshape(-1, base.size), tau[keep].reshape(-1),
                            rcond=None)[0]
    np.testing.assert_allclose(rls.estimate().values, batch, rtol=1e-8, atol=1e-10)


def test_a_sample_added_late_at_its_weight_is_the_weighted_least_squares_sum():
    # Sample 50 held back (as a held-out one is) and added at the end at lambda to the
    # number of samples added since: it weighs as the sample added just before it.
    base, y, tau, _ = _data(200, np.random.default_rng(7))
    lam = 0.98
    late = RecursiveLeastSquares(base.size, lam)
    then = None
    for k in range(200):
        if k == 50:
            then = late.added
            continue
        late.add(y[k], tau[k])
    assert late.added == 199
    assert late.add_aged(y[50], tau[50], lam ** (late.added - then))
    order = [k for k in range(200) if k != 50]
    weight = {k: lam ** (198 - i) for i, k in enumerate(order)}
    weight[50] = weight[49]
    info = sum(weight[k] * y[k].T @ y[k] for k in range(200))
    rhs = sum(weight[k] * y[k].T @ tau[k] for k in range(200))
    np.testing.assert_allclose(late.info, info, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(late.rhs, rhs, rtol=1e-10, atol=1e-12)
    assert late.energy == pytest.approx(sum(weight[k] * tau[k] @ tau[k] for k in range(200)))
    assert late.weight == pytest.approx(2.0 * sum(weight.values()))
    # No weight outside (0, 1], nothing not finite: skipped, the sums untouched.
    info = late.info.copy()
    for weight in (0.0, 1.5, math.nan):
        assert not late.add_aged(y[0], tau[0], weight)
    assert not late.add_aged(y[0], tau[0] * math.nan, 0.5)
    assert late.skipped == 4 and (late.info == info).all()


def test_the_rows_noise_correlation_widens_the_uncertainty_it_states():
    base, y, tau, _ = _data(400, np.random.default_rng(8))
    white, low_passed = (RecursiveLeastSquares(base.size, 1.0, correlation=c)
                         for c in (1.0, 2.5))
    white.add_batch(y, tau)
    low_passed.add_batch(y, tau)
    a, b = white.estimate(), low_passed.estimate()
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_allclose(b.std, a.std * math.sqrt(2.5), rtol=1e-12)
    np.testing.assert_allclose(b.precision, a.precision / 2.5, rtol=1e-12)
    for bad in (0.5, math.inf, math.nan):
        with pytest.raises(InputError, match='noise correlation'):
            RecursiveLeastSquares(base.size, correlation=bad)
