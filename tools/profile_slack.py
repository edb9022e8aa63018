r"""Time each job of the direct chain's slack (runtime/cycle_slack.py) and each collection.

Builds the pipeline as the bench does (bench.pipeline._build_suite, direct chain, Traj II at
1 kHz), spins it for the given seconds and prints, per kind of job, the count and the wall
time (mean, p99, max) and thread CPU of a call: what a slot costs the next tick. Run it on its
own domain:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=61 \
        .venv/bin/python tools/profile_slack.py 10
"""

import collections
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context

from orthowrist_ros.bench.pipeline import _build_suite, _node_overrides
from orthowrist_ros.runtime import cycle_slack
from orthowrist_ros.runtime.spin import make_executor

STATS = collections.defaultdict(list)  # kind: [(wall ns, thread CPU ns)]


def _timed(call):
    def timed_call(job, on_fault):
        wall, cpu = time.perf_counter_ns(), time.thread_time_ns()
        call(job, on_fault)
        STATS[getattr(job, '__qualname__', repr(job))].append(
            (time.perf_counter_ns() - wall, time.thread_time_ns() - cpu))
    return staticmethod(timed_call)


def _timed_collect(collect):
    def timed_collect(self, factor):
        wall, done = time.perf_counter_ns(), sum(self.collections)
        collect(self, factor)
        if sum(self.collections) != done:
            STATS['gc'].append((time.perf_counter_ns() - wall, 0))
    return timed_collect


def _spin(ex, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)


def main(argv) -> None:
    """Spin the chain for argv[0] s (default 10) and print the slack's jobs."""
    seconds = float(argv[0]) if argv else 10.0
    cycle_slack.CycleSlack._call = _timed(cycle_slack.CycleSlack._call)
    cycle_slack.CycleSlack._collect_if_due = _timed_collect(
        cycle_slack.CycleSlack._collect_if_due)
    context = Context()
    rclpy.init(context=context)
    try:
        with tempfile.TemporaryDirectory() as bags:
            suite = _build_suite(context, _node_overrides(1000.0, seconds + 5.0, True), False,
                                 bags)
            ex = make_executor(context, 'events')
            for node in suite.nodes:
                ex.add_node(node)
            _spin(ex, 2.0)
            STATS.clear()
            _spin(ex, seconds)
            suite.destroy()
    finally:
        rclpy.shutdown(context=context)
    for name, calls in sorted(STATS.items(), key=lambda kv: -sum(w for w, _ in kv[1])):
        wall = sorted(w for w, _ in calls)
        print(f'{name[:60]:60s} n {len(calls):5d}  wall mean {sum(wall) / len(wall) / 1e3:6.0f}'
              f' p99 {wall[int(0.99 * (len(wall) - 1))] / 1e3:6.0f} max {wall[-1] / 1e3:6.0f} us'
              f'  CPU mean {sum(c for _, c in calls) / len(calls) / 1e3:6.0f} us')


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(sys.argv[1:])
