"""Pipeline benchmark: rates, missed and late cycles, latency, CPU per node, memory.

`run_pipeline_bench(rate_hz, duration_s, multiprocess, executor)` runs Traj II (R = 0.15 m,
gamma = 45 deg, enough revolutions to cover the run) through trajectory_node -> ik_node ->
dynamics_node -> motor_node (and the recorder with `record`), either in this process on one
executor or as separate processes (the installed executables) talking over DDS on loopback,
on a ROS domain of its own.

The pipeline is composed by bringup.Suite, as wrist_bringup composes it (the steps chained
in the process by default, `chain`). A probe node (probe.StampProbe) subscribes to the four
pipeline topics *raw* (serialized CDR, so the probe costs no message conversion) and reads
the header stamp, which every message of the chain copies from its set-point. Everything is
computed online in constant memory (histograms, counters), so the same code serves a
10-minute soak:

- rate per topic from the stamps ((n - 1) / (last - first)) and from the arrivals;
- missed cycles: set-point ticks absent from the stamp sequence (a gap of more than 1.5
  periods counts round(gap / period) - 1 ticks);
- late cycles: set-points of which some message of the chain (joint_commands, torque_commands,
  joint_states) reached the probe more than one period after the set-point's stamp;
- latency from the set-point stamp to the arrival of each topic (p50, p99, max);
- lost messages: set-points whose downstream messages never arrived (after a drain);
- tracking RMS of the measured actuator angles against the commanded ones, paired by stamp.

CPU per node: in one process every callback (subscriptions, timers, services) is wrapped to
add its thread CPU time to its node; the rest of the process CPU is the executor and the
middleware (taking and converting messages, DDS threads). With separate processes each
process's utime + stime comes from /proc/<pid>/stat. RSS is sampled from /proc/<pid>/statm.
"""

import math
import os
import subprocess
import tempfile
import time
from typing import Callable, Dict, List, Optional, Sequence

from .cpu import CallbackCpu, process_cpu_s, RssSampler
from .floor_runs import run_floor, run_floor_processes
from .processes import (
    bench_domain, last_json, machine, NODE_EXECUTABLES, start_processes, stop_processes, tails)
from .probe import TOPICS
from .spinning import make_probe, settle, spin_for
from .verdicts import recorder_figures, STEPS, sustained, versus_floor
from ..errors import InputError
from ..interface import BEYOND_BOUND, Refusal


# --------------------------------------------------------------------------------------------
# Running

def _node_overrides(rate_hz: float, duration_s: float, autostart: bool) -> Dict[str, dict]:
    # Traj II of the demo, with revolutions enough for the whole run (0.94 s each at 1 m/s).
    revolutions = max(1.0, math.ceil(duration_s / (2.0 * math.pi * 0.15)) + 1.0)
    return {
        'trajectory_node': {'trajectory': 'two', 'radius': 0.15, 'gamma': math.radians(45.0),
                            'revolutions': revolutions, 'rate': float(rate_hz),
                            'autostart': autostart},
        # The motor's own tick (without commands) within its range: it follows the commands.
        'motor_node': {'rate': min(float(rate_hz), _upper('motor_node', 'rate'))},
    }


def _upper(node: str, name: str) -> float:
    # The upper bound of a node parameter, from the node's Spec table.
    from ..nodes import motor_node, trajectory_node
    specs = {'motor_node': motor_node.SPECS, 'trajectory_node': trajectory_node.SPECS}[node]
    return next(spec.upper for spec in specs if spec.name == name)


def rate_reason(rate_hz: float) -> Optional[Refusal]:
    """Why the set-point rate [Hz] cannot be benchmarked (trajectory_node's range), or None."""
    upper = _upper('trajectory_node', 'rate')
    if not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= upper):
        return Refusal(f'set-point rate {rate_hz:g} Hz is outside trajectory_node rate [1, '
                       f'{upper:g}] Hz', BEYOND_BOUND)
    return None


def run_pipeline_bench(rate_hz: float = 1000.0, duration_s: float = 3.0,
                       multiprocess: bool = False, executor: str = 'events',
                       domain_id: Optional[int] = None, bin_dir: Optional[str] = None,
                       record: bool = False, rss_interval_s: float = 0.0,
                       bag_dir: Optional[str] = None, warmup_s: float = 1.0,
                       recorder_thread: bool = False, realtime=None,
                       recorder_process: bool = False, chain: str = 'direct',
                       floor: bool = False, floor_duration_s: Optional[float] = None,
                       identification: bool = False) -> dict:
    """Run the pipeline for duration_s [s] at rate_hz [Hz]; return its figures.

    executor: 'events' or 'single' (for the single process, and for the node processes).
    record: also run the recorder (bag in bag_dir, default a temporary directory, removed);
    in one process on the pipeline's executor (as wrist_bringup composes it) or, with
    recorder_thread, on an executor of its own in a thread (slower here: the two threads
    contend for the GIL and each executor has its own overhead) or, with recorder_process, as
    the recorder_node executable in a process of its own (on the CPUs the real-time set-up
    leaves free, if it pins the pipeline).
    rss_interval_s > 0: sample the RSS of the pipeline process(es) that often.
    realtime: runtime.realtime.RealtimeOptions for the one process (CPU affinity, busy polling,
    helper threads at SCHED_FIFO), as wrist_bringup's parameters of the same names set them.
    warmup_s: seconds of running before the measured window starts (start-up transients).
    chain: 'direct' (each step hands its output to the next in the process, bringup's
    default) or 'topics' (for the single process).
    floor: also run the bare 3-hop chain (floor_chain.py) before and after the pipeline,
    floor_duration_s each (default half of duration_s), of the pipeline's shape: in this
    process on the same executor and real-time set-up, or with multiprocess as four
    processes of their own; 'floor' holds both and the pipeline's ratios to the better.
    identification: also run identifier_node (for the single process), as wrist_bringup's
    `identification` does: a process of its own reading joint_states and applying accepted
    sets to dynamics_node; the window starts once it subscribes; 'identifier' holds its
    process CPU over the window.
    Returns the probe figures (`StampProbe.result`), 'cpu' per node, 'recorder' (its
    received/written counts), 'rss' (when sampled), 'mode', 'executor', 'machine', ...
    """
    import rclpy
    from rclpy.context import Context

    from ..runtime.spin import make_executor

    from ..runtime.realtime import RealtimeOptions, RealtimeSetup

    realtime = realtime or RealtimeOptions()
    if recorder_process and (multiprocess or recorder_thread):
        raise InputError('recorder_process is for the single process, without recorder_thread')
    if identification and multiprocess:
        raise InputError('identification is for the single process (wrist_bringup starts '
                         'identifier_node as a process of its own)')
    if multiprocess and realtime.active:
        raise InputError('the real-time options (--cpus, --busy-poll, --helper-priority) are '
                         'for the single process; node processes read $ORTHOWRIST_CPUS, ...')
    setup = RealtimeSetup(realtime)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain = bench_domain(domain_id)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    overrides = _node_overrides(rate_hz, duration_s + warmup_s + 2.0,
                                autostart=not multiprocess)
    with tempfile.TemporaryDirectory(prefix='orthowrist_bench_') as tmp:
        bags = bag_dir or tmp
        floors = []
        floor_s = duration_s / 2.0 if floor_duration_s is None else floor_duration_s
        try:
            if floor:
                floors.append(run_floor_processes(context, rate_hz, floor_s, executor, domain,
                                                  warmup_s) if multiprocess else
                              run_floor(context, rate_hz, floor_s, executor, setup,
                                        make_executor, warmup_s))
            if multiprocess:
                result = _run_multiprocess(context, rate_hz, duration_s, executor, domain,
                                           bin_dir, overrides, record, bags, rss_interval_s,
                                           warmup_s)
            else:
                separate = record and recorder_process
                result = _run_single(context, rate_hz, duration_s, executor, overrides,
                                     record and not separate, bags, rss_interval_s,
                                     warmup_s, make_executor, recorder_thread, setup,
                                     (domain, bin_dir) if separate else None, chain,
                                     identification)
            if floor:
                floors.append(run_floor_processes(context, rate_hz, floor_s, executor, domain,
                                                  warmup_s) if multiprocess else
                              run_floor(context, rate_hz, floor_s, executor, setup,
                                        make_executor, warmup_s))
        finally:
            rclpy.try_shutdown(context=context)
    if floors:
        result['floor'] = versus_floor(result, floors)
    result.update({'chain': None if multiprocess else chain,
                   'mode': 'multiprocess' if multiprocess else 'single process',
                   'executor': executor, 'rate_hz_requested': rate_hz,
                   'duration_s': duration_s, 'record': record, 'domain_id': domain,
                   'identification': bool(identification),
                   'recorder_thread': bool(record and recorder_thread and not multiprocess),
                   'recorder_process': bool(record and recorder_process),
                   'realtime': {'cpus': list(realtime.cpus), 'busy_poll': realtime.busy_poll,
                                'helper_priority': realtime.helper_priority,
                                'threads_pinned': setup.pinned,
                                'helper_threads_raised': setup.raised},
                   'machine': machine()})
    return result


def _build_suite(context, overrides: Dict[str, dict], record: bool, bags: str,
                 chain: str = 'direct', identification: bool = False,
                 chain_cpus: Sequence[int] = ()):
    """Build the pipeline as wrist_bringup composes it (bringup.Suite).

    Without the summary's subscriptions (the probe measures) and without visualization_node
    (not a step of the chain: the figures are the chain's); the recorder writes into `bags`;
    identification: with identifier_node (wrist_bringup's `identification`), off the CPUs
    the chain is pinned to (`chain_cpus`).
    """
    from rclpy.parameter import Parameter

    from ..bringup.wrist_bringup import Suite

    own = {name: [Parameter(k, value=v) for k, v in values.items()]
           for name, values in overrides.items()}
    own['recorder'] = [Parameter('output_dir', value=bags)]
    if identification:
        own.setdefault('wrist_bringup', []).append(Parameter('identification', value=True))
    return Suite(context, own, record=record, chain=chain, summary=False, visualization=False,
                 chain_cpus=chain_cpus)


class _Spinner:
    """An executor of its own spinning some nodes in a thread.

    Used for the recorder's nodes, so that its chunk compression and fsync do not run on the
    pipeline's thread.
    """

    def __init__(self, executor, nodes: Sequence) -> None:
        """Spin `nodes` on `executor` until stop()."""
        import threading
        self.executor = executor
        self.nodes = list(nodes)
        for node in self.nodes:
            executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='recorder', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def stop(self) -> None:
        """Stop spinning and release the nodes."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        for node in self.nodes:
            self.executor.remove_node(node)
        self.executor.shutdown(timeout_sec=0.5)


def _run_single(context, rate_hz, duration_s, executor, overrides, record, bags,
                rss_interval_s, warmup_s, make_executor, recorder_thread, setup,
                recorder_process=None, chain='direct', identification=False) -> dict:
    # recorder_process: (domain, bin_dir) to run recorder_node as its own process.
    procs: List[subprocess.Popen] = []
    if recorder_process is not None:
        domain, bin_dir = recorder_process
        others = sorted(os.sched_getaffinity(0) - set(setup.options.cpus))
        env = {'ORTHOWRIST_CPUS': ','.join(map(str, others))} if setup.options.cpus and \
            others else {}
        procs = start_processes(domain, {'recorder_node': {'output_dir': bags}}, bin_dir,
                                ('recorder_node',), executor, env)
    setup.start(time.monotonic())  # before the nodes: their threads inherit the affinity
    probe = make_probe(rate_hz, context)
    try:
        if procs:
            # The recorder process up (in the graph) before the set-points start.
            waiter = make_executor(context, executor)
            waiter.add_node(probe)
            spin_for(waiter, 30.0, lambda: 'recorder' in probe.get_node_names())
            waiter.remove_node(probe)
            waiter.shutdown(timeout_sec=0.5)
            if 'recorder' not in probe.get_node_names():
                raise RuntimeError('the recorder process did not come up: ' + tails(procs))
        suite = _build_suite(context, overrides, record, bags, chain, identification,
                             setup.options.cpus)
        if suite.identifier is not None:
            _wait_for_identifier(context, executor, make_executor, probe, suite)
    except BaseException:
        setup.stop()
        stop_processes(procs)
        raise
    nodes = suite.nodes
    recorder = suite.recorder
    cpu = CallbackCpu(nodes, suite.links)
    ex = make_executor(context, executor)
    spinner = None
    pipeline = [probe] + nodes
    if recorder is not None and recorder_thread:
        pipeline.remove(recorder)
        spinner = _Spinner(make_executor(context, executor), [recorder])
    for node in pipeline:
        ex.add_node(node)
    rss = RssSampler({'pipeline': os.getpid()}, rss_interval_s) if rss_interval_s else None
    recorder_report = None
    try:
        spin_for(ex, warmup_s, poll=cpu.rewrap, setup=setup)
        if procs:
            # The window starts once the recorder process subscribes to every pipeline topic.
            def recording() -> bool:
                topics = {name.lstrip('/') for name, _ in
                          probe.get_subscriber_names_and_types_by_node('recorder', '/')}
                return topics >= set(TOPICS)
            spin_for(ex, 10.0, until=recording, setup=setup)
        settle(ex, probe, setup)  # as spin_nodes does in the executables; not counted
        cpu.rewrap()
        cpu.reset()
        probe.start_window()
        wall0, proc0, thread0 = time.monotonic(), time.process_time(), time.thread_time()
        ident0 = None if suite.identifier is None else process_cpu_s(suite.identifier.pid)
        next_rewrap = [time.monotonic() + 1.0]

        def poll():
            if rss is not None:
                rss.poll()
            if record and time.monotonic() > next_rewrap[0]:
                next_rewrap[0] += 1.0
                cpu.rewrap()
        spin_for(ex, duration_s, poll=poll, setup=setup)
        wall = time.monotonic() - wall0
        proc = time.process_time() - proc0
        thread = time.thread_time() - thread0
        if ident0 is not None:
            # A process of its own: its whole CPU over the window, and whether it lived on.
            alive = suite.identifier.poll() is None
            ident_s = process_cpu_s(suite.identifier.pid) - ident0 if alive else math.nan
        callbacks = {k: v * 1e-9 for k, v in cpu.cpu_ns.items()}
        calls = dict(cpu.calls)
        # Count no later set-point, then let the chain deliver what is in flight.
        probe.stop_window()
        spin_for(ex, 0.5)
        result = probe.result()
        per_node = {name: {'cpu_s': s, 'cpu_percent': 100.0 * s / wall,
                           'us_per_call': (1e6 * s / calls[name] if calls[name] else 0.0),
                           'calls': calls[name], 'timed_calls': cpu.timed[name],
                           'max_call_ms': cpu.max_ns[name] * 1e-6,
                           'whole_us_per_call': cpu.whole_us_per_call(name),
                           'whole_calls': cpu.whole[name]}
                    for name, s in callbacks.items()}
        probe_s = probe.cpu_ns * 1e-9
        per_node['bench_probe'] = {'cpu_s': probe_s, 'cpu_percent': 100.0 * probe_s / wall}
        in_main = sum(s for name, s in callbacks.items()
                      if not (spinner is not None and name == 'recorder'))
        rest_main = thread - in_main - probe_s
        result['cpu'] = {
            'wall_s': wall, 'process_cpu_s': proc, 'process_cpu_percent': 100.0 * proc / wall,
            'main_thread_cpu_percent': 100.0 * thread / wall,
            'nodes': per_node,
            'executor_overhead_percent': 100.0 * rest_main / wall,
            'other_threads_percent': 100.0 * (proc - thread) / wall}
        if ident0 is not None:
            result['identifier'] = {'cpu_s': ident_s, 'cpu_percent': 100.0 * ident_s / wall,
                                    'alive': alive}
        if rss is not None:
            result['rss'] = rss.result(warmup_s=60.0 if duration_s >= 300 else 0.0)
        if not record and not procs:
            result['cpu_without_readers'] = _cpu_without_readers(
                ex, probe, cpu, min(5.0, max(1.0, 0.25 * duration_s)), setup)
    finally:
        if spinner is not None:
            spinner.stop()
        if recorder is not None:
            recorder_report = recorder.close()
        for node in pipeline:
            ex.remove_node(node)
        suite.recorder = None  # closed above
        suite.destroy()
        probe.destroy_node()
        ex.shutdown(timeout_sec=0.5)
        setup.stop()
        if procs:
            recorder_report = last_json(stop_processes(procs).get('recorder_node', ''))
    if recorder_report is not None:
        result['recorder'] = recorder_figures(recorder_report)
    return result


def _wait_for_identifier(context, executor, make_executor, probe, suite,
                         timeout_s: float = 30.0) -> None:
    # identifier_node's process up and subscribed to joint_states before the chain starts
    # (its start-up, the imports, is not the chain's to pay in the window); bounded.
    waiter = make_executor(context, executor)
    waiter.add_node(probe)

    def subscribed() -> bool:
        if suite.identifier.poll() is not None:
            return True  # it ended: said below
        names = probe.get_node_names_and_namespaces()
        if not any(n == 'identifier_node' for n, _ in names):
            return False
        topics = {t.lstrip('/') for t, _ in probe.get_subscriber_names_and_types_by_node(
            'identifier_node', '/')}
        return 'joint_states' in topics
    try:
        spin_for(waiter, timeout_s, subscribed)
    finally:
        waiter.remove_node(probe)
        waiter.shutdown(timeout_sec=0.5)
    if suite.identifier.poll() is not None or not subscribed():
        suite.destroy()
        raise RuntimeError('identifier_node did not come up (subscribed to joint_states) '
                           f'within {timeout_s:g} s')


def _cpu_without_readers(ex, probe, cpu: CallbackCpu, seconds: float, setup) -> dict:
    """Measure the pipeline's CPU with no reader of its topics (the probe's destroyed).

    The probe's four readers cost the process a take and a dispatch each per cycle besides
    their callbacks; with them gone the process runs the chain alone (its publications then
    have no reader in the process, as in wrist_bringup without recorder or visualization).
    """
    for sub in list(probe.subscriptions):
        probe.destroy_subscription(sub)
    spin_for(ex, 0.5, setup=setup)
    cpu.reset()
    wall0, proc0, thread0 = time.monotonic(), time.process_time(), time.thread_time()
    spin_for(ex, seconds, setup=setup)
    wall = time.monotonic() - wall0
    proc = time.process_time() - proc0
    thread = time.thread_time() - thread0
    steps = {name: cpu.us_per_call(name) for name in cpu.calls}
    return {'wall_s': wall, 'process_cpu_percent': 100.0 * proc / wall,
            'main_thread_cpu_percent': 100.0 * thread / wall, 'us_per_call': steps,
            'cycle_us': sum(steps.get(n, 0.0) for n in STEPS),
            'tick_whole_us': cpu.whole_us_per_call('trajectory_node')}


def _run_multiprocess(context, rate_hz, duration_s, executor, domain, bin_dir, overrides,
                      record, bags, rss_interval_s, warmup_s) -> dict:
    from std_srvs.srv import Trigger

    from ..runtime.spin import make_executor

    probe = make_probe(rate_hz, context)
    ex = make_executor(context, executor)
    ex.add_node(probe)
    exes = NODE_EXECUTABLES + (('recorder_node',) if record else ())
    extra = {'recorder_node': {'output_dir': bags}} if record else {}
    procs = start_processes(domain, {**overrides, **extra}, bin_dir, exes, executor)
    recorder_report = None
    try:
        client = probe.create_client(Trigger, '/trajectory_node/start')
        # Everything discovered: the probe sees every node's output, start then.
        spin_for(ex, 30.0, lambda: client.service_is_ready() and all(
            probe.count_publishers(t) > 0 for t in TOPICS)
            and probe.count_subscribers('torque_commands') > 1)
        if not client.service_is_ready():
            raise RuntimeError('node processes did not come up: ' + tails(procs))
        future = client.call_async(Trigger.Request())
        spin_for(ex, 10.0, future.done)
        if not (future.done() and future.result().success):
            raise RuntimeError(f'trajectory start failed: {future.result()}')
        spin_for(ex, warmup_s)
        probe.start_window()
        pids = {exe: p.pid for exe, p in zip(exes, procs)}
        cpu0 = {exe: process_cpu_s(pid) for exe, pid in pids.items()}
        probe0 = time.process_time()
        wall0 = time.monotonic()
        rss = RssSampler(pids, rss_interval_s) if rss_interval_s else None
        spin_for(ex, duration_s, poll=rss.poll if rss is not None else None)
        wall = time.monotonic() - wall0
        cpu = {exe: process_cpu_s(pid) - cpu0[exe] for exe, pid in pids.items()}
        probe_s = time.process_time() - probe0
        probe.stop_window()
        spin_for(ex, 0.5)
        result = probe.result()
        nodes = {exe: {'cpu_s': s, 'cpu_percent': 100.0 * s / wall} for exe, s in cpu.items()}
        nodes['bench_probe (process)'] = {'cpu_s': probe_s,
                                          'cpu_percent': 100.0 * probe_s / wall}
        result['cpu'] = {'wall_s': wall, 'nodes': nodes,
                         'pipeline_cpu_percent': 100.0 * sum(cpu.values()) / wall}
        if rss is not None:
            result['rss'] = rss.result(warmup_s=60.0 if duration_s >= 300 else 0.0)
    finally:
        outputs = stop_processes(procs)
        probe.destroy_node()
    if record:
        recorder_report = last_json(outputs.get('recorder_node', ''))
        if recorder_report is not None:
            result['recorder'] = recorder_figures(recorder_report)
    return result


def max_sustained_rate(rates: Sequence[float], duration_s: float, executor: str = 'events',
                       multiprocess: bool = False, late_percent: float = 0.1,
                       rate_tolerance: float = 0.01, domain_id: Optional[int] = None,
                       log: Optional[Callable[[str], None]] = None, realtime=None) -> dict:
    """Run each rate (ascending) and return the highest one sustained.

    Sustained means: every topic within rate_tolerance of the rate, late or missed cycles
    <= late_percent %, nothing lost and set-point -> torque command p99 under one period;
    'highest_p99_under_period_hz' is the highest rate that meets all but the late share.
    """
    runs = []
    best = best_p99 = None
    for rate in sorted(rates):
        r = run_pipeline_bench(rate, duration_s, multiprocess, executor, domain_id=domain_id,
                               realtime=realtime)
        ok, why = sustained(r, late_percent, rate_tolerance)
        # The rate held, nothing lost and p99 under a period, late cycles not counted.
        held = sustained(r, 100.0, rate_tolerance)[0]
        runs.append({'rate_hz': rate, 'sustained': ok, 'why_not': why,
                     'p99_under_period': held,
                     'rate_hz_by_topic': r['rate_hz'], 'arrival_rate_hz': r['arrival_rate_hz'],
                     'cycles': r['cycles'], 'latency_ms': r['latency_ms'],
                     'lost_total': r['lost_total'],
                     'process_cpu_percent': r['cpu'].get('process_cpu_percent',
                                                         r['cpu'].get('pipeline_cpu_percent'))})
        if log is not None:
            log(f'{rate:g} Hz: {"sustained" if ok else "NOT sustained: " + why}')
        if ok:
            best = rate
        if held:
            best_p99 = rate
    return {'highest_sustained_hz': best, 'highest_p99_under_period_hz': best_p99,
            'runs': runs, 'executor': executor,
            'multiprocess': multiprocess, 'duration_s': duration_s,
            'realtime': r['realtime'] if runs else None, 'machine': machine()}


def main() -> int:
    """Print the single and multi-process measurements (events executor) as JSON."""
    import json

    from ..runtime.process_exit import release_at_exit
    release_at_exit()
    results = [run_pipeline_bench(1000.0, 3.0, mp, 'events') for mp in (False, True)]
    print(json.dumps(results, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
