"""A plan's own time: s [s] advancing at the rate s' [-], with jerk-limited rate changes.

Plain Python, no ROS; times [s] on the node clock, passed in. trajectory_node samples its plan
at s; a pause, a stop or a resume changes s' (to 0 or 1) along a jerk-limited profile of
moves.time_scaling (profiles.plan_velocity_change: ruckig or its bounded fallback), so
the set-points slow down and speed up smoothly instead of jumping. A clock that jumped is
taken up with `rebase`: the plan continues from its present time.
"""

from typing import Optional, Tuple

from .moves import time_scaling


class PathTime:
    """Plan time s and its rate s', advanced to explicit times; at most one rate change on."""

    def __init__(self) -> None:
        """Start at s = 0 with s' = 1."""
        self.reset()

    def reset(self) -> None:
        """Back to s = 0, s' = 1, no rate change, no previous time."""
        self.s = 0.0
        self.rate = 1.0
        self._change: Optional[Tuple[float, object, str]] = None  # (start, profile, why)
        self._last: Optional[float] = None

    @property
    def changing(self) -> Optional[str]:
        """Why the rate is changing now (e.g. 'pause'), or None."""
        return None if self._change is None else self._change[2]

    def acceleration(self, now: float) -> float:
        """Return the rate's derivative s'' [1/s] at time now (0 without a rate change)."""
        if self._change is None:
            return 0.0
        t0, prof, _ = self._change
        return prof.at_time(now - t0)[2][0]

    def change_rate(self, now: float, target: float, max_acceleration: float,
                    max_jerk: float, why: str) -> bool:
        """Start a change of s' to `target`, asked for at time now; return whether it fell back.

        The change starts where s and s' were last advanced (the last tick, on the plan's own
        time grid, which the clock at a service call is ahead of), else at now.
        max_acceleration [1/s^2] and max_jerk [1/s^3] bound the change; `why` is returned by
        advance() when the change ends at rest.
        """
        start = now if self._last is None else self._last
        prof, fell_back = time_scaling(self.s, self.rate, self.acceleration(start), target,
                                       max_acceleration, max_jerk)
        self._change = (start, prof, why)
        return fell_back

    def rebase(self, last: float) -> None:
        """Take `last` [s] as the time of the last advance: the clock jumped (back, or far on).

        s and s' stay where they are and a rate change under way keeps its progress, so the
        next advance continues the plan from its present time instead of holding it until the
        clock is back past the old times (or leaping ahead by the jump).
        """
        if self._last is None:
            return
        shift = last - self._last
        self._last = last
        if self._change is not None:
            t0, prof, why = self._change
            self._change = (t0 + shift, prof, why)

    def cancel(self) -> None:
        """Drop a rate change under way (the plan ended)."""
        self._change = None

    def advance(self, now: float) -> Tuple[float, float, float, Optional[str]]:
        """Advance to time now; return (s, s', s'', why a change just ended at rest or None)."""
        # Never backwards (the tick grid may re-anchor after a clock jump): s only advances.
        if self._last is not None and now < self._last:
            now = self._last
        dt = 0.0 if self._last is None else now - self._last
        self._last = now
        if self._change is None:
            self.s += self.rate * dt
            return self.s, self.rate, 0.0, None
        t0, prof, why = self._change
        (s,), (rate,), (acc,) = prof.at_time(now - t0)
        self.s, self.rate = s, rate
        rested = None
        if now - t0 >= prof.duration:
            self._change = None
            if rate < 1e-9:  # the profile ends at rest up to rounding
                self.rate = 0.0
                rested = why
        return self.s, self.rate, acc, rested
