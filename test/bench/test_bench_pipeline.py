"""The pipeline benchmark (bench/pipeline.py) run briefly: modes, the floor, the set-ups."""

import math
import subprocess

import pytest
from helpers import ROOT, ros_env, stop_process

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_pipeline_bench_direct_chain_beside_its_floor(domain_id):
    """One process, the steps chained (the default), the bare 3-hop chain before and after."""
    from orthowrist_ros.bench.pipeline import run_pipeline_bench
    result = run_pipeline_bench(1000.0, 1.0, domain_id=domain_id, floor=True,
                                floor_duration_s=0.5, warmup_s=0.5)
    assert result['chain'] == 'direct' and result['lost_total'] == 0
    n = result['messages']['tool_setpoint']
    assert n > 500 and result['messages']['joint_states'] == n
    floor = result['floor']
    for run in ('before', 'after'):
        f = floor['runs'][run]
        assert f['lost_total'] == 0 and f['latency_ms']['p99'] > 0.0
        assert set(f['latency_by_topic_ms']) == set(result['latency_by_topic_ms'])
    assert floor['p99_ms'] == min(f['latency_ms']['p99'] for f in floor['runs'].values())
    assert math.isclose(floor['p99_ratio'], result['latency_ms']['p99'] / floor['p99_ms'])
    # Each chained step is accounted on its own, inside the trajectory's tick.
    nodes = result['cpu']['nodes']
    for name in ('ik_node', 'dynamics_node', 'motor_node'):
        assert nodes[name]['calls'] >= 0.95 * n and nodes[name]['us_per_call'] > 0.0


def _slow_settles(monkeypatch):
    # settle_gc made a 0.3 s stall (a full collection of a big heap); each window's start
    # recorded with the newest set-point stamp the probe had seen then.
    import time

    import orthowrist_ros.runtime.spin as runtime
    from orthowrist_ros.bench.probe import StampProbe
    settled, windows = [], []

    def slow_settle():
        time.sleep(0.3)
        settled.append(time.time_ns())  # the set-points' clock
    real_start = StampProbe.start_window

    def start_window(probe):
        windows.append(probe.last_setpoint_ns)
        real_start(probe)
    monkeypatch.setattr(runtime, 'settle_gc', slow_settle)
    monkeypatch.setattr(StampProbe, 'start_window', start_window)
    return settled, windows


def test_the_settling_collection_stays_outside_the_window(domain_id, monkeypatch):
    """The window opens once a set-point due after settle_gc's stall was seen (not before)."""
    from orthowrist_ros.bench.pipeline import run_pipeline_bench
    settled, windows = _slow_settles(monkeypatch)
    result = run_pipeline_bench(200.0, 1.0, domain_id=domain_id, warmup_s=0.3)
    assert len(settled) == 1 and len(windows) == 1 and result['lost_total'] == 0
    n = result['messages']['tool_setpoint']
    assert n > 150 and result['messages']['joint_states'] == n
    # Opened right after the stall, the window counted the ticks it held up (stamped before
    # its end); now every set-point counted is due after it.
    assert windows[0] >= settled[0], (windows, settled)


def test_the_floor_runs_settle_outside_their_windows_too(domain_id, monkeypatch):
    """Both floor runs (before and after the pipeline) settle as the pipeline, once each."""
    from orthowrist_ros.bench.pipeline import run_pipeline_bench
    settled, windows = _slow_settles(monkeypatch)
    result = run_pipeline_bench(200.0, 1.0, domain_id=domain_id, warmup_s=0.3, floor=True)
    assert len(settled) == len(windows) == 3  # floor, pipeline, floor: each once
    for name, run in result['floor']['runs'].items():
        assert run['lost_total'] == 0 and run['cycles']['complete'] > 50, (name, run['cycles'])
    assert all(w >= t for w, t in zip(windows, settled)), (windows, settled)


def test_pipeline_as_separate_processes(domain_id):
    """The four executables of .venv/bin as four processes over DDS on loopback."""
    from orthowrist_ros.bench.pipeline import run_pipeline_bench
    result = run_pipeline_bench(1000.0, 1.5, multiprocess=True, executor='events',
                                domain_id=domain_id)
    print(result)
    msgs = result['messages']
    assert msgs['tool_setpoint'] > 500  # 1.5 s at 1 kHz, minus what a loaded machine drops
    # Keep-last 10 queues may drop a few when a process of a loaded machine falls behind.
    assert msgs['torque_commands'] >= 0.95 * msgs['tool_setpoint']
    assert msgs['joint_states'] >= 0.95 * msgs['torque_commands']
    # The motor process tracks the commands it receives over DDS (paired by stamp).
    # (NaN: no set-point whose torque command and joint state both arrived with its stamp,
    # e.g. a motor process that refused every command; the counts say which.)
    assert max(result['tracking_rms_rad'].values()) < 1e-4, (
        result['tracking_rms_rad'], msgs, result['cycles'], result['unmatched_messages'],
        result['lost'])
    assert result['latency_ms']['p50'] > 0.0


def test_the_multiprocess_floor_is_four_relay_processes_measured_by_the_probe(domain_id):
    """--multiprocess --floor: the bare chain of the same shape, each step a process."""
    import rclpy
    from rclpy.context import Context

    from orthowrist_ros.bench.floor_runs import run_floor_processes

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        floor = run_floor_processes(context, 1000.0, 1.0, 'events', domain_id, 0.2)
    finally:
        rclpy.try_shutdown(context=context)
    assert floor['processes'] == 4
    # Every topic of the chain came through the relay processes, stamps copied on.
    assert floor['cycles']['complete'] > 300, floor['cycles']
    assert floor['latency_by_topic_ms']['joint_states']['p50'] >= \
        floor['latency_by_topic_ms']['tool_setpoint']['p50']
    assert floor['process_cpu_percent'] > 0.0


def test_pipeline_bench_real_time_set_up_and_recorder_process(domain_id):
    """One process pinned and busy-polling, the recorder as a process of its own."""
    import os

    from orthowrist_ros.bench.pipeline import run_pipeline_bench
    from orthowrist_ros.runtime.realtime import RealtimeOptions

    allowed = os.sched_getaffinity(0)
    cpu = sorted(allowed)[-1]
    result = run_pipeline_bench(1000.0, 1.0, domain_id=domain_id, record=True,
                                recorder_process=True,
                                realtime=RealtimeOptions((cpu,), busy_poll=True))
    rt = result['realtime']
    assert rt['cpus'] == [cpu] and rt['busy_poll'] and rt['threads_pinned'] > 0
    # The bench pinned this very process while it ran, and let it go after.
    assert os.sched_getaffinity(0) == allowed
    assert result['recorder_process'] and result['messages']['tool_setpoint'] > 500
    assert result['lost_total'] == 0
    rec = result['recorder']
    assert rec['received'] == rec['written'] > 0 and not rec['error']
    assert rec['pipeline_topics']['/joint_states']['received'] > 0


def test_rates_beyond_the_nodes_ranges_are_refused_before_anything_runs(domain_id):
    from orthowrist_ros.bench.pipeline import _node_overrides, rate_reason

    # The motor's own tick stays within its range while the set-points go faster.
    assert _node_overrides(2500.0, 1.0, True)['motor_node']['rate'] == 2000.0
    assert _node_overrides(1000.0, 1.0, True)['motor_node']['rate'] == 1000.0
    assert rate_reason(2500.0) is None
    assert '3000 Hz' in rate_reason(3000.0) and 'trajectory_node' in rate_reason(3000.0)
    assert rate_reason(float('nan')) is not None
    exe = ROOT / '.venv' / 'bin' / 'orthowrist'
    cases = ((['--max-rate', '1000,3000'], '3000 Hz'), (['--max-rate', '1,x'], "'1,x'"),
             (['--rate', '0'], '0 Hz'))
    # The three at once (each refused before anything runs: their start-up is the cost).
    procs = [subprocess.Popen([str(exe), 'bench', 'pipeline', '--duration', '1', *args],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=ros_env(domain_id)) for args, _ in cases]
    try:
        for proc, (_, what) in zip(procs, cases):
            _, stderr = proc.communicate(timeout=60)
            assert proc.returncode == 2 and what in stderr, stderr
    finally:
        for proc in procs:
            stop_process(proc)


def test_pipeline_bench_with_the_identifier_running(domain_id):
    """identifier_node as wrist_bringup's identification starts it: its CPU over the window."""
    from orthowrist_ros.bench.pipeline import run_pipeline_bench
    from orthowrist_ros.errors import InputError

    with pytest.raises(InputError, match='identification'):
        run_pipeline_bench(1000.0, 1.0, multiprocess=True, domain_id=domain_id,
                           identification=True)
    result = run_pipeline_bench(1000.0, 1.0, domain_id=domain_id, warmup_s=0.5,
                                identification=True)
    assert result['identification'] and result['lost_total'] == 0
    assert result['messages']['joint_states'] > 500
    ident = result['identifier']
    assert ident['alive'] and ident['cpu_s'] > 0.0
