"""The reference bags (bags/reference_*.mcap): readable by third parties, complete, analysable.

- they decode with `rosbags` (AnyReader, via the bag's own rosbag2 metadata) and `mcap_ros2`;
- they hold every pipeline topic, with counts and stamps consistent along the pipeline;
- `orthowrist bag info` reports them closed, undamaged, nothing lost;
- they draw the URDF by themselves: robot_description, /tf_static once (offered transient
  local) and /tf at the default tf_rate, the frames of every link at the model's pose;
- `orthowrist report` on the demo bag: the steady-part peaks of the joint rates (and the
  accelerations and feed-forward torques) agree with `orthowrist table2 --method exact` for
  R = 0.15 m, gamma = 45 deg within 1 %; without feed-forward the tracking error is larger.
"""

import io
import json
import math
import os
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest
import yaml

from helpers import ROOT, stop_process

BAGS = ROOT / 'bags'
PARAMS = BAGS / 'reference_wrist.yaml'
DEMO = BAGS / 'reference_traj2_r015_g45.mcap'
WRENCH = BAGS / 'reference_traj2_wrench.mcap'
FF_OFF = BAGS / 'reference_traj2_ff_off.mcap'
ALL = (DEMO, WRENCH, FF_OFF)
PIPELINE = {'/tool_setpoint': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
            '/joint_commands': 'trajectory_msgs/msg/JointTrajectory',
            '/torque_commands': 'sensor_msgs/msg/JointState',
            '/joint_states': 'sensor_msgs/msg/JointState',
            '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
RADIUS, GAMMA_DEG = 0.15, 45.0


def _ids(path: Path) -> str:
    return path.stem


def _counts(path: Path) -> dict:
    from orthowrist_ros.bag.reader import bag_info
    return {t['name']: t['count'] for t in bag_info(path)['topics']}


def test_reference_bags_exist_and_are_small():
    sizes = [p.stat().st_size for p in ALL]
    assert all(s > 100_000 for s in sizes)
    assert sum(sizes) < 5_000_000
    assert PARAMS.is_file()


@pytest.mark.parametrize('path', ALL, ids=_ids)
def test_decodes_with_mcap_ros2(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        counts = {}
        last_stamp = {}
        for schema, channel, message, obj in reader.iter_decoded_messages(
                log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            if channel.topic == '/joint_commands':
                assert list(obj.joint_names) == ['actuator_1', 'actuator_2', 'passive_3',
                                                 'passive_4']
                assert len(obj.points[0].accelerations) == 4
            if channel.topic == '/torque_commands':
                assert list(obj.name) == ['actuator_1', 'actuator_2']
                assert all(math.isfinite(x) for x in obj.effort)
            if channel.topic in PIPELINE and hasattr(obj, 'header'):
                last_stamp[channel.topic] = obj.header.stamp.sec
    assert summary.statistics.message_count == sum(counts.values())
    assert counts == _counts(path)
    assert set(PIPELINE) <= set(counts)


@pytest.mark.parametrize('path', ALL, ids=_ids)
def test_decodes_with_rosbags_anyreader(path, tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    with open(path, 'rb') as stream:
        meta = [m for m in make_reader(stream).iter_metadata() if m.name == 'rosbag2'][0]
    info = yaml.safe_load(meta.metadata['serialized_metadata'])
    bagdir = tmp_path / path.stem
    bagdir.mkdir()
    (bagdir / path.name).symlink_to(path)
    (bagdir / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}))
    counts = {}
    with AnyReader([bagdir]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        wanted = [c for c in reader.connections if c.topic in PIPELINE]
        for conn, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == '/joint_states':
                assert len(msg.position) == 4
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    for topic, type_name in PIPELINE.items():
        assert types[topic] == type_name
    assert counts == {t: n for t, n in _counts(path).items() if t in PIPELINE}
    assert qos['/joint_commands'][0].reliability.name == 'RELIABLE'


@pytest.mark.parametrize('path', ALL, ids=_ids)
def test_pipeline_topics_have_consistent_counts_and_stamps(path):
    from orthowrist_ros.analysis import bagdata
    from orthowrist_ros.bag.reader import bag_info

    info = bag_info(path)
    counts = {t['name']: t['count'] for t in info['topics']}
    received = {t['name']: t['received'] for t in info['topics']}
    assert info['complete'] and info['damage'] == []
    assert received == counts  # the recorder lost nothing
    n = counts['/joint_commands']
    assert n > 1800  # at least 1.8 s of set-points at 1 kHz
    assert counts['/torque_commands'] == n
    # the recorder may subscribe a few set-points after the first one went out, and the last
    # one or two may still be in flight through the pipeline when the run ends
    assert n - 5 <= counts['/tool_setpoint'] <= n + 2
    assert counts['/joint_states'] >= n  # one per command, plus the motor timer's
    # Every node's report at least once: 1 Hz per node (10 Hz in the bags recorded before
    # that default, bags/README.md).
    assert counts['/diagnostics'] >= 5
    assert ('/tool_wrench' in counts) == (path == WRENCH)
    data = bagdata.load_bag(path)
    jc, tc, js = data.joint_commands.stamp_ns, data.torque_commands.stamp_ns, \
        data.joint_states.stamp_ns
    assert np.array_equal(np.sort(jc), np.sort(tc))  # one torque command per joint command
    assert np.isin(jc, js).mean() > 0.99  # and a measured state at each set-point time
    assert np.all(np.diff(np.sort(jc)) > 0)


@pytest.mark.parametrize('path', ALL, ids=_ids)
def test_tf_draws_every_link_of_the_urdf_at_the_models_pose(path):
    """A TF buffer from the bag alone: /tf_static (transient local in the bag's metadata) and
    each /tf composed by hand give the model at the joint state of its stamp, every link."""
    from bag_tf import bag_tf_deviations, decode_topics, offered_qos
    from orthowrist_ros.bag.reader import BagReader, rosbag2_metadata
    from orthowrist_ros.model.parameters import load_parameters
    from orthowrist_ros.model.urdf import urdf_joints, urdf_text
    from orthowrist_ros.nodes.visualization_node import SPECS

    params = load_parameters(str(PARAMS))
    reader = BagReader(path)
    decoded = decode_topics(reader.messages(), ('/tf', '/tf_static', '/joint_states',
                                                '/robot_description'))
    channels = {c.topic: c for c in reader.channels.values()}
    assert [d.data for d in decoded['/robot_description']] == [
        urdf_text(params, source='the parameters of /visualization_node')]
    # /tf_static and robot_description reach a late subscriber (a player's, RViz's): the
    # recorder kept the offered QoS in the channel and in the rosbag2 metadata ros2 bag reads.
    latched = [('transient_local', 'reliable')]
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in rosbag2_metadata(reader)['topics_with_message_count']}
    for topic in ('/tf_static', '/robot_description'):
        assert offered_qos(channels[topic]) == latched, topic
        assert [(q['durability'], q['reliability'])
                for q in topics[topic]['offered_qos_profiles']] == latched, topic
    # The URDF's fixed joints on /tf_static, its moving ones in every /tf, by link name.
    joints = urdf_joints(params)
    moving = [(j.parent, j.child) for j in joints if j.kind != 'fixed']
    assert [(t.header.frame_id, t.child_frame_id) for t in
            decoded['/tf_static'][0].transforms] == [(j.parent, j.child) for j in joints
                                                     if j.kind == 'fixed']
    assert {frozenset((t.header.frame_id, t.child_frame_id) for t in msg.transforms)
            for msg in decoded['/tf']} == {frozenset(moving)}
    # Decimated by the joint states' stamps to the default tf_rate, none left out.
    period = round(1e9 / next(s.default for s in SPECS if s.name == 'tf_rate'))
    stamps = np.array([m.transforms[0].header.stamp.sec * 1_000_000_000
                       + m.transforms[0].header.stamp.nanosec for m in decoded['/tf']])
    assert np.diff(stamps).min() >= period
    js = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
          for m in decoded['/joint_states']]
    assert len(stamps) >= 0.9 * (max(js) - min(js)) / period
    # The recorder subscribes joint_states with the first set-point: at most the first /tf
    # may draw a state it did not record.
    deviations, first = bag_tf_deviations(decoded, params.tool_length)
    assert first <= 1
    assert max(deviations) < 1e-9


@pytest.mark.parametrize('path', ALL, ids=_ids)
def test_orthowrist_bag_info(path):
    from orthowrist_ros.cli import main

    out = io.StringIO()
    with redirect_stdout(out):
        assert main(['bag', 'info', str(path), '--json']) == 0
    report = json.loads(out.getvalue())
    assert report['complete'] and not report['damage']
    assert 1.5 < report['duration_s'] < 5.0
    assert report['message_count'] == sum(t['count'] for t in report['topics'])
    out = io.StringIO()
    with redirect_stdout(out):
        assert main(['bag', 'info', str(path)]) == 0
    assert '/torque_commands' in out.getvalue() and 'lost 0' in out.getvalue()


def steady_window(path: Path):
    """[start, end] s (report time) of the constant-speed part, from the set-points.

    The tool direction's angular speed |dv/dt| = |w x v| is constant on the path at full
    speed: the approach move and the jerk-limited ramps are below it.
    """
    from rclpy.serialization import deserialize_message
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from orthowrist_ros.analysis import bagdata
    from orthowrist_ros.bag.reader import BagReader
    from orthowrist_ros.wire.codec import read_setpoint

    stamps, speed = [], []
    for m in BagReader(path).messages():
        if m.channel.topic == '/tool_setpoint':
            msg = deserialize_message(m.data, MultiDOFJointTrajectory)
            reason, _, vd, _ = read_setpoint(msg)
            assert reason is None
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            speed.append(math.sqrt(sum(c * c for c in vd)))
    stamps, speed = np.array(stamps), np.array(speed)
    steady = np.flatnonzero(speed >= speed.max() * (1.0 - 1e-6))
    assert np.all(np.diff(steady) == 1), 'the full-speed part is not one interval'
    t0 = bagdata.load_bag(path, ['joint_states']).t0_ns
    return (stamps[steady[0]] - t0) * 1e-9, (stamps[steady[-1]] - t0) * 1e-9


def test_report_steady_peaks_match_table2_exact():
    from orthowrist_ros.analysis import report, tables
    from orthowrist_ros.model.parameters import load_parameters

    params = load_parameters(str(PARAMS))
    start, end = steady_window(DEMO)
    # two revolutions at V = 1 m/s on R = 0.15 m: 2 x 2 pi R / V
    assert end - start == pytest.approx(2 * 2 * math.pi * RADIUS, abs=0.01)
    rep = report.bag_report(DEMO, params, start, end)
    (row,) = tables.table2_rows(params, 'exact', [GAMMA_DEG], [RADIUS])
    for j, (name, joint) in enumerate(rep['joints'].items()):
        print(f"{name}: measured {joint['peak_rate_rad_s']:.5f}, commanded "
              f"{joint['commanded_peak_rate_rad_s']:.5f}, table2 exact {row['max_rate'][j]:.5f}"
              ' rad/s')
        assert joint['peak_rate_rad_s'] == pytest.approx(row['max_rate'][j], rel=0.01)
        assert joint['commanded_peak_rate_rad_s'] == pytest.approx(row['max_rate'][j],
                                                                   rel=0.01)
        assert joint['commanded_peak_accel_rad_s2'] == pytest.approx(row['max_accel'][j],
                                                                     rel=0.01)
    for a, name in enumerate(('actuator_1', 'actuator_2')):
        assert rep['joints'][name]['peak_feedforward_nm'] == pytest.approx(
            row['max_torque'][a], rel=0.01)
    # The closed form of docs/model.md as well: (V / R) tan(gamma), (V / R) sin(gamma).
    peaks = tables.traj_two_closed_form_peaks(RADIUS, math.radians(GAMMA_DEG))
    assert row['max_rate'][0] == pytest.approx(peaks['actuator_rate'], rel=1e-6)
    assert row['max_rate'][2] == pytest.approx(peaks['passive_rate'], rel=1e-6)
    assert rep['damage'] == []


def _report_json(bag: Path) -> dict:
    """`orthowrist report BAG --json` over the bag's steady window."""
    from orthowrist_ros.cli import main

    start, end = steady_window(bag)
    out = io.StringIO()
    with redirect_stdout(out):
        assert main(['report', str(bag), '--json', '--config', str(PARAMS), '--start',
                     str(start), '--end', str(end)]) == 0
    return json.loads(out.getvalue())


def test_report_cli_and_feed_forward_matters():
    on = _report_json(DEMO)
    assert on['samples'] > 1800
    off = _report_json(FF_OFF)
    for name in ('actuator_1', 'actuator_2'):
        e_on = on['tracking_error'][name]['rms_rad']
        e_off = off['tracking_error'][name]['rms_rad']
        print(f'{name}: steady RMS tracking error {e_on * 1e3:.4f} mrad with feed-forward, '
              f'{e_off * 1e3:.4f} mrad without')
        assert e_off > 5.0 * e_on


@pytest.mark.ros
@pytest.mark.slow
def test_bag_play_cli_rate_loop_selection_remap_offset(ros_context, domain_id, spin):
    """`orthowrist bag play` on the demo bag, as a process: --rate 2 --loop, --topics, --remap
    and --start-offset end to end; stopped by SIGINT after two passes."""
    import signal
    import subprocess
    import sys

    from helpers import ros_env
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from orthowrist_ros.bag.reader import BagReader
    from orthowrist_ros.runtime.spin import make_executor

    offset = 1.0
    # unique names: other test runs on the machine may share the ROS domain
    ns = f'/play_{os.getpid()}_{domain_id}'
    logs = {}
    for m in BagReader(DEMO).messages():
        if m.channel.topic == '/tool_setpoint':
            logs[m.publish_time_ns] = m.log_time_ns
    first_log = min(logs.values())
    node = Node('listener', context=ros_context)
    stamps = []
    node.create_subscription(
        MultiDOFJointTrajectory, f'{ns}/replayed',
        lambda m: stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec),
        QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    # The EventsExecutor: the listener takes 2 kHz of set-points with room to spare.
    executor = make_executor(ros_context)
    executor.add_node(node)
    orthowrist = str(Path(sys.executable).parent / 'orthowrist')
    cmd = [orthowrist, 'bag', 'play', str(DEMO), '--rate', '2',
           '--loop', '--topics', '/tool_setpoint', '/joint_states', '--remap',
           f'/tool_setpoint:={ns}/replayed', f'/joint_states:={ns}/joint_states',
           '--start-offset', str(offset), '--delay', '1.0',
           '--json']
    proc = subprocess.Popen(cmd, env=ros_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)

    def wrapped() -> int:
        # passes so far: a stamp older than its predecessor starts a new one
        return sum(1 for a, b in zip(stamps, stamps[1:]) if b < a)
    try:
        assert spin(executor, lambda: wrapped() >= 2 or proc.poll() is not None, 60.0)
        publishers = {t: node.count_publishers(f'{ns}{t}') for t in
                      ('/replayed', '/tool_setpoint', '/joint_states', '/joint_commands')}
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20.0)
    finally:
        stop_process(proc)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
    assert proc.returncode == 0, err
    report = json.loads(out)
    assert report['interrupted'] and not report['finished'] and report['loops'] >= 2
    assert set(report['published']) == {'/tool_setpoint', '/joint_states'}
    assert publishers == {'/replayed': 1, '/tool_setpoint': 0, '/joint_states': 1,
                          '/joint_commands': 0}
    # every pass starts `offset` s of bag time after the first message, and plays in order
    starts = [0] + [i + 1 for i, (a, b) in enumerate(zip(stamps, stamps[1:])) if b < a]
    assert len(starts) >= 3
    earliest = min(logs[s] for s in stamps)
    assert earliest >= first_log + offset * 1e9
    passes = [stamps[i:j] for i, j in zip(starts, starts[1:])]
    for one_pass in passes:
        assert one_pass == sorted(one_pass)
    # a full pass: the set-points from the offset to the end. The player's writer has the
    # recorded keep-last 10: a player starved for a while on a loaded host publishes what is
    # due at once and DDS keeps the newest 10 of the burst (rosbag2's player does the same),
    # so one pass of two may lose many; the other is whole.
    assert max(len(p) for p in passes) >= 0.9 * sum(1 for v in logs.values()
                                                    if v >= first_log + offset * 1e9)
    assert logs[stamps[starts[1]]] - (first_log + offset * 1e9) < 5_000_000
