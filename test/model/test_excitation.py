"""The excitation trajectory (model/excitation.py): smooth, inside the limits, well conditioned."""

import math

import numpy as np
import pytest

from orthowrist_ros.errors import InputError
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.excitation import (
    design, ExcitationTrajectory, MAX_ACCELERATION, MAX_RATE, MAX_TILT, prediction_variance,
    regressor_condition)
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.limits import MotionLimits


def test_it_starts_and_ends_at_rest_pointing_down():
    tr = ExcitationTrajectory()
    assert tr.duration == pytest.approx(32.0)
    for t in (0.0, tr.duration):
        v, vd, vdd = tr.sample_point(t)
        assert v == pytest.approx((0.0, 0.0, -1.0), abs=1e-15)
        assert vd == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
        assert vdd == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_its_derivatives_are_those_of_its_direction():
    # Second method: central differences of v.
    tr = ExcitationTrajectory()
    t = np.linspace(0.3, tr.duration - 0.3, 400)
    h = 1e-5
    v, vd, vdd = tr.sample(t)
    vp, vm = tr.sample(t + h)[0], tr.sample(t - h)[0]
    np.testing.assert_allclose(vd, (vp - vm) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(vdd, (vp - 2 * v + vm) / h ** 2, atol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-14)


def test_it_passes_the_preflight_within_the_cone_rates_accelerations_and_torques():
    params = default_parameters()
    tr = ExcitationTrajectory()
    tr.check(params.max_tilt, 1000.0, MotionLimits(MAX_RATE, MAX_ACCELERATION,
                                                   params.actuators.max_torque,
                                                   WristModel.from_parameters(params)))
    t = np.arange(0.0, tr.duration, 0.002)
    v = tr.sample(t)[0]
    assert np.degrees(kin.tilt_angle(v)).max() < 45.0


def test_its_regressor_is_well_conditioned_where_traj_two_is_singular():
    cond = regressor_condition(ExcitationTrajectory())
    assert cond < 75.0
    # A cone sweep (one harmonic, x and y in quadrature) leaves combinations undetermined.
    circle = ExcitationTrajectory([0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3], cycles=2.0)
    assert regressor_condition(circle) > 100.0 * cond


def test_its_prediction_variance_is_that_of_least_squares_on_its_rows():
    # Second method: the covariance of least squares fitted to the trajectory's rows under
    # simulated white noise, its predictions' variance on the envelope, against the formula.
    from orthowrist_ros.model import excitation as ex
    from orthowrist_ros.model.estimator import BaseParameters

    params = default_parameters()
    base = BaseParameters.structural(params)
    tr = ExcitationTrajectory()
    envelope = ex.envelope_rows(params, base, samples=50)
    y = ex._rows(tr, params, base, 50.0)
    rng = np.random.default_rng(1)
    noise = rng.standard_normal((y.shape[0], 400))
    fits = np.linalg.lstsq(y, noise, rcond=None)[0]
    simulated = float(np.mean(np.var(envelope @ fits, axis=1))) * y.shape[0]
    formula = prediction_variance(tr, params, 50.0, base, envelope)
    assert simulated == pytest.approx(formula, rel=0.1)
    assert prediction_variance(tr, params, base=base) < 220.0


def test_design_is_reproducible_and_lowers_the_prediction_variance_within_the_limits():
    params = default_parameters()
    first = design(seed=3, starts=1, evaluations=60, harmonics=2, period=1.25)
    assert design(seed=3, starts=1, evaluations=60, harmonics=2, period=1.25) == first
    coefficients, value = first
    # The seeded start it improved on, scaled into the bounds as design scales it.
    from orthowrist_ros.model import excitation as ex
    start = np.random.default_rng(3).standard_normal((4, 2)) / np.arange(1, 3)
    assert value < prediction_variance(ex._feasible(start, 1.25), params)
    tr = ExcitationTrajectory(coefficients, cycles=2.0, period=1.25)
    tr.check(params.max_tilt, 1000.0, MotionLimits(MAX_RATE, MAX_ACCELERATION,
                                                   params.actuators.max_torque,
                                                   WristModel.from_parameters(params)))
    t = np.arange(0.0, tr.duration, 0.002)
    assert np.degrees(kin.tilt_angle(tr.sample(t)[0])).max() < math.degrees(MAX_TILT)


@pytest.mark.parametrize('coefficients, word', [((0.1, 0.2, 0.3), '4 K'),
                                                ((0.6, 0, 0, 0), 'beyond'),
                                                ((math.nan, 0, 0, 0), 'finite')])
def test_bad_coefficients_are_refused(coefficients, word):
    with pytest.raises(InputError, match=word):
        ExcitationTrajectory(coefficients)
