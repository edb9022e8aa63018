"""Statistics of a stream in fixed memory: count, mean, min, max and quantiles (no ROS).

wrist_bringup's summary reports the latency of every set-point; kept as a list it grew by one
integer per set-point (run for a day, gigabytes). `StreamStats` keeps a fixed-bin histogram
instead: bins of equal *relative* width (edges (1 + RESOLUTION)^2 apart) from
`low` to `high`, an underflow bin below (zero and negative values included) and an overflow
bin above, in an int64 array whose size is fixed at construction. A quantile is the
geometric middle of the bin that holds the sample of its rank, clamped to the exact min and
max (the first and last rank are them): within RESOLUTION (0.5 %) of the exact sample between
low and high; in [0, low) within low / 2 of it (absolute); above high it is the max. Count,
sum, min and max are exact.

Why a histogram and not P^2 (Jain and Chlamtac's five-marker estimator): P^2 keeps one
quantile per estimator with no bound on its error (it depends on the order the samples come
in), where the histogram answers any quantile afterwards with the stated bound whatever the
order, at one log and one increment per sample, and is deterministic.
"""

import math
from array import array
from typing import Optional

RESOLUTION = 0.005  # relative half-width of a bin: quantiles within 0.5 %


class StreamStats:
    """Count, mean, min, max and quantiles of a stream of numbers in fixed memory."""

    def __init__(self, low: float = 1e3, high: float = 1e11,
                 resolution: float = RESOLUTION) -> None:
        """Bins from `low` to `high` (> low > 0) of relative half-width `resolution`.

        The defaults suit latencies in ns: 1 us to 100 s, 1843 bins (15 kB).
        """
        if not (0.0 < low < high and 0.0 < resolution < 0.5):
            raise ValueError(f'need 0 < low < high and 0 < resolution < 0.5, got {low}, '
                             f'{high}, {resolution}')
        self.low, self.high, self.resolution = float(low), float(high), float(resolution)
        self._log_ratio = 2.0 * math.log1p(resolution)  # bin edges (1 + r)^2 apart
        self._log_low = math.log(low)
        self.bins = int(math.ceil(math.log(high / low) / self._log_ratio))
        # [0]: below low; [1 .. bins]: the log bins; [bins + 1]: at or above high.
        self._counts = array('q', bytes(8 * (self.bins + 2)))
        self.count = 0
        self.total = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add(self, x: float) -> None:
        """Add one sample (finite)."""
        self.count += 1
        self.total += x
        if x < self.min:
            self.min = x
        if x > self.max:
            self.max = x
        if x < self.low:
            k = 0
        elif x >= self.high:
            k = self.bins + 1
        else:
            k = 1 + min(self.bins - 1, int((math.log(x) - self._log_low) / self._log_ratio))
        self._counts[k] += 1

    @property
    def mean(self) -> float:
        """Mean of the samples (NaN before the first)."""
        return self.total / self.count if self.count else math.nan

    def quantile(self, p: float) -> float:
        """Sample of rank round(p (count - 1)) (0 <= p <= 1), within the resolution; NaN if none.

        The rank is the nearest-rank rule of a sorted list: sorted(x)[round(p (n - 1))].
        """
        if not self.count:
            return math.nan
        rank = min(self.count - 1, max(0, int(round(p * (self.count - 1)))))
        if rank == 0:
            return self.min
        if rank == self.count - 1:
            return self.max
        seen = 0
        for k, c in enumerate(self._counts):
            seen += c
            if seen > rank:
                break
        if k == 0:
            value = 0.5 * self.low  # below low: within low / 2 of a sample in [0, low)
        elif k == self.bins + 1:
            value = self.max
        else:
            # The bin's geometric middle: within the resolution of anything in it.
            value = math.exp(self._log_low + (k - 0.5) * self._log_ratio)
        return min(self.max, max(self.min, value))

    def nbytes(self) -> int:
        """Memory of the histogram's counts [bytes] (fixed at construction)."""
        return self._counts.itemsize * len(self._counts)


def percentile_ms(stats: Optional[StreamStats]) -> dict:
    """p50, p99, max [ms] and count of latencies in ns, as wrist_bringup's summary has them."""
    if stats is None or not stats.count:
        return {'p50': math.nan, 'p99': math.nan, 'max': math.nan, 'count': 0}
    return {'p50': stats.quantile(0.50) * 1e-6, 'p99': stats.quantile(0.99) * 1e-6,
            'max': stats.max * 1e-6, 'count': stats.count}
