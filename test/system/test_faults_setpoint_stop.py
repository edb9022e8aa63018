"""The set-point stream stops mid-move: every stage flags its input STALE, the drives stop
within their limits and say so; when set-points return the drives rejoin them without a jump."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.bringup.wrist_bringup import Suite
from orthowrist_ros.interface import ERROR, OK, STALE, WARN
from orthowrist_ros.runtime.diagnostics import level_of
from builders import stamp_seconds
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.drive_modes import FOLLOWING, RESUMING, STOPPED

pytestmark = pytest.mark.ros
STOP_ACC, STOP_JERK, REJOIN_V = 20.0, 400.0, 2.0
GOAL_TILT = math.radians(60.0)
INPUTS = ('ik_node: tool_setpoint input', 'dynamics_node: joint_commands input',
          'motor_node: torque_commands input')


def _ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _accelerations(states, after_ns=0):
    """Rates and their differences over the stamps, of the states stamped after every earlier
    one: a command stamped before the simulation's time (a late one, when commands resume)
    gets the current state under its older stamp, which is no sample of the motion."""
    kept, newest = [], after_ns
    for s in states:
        if _ns(s) > newest:
            kept.append(s)
            newest = _ns(s)
    t = np.array([stamp_seconds(s.header.stamp) for s in kept])
    v = np.array([s.velocity[:2] for s in kept])
    return np.diff(v, axis=0) / np.diff(t)[:, None], v


@pytest.mark.fresh_domain  # a /motor_node of an earlier test must not answer for the drive
def test_setpoints_stop_then_return(ros_context, spin, capfd):
    p = {'diagnostics_rate': 20.0}
    overrides = {
        'trajectory_node': [Parameter('trajectory', value='none'),
                            # Moves accelerate below the stop limit, so the stop's deceleration
                            # is bounded by stop_acceleration alone.
                            Parameter('move_acceleration', value=15.0),
                            Parameter('diagnostics_rate', value=20.0)],
        'ik_node': [Parameter(k, value=v) for k, v in p.items()],
        'dynamics_node': [Parameter(k, value=v) for k, v in p.items()],
        'motor_node': [Parameter('command_timeout', value=0.05),
                       Parameter('stop_acceleration', value=STOP_ACC),
                       Parameter('stop_jerk', value=STOP_JERK),
                       Parameter('rejoin_velocity', value=REJOIN_V),
                       # A stall of this process on a loaded machine is integrated through,
                       # not taken for a time jump (which holds the state while the
                       # reference runs on).
                       Parameter('max_step', value=1.0),
                       Parameter('diagnostics_rate', value=20.0)],
    }
    suite = Suite(context=ros_context, overrides=overrides, record=False)
    peer = Node('observer', context=ros_context)
    states, diags = [], []
    peer.create_subscription(JointState, 'joint_states', states.append, COMMAND_QOS)
    peer.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: diags.append((peer.get_clock().now().nanoseconds, m)), 100)
    goal = peer.create_publisher(Vector3Stamped, 'tool_direction_goal', COMMAND_QOS)
    executor = make_executor(ros_context)
    for node in suite.nodes + [peer]:
        executor.add_node(node)
    motor, traj = suite.motor, suite.trajectory

    def latest(name):
        for _, arr in reversed(diags):
            for s in arr.status:
                if s.name == name:
                    return s
        return None

    def level(name):
        s = latest(name)
        return None if s is None else level_of(s)
    try:
        assert spin(executor, lambda: goal.get_subscription_count() > 0, 10.0)
        msg = Vector3Stamped()
        msg.header.frame_id = 'wrist_base'
        msg.vector.x, msg.vector.z = math.sin(GOAL_TILT), -math.cos(GOAL_TILT)
        goal.publish(msg)

        # Cut the set-points early in the move, by what the source has sent (a loaded machine
        # delays what the motor shows, not what the source sent): a tenth of the way, where
        # actuator_1 runs at ~1.8 rad/s and accelerates; enough is left for a rejoin even when
        # the timeout is detected late (the drives follow the last command until then).
        def sent_tilt():
            v = traj.stream.last_v or (0.0, 0.0, -1.0)  # the last set-point sent (home before any)
            return math.acos(max(-1.0, min(1.0, -v[2])))
        assert spin(executor, lambda: motor.mode == FOLLOWING
                    and sent_tilt() > 0.1 * GOAL_TILT, 10.0), traj.preflight_error
        traj._timer.cancel()  # the set-point source hangs: nothing comes any more
        assert spin(executor, lambda: motor.mode == STOPPED
                    and all(level(n) == STALE for n in INPUTS)
                    and level('motor_node: state') == ERROR, 10.0), motor.mode
        last_cmd_ns = traj.last_stamp_ns  # stamp of the last set-point sent
        stale_after = {}
        for name in INPUTS:
            first = min(t for t, arr in diags for s in arr.status
                        if s.name == name and level_of(s) == STALE and t > last_cmd_ns)
            stale_after[name] = (first - last_cmd_ns) * 1e-9
        spin(executor, lambda: False, 0.1)
        stop = [s for s in states if _ns(s) > last_cmd_ns]
        acc, v = _accelerations(stop)
        stopped_at = np.array(stop[-1].position[:2])
        rest = next((i for i in range(len(v)) if np.abs(v[i:]).max() < 1e-2), len(v) - 1)
        report = [f'stop: from {np.abs(v[0]).max():.3f} rad/s, peak deceleration '
                  f'{np.abs(acc).max():.2f} rad/s^2 (limit {STOP_ACC}), at rest (< 0.01 rad/s) '
                  f'{(_ns(stop[rest]) - last_cmd_ns) * 1e-9:.3f} s after the last command; '
                  f'STALE after the last command [s]: '
                  + ', '.join(f'{n} {t:.3f}' for n, t in stale_after.items())]
        assert np.abs(v[0]).max() > 1.5  # it really was moving when the stream stopped
        assert np.abs(v[-1]).max() < 1e-2  # at rest
        # Within the stop limit; the servo's tracking of the profile adds a little.
        assert np.abs(acc).max() < 1.3 * STOP_ACC
        assert len(stop) > 20  # joint_states kept coming during the stop
        assert motor.torque_saturated == [0, 0] and motor.speed_limited == [0, 0]
        assert motor.stops == 1
        log = capfd.readouterr().err
        assert 'controlled stop' in log, log[-2000:]

        # The set-points return (the trajectory, now holding its goal, ticks again): the
        # wrist stands far from them and must rejoin them within the limits, not jump.
        q_goal = kin.ik_point((math.sin(GOAL_TILT), 0.0, -math.cos(GOAL_TILT)),
                              (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))[0]
        offset = stopped_at - np.array(q_goal[:2])
        assert np.abs(offset).max() > 0.2  # a step the servo would answer at peak torque
        # Resume once the plan is over in its own time, so the set-points return holding the
        # goal (not mid-move): the rejoin is then all the motion there is.
        # (What is left of the plan, and a little: a longer silence, over
        # 10 max_backlog + 1 s, would be taken for a clock jump, on which the plan goes on
        # from where it stopped instead of being over.)
        assert traj.plan is not None
        left = max(0.0, traj.plan.duration - traj.plan_time) + 0.3
        peer_ns = peer.get_clock().now().nanoseconds
        spin(executor, lambda: peer.get_clock().now().nanoseconds - peer_ns > left * 1e9, 10.0)
        resumed_from = len(states)
        before_ns = _ns(states[-1])
        traj._timer.reset()
        assert spin(executor, lambda: motor.mode == RESUMING, 10.0)
        assert spin(executor, lambda: level('motor_node: state') == WARN, 10.0)
        assert spin(executor, lambda: motor.mode == FOLLOWING, 10.0)
        assert spin(executor, lambda: all(level(n) == OK for n in INPUTS + (
            'motor_node: state',)), 10.0), [latest(n) for n in INPUTS]
        spin(executor, lambda: False, 0.1)
        rejoin = states[resumed_from:]
        acc, v = _accelerations(rejoin, before_ns)
        report.append(f'rejoin: offset {offset.round(4).tolist()} rad, peak rate '
                      f'{np.abs(v).max():.3f} rad/s (limit {REJOIN_V}), peak acceleration '
                      f'{np.abs(acc).max():.2f} rad/s^2 (limit {STOP_ACC}), '
                      f'{motor.torque_saturated} saturated substeps')
        assert np.abs(v).max() < 1.1 * REJOIN_V
        assert np.abs(acc).max() < 1.3 * STOP_ACC
        assert motor.torque_saturated == [0, 0] and motor.speed_limited == [0, 0]
        assert motor.resumes == 1 and motor.stops == 1
        assert np.allclose(rejoin[-1].position[:2], q_goal[:2], atol=1e-3)
        assert 'rejoining' in capfd.readouterr().err
        print('\n'.join(report))
    finally:
        executor.remove_node(peer)
        peer.destroy_node()
        suite.destroy()
