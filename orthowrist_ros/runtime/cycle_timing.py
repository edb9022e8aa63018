"""Timing statistics of a node's cycle, as controller_manager reports them.

Each cycle of a chain node (trajectory_node's tick, the set-point, joint command or torque
command callback of ik_node, dynamics_node and motor_node or, in the direct chain, their
`take` of the value handed on, motor_node's own tick while it holds) is timed by two
monotonic clock reads around its callback (NodeBase.guarded). A cycle costs
`CycleTiming.add`: two stores into preallocated arrays, a counter and two comparisons, no
allocation. At each diagnostics report `take` turns the window since the last report into
statistics (numpy, off the control path): the periodicity (the intervals between the cycles'
starts: mean, standard deviation, p99, max, and the mean rate) and the execution time (mean,
standard deviation, p99, max), over the last CAPACITY cycles of the window at most; the
deadline misses (an execution longer than `timing.deadline`) and the largest execution are
counted exactly over every cycle. In bringup's direct chain a step's execution includes the
steps it hands its output to (trajectory_node's tick is the whole cycle's).

`timing_level` judges them against the warn / error thresholds (TIMING_SPECS): the period's
standard deviation (jitter), the mean execution time (controller_manager's execution_time
mean) and the fraction of the window's cycles that missed the deadline.
"""

import math
from array import array
from dataclasses import dataclass
from time import perf_counter_ns
from typing import Any, Callable, Mapping, Optional, Tuple

import numpy as np

from ..interface import ERROR, OK, WARN
from .parameters import Spec

CAPACITY = 4096  # cycles a window's statistics cover at most (2 s at 1 kHz; a power of 2)

# Declared once; every chain node adds them to its own parameters.
TIMING_SPECS = (
    Spec('timing.deadline', 0.001, 'A cycle whose execution takes longer is a deadline miss '
         '[s] (the 1 kHz period; 1 / rate for another set-point rate)', 1e-5, 10.0),
    Spec('timing.period_jitter.warn', 0.001, "WARN when the cycle period's standard "
         'deviation over a report exceeds this [s]', 0.0, 10.0),
    Spec('timing.period_jitter.error', 0.005, "ERROR when the cycle period's standard "
         'deviation over a report exceeds this [s]', 0.0, 10.0),
    Spec('timing.execution_time.warn', 0.0005, 'WARN when the mean execution time of a '
         "report's cycles exceeds this [s]", 0.0, 10.0),
    Spec('timing.execution_time.error', 0.001, 'ERROR when the mean execution time of a '
         "report's cycles exceeds this [s]", 0.0, 10.0),
    Spec('timing.deadline_misses.warn', 0.05, 'WARN when more than this fraction of a '
         "report's cycles missed the deadline [-]", 0.0, 1.0),
    Spec('timing.deadline_misses.error', 0.25, 'ERROR when more than this fraction of a '
         "report's cycles missed the deadline [-]", 0.0, 1.0),
)


@dataclass(frozen=True)
class TimingStats:
    """One report window's statistics; periods and executions in seconds, rate in Hz.

    cycles: cycles in the window; covered: those the period and execution statistics cover
    (the last CAPACITY); periods: intervals covered (the first cycle of a run has none);
    misses: executions over the deadline in the window (exact).
    """

    cycles: int
    covered: int
    periods: int
    period_mean: float
    period_std: float
    period_p99: float
    period_max: float
    rate_mean: float
    execution_mean: float
    execution_std: float
    execution_p99: float
    execution_max: float
    misses: int


class CycleTiming:
    """Cycle start and execution times of one node, in fixed memory (module doc)."""

    __slots__ = ('_starts', '_execs', '_mask', '_n', '_prev_start', '_deadline_ns',
                 'misses', 'misses_total', 'cycles_total', 'max_ns', 'max_total_ns')

    def __init__(self, deadline: float = 0.001, capacity: int = CAPACITY) -> None:
        """Hold `capacity` cycles (a power of 2); a cycle over `deadline` [s] is a miss."""
        if capacity <= 0 or capacity & (capacity - 1):
            raise ValueError(f'capacity must be a power of 2, got {capacity}')
        self._starts = array('q', bytes(8 * capacity))
        self._execs = array('q', bytes(8 * capacity))
        self._mask = capacity - 1
        self._n = 0  # cycles in the window
        self._prev_start: Optional[int] = None  # the last start of the window before
        self.set_deadline(deadline)
        self.misses = 0
        self.misses_total = 0
        self.cycles_total = 0
        self.max_ns = 0  # largest execution of the window [ns]
        self.max_total_ns = 0

    @property
    def deadline(self) -> float:
        """The deadline [s] the cycles are checked against now."""
        return self._deadline_ns * 1e-9

    def set_deadline(self, deadline: float) -> None:
        """Set the deadline [s] the next cycles are checked against."""
        self._deadline_ns = int(round(deadline * 1e9))

    def add(self, start: int, end: int) -> None:
        """Add one cycle: its start and end [ns] on a monotonic clock (the per-cycle cost)."""
        n = self._n
        i = n & self._mask
        e = end - start
        self._starts[i] = start
        self._execs[i] = e
        self._n = n + 1
        if e > self._deadline_ns:
            self.misses += 1
        if e > self.max_ns:
            self.max_ns = e

    def take(self) -> TimingStats:
        """Return the window's statistics and start a new window."""
        n = self._n
        covered = min(n, self._mask + 1)
        first = n - covered
        order = (np.arange(first, n, dtype=np.int64) & self._mask) if covered else None
        starts = np.frombuffer(self._starts, dtype=np.int64)[order] if covered else \
            np.zeros(0, dtype=np.int64)
        execs = np.frombuffer(self._execs, dtype=np.int64)[order] * 1e-9 if covered else \
            np.zeros(0)
        if first == 0 and self._prev_start is not None and covered:
            starts = np.concatenate(([self._prev_start], starts))
        periods = np.diff(starts) * 1e-9
        stats = TimingStats(
            cycles=n, covered=covered, periods=len(periods),
            period_mean=_mean(periods), period_std=_std(periods),
            period_p99=_p99(periods), period_max=_max(periods),
            rate_mean=1.0 / _mean(periods) if len(periods) and _mean(periods) > 0.0
            else math.nan,
            execution_mean=_mean(execs), execution_std=_std(execs), execution_p99=_p99(execs),
            execution_max=self.max_ns * 1e-9 if n else math.nan, misses=self.misses)
        if covered:
            self._prev_start = int(starts[-1])
        self.cycles_total += n
        self.misses_total += self.misses
        self.max_total_ns = max(self.max_total_ns, self.max_ns)
        self._n = 0
        self.misses = 0
        self.max_ns = 0
        return stats


def _mean(x: np.ndarray) -> float:
    return float(x.mean()) if len(x) else math.nan


def _std(x: np.ndarray) -> float:
    return float(x.std()) if len(x) else math.nan


def _p99(x: np.ndarray) -> float:
    # The nearest rank of a sorted list, as StreamStats.quantile.
    if not len(x):
        return math.nan
    return float(np.sort(x)[min(len(x) - 1, int(round(0.99 * (len(x) - 1))))])


def _max(x: np.ndarray) -> float:
    return float(x.max()) if len(x) else math.nan


def timing_level(stats: TimingStats, params: Mapping[str, Any]) -> Tuple[int, str]:
    """Return (level, reason) of a window against the thresholds of TIMING_SPECS in params."""
    if not stats.cycles:
        return OK, 'no cycle since the last report'
    checks = (
        ('period jitter', stats.period_std, 'timing.period_jitter', 1e3, 'ms'),
        ('mean execution time', stats.execution_mean, 'timing.execution_time', 1e6, 'us'),
        ('deadline misses', stats.misses / stats.cycles, 'timing.deadline_misses', 100.0, '%'),
    )
    for level, suffix in ((ERROR, 'error'), (WARN, 'warn')):
        over = [f'{what} {value * scale:.4g} {unit} > {params[f"{name}.{suffix}"] * scale:.4g}'
                f' {unit}' for what, value, name, scale, unit in checks
                if value == value and value > params[f'{name}.{suffix}']]
        if over:
            return level, ', '.join(over)
    return OK, 'within the thresholds'


def timing_values(stats: TimingStats, timing: CycleTiming, deadline: float) -> dict:
    """Return a `<node>: timing` status's key-values (ms for periods, us for executions)."""
    return {
        'cycles': stats.cycles, 'covered_cycles': stats.covered,
        'periodicity.mean_hz': stats.rate_mean,
        'period.mean_ms': stats.period_mean * 1e3,
        'period.standard_deviation_ms': stats.period_std * 1e3,
        'period.p99_ms': stats.period_p99 * 1e3, 'period.max_ms': stats.period_max * 1e3,
        'execution_time.mean_us': stats.execution_mean * 1e6,
        'execution_time.standard_deviation_us': stats.execution_std * 1e6,
        'execution_time.p99_us': stats.execution_p99 * 1e6,
        'execution_time.max_us': stats.execution_max * 1e6,
        'deadline_ms': deadline * 1e3, 'deadline_misses': stats.misses,
        'deadline_misses_total': timing.misses_total, 'cycles_total': timing.cycles_total,
        'execution_time.max_total_us': timing.max_total_ns * 1e-3,
    }


def timing_message(stats: TimingStats, reason: str) -> str:
    """Return the status message: the rate, the jitter, the execution, the misses."""
    if not stats.cycles:
        return reason
    return (f'{stats.rate_mean:.1f} Hz, period sd {stats.period_std * 1e3:.3f} ms, execution '
            f'mean {stats.execution_mean * 1e6:.0f} us p99 {stats.execution_p99 * 1e6:.0f} us '
            f'max {stats.execution_max * 1e6:.0f} us, {stats.misses} deadline misses: '
            f'{reason}')


def timed_guarded(callback: Callable, on_fault: Callable[[str], None],
                  timing: CycleTiming) -> Callable:
    """Wrap a cycle's callback as guard.guarded does, and time it into `timing`."""
    clock, add = perf_counter_ns, timing.add

    def wrapper(*args: Any) -> Any:
        start = clock()
        try:
            return callback(*args)
        except Exception as exc:  # the last line: the node never dies of a callback
            on_fault(f'{callback.__name__} raised {type(exc).__name__}: {exc}')
        finally:
            add(start, clock())
        return None
    wrapper.__name__ = callback.__name__
    wrapper.__wrapped__ = callback
    return wrapper
