"""recorder_node: records late topics with their QoS, survives kill -9, closes on SIGTERM."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from helpers import ROOT, ros_env, spin_until, stop_process
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from orthowrist_ros.bag import qos as qos_yaml
from orthowrist_ros.bag.reader import BagReader, bag_info
from orthowrist_ros.bag.recover import recover
from orthowrist_ros.bag.writer import BagWriteError

pytestmark = pytest.mark.ros


def _joint_state(i: int):
    from sensor_msgs.msg import JointState

    msg = JointState(name=['actuator_1', 'actuator_2'], position=[0.01 * i, 0.5],
                     velocity=[float(i), -1.0], effort=[0.1, 0.2])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + i, 17
    return msg


@contextlib.contextmanager
def _recording_joint_states(ros_context, tmp_path, spin):
    """Yield (recorder of /joint_states, its executor, a publisher matched to it)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    recorder = _recorder(ros_context, tmp_path, flush_interval=0.05, topics=['/joint_states'])
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        pub = source.create_publisher(JointState, 'joint_states', 100)
        assert spin(executor, lambda: pub.get_subscription_count() > 0, 10.0)
        yield recorder, executor, pub
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()
        source.destroy_node()


def _recorder(ros_context, tmp_path, namespace='/', **params):
    from rclpy.parameter import Parameter

    from orthowrist_ros.nodes.recorder_node import RecorderNode

    overrides = [Parameter('output_dir', value=str(tmp_path)), Parameter('output', value='r.mcap'),
                 Parameter('discovery_period', value=0.05)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return RecorderNode(context=ros_context, namespace=namespace, parameter_overrides=overrides)


def test_records_topics_appearing_later_with_their_qos(ros_context, tmp_path, spin):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    recorder = _recorder(ros_context, tmp_path, exclude=['/diagnostics', '/rosout',
                                                         '/parameter_events'])
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        spin(executor, lambda: False, 0.2)  # the recorder runs before the topics exist
        js_pub = source.create_publisher(JointState, 'joint_states', QoSProfile(depth=50))
        latched = QoSProfile(depth=3, reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        str_pub = source.create_publisher(String, 'status_text', latched)
        assert spin(executor, lambda: js_pub.get_subscription_count() > 0
                    and str_pub.get_subscription_count() > 0, 10.0)
        sent = [_joint_state(i) for i in range(30)]
        for msg in sent:
            js_pub.publish(msg)
            executor.spin_once(timeout_sec=0)
        texts = [String(data=f'state {i}') for i in range(3)]
        for msg in texts:
            str_pub.publish(msg)
        assert spin(executor, lambda: recorder.received.get('/joint_states') == 30
                    and recorder.received.get('/status_text') == 3, 10.0)
        result = recorder.close()
    finally:
        executor.shutdown(timeout_sec=1.0)
        recorder.destroy_node()
        source.destroy_node()
    assert result['topics']['/joint_states'] == {
        'type': 'sensor_msgs/msg/JointState', 'received': 30, 'written': 30}
    assert result['lost'] == 0 and result['error'] is None

    path = tmp_path / 'r.mcap'
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = [(c.topic, m, o) for _, c, m, o in reader.iter_decoded_messages()]
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        meta = [m for m in reader.iter_metadata() if m.name == 'rosbag2'][0]
    assert set(channels) == {'/joint_states', '/status_text'}
    js = [(m, o) for t, m, o in decoded if t == '/joint_states']
    assert [list(o.position) for _, o in js] == [list(m.position) for m in sent]
    assert [m.publish_time for m, _ in js] == [(1000 + i) * 10 ** 9 + 17 for i in range(30)]
    assert all(m.log_time > 1_600_000_000 * 10 ** 9 for m, _ in js)
    assert [o.data for t, _, o in decoded if t == '/status_text'] == [m.data for m in texts]
    # DDS discovery carries reliability and durability (not the history depth)

    def offered(topic):
        (profile,) = qos_yaml.parse_profiles(channels[topic].metadata['offered_qos_profiles'])
        return profile['reliability'], profile['durability']

    assert offered('/status_text') == ('best_effort', 'transient_local')
    assert offered('/joint_states') == ('reliable', 'volatile')
    info = yaml.safe_load(meta.metadata['serialized_metadata'])
    assert json.loads(info['custom_data']['orthowrist.received']) == {
        '/joint_states': 30, '/status_text': 3}
    report = bag_info(path)
    assert {t['name']: (t['count'], t['received']) for t in report['topics']} == {
        '/joint_states': (30, 30), '/status_text': (3, 3)}


def test_unwritable_output_is_a_clear_error(ros_context, tmp_path):
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('')
    with pytest.raises(BagWriteError, match=str(blocker / 'sub')):
        _recorder(ros_context, blocker / 'sub')


def _start_recorder(domain: int, out: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, '-m', 'orthowrist_ros.nodes.recorder_node', '--ros-args',
           '-p', f'output_dir:={out.parent}', '-p', f'output:={out.name}',
           '-p', 'discovery_period:=0.05', '-p', 'flush_interval:=0.2', *extra]
    env = ros_env(domain)
    env['PYTHONPATH'] = str(ROOT) + os.pathsep + env.get('PYTHONPATH', '')
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _count(path: Path) -> int:
    try:
        return sum(1 for m in BagReader(path).messages() if m.channel.topic == '/joint_states')
    except (OSError, ValueError):
        return 0


def _publish_until(executor, pub, condition, timeout: float, start: int = 0) -> int:
    """Publish JointStates while spinning until `condition()`; returns how many were sent."""
    deadline = time.monotonic() + timeout
    n = start
    while time.monotonic() < deadline and not condition():
        pub.publish(_joint_state(n))
        n += 1
        executor.spin_once(timeout_sec=0.005)
    assert condition()
    return n


def test_kill_9_then_recover(ros_context, domain_id, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    out = tmp_path / 'killed.mcap'
    proc = _start_recorder(domain_id, out)
    node = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        pub = node.create_publisher(JointState, 'joint_states', 1000)
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0)
        # mid-recording: messages reach the disk through the time-based flush alone
        sent = _publish_until(executor, pub, lambda: _count(out) > 20, 15.0)
        # after publishing stops, everything sent is flushed within flush_interval
        assert spin_until(executor, lambda: _count(out) == sent, 10.0)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        stop_process(proc)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
    damaged = BagReader(out)
    assert len(list(damaged.messages())) >= sent and not damaged.complete
    report = recover(out)
    assert report['topics']['/joint_states'] == sent
    with open(out, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        velocities = [o.velocity[0] for _, c, _, o in reader.iter_decoded_messages()
                      if c.topic == '/joint_states']
        assert reader.get_summary().statistics.message_count >= sent
    assert velocities == [float(i) for i in range(sent)]


def test_sigterm_closes_the_bag(ros_context, domain_id, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    out = tmp_path / 'term.mcap'
    proc = _start_recorder(domain_id, out, '-p', 'exclude:=[/rosout,/parameter_events]')
    node = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        pub = node.create_publisher(JointState, 'joint_states', 1000)
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0)
        sent = _publish_until(executor, pub, lambda: _count(out) >= 5, 15.0)
        assert spin_until(executor, lambda: _count(out) == sent, 10.0)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=15)
    finally:
        stop_process(proc)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
    assert proc.returncode == 0, stderr
    result = json.loads(stdout.strip().splitlines()[-1])
    assert result['topics']['/joint_states']['written'] == sent
    assert result['lost'] == 0
    reader = BagReader(out, strict=True)
    assert sum(1 for m in reader.messages() if m.channel.topic == '/joint_states') == sent
    assert reader.complete
    with open(out, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.chunk_indexes


def test_unwritable_output_subprocess_exits_with_the_path(domain_id, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    proc = _start_recorder(domain_id, blocker / 'x' / 'y.mcap')
    try:
        _, stderr = proc.communicate(timeout=20)
    finally:
        stop_process(proc)
    assert proc.returncode == 1
    assert str(blocker / 'x') in stderr


def test_receive_time_follows_use_sim_time(ros_context, tmp_path):
    from rclpy.parameter import Parameter

    recorder = _recorder(ros_context, tmp_path, use_sim_time=True)
    try:
        assert recorder._now_ns is not time.time_ns  # the ROS clock (its /clock time)
        recorder.set_parameters([Parameter('use_sim_time', value=False)])
        assert recorder._now_ns is time.time_ns  # what the ROS clock gives without sim time
        recorder.close()
    finally:
        recorder.destroy_node()


@pytest.mark.parametrize('namespace, name', [('/', 'recorder: bag'),
                                             ('/left', 'left/recorder: bag')])
def test_the_bag_status_is_named_by_the_nodes_full_name(ros_context, tmp_path, namespace,
                                                        name):
    # As the other nodes' statuses (diagnostics.diagnostic_prefix): the recorders of two
    # wrists side by side do not share a status name; the bag path stays the hardware_id.
    recorder = _recorder(ros_context, tmp_path, namespace=namespace)
    try:
        status = recorder.bag_status()
        assert status.name == name and status.hardware_id == str(tmp_path / 'r.mcap')
        recorder.close()
    finally:
        recorder.destroy_node()


def test_write_error_in_the_writer_thread_stops_the_recording(ros_context, tmp_path, spin,
                                                              monkeypatch):
    import errno

    from orthowrist_ros.bag import writer as writer_module

    with _recording_joint_states(ros_context, tmp_path, spin) as (recorder, executor, pub):
        for i in range(20):
            pub.publish(_joint_state(i))
        # in the file: flushed and fsynced (the fsync that fails keeps nothing it covers)
        assert spin(executor, lambda: _count(tmp_path / 'r.mcap') == 20, 10.0)

        def full(fd):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        monkeypatch.setattr(writer_module.os, 'fsync', full)
        pub.publish(_joint_state(20))
        # reported through the tick timer even when no further message arrives
        assert spin(executor, lambda: recorder.failed is not None, 10.0)
        monkeypatch.undo()
        result = recorder.close()
    assert 'No space left' in result['error'] and str(tmp_path / 'r.mcap') in result['error']
    assert result['received'] == 21 and result['written'] == 20
    assert result['lost'] == 1 and result['queued'] == 0
    got = [m for m in BagReader(tmp_path / 'r.mcap').messages()]
    assert [m.publish_time_ns for m in got] == [(1000 + i) * 10 ** 9 + 17 for i in range(20)]


def test_header_stamp_before_1970_is_recorded_with_receive_time(ros_context, tmp_path, spin):
    """A negative stamp (sec < 0) is no MCAP time: it used to end the recording."""
    with _recording_joint_states(ros_context, tmp_path, spin) as (recorder, executor, pub):
        early = _joint_state(0)
        early.header.stamp.sec = -5
        pub.publish(early)
        pub.publish(_joint_state(1))
        assert spin(executor, lambda: recorder.writer.message_count == 2, 10.0)
        spin(executor, lambda: False, 0.1)  # a tick of the writer thread's report
        assert recorder.failed is None
        result = recorder.close()
    assert result['error'] is None and result['received'] == result['written'] == 2
    assert result['lost'] == 0
    got = list(BagReader(tmp_path / 'r.mcap', strict=True).messages())
    assert got[0].publish_time_ns == got[0].log_time_ns
    assert got[1].publish_time_ns == 1001 * 10 ** 9 + 17


class _FixedNow:
    """Stands for the datetime module: every recorder starts in the same microsecond."""

    class datetime:  # noqa: N801 (the module's class name)
        @staticmethod
        def now():
            import datetime
            return datetime.datetime(2026, 1, 2, 3, 4, 5, 678901)


def _recorder_in(ros_context, directory: Path, namespace: str, **params):
    from rclpy.parameter import Parameter

    from orthowrist_ros.nodes.recorder_node import RecorderNode

    overrides = [Parameter('output_dir', value=str(directory)),
                 Parameter('discovery_period', value=0.05)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return RecorderNode(context=ros_context, namespace=namespace,
                        parameter_overrides=overrides)


def test_two_wrists_side_by_side_record_their_own_topics_into_their_own_bags(
        ros_context, tmp_path, spin, monkeypatch):
    """Same directory, same second (here the same microsecond), namespaces left and right.

    Both used to write one file (orthowrist_YYYYmmdd_HHMMSS.mcap, opened truncating), which
    ended DAMAGED with nothing recoverable, and each recorded the other wrist's topics too.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from orthowrist_ros.nodes import recorder_node

    monkeypatch.setattr(recorder_node, 'datetime', _FixedNow)
    left = _recorder_in(ros_context, tmp_path, 'left')
    right = _recorder_in(ros_context, tmp_path, 'right')
    again = _recorder_in(ros_context, tmp_path, 'left')  # a second left one, same name first
    everything = _recorder_in(ros_context, tmp_path, 'left', all_namespaces=True,
                              output='all.mcap')
    recorders = [left, right, again, everything]
    source = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    for node in recorders + [source]:
        executor.add_node(node)
    try:
        pubs = {side: source.create_publisher(JointState, f'/{side}/joint_states', 100)
                for side in ('left', 'right')}
        diag = source.create_publisher(DiagnosticArray, '/diagnostics', 10)
        assert spin(executor, lambda: pubs['left'].get_subscription_count() == 3
                    and pubs['right'].get_subscription_count() == 2, 15.0)
        for i in range(10):
            pubs['left'].publish(_joint_state(i))
            pubs['right'].publish(_joint_state(100 + i))
        diag.publish(DiagnosticArray())
        assert spin(executor, lambda: all(
            r.received.get(f'{r.get_namespace()}/joint_states') == 10
            and r.received.get('/diagnostics', 0) >= 1 for r in recorders), 15.0)
        results = [r.close() for r in recorders]
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in recorders + [source]:
            node.destroy_node()
    names = [Path(r['path']).name for r in results]
    assert names == ['orthowrist_left_20260102_030405_678901.mcap',
                     'orthowrist_right_20260102_030405_678901.mcap',
                     'orthowrist_left_20260102_030405_678901_1.mcap', 'all.mcap']
    for result, own, other in ((results[0], 'left', 'right'), (results[1], 'right', 'left'),
                               (results[2], 'left', 'right')):
        reader = BagReader(result['path'], strict=True)
        got = {}
        for m in reader.messages():
            got.setdefault(m.channel.topic, []).append(m.data)
        assert reader.complete and result['lost'] == 0 and result['error'] is None
        assert f'/{other}/joint_states' not in got and '/diagnostics' in got
        assert len(got[f'/{own}/joint_states']) == 10
        assert all(t == '/diagnostics' or t.startswith(f'/{own}/') or t in (
            '/rosout', '/parameter_events') for t in got), sorted(got)
    assert {'/left/joint_states', '/right/joint_states'} <= set(results[3]['topics'])


def test_an_existing_output_is_refused_and_left_as_it_was(ros_context, tmp_path):
    (tmp_path / 'r.mcap').write_bytes(b'an earlier run')
    with pytest.raises(BagWriteError, match=rf'{tmp_path / "r.mcap"} exists'):
        _recorder(ros_context, tmp_path)
    assert (tmp_path / 'r.mcap').read_bytes() == b'an earlier run'


def test_the_directory_removed_mid_run_is_an_error_with_exact_counts(
        ros_context, tmp_path, spin):
    """It used to say 'N of N written, 0 lost' and leave no file."""
    import shutil

    from diagnostic_msgs.msg import DiagnosticArray

    directory = tmp_path / 'bags'
    with _recording_joint_states(ros_context, directory, spin) as (recorder, executor, pub):
        statuses = []
        recorder_diag = recorder.create_subscription(  # on the recorder's own executor
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if s.name == 'recorder: bag'), 10)
        for i in range(20):
            pub.publish(_joint_state(i))
        assert spin(executor, lambda: recorder.writer.message_count == 20, 10.0)
        shutil.rmtree(directory)
        n = _publish_until(executor, pub, lambda: recorder.failed is not None, 15.0, start=20)
        assert spin(executor, lambda: any(s.level == b'\x02' for s in statuses), 10.0)
        result = recorder.close()
        recorder.destroy_subscription(recorder_diag)
    path = directory / 'r.mcap'
    assert not path.exists()
    assert str(path) in result['error'] and 'gone' in result['error']
    assert result['written'] == 0 and result['topics']['/joint_states']['written'] == 0
    assert result['lost'] == result['received'] and 20 < result['received'] <= n
    error = [s for s in statuses if s.level == b'\x02'][-1]
    assert str(path) in error.message and 'gone' in error.message
    assert error.hardware_id == str(path)
    assert {kv.key: kv.value for kv in error.values}['lost'] == str(result['received'])


def test_a_file_size_limit_stops_with_exact_counts_and_status_1(
        ros_context, domain_id, tmp_path):
    """RLIMIT_FSIZE (as a full disk): written = what the file holds, the rest lost, exit 1.

    The counts used to include the chunk whose write failed (4533 said, 2405 readable).
    """
    import resource

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    limit = 4 << 20

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # so that write() raises EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / 'limited.mcap'
    cmd = [sys.executable, '-m', 'orthowrist_ros.nodes.recorder_node', '--ros-args',
           '-p', f'output_dir:={tmp_path}', '-p', f'output:={out.name}',
           '-p', 'discovery_period:=0.05', '-p', 'flush_interval:=0.05',
           '-p', 'compression:=none', '-p', 'chunk_size:=65536',
           '-p', 'topics:=[/joint_states]']
    env = ros_env(domain_id)
    env['PYTHONPATH'] = str(ROOT) + os.pathsep + env.get('PYTHONPATH', '')
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=limited)
    node = Node('source', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        pub = node.create_publisher(JointState, 'joint_states', 1000)
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 20.0)
        big = _joint_state(0)
        big.position = [0.5] * 1000  # 8 kB a message: the limit in ~500 of them
        deadline = time.monotonic() + 60.0
        sent = 0
        while proc.poll() is None and time.monotonic() < deadline:
            big.header.stamp.sec = 1000 + sent
            pub.publish(big)
            sent += 1
            executor.spin_once(timeout_sec=0.002)
        stdout, stderr = proc.communicate(timeout=20)
    finally:
        stop_process(proc)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
    assert proc.returncode == 1, stderr
    result = json.loads(stdout.strip().splitlines()[-1])
    assert 'File too large' in result['error'] and str(out) in result['error']
    readable = sum(1 for m in BagReader(out).messages() if m.channel.topic == '/joint_states')
    assert result['written'] == result['topics']['/joint_states']['written'] == readable > 0
    assert result['lost'] == result['received'] - readable > 0
    assert os.path.getsize(out) <= limit and 'recording stopped' in stderr
    fixed = recover(out, tmp_path / 'fixed.mcap')
    assert fixed['topics'] == {'/joint_states': readable}
    from rosbags.rosbag2.storage_mcap import McapReader
    storage = McapReader(tmp_path / 'fixed.mcap')
    storage.open()
    try:
        assert sum(1 for _ in storage.messages(storage.connections)) == readable
    finally:
        storage.close()
