"""Wake-up benchmark: how late a periodic callback runs in an otherwise empty rclpy process.

The floor under the pipeline's late cycles: whatever the nodes cost, a cycle cannot be on
time more often than the process is woken on time. Two ways of waking are measured at
`rate_hz` for `duration_s`:

- `timer`: an rclpy timer on a private Context, the executor driven by a spin_once loop (as
  the nodes are run);
- `deadline`: no timer, the loop itself calls spin_once with the time left to the next
  deadline, and runs the cycle when it is due.

Lateness of a cycle is its start minus its due time: for the deadline loop the grid
t0 + k / rate; for the timer a period after the previous due time, with the earliest phase
seen taken as on time (the rcl timer's phase is not observable from Python; see
`timer_lateness` for what a late callback does to it). Reported:
p50, p99, p99.9, max [ms], and the share of cycles later than thresholds (the period, half
of it and 0.25 ms).
"""

import os
import time
from typing import Dict, List, Optional

from .processes import bench_domain, machine


def _summary(lateness_ns: List[int], period_ns: int) -> Dict[str, object]:
    if not lateness_ns:
        return {'cycles': 0}
    late = sorted(lateness_ns)
    n = len(late)

    def pct(p: float) -> float:
        return late[min(n - 1, int(p / 100.0 * n))] * 1e-6

    def share(limit_ns: float) -> float:
        return 100.0 * sum(1 for x in late if x > limit_ns) / n
    return {'cycles': n, 'p50_ms': pct(50), 'p99_ms': pct(99), 'p99_9_ms': pct(99.9),
            'max_ms': late[-1] * 1e-6,
            'later_than_percent': {'period': share(period_ns), 'half_period': share(period_ns / 2),
                                   '0.25_ms': share(250_000)}}


def timer_lateness(starts: List[int], period_ns: int) -> List[int]:
    """Lateness [ns] of timer callbacks started at `starts` [ns], due every `period_ns`.

    Each callback is due a period after the previous one's due time. One later than a period
    passed some ticks, and the timer goes on either on its grid (rcl skips the ticks) or from
    the late call (the EventsExecutor's timers re-phase): it counts once, as late as it was,
    and the next one is due a period after it; a callback before its due time (the grid case)
    is on time and due times go on from it.
    """
    late: List[int] = []
    due = starts[0] if starts else 0
    for s in starts:
        lateness = s - due
        if lateness < 0:
            due, lateness = s, 0
        late.append(lateness)
        due = (s if lateness >= period_ns else due) + period_ns
    return late


def run_wakeup_bench(rate_hz: float = 1000.0, duration_s: float = 10.0,
                     executor: str = 'events', domain_id: Optional[int] = None) -> dict:
    """Measure timer and deadline-loop wake-up lateness; return the figures (JSON-ready)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from ..runtime.spin import make_executor, settle_gc

    period_ns = int(round(1e9 / rate_hz))
    context = Context()
    rclpy.init(context=context, domain_id=bench_domain(domain_id))
    results: Dict[str, object] = {}
    try:
        node = Node('wakeup_bench', context=context)
        ex = make_executor(context, executor)
        ex.add_node(node)
        clock = time.monotonic_ns
        settle_gc()

        # timer
        starts: List[int] = []
        timer = node.create_timer(1.0 / rate_hz, lambda: starts.append(clock()))
        end = time.monotonic() + 0.5
        while time.monotonic() < end:  # warm-up
            ex.spin_once(timeout_sec=0.01)
        starts.clear()
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        node.destroy_timer(timer)
        results['timer'] = _summary(timer_lateness(starts, period_ns), period_ns)
        results['timer']['rate_hz'] = (len(starts) - 1) / ((starts[-1] - starts[0]) * 1e-9) \
            if len(starts) > 1 else 0.0

        # deadline loop
        late = []
        due = clock() + period_ns
        end_ns = clock() + int(duration_s * 1e9)
        while True:
            now = clock()
            if now >= end_ns:
                break
            if now >= due:
                late.append(now - due)
                due += period_ns
                continue
            ex.spin_once(timeout_sec=(due - now) * 1e-9)
        results['deadline'] = _summary(late, period_ns)
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown(timeout_sec=0.5)
    finally:
        rclpy.shutdown(context=context)
    return {'rate_hz': rate_hz, 'duration_s': duration_s, 'executor': executor,
            'period_ms': period_ns * 1e-6, 'machine': machine(), **results}


# --------------------------------------------------------------------------------------------
# The machine's floor: how long a thread that never sleeps goes without running

GAP_THRESHOLDS_MS = (0.2, 0.5, 1.0, 5.0)


def gap_summary(gaps_ns: List[int], span_ns: int) -> Dict[str, object]:
    """Gaps [ns] of a busy loop over span_ns: count and share of the time above each threshold.

    A gap is the time between two consecutive reads of the clock by a loop that does nothing
    else: time the CPU was taken from it (the hypervisor or the kernel). A cycle whose deadline
    falls in a gap longer than a period is late whatever the process does.
    """
    out: Dict[str, object] = {'span_s': span_ns * 1e-9,
                              'max_ms': max(gaps_ns, default=0) * 1e-6}
    for ms in GAP_THRESHOLDS_MS:
        above = [g for g in gaps_ns if g > ms * 1e6]
        out[f'over_{ms:g}_ms'] = {'count': len(above),
                                  'time_percent': 100.0 * sum(above) / span_ns if span_ns else 0.0}
    return out


def busy_gaps(cpu: Optional[int], duration_s: float, floor_ns: int = 100_000
              ) -> Dict[str, object]:
    """Spin for duration_s [s] (on `cpu`, if given) and summarise the gaps over floor_ns."""
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    clock = time.perf_counter_ns
    gaps: List[int] = []
    start = last = clock()
    end = start + int(duration_s * 1e9)
    while last < end:
        now = clock()
        if now - last > floor_ns:
            gaps.append(now - last)
        last = now
    return {'cpu': cpu, **gap_summary(gaps, last - start)}


def run_busy_gap_bench(cpus: List[Optional[int]], duration_s: float = 10.0) -> dict:
    """Busy loops, one process per entry of cpus (None: unpinned), all at once; their gaps.

    Processes, not threads: two Python threads would take the GIL from each other.
    """
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing

    with ProcessPoolExecutor(len(cpus), mp_context=multiprocessing.get_context('spawn')) as pool:
        runs = list(pool.map(busy_gaps, cpus, [duration_s] * len(cpus)))
    return {'duration_s': duration_s, 'loops': runs, 'machine': machine()}
