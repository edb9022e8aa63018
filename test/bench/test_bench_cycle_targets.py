"""The chained cycle's targets on synthetic runs (bench.verdicts.cycle_targets)."""

import math

from orthowrist_ros.bench import verdicts as bp


def _run(p99_ratio=1.5, late_pp=0.05, process=40.0, probe=6.0, steps=(50.0, 30, 40, 55)):
    nodes = {name: {'cpu_percent': us / 10.0, 'us_per_call': us, 'calls': 1000}
             for name, us in zip(bp.STEPS, steps)}
    nodes['bench_probe'] = {'cpu_percent': probe}
    return {'cpu': {'process_cpu_percent': process, 'nodes': nodes},
            'floor': {'p99_ratio': p99_ratio, 'late_difference_pp': late_pp}}


def test_all_met():
    met, why = bp.cycle_targets(_run())
    assert all(met.values()) and why == ''
    fig = bp.cycle_figures(_run())
    assert fig['pipeline_cpu_percent'] == 34.0 and fig['cycle_us'] == 175.0
    assert fig['motor_us'] == 55.0


def test_each_target_missed_alone_names_itself():
    cases = {'p99_ratio': _run(p99_ratio=2.01), 'late_difference_pp': _run(late_pp=0.11),
             'pipeline_cpu_percent': _run(probe=4.9),
             'cycle_us': _run(steps=(100.0, 60, 40, 55)), 'motor_us': _run(steps=(40, 30, 40, 61))}
    for name, r in cases.items():
        met, why = bp.cycle_targets(r)
        assert [k for k, ok in met.items() if not ok] == [name], (name, met)
        assert why.startswith(name), why


def test_missing_or_nan_figures_miss():
    r = _run(p99_ratio=math.nan)
    del r['cpu']['nodes']['motor_node']
    met, why = bp.cycle_targets(r)
    assert not met['p99_ratio'] and not met['cycle_us'] and not met['motor_us']
    assert met['pipeline_cpu_percent'] and 'motor_us nan' in why


def test_a_run_without_process_cpu_misses_the_cpu_target():
    # A multiprocess run has no one-process CPU: its figure is NaN, the target missed.
    r = _run()
    del r['cpu']['process_cpu_percent']
    met, why = bp.cycle_targets(r)
    assert not met['pipeline_cpu_percent'] and 'pipeline_cpu_percent nan' in why


def test_the_direct_chain_is_judged_by_its_tick_timed_whole():
    # The steps' own times each hold the clock reads of the steps they chain: with the direct
    # chain the cycle is the trajectory tick timed whole (one clock pair), the sum reported.
    r = _run(steps=(90.0, 60, 70, 55))  # 275 us summed
    r['chain'] = 'direct'
    r['cpu']['nodes']['trajectory_node']['whole_us_per_call'] = 240.0
    fig = bp.cycle_figures(r)
    assert fig['cycle_us'] == 240.0 and fig['steps_sum_us'] == 275.0
    assert bp.cycle_targets(r)[0]['cycle_us']
    # Over topics the tick holds its own step only: the sum; no whole figure: the sum too.
    r['chain'] = 'topics'
    assert bp.cycle_figures(r)['cycle_us'] == 275.0 and not bp.cycle_targets(r)[0]['cycle_us']
    r['chain'] = 'direct'
    r['cpu']['nodes']['trajectory_node']['whole_us_per_call'] = math.nan
    assert bp.cycle_figures(r)['cycle_us'] == 275.0
