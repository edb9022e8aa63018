"""Pipeline benchmark: rates the nodes sustain and set-point -> torque-command latency.

`run_pipeline_bench(rate_hz, duration_s, multiprocess, executor)` runs Traj II (R = 0.15 m,
gamma = 45 deg, enough revolutions to cover the run) through trajectory_node -> ik_node ->
dynamics_node -> motor_node, either in this process on one executor or as four processes
(the installed executables) talking over DDS on loopback, on a ROS domain of its own. A probe
node (bringup.SummaryNode) counts the messages of each topic and measures the latency from
each torque command's header stamp (= its set-point's stamp) to its arrival at the probe, on
the node clock (the system clock, shared by the processes of one machine).
"""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional

NODE_EXECUTABLES = ('motor_node', 'dynamics_node', 'ik_node', 'trajectory_node')


def _node_overrides(rate_hz: float, duration_s: float, autostart: bool) -> Dict[str, dict]:
    # Traj II of the demo, with revolutions enough for the whole run (0.94 s each at 1 m/s).
    revolutions = max(1.0, math.ceil(duration_s / (2.0 * math.pi * 0.15)) + 1.0)
    return {
        'trajectory_node': {'trajectory': 'two', 'radius': 0.15, 'gamma': math.radians(45.0),
                            'revolutions': revolutions, 'rate': float(rate_hz),
                            'autostart': autostart},
        'motor_node': {'rate': float(rate_hz)},
    }


def _stats(summary: dict, span: float) -> dict:
    lat = summary['latency_setpoint_to_torque_ms']
    msgs = summary['messages']
    return {
        'messages': msgs,
        'span_s': span,
        'rate_hz': {topic: (count / span if span > 0 else math.nan)
                    for topic, count in msgs.items() if topic != '/diagnostics'},
        'latency_ms': {'p50': lat['p50'], 'p99': lat['p99'], 'max': lat['max']},
        'tracking_rms_rad': summary['tracking_rms_rad'],
    }


def _spin_for(executor, seconds: float, until=None) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if until is not None and until():
            return
        executor.spin_once(timeout_sec=0.005)


def _domain(domain_id: Optional[int]) -> int:
    if domain_id is not None:
        return int(domain_id)
    # Outside pytest's 100..199: 200..229, by process id.
    return 200 + os.getpid() % 30


def run_pipeline_bench(rate_hz: float = 1000.0, duration_s: float = 3.0,
                       multiprocess: bool = False, executor: str = 'events',
                       domain_id: Optional[int] = None,
                       bin_dir: Optional[str] = None) -> dict:
    """Run the pipeline for duration_s [s] at rate_hz [Hz]; return rates and latencies.

    executor: 'events' or 'single' (for the single process, and for the node processes).
    Returns {'mode', 'executor', 'rate_hz_requested', 'messages', 'span_s', 'rate_hz'
    (per topic, as received by the probe), 'latency_ms' (p50, p99, max), 'tracking_rms_rad'}.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from ..nodes.bringup import SummaryNode, Suite
    from ..nodes.messages import make_executor

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain = _domain(domain_id)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    overrides = _node_overrides(rate_hz, duration_s, autostart=not multiprocess)
    procs: List[subprocess.Popen] = []
    try:
        if not multiprocess:
            suite = Suite(context=context, record=False, overrides={
                name: [Parameter(k, value=v) for k, v in values.items()]
                for name, values in overrides.items()})
            try:
                ex = make_executor(context, executor)
                for node in suite.nodes:
                    ex.add_node(node)
                _spin_for(ex, duration_s)
                probe = suite.summary_node
                span = _span(probe)
                result = _stats(probe.summary(suite.nodes), span)
            finally:
                suite.destroy()
        else:
            probe = SummaryNode('bench_probe', context=context)
            ex = make_executor(context, executor)
            ex.add_node(probe)
            procs = _start_processes(domain, overrides, bin_dir)
            try:
                from std_srvs.srv import Trigger
                client = probe.create_client(Trigger, '/trajectory_node/start')
                # Everything discovered: the probe sees every node's output, start then.
                topics = ('tool_setpoint', 'joint_commands', 'torque_commands', 'joint_states')
                _spin_for(ex, 30.0, lambda: client.service_is_ready() and all(
                    probe.count_publishers(t) > 0 for t in topics)
                    and probe.count_subscribers('torque_commands') > 1)
                if not client.service_is_ready():
                    raise RuntimeError('node processes did not come up: ' + _tails(procs))
                future = client.call_async(Trigger.Request())
                _spin_for(ex, 10.0, future.done)
                if not (future.done() and future.result().success):
                    raise RuntimeError(f'trajectory start failed: {future.result()}')
                _spin_for(ex, duration_s)
                result = _stats(probe.summary(), _span(probe))
            finally:
                _stop_processes(procs)
                probe.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    result.update({'mode': 'multiprocess' if multiprocess else 'single process',
                   'executor': executor, 'rate_hz_requested': rate_hz, 'domain_id': domain})
    return result


def _span(probe) -> float:
    if probe.first_time is None or probe.last_time is None:
        return 0.0
    return probe.last_time - probe.first_time


def _config_file() -> Optional[Path]:
    here = Path(__file__).resolve().parents[2] / 'config' / 'wrist.yaml'
    if here.exists():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory('orthowrist_ros')) / 'config' / 'wrist.yaml'
        return share if share.exists() else None
    except (ImportError, LookupError, ValueError):
        return None


def _start_processes(domain: int, overrides: Dict[str, dict],
                     bin_dir: Optional[str]) -> List[subprocess.Popen]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    directory = Path(bin_dir) if bin_dir else Path(sys.executable).parent
    config = _config_file()
    procs = []
    for exe in NODE_EXECUTABLES:
        cmd = [str(directory / exe), '--ros-args']
        if config is not None:
            cmd += ['--params-file', str(config)]
        for key, value in overrides.get(exe, {}).items():
            text = str(value).lower() if isinstance(value, bool) else repr(value)
            cmd += ['-p', f'{key}:={text}']
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True))
    return procs


def _tails(procs: List[subprocess.Popen]) -> str:
    out = []
    for p in procs:
        if p.poll() is not None and p.stdout is not None:
            out.append(f'{p.args[0]} exited {p.returncode}: {p.stdout.read()[-2000:]}')
    return '; '.join(out) or 'all still running'


def _stop_processes(procs: List[subprocess.Popen], timeout: float = 10.0) -> None:
    """SIGINT each process, then SIGKILL whatever is still alive after `timeout` s."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5.0)
        if p.stdout is not None:
            p.stdout.close()


def main() -> int:
    """Print the four measurements (single/multi-process, events executor) as JSON."""
    import json
    results = [run_pipeline_bench(1000.0, 3.0, mp, 'events') for mp in (False, True)]
    print(json.dumps(results, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
