r"""CPU per step of the chained 1 kHz cycle, without DDS readers or an executor (issue 12).

Builds the four steps as wrist_bringup composes them in one process (bringup.Suite, chain
direct, Traj II of the bench) in a private rclpy Context and calls trajectory_node's timer
callback once per period, paced by sleeping to the next period as the executor would; the
bench's CallbackCpu accounts each step's own thread CPU (a random eighth of the ticks timed).
Without the probe's subscriptions the publishers have no reader: the figures are the steps'
work, not the transport's.
`--prof` profiles the run instead (cProfile, by own time). Run it on its own domain:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=63 \
        .venv/bin/python tools/profile_chain.py [seconds] [--prof]
"""

import cProfile
import os
import pstats
import sys
import time

import rclpy
from rclpy.context import Context

from orthowrist_ros.bench.pipeline import _build_suite, _node_overrides, CallbackCpu


def main(argv) -> None:
    """Print the own CPU per call [us] of each step over the run."""
    seconds = float(argv[0]) if argv and not argv[0].startswith('-') else 5.0
    profile = cProfile.Profile() if '--prof' in argv else None
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '63')))
    try:
        suite = _build_suite(context, _node_overrides(1000.0, seconds + 2.0, True), False,
                             '/tmp', 'direct')
        nodes = [suite.trajectory, suite.ik, suite.dynamics, suite.motor]
        cpu = CallbackCpu(nodes, suite.links)
        tick = next(t.callback for t in suite.trajectory.timers
                    if getattr(t.callback, '__name__', '') == 'timed'
                    and t.timer_period_ns == 1_000_000)
        period, next_t = 1e-3, time.monotonic()
        end = next_t + seconds
        warm = next_t + 0.5
        reset = False
        while True:
            now = time.monotonic()
            if now >= end:
                break
            if not reset and now >= warm:
                cpu.reset()
                reset = True
                if profile is not None:
                    profile.enable()
            tick()
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
        if profile is not None:
            profile.disable()
            pstats.Stats(profile).sort_stats('tottime').print_stats(40)
        for name, calls in cpu.calls.items():
            print(f'{name:16s} {cpu.us_per_call(name):6.1f} us per call ({calls} calls, '
                  f'{cpu.timed[name]} timed)')
        traj_calls = cpu.calls['trajectory_node']
        print(f"the tick timed whole: {cpu.whole_us_per_call('trajectory_node'):.1f} us "
              f"({cpu.whole['trajectory_node']} ticks)")
        print(f'chained cycle: {sum(cpu.cpu_ns.values()) / max(traj_calls, 1) * 1e-3:.1f} us '
              f'of CPU per tick')
        suite.destroy()
    finally:
        rclpy.shutdown(context=context)


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(sys.argv[1:])
