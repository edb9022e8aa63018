"""Writer round trips checked by two independent readers: rosbags and mcap-ros2-support."""

import math
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from orthowrist_ros.bag import qos, schema
from orthowrist_ros.bag.reader import BagReader, bag_info
from orthowrist_ros.bag.writer import Rosbag2McapWriter


def _messages():
    """A few messages of the suite's types, with distinct contents, header stamps in ns."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Transform, Twist, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    out = []
    for i in range(5):
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = 100 + i, 1000 * i + 7
        js.header.frame_id = 'wrist_base'
        js.name = ['actuator_1', 'actuator_2', 'passive_3', 'passive_4']
        js.position = [0.1 * i, -0.2, 0.3, math.pi]
        js.velocity = [1.0, 2.0, 3.0, float(i)]
        js.effort = [0.5, -0.5, 0.0, 0.0]
        out.append(('/joint_states', 'sensor_msgs/msg/JointState', js))
        traj = MultiDOFJointTrajectory()
        traj.header.stamp.sec = 100 + i
        traj.joint_names = ['tool']
        point = MultiDOFJointTrajectoryPoint()
        tf = Transform()
        tf.rotation.w, tf.rotation.x = 0.6, 0.8
        tf.translation.z = -0.05 * i
        tw = Twist()
        tw.angular.x = 0.25 * i
        point.transforms = [tf]
        point.velocities = [tw]
        point.accelerations = [Twist()]
        point.time_from_start.nanosec = 1_000_000
        traj.points = [point]
        out.append(('/tool_setpoint', 'trajectory_msgs/msg/MultiDOFJointTrajectory', traj))
        wrench = WrenchStamped()
        wrench.header.stamp.sec = 100 + i
        wrench.wrench.force.x = 12.5 * i
        out.append(('/tool_wrench', 'geometry_msgs/msg/WrenchStamped', wrench))
        diag = DiagnosticArray()
        diag.header.stamp.sec = 100 + i
        diag.status = [DiagnosticStatus(level=b'\x01', name='dynamics: actuator_1 torque',
                                        message='above continuous', hardware_id='m1',
                                        values=[KeyValue(key='value', value=str(i))])]
        out.append(('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', diag))
        clock = Clock()
        clock.clock.sec = 100 + i
        out.append(('/clock', 'rosgraph_msgs/msg/Clock', clock))
        out.append(('/chatter', 'std_msgs/msg/String', String(data=f'hello {i} \u00e9')))
    return out


def _plain(value, ref):
    """`value` (rosbags or mcap_ros2 object, or rclpy) as plain Python, shaped by rclpy's `ref`."""
    if hasattr(ref, 'get_fields_and_field_types'):
        return {n: _plain(getattr(value, n), getattr(ref, n))
                for n in ref.get_fields_and_field_types()}
    if isinstance(ref, bytes) and len(ref) == 1:
        return value if isinstance(value, int) else value[0]
    if hasattr(value, 'tolist'):
        value = value.tolist()
    if isinstance(value, (bytes, bytearray)):
        value = list(value)
    if isinstance(value, (list, tuple)):
        refs = list(ref)
        assert len(refs) == len(value)
        return [_plain(v, r) for v, r in zip(value, refs)]
    return value


def _same(obj, msg) -> bool:
    """Whether a decoded `obj` equals the published rclpy message `msg`, field by field."""
    return _plain(obj, msg) == _plain(msg, msg)


def _stamp(msg):
    header = getattr(msg, 'header', None)
    return None if header is None else header.stamp.sec * 10 ** 9 + header.stamp.nanosec


@pytest.fixture(params=[False, True], ids=['inline', 'background'])
def recorded(tmp_path: Path, request):
    """Write messages with rclpy's CDR; return (path, [(topic, type, msg, log_ns, cdr)])."""
    path = tmp_path / 'run.mcap'
    written = []
    profiles = qos.dump_profiles([qos.default_profile('reliable', 'volatile', 10)])
    with Rosbag2McapWriter(path, chunk_size=2048, background=request.param) as writer:
        channels = {}
        for n, (topic, type_name, msg) in enumerate(_messages()):
            if topic not in channels:
                channels[topic] = writer.add_topic(topic, type_name, profiles)
            log_ns = 1_700_000_000_000_000_000 + n * 1000
            stamp = _stamp(msg)
            data = serialize_message(msg)
            writer.write(channels[topic], data, log_ns, stamp if stamp else None)
            written.append((topic, type_name, msg, log_ns, data))
        if not request.param:
            assert writer.counts()['/joint_states'] == 5
    assert writer.counts()['/joint_states'] == 5
    return path, written


def test_mcap_ros2_decoder_reads_every_message(recorded):
    path, written = recorded
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
        meta = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert header.profile == 'ros2'
    assert summary.statistics.message_count == len(written)
    assert len(summary.chunk_indexes) > 1
    assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
    assert len(decoded) == len(written)
    for (sch, channel, message, obj), (topic, type_name, msg, log_ns, _) in zip(decoded, written):
        assert channel.topic == topic and channel.message_encoding == 'cdr'
        assert sch.name == type_name and sch.encoding == 'ros2msg'
        assert message.log_time == log_ns
        assert message.publish_time == (_stamp(msg) or log_ns)
        assert _same(obj, msg)
        assert channel.metadata['topic_type_hash'] == schema.type_hash(type_name)
        assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert qos.parse_profiles(channel.metadata['offered_qos_profiles'])[0]['depth'] == 10
    assert len(meta) == 1


def test_rosbags_reads_every_message_via_serialized_metadata(recorded, tmp_path):
    """rosbags' AnyReader on a rosbag2 directory whose metadata.yaml is the bag's own record."""
    from rosbags.highlevel import AnyReader

    path, written = recorded
    with open(path, 'rb') as stream:
        meta = [m for m in make_reader(stream).iter_metadata() if m.name == 'rosbag2'][0]
    info = yaml.safe_load(meta.metadata['serialized_metadata'])
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == len(written)
    bagdir = tmp_path / 'bagdir'
    bagdir.mkdir()
    (bagdir / path.name).symlink_to(path)
    (bagdir / 'metadata.yaml').write_text(
        yaml.safe_dump({'rosbag2_bagfile_information': info}))
    with AnyReader([bagdir]) as reader:
        got = [(c.topic, c.msgtype, t, reader.deserialize(raw, c.msgtype))
               for c, t, raw in reader.messages()]
        qos_of = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert len(got) == len(written)
    for (topic, type_name, log_ns, obj), (wtopic, wtype, msg, wlog, _) in zip(got, written):
        assert (topic, type_name, log_ns) == (wtopic, wtype, wlog)
        assert _same(obj, msg)
    assert qos_of['/joint_states'][0].depth == 10
    assert qos_of['/joint_states'][0].reliability.name == 'RELIABLE'


def test_rosbags_mcap_storage_reads_the_file_directly(recorded):
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    path, written = recorded
    storage = McapReader(path)
    storage.open()
    try:
        store = get_typestore(Stores.EMPTY)
        for conn in storage.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn in storage.connections:
            # the embedded definition hashes to the installed type's RIHS01
            assert store.hash_rihs01(conn.msgtype) == schema.type_hash(conn.msgtype)
        got = [(c.topic, store.deserialize_cdr(raw, c.msgtype))
               for c, _, raw in storage.messages(storage.connections)]
    finally:
        storage.close()
    assert [t for t, _ in got] == [w[0] for w in written]
    assert all(_same(o, m) for (_, o), (_, _, m, _, _) in zip(got, written))


def test_own_reader_and_info(recorded):
    path, written = recorded
    reader = BagReader(path, strict=True)
    got = list(reader.messages())
    assert reader.complete and not reader.damage
    assert [(m.channel.topic, m.log_time_ns) for m in got] == \
        [(w[0], w[3]) for w in written]
    assert [m.data for m in got] == [w[4] for w in written]
    info = bag_info(path)
    by_name = {t['name']: t for t in info['topics']}
    assert by_name['/tool_setpoint']['count'] == 5
    assert by_name['/tool_setpoint']['type'] == 'trajectory_msgs/msg/MultiDOFJointTrajectory'
    assert info['message_count'] == len(written)
    assert info['duration_s'] == pytest.approx((written[-1][3] - written[0][3]) * 1e-9)
