"""LogThrottle: one line per key and period, the dropped ones counted; a refusal flood."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.wire.codec import joint_command_bytes, setpoint_bytes, torque_command_bytes
from orthowrist_ros.runtime.log_throttle import LogThrottle


class _Logger:
    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(('error', text))

    def warning(self, text):
        self.lines.append(('warning', text))

    def info(self, text):
        self.lines.append(('info', text))


class _Clock:
    def __init__(self, ns=0):
        self.ns = ns

    def __call__(self):
        return self.ns


def test_first_line_logged_then_dropped_then_counted():
    logger, clock = _Logger(), _Clock(5_000)
    log = LogThrottle(logger, 1.0, clock)
    assert log.error('a', 'one')
    for k in range(7):
        clock.ns += 100_000_000  # 0.1 s
        assert not log.error('a', f'again {k}')
    clock.ns = 5_000 + 1_000_000_000  # exactly a period after the first line: due
    assert log.error('a', 'later')
    assert logger.lines == [('error', 'one'),
                            ('error', 'later (7 more like it in the last 0.9 s, not logged)')]
    assert (log.logged, log.dropped) == (2, 7)


def test_keys_and_levels_are_independent():
    logger, clock = _Logger(), _Clock()
    log = LogThrottle(logger, 1.0, clock)
    assert log.error('a', 'x') and log.warning('b', 'y') and log.info('c', 'z')
    assert not log.error('a', 'x') and not log.warning('b', 'y') and not log.info('c', 'z')
    assert [level for level, _ in logger.lines] == ['error', 'warning', 'info']


def test_period_must_be_positive():
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match='period'):
            LogThrottle(_Logger(), bad)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3_000_000_000), st.sampled_from('abc')),
                max_size=60))
def test_at_most_one_line_per_key_and_period(events):
    # Whatever the arrival times: lines of one key are a period apart, each call is logged or
    # counted, and the counts the lines carry add up to the drops before them.
    logger, clock = _Logger(), _Clock()
    log = LogThrottle(logger, 1.0, clock)
    t, last = 0, {}
    for dt, key in events:
        t += dt // 20
        clock.ns = t
        if log.error(key, key):
            assert key not in last or t - last[key] >= 1_000_000_000
            last[key] = t
    assert log.logged + log.dropped == len(events) == len(logger.lines) + log.dropped
    counted = sum(int(text.split('(')[1].split()[0]) for _, text in logger.lines
                  if '(' in text)
    assert counted <= log.dropped


def test_real_rclpy_logger_takes_every_level_from_one_throttle():
    # rclpy refuses a second severity from one call site: each level has its own.
    import rclpy.logging
    log = LogThrottle(rclpy.logging.get_logger('test_log_throttle'), 1.0)
    assert log.error('a', 'an error') and log.warning('b', 'a warning')
    assert log.info('c', 'some information') and log.error('d', 'another error')


@pytest.mark.ros
def test_refusal_flood_logs_once_and_counts_every_message(ros_context):
    # 500 refused messages at each input of the chain inside one throttle period: every one
    # counted on its monitor, one line logged per input.
    from orthowrist_ros.nodes.dynamics_node import DynamicsNode
    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.nodes.motor_node import MotorNode
    ik, dyn, motor = (IkNode(context=ros_context), DynamicsNode(context=ros_context),
                      MotorNode(context=ros_context))
    try:
        assert motor.trigger_configure() is not None
        motor.trigger_activate()
        motor.trip('latched by the test')
        loggers = []
        for node in (ik, dyn, motor):
            node.log_throttle.logger = _Logger()
            node.log_throttle.clock_ns = _Clock(7)
            loggers.append(node.log_throttle.logger)
        now = ik.get_clock().now().nanoseconds
        # 1.5 rad about y from the home orientation: 86 deg of tilt, outside the workspace.
        outside, quat = (math.sin(1.5), 0.0, math.cos(1.5)), (0.0, math.sin(0.75), 0.0,
                                                              math.cos(0.75))
        nan = (math.nan,) * 4
        for i in range(500):
            ns = now + i * 1_000_000
            ik.tool_setpoint_callback(setpoint_bytes(ns, quat, (0.0,) * 3, (0.0,) * 3,
                                                     outside, 0.1))
            dyn.joint_commands_callback(joint_command_bytes(divmod(ns, 10 ** 9), nan, nan, nan))
            motor.torque_commands_callback(torque_command_bytes(
                divmod(ns, 10 ** 9), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)))
        assert (ik.input.rejected, dyn.commands.rejected, motor.input.rejected) == (500,) * 3
        assert ik.published == 0 and dyn.published == 0
        for logger, what in zip(loggers, ('tool_setpoint', 'joint_commands', 'torque_commands')):
            assert len(logger.lines) == 1 and what in logger.lines[0][1]
            assert logger.lines[0][0] == 'error' and 'refused' in logger.lines[0][1]
    finally:
        for node in (ik, dyn, motor):
            node.destroy_node()


@pytest.mark.ros
def test_a_flood_of_refused_direction_goals_logs_once_per_kind(ros_context):
    # Each refused tool_direction_goal, and each a pre-flight refused, was one unthrottled
    # rclpy error (its frame search ~0.2 ms): a flood of goals cost the 1 kHz stream.
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.parameter import Parameter

    from orthowrist_ros.nodes.trajectory_node import TrajectoryNode
    # Moves far beyond the drives' rate and acceleration: every goal fails its pre-flight.
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter(name, value=value) for name, value in (
            ('trajectory', 'none'), ('move_velocity', 100.0), ('move_acceleration', 1.0e5),
            ('move_jerk', 1.0e7))])
    try:
        node.log_throttle.logger = logger = _Logger()
        node.log_throttle.clock_ns = _Clock(7)
        goal = Vector3Stamped()
        goal.header.frame_id = 'tool0'
        goal.vector.z = -1.0
        for _ in range(500):
            node.tool_direction_goal_callback(goal)
        goal.header.frame_id = 'wrist_base'
        goal.vector.x = 0.5
        # Each goal planned (by the tick's planning step, a goal_interval apart) and refused.
        for i in range(20):
            node.tool_direction_goal_callback(goal)
            assert node.plan_pending_goal(i * 10 ** 9)
            while node.plan_step():  # the ticks' planning steps, up to the refusal
                pass
        assert node.rejected_goals == {'frame': 500} and node.published == 0
        assert node.goals.goals_taken == 20 and node.goals.superseded_goals == 0
        assert node.preflight_error and 'beyond the limit' in node.preflight_error
        assert [line[0] for line in logger.lines] == ['error', 'error']
        assert 'tool_direction_goal refused' in logger.lines[0][1]
        assert 'pre-flight refused' in logger.lines[1][1]
        assert node.log_throttle.dropped == 499 + 19 and node.faults == 0
    finally:
        node.destroy_node()
