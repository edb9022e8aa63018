"""The numpy optimisers and the paper_fit preset (residuals, constraints, stated predictions)."""

import numpy as np
import pytest

from helpers import ROOT
from orthowrist_ros.analysis import fit, tables
from orthowrist_ros.model.parameters import default_parameters, inertia_reason, load_parameters


def test_levenberg_marquardt_solves_rosenbrock():
    x = fit.levenberg_marquardt(lambda x: np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]]),
                                np.array([-1.2, 1.0]))
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-6)


def test_nelder_mead_finds_a_shifted_quadratic_minimum():
    target = np.array([0.3, -1.2, 2.0])
    x = fit.nelder_mead(lambda x: float(np.sum((x - target) ** 2 * [1.0, 4.0, 9.0])),
                        np.zeros(3), step=0.5, max_evals=5000, tol=1e-14)
    np.testing.assert_allclose(x, target, atol=1e-5)


def test_paper_fit_preset_reproduces_the_paper_and_is_physical():
    path = ROOT / 'config' / 'paper_fit.yaml'
    params = load_parameters(path)  # validates masses, ranges, PD and triangle inequality
    rows = tables.table2_rows(params, 'paper', [45.0], [r for r, _, _ in fit.PAPER_GAMMA45])
    for row, (radius, t1, t2) in zip(rows, fit.PAPER_GAMMA45):
        assert row['radius_m'] == radius
        np.testing.assert_allclose(row['max_torque'], [t1, t2], rtol=0.03)
    for body in params.bodies:
        assert fit.MASS_RANGE[0] <= body.mass <= fit.MASS_RANGE[1]
        assert 0.0099 <= np.linalg.norm(body.com) <= 0.0601
        assert inertia_reason([body.inertia[0, 0], body.inertia[1, 1], body.inertia[2, 2],
                               body.inertia[0, 1], body.inertia[0, 2],
                               body.inertia[1, 2]]) is None
    assert params.actuators.inertia_at_joint == pytest.approx(0.00262)
    # The header states what the preset predicts; those numbers are the preset's own.
    header = path.read_text()
    for row in tables.table2_rows(params, 'paper', fit.PREDICT_GAMMAS_DEG):
        t1, t2 = row['max_torque']
        line = (f'gamma = {row["gamma_deg"]:g} deg, R = {row["radius_m"]:.2f} m: '
                f'T1 {t1:.3f}, T2 {t2:.3f}')
        assert line in header
    for row, (radius, p1, p2) in zip(rows, fit.PAPER_GAMMA45):
        got = row['max_torque']
        assert (f'R = {radius:.2f} m: T1 {got[0]:.3f} vs {p1:.2f} '
                f'({100 * (got[0] / p1 - 1):+.1f} %)') in header


def test_paper_fit_from_the_defaults_gets_within_a_few_percent():
    result = fit.fit_paper(default_parameters(), restarts=0)
    assert result['rms_relative_error'] < 0.05
    # The defaults alone miss the paper by far more: the fit moved them.
    rows = tables.table2_rows(default_parameters(), 'paper', [45.0],
                              [r for r, _, _ in fit.PAPER_GAMMA45])
    rel = [m / p - 1.0 for row, (_, *paper) in zip(rows, fit.PAPER_GAMMA45)
           for m, p in zip(row['max_torque'], paper)]
    assert np.sqrt(np.mean(np.square(rel))) > 0.2
    assert len(result['predictions']) == 8
