"""Run report from a recorded bag: peaks, RMS torque, saturation, tracking error, latency.

Inputs (docs/interface.md): joint_commands (commanded q, q', q'' of the four joints), joint_states
(measured q, q' of the four joints, effort = delivered actuator torque), torque_commands
(feed-forward torque) and /diagnostics (optional). Times: t [s] from the first joint_states
header stamp; header stamps carry the stamp of the setpoint each message derives from, so

- tracking error = commanded position (joint_commands, interpolated on the header stamp) minus
  measured position (joint_states) at each joint state: the error against the setpoint the
  state belongs to;
- latency = receive time (MCAP log_time) - header stamp, per topic; joint_states' is the end
  to end latency from the tool setpoint to the measured state.

Measured accelerations are Savitzky-Golay derivatives of the measured rates. Joint-side units
throughout: rad, rad/s, rad/s^2, N m, W.
"""

import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

from . import bagdata, plots
from ..model.parameters import WristParameters

RMS_WINDOW_S = 1.0  # sliding window of the continuous-torque check [s]
ACCEL_WINDOW = 15  # Savitzky-Golay window [samples]

PathLike = Union[str, Path]


def _window(t: np.ndarray, start: Optional[float], end: Optional[float]) -> np.ndarray:
    mask = np.ones(t.size, dtype=bool)
    if start is not None:
        mask &= t >= start - 1e-9
    if end is not None:
        mask &= t <= end + 1e-9
    return mask


def load_run(path: PathLike, start: Optional[float] = None,
             end: Optional[float] = None) -> Dict[str, Any]:
    """Load the report's arrays of one bag, restricted to [start, end] s (from the first state).

    Returns {data (BagData), t, q, qd, qdd (measured, (N, 4)), effort (N, 2), tc/qc/qdc/qddc
    (commands at their stamps), tf/ff (feed-forward torques, or None)}.
    """
    data = bagdata.load_bag(path)
    data.require('joint_states', 'joint_commands')
    js, jc = data.joint_states, data.joint_commands
    t_all = data.seconds(js.stamp_ns)
    qdd_all = bagdata.savgol_derivative(js.velocity, t_all, ACCEL_WINDOW, 3)
    m = _window(t_all, start, end)
    if not m.any():
        raise bagdata.BagDataError(f'{path}: no joint_states in the window '
                                   f'[{start}, {end}] s (the run spans 0 to '
                                   f'{t_all.max():.3f} s)')
    tc_all = data.seconds(jc.stamp_ns)
    mc = _window(tc_all, start, end)
    run = {'data': data, 't': t_all[m], 'q': js.position[m], 'qd': js.velocity[m],
           'qdd': qdd_all[m], 'effort': js.third[m, :2], 'states': js.select(m),
           'tc': tc_all[mc], 'qc': jc.position[mc], 'qdc': jc.velocity[mc],
           'qddc': jc.third[mc], 'tc_all': tc_all, 'qc_all': jc.position,
           'tf': None, 'ff': None}
    if data.torque_commands is not None and data.torque_commands.count:
        tf_all = data.seconds(data.torque_commands.stamp_ns)
        mf = _window(tf_all, start, end)
        run['tf'], run['ff'] = tf_all[mf], data.torque_commands.third[mf]
    return run


def _intervals(t: np.ndarray, flag: np.ndarray) -> List[tuple]:
    """(start index, end index inclusive) of the runs where flag is true."""
    if not flag.any():
        return []
    edges = np.diff(np.concatenate([[0], flag.astype(int), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def _sliding_rms(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    # RMS over the trailing `window` seconds at every sample.
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    first = np.searchsorted(t, t - window + 1e-12, side='left')
    idx = np.arange(t.size)
    return np.sqrt((c[idx + 1] - c[first]) / (idx + 1 - first))


def limit_events(t: np.ndarray, qd: np.ndarray, effort: np.ndarray,
                 params: WristParameters) -> List[Dict[str, Any]]:
    """Saturation events of the measured run against the actuator limits of `params`.

    ERROR: |delivered torque| above the peak rating, |rate| above the max speed; WARN: RMS torque
    over the trailing RMS_WINDOW_S above the continuous rating, |rate| above nominal speed.
    """
    act = params.actuators
    checks = []
    for a in range(2):
        tau = np.abs(effort[:, a])
        rate = np.abs(qd[:, a])
        rms = _sliding_rms(t, np.nan_to_num(effort[:, a]), RMS_WINDOW_S)
        checks += [(f'actuator_{a + 1} torque', 'ERROR', tau, act.max_torque, 'N m'),
                   (f'actuator_{a + 1} RMS torque', 'WARN', rms, act.continuous_torque, 'N m'),
                   (f'actuator_{a + 1} speed', 'ERROR', rate, act.max_joint_speed, 'rad/s'),
                   (f'actuator_{a + 1} speed above nominal', 'WARN', rate,
                    act.nominal_joint_speed, 'rad/s')]
    events = []
    for name, level, value, limit, unit in checks:
        for i, j in _intervals(t, value > limit):
            k = i + int(np.argmax(value[i:j + 1]))
            events.append({'source': 'limits', 'name': name, 'level': level,
                           'start_s': float(t[i]), 'end_s': float(t[j]),
                           'peak': float(value[k]), 'peak_time_s': float(t[k]),
                           'limit': float(limit), 'unit': unit})
    return sorted(events, key=lambda e: (e['start_s'], e['name']))


def diagnostic_events(data: bagdata.BagData, start: Optional[float],
                      end: Optional[float]) -> List[Dict[str, Any]]:
    """Find runs of consecutive /diagnostics statuses at WARN or above, per status name."""
    by_name: Dict[str, List[bagdata.DiagnosticRecord]] = {}
    for rec in data.diagnostics:
        by_name.setdefault(rec.name, []).append(rec)
    events = []
    for name, recs in sorted(by_name.items()):
        t = data.seconds(np.array([r.stamp_ns for r in recs], dtype=np.int64))
        m = _window(t, start, end)
        recs = [r for r, keep in zip(recs, m) if keep]
        t = t[m]
        levels = np.array([r.level for r in recs], dtype=int)
        for i, j in _intervals(t, (levels >= 1) & (levels <= 2)):
            top = int(levels[i:j + 1].max())
            k = i + int(np.argmax(levels[i:j + 1]))
            events.append({'source': 'diagnostics', 'name': name,
                           'level': bagdata.LEVELS[top], 'start_s': float(t[i]),
                           'end_s': float(t[j]), 'count': j - i + 1,
                           'message': recs[k].message, 'values': recs[k].values})
        for i, j in _intervals(t, levels == 3):
            events.append({'source': 'diagnostics', 'name': name, 'level': 'STALE',
                           'start_s': float(t[i]), 'end_s': float(t[j]), 'count': j - i + 1,
                           'message': recs[i].message, 'values': recs[i].values})
    return sorted(events, key=lambda e: (e['start_s'], e['name']))


def latency_stats(series: Optional[bagdata.JointSeries]) -> Optional[Dict[str, float]]:
    """p50, p99, max and mean of receive time - header stamp [ms], or None if absent."""
    if series is None or series.count == 0:
        return None
    lat = series.latency() * 1e3
    return {'count': int(lat.size), 'p50_ms': float(np.percentile(lat, 50)),
            'p99_ms': float(np.percentile(lat, 99)), 'max_ms': float(lat.max()),
            'mean_ms': float(lat.mean()), 'min_ms': float(lat.min())}


def tracking_error(run: Dict[str, Any]) -> Dict[str, Any]:
    """Commanded minus measured position per joint [rad], commands interpolated on stamps."""
    tc, qc = run['tc_all'], run['qc_all']
    t, q = run['t'], run['q']
    out = {}
    inside = (t >= tc.min() - 1e-9) & (t <= tc.max() + 1e-9)
    for j, name in enumerate(bagdata.JOINT_NAMES):
        ok = np.isfinite(qc[:, j])
        if ok.sum() < 2:
            out[name] = None
            continue
        cmd = np.interp(t[inside], tc[ok], qc[ok, j])
        err = cmd - q[inside, j]
        err = err[np.isfinite(err)]
        out[name] = {'rms_rad': float(np.sqrt(np.mean(err ** 2))) if err.size else None,
                     'max_abs_rad': float(np.abs(err).max()) if err.size else None,
                     'samples': int(err.size)}
    return out


def _peak(x: np.ndarray) -> Optional[float]:
    x = np.abs(x[np.isfinite(x)])
    return float(x.max()) if x.size else None


def bag_report(path: PathLike, params: WristParameters, start: Optional[float] = None,
               end: Optional[float] = None) -> Dict[str, Any]:
    """Build the full report of one bag (see the module docstring); JSON-ready."""
    run = load_run(path, start, end)
    data = run['data']
    t = run['t']
    joints = {}
    for j, name in enumerate(bagdata.JOINT_NAMES):
        entry = {'peak_position_rad': _peak(run['q'][:, j]),
                 'peak_rate_rad_s': _peak(run['qd'][:, j]),
                 'peak_accel_rad_s2': _peak(run['qdd'][:, j]),
                 'commanded_peak_rate_rad_s': _peak(run['qdc'][:, j]),
                 'commanded_peak_accel_rad_s2': _peak(run['qddc'][:, j])}
        if j < 2:
            tau = run['effort'][:, j]
            finite = np.isfinite(tau)
            entry.update({
                'peak_torque_nm': _peak(tau),
                'rms_torque_nm': float(np.sqrt(np.mean(tau[finite] ** 2)))
                if finite.any() else None,
                'peak_power_w': _peak(tau * run['qd'][:, j]),
                'peak_feedforward_nm': _peak(run['ff'][:, j]) if run['ff'] is not None
                else None})
        joints[name] = entry
    events = diagnostic_events(data, start, end) + limit_events(t, run['qd'], run['effort'],
                                                                params)
    act = params.actuators
    return {
        'bag': str(path), 'config': params.source,
        'window_s': [float(t.min()), float(t.max())], 'samples': int(t.size),
        'topics': data.counts,
        'damage': data.damage,
        'joints': joints,
        'limits': {'max_torque_nm': act.max_torque, 'continuous_torque_nm':
                   act.continuous_torque, 'max_speed_rad_s': act.max_joint_speed,
                   'nominal_speed_rad_s': act.nominal_joint_speed},
        'saturation': {'events': sorted(events, key=lambda e: (e['start_s'], e['name'])),
                       'diagnostics_recorded': bool(data.diagnostics)},
        'tracking_error': tracking_error(run),
        'latency': {'end_to_end': latency_stats(run['states']),
                    'joint_commands': latency_stats(data.joint_commands),
                    'torque_commands': latency_stats(data.torque_commands)},
    }


def save_report_plots(path: PathLike, report: Dict[str, Any], directory: PathLike,
                      start: Optional[float] = None,
                      end: Optional[float] = None) -> List[Dict[str, Any]]:
    """Figure 13 (joint motion) and Figure 14 (actuator torques) of a bag as PNGs."""
    run = load_run(path, start, end)
    directory = Path(directory)
    name = Path(path).stem
    lim = report['limits']
    out = [plots.plot_joint_motion(directory / f'{name}_fig13_joint_motion.png', run['t'],
                                   run['q'], run['qd'], run['qdd'], title=name),
           plots.plot_actuator_torques(directory / f'{name}_fig14_actuator_torques.png',
                                       run['t'], run['effort'], run['ff'], run['tf'],
                                       lim['continuous_torque_nm'], lim['max_torque_nm'],
                                       title=name)]
    return out


def _fmt(x: Optional[float], spec: str = '.4g') -> str:
    return 'n/a' if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def format_text(report: Dict[str, Any]) -> str:
    """Plain-text rendering of bag_report."""
    w = report['window_s']
    lines = [f'bag {report["bag"]} ({report["samples"]} joint states, t {w[0]:.3f} to '
             f'{w[1]:.3f} s), limits from {report["config"]}']
    lines += [f'DAMAGED: {line}' for line in report['damage']]
    lines.append('joint       |q|max [rad] |q\'|max [rad/s] |q\'\'|max [rad/s^2] |T|max [N m] '
                 'T RMS [N m] |P|max [W]')
    for name, j in report['joints'].items():
        lines.append(f'{name:11s} {_fmt(j["peak_position_rad"]):>12s} '
                     f'{_fmt(j["peak_rate_rad_s"]):>15s} {_fmt(j["peak_accel_rad_s2"]):>17s} '
                     f'{_fmt(j.get("peak_torque_nm")):>12s} {_fmt(j.get("rms_torque_nm")):>11s} '
                     f'{_fmt(j.get("peak_power_w")):>10s}')
    events = report['saturation']['events']
    lines.append(f'saturation events: {len(events)}')
    for e in events[:20]:
        lines.append(f'  {e["level"]:5s} {e["source"]:11s} {e["name"]}: '
                     f'{e["start_s"]:.3f} to {e["end_s"]:.3f} s')
    if len(events) > 20:
        lines.append(f'  ... {len(events) - 20} more (see --json)')
    lines.append('tracking error (commanded - measured) RMS / max [rad]: ' + ', '.join(
        f'{n} {_fmt(e["rms_rad"], ".3g")} / {_fmt(e["max_abs_rad"], ".3g")}'
        for n, e in report['tracking_error'].items() if e))
    lat = report['latency']['end_to_end']
    if lat:
        lines.append(f'end-to-end latency (joint_states): p50 {lat["p50_ms"]:.3f} ms, p99 '
                     f'{lat["p99_ms"]:.3f} ms, max {lat["max_ms"]:.3f} ms')
    for plot in report.get('plots', []):
        lines.append(f'wrote {plot["path"]}')
    return '\n'.join(lines)
