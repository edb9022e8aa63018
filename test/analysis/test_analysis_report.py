"""Bag report: peaks against the exact Traj II peaks, saturation, tracking, latency, plots."""

import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from orthowrist_ros.analysis import bagdata, plots, report, tables
from orthowrist_ros.cli import main
from orthowrist_ros.model.parameters import WristParameters, default_parameters
from orthowrist_ros.model.limits import RampLimits
from orthowrist_ros.model.path_laws import traj_two

RADIUS, GAMMA = 0.15, math.radians(45.0)
TRAJ = traj_two(RADIUS, GAMMA, ramp=RampLimits())
STEADY = (TRAJ.timing.steady_start, TRAJ.timing.steady_end)


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp('report') / 'traj2.mcap'
    run = bagdata.write_model_bag(path, default_parameters(), [TRAJ], seed=4,
                                  latency_s=(2e-4, 4e-4, 7e-4))
    return path, run


def test_steady_peaks_match_the_exact_traj_two_peaks(recorded):
    path, _ = recorded
    rep = report.bag_report(path, default_parameters(), *STEADY)
    j = rep['joints']
    w = 1.0 / RADIUS  # d' = V / R, V = 1 m/s
    closed = {'actuator_1': ('peak_rate_rad_s', w * math.tan(GAMMA)),
              'actuator_2': ('peak_rate_rad_s', w * math.tan(GAMMA)),
              'passive_3': ('peak_rate_rad_s', w * math.sin(GAMMA)),
              'passive_4': ('peak_rate_rad_s', w * math.sin(GAMMA))}
    for name, (key, value) in closed.items():
        assert j[name][key] == pytest.approx(value, rel=0.01)
    for name in ('passive_3', 'passive_4'):
        assert j[name]['peak_accel_rad_s2'] == pytest.approx(w * w * math.tan(GAMMA), rel=0.01)
        assert j[name]['commanded_peak_accel_rad_s2'] == pytest.approx(w * w * math.tan(GAMMA),
                                                                       rel=0.01)
    for name in j:
        assert j[name]['peak_position_rad'] == pytest.approx(GAMMA, rel=0.01)
    # No closed form for the actuator accelerations and the torques: the exact table row.
    (row,) = tables.table2_rows(default_parameters(), 'exact', [45.0], [RADIUS])
    for a, name in enumerate(('actuator_1', 'actuator_2')):
        assert j[name]['peak_accel_rad_s2'] == pytest.approx(row['max_accel'][a], rel=0.01)
        assert j[name]['peak_torque_nm'] == pytest.approx(row['max_torque'][a], rel=0.01)
        assert j[name]['peak_power_w'] == pytest.approx(row['max_power'][a], rel=0.01)
        assert j[name]['peak_feedforward_nm'] == pytest.approx(row['max_torque'][a], rel=0.01)
    # The ramps are outside the window: over the whole run the actuator 2 peak is higher.
    whole = report.bag_report(path, default_parameters())
    assert whole['joints']['actuator_2']['peak_accel_rad_s2'] > 1.1 * row['max_accel'][1]


def test_rms_tracking_and_latency(recorded):
    path, run = recorded
    rep = report.bag_report(path, default_parameters(), *STEADY)
    steady = (run['t'] >= STEADY[0] - 1e-9) & (run['t'] <= STEADY[1] + 1e-9)
    for a, name in enumerate(('actuator_1', 'actuator_2')):
        want = math.sqrt(float(np.mean(run['effort_meas'][steady, a] ** 2)))
        assert rep['joints'][name]['rms_torque_nm'] == pytest.approx(want, rel=1e-9)
    for name, err in rep['tracking_error'].items():
        # States are commands + N(0, 1e-6 rad): the error is that noise.
        assert 0.8e-6 < err['rms_rad'] < 1.25e-6
        assert err['max_abs_rad'] < 8e-6
    # Receive time - stamp: 0.7 ms + exponential jitter of mean 0.14 ms (median 0.1 ms).
    lat = rep['latency']['end_to_end']
    assert lat['p50_ms'] == pytest.approx(0.7 + 0.14 * math.log(2.0), abs=0.03)
    assert lat['p50_ms'] <= lat['p99_ms'] <= lat['max_ms']
    assert rep['latency']['joint_commands']['p50_ms'] == pytest.approx(
        0.2 + 0.04 * math.log(2.0), abs=0.01)


def test_saturation_events_from_diagnostics_and_limits(recorded):
    path, run = recorded
    rep = report.bag_report(path, default_parameters(), *STEADY)
    events = rep['saturation']['events']
    # |q1'|, |q2'| peak at 6.67 rad/s: above the nominal 3.27 rad/s, below the max 8.51.
    names = {(e['source'], e['name'], e['level']) for e in events}
    assert ('limits', 'actuator_1 speed above nominal', 'WARN') in names
    assert ('diagnostics', 'motor_node: actuator_1 speed', 'WARN') in names
    assert not any(e['level'] == 'ERROR' for e in events)
    for e in events:
        assert STEADY[0] - 1e-9 <= e['start_s'] <= e['end_s'] <= STEADY[1] + 1e-9
    # A tighter peak rating: the delivered actuator_2 torque crosses it at the recorded times.
    flat = default_parameters().to_flat()
    flat.update({'actuators.max_torque': 0.9, 'actuators.continuous_torque': 0.5})
    tight = WristParameters.from_flat(flat, source='tight')
    rep = report.bag_report(path, tight, *STEADY)
    torque = [e for e in rep['saturation']['events']
              if e['name'] == 'actuator_2 torque' and e['level'] == 'ERROR']
    over = np.abs(run['effort_meas'][:, 1]) > 0.9
    steady = (run['t'] >= STEADY[0] - 1e-9) & (run['t'] <= STEADY[1] + 1e-9)
    times = run['t'][over & steady]
    assert torque and times.size
    assert torque[0]['start_s'] == pytest.approx(times[0], abs=1e-9)
    assert max(e['end_s'] for e in torque) == pytest.approx(times[-1], abs=1e-9)
    assert max(e['peak'] for e in torque) == pytest.approx(
        float(np.abs(run['effort_meas'][steady, 1]).max()), rel=1e-12)


def test_report_plots_are_pngs_with_the_expected_axes(recorded, tmp_path):
    path, _ = recorded
    rep = report.bag_report(path, default_parameters())
    out = report.save_report_plots(path, rep, tmp_path)
    fig13, fig14 = out
    assert [a['ylabel'] for a in fig13['axes']] == [
        'position [rad]', 'rate [rad/s]', 'acceleration [rad/s^2]']
    assert all(a['xlabel'] == 'time [s]' for a in fig13['axes'] + fig14['axes'])
    assert all(len(a['lines']) == 4 for a in fig13['axes'])
    assert [a['ylabel'] for a in fig14['axes']] == ['T1 [N m]', 'T2 [N m]']
    assert fig14['axes'][0]['lines'][:2] == [
        'T1 delivered (joint_states)', 'T1 feed-forward (torque_commands)']
    for plot in out:
        assert plots.is_png(plot['path'])
        width, height = plots.png_size(plot['path'])
        assert width >= 800 and height >= 600


def test_cli_report_json_and_missing_topic(recorded, tmp_path):
    path, _ = recorded
    out = io.StringIO()
    with redirect_stdout(out):
        code = main(['report', str(path), '--json', '--plots', str(tmp_path / 'plots'),
                     '--start', str(STEADY[0]), '--end', str(STEADY[1])])
    assert code == 0
    data = json.loads(out.getvalue())
    assert set(data['joints']) == set(bagdata.JOINT_NAMES)
    assert len(data['plots']) == 2
    assert data['latency']['end_to_end']['count'] == data['samples']

    from mcap_ros2._dynamic import serialize_dynamic

    from orthowrist_ros.bag.schema import full_definition
    from orthowrist_ros.bag.writer import Rosbag2McapWriter

    only = tmp_path / 'states_only.mcap'
    type_name = 'sensor_msgs/msg/JointState'
    encode = serialize_dynamic(type_name, full_definition(type_name))[type_name]
    with Rosbag2McapWriter(only) as writer:
        ch = writer.add_topic('/joint_states', type_name)
        writer.write(ch, encode({'header': {'stamp': {'sec': 1, 'nanosec': 0}, 'frame_id': ''},
                                 'name': list(bagdata.JOINT_NAMES), 'position': [0.0] * 4,
                                 'velocity': [0.0] * 4, 'effort': [0.0] * 4}), 10**9)
    err = io.StringIO()
    with redirect_stderr(err):
        assert main(['report', str(only), '--json']) == 2
    assert 'states_only.mcap: missing topic joint_commands' in err.getvalue()
    with redirect_stderr(err):
        assert main(['report', str(tmp_path / 'none.mcap')]) == 2
    assert 'none.mcap: bag file not found' in err.getvalue()
