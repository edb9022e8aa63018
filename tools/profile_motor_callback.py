r"""CPU per MotorNode.torque_commands_callback over Traj II, without spinning (issue 12).

Each run builds a fresh motor_node (defaults) in a private rclpy Context and calls its
callback with the serialized Traj II commands (codec.torque_command_bytes) stamped on its
clock, at most 90 ms ahead of it (the stamp window allows 100 ms); the thread CPU of the
calls only, per command, then min and median over the runs. `--prof` profiles the last run.
Run it on its own domain:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=61 \
        .venv/bin/python tools/profile_motor_callback.py 5 [--prof]
"""

import cProfile
import os
import pstats
import statistics
import sys
import time

import rclpy
from rclpy.context import Context

from orthowrist_ros.bench.plant import _commands
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.wire.codec import torque_command_bytes
from orthowrist_ros.nodes.motor_node import MotorNode

LEAD_NS = 90_000_000  # how far ahead of the node clock a command is sent


def _run(context, commands, profile=None) -> float:
    motor = MotorNode(context=context)
    try:
        assert motor.trigger_configure() is not None
        motor.trigger_activate()
        callback, clock = motor.torque_commands_callback, time.thread_time_ns
        t0 = motor.get_clock().now().nanoseconds + 2_000_000
        data = []
        for t, q, qd, tau in commands:
            ns = t0 + int(round(t * 1e9))
            data.append((ns, torque_command_bytes(divmod(ns, 1_000_000_000), q, qd, tau)))
        total = 0
        for ns, message in data:
            while motor.get_clock().now().nanoseconds < ns - LEAD_NS:
                time.sleep(0.05)
            if profile is not None:
                profile.enable()
            start = clock()
            callback(message)
            total += clock() - start
            if profile is not None:
                profile.disable()
        assert motor.received == len(data), (motor.received, len(data))
        return total / len(data) * 1e-3
    finally:
        motor.destroy_node()


def main(argv) -> None:
    """Print the callback's CPU per command of each run, then min and median."""
    runs = int(argv[0]) if argv and argv[0].isdigit() else 5
    profile = cProfile.Profile() if '--prof' in argv else None
    params = default_parameters()
    commands = _commands(WristModel.from_parameters(params), None, params.tool_length)
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '61')))
    try:
        per = []
        for r in range(runs):
            per.append(_run(context, commands, profile if r == runs - 1 else None))
            print(f'run {r}: {per[-1]:.1f} us per command', flush=True)
        print(f'callback CPU per command: min {min(per):.1f} us, median '
              f'{statistics.median(per):.1f} us')
        if profile is not None:
            pstats.Stats(profile).sort_stats('tottime').print_stats(30)
    finally:
        rclpy.shutdown(context=context)


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(sys.argv[1:])
