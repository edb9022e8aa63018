"""`orthowrist bench SUITE`: wall-clock benchmarks, one small function per suite.

To add a suite, write `_add_NAME(suites)` that adds its parser (with `set_defaults(func=...)`)
and append it to `_SUITES`. The measuring code lives in orthowrist_ros.analysis.
"""

import argparse
import json
import os
from typing import Any, Callable, Dict, List

from ..model.parameters import default_parameters, load_parameters


def _print(result: Dict[str, Any], as_json: bool, lines: List[str]) -> None:
    print(json.dumps(result, indent=2) if as_json else '\n'.join(lines))


# --------------------------------------------------------------------------------------------
# bench model

def _model(args: argparse.Namespace) -> int:
    from ..analysis.bench_model import bench_model

    params = default_parameters() if args.config is None else load_parameters(args.config)
    r = bench_model(params, batch=args.batch, scalar=args.scalar, repeats=args.repeats)
    ok = r['meets_targets']
    lines = [
        f'model bench (median of {r["repeats"]} runs, {r["machine"]["cpus"]} CPUs, '
        f'numpy {r["machine"]["numpy"]})',
        f'  vectorised IK + dynamics: {r["batch_samples_per_s"]:,.0f} samples/s '
        f'({r["batch_samples"]:,} samples in {r["batch_ms"]:.1f} ms; target '
        f'>= {r["targets"]["batch_samples_per_s"]:,.0f}: {"met" if ok["batch"] else "MISSED"})',
        f'  scalar ik_point + PointDynamics: {r["scalar_us_per_sample"]:.2f} us/sample '
        f'(IK {r["scalar_ik_us"]:.2f} us, dynamics {r["scalar_dynamics_us"]:.2f} us; target '
        f'<= {r["targets"]["scalar_us_per_sample"]:g} us: '
        f'{"met" if ok["scalar"] else "MISSED"})',
        f'  scalar vs vectorised torques: max |diff| {r["max_abs_diff_n_m"]:.2e} N m']
    _print(r, args.json, lines)
    return 0


def _add_model(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('model', help='IK + inverse dynamics throughput',
                          description='Vectorised samples per second and the per-sample '
                                      'cost of the scalar node path.')
    p.add_argument('--config', metavar='FILE', help='wrist parameter file (defaults if omitted)')
    p.add_argument('--batch', type=int, default=100_000, help='vectorised batch size')
    p.add_argument('--scalar', type=int, default=5_000, help='scalar samples per run')
    p.add_argument('--repeats', type=int, default=7, help='runs; the median is reported')
    p.add_argument('--json', action='store_true', help='print the result as JSON')
    p.set_defaults(func=_model)


# --------------------------------------------------------------------------------------------
# bench recorder

def _recorder(args: argparse.Namespace) -> int:
    from ..bag.bench import run_recorder_bench

    domain = args.domain_id if args.domain_id is not None else int(
        os.environ.get('ROS_DOMAIN_ID', '0'))
    r = run_recorder_bench(args.rate, args.duration, domain)
    lines = [
        f'recorder bench: {r["sent"]:,} JointState sent at a target {r["rate_target_hz"]:,.0f}'
        f'/s for {r["duration_s"]:g} s',
        f'  published {r["publish_rate_hz"]:,.0f}/s, recorded {r["recorded_rate_hz"]:,.0f}/s,'
        f' in bag {r["in_bag"]:,}, lost {r["lost"]}, missing {r["missing"]}, '
        f'out of order {r["out_of_order"]}',
        f'  recorder CPU {r["recorder_cpu_s"]:.2f} s = {r["recorder_cpu_percent"]:.0f} % of '
        f'one core; bag {r["bag_bytes"] / 1e6:.1f} MB; {"ok" if r["ok"] else "LOSS"}']
    _print(r, args.json, lines)
    return 0 if r['ok'] else 1


def _add_recorder(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('recorder', help='recorder sustained rate and loss',
                          description='A publisher subprocess sends JointState at --rate; the '
                                      'recorder writes them; the bag is checked for loss.')
    p.add_argument('--rate', type=float, default=20000.0, help='messages/s (default 20000)')
    p.add_argument('--duration', type=float, default=10.0, help='seconds (default 10)')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or 0)')
    p.add_argument('--json', action='store_true', help='print the result as JSON')
    p.set_defaults(func=_recorder)


_SUITES: List[Callable[['argparse._SubParsersAction'], None]] = [_add_model, _add_recorder]


def register(subparsers: 'argparse._SubParsersAction') -> None:
    """Add `bench` with one sub-subcommand per suite."""
    bench = subparsers.add_parser('bench', help='wall-clock benchmarks',
                                  description='Benchmarks (wall clock, this machine).')
    suites = bench.add_subparsers(dest='suite', metavar='SUITE')
    suites.required = True
    for add in _SUITES:
        add(suites)
