r"""What a wrist set costs the one-process suite's executor, callback by callback (issue 22).

Builds wrist_bringup's suite (direct chain, visualization_node, Traj II running) in this
process, then applies `N` inertial sets to dynamics_node through its
set_parameters_atomically service, as identifier_node's gate does, 1.5 s apart; every
callback of the suite's nodes is timed (wall clock) and those over 0.1 ms after the first
set are printed by node and entity, one value per call [ms]: the service, the peers'
/parameter_events (their follow: validation and rebuild), ModelSwap's installs. Run it on
its own domain and CPU:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=62 \
        taskset -c 1 .venv/bin/python tools/profile_model_set.py 5
"""

import sys
import time

import rclpy
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.context import Context
from rclpy.parameter import Parameter

from orthowrist_ros.bringup.wrist_bringup import Suite
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.nodes.identifier_node import inertial_parameters
from orthowrist_ros.runtime.spin import make_executor

LONG_NS = 100_000  # calls longer than this are listed


def main(argv) -> int:
    """Build the suite, apply the sets, print the long callbacks."""
    sets = int(argv[0]) if argv else 5
    context = Context()
    rclpy.init(context=context)
    over = {'trajectory_node': [Parameter('trajectory', value='two'),
                                Parameter('revolutions', value=100.0),
                                Parameter('autostart', value=True)]}
    suite = Suite(context, over, record=False, chain='direct', summary=False,
                  visualization=True)
    setter = rclpy.create_node('model_set_probe', context=context)
    client = setter.create_client(SetParametersAtomically,
                                  '/dynamics_node/set_parameters_atomically')
    executor = make_executor(context, 'events')
    for node in suite.nodes + [setter]:
        executor.add_node(node)
    calls = []
    window = [False]

    def timed(node, entity, callback):
        def call(*args):
            start = time.perf_counter_ns()
            try:
                return callback(*args)
            finally:
                spent = time.perf_counter_ns() - start
                if window[0] and spent > LONG_NS:
                    calls.append((node, entity, getattr(callback, '__name__', '?'), spent))
        return call
    for node in suite.nodes:
        name = node.get_name()
        for e in list(node.subscriptions):
            e.callback = timed(name, 'sub ' + e.topic_name, e.callback)
        for e in list(node.services):
            e.callback = timed(name, 'srv ' + e.srv_name, e.callback)
        for e in list(node.timers):
            e.callback = timed(name, 'timer', e.callback)

    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    try:
        spin(3.0)
        base = default_parameters()
        window[0] = True
        for k in range(sets):
            scale = 1.0 + 0.01 * (k + 1)
            params = [Parameter(p.name, value=(p.value * scale if p.name.endswith('mass')
                                               else p.value))
                      for p in inertial_parameters(base)]
            client.call_async(SetParametersAtomically.Request(
                parameters=[p.to_parameter_msg() for p in params]))
            spin(1.5)
    finally:
        suite.destroy()
        setter.destroy_node()
        executor.shutdown(timeout_sec=0.5)
        rclpy.try_shutdown(context=context)
    by = {}
    for node, entity, name, spent in calls:
        by.setdefault((node, entity, name), []).append(round(spent * 1e-6, 2))
    for key, values in sorted(by.items(), key=lambda kv: -max(kv[1])):
        if 'timer_callback' in key[2] and key[0] == 'trajectory_node':
            continue  # the chain's own cycle (its tick), not a set's
        print(key, values)
    return 0


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
