r"""CPU per refused message on the control path (issue 12: a flood of bad input).

A node that refuses a message counts it and logs it, throttled to once a second. This measures
the thread CPU of one refused message, called straight into the callbacks (no spinning), for:
ik_node given set-points outside the workspace, dynamics_node given non-finite joint commands,
and motor_node given commands while its safe stop is latched. Each case runs `n` messages
(default 2000) in a private rclpy Context. Then the CPU of one line a node logs (each logged,
to the console and /rosout), through rclpy's logger and through the nodes' FastLogger
(fast_log.py), n / 10 lines each. Run it on its own domain:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=62 \
        .venv/bin/python tools/profile_refusals.py [n]
"""

import math
import os
import sys
import time

import rclpy
from rclpy.context import Context

from orthowrist_ros.wire.codec import joint_command_bytes, setpoint_bytes, torque_command_bytes
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.nodes.motor_node import MotorNode


def _per_message(callback, messages) -> float:
    clock = time.thread_time_ns
    start = clock()
    for data in messages:
        callback(data)
    return (clock() - start) / len(messages) * 1e-3


def main(argv) -> None:
    """Print the CPU [us] per refused message of each case."""
    n = int(argv[0]) if argv else 2000
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '62')))
    try:
        ik = IkNode(context=context)
        now = ik.get_clock().now().nanoseconds
        v = (math.sin(1.5), 0.0, math.cos(1.5))  # 86 deg of tilt: outside the workspace
        quat = (0.0, math.sin(0.75), 0.0, math.cos(0.75))
        data = [setpoint_bytes(now + i * 1_000_000, quat, (0.0,) * 3, (0.0,) * 3, v, 0.1)
                for i in range(n)]
        print(f'ik_node, set-point outside the workspace: '
              f'{_per_message(ik.tool_setpoint_callback, data):.1f} us per message')
        assert ik.published == 0
        ik.destroy_node()

        dyn = DynamicsNode(context=context)
        now = dyn.get_clock().now().nanoseconds
        nan = (math.nan,) * 4
        data = [joint_command_bytes(divmod(now + i * 1_000_000, 1_000_000_000), nan, nan, nan)
                for i in range(n)]
        print(f'dynamics_node, non-finite joint command: '
              f'{_per_message(dyn.joint_commands_callback, data):.1f} us per message')
        dyn.destroy_node()

        motor = MotorNode(context=context)
        assert motor.trigger_configure() is not None
        motor.trigger_activate()
        motor.trip('profile_refusals: latched on purpose')
        now = motor.get_clock().now().nanoseconds
        data = [torque_command_bytes(divmod(now + i * 1_000_000, 1_000_000_000), (0.0, 0.0),
                                     (0.0, 0.0), (0.0, 0.0)) for i in range(n)]
        print(f'motor_node, command while the safe stop is latched: '
              f'{_per_message(motor.torque_commands_callback, data):.1f} us per message')
        motor.destroy_node()

        node = IkNode(context=context)
        lines = max(1, n // 10)
        rclpy_logger = node.get_logger()
        print(f'a logged line, rclpy logger: '
              f'{_per_message(rclpy_logger.info, ["profile line"] * lines):.1f} us per line')
        print(f'a logged line, FastLogger: '
              f'{_per_message(node.log.info, ["profile line"] * lines):.1f} us per line')
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(sys.argv[1:])
