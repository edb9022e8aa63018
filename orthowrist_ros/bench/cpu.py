"""CPU and memory of the benchmarked processes: per-callback thread CPU, /proc figures, RSS.

`CallbackCpu` accounts the thread CPU of each node's callbacks in one process. The thread CPU
clock is a system call (CLOCK_THREAD_CPUTIME_ID has no vDSO path), two reads per callback,
eight per cycle of the direct chain; timing every call charged the bench's own accounting to
the steps it measures. So an outermost callback is timed at random
with probability `sample` (its nested, chained steps with it), every call is counted, and a
step's CPU is estimated as its timed calls' mean times its calls: unbiased, and random so
that no periodic work (a 1 Hz report, a collection every N cycles) aliases with the sampling.
"""

import math
import os
import random
import threading
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from ..errors import InputError

SLACK = 'chain_slack'  # CallbackCpu's name for the direct chain's slack slots
SAMPLE = 0.125  # share of the outermost callbacks timed by default
_CLOCK_TICK = os.sysconf('SC_CLK_TCK')
_PAGE = os.sysconf('SC_PAGE_SIZE')


class CallbackCpu:
    """Thread CPU time spent in each node's callbacks (single process), sampled.

    Wraps `callback` of every subscription, timer and service of the nodes, and the step each
    DirectLink hands on to (a chained step runs inside its producer's callback); a callback's
    time excludes the wrapped callbacks it calls, so each step counts only its own work.
    An outermost call is timed with probability `sample` (1.0: every call), drawn from
    `draw` (a seeded random.Random(...).random for a reproducible run); the calls it makes are
    timed with it (each thread's calls nest on their own). `cpu_ns` is the estimated CPU of
    all calls, `calls` counts all of them, `timed` those timed, `max_ns` the longest timed
    call (a sample's: a rare long call may go untimed). Another `sample` of the outermost
    calls is timed whole (`whole_ns`, `whole`: one clock pair, the calls inside untimed), so
    that the direct chain's cycle is measured without the clock reads of the steps inside
    it (each step's own time holds its callees' clock reads; docs/performance.md).
    `rewrap()` picks up entities created later (the recorder subscribes as it discovers).
    """

    def __init__(self, nodes: Sequence, links: Sequence = (), sample: float = SAMPLE,
                 draw: Optional[Callable[[], float]] = None,
                 clock: Callable[[], int] = time.thread_time_ns) -> None:
        """Account the callbacks of `nodes` (and of chained `links`) under their names.

        clock: the CPU clock [ns] (the thread's; a test passes its own).
        """
        if not (isinstance(sample, (int, float)) and 0.0 < sample <= 1.0):
            raise InputError(f'CallbackCpu sample must be in (0, 1], got {sample!r}')
        self.sample = float(sample)
        self._draw = draw if draw is not None else random.random
        self._clock = clock
        self.nodes = list(nodes)
        names = [n.get_name() for n in self.nodes]
        self.timed_ns: Dict[str, int] = {n: 0 for n in names}
        self.calls: Dict[str, int] = {n: 0 for n in names}
        self.timed: Dict[str, int] = {n: 0 for n in names}
        self.max_ns: Dict[str, int] = {n: 0 for n in names}
        # Outermost calls timed whole (their chained steps inside, untimed): one clock pair.
        self.whole_ns: Dict[str, int] = {n: 0 for n in names}
        self.whole: Dict[str, int] = {n: 0 for n in names}
        # Per thread (the bench may spin the recorder on its own thread): [time of wrapped
        # callbacks called by the running one [ns], whether the running outermost call is
        # timed (None outside any)]. Shared, another thread's call nested in the running one
        # and its end could leave it timed for good.
        self._threads = threading.local()
        for hop in links:
            hop.take = self._wrap(hop.consumer.get_name(), hop.take)
        for slack in {hop.slack for hop in links} - {None}:
            # Every slot timer (the first is made at the first cycle, after this) calls it.
            for table in self._tables():
                table.setdefault(SLACK, 0)
            slack.slot_callback = self._wrap(SLACK, slack.slot)
        self.rewrap()

    @property
    def cpu_ns(self) -> Dict[str, float]:
        """Estimated thread CPU [ns] of every call per name: timed mean x calls."""
        return {name: (ns * self.calls[name] / self.timed[name] if self.timed[name] else 0.0)
                for name, ns in self.timed_ns.items()}

    def us_per_call(self, name: str) -> float:
        """Mean thread CPU [us] of one call of `name`'s callbacks (0 when none was timed)."""
        timed = self.timed[name]
        return 1e-3 * self.timed_ns[name] / timed if timed else 0.0

    def whole_us_per_call(self, name: str) -> float:
        """Mean thread CPU [us] of an outermost call of `name`'s, with what it chains (NaN: none).

        Timed with one clock pair and nothing nested timed: the direct chain's whole cycle as
        the trajectory tick's, free of the per-step accounting's own cost inside it.
        """
        whole = self.whole[name]
        return 1e-3 * self.whole_ns[name] / whole if whole else math.nan

    def _tables(self):
        return (self.timed_ns, self.calls, self.timed, self.max_ns, self.whole_ns, self.whole)

    def rewrap(self) -> None:
        """Wrap every entity callback not wrapped yet.

        The direct chain's slack slots (a timer of trajectory_node calling the wrapped
        CycleSlack.slot_callback) are accounted as `chain_slack`: every step's reports and
        watches, not a step.
        """
        for node in self.nodes:
            name = node.get_name()
            cycle = getattr(node, 'timed_callbacks', None)
            for entity in list(node.subscriptions) + list(node.timers) + list(node.services):
                callback = entity.callback
                if getattr(callback, '_bench_cpu', False):
                    continue
                # A chain node's callbacks outside its cycle (trajectory_node's joint_states
                # and action timers, its services) apart: the step's figures are its cycle's.
                account = name
                if cycle is not None and _callback_name(callback) not in cycle:
                    account = f'{name} {OTHER}'
                    for table in self._tables():
                        table.setdefault(account, 0)
                entity.callback = self._wrap(account, callback)

    def reset(self) -> None:
        """Start the accounting window now."""
        for table in self._tables():
            for name in table:
                table[name] = 0

    def _wrap(self, name: str, callback: Callable) -> Callable:
        timed_ns, calls, timed_calls, max_ns = self.timed_ns, self.calls, self.timed, self.max_ns
        whole_ns, whole_calls = self.whole_ns, self.whole
        clock, threads, draw, sample = self._clock, self._threads, self._draw, self.sample
        # Draws in [sample, 2 sample) time an outermost call whole instead (none at 1.0).
        whole_band = sample if sample >= 1.0 else min(1.0, 2.0 * sample)

        # A call is counted as it ends, timed or not: one that a reset() (another thread's)
        # overtakes is the window's, whole, never timed in it without being one of its calls.
        def timed(*args):
            try:
                state = threads.state
            except AttributeError:  # the thread's first call
                state = threads.state = [0, None]
            on = state[1]
            if on is None:  # outermost: drawn
                u = 0.0 if sample >= 1.0 else draw()
                on = u < sample
                if not on:
                    state[1] = False
                    if u < whole_band:  # timed whole: one clock pair, nothing inside timed
                        start = clock()
                        try:
                            return callback(*args)
                        finally:
                            spent = clock() - start
                            state[1] = None
                            calls[name] += 1
                            whole_ns[name] += spent
                            whole_calls[name] += 1
                    try:
                        return callback(*args)
                    finally:
                        state[1] = None
                        calls[name] += 1
            elif not on:  # inside an untimed call
                try:
                    return callback(*args)
                finally:
                    calls[name] += 1
            outer, was = state
            state[0], state[1] = 0, True
            start = clock()
            try:
                return callback(*args)
            finally:
                spent = clock() - start
                own = spent - state[0]
                state[0], state[1] = outer + spent, was
                calls[name] += 1
                timed_ns[name] += own
                timed_calls[name] += 1
                if own > max_ns[name]:
                    max_ns[name] = own
        timed._bench_cpu = True
        return timed


OTHER = '(other callbacks)'  # the name suffix of a chain node's callbacks outside its cycle


def _callback_name(callback: Callable) -> str:
    # The name of what a (guarded, timed) wrapper calls at last.
    while getattr(callback, '__wrapped__', None) is not None:
        callback = callback.__wrapped__
    return getattr(callback, '__name__', '')


def process_cpu_s(pid: int) -> float:
    """Return utime + stime [s] of a process (all its threads)."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _CLOCK_TICK


def rss_mb(pid: int) -> float:
    """Resident set size [MB] of a process."""
    with open(f'/proc/{pid}/statm') as f:
        return int(f.read().split()[1]) * _PAGE / 1e6


class RssSampler:
    """RSS of some processes every `interval` s: start, end, max, least-squares slope."""

    def __init__(self, pids: Dict[str, int], interval: float) -> None:
        """Sample `pids` ({label: pid}) every `interval` seconds."""
        self.pids = pids
        self.interval = interval
        self.samples: List[Tuple[float, Dict[str, float]]] = []
        self._t0 = time.monotonic()
        self._next = self._t0

    def poll(self) -> None:
        """Take a sample when one is due."""
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.interval
        row = {}
        for label, pid in self.pids.items():
            try:
                row[label] = rss_mb(pid)
            except OSError:
                pass
        self.samples.append((now - self._t0, row))

    def result(self, warmup_s: float = 0.0) -> dict:
        """Per process and in total: start, end, max [MB], slope [MB/min] after warmup_s."""
        out = {}
        labels = list(self.pids) + ['total']
        for label in labels:
            series = [(t, sum(r.values()) if label == 'total' else r[label])
                      for t, r in self.samples if label == 'total' or label in r]
            if not series:
                continue
            steady = [(t, v) for t, v in series if t >= warmup_s] or series
            out[label] = {'start_mb': series[0][1], 'end_mb': series[-1][1],
                          'max_mb': max(v for _, v in series),
                          'steady_start_mb': steady[0][1],
                          'growth_after_warmup_mb': steady[-1][1] - steady[0][1],
                          'slope_mb_per_min': _slope(steady) * 60.0,
                          'samples': len(series)}
        return out


def _slope(series: Sequence[Tuple[float, float]]) -> float:
    n = len(series)
    if n < 2:
        return 0.0
    mt = sum(t for t, _ in series) / n
    mv = sum(v for _, v in series) / n
    den = sum((t - mt) ** 2 for t, _ in series)
    return sum((t - mt) * (v - mv) for t, v in series) / den if den > 0 else 0.0
