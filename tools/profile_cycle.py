r"""Profile the chained cycle (trajectory tick -> ik -> dynamics -> motor) in one process.

Builds the pipeline as the bench does (bench.pipeline._build_suite, direct chain, Traj II at
1 kHz), spins it for the given seconds and profiles the trajectory tick callbacks only (each
runs the whole chained cycle); prints the thread CPU per tick, its percentiles and, with
--prof, the top functions by cumulative and own time (the profile also in /tmp/cycle.prof).
With --slack it times each job of the chain's slack (runtime/cycle_slack.py) and each
collection by kind instead: count, wall time (mean, p99, max) and thread CPU of a call, what
a slot costs the next tick. Run it on its own domain:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=61 \
        .venv/bin/python tools/profile_cycle.py 10 [--prof | --slack]
"""

import collections
import cProfile
import pstats
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context

from orthowrist_ros.bench.pipeline import _build_suite, _node_overrides
from orthowrist_ros.runtime import cycle_slack
from orthowrist_ros.runtime.spin import make_executor

SLACK = collections.defaultdict(list)  # kind of slack job: [(wall ns, thread CPU ns)]


def _timed(call):
    def timed_call(job, on_fault):
        wall, cpu = time.perf_counter_ns(), time.thread_time_ns()
        call(job, on_fault)
        SLACK[getattr(job, '__qualname__', repr(job))].append(
            (time.perf_counter_ns() - wall, time.thread_time_ns() - cpu))
    return staticmethod(timed_call)


def _timed_collect(collect):
    def timed_collect(self, factor):
        wall, done = time.perf_counter_ns(), sum(self.collections)
        collect(self, factor)
        if sum(self.collections) != done:
            SLACK['gc'].append((time.perf_counter_ns() - wall, 0))
    return timed_collect


def _print_slack() -> None:
    for name, calls in sorted(SLACK.items(), key=lambda kv: -sum(w for w, _ in kv[1])):
        wall = sorted(w for w, _ in calls)
        print(f'{name[:60]:60s} n {len(calls):5d}  wall mean {sum(wall) / len(wall) / 1e3:6.0f}'
              f' p99 {wall[int(0.99 * (len(wall) - 1))] / 1e3:6.0f} max {wall[-1] / 1e3:6.0f} us'
              f'  CPU mean {sum(c for _, c in calls) / len(calls) / 1e3:6.0f} us')


def main(argv) -> None:
    """Spin the chain for argv[0] s (default 10); --prof profiles it, --slack times the slack."""
    seconds = float(argv[0]) if argv and not argv[0].startswith('-') else 10.0
    profile = cProfile.Profile() if '--prof' in argv else None
    if '--slack' in argv:
        cycle_slack.CycleSlack._call = _timed(cycle_slack.CycleSlack._call)
        cycle_slack.CycleSlack._collect_if_due = _timed_collect(
            cycle_slack.CycleSlack._collect_if_due)
    context = Context()
    rclpy.init(context=context)
    try:
        with tempfile.TemporaryDirectory() as bags:
            suite = _build_suite(context, _node_overrides(1000.0, seconds + 5.0, True), False,
                                 bags)
            traj = suite.nodes[0] if suite.nodes[0].get_name() == 'trajectory_node' else next(
                n for n in suite.nodes if n.get_name() == 'trajectory_node')
            timer = traj._timer
            inner = timer.callback
            totals = [0, 0]
            samples = []

            def timed():
                if profile is not None:
                    profile.enable()
                start = time.thread_time_ns()
                inner()
                spent = time.thread_time_ns() - start
                totals[0] += spent
                samples.append(spent)
                totals[1] += 1
                if profile is not None:
                    profile.disable()
            ex = make_executor(context, 'events')
            for node in suite.nodes:
                ex.add_node(node)
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            timer.callback = timed
            SLACK.clear()
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            timer.callback = inner
            print(f'{totals[1]} ticks, {totals[0] / max(1, totals[1]) * 1e-3:.1f} us thread CPU '
                  'a tick (the whole chained cycle)')
            if samples:
                samples.sort()
                share = [samples[int(q * (len(samples) - 1))] * 1e-3 for q in (0.1, 0.25, 0.5)]
                print('p10 / p25 / p50 of a tick: %.1f / %.1f / %.1f us' % tuple(share))
            suite.destroy()
    finally:
        rclpy.shutdown(context=context)
    if profile is not None:
        profile.dump_stats('/tmp/cycle.prof')
        stats = pstats.Stats(profile)
        stats.sort_stats('tottime').print_stats(35)
        stats.sort_stats('cumulative').print_stats(40)
    _print_slack()


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(sys.argv[1:])
