"""What a pipeline benchmark's run says: against the floor, the cycle's targets, sustained or not.

Pure functions of the result dicts of pipeline.run_pipeline_bench (no ROS, nothing run here):
`versus_floor` puts a run beside the bare floor chain's, `cycle_figures` and `cycle_targets`
give the chained cycle's cost and whether it meets CYCLE_TARGETS, `sustained` whether a run
held its rate, `recorder_figures` what the recorder took.
"""

import math
from typing import Dict, Optional, Sequence, Tuple

from .probe import TOPICS


def versus_floor(result: dict, floors: Sequence[dict]) -> dict:
    """Put the pipeline's p99 and late share beside the floor's.

    Against the better of the floor runs before and after (the lower p99, the lower late
    share): a floor run that met a busy moment of the machine must not flatter the pipeline.
    """
    p99 = min(f['latency_ms']['p99'] for f in floors)
    late = min(f['cycles']['late_or_missed_percent'] for f in floors)
    mine_p99 = result['latency_ms']['p99']
    mine_late = result['cycles']['late_or_missed_percent']
    return {'runs': {name: f for name, f in zip(('before', 'after'), floors)},
            'p99_ms': p99, 'late_or_missed_percent': late,
            'pipeline_p99_ms': mine_p99, 'pipeline_late_or_missed_percent': mine_late,
            'p99_ratio': mine_p99 / p99 if p99 > 0 else math.nan,
            'late_difference_pp': mine_late - late,
            'late_ratio': mine_late / late if late > 0 else math.nan}


# The chained cycle's targets (a benchmark's, not a test's): one process, defaults.
CYCLE_TARGETS = {'p99_ratio': 2.0, 'late_difference_pp': 0.1, 'pipeline_cpu_percent': 35.0,
                 'cycle_us': 250.0, 'motor_us': 60.0}
STEPS = ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node')


def cycle_figures(r: dict) -> dict:
    """Return the chained cycle's cost of a single-process run: CPU net of the bench, per step.

    pipeline_cpu_percent: the process's CPU less the probe's callbacks (the bench's own
    readers, not the pipeline's); steps_sum_us: the four steps' own CPU per set-point, summed
    (each holds the clock reads of the steps it chains); cycle_us: with the direct chain the
    trajectory tick timed whole (the cycle, one clock pair: CallbackCpu.whole), else the sum.
    """
    cpu = r['cpu']
    nodes = cpu.get('nodes', {})
    probe = nodes.get('bench_probe', {}).get('cpu_percent', 0.0)
    steps = {n: nodes[n]['us_per_call'] for n in STEPS if nodes.get(n, {}).get('calls')}
    total = sum(steps.values()) if len(steps) == len(STEPS) else math.nan
    whole = nodes.get('trajectory_node', {}).get('whole_us_per_call', math.nan)
    direct = r.get('chain') == 'direct' and whole == whole  # (NaN: none timed whole)
    return {'pipeline_cpu_percent': cpu.get('process_cpu_percent', math.nan) - probe,
            'cycle_us': whole if direct else total, 'steps_sum_us': total,
            'motor_us': steps.get('motor_node', math.nan), 'steps_us': steps}


def cycle_targets(r: dict, targets: Optional[Dict[str, float]] = None
                  ) -> Tuple[Dict[str, bool], str]:
    """Each target of the chained cycle met or not, and what missed, of a --floor run.

    p99 at most 2x the floor's, late share at most the floor's + 0.1 pp, the pipeline at most
    35 % of a core, the cycle at most 250 us of CPU, motor_node at most 60 us per command.
    A figure that is missing or not finite misses its target.
    """
    t = dict(CYCLE_TARGETS, **(targets or {}))
    f, c = r['floor'], cycle_figures(r)
    got = {'p99_ratio': f['p99_ratio'], 'late_difference_pp': f['late_difference_pp'],
           'pipeline_cpu_percent': c['pipeline_cpu_percent'], 'cycle_us': c['cycle_us'],
           'motor_us': c['motor_us']}
    met = {k: bool(got[k] <= t[k]) for k in t}  # NaN compares False: missed
    units = {'p99_ratio': "x the floor's p99", 'late_difference_pp': 'pp late over the floor',
             'pipeline_cpu_percent': '% of a core', 'cycle_us': 'us per cycle',
             'motor_us': 'us per motor command'}
    why = '; '.join(f'{k} {got[k]:.3g} > {t[k]:g} {units[k]}' for k in t if not met[k])
    return met, why


def sustained(r: dict, late_percent: float = 0.1, rate_tolerance: float = 0.01
              ) -> Tuple[bool, str]:
    """Whether a run meets the targets (and why not)."""
    rate = r['rate_hz_requested']
    why = []
    for topic, achieved in r['arrival_rate_hz'].items():
        if not abs(achieved - rate) <= rate_tolerance * rate:
            why.append(f'{topic} at {achieved:.1f} Hz')
    for topic, achieved in r['rate_hz'].items():
        if not abs(achieved - rate) <= rate_tolerance * rate:
            why.append(f'{topic} stamps at {achieved:.1f} Hz')
    if not r['cycles']['late_or_missed_percent'] <= late_percent:
        why.append(f"{r['cycles']['late_or_missed_percent']:.3f} % late or missed")
    if r['lost_total']:
        why.append(f"{r['lost_total']} lost")
    p99 = r['latency_ms']['p99']
    if not p99 < 1e3 / rate:
        why.append(f'p99 {p99:.3f} ms >= period {1e3 / rate:.3f} ms')
    return not why, '; '.join(why)


def recorder_figures(report: dict) -> dict:
    """Return the recorder's counts of a run, and per pipeline topic (its JSON report's)."""
    topics = {name: t for name, t in report.get('topics', {}).items() if name.lstrip('/')
              in TOPICS}
    return {'received': report.get('received'), 'written': report.get('written'),
            'lost': report.get('lost'), 'error': report.get('error'),
            'pipeline_topics': {name: {'received': t['received'], 'written': t['written']}
                                for name, t in topics.items()}}
