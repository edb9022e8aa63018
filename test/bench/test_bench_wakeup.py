"""The wake-up benchmark's lateness on the timer grid, and its command line."""

import json

import pytest

from helpers import ROOT
from orthowrist_ros.bench.wakeup import _summary, timer_lateness
from orthowrist_ros.cli import main

P = 1_000_000  # 1 ms


def test_timer_lateness_on_the_grid():
    assert timer_lateness([], P) == []
    # On time, then 0.3 ms late, then on time again: the grid does not move.
    assert timer_lateness([0, P, 2 * P + 300_000, 3 * P], P) == [0, 0, 300_000, 0]


def test_a_late_callback_counts_once_and_the_skipped_ticks_are_not_cycles():
    # Tick 1 runs 2.4 ms late (at 3.4 ms): rcl skips ticks 2 and 3, the next falls due at 4 ms.
    late = timer_lateness([0, 3_400_000, 4_000_000, 5_100_000], P)
    assert late == [0, 2_400_000, 0, 100_000]
    s = _summary(late, P)
    assert s['cycles'] == 4 and s['max_ms'] == pytest.approx(2.4)
    assert s['later_than_percent']['period'] == 25.0
    assert s['later_than_percent']['0.25_ms'] == 25.0  # 0.1 ms is not


def test_a_timer_that_rephases_after_a_late_call_is_on_time_again():
    # The EventsExecutor's timer goes on from the late call (3.4 ms): 4.4, 5.4 are on time.
    assert timer_lateness([0, P, 3_400_000, 4_400_000, 5_450_000], P) == [
        0, 0, 1_400_000, 0, 50_000]


@pytest.mark.ros
def test_bench_wakeup_cli(capfd, monkeypatch, domain_id):
    # capfd, not capsys: the EventsExecutor enables faulthandler, which needs a real stderr.
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    assert main(['bench', 'wakeup', '--duration', '0.3', '--rate', '500', '--json']) == 0
    r = json.loads(capfd.readouterr().out)
    for way in ('timer', 'deadline'):
        assert r[way]['cycles'] > 10
        assert 0.0 <= r[way]['p50_ms'] <= r[way]['p99_ms'] <= r[way]['max_ms']
    assert r['period_ms'] == 2.0 and r['machine']['nproc'] >= 1


def test_gap_summary_shares_of_the_time():
    from orthowrist_ros.bench.wakeup import gap_summary

    ms = 1_000_000
    s = gap_summary([300_000, 2 * ms, 7 * ms], 1000 * ms)
    assert s['max_ms'] == 7.0 and s['span_s'] == 1.0
    assert s['over_0.2_ms'] == {'count': 3, 'time_percent': pytest.approx(0.93)}
    assert s['over_1_ms'] == {'count': 2, 'time_percent': pytest.approx(0.9)}
    assert s['over_5_ms'] == {'count': 1, 'time_percent': pytest.approx(0.7)}
    assert gap_summary([], 0)['over_1_ms'] == {'count': 0, 'time_percent': 0.0}


def test_bench_floor_cli(capsys):
    import os

    cpu = sorted(os.sched_getaffinity(0))[0]
    assert main(['bench', 'floor', '--cpus', str(cpu), '--duration', '0.2', '--json']) == 0
    r = json.loads(capsys.readouterr().out)
    (loop,) = r['loops']
    assert loop['cpu'] == cpu and loop['span_s'] >= 0.2  # the loop runs the whole duration
    assert set(loop) >= {'max_ms', 'over_0.2_ms', 'over_0.5_ms', 'over_1_ms', 'over_5_ms'}


def test_c_floor_tool_builds_and_runs(tmp_path):
    # tools/wakeup_floor.c: the floor without Python (docs/performance.md).
    import shutil
    import subprocess

    cc = shutil.which('cc') or shutil.which('gcc')
    if cc is None:
        pytest.skip('no C compiler')
    src = ROOT / 'tools' / 'wakeup_floor.c'
    exe = tmp_path / 'wakeup_floor'
    subprocess.run([cc, '-O2', '-Wall', '-Werror', '-o', str(exe), str(src)], check=True,
                   timeout=60)
    busy = subprocess.run([str(exe), 'busy', '0.1'], capture_output=True, text=True, timeout=30)
    assert busy.returncode == 0 and 'gaps > 1.0 ms:' in busy.stdout and 'max ' in busy.stdout
    sleep = subprocess.run([str(exe), 'sleep', '0.1'], capture_output=True, text=True,
                           timeout=30)
    assert sleep.returncode == 0 and ' cycles: p50 ' in sleep.stdout
    assert subprocess.run([str(exe), 'nap', '1'], capture_output=True, timeout=30
                          ).returncode == 2
