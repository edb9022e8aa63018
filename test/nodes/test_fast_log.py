"""FastLogger: the lines rclpy's logger would log, on /rosout, with the caller's place.

Each line is checked where a user sees it: the /rosout message (name, level, text, function,
file, line), from a peer node's subscription. The fallbacks: rclpy's logger when the rcutils
call fails, and a counted failure (no exception) when that fails too.
"""

import inspect

import pytest
from rcl_interfaces.msg import Log
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from orthowrist_ros.runtime import fast_log
from orthowrist_ros.runtime.fast_log import FastLogger, logger_of
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.runtime.log_throttle import LogThrottle
from orthowrist_ros.runtime.spin import make_executor

pytestmark = pytest.mark.ros

# As rcl's /rosout publisher offers it: what was logged before discovery still arrives.
ROSOUT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


class _Rosout:
    def __init__(self, context, spin) -> None:
        self.node = IkNode(context=context)
        self.peer = Node('rosout_reader', context=context)
        self.lines = []
        self.peer.create_subscription(Log, '/rosout', self.lines.append, ROSOUT_QOS)
        self.executor = make_executor(context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self._spin = spin

    def line(self, text: str) -> Log:
        assert self._spin(self.executor, lambda: any(m.msg == text for m in self.lines),
                          timeout=10.0), f'{text!r} never reached /rosout'
        return next(m for m in self.lines if m.msg == text)

    def close(self) -> None:
        self.executor.shutdown()
        self.peer.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def rosout(ros_context, spin):
    out = _Rosout(ros_context, spin)
    yield out
    out.close()


def _here() -> int:
    return inspect.currentframe().f_back.f_lineno


def test_a_line_reaches_rosout_with_its_level_and_call_site(rosout):
    log = rosout.node.log
    assert log.info('fast info line') and (line := _here())
    got = rosout.line('fast info line')
    assert got.name == 'ik_node' and got.level == Log.INFO
    assert (got.function, got.line) == ('test_a_line_reaches_rosout_with_its_level_and_call_site',
                                        line)
    assert got.file == __file__
    for method, level in (('warning', Log.WARN), ('warn', Log.WARN), ('error', Log.ERROR),
                          ('fatal', Log.FATAL)):
        assert getattr(log, method)(f'fast {method} line')
        assert rosout.line(f'fast {method} line').level == level
    assert log.fallbacks == 0 and log.failures == 0


def test_the_throttle_names_its_caller_not_itself(rosout):
    throttle = rosout.node.log_throttle
    assert throttle.error('key', 'throttled line') and (line := _here())
    got = rosout.line('throttled line')
    assert (got.function, got.line, got.file) == (
        'test_the_throttle_names_its_caller_not_itself', line, __file__)
    assert not throttle.error('key', 'throttled again')  # within the second: dropped


def test_below_the_loggers_level_nothing_is_logged(ros_context):
    node = IkNode(context=ros_context)
    try:
        node.get_logger().set_level(LoggingSeverity.ERROR)
        assert not node.log.info('not logged') and not node.log.warning('not logged')
        assert node.log.error('logged')
    finally:
        # rcutils keeps a logger's level by name for the process: the later tests' ik_node
        # must log at the default level again.
        node.get_logger().set_level(LoggingSeverity.UNSET)
        node.destroy_node()


def test_a_failing_rcutils_call_falls_back_to_rclpys_logger(rosout, monkeypatch):
    def refuse(*args):
        raise RuntimeError('rcutils refused')

    monkeypatch.setattr(fast_log, '_RCUTILS_LOG', refuse)
    log = FastLogger(rosout.node.get_logger())
    assert log.error('through rclpy')
    assert rosout.line('through rclpy').level == Log.ERROR
    assert log.fallbacks == 1 and log.failures == 0


def test_a_logger_that_fails_too_is_counted_not_raised(monkeypatch):
    class _Broken:
        name = 'broken'

        def log(self, text, severity):
            raise RuntimeError('no logging at all')

    monkeypatch.setattr(fast_log, '_ENABLED', None)  # as in an rclpy without the call
    log = FastLogger(_Broken())
    assert not log.error('lost')
    assert (log.fallbacks, log.failures) == (1, 1)


def test_logger_of_reuses_a_nodes_fast_logger(ros_context):
    node = IkNode(context=ros_context)
    plain = Node('plain', context=ros_context)
    try:
        assert logger_of(node) is node.log
        other = logger_of(plain)
        assert isinstance(other, FastLogger) and other.name == 'plain'
        assert isinstance(LogThrottle(other).logger, FastLogger)
    finally:
        plain.destroy_node()
        node.destroy_node()


def test_the_fallback_logs_every_severity_not_only_the_first(rosout, monkeypatch):
    # rclpy keys a call site's context on the severity of its first line and refuses another
    # one there (ValueError): one fallback call site for all severities lost every line of a
    # second severity, counted as a failure, though rclpy logs it.
    monkeypatch.setattr(fast_log, '_ENABLED', None)  # as in an rclpy without the call
    log = FastLogger(rosout.node.get_logger())
    for i, (method, level) in enumerate((('info', Log.INFO), ('error', Log.ERROR),
                                         ('warning', Log.WARN), ('fatal', Log.FATAL),
                                         ('info', Log.INFO))):
        text = f'fallback {method} line {i}'
        assert getattr(log, method)(text), text
        assert rosout.line(text).level == level
    assert log.fallbacks == 5 and log.failures == 0


def test_a_skip_beyond_the_stack_falls_back_for_every_severity(rosout):
    log = FastLogger(rosout.node.get_logger(), skip=10**6)
    assert log.info('too deep info') and log.error('too deep error')
    assert rosout.line('too deep info').level == Log.INFO
    assert rosout.line('too deep error').level == Log.ERROR
    assert (log.fallbacks, log.failures) == (2, 0)
