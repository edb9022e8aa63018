"""The transport floor measured (floor_chain.py): in this process, or as four processes.

`run_floor` measures the bare 3-hop chain on the pipeline's executor and real-time set-up,
`run_floor_processes` as four processes of their own (the shape of --multiprocess); the probe
measures either exactly as it measures the pipeline (pipeline.py), whose figures are set
against them (verdicts.versus_floor).
"""

import os
import subprocess
import sys
import time

from .cpu import process_cpu_s
from .processes import stop_processes, tails
from .probe import TOPICS
from .spinning import make_probe, settle, spin_for


def run_floor(context, rate_hz, duration_s, executor, setup, make_executor,
              warmup_s) -> dict:
    """Measure the bare 3-hop chain (floor_chain.py) with the probe, as the pipeline."""
    from .floor_chain import build_floor_chain

    setup.start(time.monotonic())
    probe = make_probe(rate_hz, context)
    nodes = build_floor_chain(context, rate_hz)
    ex = make_executor(context, executor)
    for node in [probe] + nodes:
        ex.add_node(node)
    try:
        spin_for(ex, warmup_s, setup=setup)
        settle(ex, probe, setup)
        probe.start_window()
        wall0, proc0 = time.monotonic(), time.process_time()
        spin_for(ex, duration_s, setup=setup)
        wall, proc = time.monotonic() - wall0, time.process_time() - proc0
        probe.stop_window()
        spin_for(ex, 0.5)
        r = probe.result()
    finally:
        for node in [probe] + nodes:
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown(timeout_sec=0.5)
        setup.stop()
    return {'duration_s': duration_s, 'cycles': r['cycles'], 'lost_total': r['lost_total'],
            'latency_ms': r['latency_ms'], 'latency_by_topic_ms': r['latency_by_topic_ms'],
            'process_cpu_percent': 100.0 * proc / wall}


def run_floor_processes(context, rate_hz, duration_s, executor, domain, warmup_s) -> dict:
    """Measure the bare 3-hop chain as four processes (the shape of --multiprocess)."""
    from .floor_chain import ROLES
    from ..runtime.spin import make_executor

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1', ORTHOWRIST_EXECUTOR=executor)
    procs = [subprocess.Popen([sys.executable, '-m', 'orthowrist_ros.bench.floor_chain', role,
                               repr(float(rate_hz))], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for role in ROLES]
    probe = make_probe(rate_hz, context)
    ex = make_executor(context, executor)
    ex.add_node(probe)
    try:
        spin_for(ex, 30.0, lambda: all(probe.count_publishers(t) > 0 for t in TOPICS)
                 and probe.count_subscribers('torque_commands') > 1)
        if not all(probe.count_publishers(t) > 0 for t in TOPICS):
            raise RuntimeError('floor processes did not come up: ' + tails(procs))
        spin_for(ex, warmup_s + 1.0)
        probe.start_window()
        cpu0 = [process_cpu_s(p.pid) for p in procs]
        wall0 = time.monotonic()
        spin_for(ex, duration_s)
        wall = time.monotonic() - wall0
        cpu = sum(process_cpu_s(p.pid) - c for p, c in zip(procs, cpu0))
        probe.stop_window()
        spin_for(ex, 0.5)
        r = probe.result()
    finally:
        stop_processes(procs)
        ex.remove_node(probe)
        probe.destroy_node()
        ex.shutdown(timeout_sec=0.5)
    return {'duration_s': duration_s, 'cycles': r['cycles'], 'lost_total': r['lost_total'],
            'latency_ms': r['latency_ms'], 'latency_by_topic_ms': r['latency_by_topic_ms'],
            'process_cpu_percent': 100.0 * cpu / wall, 'processes': len(procs)}
