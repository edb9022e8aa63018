"""`orthowrist bench SUITE`: wall-clock benchmarks, one small function per suite.

To add a suite, write `_add_NAME(suites)` that adds its parser (with `set_defaults(func=...)`)
and append it to `_SUITES`. The measuring code lives in orthowrist_ros.analysis.
"""

import argparse
import json
import math
import os
import sys
from typing import Any, Callable, Dict, List

from ..errors import InputError
from ..model.parameters import default_parameters, load_parameters


def _positive(kind: Callable[[str], Any]) -> Callable[[str], Any]:
    # An argparse type: a positive, finite int or float (argparse's own error, exit 2, if not).
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f'must be positive, got {text!r}')
        return value
    parse.__name__ = kind.__name__
    return parse


def _print(result: Dict[str, Any], as_json: bool, lines: List[str]) -> None:
    print(json.dumps(result, indent=2) if as_json else '\n'.join(lines))


def _add_ros_arguments(p: argparse.ArgumentParser) -> None:
    # What every suite that starts ROS takes: its own domain and JSON output.
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or 0)')
    p.add_argument('--json', action='store_true', help='print the result as JSON')


# --------------------------------------------------------------------------------------------
# bench model

def _model(args: argparse.Namespace) -> int:
    from ..bench.model import bench_model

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
    p.add_argument('--batch', type=_positive(int), default=100_000, help='vectorised batch size')
    p.add_argument('--scalar', type=_positive(int), default=5_000, help='scalar samples per run')
    p.add_argument('--repeats', type=_positive(int), default=7,
                   help='runs; the median is reported')
    p.add_argument('--json', action='store_true', help='print the result as JSON')
    p.set_defaults(func=_model)


# --------------------------------------------------------------------------------------------
# bench recorder

def _recorder(args: argparse.Namespace) -> int:
    from ..bench.recorder import run_recorder_bench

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
    p.add_argument('--rate', type=_positive(float), default=20000.0,
                   help='messages/s (default 20000)')
    p.add_argument('--duration', type=_positive(float), default=10.0, help='seconds (default 10)')
    _add_ros_arguments(p)
    p.set_defaults(func=_recorder)


# --------------------------------------------------------------------------------------------
# bench pipeline, bench soak

def _pipeline_lines(r: Dict[str, Any]) -> List[str]:
    m, c, cyc = r['machine'], r['cpu'], r['cycles']
    chain = f", chain {r['chain']}" if r.get('chain') else ''
    lines = [f"pipeline bench: {r['mode']}{chain}, {r['executor']} executor, "
             f"{r['rate_hz_requested']:g} Hz for {r['duration_s']:g} s"
             f"{' with the recorder' if r['record'] else ''} ({m['nproc']} CPUs, "
             f"{m['cpu_model']}, Python {m['python']}, rclpy {m['rclpy']})"]
    for topic, n in r['messages'].items():
        lines.append(f"  {topic:16s} {n:8d} msgs, {r['arrival_rate_hz'][topic]:9.2f} Hz "
                     f"(stamps {r['rate_hz'][topic]:9.2f} Hz), latency from the set-point "
                     + '{p50:.3f} / {p99:.3f} / {max:.3f} ms (p50 / p99 / max)'.format(
                         **r['latency_by_topic_ms'][topic]))
    lines.append(f"  cycles: {r['expected_setpoints']} expected, {cyc['late']} late, "
                 f"{cyc['missed']} missed ({cyc['late_or_missed_percent']:.3f} %), "
                 f"max stamp gap {cyc['max_gap_ms']:.3f} ms; lost {r['lost_total']}")
    ep = cyc.get('late_episodes')
    if ep and ep['count']:
        lines.append(f"  late cycles in {ep['count']} runs: {ep['isolated']} alone, "
                     f"{ep['cycles_in_runs_of_10_or_more']} in {ep['runs_of_10_or_more']} runs "
                     f"of 10 or more (stalls and their catch-up), longest {ep['longest_cycles']}")
    rt = r.get('realtime')
    if rt and (rt['cpus'] or rt['busy_poll'] or rt['helper_priority']):
        lines.append(f"  real-time set-up: CPUs {rt['cpus'] or 'unchanged'}, busy poll "
                     f"{rt['busy_poll']}, helper threads SCHED_FIFO {rt['helper_priority']} "
                     f"({rt['threads_pinned']} threads pinned, {rt['helper_threads_raised']} "
                     f'raised)')
    nodes = ', '.join(f"{k} {v['cpu_percent']:.1f} %" for k, v in c['nodes'].items())
    total = c.get('process_cpu_percent', c.get('pipeline_cpu_percent'))
    lines.append(f'  CPU (% of one core): {nodes}; total {total:.1f} %'
                 + (f", executor + middleware {c['executor_overhead_percent']:.1f} %"
                    if 'executor_overhead_percent' in c else ''))
    cpu_nodes = [(k, v) for k, v in c['nodes'].items() if v.get('calls')]
    if cpu_nodes:
        lines.append('  per step (us per call, own work): ' + ', '.join(
            f"{k} {v['us_per_call']:.1f}" for k, v in cpu_nodes))
    if 'floor' in r:
        f = r['floor']
        runs = ', '.join(f"{name} p99 {x['latency_ms']['p99']:.3f} ms, "
                         f"{x['cycles']['late_or_missed_percent']:.3f} % late"
                         for name, x in f['runs'].items())
        lines.append(f'  floor (bare 3-hop chain, no work): {runs}')
        lines.append(f"  pipeline / floor (the better run): p99 {f['pipeline_p99_ms']:.3f} / "
                     f"{f['p99_ms']:.3f} ms = {f['p99_ratio']:.2f}x; late "
                     f"{f['pipeline_late_or_missed_percent']:.3f} / "
                     f"{f['late_or_missed_percent']:.3f} % ({f['late_difference_pp']:+.3f} pp)")
    if 'recorder' in r:
        rec = r['recorder']
        lines.append(f"  recorder: received {rec['received']}, written {rec['written']}, "
                     f"lost {rec['lost']}")
    if 'rss' in r:
        t = r['rss']['total']
        lines.append(f"  RSS: start {t['start_mb']:.1f} MB, end {t['end_mb']:.1f} MB, max "
                     f"{t['max_mb']:.1f} MB, slope {t['slope_mb_per_min']:.3f} MB/min")
    return lines


def _add_realtime_arguments(p: argparse.ArgumentParser) -> None:
    # As wrist_bringup's parameters cpus, busy_poll, helper_thread_priority (runtime/realtime.py).
    p.add_argument('--cpus', default='', metavar='LIST',
                   help="CPUs for every thread of the process, e.g. '1' (default: unchanged)")
    p.add_argument('--busy-poll', action='store_true',
                   help='the executor polls without sleeping (a whole CPU busy)')
    p.add_argument('--helper-priority', type=int, default=0, metavar='PRIO',
                   help="SCHED_FIFO priority of every thread but the executor's (0: off)")


def _cpus(text: str) -> List[int]:
    # --cpus as CPU numbers this process may use; a bad list is an InputError.
    from ..runtime.realtime import cpus_reason, parse_cpus

    try:
        cpus = list(parse_cpus(text))
    except ValueError as exc:
        raise InputError(f'--cpus: {exc}') from None
    reason = cpus_reason(cpus)
    if reason:
        raise InputError(f'--cpus {text!r}: {reason}')
    return cpus


def _realtime_of(args: argparse.Namespace):
    from ..runtime.realtime import RealtimeOptions

    options = RealtimeOptions(tuple(_cpus(args.cpus)), args.busy_poll, args.helper_priority)
    reason = options.reason()
    if reason:
        raise InputError(f'bench: {reason}')
    return options


def _domain_of(args: argparse.Namespace) -> int:
    return args.domain_id if args.domain_id is not None else int(
        os.environ.get('ROS_DOMAIN_ID', '0'))


def _pipeline(args: argparse.Namespace) -> int:
    from ..bench.pipeline import max_sustained_rate, rate_reason, run_pipeline_bench
    from ..bench.verdicts import sustained

    try:
        rates = [float(x) for x in args.max_rate.split(',')] if args.max_rate else [args.rate]
    except ValueError:
        print(f'bench pipeline: --max-rate {args.max_rate!r}: not a comma-separated list of '
              'rates [Hz]', file=sys.stderr)
        return 2
    for rate in rates:
        reason = rate_reason(rate)
        if reason is not None:
            print(f'bench pipeline: {reason}', file=sys.stderr)
            return 2
    if args.max_rate:
        r = max_sustained_rate(rates, args.duration, args.executor, args.multiprocess,
                               domain_id=_domain_of(args),
                               log=None if args.json else print, realtime=_realtime_of(args))
        _print(r, args.json, [
            f"highest sustained rate: {r['highest_sustained_hz']} Hz; highest with p99 under "
            f"a period (late cycles not counted): {r['highest_p99_under_period_hz']} Hz"])
        return 0
    r = run_pipeline_bench(args.rate, args.duration, args.multiprocess, args.executor,
                           domain_id=_domain_of(args), record=args.record,
                           rss_interval_s=args.rss_interval,
                           recorder_thread=args.recorder_thread, realtime=_realtime_of(args),
                           recorder_process=args.recorder_process, chain=args.chain,
                           floor=args.floor, identification=args.identification)
    ok, why = sustained(r)
    r['meets_targets'] = ok
    r['targets_missed'] = why
    lines = [f"  targets: {'met' if ok else why}"]
    if 'floor' in r and r['mode'] == 'single process':
        from ..bench.verdicts import cycle_figures, cycle_targets
        met, missed = cycle_targets(r)
        fig = cycle_figures(r)
        r['cycle'] = dict(fig, met=met, missed=missed)
        lines.append(f"  chained cycle: pipeline CPU {fig['pipeline_cpu_percent']:.1f} % (the "
                     f"process less the probe), cycle {fig['cycle_us']:.0f} us (steps summed "
                     f"{fig['steps_sum_us']:.0f}), motor {fig['motor_us']:.0f} us; targets (one "
                     'process, defaults, 1 kHz): '
                     + ('all met' if all(met.values()) else f'missed {missed}'))
    if 'identifier' in r:
        i = r['identifier']
        lines.append(f"  identifier_node (a process of its own): CPU {i['cpu_percent']:.1f} % of "
                     f"a core over the window{'' if i['alive'] else ' (it ENDED)'}")
    if 'cpu_without_readers' in r:
        w = r['cpu_without_readers']
        lines.append(f"  without the probe's readers ({w['wall_s']:.0f} s after the window): "
                     f"process CPU {w['process_cpu_percent']:.1f} %, the tick whole "
                     f"{w.get('tick_whole_us', math.nan):.0f} us, steps "
                     f"{w['cycle_us']:.0f} us per cycle (" + ', '.join(
                         f'{k} {v:.1f}' for k, v in w['us_per_call'].items()
                         if k in ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node'))
                     + ')')
    # A lost message fails the run (exit 1), whatever the latency targets (figures of the
    # machine, reported above): the chain's, or the recorder's (its loss, error, no report).
    losses = _losses(r)
    r['losses'] = losses
    if losses:
        lines.append(f"  LOSS: {'; '.join(losses)}")
    _print(r, args.json, _pipeline_lines(r) + lines)
    return 1 if losses else 0


def _losses(r: Dict[str, Any]) -> List[str]:
    # What a pipeline run lost: the probe's messages, the recorder's (with `record`).
    out = []
    if r.get('lost_total'):
        out.append(f"{r['lost_total']} message(s) of the chain lost")
    rec = r.get('recorder')
    if r.get('record') and rec is None:
        out.append('no recorder report')
    elif rec is not None:
        if rec.get('error'):
            out.append(f"the recorder failed: {rec['error']}")
        lost = rec.get('lost')
        if lost is None or lost:
            out.append(f"the recorder lost {'an unknown number of' if lost is None else lost}"
                       ' message(s)')
    return out


def _add_pipeline(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('pipeline', help='pipeline rates, late cycles, latency, CPU',
                          description='trajectory -> ik -> dynamics -> motor (optionally the '
                                      'recorder) at --rate for --duration s; figures from '
                                      'the header stamps of every message.')
    p.add_argument('--rate', type=float, default=1000.0, help='set-point rate [Hz]')
    p.add_argument('--duration', type=_positive(float), default=10.0, help='measured seconds')
    p.add_argument('--multiprocess', action='store_true',
                   help='one process per node (the installed executables) over DDS')
    p.add_argument('--executor', choices=('events', 'single'), default='events',
                   help='EventsExecutor (default) or SingleThreadedExecutor')
    p.add_argument('--record', action='store_true', help='also run the recorder')
    p.add_argument('--recorder-thread', action='store_true',
                   help='one process: spin the recorder on an executor of its own in a '
                        "thread instead of the pipeline's executor (wrist_bringup spins it on "
                        "the pipeline's, its bag writer in a thread of its own)")
    p.add_argument('--recorder-process', action='store_true',
                   help='one process: run recorder_node as a process of its own (on the CPUs '
                        'that --cpus leaves free)')
    p.add_argument('--rss-interval', type=float, default=0.0,
                   help='sample the RSS every this many seconds (0: not)')
    p.add_argument('--max-rate', metavar='HZ,HZ,...',
                   help='run each rate; report the highest one sustained')
    p.add_argument('--chain', choices=('direct', 'topics'), default='direct',
                   help='one process: each step hands its output to the next (direct, as '
                        "wrist_bringup's default) or sends it over its topic")
    p.add_argument('--floor', action='store_true',
                   help='also run a bare 3-hop chain of the same message sizes, no work, '
                        'before and after (half the duration each), and report the ratios')
    p.add_argument('--identification', action='store_true',
                   help="one process: also run identifier_node, as wrist_bringup's "
                        'identification:=true does (a process of its own, applying accepted '
                        'sets to dynamics_node); its CPU is reported')
    _add_realtime_arguments(p)
    _add_ros_arguments(p)
    p.set_defaults(func=_pipeline)


def _soak(args: argparse.Namespace) -> int:
    from ..bench.pipeline import run_pipeline_bench

    r = run_pipeline_bench(args.rate, args.duration, args.multiprocess, args.executor,
                           domain_id=_domain_of(args), record=True,
                           rss_interval_s=args.rss_interval, realtime=_realtime_of(args),
                           recorder_process=args.recorder_process)
    rss = r['rss']['total']
    rec = r['recorder']
    expected = r['expected_setpoints']
    counts_ok = all(n == expected for n in r['messages'].values())
    recorded_ok = rec['received'] == rec['written'] and not rec['error'] and all(
        t['received'] == t['written'] for t in rec['pipeline_topics'].values())
    memory_ok = rss['growth_after_warmup_mb'] <= args.max_growth_mb
    r['soak'] = {'memory_bound_mb': args.max_growth_mb, 'memory_ok': memory_ok,
                 'counts_equal_expected': counts_ok, 'recorder_received_equals_written':
                 recorded_ok, 'ok': memory_ok and counts_ok and recorded_ok}
    lines = _pipeline_lines(r) + [
        f"  soak: RSS growth after the first minute {rss['growth_after_warmup_mb']:.2f} MB "
        f"(bound {args.max_growth_mb:g} MB): {'ok' if memory_ok else 'EXCEEDED'}; every "
        f'topic == {expected} expected set-points: {counts_ok}; recorder received == '
        f'written: {recorded_ok}']
    _print(r, args.json, lines)
    return 0 if r['soak']['ok'] else 1


def _add_soak(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('soak', help='long pipeline run with the recorder: memory, loss',
                          description='The pipeline with the recorder for --duration s: RSS '
                                      'sampled every --rss-interval s (start, end, max, '
                                      'slope), no message lost anywhere.')
    p.add_argument('--rate', type=float, default=1000.0, help='set-point rate [Hz]')
    p.add_argument('--duration', type=_positive(float), default=600.0,
                   help='seconds (default 600)')
    p.add_argument('--multiprocess', action='store_true', help='one process per node')
    p.add_argument('--executor', choices=('events', 'single'), default='events')
    p.add_argument('--rss-interval', type=float, default=5.0, help='RSS sample period [s]')
    p.add_argument('--max-growth-mb', type=float, default=16.0,
                   help='allowed RSS growth after the first minute [MB] (default 16)')
    p.add_argument('--recorder-process', action='store_true',
                   help='run recorder_node as a process of its own (on the CPUs that --cpus '
                        'leaves free)')
    _add_realtime_arguments(p)
    _add_ros_arguments(p)
    p.set_defaults(func=_soak)


# --------------------------------------------------------------------------------------------
# bench wakeup

def _wakeup(args: argparse.Namespace) -> int:
    from ..bench.wakeup import run_wakeup_bench

    r = run_wakeup_bench(args.rate, args.duration, args.executor, _domain_of(args))
    lines = [f'wake-up lateness of an empty process at {args.rate:g} Hz for '
             f'{args.duration:g} s ({args.executor} executor, {r["machine"]["nproc"]} CPUs):']
    for way in ('timer', 'deadline'):
        w = r[way]
        lines.append(f'  {way:8s}: p50 {w["p50_ms"]:.3f}  p99 {w["p99_ms"]:.3f}  '
                     f'p99.9 {w["p99_9_ms"]:.3f}  max {w["max_ms"]:.3f} ms; later than a '
                     f'period {w["later_than_percent"]["period"]:.3f} %, than half '
                     f'{w["later_than_percent"]["half_period"]:.3f} % ({w["cycles"]} cycles)')
    _print(r, args.json, lines)
    return 0


def _add_wakeup(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('wakeup', help='wake-up lateness of an empty rclpy process',
                          description='The floor under the pipeline: how late a periodic '
                                      'callback runs with nothing else to do.')
    p.add_argument('--rate', type=_positive(float), default=1000.0, help='cycle rate [Hz]')
    p.add_argument('--duration', type=_positive(float), default=10.0, help='measured seconds')
    p.add_argument('--executor', choices=('events', 'single'), default='events')
    _add_ros_arguments(p)
    p.set_defaults(func=_wakeup)


def _floor(args: argparse.Namespace) -> int:
    from ..bench.wakeup import GAP_THRESHOLDS_MS, run_busy_gap_bench
    cpus = _cpus(args.cpus) or [None]
    r = run_busy_gap_bench(cpus, args.duration)
    lines = [f'busy loops without sleeping, {len(cpus)} at once for {args.duration:g} s: time '
             'the CPU was taken from them']
    for loop in r['loops']:
        parts = ', '.join(f"> {ms:g} ms: {loop[f'over_{ms:g}_ms']['count']} "
                          f"({loop[f'over_{ms:g}_ms']['time_percent']:.3f} % of the time)"
                          for ms in GAP_THRESHOLDS_MS)
        where = 'unpinned' if loop['cpu'] is None else f"CPU {loop['cpu']}"
        lines.append(f"  {where}: {parts}; max {loop['max_ms']:.2f} ms")
    _print(r, args.json, lines)
    return 0


def _add_floor(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('floor', help='time a never-sleeping loop loses (the VM floor)',
                          description='One busy process per CPU of --cpus (default: one, '
                                      'unpinned), all at once: the gaps in their clock reads '
                                      'are time the machine ran something else. No ROS.')
    p.add_argument('--cpus', default='', metavar='LIST', help="e.g. '0,1' (default: unpinned)")
    p.add_argument('--duration', type=_positive(float), default=10.0, help='seconds')
    p.add_argument('--json', action='store_true', help='print the figures as JSON')
    p.set_defaults(func=_floor)


# --------------------------------------------------------------------------------------------
# bench plant

def _plant(args: argparse.Namespace) -> int:
    from ..bench.plant import bench_plant

    r = bench_plant()
    lines = [f"plant bench: error of each integrator against {r['reference_rate_hz']:g} Hz "
             'semi-implicit Euler (20 substeps per 1 kHz command) and RK4 at the same rate; '
             'max |error| of the joint_states at every command']
    for name, case in r['cases'].items():
        ref = case['reference_vs_rk4_20_khz']
        lines.append(f"  {name} ({case['commands']} commands): 20 Euler substeps vs RK4 "
                     f"{ref['max_position_error_rad']:.2e} rad")
        for key, e in case['candidates'].items():
            a, b = e['vs_20_substeps'], e['vs_rk4_20_khz']
            lines.append(f'    {key:16s} {a["max_position_error_rad"]:.2e} rad, '
                         f'{a["max_rate_error_rad_s"]:.2e} rad/s, {a["max_torque_error_Nm"]:.2e}'
                         f' N m (vs RK4: {b["max_position_error_rad"]:.2e} rad)')
    lines.append('  CPU per command on the path [us]: ' + ', '.join(
        f'{k} {v:.1f}' for k, v in r['cpu_us_per_command'].items()))
    _print(r, args.json, lines)
    return 0


def _add_plant(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('plant', help="the simulated plant's error against its substeps",
                          description='Traj II, the machining load, a controlled stop and '
                                      'a runaway command through the simulated drives at '
                                      'each integrator and rate, against 20 substeps.')
    p.add_argument('--json', action='store_true', help='print the result as JSON')
    p.set_defaults(func=_plant)


# --------------------------------------------------------------------------------------------
# bench adaptive

def _adaptive(args: argparse.Namespace) -> int:
    from ..bench.adaptive import bench_adaptive, mismatch_spec

    r = bench_adaptive(mismatch_spec(args.mismatch), excitation_s=args.excitation,
                       payload_step=args.payload_step, after_step_s=args.after_step,
                       plot=args.plot, task_revolutions=args.task_revolutions)
    if not args.history:
        r.pop('history')
    t = r['tracking_rms_mrad']
    reconverge, cpu = r['payload_step_reconverge_s'], r['cpu_percent']
    lines = [f'adaptive bench: the plant of {args.mismatch or "config/mismatch.yaml"}, '
             f'{r["excitation_s"]:g} s of excitation, then Traj II (R 0.15 m, 45 deg, 1 m/s)',
             '  tracking RMS [mrad] per actuator: ' + ', '.join(
                 f'{k} {v[0]:.4f} / {v[1]:.4f}' for k, v in t.items()),
             f'  held-out Traj II torque prediction error: learned '
             f'{r["prediction_error_percent"]:.2f} % (nominal '
             f'{r["nominal_prediction_error_percent"]:.2f} %)',
             f'  after a {r["payload_step_kg"]:g} kg payload step: ' + (
                 'not under 5 % again before the end' if reconverge is None
                 else f'under 5 % again after {reconverge} s'),
             f'  applied {r["applied"]}, refused {r["refused"]}, unsafe {r["unsafe_updates"]}; '
             + ('identifier CPU not measured' if cpu is None
                else f'identifier CPU {cpu:.1f} % of a core at 1 kHz')]
    if r.get('plot'):
        lines.append(f'  convergence plot: {r["plot"]}')
    # An unsafe set applied, or a payload step never learned, is the bench failing.
    failed = [why for why, bad in (
        (f'{r["unsafe_updates"]} unsafe update(s) applied', r['unsafe_updates']),
        ('no reconvergence after the payload step', reconverge is None)) if bad]
    r['failed'] = failed
    if failed:
        lines.append(f'  FAILED: {"; ".join(failed)}')
    _print(r, args.json, lines)
    return 1 if failed else 0


def _add_adaptive(suites: 'argparse._SubParsersAction') -> None:
    p = suites.add_parser('adaptive', help='what online identification buys under a plant '
                          'that is not the model',
                          description='The chain without transport on a mismatched plant: '
                                      'excitation with the identifier, then Traj II with no, '
                                      'the nominal, the learned and the oracle feed-forward, '
                                      'then a payload step (bench/adaptive.py).')
    p.add_argument('--mismatch', default=None, help='parameter file of the plant (motor_node '
                   'plant.*; default config/mismatch.yaml)')
    p.add_argument('--excitation', type=_positive(float), default=30.0,
                   help='seconds of excitation before the tracking runs')
    p.add_argument('--payload-step', type=_positive(float), default=0.5,
                   help='payload mass added without notice [kg]')
    p.add_argument('--after-step', type=_positive(float), default=12.0,
                   help='seconds of excitation after the payload step')
    p.add_argument('--task-revolutions', type=float, default=10.0,
                   help='revolutions of Traj II the identifier runs on after the excitation, '
                        "before the 'learned_task' run (0: none)")
    p.add_argument('--plot', default=None, help='write the convergence PNG here')
    p.add_argument('--history', action='store_true',
                   help='include the per-decision history in the JSON')
    p.add_argument('--json', action='store_true', help='print the result as JSON')
    p.set_defaults(func=_adaptive)


_SUITES: List[Callable[['argparse._SubParsersAction'], None]] = [
    _add_model, _add_plant, _add_recorder, _add_pipeline, _add_soak, _add_wakeup, _add_floor,
    _add_adaptive]


def register(subparsers: 'argparse._SubParsersAction') -> None:
    """Add `bench` with one sub-subcommand per suite."""
    bench = subparsers.add_parser('bench', help='wall-clock benchmarks',
                                  description='Benchmarks (wall clock, this machine).')
    suites = bench.add_subparsers(dest='suite', metavar='SUITE')
    suites.required = True
    for add in _SUITES:
        add(suites)
