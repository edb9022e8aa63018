"""Figures 15-18 from the model: data against the tables, physics sanity, PNG output."""

import json
import math

import numpy as np
import pytest

from orthowrist_ros.analysis import figures, plots, tables
from orthowrist_ros.cli import main
from orthowrist_ros.model.parameters import default_parameters


def test_figure15_matches_table2_exact_and_grows_as_the_radius_shrinks():
    params = default_parameters()
    data = figures.torque_vs_radius(params, [30.0, 60.0], [0.05, 0.15, 0.25])
    rows = tables.table2_rows(params, 'exact', [30.0, 60.0], [0.05, 0.15, 0.25])
    got = np.array(data['max_torque']).reshape(-1, 2)
    want = np.array([r['max_torque'] for r in rows])
    np.testing.assert_allclose(got, want, rtol=1e-12)
    torque = np.array(data['max_torque'])
    # Inertial torques scale like (V / R)^2: R = 0.05 m needs several times R = 0.25 m.
    assert np.all(torque[:, 0, :] > 2.0 * torque[:, 2, :])
    # At the smallest radius gamma = 60 deg (the paper's most critical case) needs the most.
    assert np.all(torque[1, 0, :] > torque[0, 0, :])


def test_figures16_18_force_dominates_linearly():
    params = default_parameters()
    (case,) = figures.torque_vs_force(params, [0.15], [0.0, 75.0, 150.0])
    peaks = np.array(case['max_torque']).max(axis=1)
    # docs/model.md: the force alone peaks near 0.85-0.9 sqrt(2) L_c F_c.
    bound = math.sqrt(2.0) * 0.15 * 150.0
    assert 0.8 * bound < peaks[2] < bound + peaks[0] + 1e-9
    # Force-dominated: doubling F_c about doubles the peak (the motion adds ~1 N m).
    assert peaks[2] == pytest.approx(2.0 * peaks[1], rel=0.1)


def test_figure_pngs_have_the_expected_axes(tmp_path):
    params = default_parameters()
    data = {'config': 'defaults',
            'ratings': {'continuous_torque': 23.0, 'max_torque': 74.0},
            'figure15': figures.torque_vs_radius(params, [45.0], [0.05, 0.1, 0.25]),
            'figures16_18': figures.torque_vs_force(params, [0.06, 0.11, 0.15],
                                                    [0.0, 50.0, 150.0])}
    out = figures.save_figures(data, params, tmp_path)
    assert [p['path'].split('/')[-1] for p in out] == [
        'figure15_torque_vs_radius.png', 'figure16_torque_vs_force_lc0.06.png',
        'figure17_torque_vs_force_lc0.11.png', 'figure18_torque_vs_force_lc0.15.png']
    assert [a['xlabel'] for a in out[0]['axes']] == ['radius R [m]'] * 2
    assert [a['ylabel'] for a in out[0]['axes']] == ['max |T1| [N m]', 'max |T2| [N m]']
    assert out[0]['axes'][0]['lines'] == ['gamma = 45 deg']
    for plot in out[1:]:
        (ax,) = plot['axes']
        assert ax['xlabel'] == 'machining force F_c [N]'
        assert ax['ylabel'] == 'max actuator torque [N m]'
        assert ax['lines'][:2] == ['max |T1|', 'max |T2|']
    assert 'continuous 23 N m' in out[3]['axes'][0]['lines']
    for plot in out:
        assert plots.is_png(plot['path'])
        width, height = plots.png_size(plot['path'])
        assert width >= 600 and height >= 400


def test_save_checked_refuses_a_wrong_label(tmp_path):
    plt = plots._pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel('time [s]')
    ax.set_ylabel('torque')
    with pytest.raises(ValueError, match='ylabel'):
        plots.save_checked(fig, tmp_path / 'x.png', [{'ylabel': 'torque [N m]'}])
    assert not (tmp_path / 'x.png').exists()


def test_cli_figures_json_and_progress(tmp_path, capsys):
    code = main(['figures', '--json', '--plots', str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0
    data = json.loads(captured.out)
    assert len(data['figure15']['radius_m']) == 21
    assert data['figure15']['radius_m'][0] == pytest.approx(0.05)
    assert data['figure15']['radius_m'][-1] == pytest.approx(0.25)
    assert [c['lc_m'] for c in data['figures16_18']] == [0.06, 0.11, 0.15]
    assert len(data['plots']) == 4
    assert 'figure 15 63/63' in captured.err
