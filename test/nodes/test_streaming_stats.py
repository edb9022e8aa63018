"""Streaming statistics of wrist_bringup's summary: against numpy, and in fixed memory."""

import math
import tracemalloc

import numpy as np
import pytest

from orthowrist_ros.runtime.streaming_stats import percentile_ms, RESOLUTION, StreamStats


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_quantiles_are_within_the_resolution_of_numpys(seed):
    rng = np.random.default_rng(seed)
    # Latencies in ns: a log-normal body about 0.2 ms with a tail of stalls to 0.3 s.
    x = np.concatenate([rng.lognormal(math.log(2e5), 0.6, 20000),
                        rng.uniform(1e7, 3e8, 200)]).astype(np.int64)
    rng.shuffle(x)
    stats = StreamStats()
    for v in x.tolist():
        stats.add(v)
    ordered = np.sort(x)
    for p in (0.0, 0.01, 0.5, 0.9, 0.99, 0.999, 1.0):
        exact = float(ordered[int(round(p * (len(x) - 1)))])
        assert abs(stats.quantile(p) - exact) <= RESOLUTION * exact, p
        assert abs(stats.quantile(p) - np.percentile(x, 100 * p, method='nearest')) \
            <= RESOLUTION * exact + 1.0, p
    assert stats.count == len(x) and stats.min == x.min() and stats.max == x.max()
    assert stats.mean == pytest.approx(x.mean(), rel=1e-12)
    summary = percentile_ms(stats)
    assert summary['max'] == x.max() * 1e-6 and summary['count'] == len(x)


def test_values_outside_the_bins_keep_their_bounds():
    stats = StreamStats(low=1e3, high=1e6)
    for v in (-5.0, 0.0, 10.0, 500.0, 2e6, 3e7):
        stats.add(v)
    assert stats.quantile(0.0) == -5.0  # the first rank: the exact min
    assert abs(stats.quantile(0.4) - 10.0) <= 500.0  # below low: within low / 2
    assert stats.quantile(1.0) == 3e7
    assert math.isnan(StreamStats().quantile(0.5))
    assert percentile_ms(StreamStats())['count'] == 0


def _held(n):
    # Bytes allocated and still held by a summary holder after n samples (tracemalloc).
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        stats = StreamStats()
        for i in range(n):
            stats.add(100_000 + (i * 7919) % 5_000_000)
        return tracemalloc.get_traced_memory()[0] - before, stats
    finally:
        tracemalloc.stop()


def test_the_holder_does_not_grow_with_the_number_of_samples():
    small, a = _held(10 ** 4)
    large, b = _held(10 ** 5)
    assert (a.count, b.count) == (10 ** 4, 10 ** 5)
    assert a.nbytes() == b.nbytes() < 20_000
    assert abs(large - small) < 1024  # the 9 * 10^4 more latencies kept as a list: ~3 MB


def _summary_held(node, start, n):
    # Bytes still held after n paired torque commands and joint states through the summary's
    # callbacks (stamps 1 ms apart from `start` s, as the 1 kHz chain sends them).
    from orthowrist_ros.wire.codec import joint_state_bytes, torque_command_bytes

    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for k in range(n):
            stamp = divmod(start * 10 ** 9 + k * 10 ** 6, 10 ** 9)
            node.torque_commands_callback(torque_command_bytes(stamp, (0.1, 0.2), (0.0, 0.0),
                                                               (1.0, 2.0)))
            node.joint_states_callback(joint_state_bytes(stamp, (0.1, 0.2, 0.0, 0.0),
                                                         (0.0,) * 4, (1.0, 2.0, 0.0, 0.0)))
        return tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()


def test_the_summary_node_holds_the_same_memory_after_ten_times_the_commands(ros_context):
    # The trial's 2.15 MB/min: one latency kept per set-point. Summary fields unchanged.
    from orthowrist_ros.bringup.wrist_bringup import SummaryNode

    node = SummaryNode(context=ros_context, subscribe=False)
    try:
        start = node.get_clock().now().nanoseconds // 10 ** 9 - 1000
        _summary_held(node, start, 2000)  # past the start-up second: both holders in use
        small = _summary_held(node, start + 10, 10 ** 3)
        large = _summary_held(node, start + 30, 10 ** 4)
        assert abs(large - small) < 16_384  # a list: 9000 more ints, ~0.3 MB
        lat = node.summary()['latency_setpoint_to_torque_ms']
        assert set(lat) == {'p50', 'p99', 'max', 'count'} and lat['count'] > 10 ** 4
    finally:
        node.destroy_node()
