"""The paper's model tables, computed (pure numpy): Table 2 peaks and the machining sweep.

`table2_rows` reproduces the paper's Table 2 for Traj II (tool-tip speed V, circle of radius R
on the cone of half-angle gamma about -z); `machining_rows` sweeps the cutting force of the
paper's machining case. Printing lives in the CLI (orthowrist_ros.cli.model_cmds); reports and
tests call these functions directly.
"""

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..model import dynamics as dyn
from ..model import kinematics as kin
from ..model.body_kinematics import passive_axes
from ..model.parameters import default_parameters, WristParameters
from ..model.path_laws import traj_two
from ..errors import InputError

TABLE2_GAMMAS_DEG = (30.0, 45.0, 60.0)
TABLE2_RADII_M = (0.25, 0.15, 0.10, 0.05)
PAPER_SAMPLES = 101  # per revolution, d = linspace(0, 2 pi, 101)
EXACT_SAMPLES = 20001
METHODS = ('paper', 'exact')

MACHINING_RADIUS_M = 0.15
MACHINING_GAMMA_DEG = 45.0
MACHINING_TOOL_LENGTHS_M = (0.06, 0.11, 0.15)
MACHINING_FORCES_N = tuple(float(f) for f in range(0, 151, 25))
MACHINING_SAMPLES = 2001


def _peaks(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
           tau: np.ndarray) -> Dict[str, List[float]]:
    return {'max_rate': np.abs(qd).max(axis=0).tolist(),
            'max_accel': np.abs(qdd).max(axis=0).tolist(),
            'max_torque': np.abs(tau).max(axis=0).tolist(),
            'max_power': np.abs(tau * qd[:, :2]).max(axis=0).tolist()}


def traj_two_joint_motion(radius: float, gamma: float, method: str = 'exact',
                          samples: Optional[int] = None, speed: float = 1.0
                          ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Time [s] and joint q, q', q'' (each (N, 4)) over one revolution of Traj II.

    radius [m], gamma [rad], speed V [m/s] (constant, d' = V / R). method 'paper': `samples`
    (default 101) equally spaced values of d in [0, 2 pi], joint positions from the inverse
    kinematics, rates and accelerations by numpy.gradient applied twice in time (the paper's
    procedure); 'exact': analytic rates and accelerations on `samples` (default 20001) points.
    """
    if method not in METHODS:
        raise InputError(f'method must be one of {METHODS}, got {method!r}')
    traj = traj_two(radius, gamma, speed=speed)
    n = samples or (PAPER_SAMPLES if method == 'paper' else EXACT_SAMPLES)
    if n < 3:
        raise InputError(f'need at least 3 samples per revolution, got {n}')
    d = np.linspace(0.0, 2.0 * math.pi, n)
    t = d / traj.rate
    v, v1, v2 = traj.path(d)
    if method == 'paper':
        q = kin.inverse_kinematics(v)
        qd = np.gradient(q, t, axis=0)
        qdd = np.gradient(qd, t, axis=0)
    else:
        q, qd, qdd = kin.ik_motion(v, v1 * traj.rate, v2 * traj.rate ** 2)
    return t, q, qd, qdd


def table2_rows(params: Optional[WristParameters] = None, method: str = 'paper',
                gammas_deg: Sequence[float] = TABLE2_GAMMAS_DEG,
                radii_m: Sequence[float] = TABLE2_RADII_M, speed: float = 1.0,
                samples: Optional[int] = None) -> List[Dict[str, Any]]:
    """Rows of the paper's Table 2: peaks along Traj II, no external force.

    One row per (gamma, R): {gamma_deg, radius_m, max_rate[4] [rad/s], max_accel[4]
    [rad/s^2] (q1, q2, th3, th4), max_torque[2] [N m], max_power[2] [W] (max |tau_i q_i'|)}.
    Torques come from inverse_dynamics_joints with the method's q, q', q'' (see
    traj_two_joint_motion), with the gravity and inertias of `params`.
    """
    model = dyn.WristModel.from_parameters(params or default_parameters())
    rows = []
    for gamma_deg in gammas_deg:
        for radius in radii_m:
            _, q, qd, qdd = traj_two_joint_motion(radius, math.radians(gamma_deg), method,
                                                  samples, speed)
            tau = dyn.inverse_dynamics_joints(model, q, qd, qdd)
            rows.append({'gamma_deg': float(gamma_deg), 'radius_m': float(radius),
                         **_peaks(q, qd, qdd, tau)})
    return rows


def traj_two_closed_form_peaks(radius: float, gamma: float,
                               speed: float = 1.0) -> Dict[str, float]:
    """Exact Traj II peaks (docs/model.md): |q1'|, |th3'| [rad/s], |th3''| [rad/s^2]."""
    rate = speed / radius
    return {'actuator_rate': rate * math.tan(gamma), 'passive_rate': rate * math.sin(gamma),
            'passive_accel': rate ** 2 * math.tan(gamma)}


def machining_rows(params: Optional[WristParameters] = None,
                   tool_lengths_m: Sequence[float] = MACHINING_TOOL_LENGTHS_M,
                   forces_n: Sequence[float] = MACHINING_FORCES_N,
                   radius: float = MACHINING_RADIUS_M, gamma_deg: float = MACHINING_GAMMA_DEG,
                   speed: float = 1.0, samples: int = MACHINING_SAMPLES
                   ) -> List[Dict[str, Any]]:
    """Peak actuator torques along Traj II under the paper's cutting force.

    The force f_c = F_c (e3 + v + e3 x v) [N] acts at the tool tip L_c v on the terminal
    (moment about O: L_c v x f_c), with the exact motion of Traj II (radius [m], gamma [deg],
    speed [m/s], `samples` per revolution), gravity and inertias of `params`. One row per
    (L_c, F_c): {lc_m, fc_n, max_torque[2] [N m]}.
    """
    model = dyn.WristModel.from_parameters(params or default_parameters())
    _, q, qd, qdd = traj_two_joint_motion(radius, math.radians(gamma_deg), 'exact', samples,
                                          speed)
    v, _ = kin.chain_directions(q)
    e3, _ = passive_axes(q)
    unit = dyn.machining_force(v, e3, 1.0)
    rows = []
    for lc in tool_lengths_m:
        for fc in forces_n:
            ext = dyn.tool_tip_moment(v, fc * unit, lc)
            tau = dyn.inverse_dynamics_joints(model, q, qd, qdd, ext)
            rows.append({'lc_m': float(lc), 'fc_n': float(fc),
                         'max_torque': np.abs(tau).max(axis=0).tolist()})
    return rows


def machining_verdicts(rows: Sequence[Dict[str, Any]],
                       params: Optional[WristParameters] = None) -> List[Dict[str, Any]]:
    """Per tool length: which force first exceeds the continuous and the peak rating.

    Returns one dict per L_c: {lc_m, continuous_torque, peak_torque [N m],
    first_fc_over_continuous, first_fc_over_peak [N] (None if never), max_torque [N m]
    (largest over the sweep), torque_at_fc {F_c: max over both actuators}, text}.
    """
    act = (params or default_parameters()).actuators
    out = []
    for lc in sorted({r['lc_m'] for r in rows}):
        sweep = sorted((r for r in rows if r['lc_m'] == lc), key=lambda r: r['fc_n'])
        peak = [max(r['max_torque']) for r in sweep]
        over_cont = [r['fc_n'] for r, p in zip(sweep, peak) if p > act.continuous_torque]
        over_peak = [r['fc_n'] for r, p in zip(sweep, peak) if p > act.max_torque]
        first_cont = over_cont[0] if over_cont else None
        first_peak = over_peak[0] if over_peak else None
        text = f'L_c = {lc:.2f} m: '
        if first_cont is None:
            text += (f'stays below the continuous {act.continuous_torque:g} N m up to '
                     f'F_c = {sweep[-1]["fc_n"]:g} N (max {max(peak):.2f} N m)')
        else:
            i = [r['fc_n'] for r in sweep].index(first_cont)
            margin = 100.0 * (peak[i] / act.continuous_torque - 1.0)
            text += (f'first exceeds the continuous {act.continuous_torque:g} N m at '
                     f'F_c = {first_cont:g} N ({peak[i]:.2f} N m, {margin:+.1f} %)')
        if first_peak is None:
            text += f'; never reaches the peak {act.max_torque:g} N m'
        else:
            text += f'; exceeds the peak {act.max_torque:g} N m from F_c = {first_peak:g} N'
        out.append({'lc_m': lc, 'continuous_torque': act.continuous_torque,
                    'peak_torque': act.max_torque, 'first_fc_over_continuous': first_cont,
                    'first_fc_over_peak': first_peak, 'max_torque': max(peak),
                    'torque_at_fc': {f'{r["fc_n"]:g}': p for r, p in zip(sweep, peak)},
                    'text': text})
    return out
