"""The rate sweep's verdicts, on synthetic runs (bench.pipeline.max_sustained_rate)."""

from orthowrist_ros.bench import pipeline as bp, verdicts


def _run(rate, late_percent, p99_ms, lost=0, slow_topic=False):
    rates = {t: rate for t in bp.TOPICS}
    if slow_topic:
        rates['joint_states'] = 0.9 * rate
    return {'rate_hz_requested': rate, 'rate_hz': dict(rates), 'arrival_rate_hz': dict(rates),
            'cycles': {'late_or_missed_percent': late_percent}, 'lost_total': lost,
            'latency_ms': {'p99': p99_ms}, 'cpu': {'process_cpu_percent': 50.0},
            'realtime': {'cpus': []}}


def test_sweep_separates_the_late_share_from_p99_under_a_period(monkeypatch):
    runs = {250: _run(250, 0.05, 1.0), 500: _run(500, 0.8, 1.5), 1000: _run(1000, 0.9, 0.7),
            1500: _run(1500, 0.5, 0.7, lost=3), 2000: _run(2000, 12.0, 2.3)}
    monkeypatch.setattr(bp, 'run_pipeline_bench', lambda rate, *a, **k: runs[rate])
    r = bp.max_sustained_rate([2000, 250, 1000, 500, 1500], 1.0)
    assert r['highest_sustained_hz'] == 250  # the only one <= 0.1 % late
    assert r['highest_p99_under_period_hz'] == 1000  # 1500 lost messages, 2000 p99 too long
    by_rate = {x['rate_hz']: x for x in r['runs']}
    assert [x['rate_hz'] for x in r['runs']] == [250, 500, 1000, 1500, 2000]
    assert by_rate[500]['p99_under_period'] is True  # 1.5 ms < 2 ms
    assert 'late or missed' in by_rate[1000]['why_not']
    assert '3 lost' in by_rate[1500]['why_not']
    assert 'p99 2.300 ms >= period 0.500 ms' in by_rate[2000]['why_not']


def test_a_rate_not_held_is_not_sustained():
    ok, why = verdicts.sustained(_run(1000, 0.0, 0.5, slow_topic=True), 100.0)
    assert not ok and 'joint_states at 900.0 Hz' in why
