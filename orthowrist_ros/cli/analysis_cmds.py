"""`orthowrist report | figures | sizing | identify | paper-fit`: analysis subcommands.

Thin glue: argument parsing, progress lines on stderr, text or `--json` output on stdout; the
work is done by the pure functions of orthowrist_ros.analysis. A command that reads bags
(report, identify, and animate in viz_cmds) analyses the readable part of a damaged one, says
what is missing (DAMAGED lines on stdout and stderr) and exits 1 unless `--accept-damaged`.
"""

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Sequence

from . import config_parameters, DEFAULT_CONFIG, writing


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f'not JSON serialisable: {type(obj).__name__}')


def _clean(obj: Any) -> Any:
    # JSON has no inf/nan: write them as null.
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def _dump_json(data: Any) -> None:
    print(json.dumps(_clean(json.loads(json.dumps(data, default=_json_default))), indent=2))


def damage_status(command: str, damage: Sequence[str], accept: bool) -> int:
    """Say a bag's damage on stderr; the exit status of a command that read it: 1, or 0.

    0 when nothing is damaged or `accept` (--accept-damaged); the normal output carries the
    DAMAGED lines (each command's text or JSON).
    """
    for line in damage:
        print(f'orthowrist {command}: DAMAGED: {line}', file=sys.stderr)
    if damage and not accept:
        print(f'orthowrist {command}: the bag is damaged, the result covers its readable '
              'part only (exit 1; --accept-damaged to accept it)', file=sys.stderr)
        return 1
    return 0


def add_accept_damaged(parser: argparse.ArgumentParser) -> None:
    """Add --accept-damaged to a command that reads bags."""
    parser.add_argument('--accept-damaged', action='store_true',
                        help='exit 0 on a damaged bag (lost or unreadable messages, a file '
                             'not closed): the result of its readable part, damage reported')


# --------------------------------------------------------------------------------------------
# Handlers

def _sizing(args: argparse.Namespace) -> int:
    from ..analysis import sizing

    params = config_parameters(args.config, DEFAULT_CONFIG)
    report = sizing.sizing_report(params, progress=None if args.quiet else _progress)
    if args.json:
        _dump_json(report)
    else:
        print(sizing.format_table(report))
    return 0


def _figures(args: argparse.Namespace) -> int:
    from ..analysis import figures

    params = config_parameters(args.config, DEFAULT_CONFIG)
    data = figures.figure_data(params, progress=None if args.quiet else _progress)
    if args.plots:
        with writing(args.plots):
            data['plots'] = figures.save_figures(data, params, args.plots)
    if args.json:
        _dump_json(data)
    else:
        print(figures.format_text(data))
    return 0


def _identify(args: argparse.Namespace) -> int:
    from ..analysis import identify

    prior = config_parameters(args.config, DEFAULT_CONFIG)
    result = identify.identify_bags(args.bags, prior, holdout=args.holdout,
                                    window=args.window, friction=not args.no_friction,
                                    progress=None if args.quiet else _progress)
    with writing(args.out):
        Path(args.out).write_text(identify.config_text(result))
    result['out'] = args.out
    if args.json:
        _dump_json(identify.summary(result))
    else:
        print(identify.format_text(result))
    return damage_status('identify', result['damage'], args.accept_damaged)


def _paper_fit(args: argparse.Namespace) -> int:
    from ..analysis import fit

    prior = config_parameters(args.config, DEFAULT_CONFIG)
    result = fit.fit_paper(prior, progress=None if args.quiet else _progress)
    if args.out:
        with writing(args.out):
            Path(args.out).write_text(fit.config_text(result))
        result['out'] = args.out
    if args.json:
        _dump_json(fit.summary(result))
    else:
        print(fit.format_text(result))
    return 0


def _report(args: argparse.Namespace) -> int:
    from ..analysis import report

    params = config_parameters(args.config, DEFAULT_CONFIG)
    data = report.bag_report(args.bag, params, start=args.start, end=args.end)
    if args.plots:
        with writing(args.plots):
            data['plots'] = report.save_report_plots(args.bag, data, args.plots,
                                                     start=args.start, end=args.end)
    if args.json:
        _dump_json(data)
    else:
        print(report.format_text(data))
    return damage_status('report', data['damage'], args.accept_damaged)


# --------------------------------------------------------------------------------------------
# Registration

def _common(parser: argparse.ArgumentParser, config: bool = True) -> None:
    if config:
        parser.add_argument('--config', metavar='FILE', default=None,
                            help=f'wrist parameter file (default {DEFAULT_CONFIG} if present, '
                                 'else the built-in defaults)')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    parser.add_argument('--quiet', action='store_true', help='no progress lines on stderr')


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `report`, `figures`, `sizing`, `identify` and `paper-fit` to `subparsers`."""
    p = subparsers.add_parser(
        'report', help='peaks, RMS torque, saturation, tracking error, latency of a bag',
        description='Analyse a recorded bag (joint_commands, torque_commands, joint_states, '
                    '/diagnostics): per joint peaks, RMS torque, saturation events, tracking '
                    'error and end-to-end latency; optional PNG plots (Figures 13 and 14).')
    p.add_argument('bag', metavar='BAG', help='rosbag2 MCAP file')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots into DIR')
    p.add_argument('--start', type=float, default=None, metavar='S',
                   help='analyse from S seconds after the first joint state')
    p.add_argument('--end', type=float, default=None, metavar='S',
                   help='analyse up to S seconds after the first joint state')
    add_accept_damaged(p)
    _common(p)
    p.set_defaults(func=_report)

    p = subparsers.add_parser(
        'figures', help="the paper's Figures 15-18 from the model",
        description='Maximum actuator torques against the Traj II radius (Figure 15, gamma '
                    '30/45/60 deg, R 0.05-0.25 m) and against the machining force for each '
                    'tool length L_c (Figures 16-18).')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots into DIR')
    _common(p)
    p.set_defaults(func=_figures)

    p = subparsers.add_parser(
        'sizing', help='motor sizing for every Table 2 trajectory and machining case',
        description='Peak torque, RMS torque over one revolution, maximum and nominal speed, '
                    'rated power: verdict and binding limit per case.')
    _common(p)
    p.set_defaults(func=_sizing)

    p = subparsers.add_parser(
        'identify', help='identify the inertial parameters from recorded bags',
        description='Least-squares identification of the base inertial parameters from '
                    'recorded joint_states (positions, velocities, efforts); writes a config.')
    p.add_argument('bags', nargs='+', metavar='BAG', help='rosbag2 MCAP files')
    p.add_argument('--out', required=True, metavar='FILE.yaml', help='config to write')
    p.add_argument('--holdout', type=float, default=0.25, metavar='FRACTION',
                   help='fraction of samples (the last part of each bag) held out for the '
                        'validation (default 0.25)')
    p.add_argument('--no-friction', action='store_true',
                   help='do not identify gear friction (viscous + Coulomb per actuator) along')
    p.add_argument('--window', type=int, default=15, metavar='N',
                   help='Savitzky-Golay window (samples, odd) for the accelerations')
    add_accept_damaged(p)
    _common(p)
    p.set_defaults(func=_identify)

    p = subparsers.add_parser(
        'paper-fit', help="fit inertial parameters to the paper's gamma = 45 deg torques",
        description="Fit physically valid inertial parameters to the paper's published "
                    'gamma = 45 deg torque peaks (paper sampling), starting from --config.')
    p.add_argument('--out', metavar='FILE.yaml', help='write the fitted config')
    _common(p)
    p.set_defaults(func=_paper_fit)
