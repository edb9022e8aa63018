"""The set-point tick grid: which ticks a timer callback owes, after a stall too.

Plain Python, no ROS; integer nanoseconds of the node clock. Ticks lie on an absolute grid
(start + k period), not at the callbacks' times, so the stamps neither drift nor jitter. A
callback that comes late owes the ticks it missed: it returns them oldest first, at most
`max_catch_up` a callback (downstream queues take the burst), until the stream has caught up.
Only a backlog older than `max_backlog` skips ahead to the last tick due, counted in
`skipped`; a clock that jumped (a replay under use_sim_time started over) re-anchors without
counting.
"""

from typing import List


class TickGrid:
    """Ticks due on an absolute grid of `period_ns`, with a bounded catch-up."""

    def __init__(self, period_ns: int, max_backlog_ns: int, max_catch_up: int = 5) -> None:
        """Grid of period_ns [ns]; backlogs beyond max_backlog_ns [ns] are skipped."""
        if period_ns <= 0 or max_catch_up < 1:
            raise ValueError(f'tick period {period_ns} ns and catch-up {max_catch_up} must be '
                             'positive')
        self.period_ns = int(period_ns)
        self.max_backlog_ns = int(max_backlog_ns)
        self.max_catch_up = int(max_catch_up)
        self.next_tick = 0
        self.skipped = 0

    def start(self, now_ns: int) -> None:
        """Start the grid one period after now_ns (a timer created at now_ns fires then)."""
        self.next_tick = now_ns + self.period_ns
        self.skipped = 0

    def due(self, now_ns: int, fresh: bool = False) -> List[int]:
        """Return the ticks [ns] owed at now_ns, oldest first, and move past them.

        fresh: nothing is owed (a stream that starts now): only the last tick due.
        """
        period, tick = self.period_ns, self.next_tick
        if fresh:
            tick += ((now_ns - tick) // period) * period
        elif now_ns - tick > self.max_backlog_ns or tick - now_ns > 2 * period:
            # A stall beyond the backlog, or the clock jumped: on to the last tick due, on
            # the same grid (the timer's phase); only a plausible stall is counted.
            skip = (now_ns - tick) // period
            if 0 < now_ns - tick < 10 * self.max_backlog_ns + 1_000_000_000:
                self.skipped += skip
            tick += skip * period
        end = min(now_ns, tick + (self.max_catch_up - 1) * period)
        ticks = []
        while tick <= end:
            ticks.append(tick)
            tick += period
        self.next_tick = tick
        return ticks
