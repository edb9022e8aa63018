"""The drive's own stops and rejoins at full Traj II speed stay inside the cone (issue 20).

Through the running nodes of one process (the direct chain, defaults): Traj II at full speed,
and at phases of the circle the commands stop reaching the motor for longer than its
command timeout, as when the trajectory node stalls for 0.2 s (its timer held, then the
ticks it owes caught up, as after a SIGSTOP) or the dynamics node refuses every command for
a while (a parameter change that makes it refuse). Every joint state must stay within the
cone plus the command margin, every stop must be followed by a rejoin, and no safe stop may
latch: the latch is the last line, not the usual one.
"""

import math

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from orthowrist_ros.model.drive_modes import FOLLOWING, SAFE_STOP
from orthowrist_ros.model.kinematics import actuator_tilt
from orthowrist_ros.bringup.wrist_bringup import Suite
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.setpoint_stream import MOVING

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PHASES = 24
# Each run visits every third of the 24 phases (the ones where the actuator-space stop at
# stop_acceleration leaves the cone among them); _sweep(..., phases=range(PHASES)) does all.
VISITED = tuple(range(2, PHASES, 3))
LEAD = 1.0 / 24  # [of the circle] a phase closer ahead than this is visited a period later


def _phase(v) -> float:
    # Where on the circle the last set-point sent is, in [0, 1).
    return (math.atan2(v[1], v[0]) / (2.0 * math.pi)) % 1.0


def _wrapped(d: float) -> float:
    # A difference of phases in [-0.5, 0.5).
    return (d + 0.5) % 1.0 - 0.5


class _Cut:
    """Stops the commands reaching the motor for a while, one way or another."""

    def __init__(self, suite, how: str):
        self.suite, self.how = suite, how

    def begin(self) -> None:
        if self.how == 'stalled trajectory_node':
            self.suite.trajectory._timer.cancel()
        else:
            assert self.suite.dynamics.set_parameters(
                [Parameter('max_joint_acceleration', value=1.0)])[0].successful

    def end(self) -> None:
        if self.how == 'stalled trajectory_node':
            self.suite.trajectory._timer.reset()  # the owed ticks are caught up
        else:
            assert self.suite.dynamics.set_parameters(
                [Parameter('max_joint_acceleration', value=1.0e4)])[0].successful


def _sweep(ros_context, spin, how: str, cut_for: float, phases=VISITED):
    overrides = {'trajectory_node': [Parameter('trajectory', value='two'),
                                     Parameter('speed', value=1.0),
                                     Parameter('revolutions', value=1000.0),
                                     Parameter('autostart', value=True)]}
    suite = Suite(context=ros_context, overrides=overrides, record=False)
    peer = Node('observer', context=ros_context)
    seen = {'max_tilt': 0.0, 'states': 0, 'safe_stop': False}

    def state_callback(msg):
        seen['states'] += 1
        seen['max_tilt'] = max(seen['max_tilt'], actuator_tilt(msg.position[0], msg.position[1]))
        seen['safe_stop'] |= suite.motor.mode == SAFE_STOP
    peer.create_subscription(JointState, 'joint_states', state_callback, COMMAND_QOS)
    executor = make_executor(ros_context)
    for node in suite.nodes + [peer]:
        executor.add_node(node)
    traj, motor, cut = suite.trajectory, suite.motor, _Cut(suite, how)
    clock = peer.get_clock()
    report = []
    try:
        assert spin(executor, lambda: traj.state == MOVING and traj.plan_time > 2.0
                    and motor.mode == FOLLOWING and seen['states'] > 0, 30.0), (
                        traj.preflight_error, motor.mode)
        envelope = motor.modes.envelope
        seen['cone'] = envelope.max_tilt + envelope.command_margin
        # The way the circle runs (+1: the phase grows), seen over a few ticks.
        start = _phase(traj.stream.last_v)
        assert spin(executor, lambda: abs(_wrapped(_phase(traj.stream.last_v) - start))
                    > 1.0 / 96, 10.0)
        direction = math.copysign(1.0, _wrapped(_phase(traj.stream.last_v) - start))
        remaining = list(phases)
        while remaining:
            # The next phase visited is the one the circle comes to first (past a margin for
            # the wait to see its window open), not the next in the list: the set of phases
            # is the sweep, their order is not, and each wait is then less than a period.
            now = _phase(traj.stream.last_v)
            k = min(remaining, key=lambda k: (direction * (k / PHASES - now) - LEAD) % 1.0)
            remaining.remove(k)
            target = k / PHASES
            # Wait for the phase (within a 1/96 of the circle: the period is 0.94 s).
            assert spin(executor, lambda: motor.mode == FOLLOWING and abs(
                _wrapped(_phase(traj.stream.last_v) - target)) < 1.0 / 96, 30.0), (
                    k, motor.mode)
            stops, tilt = motor.stops, seen['max_tilt']
            cut.begin()
            t0 = clock.now().nanoseconds
            spin(executor, lambda: clock.now().nanoseconds - t0 > cut_for * 1e9, 5.0)
            cut.end()
            assert spin(executor, lambda: motor.stops > stops and motor.mode == FOLLOWING
                        and motor.resumes == motor.stops, 30.0), (k, motor.mode, motor.stops)
            report.append(f'{k}: {motor.stops - stops} stop(s), tilt '
                          f'{math.degrees(seen["max_tilt"]):.2f} deg (before '
                          f'{math.degrees(tilt):.2f})')
            assert not seen['safe_stop'], (k, report)
        print(f'{how} for {cut_for} s at phases {list(phases)} of {PHASES}: '
              f'max tilt {math.degrees(seen["max_tilt"]):.2f} deg (cone + command margin '
              f'{math.degrees(seen["cone"]):.2f}); stops {motor.stops}, rejoins {motor.resumes}')
        return seen, motor.stops, motor.resumes, report
    finally:
        executor.remove_node(peer)
        peer.destroy_node()
        suite.destroy()


@pytest.mark.fresh_domain  # a /motor_node of an earlier test must not answer for the drive
@pytest.mark.parametrize('how, cut_for', [('stalled trajectory_node', 0.2),
                                          ('refusing dynamics_node', 0.3)])
def test_stops_and_rejoins_at_full_traj_two_speed_stay_in_the_cone(ros_context, spin, how,
                                                                   cut_for):
    seen, stops, resumes, report = _sweep(ros_context, spin, how, cut_for)
    assert stops >= len(VISITED) and resumes == stops, report
    assert not seen['safe_stop'], report
    assert seen['max_tilt'] <= seen['cone'], (math.degrees(seen['max_tilt']), report)
