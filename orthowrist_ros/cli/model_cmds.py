"""`orthowrist table2` and `orthowrist machining`: the paper's model tables, printed.

The numbers come from orthowrist_ros.analysis.tables; this module only parses arguments and
formats text tables or JSON.
"""

import argparse
import json
from typing import Any, Dict, List, Optional, Sequence

from ..analysis import tables
from ..model.parameters import default_parameters, load_parameters, WristParameters


def _parameters(path: Optional[str]) -> WristParameters:
    return default_parameters() if path is None else load_parameters(path)


def _source(path: Optional[str]) -> str:
    return 'built-in defaults (= config/wrist.yaml)' if path is None else path


def format_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """Right-aligned text table with a rule under the header."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(header)]
    lines = ['  '.join(h.rjust(w) for h, w in zip(header, widths)),
             '  '.join('-' * w for w in widths)]
    lines += ['  '.join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return '\n'.join(lines)


TABLE2_HEADER = ('gamma[deg]', 'R[m]', "q1'", "q2'", "th3'", "th4'", "q1''", "q2''", "th3''",
                 "th4''", 'T1[Nm]', 'T2[Nm]', 'P1[W]', 'P2[W]')


def table2_text(rows: Sequence[Dict[str, Any]], method: str, source: str) -> str:
    """Aligned text of table2_rows output."""
    body = [[f'{r["gamma_deg"]:g}', f'{r["radius_m"]:.3f}']
            + [f'{x:.2f}' for x in r['max_rate'] + r['max_accel'] + r['max_torque']
               + r['max_power']] for r in rows]
    how = ("101 samples per revolution, numpy.gradient twice (the paper's procedure)"
           if method == 'paper' else
           f'analytic derivatives, {tables.EXACT_SAMPLES} samples per revolution')
    return '\n'.join([
        'Table 2: peaks along Traj II at V = 1 m/s, no external force',
        f'method: {method} ({how}); parameters: {source}',
        "rates [rad/s], accelerations [rad/s^2], torques [N m], powers [W] (max |tau q'|)",
        '', format_table(TABLE2_HEADER, body)])


def machining_text(rows: Sequence[Dict[str, Any]], verdicts: Sequence[Dict[str, Any]],
                   source: str) -> str:
    """Aligned text of machining_rows output plus one finding per tool length."""
    cont = verdicts[0]['continuous_torque'] if verdicts else float('nan')
    peak = verdicts[0]['peak_torque'] if verdicts else float('nan')
    body = []
    for r in rows:
        worst = max(r['max_torque'])
        flag = 'over peak' if worst > peak else 'over continuous' if worst > cont else ''
        body.append([f'{r["lc_m"]:.2f}', f'{r["fc_n"]:g}', f'{r["max_torque"][0]:.2f}',
                     f'{r["max_torque"][1]:.2f}', flag])
    lines = [
        f'Machining: Traj II R = {tables.MACHINING_RADIUS_M} m, gamma = '
        f'{tables.MACHINING_GAMMA_DEG:g} deg, V = 1 m/s, f_c = F_c (e3 + v + e3 x v) at the '
        'tool tip L_c v',
        f'parameters: {source}; ratings: continuous {cont:g} N m, peak {peak:g} N m', '',
        format_table(('L_c[m]', 'F_c[N]', 'T1[Nm]', 'T2[Nm]', 'rating'), body), '',
        'Findings:']
    lines += [f'  {v["text"]}' for v in verdicts]
    for v in verdicts:
        at125 = v['torque_at_fc'].get('125')
        if at125 is not None and abs(v['lc_m'] - 0.15) < 1e-9:
            over = 'above' if at125 > cont else 'below'
            lines.append(
                f"  the paper's 125 N case at L_c = 0.15 m: {at125:.2f} N m, "
                f'{100.0 * (at125 / cont - 1.0):+.1f} % ({over}) against {cont:g} N m; the '
                'paper reports it above. Within a few per cent the verdict depends on the '
                'force sign convention and the (unpublished) inertial parameters.')
    return '\n'.join(lines)


def _table2(args: argparse.Namespace) -> int:
    rows = tables.table2_rows(_parameters(args.config), args.method)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(table2_text(rows, args.method, _source(args.config)))
    return 0


def _machining(args: argparse.Namespace) -> int:
    params = _parameters(args.config)
    rows = tables.machining_rows(params)
    verdicts = tables.machining_verdicts(rows, params)
    if args.json:
        by_lc = {v['lc_m']: v for v in verdicts}
        cont, peak = params.actuators.continuous_torque, params.actuators.max_torque
        out: List[Dict[str, Any]] = []
        for r in rows:
            worst = max(r['max_torque'])
            out.append({**r, 'exceeds_continuous': worst > cont, 'exceeds_peak': worst > peak,
                        'verdict': by_lc[r['lc_m']]})
        print(json.dumps(out, indent=2))
    else:
        print(machining_text(rows, verdicts, _source(args.config)))
    return 0


def register(subparsers: 'argparse._SubParsersAction') -> None:
    """Add the `table2` and `machining` subcommands."""
    p = subparsers.add_parser(
        'table2', help="the paper's Table 2 (Traj II peaks)",
        description='Peak joint rates, accelerations, actuator torques and powers along '
                    'Traj II for gamma in (30, 45, 60) deg and R in (0.25, 0.15, 0.10, 0.05) m.')
    p.add_argument('--config', metavar='FILE', help='wrist parameter file (config/wrist.yaml '
                   'layout); built-in defaults if omitted')
    p.add_argument('--method', choices=tables.METHODS, default='paper',
                   help='paper: 101 samples and numpy.gradient twice; exact: analytic '
                        'derivatives on a dense grid (default: paper)')
    p.add_argument('--json', action='store_true', help='print a JSON list of rows')
    p.set_defaults(func=_table2)

    p = subparsers.add_parser(
        'machining', help="actuator torques under the paper's cutting force",
        description='Peak actuator torques along Traj II (R = 0.15 m, gamma = 45 deg) for '
                    'L_c in (0.06, 0.11, 0.15) m and F_c from 0 to 150 N.')
    p.add_argument('--config', metavar='FILE', help='wrist parameter file; built-in defaults '
                   'if omitted')
    p.add_argument('--json', action='store_true',
                   help='print a JSON list of rows {lc_m, fc_n, max_torque[2], '
                        'exceeds_continuous, exceeds_peak, verdict (for that L_c)}')
    p.set_defaults(func=_machining)
