"""The node executables as processes of their own, for the bench: start, report, stop (no ROS).

Each process gets the loopback-only discovery range and the bench's ROS domain, the package's
config/wrist.yaml (from the source tree or the installed share) and the bench's parameter
overrides; `stop_processes` ends them with SIGINT, then SIGKILL after a timeout, and returns
their output, of which `last_json` reads the recorder's final report. `bench_domain` is a
bench run's ROS domain, `machine` what its figures came from.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional, Sequence

NODE_EXECUTABLES = ('motor_node', 'dynamics_node', 'ik_node', 'trajectory_node')


def bench_domain(domain_id: Optional[int]) -> int:
    """Return the ROS domain of a bench run: domain_id, else one of 200..229 by process id."""
    if domain_id is not None:
        return int(domain_id)
    # Outside pytest's 100..199: 200..229, by process id.
    return 200 + os.getpid() % 30


def machine() -> dict:
    """Describe what the figures came from: CPUs, CPU model, Python, rclpy."""
    model = ''
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        from importlib.metadata import version
        rclpy_version = version('ros-jazzy-rclpy')
    except Exception:  # noqa: B902 - any metadata failure just leaves it unknown
        rclpy_version = 'unknown'
    return {'nproc': os.cpu_count(), 'cpu_model': model,
            'python': sys.version.split()[0], 'rclpy': rclpy_version}


def last_json(text: str) -> Optional[dict]:
    """Return the last line of `text` that parses as a JSON object, or None."""
    import json
    for line in reversed(text.splitlines()):
        line = line.strip()
        if line.startswith('{'):
            try:
                return json.loads(line)
            except ValueError:
                continue
    return None


def config_file() -> Optional[Path]:
    """Return config/wrist.yaml of the source tree, else of the installed share, or None."""
    here = Path(__file__).resolve().parents[2] / 'config' / 'wrist.yaml'
    if here.exists():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory('orthowrist_ros')) / 'config' / 'wrist.yaml'
        return share if share.exists() else None
    except (ImportError, LookupError, ValueError):
        return None


def start_processes(domain: int, overrides: Dict[str, dict], bin_dir: Optional[str],
                    executables: Sequence[str] = NODE_EXECUTABLES,
                    executor: str = 'events', extra_env: Optional[Dict[str, str]] = None
                    ) -> List[subprocess.Popen]:
    """Start each executable (from bin_dir, else beside this Python) with its overrides."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1', ORTHOWRIST_EXECUTOR=executor, **(extra_env or {}))
    directory = Path(bin_dir) if bin_dir else Path(sys.executable).parent
    config = config_file()
    procs = []
    for exe in executables:
        cmd = [str(directory / exe), '--ros-args']
        if config is not None and exe != 'recorder_node':
            cmd += ['--params-file', str(config)]
        for key, value in overrides.get(exe, {}).items():
            text = str(value).lower() if isinstance(value, bool) else (
                value if isinstance(value, str) else repr(value))
            cmd += ['-p', f'{key}:={text}']
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True))
    return procs


def tails(procs: List[subprocess.Popen]) -> str:
    """Return the exit status and output's end of each process that has ended."""
    out = []
    for p in procs:
        if p.poll() is not None and p.stdout is not None:
            out.append(f'{p.args[0]} exited {p.returncode}: {p.stdout.read()[-2000:]}')
    return '; '.join(out) or 'all still running'


def stop_processes(procs: List[subprocess.Popen], timeout: float = 10.0) -> Dict[str, str]:
    """SIGINT each process, then SIGKILL whatever is still alive after `timeout` s.

    Returns each process's output by executable name.
    """
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    outputs = {}
    for p in procs:
        try:
            out, _ = p.communicate(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate(timeout=5.0)
        outputs[Path(p.args[0]).name] = out or ''
    return outputs
