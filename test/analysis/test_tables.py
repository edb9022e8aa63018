"""Table 2 and the machining sweep: against the paper's published numbers and the closed form."""

import json
import math

import numpy as np
import pytest

from orthowrist_ros.analysis import tables
from orthowrist_ros.cli import main
from orthowrist_ros.model.parameters import default_parameters, WristParameters

# The paper's Table 2, gamma = 45 deg (docs/model.md): R, 4 rates [rad/s], 4 accelerations
# [rad/s^2] in the order q1, q2, th3, th4.
PUBLISHED_45 = {
    0.25: ([3.99, 3.99, 2.83, 2.83], [13.96, 13.96, 15.92, 15.92]),
    0.15: ([6.65, 6.65, 4.71, 4.71], [38.78, 38.78, 44.22, 44.22]),
    0.10: ([9.98, 9.98, 7.07, 7.07], [87.26, 87.26, 99.48, 99.48]),
    0.05: ([19.96, 19.96, 14.14, 14.14], [349.03, 349.03, 397.94, 397.94]),
}
# The printed values carry two decimals; the largest entry (397.94) also disagrees with its
# own R = 0.15 row scaled by (0.15 / 0.05)^2 (44.22 * 9 = 397.98), i.e. the paper's own
# rounding is ~1e-4 relative there. Tolerance: 0.02 absolute or 1e-4 relative, whichever is
# larger.
ABS_TOL, REL_TOL = 0.02, 1e-4


@pytest.fixture(scope='module')
def paper_rows():
    """Table 2 by the paper's method with the default parameters."""
    return tables.table2_rows(default_parameters(), 'paper')


@pytest.fixture(scope='module')
def exact_rows():
    """Table 2 with analytic derivatives on the dense grid."""
    return tables.table2_rows(default_parameters(), 'exact')


def test_table2_has_all_twelve_cases(paper_rows):
    assert len(paper_rows) == 12
    cases = {(r['gamma_deg'], r['radius_m']) for r in paper_rows}
    assert cases == {(g, r) for g in (30.0, 45.0, 60.0) for r in (0.25, 0.15, 0.10, 0.05)}
    for r in paper_rows:
        assert set(r) == {'gamma_deg', 'radius_m', 'max_rate', 'max_accel', 'max_torque',
                          'max_power'}
        assert len(r['max_rate']) == 4 and len(r['max_accel']) == 4
        assert len(r['max_torque']) == 2 and len(r['max_power']) == 2
        assert all(np.isfinite(r['max_torque'])) and min(r['max_torque']) > 0.0
        assert all(0.0 < p for p in r['max_power'])


@pytest.mark.parametrize('radius', sorted(PUBLISHED_45))
def test_paper_method_reproduces_published_gamma_45(paper_rows, radius):
    row = next(r for r in paper_rows if r['gamma_deg'] == 45.0 and r['radius_m'] == radius)
    rates, accels = PUBLISHED_45[radius]
    for got, want in zip(row['max_rate'] + row['max_accel'], rates + accels):
        assert abs(got - want) <= max(ABS_TOL, REL_TOL * want), (radius, got, want)


def test_paper_method_sits_under_the_exact_peaks(paper_rows, exact_rows):
    for p, e in zip(paper_rows, exact_rows):
        for got, exact in zip(p['max_rate'] + p['max_accel'], e['max_rate'] + e['max_accel']):
            assert 0.97 * exact < got < exact


@pytest.mark.parametrize('gamma_deg', [30.0, 45.0, 60.0])
def test_exact_method_matches_the_closed_form_peaks(exact_rows, gamma_deg):
    for row in (r for r in exact_rows if r['gamma_deg'] == gamma_deg):
        peaks = tables.traj_two_closed_form_peaks(row['radius_m'], math.radians(gamma_deg))
        np.testing.assert_allclose(row['max_rate'][:2], peaks['actuator_rate'], rtol=1e-3)
        np.testing.assert_allclose(row['max_rate'][2:], peaks['passive_rate'], rtol=1e-3)
        np.testing.assert_allclose(row['max_accel'][2:], peaks['passive_accel'], rtol=1e-3)


def test_torques_scale_with_the_inertias():
    # no gravity: torques are purely inertial, so doubling every mass and inertia doubles them
    base = default_parameters().to_flat()
    base['gravity'] = [0.0, 0.0, 0.0]
    heavy = dict(base)
    for key, value in base.items():
        if key.endswith('.mass'):
            heavy[key] = 2.0 * value
        if key.endswith('.inertia'):
            heavy[key] = [2.0 * x for x in value]
    heavy['actuators.inertia_at_joint'] = 2.0 * base['actuators.inertia_at_joint']
    rows = [tables.table2_rows(WristParameters.from_flat(p), 'paper', gammas_deg=(60.0,),
                               radii_m=(0.05,))[0] for p in (base, heavy)]
    np.testing.assert_allclose(rows[1]['max_torque'], 2.0 * np.array(rows[0]['max_torque']),
                               rtol=1e-12)
    np.testing.assert_allclose(rows[1]['max_rate'], rows[0]['max_rate'], rtol=1e-15)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match='method'):
        tables.table2_rows(default_parameters(), 'spline')


@pytest.fixture(scope='module')
def machining():
    """Machining sweep and verdicts with the default parameters."""
    params = default_parameters()
    rows = tables.machining_rows(params)
    return rows, tables.machining_verdicts(rows, params)


def test_machining_sweep_covers_the_paper_cases(machining):
    rows, verdicts = machining
    assert len(rows) == 3 * 7
    assert {r['lc_m'] for r in rows} == {0.06, 0.11, 0.15}
    assert sorted({r['fc_n'] for r in rows}) == [0.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0]
    assert [v['lc_m'] for v in verdicts] == [0.06, 0.11, 0.15]


def test_machining_default_config_verdicts(machining):
    rows, verdicts = machining
    cont, peak = 23.0, 74.0
    worst = {(r['lc_m'], r['fc_n']): max(r['max_torque']) for r in rows}
    assert worst[(0.15, 150.0)] > cont
    assert max(worst.values()) < peak
    v15 = verdicts[-1]
    assert v15['first_fc_over_continuous'] in (125.0, 150.0)
    assert v15['first_fc_over_peak'] is None
    assert '125' in v15['torque_at_fc'] and v15['torque_at_fc']['150'] == worst[(0.15, 150.0)]
    # the force alone peaks near 0.85-0.9 sqrt(2) L_c F_c (docs/model.md)
    ratio = (worst[(0.15, 150.0)] - worst[(0.15, 0.0)]) / (math.sqrt(2.0) * 0.15 * 150.0)
    assert 0.8 < ratio < 0.95
    # the torque grows with force and with tool length
    for lc in (0.06, 0.11, 0.15):
        series = [worst[(lc, f)] for f in (0.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0)]
        assert all(b > a for a, b in zip(series[1:], series[2:]))
    assert worst[(0.06, 150.0)] < worst[(0.11, 150.0)] < worst[(0.15, 150.0)]


def test_cli_table2_json(capsys):
    assert main(['table2', '--method', 'paper', '--json']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 12
    row = next(r for r in rows if r['gamma_deg'] == 45.0 and r['radius_m'] == 0.15)
    assert abs(row['max_rate'][0] - 6.65) <= 0.02


def test_cli_table2_text_and_exact(capsys):
    assert main(['table2', '--method', 'exact']) == 0
    out = capsys.readouterr().out
    assert 'method: exact' in out and "th3''" in out
    assert '400.00' in out  # th3'' peak at gamma 45 deg, R = 0.05 m: (V / R)^2 tan g


def test_cli_machining_json_and_text(capsys, tmp_path):
    assert main(['machining', '--json']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 21
    last = next(r for r in rows if r['lc_m'] == 0.15 and r['fc_n'] == 150.0)
    assert last['exceeds_continuous'] and not last['exceeds_peak']
    assert last['verdict']['lc_m'] == 0.15
    assert main(['machining']) == 0
    out = capsys.readouterr().out
    assert 'L_c = 0.15 m: first exceeds the continuous 23 N m' in out
    assert '125 N case' in out
    # a config with a lower continuous rating changes the verdicts
    cfg = tmp_path / 'weak.yaml'
    cfg.write_text('/**:\n  ros__parameters:\n    actuators:\n      continuous_torque: 10.0\n')
    assert main(['machining', '--config', str(cfg), '--json']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert next(r for r in rows if r['lc_m'] == 0.11 and r['fc_n'] == 150.0)[
        'exceeds_continuous']


def test_cli_bad_config_is_an_error(capsys, tmp_path):
    cfg = tmp_path / 'bad.yaml'
    cfg.write_text('/**:\n  ros__parameters:\n    terminal:\n      mass: -1.0\n')
    assert main(['table2', '--config', str(cfg)]) == 2
    err = capsys.readouterr().err
    assert 'terminal.mass' in err and 'bad.yaml' in err


def test_cli_bench_model_json_runs(capsys):
    # shape and agreement only: tests never assert on wall-clock time
    assert main(['bench', 'model', '--json', '--batch', '2000', '--scalar', '200',
                 '--repeats', '1']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['batch_samples'] == 2000 and result['scalar_samples'] == 200
    assert result['batch_samples_per_s'] > 0 and result['scalar_us_per_sample'] > 0
    assert result['max_abs_diff_n_m'] < 1e-9
