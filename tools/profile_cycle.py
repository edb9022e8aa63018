r"""Profile the chained cycle (trajectory tick -> ik -> dynamics -> motor) in one process.

Builds the pipeline as the bench does (bench.pipeline._build_suite, direct chain, Traj II at
1 kHz), spins it for the given seconds and profiles the trajectory tick callbacks only (each
runs the whole chained cycle); prints the thread CPU per tick and the top functions by
cumulative and own time. Run it on its own domain:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=61 \
        .venv/bin/python tools/profile_cycle.py 10 [--prof]
"""

import cProfile
import pstats
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context

from orthowrist_ros.bench.pipeline import _build_suite, _node_overrides
from orthowrist_ros.runtime.spin import make_executor


def main(argv) -> None:
    """Spin the chain for argv[0] s (default 10); profile with --prof."""
    seconds = float(argv[0]) if argv and not argv[0].startswith('-') else 10.0
    profile = cProfile.Profile() if '--prof' in argv else None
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
        profile.dump_stats("/tmp/cycle.prof")
        stats = pstats.Stats(profile)
        stats.sort_stats('tottime').print_stats(35)
        stats.sort_stats('cumulative').print_stats(40)


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(sys.argv[1:])
