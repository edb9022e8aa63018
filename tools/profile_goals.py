r"""CPU per tool_direction_goal in trajectory_node's callback: a flood of goals (issue 12).

Calls TrajectoryNode.tool_direction_goal_callback straight (no spinning) with `n` valid goals
(default 200) in a private rclpy Context, and times each call alone (thread CPU), for:
goals that each fail their pre-flight (moves beyond the drives: the node stays idle), goals
from holding (the node is put back to holding between the timed calls), goals while a move
runs, and a burst of goals back to back. Beside each, what the ticks do with the newest goal:
taking it (TrajectoryNode.plan_pending_goal), then each step of its planning (plan_step, one
a tick), each timed alone. Run it on its own domain:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=72 \
        .venv/bin/python tools/profile_goals.py [n]
"""

import math
import os
import statistics
import sys
import time

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.context import Context
from rclpy.parameter import Parameter

from orthowrist_ros.nodes.trajectory_node import TrajectoryNode


def _goals(n: int):
    out = []
    for i in range(n):
        msg = Vector3Stamped()
        msg.header.frame_id = 'wrist_base'
        tilt, azimuth = 0.2 + 0.4 * (i % 7) / 7.0, 0.9 * i
        msg.vector.x, msg.vector.y = math.sin(tilt) * math.cos(azimuth), math.sin(
            tilt) * math.sin(azimuth)
        msg.vector.z = -math.cos(tilt)
        out.append(msg)
    return out


def _timed(call) -> int:
    clock = time.thread_time_ns
    start = clock()
    call()
    return clock() - start


def _case(context, overrides, goals, before=None, after=None):
    """Median and max thread CPU [us] of the callback per goal, and of the planning step."""
    node = TrajectoryNode(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])
    # No throttled log lines in the figures' way (each refusal is counted, one line a second).
    node.log_throttle.clock_ns = lambda: 0
    try:
        per_goal, per_take, per_step, worst, whole = [], [], [], [], []
        for i, msg in enumerate(goals):
            if before is not None:
                before(node)
            per_goal.append(_timed(lambda: node.tool_direction_goal_callback(msg)))
            now = node.clock_ns() + (i + 1) * 10 ** 10
            per_take.append(_timed(lambda: node.plan_pending_goal(now)))
            # The ticks' planning steps of the goal taken, each timed alone.
            steps = [per_take[-1]]
            while node.planning:
                steps.append(_timed(node.plan_step))
            per_step.extend(steps[1:])
            worst.append(max(steps))
            whole.append(sum(steps))
            if after is not None:
                after(node)
        text = (f'callback median {statistics.median(per_goal) * 1e-3:.1f} us, '
                f'max {max(per_goal) * 1e-3:.1f} us; taking it (a tick) median '
                f'{statistics.median(per_take) * 1e-3:.1f} us')
        if per_step:
            text += (f'; planning {len(per_step) / len(goals):.1f} steps a goal, a step median '
                     f'{statistics.median(per_step) * 1e-3:.0f} us, the worst step of a goal '
                     f'median {statistics.median(worst) * 1e-3:.0f} us, max '
                     f'{max(worst) * 1e-3:.0f} us; a whole plan median '
                     f'{statistics.median(whole) * 1e-3:.0f} us')
        return text
    finally:
        node.destroy_node()


def _to_holding(node) -> None:
    node.stream.hold(node.stream.current_direction())


def main(argv) -> None:
    """Print the CPU per goal of each case."""
    n = int(argv[0]) if argv else 200
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '72')))
    try:
        goals = _goals(n)
        fast = {'trajectory': 'none', 'move_velocity': 100.0, 'move_acceleration': 1.0e5,
                'move_jerk': 1.0e7}
        print('goals refused by the pre-flight (idle): ' + _case(context, fast, goals))
        print('goals from holding: ' + _case(context, {'trajectory': 'none'}, goals,
                                             before=_to_holding))
        print('goals while moving: ' + _case(context, {'trajectory': 'two'}, goals,
                                             before=lambda node: node.start()
                                             if node.state != 'moving' else None))
        node = TrajectoryNode(context=context, parameter_overrides=[
            Parameter('trajectory', value='none')])
        try:
            # Back to back, no tick between: what a burst the executor hands over costs.
            callback = node.tool_direction_goal_callback
            total = _timed(lambda: [callback(msg) for msg in goals])
            print(f'a burst of {n} goals from idle, no tick between: '
                  f'{total / n * 1e-3:.1f} us per goal')
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(sys.argv[1:])
