"""Motor sizing: a hand-checked case, the two shipped actuator readings, the CLI JSON."""

import io
import json
import math
from contextlib import redirect_stdout

import numpy as np
import pytest

from helpers import ROOT
from orthowrist_ros.analysis import sizing
from orthowrist_ros.cli import main
from orthowrist_ros.model.parameters import WristParameters, default_parameters, load_parameters


def _actuator_only(inertia: float, **actuators) -> WristParameters:
    """Near-massless bodies, no gravity: the torque is inertia * q'' to 1e-6 N m."""
    flat = {'gravity': [0.0, 0.0, 0.0], 'actuators.inertia_at_joint': inertia}
    for body in ('proximal_1', 'proximal_2', 'terminal', 'distal'):
        flat[f'{body}.mass'] = 1e-6
        flat[f'{body}.com'] = [0.0, 0.0, 0.0]
        flat[f'{body}.inertia'] = [1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0]
    flat.update({f'actuators.{k}': v for k, v in actuators.items()})
    return WristParameters.from_flat(flat, source='hand case')


def _hand_q1(gamma: float, radius: float, n: int = 200001):
    # Traj II, V = 1 m/s: q1 = atan(k cos d), k = tan g, d' = w = 1 / R. Differentiated by
    # hand: q1' = -k w sin d / (1 + k^2 cos^2 d),
    #       q1'' = -k w^2 cos d (1 + k^2 cos^2 d + 2 k^2 sin^2 d) / (1 + k^2 cos^2 d)^2.
    k, w = math.tan(gamma), 1.0 / radius
    d = np.linspace(0.0, 2.0 * math.pi, n)[:-1]
    c, s = np.cos(d), np.sin(d)
    den = 1.0 + k * k * c * c
    rate = -k * w * s / den
    accel = -k * w * w * c * (den + 2.0 * k * k * s * s) / den ** 2
    return rate, accel


def test_hand_checked_case_verdict_and_binding_limit():
    gamma, radius, inertia = math.radians(45.0), 0.25, 1.48
    params = _actuator_only(inertia, continuous_torque=10.0, max_torque=74.0)
    rate, accel = _hand_q1(gamma, radius)
    peak_hand = inertia * np.abs(accel).max()
    rms_hand = inertia * math.sqrt(np.mean(accel ** 2))
    # Closed form: max |q1'| = (V / R) tan g = 4 rad/s; speeds through the gear by hand.
    assert np.abs(rate).max() == pytest.approx(4.0, rel=1e-6)
    max_speed = 6500.0 * 2.0 * math.pi / 60.0 / 80.0
    nominal = 2500.0 * 2.0 * math.pi / 60.0 / 80.0
    assert max_speed == pytest.approx(8.51, abs=0.005)
    assert nominal == pytest.approx(3.27, abs=0.005)

    result = sizing.sizing_cases(params, gammas_deg=[45.0], radii_m=[radius],
                                 tool_lengths_m=[], forces_n=[])
    (case,) = result['trajectories']
    assert case['max_torque'][0] == pytest.approx(peak_hand, rel=1e-3)
    assert case['rms_torque'][0] == pytest.approx(rms_hand, rel=1e-3)
    util = case['utilisation']
    assert util['peak_torque'] == pytest.approx(peak_hand / 74.0, rel=1e-3)
    assert util['continuous_torque'] == pytest.approx(rms_hand / 10.0, rel=1e-3)
    assert util['max_speed'] == pytest.approx(4.0 / max_speed, rel=1e-4)
    assert util['nominal_speed'] == pytest.approx(4.0 / nominal, rel=1e-4)
    # RMS ~15.6 N m > 10 N m: inadequate, bound by the continuous rating; the peak ~20.7 N m is
    # within 74 N m and 4 rad/s within 8.51 rad/s but above the nominal 3.27 rad/s.
    assert rms_hand > 10.0 and peak_hand < 74.0
    assert case['verdict'] == 'inadequate'
    assert case['binding'] == 'continuous_torque'
    assert case['exceeded'] == ['continuous_torque', 'nominal_speed']

    # Raise the continuous rating above the RMS: only the nominal speed is left (soft).
    relaxed = _actuator_only(inertia, continuous_torque=20.0, max_torque=74.0)
    (case,) = sizing.sizing_cases(relaxed, gammas_deg=[45.0], radii_m=[radius],
                                  tool_lengths_m=[], forces_n=[])['trajectories']
    assert case['verdict'] == 'marginal'
    assert case['binding'] == 'nominal_speed'


def test_assess_speed_binds_above_max_speed():
    params = default_parameters()
    out = sizing.assess(params, [1.0, 1.0], [0.5, 0.5], [9.98, 9.98], [10.0, 10.0])
    assert out['verdict'] == 'inadequate'
    assert out['binding'] == 'max_speed'
    assert out['utilisation']['max_speed'] == pytest.approx(
        9.98 / (6500 * 2 * math.pi / 60 / 80))
    ok = sizing.assess(params, [1.0, 1.0], [0.5, 0.5], [3.0, 2.0], [10.0, 10.0])
    assert ok['verdict'] == 'adequate' and ok['exceeded'] == []


def test_rms_over_revolution_drops_the_repeated_end_sample():
    d = np.linspace(0.0, 2.0 * math.pi, 1001)
    assert sizing.rms_over_revolution(np.sin(d)[:, None])[0] == pytest.approx(
        1.0 / math.sqrt(2.0), rel=1e-9)


def test_two_readings_differ_as_the_inertia_implies():
    paper = load_parameters(ROOT / 'config' / 'wrist.yaml')
    catalogue = load_parameters(ROOT / 'config' / 'catalogue_actuator.yaml')
    assert catalogue.actuators.inertia_at_joint == pytest.approx(1.48)
    flat_p, flat_c = paper.to_flat(), catalogue.to_flat()
    assert {k: v for k, v in flat_c.items() if k != 'actuators.inertia_at_joint'} == {
        k: v for k, v in flat_p.items() if k != 'actuators.inertia_at_joint'}
    rp = sizing.sizing_cases(paper, tool_lengths_m=[], forces_n=[], samples=801)
    rc = sizing.sizing_cases(catalogue, tool_lengths_m=[], forces_n=[], samples=801)
    # Paper reading: torque never binds, speed does wherever max |q'| > 8.51 rad/s.
    for case in rp['trajectories']:
        assert case['utilisation']['peak_torque'] < 1.0
        too_fast = max(case['max_rate']) > paper.actuators.max_joint_speed
        assert (case['verdict'] == 'inadequate') == too_fast
    # Catalogue reading: the reflected inertia multiplies the torque, 1.48 q'' dominates.
    for a, b in zip(rp['trajectories'], rc['trajectories']):
        assert max(b['max_torque']) > max(a['max_torque'])
    assert sum(c['verdict'] == 'inadequate' for c in rc['trajectories']) > sum(
        c['verdict'] == 'inadequate' for c in rp['trajectories'])


def test_cli_sizing_json_lists_every_case():
    out = io.StringIO()
    with redirect_stdout(out):
        code = main(['sizing', '--json', '--quiet', '--config',
                     str(ROOT / 'config' / 'catalogue_actuator.yaml')])
    assert code == 0
    data = json.loads(out.getvalue())
    assert len(data['trajectories']) == 12
    assert len(data['machining']) == 21
    verdicts = {c['verdict'] for c in data['trajectories']}
    assert verdicts <= {'adequate', 'marginal', 'inadequate'}
    assert len(data['summary']) == 2
    assert data['actuator']['inertia_at_joint'] == pytest.approx(1.48)


def test_cli_sizing_missing_config_is_a_clear_error(tmp_path, capsys):
    missing = tmp_path / 'nope.yaml'
    assert main(['sizing', '--json', '--config', str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err
