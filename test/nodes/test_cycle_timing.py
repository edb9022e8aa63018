"""Cycle timing statistics (runtime/cycle_timing.py) against numpy, and in the chain's nodes."""

import math
import tracemalloc

import numpy as np
import pytest

from orthowrist_ros.interface import ERROR, OK, WARN
from orthowrist_ros.runtime.cycle_timing import (
    CycleTiming, TIMING_SPECS, timed_guarded, timing_level)

THRESHOLDS = {spec.name: spec.default for spec in TIMING_SPECS}


def _cycles(n, seed=4, period=1_000_000, jitter=50_000, execution=(20_000, 400_000)):
    rng = np.random.default_rng(seed)
    starts = np.cumsum(period + rng.integers(-jitter, jitter, n)) + 10**12
    execs = rng.integers(*execution, n)
    return starts, execs


def _nearest_rank(x, p=0.99):
    return sorted(x)[int(round(p * (len(x) - 1)))]


def test_a_window_against_numpy_and_the_next_window():
    starts, execs = _cycles(1500)
    execs[[10, 700]] = [1_500_000, 2_000_000]  # two over the 1 ms deadline
    timing = CycleTiming(0.001)
    for s, e in zip(starts[:1000], execs[:1000]):
        timing.add(int(s), int(s + e))
    stats = timing.take()
    periods = np.diff(starts[:1000]) * 1e-9
    ex = execs[:1000] * 1e-9
    assert (stats.cycles, stats.covered, stats.periods, stats.misses) == (1000, 1000, 999, 2)
    assert stats.period_mean == pytest.approx(periods.mean(), rel=1e-12)
    assert stats.period_std == pytest.approx(periods.std(), rel=1e-9)
    assert stats.period_p99 == pytest.approx(_nearest_rank(periods), rel=1e-12)
    assert stats.period_max == pytest.approx(periods.max(), rel=1e-12)
    assert stats.rate_mean == pytest.approx(1.0 / periods.mean(), rel=1e-12)
    assert stats.execution_mean == pytest.approx(ex.mean(), rel=1e-12)
    assert stats.execution_std == pytest.approx(ex.std(), rel=1e-9)
    assert stats.execution_p99 == pytest.approx(_nearest_rank(ex), rel=1e-12)
    assert stats.execution_max == pytest.approx(0.002, rel=1e-12)
    # The next window's first period runs from the last start of the one before.
    for s, e in zip(starts[1000:], execs[1000:]):
        timing.add(int(s), int(s + e))
    stats = timing.take()
    assert (stats.cycles, stats.periods, stats.misses) == (500, 500, 0)
    assert stats.period_mean == pytest.approx(np.diff(starts[999:]).mean() * 1e-9, rel=1e-12)
    assert timing.misses_total == 2 and timing.cycles_total == 1500
    assert timing.max_total_ns == 2_000_000
    empty = timing.take()
    assert empty.cycles == 0 and math.isnan(empty.period_mean)
    assert timing_level(empty, THRESHOLDS) == (OK, 'no cycle since the last report')


def test_a_window_longer_than_the_capacity_covers_its_last_cycles_counts_all():
    starts, execs = _cycles(100, execution=(10_000, 20_000))
    execs[3] = 5_000_000  # a miss and the max, outside the covered last 16
    timing = CycleTiming(0.001, capacity=16)
    for s, e in zip(starts, execs):
        timing.add(int(s), int(s + e))
    stats = timing.take()
    assert (stats.cycles, stats.covered, stats.periods, stats.misses) == (100, 16, 15, 1)
    assert stats.period_mean == pytest.approx(np.diff(starts[-16:]).mean() * 1e-9, rel=1e-12)
    assert stats.execution_mean == pytest.approx(execs[-16:].mean() * 1e-9, rel=1e-12)
    assert stats.execution_max == pytest.approx(0.005)
    with pytest.raises(ValueError, match='power of 2'):
        CycleTiming(capacity=100)


def test_levels_against_the_thresholds():
    timing = CycleTiming(0.001)
    clock = [10**12]  # the windows follow each other

    def window(period, execution, n=200, misses=0):
        for k in range(n):
            clock[0] += period
            timing.add(clock[0], clock[0] + (2_000_000 if k < misses else execution))
        return timing_level(timing.take(), THRESHOLDS)
    assert window(1_000_000, 100_000) == (OK, 'within the thresholds')
    level, reason = window(1_000_000, 600_000)
    assert level == WARN and reason.startswith('mean execution time 600 us > 500 us')
    level, reason = window(1_000_000, 100_000, misses=20)  # 10 % missed, mean 0.29 ms
    assert level == WARN and reason == 'deadline misses 10 % > 5 %'
    level, reason = window(1_000_000, 100_000, misses=60)  # 30 %, mean 0.67 ms
    assert level == ERROR and reason == 'deadline misses 30 % > 25 %'
    # Jitter: periods alternating 0.5 and 4.5 ms (sd 2 ms): WARN; 0.5 / 12.5 (6 ms): ERROR.
    for high, want in ((4_500_000, WARN), (12_500_000, ERROR)):
        for k in range(200):
            clock[0] += 500_000 if k % 2 else high
            timing.add(clock[0], clock[0] + 1000)
        level, reason = timing_level(timing.take(), THRESHOLDS)
        assert level == want and reason.startswith('period jitter'), reason


def test_the_cycles_keep_no_memory():
    # 20 000 cycles kept would be 20 000 ints (28 bytes each) and more: only the few
    # counters the timing holds are new.
    timing = CycleTiming(0.001)
    timing.add(0, 1)
    tracemalloc.start()
    try:
        before = tracemalloc.take_snapshot()
        for k in range(20_000):
            timing.add(10**12 + k * 1_000_000, 10**12 + k * 1_000_000 + 50_000)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, 'filename')
                if s.traceback[0].filename.endswith('cycle_timing.py'))
    assert grown < 200, grown
    assert timing.take().cycles == 20_001


def test_a_timed_callback_is_guarded_and_timed_when_it_raises():
    timing = CycleTiming(0.001)
    faults = []

    def tool_setpoint_callback(data):
        if data == b'bad':
            raise RuntimeError('boom')
        return data

    wrapped = timed_guarded(tool_setpoint_callback, faults.append, timing)
    assert wrapped(b'ok') == b'ok' and wrapped(b'bad') is None
    assert faults == ['tool_setpoint_callback raised RuntimeError: boom']
    assert wrapped.__wrapped__ is tool_setpoint_callback
    assert timing.take().cycles == 2


@pytest.mark.ros
def test_ik_node_reports_its_cycles_and_takes_a_new_deadline(ros_context):
    from rclpy.parameter import Parameter

    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.wire.codec import setpoint_bytes

    # Thresholds no host can cross (a loaded one may take more than 1 ms for a callback or
    # jitter between two), so the level says the report's logic, not the host's speed.
    lenient = [Parameter(f'timing.{name}.{level}', value=limit)
               for name, limit in (('period_jitter', 10.0), ('execution_time', 10.0),
                                   ('deadline_misses', 1.0)) for level in ('warn', 'error')]
    node = IkNode(context=ros_context, parameter_overrides=lenient)
    t0 = node.clock_ns()

    def setpoint(k):
        return setpoint_bytes(t0 + 1000 * k, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                              (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), 0.15)
    try:
        sub = next(s for s in node.subscriptions if s.topic_name == '/tool_setpoint')
        for k in range(50):
            sub.callback(setpoint(k))
        report = node.timing_report()
        values = {kv.key: kv.value for kv in report.values}
        assert report.name == 'ik_node: timing' and report.level == bytes([OK])
        assert values['cycles'] == '50' and values['deadline_ms'] == '1'
        assert node.set_parameters([Parameter('timing.deadline', value=1e-5)])[0].successful
        for k in range(50, 60):
            sub.callback(setpoint(k))
        # The window that ran under the old deadline is judged by it; the next by the new.
        assert {kv.key: kv.value for kv in node.timing_report().values}['deadline_ms'] == '1'
        for k in range(60, 70):
            sub.callback(setpoint(k))
        values = {kv.key: kv.value for kv in node.timing_report().values}
        assert values['deadline_ms'] == '0.01' and values['cycles'] == '10'
        assert values['cycles_total'] == '70' and node.published == 70
    finally:
        node.destroy_node()
