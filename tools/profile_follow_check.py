r"""CPU of a FollowJointTrajectory goal's check against the goal's duration (no ROS).

Builds goals of `duration` seconds (one point every 0.1 s on a slow sine inside every limit,
with velocities: cubic segments), then times with thread CPU, per goal: the points' checks
(actuator_points), the interpolation (JointTrajectory), the whole sampled check at 1 kHz in one
call (JointTrajectory.check), and the same check a stage at a time as the node runs it
(StepwisePlan.checked_by, chunks of GOAL_CHECK_CHUNK samples: the stages and the longest,
the build included). With `node`: the chain in one process (bringup.Suite, direct,
1 kHz, the drives' default command_timeout) takes one goal of each duration from an rclpy
ActionClient, and for the second after it was sent prints the set-points that went out more
than a period after their tick and the latest one, the callbacks that caught up, the longest
calls of the action's check (thread CPU: the goal taken, and checked whole, in the accepted
callback; one stage of its check in a tick) and the drives' controlled stops. Run it alone on one CPU, on a domain of its own:

    taskset -c 1 .venv/bin/python tools/profile_follow_check.py [durations...]
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=66 \
        taskset -c 1 .venv/bin/python tools/profile_follow_check.py node [durations...]
"""

import math
import sys
import time

from orthowrist_ros.model import joint_trajectory as jt
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.stepwise_plan import GOAL_CHECK_CHUNK, StepwisePlan

RATE = 1000.0
REPEAT = 3


def goal_points(duration: float):
    """Return one point every 0.1 s on a sine of 0.3 rad amplitude, 4 s period, and rest."""
    out = []
    n = max(1, int(round(duration / 0.1)))
    for i in range(1, n + 1):
        t = duration * i / n
        w = 2.0 * math.pi / 4.0
        q = (0.3 * math.sin(w * t), 0.2 * math.sin(0.5 * w * t))
        qd = (0.3 * w * math.cos(w * t), 0.1 * w * math.cos(0.5 * w * t)) if i < n \
            else (0.0, 0.0)
        out.append(jt.TrajectoryPoint(t, q, qd))
    return out


def _cpu(call):
    start = time.thread_time_ns()
    out = call()
    return (time.thread_time_ns() - start) * 1e-6, out


def _goal(duration: float):
    from control_msgs.action import FollowJointTrajectory
    from trajectory_msgs.msg import JointTrajectoryPoint
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = list(jt.ACTUATORS)
    for p in goal_points(duration):
        sec = int(p.time_from_start)
        point = JointTrajectoryPoint(positions=list(p.positions), velocities=list(p.velocities))
        point.time_from_start.sec = sec
        point.time_from_start.nanosec = int(round((p.time_from_start - sec) * 1e9))
        goal.trajectory.points.append(point)
    return goal


class _TickWatch:
    """The set-points' lateness and the tick callbacks' times of trajectory_node, while on."""

    def __init__(self, node) -> None:
        self.node = node
        self.late, self.per_callback = [], []
        self._publish, self._tick = node._publish, node.timer_callback

    def __enter__(self) -> '_TickWatch':
        follow = self.node.follow
        # Thread CPU of each call of the action's checks [ns]: the goal taken, a stage.
        self.calls = {'_checked': [], 'check_step': []}
        for name, calls in self.calls.items():
            call = getattr(follow, name, None)
            if call is not None:
                setattr(follow, name, self._timed(call, calls))

        def publish(setpoint, now_ns):
            self.late.append(now_ns - (setpoint.stamp[0] * 1_000_000_000 + setpoint.stamp[1]))
            self._publish(setpoint, now_ns)

        def tick():
            before = len(self.late)
            self._tick()
            self.per_callback.append(len(self.late) - before)
        self.node._publish = publish
        self.node._timer.callback = self.node.guarded(tick)
        return self

    @staticmethod
    def _timed(call, calls):
        def timed(*args):
            start = time.thread_time_ns()
            try:
                return call(*args)
            finally:
                calls.append(time.thread_time_ns() - start)
        return timed

    def __exit__(self, *exc) -> None:
        for name in ('_checked', 'check_step'):
            self.node.follow.__dict__.pop(name, None)
        self.node._publish = self._publish
        self.node._timer.callback = self.node.guarded(self._tick)

    def row(self) -> str:
        period = self.node.tick_period_ns
        late = sum(1 for x in self.late if x > period)
        catch_up = sum(1 for c in self.per_callback if c > 1)
        worst = max(self.late, default=0) * 1e-6
        taken, stage = (max(self.calls[k], default=0) * 1e-6 for k in self.calls)
        return (f'{len(self.late):11d} {late:16d} {worst:11.1f} {catch_up:15d} {taken:10.2f} '
                f'{stage:10.2f}')


def node_run(durations) -> None:
    """Print, per goal duration, what the chain's ticks did in the second after the goal."""
    import rclpy
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from orthowrist_ros.bench.spinning import spin_for
    from orthowrist_ros.bringup.wrist_bringup import Suite
    from orthowrist_ros.runtime.spin import make_executor
    context = Context()
    rclpy.init(context=context)
    suite = Suite(context, {'trajectory_node': [Parameter('trajectory', value='none')]},
                  record=False, chain='direct', visualization=False)
    node = suite.trajectory
    client_node = rclpy.create_node('profile_follow_check', context=context)
    client = ActionClient(client_node, FollowJointTrajectory,
                          '/trajectory_node/follow_joint_trajectory')
    executor = make_executor(context)
    for n in suite.nodes + [client_node]:
        executor.add_node(n)
    try:
        spin_for(executor, 10.0, until=lambda: node.follow._measured is not None
                 and client.server_is_ready())
        print(f'{"goal [s]":>9} {"window":>8} {"set-points":>11} {"late set-points":>16} '
              f'{"latest [ms]":>11} {"catch-up ticks":>15} {"goal [ms]":>10} {"stage [ms]":>10} '
              f'{"drive stops":>12}')
        for k, duration in enumerate([1.0] + list(durations)):  # the first: a warm-up
            spin_for(executor, 1.0)
            stops = suite.motor.stops
            with _TickWatch(node) as quiet:
                spin_for(executor, 1.0)
            with _TickWatch(node) as busy:
                future = client.send_goal_async(_goal(duration))
                spin_for(executor, 1.0)
            for name, watch in (('no goal', quiet), ('goal', busy)):
                if k:
                    print(f'{duration:9.1f} {name:>8} {watch.row()} '
                          f'{suite.motor.stops - stops:12d}')
            spin_for(executor, 5.0, until=future.done)
            if future.done():
                cancel = future.result().cancel_goal_async()
                spin_for(executor, 5.0, until=lambda: cancel.done() and node.state != 'moving')
            if node.follow._measured is not None:
                # Back where the goals start (0, 0) for the next one.
                back = _goal(1.0)
                back.trajectory.points = back.trajectory.points[-1:]
                back.trajectory.points[0].positions = [0.0, 0.0]
                home = client.send_goal_async(back)
                spin_for(executor, 5.0, until=home.done)
                if home.done():
                    result = home.result().get_result_async()
                    spin_for(executor, 10.0, until=result.done)
    finally:
        executor.shutdown(timeout_sec=1.0)
        client.destroy()
        client_node.destroy_node()
        suite.destroy()
        rclpy.shutdown(context=context)


def main(argv) -> int:
    """Print the table: duration, points, and the CPU [ms] of each stage (or `node`'s)."""
    if argv[:1] == ['node']:
        node_run([float(x) for x in argv[1:]] or [1.0, 10.0, 30.0, 60.0])
        return 0
    durations = [float(x) for x in argv] or [1.0, 5.0, 10.0, 30.0, 60.0, 120.0]
    wrist = default_parameters()
    model = WristModel.from_parameters(wrist)
    limits = (wrist.max_tilt, RATE, wrist.actuators.max_joint_speed, 40.0,
              wrist.actuators.max_torque, model)
    before = jt.ActuatorState((0.0, 0.0))
    print(f'{"goal [s]":>9} {"points":>7} {"points [ms]":>12} {"interp [ms]":>12} '
          f'{"check [ms]":>11} {"check/s [ms]":>13} {"stages":>7} {"longest [ms]":>13}')
    for duration in durations:
        points = goal_points(duration)
        names = list(jt.ACTUATORS)
        best = None
        for _ in range(REPEAT):
            a, (refusal, pts) = _cpu(lambda: jt.actuator_points(names, points))
            assert refusal is None, refusal
            b, traj = _cpu(lambda: jt.JointTrajectory(pts, before))
            c, refusal = _cpu(lambda: traj.check(*limits, where=[('measured', (0.0, 0.0))],
                                                 start_tolerance=0.01))
            assert refusal is None, refusal
            staged = StepwisePlan.checked_by(
                lambda: jt.JointTrajectory(pts, before), lambda t: t.check_steps(
                    *limits, where=[('measured', (0.0, 0.0))], start_tolerance=0.01,
                    chunk=GOAL_CHECK_CHUNK))
            stages, done = [], False
            while not done:
                cost, done = _cpu(staged.step)
                stages.append(cost)
            assert staged.result is None, staged.result
            row = (a, b, c, max(stages))
            best = row if best is None else tuple(min(x, y) for x, y in zip(best, row))
        print(f'{duration:9.1f} {len(points):7d} {best[0]:12.2f} {best[1]:12.2f} '
              f'{best[2]:11.2f} {best[2] / duration:13.3f} {len(stages):7d} {best[3]:13.3f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
