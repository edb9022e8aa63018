"""The paper's model figures: max torques against the radius (Fig. 15) and the force (16-18).

Figure 15: Traj II (V = 1 m/s, no external force) with gamma = 30, 45, 60 deg and R from 0.05 to
0.25 m: max |T1|, |T2| over one revolution, exact derivatives (`tables.table2_rows`, method
'exact'). Figures 16-18: the machining case (Traj II R = 0.15 m, gamma = 45 deg) under the
paper's cutting force F_c from 0 to 150 N at the tool tip L_c = 0.06, 0.11, 0.15 m
(`tables.machining_rows`). Torques at the joints [N m], gravity and inertias of the config.
"""

from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import numpy as np

from . import plots, tables
from ..model.parameters import WristParameters

FIG15_GAMMAS_DEG = (30.0, 45.0, 60.0)
FIG15_RADII_M = tuple(float(r) for r in np.round(np.linspace(0.05, 0.25, 21), 4))
FIG16_FORCES_N = tuple(float(f) for f in range(0, 151, 5))
FIG16_TOOL_LENGTHS_M = tables.MACHINING_TOOL_LENGTHS_M

Progress = Optional[Callable[[str], None]]


def torque_vs_radius(params: WristParameters, gammas_deg: Sequence[float] = FIG15_GAMMAS_DEG,
                     radii_m: Sequence[float] = FIG15_RADII_M,
                     progress: Progress = None) -> Dict[str, Any]:
    """Figure 15 data: {gamma_deg [G], radius_m [R], max_torque [G][R][2] [N m]}."""
    out = []
    n, done = len(gammas_deg) * len(radii_m), 0
    for gamma in gammas_deg:
        row = []
        for radius in radii_m:
            (r,) = tables.table2_rows(params, 'exact', [gamma], [radius])
            row.append(r['max_torque'])
            done += 1
            if progress is not None:
                progress(f'figure 15 {done}/{n}: gamma {gamma:g} deg, R {radius:g} m')
        out.append(row)
    return {'gamma_deg': [float(g) for g in gammas_deg],
            'radius_m': [float(r) for r in radii_m], 'max_torque': out}


def torque_vs_force(params: WristParameters,
                    tool_lengths_m: Sequence[float] = FIG16_TOOL_LENGTHS_M,
                    forces_n: Sequence[float] = FIG16_FORCES_N,
                    progress: Progress = None) -> List[Dict[str, Any]]:
    """Figures 16-18 data: per L_c {lc_m, fc_n [F], max_torque [F][2] [N m]}."""
    out = []
    for k, lc in enumerate(tool_lengths_m):
        rows = tables.machining_rows(params, [lc], forces_n)
        out.append({'lc_m': float(lc), 'fc_n': [r['fc_n'] for r in rows],
                    'max_torque': [r['max_torque'] for r in rows]})
        if progress is not None:
            progress(f'figures 16-18 {k + 1}/{len(tool_lengths_m)}: L_c {lc:g} m, '
                     f'{len(forces_n)} forces')
    return out


def figure_data(params: WristParameters, progress: Progress = None) -> Dict[str, Any]:
    """Return the data of Figures 15-18 plus the ratings they are drawn against."""
    act = params.actuators
    return {'config': params.source,
            'ratings': {'continuous_torque': act.continuous_torque,
                        'max_torque': act.max_torque},
            'figure15': torque_vs_radius(params, progress=progress),
            'figures16_18': torque_vs_force(params, progress=progress)}


def save_figures(data: Dict[str, Any], params: WristParameters,
                 directory: Union[str, Path]) -> List[Dict[str, Any]]:
    """Write figure15.png and figure16/17/18.png into `directory`; their descriptions."""
    directory = Path(directory)
    act = params.actuators
    f15 = data['figure15']
    out = [plots.plot_torque_vs_radius(directory / 'figure15_torque_vs_radius.png',
                                       np.array(f15['radius_m']), f15['gamma_deg'],
                                       np.array(f15['max_torque']))]
    for k, case in enumerate(data['figures16_18']):
        number = 16 + k
        out.append(plots.plot_torque_vs_force(
            directory / f'figure{number}_torque_vs_force_lc{case["lc_m"]:g}.png',
            np.array(case['fc_n']), np.array(case['max_torque']), case['lc_m'],
            act.continuous_torque, act.max_torque, figure=f'Figure {number}'))
    return out


def format_text(data: Dict[str, Any]) -> str:
    """Plain-text summary of the figure data."""
    f15 = data['figure15']
    lines = [f'config: {data["config"]}', 'Figure 15: max |T1|, |T2| [N m] against R [m]',
             'R [m]   ' + ''.join(f'gamma {g:g}: T1     T2     ' for g in f15['gamma_deg'])]
    for i, radius in enumerate(f15['radius_m']):
        lines.append(f'{radius:5.3f}   ' + ''.join(
            f'        {f15["max_torque"][g][i][0]:6.3f} {f15["max_torque"][g][i][1]:6.3f}'
            for g in range(len(f15['gamma_deg']))))
    cont = data['ratings']['continuous_torque']
    for case in data['figures16_18']:
        peaks = [max(t) for t in case['max_torque']]
        over = [f for f, p in zip(case['fc_n'], peaks) if p > cont]
        lines.append(
            f'L_c {case["lc_m"]:g} m: max torque {peaks[0]:.2f} N m at F_c 0 N, '
            f'{peaks[-1]:.2f} N m at {case["fc_n"][-1]:g} N; above {cont:g} N m from '
            + (f'{over[0]:g} N' if over else 'no F_c in the sweep'))
    for plot in data.get('plots', []):
        lines.append(f'wrote {plot["path"]}')
    return '\n'.join(lines)
