"""Recorder throughput benchmark (not a test): JointState at a fixed rate into a RecorderNode.

A publisher subprocess sends `rate_hz * duration_s` sensor_msgs/JointState messages (four
joints, reliable, keep-last deep enough not to overwrite unacknowledged samples), each carrying
its sequence number; a RecorderNode in this process records them. The bag is then read back and
every sequence number checked.
"""

import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from ..bag.reader import BagReader

TOPIC = '/bench_joint_states'

_PUBLISHER = textwrap.dedent('''
    import json, struct, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    rate, total, topic = float(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(1000, int(rate)),
                     reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, topic, qos)
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.01)
    msg = JointState(name=['actuator_1', 'actuator_2', 'passive_3', 'passive_4'],
                     position=[0.0] * 4, velocity=[0.1] * 4, effort=[0.2] * 4)
    template = bytearray(serialize_message(msg))  # header.stamp lies at bytes 4..12
    start = time.monotonic()
    for i in range(total):
        target = start + i / rate
        delay = target - time.monotonic()
        if delay > 0.0005:
            time.sleep(delay)
        struct.pack_into('<iI', template, 4, *divmod(i + 1, 10 ** 9))
        pub.publish(bytes(template))
    elapsed = time.monotonic() - start
    acked = pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))
    print(json.dumps({'sent': total, 'publish_s': elapsed, 'acked': acked}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
''')


def run_recorder_bench(rate_hz: float, duration_s: float, domain_id: int) -> dict:
    """
    Record `rate_hz` JointState messages/s for `duration_s` s and check none is lost.

    :param rate_hz: target publishing rate in messages/s.
    :param duration_s: publishing time in s.
    :param domain_id: ROS_DOMAIN_ID used by the publisher and the recorder (loopback only).
    :returns: {rate_target_hz, duration_s, sent, received, written, in_bag, lost, missing,
        out_of_order, publish_rate_hz, recorded_rate_hz, recorder_cpu_s, recorder_cpu_percent,
        wall_s, bag_bytes, ok}; rates in messages/s, CPU as % of one core over the recording.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from orthowrist_ros.nodes.recorder_node import RecorderNode

    total = int(round(rate_hz * duration_s))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    with tempfile.TemporaryDirectory(prefix='orthowrist_bench_') as tmp:
        path = Path(tmp) / 'bench.mcap'
        node = RecorderNode(context=context, parameter_overrides=[
            Parameter('output_dir', value=tmp), Parameter('output', value=path.name),
            Parameter('topics', value=[TOPIC]), Parameter('discovery_period', value=0.05),
            Parameter('queue_depth', value=max(1000, int(rate_hz)))])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        proc = subprocess.Popen(
            [sys.executable, '-c', _PUBLISHER, str(rate_hz), str(total), TOPIC], env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + duration_s + 40.0
            while not node.received.get(TOPIC) and time.monotonic() < deadline \
                    and proc.poll() is None:
                executor.spin_once(timeout_sec=0.01)
            cpu0, wall0 = time.process_time(), time.monotonic()
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
                if node.received.get(TOPIC, 0) >= total or (
                        proc.poll() is not None and not _drain(executor, node)):
                    break
            cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
            result = node.close()
        finally:
            if proc.poll() is None:
                proc.kill()
            out, err = proc.communicate(timeout=30)
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            rclpy.try_shutdown(context=context)
        pub = json.loads(out.strip().splitlines()[-1]) if out.strip() else {'error': err[-2000:]}
        seqs, times = [], []
        for msg in BagReader(path).messages([TOPIC]):
            seqs.append(msg.publish_time_ns)
            times.append(msg.log_time_ns)
        bag_bytes = path.stat().st_size
    missing = total - len(set(seqs) & set(range(1, total + 1)))  # stamps are 1..total ns
    out_of_order = sum(1 for a, b in zip(seqs, seqs[1:]) if b < a)
    span = (times[-1] - times[0]) * 1e-9 if len(times) > 1 else 0.0
    topic = result['topics'].get(TOPIC, {'received': 0, 'written': 0})
    return {
        'rate_target_hz': rate_hz, 'duration_s': duration_s, 'sent': total,
        'received': topic['received'], 'written': topic['written'], 'in_bag': len(seqs),
        'lost': total - len(seqs), 'missing': missing, 'out_of_order': out_of_order,
        'publish_rate_hz': total / pub['publish_s'] if pub.get('publish_s') else None,
        'recorded_rate_hz': (len(times) - 1) / span if span > 0 else None,
        'recorder_cpu_s': cpu, 'recorder_cpu_percent': 100.0 * cpu / wall if wall else None,
        'wall_s': wall, 'bag_bytes': bag_bytes, 'publisher': pub,
        'ok': missing == 0 and len(seqs) == total and topic['received'] == topic['written'],
    }


def _drain(executor, node, rounds: int = 50) -> bool:
    """After the publisher exited: spin until nothing arrives; True if something did."""
    before = node.received.get(TOPIC, 0)
    for _ in range(rounds):
        executor.spin_once(timeout_sec=0.01)
    return node.received.get(TOPIC, 0) > before
