r"""CPU of identifier_node as a process of its own, fed 1 kHz joint_states (issue 22).

This process simulates `--seconds` of the plant of config/mismatch.yaml following the
excitation (bench/adaptive.py's loop: what the identifier sees when there is something to
learn) or Traj II (`--traj two`: with a plant equal to the model, `--plant model`, what
bench pipeline --identification feeds it), then publishes those joint_states, serialized
(wire/codec.py), at 1 kHz on the wall clock to identifier_node, started as
`python -m orthowrist_ros.nodes.identifier_node` (under py-spy with `--py-spy OUT.raw`). Once
the node subscribes and `--warmup` s have passed, the window opens: the node process's
utime + stime over the window (/proc) and its own worker report (/diagnostics: the worker's
CPU share, the queue, the decisions). Prints JSON. Run it on its own domain and CPU:

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=62 \
        taskset -c 1 .venv/bin/python tools/profile_identifier.py --seconds 20 [-p name:=value]
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from orthowrist_ros.bench.adaptive import _Loop, mismatch_spec
from orthowrist_ros.bench.cpu import process_cpu_s
from orthowrist_ros.bench.processes import machine
from orthowrist_ros.interface import DIAGNOSTICS, JOINT_STATES
from orthowrist_ros.model.excitation import ExcitationTrajectory, PERIOD
from orthowrist_ros.model.limits import RampLimits
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.path_laws import traj_two
from orthowrist_ros.model.plant import PlantSpec
from orthowrist_ros.runtime.spin import COMMAND_QOS
from orthowrist_ros.wire.codec import joint_state_bytes


def thread_cpu_s(pid: int) -> dict:
    """Return utime + stime [s] of each thread of a process, by thread name and id."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/stat') as f:
                text = f.read()
        except OSError:
            continue
        name = text[text.index('(') + 1:text.rindex(')')]
        fields = text.rsplit(')', 1)[1].split()
        out[f'{name}/{tid}'] = (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    return out


def samples(seconds: float, traj: str, plant: str):
    """Return the joint_states (t, q (4,), qd (4,), effort (4,)) of a simulated run."""
    spec = mismatch_spec() if plant == 'mismatch' else PlantSpec()
    loop = _Loop(default_parameters(), spec)
    out = []

    def on_state(t, q, w, e):
        out.append((t, (q[0], q[1], 0.0, 0.0), (w[0], w[1], 0.0, 0.0), (e[0], e[1], 0.0, 0.0)))
    if traj == 'excitation':
        path = ExcitationTrajectory(cycles=max(1.0, (seconds - 2.0) / PERIOD))
    else:
        path = traj_two(0.15, math.radians(45.0), 1.0, seconds / 0.94, RampLimits(5.0, 250.0))
    loop.start_at(path)
    loop.run(path, on_state)
    return out


def main(argv) -> int:
    """Simulate, start the node, publish at 1 kHz, measure; print JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=20.0, help='measured window [s]')
    ap.add_argument('--warmup', type=float, default=3.0, help='before the window [s]')
    ap.add_argument('--traj', choices=('excitation', 'two'), default='excitation')
    ap.add_argument('--plant', choices=('mismatch', 'model'), default='mismatch')
    ap.add_argument('--dynamics', action='store_true',
                    help='also run a dynamics_node here, to which accepted sets are applied')
    ap.add_argument('--py-spy', default='', help='record the node under py-spy into this file')
    ap.add_argument('-p', action='append', default=[], metavar='NAME:=VALUE',
                    help='an identifier_node parameter')
    args = ap.parse_args(argv)
    data = samples(args.seconds + args.warmup + 2.0, args.traj, args.plant)
    cmd = [sys.executable, '-m', 'orthowrist_ros.nodes.identifier_node', '--ros-args']
    for p in args.p:
        cmd += ['-p', p]
    context = Context()
    rclpy.init(context=context)
    node = Node('identifier_feed', context=context)
    pub = node.create_publisher(JointState, JOINT_STATES, COMMAND_QOS)
    reports = {}

    def diagnostics_callback(msg):
        for s in msg.status:
            if s.name.startswith('identifier_node'):
                reports[s.name] = (s.message, {kv.key: kv.value for kv in s.values})
    node.create_subscription(DiagnosticArray, DIAGNOSTICS, diagnostics_callback, 10)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    dynamics = None
    if args.dynamics:
        from orthowrist_ros.nodes.dynamics_node import DynamicsNode
        dynamics = DynamicsNode(context=context)
        ex.add_node(dynamics)
    try:
        end = time.monotonic() + 60.0
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        if pub.get_subscription_count() < 1:
            raise RuntimeError('identifier_node did not subscribe')
        node_pid = proc.pid
        spy = None
        t0 = time.monotonic()
        stamp0 = time.time_ns()
        sent = 0
        cpu0 = wall0 = None
        publish = pub.publish
        for k, (t, q, qd, e) in enumerate(data):
            due = t0 + 1e-3 * k
            while True:
                now = time.monotonic()
                if now >= due:
                    break
                if due - now > 3e-4:
                    time.sleep(due - now - 2e-4)
            if cpu0 is None and now - t0 >= args.warmup:
                cpu0, wall0, sent0 = process_cpu_s(node_pid), now, sent
                threads0 = thread_cpu_s(node_pid)
                if args.py_spy:
                    spy = subprocess.Popen(
                        ['/tmp/pyspy/bin/py-spy', 'record', '-r', '500', '-f', 'raw', '-o',
                         args.py_spy, '--nonblocking', '--duration', str(int(args.seconds)),
                         '--pid', str(node_pid)], stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL)
            if wall0 is not None and now - wall0 >= args.seconds:
                break
            ns = stamp0 + 1_000_000 * k
            publish(joint_state_bytes(divmod(ns, 1_000_000_000), q, qd, e))
            sent += 1
            if k % 20 == 0:
                ex.spin_once(timeout_sec=0.0)
        wall = time.monotonic() - wall0
        cpu = process_cpu_s(node_pid) - cpu0
        threads1 = thread_cpu_s(node_pid)
        threads = {k: round(100.0 * (v - threads0.get(k, 0.0)) / wall, 2)
                   for k, v in threads1.items() if v - threads0.get(k, 0.0) > 0.0}
        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        if spy is not None:
            spy.wait(timeout=60.0)
    finally:
        proc.terminate()
        try:
            _, err = proc.communicate(timeout=20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        ex.shutdown(timeout_sec=0.5)
        node.destroy_node()
        if dynamics is not None:
            dynamics.destroy_node()
        rclpy.try_shutdown(context=context)
    print(json.dumps({'cpu_percent': 100.0 * cpu / wall, 'wall_s': wall,
                      'rate_hz': (sent - sent0) / wall, 'threads_percent': threads,
                      'traj': args.traj, 'plant': args.plant,
                      'parameters': args.p, 'reports': reports, 'machine': machine(),
                      'stderr_tail': err[-600:]}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
