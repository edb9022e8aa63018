"""The set-point tick grid: which ticks a timer callback owes, after a stall too.

Plain Python, no ROS; integer nanoseconds of the node clock. Ticks lie on an absolute grid
(start + k period), not at the callbacks' times, so the stamps neither drift nor jitter. A
callback that comes late owes the ticks it missed: it returns them oldest first, at most
`max_catch_up` a callback, on a clock coarser than the grid the ticks one step of the clock
brings and max_catch_up - 1 more (downstream queues take the burst), until the stream has
caught up. The clock's step is the smallest advance of the last STEP_WINDOW callbacks: a
coarse clock (a /clock of 100 Hz under a 1 kHz grid) brings 10 ticks a callback, every
callback, where a stall brings many once. Only a backlog older than
`max_backlog` skips ahead to the last tick due, counted in `skipped`; so does a clock step
above `max_step_ticks` periods (`coarse` says so). A clock that jumped (back by over two
periods, or forward by more than a stall could be: a replay under use_sim_time started over,
sim time switched on or off) re-anchors on the last tick due without counting a skip; the
jump is counted in `jumps`, its size in `last_jump_ns`.
"""

from typing import List, Optional

from ..errors import InputError

# Callbacks whose smallest clock advance is the clock's step.
STEP_WINDOW = 8
# Ticks one step of the clock may bring and still be caught up on, beyond max_catch_up: half
# the command queues' depth (interface.COMMAND_DEPTH). A coarser clock skips, counted.
MAX_STEP_TICKS = 50


class TickGrid:
    """Ticks due on an absolute grid of `period_ns`, with a bounded catch-up."""

    def __init__(self, period_ns: int, max_backlog_ns: int, max_catch_up: int = 5,
                 max_step_ticks: int = MAX_STEP_TICKS) -> None:
        """Grid of period_ns [ns]; backlogs beyond max_backlog_ns [ns] are skipped."""
        if period_ns <= 0 or max_catch_up < 1 or max_step_ticks < 1:
            raise InputError(f'tick period {period_ns} ns, catch-up {max_catch_up} and step '
                             f'{max_step_ticks} ticks must be positive')
        self.period_ns = int(period_ns)
        self.max_backlog_ns = int(max_backlog_ns)
        self.max_catch_up = int(max_catch_up)
        self.max_step_ticks = int(max_step_ticks)
        self.next_tick = 0
        self.skipped = 0
        self.jumps = 0  # clock jumps re-anchored on (not counted as skipped)
        self.last_jump_ns = 0  # the last jump: now - the tick it expected next [ns]
        self._last_now: Optional[int] = None
        self._advances: List[int] = []  # the clock's last positive advances [ns]
        self.step_ns = 0  # the clock's step: the smallest of them [ns] (0: none yet)

    @property
    def coarse(self) -> bool:
        """Whether the clock steps by more than max_step_ticks periods (the stream skips)."""
        return self.step_ns > self.max_step_ticks * self.period_ns

    def start(self, now_ns: int) -> None:
        """Start the grid one period after now_ns (a timer created at now_ns fires then)."""
        self.next_tick = now_ns + self.period_ns
        self.skipped = 0
        self._last_now = None
        self._advances = []
        self.step_ns = 0

    def _step(self, now_ns: int) -> int:
        # Note the clock's advance since the previous callback; return the clock's step.
        last, self._last_now = self._last_now, now_ns
        if last is not None and now_ns > last:
            advances = self._advances
            advances.append(now_ns - last)
            if len(advances) > STEP_WINDOW:
                del advances[0]
            self.step_ns = min(advances)
        return self.step_ns

    def due(self, now_ns: int, fresh: bool = False) -> List[int]:
        """Return the ticks [ns] owed at now_ns, oldest first, and move past them.

        fresh: nothing is owed (a stream that starts now): only the last tick due.
        """
        period, tick = self.period_ns, self.next_tick
        step = self._step(now_ns)
        if fresh:
            tick += ((now_ns - tick) // period) * period
        elif tick - now_ns > 2 * period or (
                now_ns - tick >= 10 * self.max_backlog_ns + 1_000_000_000):
            # The clock jumped: on to the last tick due, on the same grid (the timer's phase).
            self.jumps += 1
            self.last_jump_ns = now_ns - tick
            tick += ((now_ns - tick) // period) * period
            self._last_now, self._advances, self.step_ns = now_ns, [], 0
        elif now_ns - tick > self.max_backlog_ns or self.coarse and now_ns > tick:
            # A stall beyond the backlog, or a clock too coarse to catch up with: on to the
            # last tick due, the ticks in between counted.
            skip = (now_ns - tick) // period
            self.skipped += skip
            tick += skip * period
        # One step of the clock brings step // period ticks: the callback owes them and up to
        # max_catch_up - 1 more (max_catch_up on a clock as fine as the grid).
        burst = self.max_catch_up + min(max(step // period - 1, 0), self.max_step_ticks)
        end = min(now_ns, tick + (burst - 1) * period)
        ticks = []
        while tick <= end:
            ticks.append(tick)
            tick += period
        self.next_tick = tick
        return ticks
