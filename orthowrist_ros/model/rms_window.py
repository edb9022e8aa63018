"""RMS of signals over a sliding time window [s], O(1) per sample: one signal, or a pair.

Plain Python, no ROS. RmsPair is two RmsWindows fed the same times (the two actuators' torques
of one command), its time bookkeeping done once: the same bits as the two.
"""

import math
from collections import deque
from typing import Deque, Optional, Tuple

from ..errors import InputError


class RmsWindow:
    """RMS of a signal over a sliding time window [s], O(1) per sample.

    Each sample is weighted by the time since the previous one (zero-order hold), so uneven
    sample spacing does not bias the RMS. Floating-point drift of the running sum (it adds and
    subtracts) cannot accumulate: a second sum adds only the samples that arrive after a
    checkpoint, and once every sample from before it has left the window, that sum (of exactly
    the window's samples, in order, with no subtraction) replaces the running one and a new
    checkpoint starts. So the sum is renewed once a window at the cost of one addition per
    sample, not rebuilt in one O(window) pass (a stall of the 1 kHz chain).

    Memory is bounded whatever the samples' times: a sample at the previous one's time (a
    repeated stamp; it has no weight) is taken without a new entry, exactly; and once the window
    holds MAX_SAMPLES entries a sample joins the newest entry when both fall in the same
    quantum of window / MAX_SAMPLES seconds (their weights and sums added, the entry leaving at
    its newest time), so at most about 2 MAX_SAMPLES entries are held. Up to MAX_SAMPLES
    samples per window (a 1 s window at up to 8 kHz, 8 s at 1 kHz) nothing is merged and the
    RMS is unchanged; beyond, a merged entry stays in the window at most one quantum longer
    than its oldest part would, a relative error of the window's weight below 1 / MAX_SAMPLES.
    """

    MAX_SAMPLES = 8192  # entries before samples of one quantum share one

    def __init__(self, window: float) -> None:
        """Start empty with a window of `window` seconds (> 0)."""
        if not (math.isfinite(window) and window > 0.0):
            raise InputError(f'RMS window must be positive and finite, got {window}')
        self.window = float(window)
        self._quantum = self.window / self.MAX_SAMPLES
        self._samples: Deque[Tuple[float, float, float]] = deque()  # (t, weight, w x^2)
        self._sum = 0.0
        self._weight = 0.0
        self._last_t: Optional[float] = None
        self._last_x2 = 0.0
        self._fresh = self._fresh_weight = 0.0  # sums of the samples since the checkpoint
        self._before = 0  # samples from before the checkpoint still in the window

    def reset(self) -> None:
        """Forget every sample."""
        self._samples.clear()
        self._sum = self._weight = 0.0
        self._last_t = None
        self._last_x2 = 0.0
        self._fresh = self._fresh_weight = 0.0
        self._before = 0

    def add(self, t: float, x: float) -> float:
        """Add sample x at time t [s] (non-decreasing) and return the current RMS."""
        last, window = self._last_t, self.window
        if last is None or not (last <= t and t - window < t):
            # First sample, time went backwards (e.g. a replayed clock), or a time the window
            # cannot hold (NaN never leaves it; inf, or t - window == t, empties it): restart.
            self.reset()
            self._last_t = t
            self._samples.append((t, 0.0, 0.0))
            self._before = 1  # the checkpoint: now
            self._last_x2 = x * x
            return abs(x)
        dt = t - last
        if window < dt:  # min(t - last, window), the same bits
            dt = window
        self._last_t = t
        s = dt * x * x
        samples = self._samples
        if dt == 0.0:
            pass  # a repeated time: no weight, nothing to hold (the newest entry is at t)
        elif len(samples) < self.MAX_SAMPLES or len(samples) <= self._before or (
                samples[-1][0] // self._quantum != t // self._quantum):
            samples.append((t, dt, s))
        else:
            # Full, and the newest entry (after the checkpoint: its sums are in the fresh
            # ones) is of this quantum: the sample joins it.
            _, w, s0 = samples[-1]
            samples[-1] = (t, w + dt, s0 + s)
        total = self._sum + s
        weight = self._weight + dt
        self._fresh += s
        self._fresh_weight += dt
        start = t - window
        # The newest sample (t > start) stays: the window is never empty here, and `_before`
        # never reaches zero outside this loop.
        while samples[0][0] <= start:
            _, w, s = samples.popleft()
            total -= s
            weight -= w
            self._before -= 1
            if not self._before:
                # Only samples since the checkpoint remain: their plain sum replaces the
                # running one; the next checkpoint is now.
                total, weight = self._fresh, self._fresh_weight
                self._fresh = self._fresh_weight = 0.0
                self._before = len(samples)
        self._sum, self._weight = total, weight
        self._last_x2 = x2 = x * x
        # self.value, inline.
        if weight <= 0.0:
            return math.sqrt(x2)
        return math.sqrt((0.0 if 0.0 > total else total) / weight)  # max(total, 0.0)

    @property
    def value(self) -> float:
        """Current RMS (the last sample's magnitude until the window holds any time)."""
        if self._weight <= 0.0:
            return math.sqrt(self._last_x2) if self._last_t is not None else 0.0
        return math.sqrt(max(self._sum, 0.0) / self._weight)


class RmsPair:
    """Two RmsWindows of one window fed the same sample times: add(t, x1, x2), the same bits.

    Every branch of RmsWindow.add depends on the times only, so the two windows hold entries
    of the same times and weights; an entry here is (t, weight, w x1^2, w x2^2).
    """

    MAX_SAMPLES = RmsWindow.MAX_SAMPLES

    def __init__(self, window: float) -> None:
        """Start empty with a window of `window` seconds (> 0)."""
        if not (math.isfinite(window) and window > 0.0):
            raise InputError(f'RMS window must be positive and finite, got {window}')
        self.window = float(window)
        self._quantum = self.window / self.MAX_SAMPLES
        self._samples: Deque[Tuple[float, float, float, float]] = deque()
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self._samples.clear()
        self._sum1 = self._sum2 = self._weight = 0.0
        self._last_t: Optional[float] = None
        self._last1 = self._last2 = 0.0  # the last samples' squares
        self._fresh1 = self._fresh2 = self._fresh_weight = 0.0
        self._before = 0

    def add(self, t: float, x1: float, x2: float) -> Tuple[float, float]:
        """Add samples x1, x2 at time t [s] (non-decreasing); return the current two RMS."""
        last, window = self._last_t, self.window
        if last is None or not (last <= t and t - window < t):
            # As RmsWindow.add: a first sample, time back, or a time the window cannot hold.
            self.reset()
            self._last_t = t
            self._samples.append((t, 0.0, 0.0, 0.0))
            self._before = 1
            self._last1, self._last2 = x1 * x1, x2 * x2
            return abs(x1), abs(x2)
        dt = t - last
        if window < dt:
            dt = window
        self._last_t = t
        s1 = dt * x1 * x1
        s2 = dt * x2 * x2
        samples = self._samples
        if dt == 0.0:
            pass
        elif len(samples) < self.MAX_SAMPLES or len(samples) <= self._before or (
                samples[-1][0] // self._quantum != t // self._quantum):
            samples.append((t, dt, s1, s2))
        else:
            _, w, a1, a2 = samples[-1]
            samples[-1] = (t, w + dt, a1 + s1, a2 + s2)
        total1 = self._sum1 + s1
        total2 = self._sum2 + s2
        weight = self._weight + dt
        self._fresh1 += s1
        self._fresh2 += s2
        self._fresh_weight += dt
        start = t - window
        while samples[0][0] <= start:
            _, w, a1, a2 = samples.popleft()
            total1 -= a1
            total2 -= a2
            weight -= w
            self._before -= 1
            if not self._before:
                total1, total2, weight = self._fresh1, self._fresh2, self._fresh_weight
                self._fresh1 = self._fresh2 = self._fresh_weight = 0.0
                self._before = len(samples)
        self._sum1, self._sum2, self._weight = total1, total2, weight
        self._last1 = y1 = x1 * x1
        self._last2 = y2 = x2 * x2
        if weight <= 0.0:
            return math.sqrt(y1), math.sqrt(y2)
        return (math.sqrt((0.0 if 0.0 > total1 else total1) / weight),
                math.sqrt((0.0 if 0.0 > total2 else total2) / weight))

    @property
    def values(self) -> Tuple[float, float]:
        """The current two RMS (RmsWindow.value of each)."""
        if self._weight <= 0.0:
            if self._last_t is None:
                return 0.0, 0.0
            return math.sqrt(self._last1), math.sqrt(self._last2)
        w = self._weight
        return math.sqrt(max(self._sum1, 0.0) / w), math.sqrt(max(self._sum2, 0.0) / w)
