"""The excitation trajectory (model/excitation.py): smooth, inside the limits, well conditioned."""

import math

import numpy as np
import pytest

from orthowrist_ros.errors import InputError
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.excitation import (
    ExcitationTrajectory, MAX_ACCELERATION, MAX_RATE, regressor_condition)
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
    assert cond < 150.0
    # A cone sweep (one harmonic, x and y in quadrature) leaves combinations undetermined.
    circle = ExcitationTrajectory([0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3], cycles=2.0)
    assert regressor_condition(circle) > 100.0 * cond


@pytest.mark.parametrize('coefficients, word', [((0.1, 0.2, 0.3), '4 K'),
                                                ((0.6, 0, 0, 0), 'beyond'),
                                                ((math.nan, 0, 0, 0), 'finite')])
def test_bad_coefficients_are_refused(coefficients, word):
    with pytest.raises(InputError, match=word):
        ExcitationTrajectory(coefficients)
