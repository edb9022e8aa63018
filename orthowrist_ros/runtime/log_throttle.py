"""Throttled logging that costs a clock read when it drops a line.

rclpy's `throttle_duration_sec` decides whether to log only after it has found the caller's
frame (inspect.getframeinfo reads the source and stats files), whether the line is logged or
not. A node refusing a flood of bad messages at
1 kHz through it spends half a core on lines it drops, and falls behind on the good ones
(tools/profile_refusals.py). `LogThrottle` decides first, on a steady clock, per key: the first
line of a key is logged at once, the next ones of that key within `period_s` are only counted,
and the first logged after them says how many were dropped. The logger is then called without
filters, at most once per period and key: the nodes pass a fast_log.FastLogger (skip=1, so the
line names the throttle's caller), which skips that search (tools/profile_refusals.py).
"""

import time
from typing import Callable, Dict, List


class LogThrottle:
    """At most one line per key and period to an rclpy logger; the others counted, not logged.

    logger: an rclpy logger (node.get_logger()); period_s [s] > 0; clock_ns: a steady clock
    [ns] (monotonic by default; tests pass their own).
    """

    def __init__(self, logger, period_s: float = 1.0,
                 clock_ns: Callable[[], int] = time.monotonic_ns) -> None:
        """Throttle the lines to `logger` to one per key every `period_s` seconds."""
        if not period_s > 0.0:
            raise ValueError(f'log throttle period must be > 0 s, got {period_s!r}')
        self.logger = logger
        self.period_ns = int(period_s * 1e9)
        self.clock_ns = clock_ns
        self._next: Dict[str, int] = {}  # key -> earliest time of its next line [ns]
        self._dropped: Dict[str, List[int]] = {}  # key -> [lines dropped, first drop ns]
        self.logged = 0  # lines passed to the logger
        self.dropped = 0  # lines dropped, in all

    def error(self, key: str, text: str) -> bool:
        """Log `text` as an error unless a line of `key` was logged within the period."""
        text = self._due(key, text)
        if text is None:
            return False
        self.logger.error(text)  # one call site per severity: rclpy keys the level on it
        return True

    def warning(self, key: str, text: str) -> bool:
        """Log `text` as a warning unless a line of `key` was logged within the period."""
        text = self._due(key, text)
        if text is None:
            return False
        self.logger.warning(text)
        return True

    def info(self, key: str, text: str) -> bool:
        """Log `text` as information unless a line of `key` was logged within the period."""
        text = self._due(key, text)
        if text is None:
            return False
        self.logger.info(text)
        return True

    def _due(self, key: str, text: str):
        # The text to log now (with the count of the lines dropped since the last), or None.
        now = self.clock_ns()
        if now < self._next.get(key, now):
            self.dropped += 1
            dropped = self._dropped.get(key)
            if dropped is None:
                self._dropped[key] = [1, now]
            else:
                dropped[0] += 1
            return None
        self._next[key] = now + self.period_ns
        self.logged += 1
        dropped = self._dropped.pop(key, None)
        if dropped is None:
            return text
        count, since = dropped
        return (f'{text} ({count} more like it in the last {(now - since) * 1e-9:.1f} s, '
                f'not logged)')
