"""The drive's command watchdog: how long commands have been silent while it could listen.

Plain Python, no ROS; times [s] on the node's clock, passed in. A check that itself comes
late (by over half a timeout after the previous one) means the process stalled, and commands
sent meanwhile may still wait in its queue or, in one process, not be sent yet: the silence is
then counted afresh from the end of the stall, once per command (a process late at every check
still stops, a timeout later).
"""

import math
from typing import Optional


class CommandWatchdog:
    """Silence of a command stream, counted only while this process could listen."""

    def __init__(self, timeout: float) -> None:
        """Watch with a command timeout of `timeout` s."""
        self.timeout = timeout
        self.last: Optional[float] = None  # arrival time of the last command
        self._last_check = -math.inf  # time of the last check
        self._listen_from = -math.inf  # end of this process's last stall
        self._afresh_for: Optional[float] = None  # the command that stall was granted for

    def restart(self) -> None:
        """Forget every time noted (the node clock jumped): as new, no command yet."""
        self.last = None
        self._last_check = -math.inf
        self._listen_from = -math.inf
        self._afresh_for = None

    def received(self, now: float) -> None:
        """Note a command arriving at now [s]."""
        self.last = now

    def silence(self, now: float) -> float:
        """How long [s] the commands have been silent at now (inf before the first)."""
        last = self.last
        if (last is not None and last != self._afresh_for
                and now - self._last_check > 0.5 * self.timeout):
            self._listen_from, self._afresh_for = now, last
        self._last_check = now
        return math.inf if last is None else now - max(last, self._listen_from)

    def expired(self, now: float) -> bool:
        """Whether the silence at now exceeds the timeout (a controlled stop is due)."""
        return self.silence(now) > self.timeout
