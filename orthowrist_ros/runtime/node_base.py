"""What every node of the chain does the same way: its clock, guarded callbacks, refusals.

A mixin for rclpy Node (and LifecycleNode) subclasses, so that a node module holds only what
is its own. `clock_ns` and `clock_seconds` read the node clock as get_clock().now() does.
`guarded` wraps a topic, timer or service callback so that no exception reaches the
executor (guard.py): the node's `on_fault` logs it and counts it in `faults`, and a node
with a safe state to go to (motor_node: the latched safe stop) overrides it. `refuse` counts a
refused message under its reason class on the input's monitor and logs it, throttled by
`log_throttle` (log_throttle.py: a dropped line costs a clock read); `log` and the throttle's
lines skip rclpy's search for the caller's source line (fast_log.py).
The callbacks of a node's cycle (TIMED_CALLBACKS, by name) are timed too (cycle_timing.py), and
`timing_report` gives the `<node>: timing` status when the node declares TIMING_SPECS.
"""

from time import time_ns as _time_ns
from typing import Any, Callable, Optional

from rclpy.clock import ClockType

from .cycle_timing import CycleTiming, timed_guarded, timing_level, timing_message, timing_values
from ..interface import ERROR, OK
from .diagnostics import diagnostic_prefix, status, Status
from .fast_log import FastLogger
from .guard import guarded, guarded_service
from .log_throttle import LogThrottle


# The callbacks that make a chain node's cycle: trajectory_node's and motor_node's ticks, the
# set-point, joint command and torque command callbacks, and `take`, the step the direct chain
# hands the typed value to (direct_link.py guards it with the consumer's `guarded`).
TIMED_CALLBACKS = frozenset(('timer_callback', 'tool_setpoint_callback',
                             'joint_commands_callback', 'torque_commands_callback', 'take'))


class NodeBase:
    """Mixin: node clock in seconds, guarded callbacks, counted and throttled refusals."""

    timed_callbacks = TIMED_CALLBACKS
    _cycle_timing: Optional[CycleTiming] = None
    faults = 0  # exceptions caught in callbacks (class default; set per instance on a fault)
    _faults_reported = 0
    _last_fault = ''
    _log_throttle = None
    _fast_log = None

    @property
    def log(self) -> FastLogger:
        """The node's logger without rclpy's caller search (fast_log.py; built on first use)."""
        log = self._fast_log
        if log is None:
            log = self._fast_log = FastLogger(self.get_logger())
        return log

    @property
    def log_throttle(self) -> LogThrottle:
        """The node's throttled log: one line per key and second (built on first use)."""
        throttle = self._log_throttle
        if throttle is None:
            throttle = self._log_throttle = LogThrottle(FastLogger(self.get_logger(), skip=1))
        return throttle

    def clock_ns(self) -> int:
        """Return the node clock [ns] (use_sim_time aware): get_clock().now().nanoseconds."""
        return node_clock_ns(self)

    def clock_seconds(self) -> float:
        """Return the node clock [s] (use_sim_time aware)."""
        return self.clock_ns() * 1e-9

    def guarded(self, callback: Callable) -> Callable:
        """Return `callback` wrapped so that an exception goes to on_fault.

        A callback of the node's cycle (timed_callbacks) is timed into `cycle_timing`.
        """
        if callback.__name__ in self.timed_callbacks:
            return timed_guarded(callback, self.on_fault, self.cycle_timing)
        return guarded(callback, self.on_fault)

    @property
    def cycle_timing(self) -> CycleTiming:
        """The node's cycle timing (cycle_timing.py; built on first use)."""
        timing = self._cycle_timing
        if timing is None:
            deadline = self.params.timing.deadline if self._declares_timing() else 0.001
            timing = self._cycle_timing = CycleTiming(deadline)
        return timing

    def _declares_timing(self) -> bool:
        params = getattr(self, 'params', None)
        return params is not None and 'timing.deadline' in getattr(params, 'specs', ())

    def timing_report(self) -> Optional[Status]:
        """Return `<node>: timing` for the cycles since the last report (None: no TIMING_SPECS).

        The deadline, when changed, counts from the next report's window on.
        """
        if not self._declares_timing():
            return None
        timing, params = self.cycle_timing, self.params
        deadline = timing.deadline
        stats = timing.take()
        timing.set_deadline(params.timing.deadline)
        level, reason = timing_level(stats, params)
        return status(f'{diagnostic_prefix(self)}: timing', level,
                      timing_message(stats, reason), timing_values(stats, timing, deadline))

    def guarded_service(self, callback: Callable) -> Callable:
        """Return a std_srvs-style service callback that answers an exception as a failure."""
        return guarded_service(callback, self.on_fault)

    def on_fault(self, reason: str) -> None:
        """Count and log an exception a callback raised (the callback's work is dropped)."""
        self.faults += 1
        self._last_fault = reason
        self.log_throttle.error('fault', f'fault #{self.faults}: {reason}')

    def fault_report(self) -> Status:
        """Return `<node>: faults`: ERROR when a callback raised since the last report."""
        new = self.faults - self._faults_reported
        self._faults_reported = self.faults
        return status(f'{diagnostic_prefix(self)}: faults', ERROR if new else OK,
                      f'{new} callback exception(s): {self._last_fault}' if new
                      else 'no callback exception', {'faults': self.faults,
                                                     'last_fault': self._last_fault})

    def refuse(self, monitor: Any, what: str, reason: str) -> None:
        """Count `reason` on the input's monitor and log '<what> refused: <reason>' (throttled).

        One line a second per input (the monitor), whatever `what` names (a stamp, say).
        """
        monitor.reject(reason)
        self.log_throttle.error(monitor.name, f'{what} refused: {reason}')


def node_clock_ns(node: Any) -> int:
    """Return an rclpy node's clock [ns] as get_clock().now().nanoseconds, cheaply."""
    # Every step of the chain reads it per message. A node clock is ROS time: while no
    # override is set (use_sim_time false) rcl reads the system clock, CLOCK_REALTIME,
    # as time.time_ns() does through the vDSO, cheaper than the rcl read, whose time point
    # is a new pybind object.
    # A clock of another type (a node's clock replaced by a steady one) has no override
    # for rcl to query (RCLError) and is read through rcl.
    clock = node.get_clock()
    handle = clock.handle
    if clock.clock_type != ClockType.ROS_TIME or handle.get_ros_time_override_is_enabled():
        with handle:
            return handle.get_now().nanoseconds
    return _time_ns()
