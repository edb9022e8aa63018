"""use_sim_time: ik_node and dynamics_node follow the /clock the player publishes from a bag.

A bag cut from the reference run holds 0.8 s of its set-points (every 4th), then a gap of
1.0 s that only a final marker message closes, so the player's /clock goes on through the
gap. Played at rate 2.0 and at rate 0.5 into ik_node and dynamics_node with use_sim_time =
true, every output stamp (commands and /diagnostics) lies on the bag's time line, and the
STALE timeouts and the diagnostics period count in bag time: STALE comes input_timeout of bag
time after the last set-point, and the gap holds the same number of 10 Hz reports at either
rate (wall time differs by 4x). Nothing is asserted on wall-clock time.
"""

import itertools
import os

import pytest

from helpers import ROOT
from orthowrist_ros.bag.reader import BagReader
from orthowrist_ros.bag.writer import Rosbag2McapWriter

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REFERENCE = ROOT / 'bags' / 'reference_traj2_r015_g45.mcap'
NS = 1_000_000_000
SKIP_NS, KEEP_NS, GAP_NS = NS // 2, 8 * NS // 10, NS
TIMEOUT = 0.3  # input_timeout [s] of both nodes: a stall of a loaded machine is not STALE
DIAG_RATE = 10.0  # Hz
_RUNS = itertools.count()


@pytest.fixture(scope='module')
def gap_bag(tmp_path_factory) -> dict:
    """Set-points of the reference bag over KEEP_NS, then GAP_NS of silence, then a marker."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    path = tmp_path_factory.mktemp('simtime') / 'gap.mcap'
    reader = BagReader(REFERENCE)
    setpoints = [m for m in reader.messages() if m.channel.topic == '/tool_setpoint']
    t0 = setpoints[0].log_time_ns + SKIP_NS
    # every 4th (250 Hz): the test is about time, not throughput (at rate 2 in one executor
    # 2 kHz overruns the depth-10 queues of a loaded machine)
    kept = [m for m in setpoints if t0 <= m.log_time_ns < t0 + KEEP_NS][::4]
    with Rosbag2McapWriter(path) as writer:
        ch = kept[0].channel
        sp = writer.add_topic(ch.topic, ch.type_name, ch.qos_profiles_yaml, ch.type_hash,
                              ch.definition)
        for m in kept:
            writer.write(sp, m.data, m.log_time_ns, m.publish_time_ns)
        end = writer.add_topic('/marker', 'std_msgs/msg/String')
        last = kept[-1].log_time_ns
        writer.write(end, serialize_message(String(data='end')), last + GAP_NS)
    return {'path': path, 'first_ns': kept[0].log_time_ns, 'last_ns': last,
            'log_of_stamp': {m.publish_time_ns: m.log_time_ns for m in kept},
            'count': len(kept)}


def _ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


def _play(ros_context, spin, bag: dict, rate: float):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from orthowrist_ros.nodes.dynamics_node import DynamicsNode
    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.nodes.player_node import PlayerNode

    sim = [Parameter('use_sim_time', value=True), Parameter('input_timeout', value=TIMEOUT),
           Parameter('diagnostics_rate', value=DIAG_RATE)]
    # Own namespace, /clock and /diagnostics remapped into it: other test runs on the machine
    # may share the ROS domain (their set-points, clocks and diagnostics stay out, ours in).
    ns = f'/simtime_{os.getpid()}_{next(_RUNS)}'
    iso = {'context': ros_context, 'namespace': ns,
           'cli_args': ['--ros-args', '-r', f'/clock:={ns}/clock',
                        '-r', f'/diagnostics:={ns}/diagnostics']}
    ik = IkNode(**iso, parameter_overrides=sim)
    dynamics = DynamicsNode(**iso, parameter_overrides=sim)
    player = PlayerNode(**iso, parameter_overrides=[
        Parameter('bag', value=str(bag['path'])), Parameter('rate', value=rate),
        Parameter('remap', value=['/tool_setpoint:=tool_setpoint', '/marker:=marker']),
        Parameter('clock_frequency', value=200.0), Parameter('start_paused', value=True)])
    sink = Node('sink', **iso)
    got = {'joint_commands': [], 'torque_commands': [], 'diagnostics': [], 'clock': []}
    qos = QoSProfile(depth=10000)
    sink.create_subscription(JointTrajectory, 'joint_commands', got['joint_commands'].append,
                             qos)
    sink.create_subscription(JointState, 'torque_commands', got['torque_commands'].append,
                             qos)
    sink.create_subscription(DiagnosticArray, '/diagnostics', got['diagnostics'].append, qos)
    sink.create_subscription(Clock, '/clock', got['clock'].append, qos)
    nodes = [ik, dynamics, player, sink]
    executor = SingleThreadedExecutor(context=ros_context)
    for node in nodes:
        executor.add_node(node)
    try:
        assert ik.get_clock().clock_type.name == 'ROS_TIME'
        assert spin(executor, lambda: ik.count_publishers('tool_setpoint') == 1
                    and ik.count_publishers(f'{ns}/clock') == 1
                    and sink.count_publishers('torque_commands') == 1, 10.0)
        player.resume()
        assert spin(executor, lambda: player.finished, 30.0)
        spin(executor, lambda: False, 0.1)
        sim_end = ik.get_clock().now().nanoseconds
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
    return got, sim_end, ns


def _statuses(got, name):
    """[(stamp ns, level, values)] of status `name` in the received /diagnostics."""
    out = []
    for msg in got['diagnostics']:
        for s in msg.status:
            if s.name == name:
                level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
                out.append((_ns(msg.header.stamp), level,
                            {kv.key: kv.value for kv in s.values}))
    return out


@pytest.mark.parametrize('rate', [2.0, 0.5])
def test_stamps_and_stale_timeouts_follow_the_bag_clock(ros_context, spin, gap_bag, rate):
    got, sim_end, ns = _play(ros_context, spin, gap_bag, rate)
    first, last = gap_bag['first_ns'], gap_bag['last_ns']
    end = last + GAP_NS
    # /clock carries bag time, and the nodes' clocks followed it (the player's last /clock
    # may run a tick past the last message before it notices the end)
    clock = [_ns(c.clock) for c in got['clock']]
    slack = 50_000_000
    assert clock and clock == sorted(clock) and first <= clock[0] and clock[-1] <= end + slack
    assert last < sim_end <= end + slack
    # Commands carry the set-point stamps (the recorded ones).
    n = gap_bag['count']
    log_of = gap_bag['log_of_stamp']
    outputs = {}
    for topic in ('joint_commands', 'torque_commands'):
        out = {_ns(m.header.stamp) for m in got[topic]}
        # (depth-10 queues may drop some on a loaded machine; this test is about time)
        assert len(out) >= 0.3 * n and out <= set(log_of), topic
        outputs[topic] = out
    # bag time at which each node got its last input: the log time of its last output's stamp
    # Status names carry the node's full name (diagnostics.diagnostic_prefix): the namespace.
    prefix = ns.lstrip('/')
    last_in = {f'{prefix}/ik_node: tool_setpoint input': log_of[max(outputs['joint_commands'])],
               f'{prefix}/dynamics_node: joint_commands input':
               log_of[max(outputs['torque_commands'])]}
    for name, last in last_in.items():
        reports = [r for r in _statuses(got, name) if r[0] > 0]  # 0: before the first /clock
        assert reports, name
        # every report is stamped with bag time, none with the wall time of the test
        assert all(first - NS // 10 <= r[0] <= end + slack for r in reports), name
        # while the set-points arrive: OK (the first report may precede the first one)
        during = [r for r in reports if first + TIMEOUT * NS < r[0] <= last]
        assert during and all(r[1] == 0 for r in during), (name, during)
        # STALE from input_timeout of bag time after the last set-point, not before
        after = [r for r in reports if r[0] > last]
        stale = [r for r in after if r[1] == 3]
        assert stale, (name, after)
        assert all(r[1] == 0 for r in after if r[0] < last + TIMEOUT * NS - 20_000_000), name
        assert stale[0][0] <= last + TIMEOUT * NS + NS / DIAG_RATE + 30_000_000, name
        assert all(r[1] == 3 for r in after if r[0] > last + TIMEOUT * NS + 30_000_000), name
        # the age in the report is bag time since the last message
        for stamp, _, values in stale:
            assert float(values['age']) == pytest.approx((stamp - last) * 1e-9, abs=0.03)
        # 1.0 s of bag time in the gap holds ~10 reports at 10 Hz whatever the rate
        assert 8 <= len(after) <= 11, (name, rate, len(after))
