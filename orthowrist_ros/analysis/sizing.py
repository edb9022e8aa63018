"""Motor sizing: is the actuator adequate for each Table 2 trajectory and machining case.

For every case the demand over one revolution of Traj II (the duty cycle) is set against the
actuator ratings of a parameter set (all at the joint, after the gear):

- peak torque: max |tau_i| [N m] against `actuators.max_torque` (hard limit);
- continuous torque: RMS of tau_i over the revolution [N m] against
  `actuators.continuous_torque` (hard limit for a repeated duty cycle);
- maximum speed: max |q_i'| [rad/s] against max_motor_speed_rpm * 2 pi / 60 / gear_ratio
  (hard limit);
- nominal speed: max |q_i'| against the nominal motor speed through the gear (soft: above it the
  motor runs in its field-weakening / derated range, which Table 1 does not specify);
- rated power: max |tau_i q_i'| [W] against `actuators.rated_power` (soft).

A case is 'adequate' when every utilisation (demand / rating) is at most 1, 'marginal' when only
soft limits are exceeded and 'inadequate' when a hard limit is. The binding limit is the one with
the highest utilisation among the exceeded hard limits (else the exceeded soft ones, else all).
Peaks come from `tables.table2_rows` / `tables.machining_rows` (the same numbers as `orthowrist
table2 --method exact` and `orthowrist machining`); the RMS torques from the same motion and
torque model, evaluated here because the tables carry peaks only.
"""

import math
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from . import tables
from ..model import dynamics as dyn
from ..model import kinematics as kin
from ..model.body_kinematics import passive_axes
from ..model.parameters import WristParameters

HARD_LIMITS = ('peak_torque', 'continuous_torque', 'max_speed')
SOFT_LIMITS = ('nominal_speed', 'rated_power')
LIMIT_WORDS = {
    'peak_torque': 'peak torque',
    'continuous_torque': 'continuous (RMS) torque',
    'max_speed': 'maximum speed',
    'nominal_speed': 'nominal speed',
    'rated_power': 'rated power',
}
DUTY_SAMPLES = 4001  # per revolution for the RMS torque (exact derivatives)

Progress = Optional[Callable[[str], None]]


def rms_over_revolution(values: np.ndarray) -> np.ndarray:
    """RMS per column of samples equally spaced over one closed period (N, k) -> (k,).

    The last sample repeats the first (d = 0 and d = 2 pi) and is left out.
    """
    values = np.asarray(values, dtype=float)
    return np.sqrt(np.mean(values[:-1] ** 2, axis=0))


def traj_two_torque_series(params: WristParameters, radius: float, gamma: float,
                           tool_length: float = 0.0, force: float = 0.0,
                           samples: int = DUTY_SAMPLES, speed: float = 1.0) -> Dict[str, Any]:
    """Actuator torques (N, 2) [N m] and joint motion over one revolution of Traj II.

    radius [m], gamma [rad], speed [m/s]; the paper's cutting force of magnitude `force` [N]
    (f_c = F_c (e3 + v + e3 x v)) acts at the tool tip `tool_length` [m] along v. Returns
    {t [s], q, qd, qdd (N, 4), tau (N, 2)}.
    """
    model = dyn.WristModel.from_parameters(params)
    t, q, qd, qdd = tables.traj_two_joint_motion(radius, gamma, 'exact', samples, speed)
    ext = None
    if force != 0.0:
        v, _ = kin.chain_directions(q)
        e3, _ = passive_axes(q)
        ext = dyn.tool_tip_moment(v, dyn.machining_force(v, e3, force), tool_length)
    tau = dyn.inverse_dynamics_joints(model, q, qd, qdd, ext)
    return {'t': t, 'q': q, 'qd': qd, 'qdd': qdd, 'tau': tau}


def assess(params: WristParameters, max_torque: Sequence[float], rms_torque: Sequence[float],
           max_rate: Sequence[float], max_power: Sequence[float]) -> Dict[str, Any]:
    """Verdict for one case from its per-actuator demand (2 values each, joint side, SI).

    Returns {verdict, binding, exceeded, utilisation {limit: max over actuators},
    limits {limit: rating}, demand {limit: [per actuator]}}.
    """
    act = params.actuators
    limits = {'peak_torque': act.max_torque, 'continuous_torque': act.continuous_torque,
              'max_speed': act.max_joint_speed, 'nominal_speed': act.nominal_joint_speed,
              'rated_power': act.rated_power}
    demand = {'peak_torque': [float(x) for x in max_torque],
              'continuous_torque': [float(x) for x in rms_torque],
              'max_speed': [float(x) for x in max_rate],
              'nominal_speed': [float(x) for x in max_rate],
              'rated_power': [float(x) for x in max_power]}
    util = {}
    for name, rating in limits.items():
        worst = max(demand[name])
        util[name] = math.inf if rating <= 0.0 and worst > 0.0 else (
            worst / rating if rating > 0.0 else 0.0)
    exceeded = [name for name in HARD_LIMITS + SOFT_LIMITS if util[name] > 1.0]
    if any(name in HARD_LIMITS for name in exceeded):
        verdict = 'inadequate'
    elif exceeded:
        verdict = 'marginal'
    else:
        verdict = 'adequate'
    # The binding limit: the worst exceeded hard limit, else the worst exceeded soft one, else
    # the limit closest to its rating (nominal speed always reads higher than maximum speed).
    tier = ([n for n in HARD_LIMITS if n in exceeded] or exceeded
            or list(HARD_LIMITS + SOFT_LIMITS))
    binding = max(tier, key=lambda name: util[name])
    return {'verdict': verdict, 'binding': binding, 'exceeded': exceeded,
            'utilisation': util, 'limits': limits, 'demand': demand}


def _case_text(case: Dict[str, Any]) -> str:
    util = case['utilisation']
    words = ', '.join(f'{LIMIT_WORDS[n]} {100.0 * util[n]:.0f} %' for n in
                      HARD_LIMITS + SOFT_LIMITS)
    return f'{case["verdict"]}, binding: {LIMIT_WORDS[case["binding"]]} ({words})'


def sizing_cases(params: WristParameters, gammas_deg: Sequence[float] = tables.TABLE2_GAMMAS_DEG,
                 radii_m: Sequence[float] = tables.TABLE2_RADII_M,
                 tool_lengths_m: Sequence[float] = tables.MACHINING_TOOL_LENGTHS_M,
                 forces_n: Sequence[float] = tables.MACHINING_FORCES_N,
                 samples: int = DUTY_SAMPLES, progress: Progress = None) -> Dict[str, Any]:
    """Sizing of every Table 2 trajectory and every machining case for one parameter set.

    Returns {trajectories: [...], machining: [...]}; each case holds its identification
    (gamma_deg, radius_m[, lc_m, fc_n]), the demand (max_torque, rms_torque [N m], max_rate
    [rad/s] of the two actuators, max_power [W]) and the `assess` verdict with a text.
    """
    out: Dict[str, List[Dict[str, Any]]] = {'trajectories': [], 'machining': []}
    n_total = len(gammas_deg) * len(radii_m) + len(tool_lengths_m) * len(forces_n)
    done = 0

    def tick(label: str) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(f'sizing {done}/{n_total}: {label}')

    for gamma_deg in gammas_deg:
        for radius in radii_m:
            row = tables.table2_rows(params, 'exact', [gamma_deg], [radius])[0]
            series = traj_two_torque_series(params, radius, math.radians(gamma_deg),
                                            samples=samples)
            rms = rms_over_revolution(series['tau'])
            case = {'gamma_deg': float(gamma_deg), 'radius_m': float(radius),
                    'max_torque': row['max_torque'], 'rms_torque': rms.tolist(),
                    'max_rate': row['max_rate'][:2], 'max_power': row['max_power']}
            case.update(assess(params, case['max_torque'], case['rms_torque'],
                               case['max_rate'], case['max_power']))
            case['text'] = _case_text(case)
            out['trajectories'].append(case)
            tick(f'Traj II gamma {gamma_deg:g} deg, R {radius:g} m')
    gamma = math.radians(tables.MACHINING_GAMMA_DEG)
    radius = tables.MACHINING_RADIUS_M
    rows = tables.machining_rows(params, tool_lengths_m, forces_n, radius,
                                 tables.MACHINING_GAMMA_DEG)
    rate_row = tables.table2_rows(params, 'exact', [tables.MACHINING_GAMMA_DEG], [radius])[0]
    for row in rows:
        series = traj_two_torque_series(params, radius, gamma, row['lc_m'], row['fc_n'],
                                        samples=samples)
        rms = rms_over_revolution(series['tau'])
        power = np.abs(series['tau'] * series['qd'][:, :2]).max(axis=0)
        case = {'gamma_deg': tables.MACHINING_GAMMA_DEG, 'radius_m': radius,
                'lc_m': row['lc_m'], 'fc_n': row['fc_n'], 'max_torque': row['max_torque'],
                'rms_torque': rms.tolist(), 'max_rate': rate_row['max_rate'][:2],
                'max_power': power.tolist()}
        case.update(assess(params, case['max_torque'], case['rms_torque'], case['max_rate'],
                           case['max_power']))
        case['text'] = _case_text(case)
        out['machining'].append(case)
        tick(f'machining L_c {row["lc_m"]:g} m, F_c {row["fc_n"]:g} N')
    return out


def _case_label(case: Dict[str, Any]) -> str:
    if 'lc_m' in case:
        return f'L_c {case["lc_m"]:g} m / F_c {case["fc_n"]:g} N'
    return f'gamma {case["gamma_deg"]:g} deg / R {case["radius_m"]:g} m'


def summary_sentences(params: WristParameters, result: Dict[str, Any]) -> List[str]:
    """One sentence on the trajectories and one on the machining cases, for one reading."""
    act = params.actuators
    reading = (f'{params.source} (actuator inertia {act.inertia_at_joint:g} kg m^2 at the '
               f'joint)')
    sentences = []
    traj = result['trajectories']
    ok = [c for c in traj if c['verdict'] == 'adequate']
    marginal = [c for c in traj if c['verdict'] == 'marginal']
    bad = [c for c in traj if c['verdict'] == 'inadequate']
    binding: Dict[str, int] = {}
    for c in bad:
        for name in c['exceeded']:
            if name in HARD_LIMITS:
                binding[name] = binding.get(name, 0) + 1
    text = (f'{reading}: of the {len(traj)} Table 2 trajectories {len(ok)} adequate'
            + (f' ({", ".join(_case_label(c) for c in ok)})' if ok else '')
            + f', {len(marginal)} marginal'
            + (f' ({", ".join(_case_label(c) for c in marginal)}: above the nominal '
               f'{act.nominal_joint_speed:.2f} rad/s or the rated power only)'
               if marginal else '')
            + f' and {len(bad)} inadequate')
    if bad:
        parts = [f'{LIMIT_WORDS[n]} exceeded in {k}' for n, k in sorted(binding.items())]
        text += f' ({"; ".join(parts)})'
    peak_util = max(c['utilisation']['peak_torque'] for c in traj)
    rms_util = max(c['utilisation']['continuous_torque'] for c in traj)
    text += (f'; the largest torque demand is {100 * peak_util:.0f} % of the '
             f'{act.max_torque:g} N m peak and {100 * rms_util:.0f} % of the '
             f'{act.continuous_torque:g} N m continuous rating.')
    sentences.append(text)
    mach = result['machining']
    if mach:
        lines = []
        for lc in sorted({c['lc_m'] for c in mach}):
            sweep = [c for c in mach if c['lc_m'] == lc]
            first_rms = next((c['fc_n'] for c in sweep
                              if c['utilisation']['continuous_torque'] > 1.0), None)
            first_peak_cont = next((c['fc_n'] for c in sweep
                                    if max(c['max_torque']) > act.continuous_torque), None)
            first_peak = next((c['fc_n'] for c in sweep
                               if c['utilisation']['peak_torque'] > 1.0), None)
            lines.append(
                f'L_c {lc:g} m: peak torque above {act.continuous_torque:g} N m from '
                + (f'{first_peak_cont:g} N' if first_peak_cont is not None else 'no F_c')
                + ', RMS above it from '
                + (f'{first_rms:g} N' if first_rms is not None else 'no F_c')
                + ', peak rating exceeded from '
                + (f'{first_peak:g} N' if first_peak is not None else 'no F_c'))
        verdicts = sorted({c['verdict'] for c in mach})
        binds = sorted({LIMIT_WORDS[c['binding']] for c in mach})
        sentences.append(
            f'Machining (Traj II R {tables.MACHINING_RADIUS_M:g} m, gamma '
            f'{tables.MACHINING_GAMMA_DEG:g} deg, max actuator rate '
            f'{max(mach[0]["max_rate"]):.2f} rad/s): verdicts {", ".join(verdicts)}, binding '
            f'{", ".join(binds)}; ' + '; '.join(lines) + '.')
    return sentences


def sizing_report(params: WristParameters, progress: Progress = None,
                  samples: int = DUTY_SAMPLES) -> Dict[str, Any]:
    """Full sizing report for one parameter set: ratings, cases, summary sentences."""
    act = params.actuators
    result = sizing_cases(params, samples=samples, progress=progress)
    return {
        'config': params.source,
        'actuator': {'gear_ratio': act.gear_ratio, 'inertia_at_joint': act.inertia_at_joint,
                     'max_torque': act.max_torque, 'continuous_torque': act.continuous_torque,
                     'max_joint_speed': act.max_joint_speed,
                     'nominal_joint_speed': act.nominal_joint_speed,
                     'rated_power': act.rated_power},
        'duty_cycle': 'one revolution of Traj II at V = 1 m/s (exact derivatives, '
                      f'{samples} samples)',
        **result,
        'summary': summary_sentences(params, result),
    }


def format_table(report: Dict[str, Any]) -> str:
    """Plain-text table of a sizing report (one line per case)."""
    lines = [f'config: {report["config"]}',
             'case                         |tau|max [N m]   RMS [N m]       rate [rad/s]  '
             'verdict     binding']
    for case in report['trajectories'] + report['machining']:
        lines.append(
            f'{_case_label(case):28s} {case["max_torque"][0]:6.2f} {case["max_torque"][1]:6.2f}'
            f'   {case["rms_torque"][0]:6.2f} {case["rms_torque"][1]:6.2f}   '
            f'{max(case["max_rate"]):6.2f}       {case["verdict"]:11s} '
            f'{LIMIT_WORDS[case["binding"]]} ({100 * case["utilisation"][case["binding"]]:.0f}'
            ' %)')
    lines += [''] + report['summary']
    return '\n'.join(lines)
