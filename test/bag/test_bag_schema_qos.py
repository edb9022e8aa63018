"""Schema text in rosbag2's layout, RIHS01 hashes and the offered_qos_profiles YAML."""

import sys
from pathlib import Path

import pytest
import yaml

from orthowrist_ros.bag import qos, schema

SHARE = Path(sys.prefix) / 'share'
SEP = '\n' + '=' * 80 + '\nMSG: '


def _file(pkg: str, name: str) -> str:
    return (SHARE / pkg / 'msg' / f'{name}.msg').read_text()


def test_vector3_stamped_layout_is_rosbag2s():
    # dependencies sorted by name, depth first, each once (rosbag2's get_full_text)
    expected = (_file('geometry_msgs', 'Vector3Stamped')
                + SEP + 'geometry_msgs/Vector3\n' + _file('geometry_msgs', 'Vector3')
                + SEP + 'std_msgs/Header\n' + _file('std_msgs', 'Header')
                + SEP + 'builtin_interfaces/Time\n' + _file('builtin_interfaces', 'Time'))
    assert schema.full_definition('geometry_msgs/msg/Vector3Stamped') == expected


def test_diagnostic_array_dependencies_deduplicated():
    text = schema.full_definition('diagnostic_msgs/msg/DiagnosticArray')
    expected = (_file('diagnostic_msgs', 'DiagnosticArray')
                + SEP + 'diagnostic_msgs/DiagnosticStatus\n'
                + _file('diagnostic_msgs', 'DiagnosticStatus')
                + SEP + 'diagnostic_msgs/KeyValue\n' + _file('diagnostic_msgs', 'KeyValue')
                + SEP + 'std_msgs/Header\n' + _file('std_msgs', 'Header')
                + SEP + 'builtin_interfaces/Time\n' + _file('builtin_interfaces', 'Time'))
    assert text == expected


def test_multidof_trajectory_each_dependency_once():
    text = schema.full_definition('trajectory_msgs/msg/MultiDOFJointTrajectory')
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(headers) == len(set(headers))
    assert set(headers) == {
        'MSG: trajectory_msgs/MultiDOFJointTrajectoryPoint', 'MSG: geometry_msgs/Transform',
        'MSG: geometry_msgs/Twist', 'MSG: geometry_msgs/Vector3',
        'MSG: geometry_msgs/Quaternion', 'MSG: builtin_interfaces/Duration',
        'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time'}


def test_dependencies_parse_like_rosbag2():
    text = '# comment Foo bar\nint32[3] a\nHeader h\npkg_b/Thing[<=4] t\nstring<=5 s\n' \
           'uint8 CONST=1\n'
    assert schema.msg_dependencies(text, 'pkg_a') == ['pkg_a/Header', 'pkg_b/Thing']


def test_type_hash_from_installed_json():
    h = schema.type_hash('sensor_msgs/msg/JointState')
    assert h.startswith('RIHS01_') and len(h) == len('RIHS01_') + 64
    assert schema.type_hash('sensor_msgs/JointState') == h


def test_unknown_type_is_a_clear_error():
    with pytest.raises(schema.DefinitionNotFoundError, match='no_such_pkg'):
        schema.full_definition('no_such_pkg/msg/Nothing')
    with pytest.raises(ValueError):
        schema.split_type_name('not a type')


def test_header_stamp_from_cdr():
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 456_789
    assert schema.has_header_first('sensor_msgs/msg/JointState')
    assert not schema.has_header_first('rosgraph_msgs/msg/Clock')
    assert schema.header_stamp_ns(serialize_message(msg)) == 1_700_000_123_000_456_789


def test_qos_yaml_as_rosbag2_jazzy_writes_it():
    text = qos.dump_profiles([qos.default_profile('best_effort', 'transient_local', 7)])
    assert text.splitlines() == [
        '- history: keep_last', '  depth: 7', '  reliability: best_effort',
        '  durability: transient_local', '  deadline:', '    sec: 9223372036',
        '    nsec: 854775807', '  lifespan:', '    sec: 9223372036', '    nsec: 854775807',
        '  liveliness: automatic', '  liveliness_lease_duration:', '    sec: 9223372036',
        '    nsec: 854775807', '  avoid_ros_namespace_conventions: false']
    assert qos.parse_profiles(text) == [qos.default_profile('best_effort', 'transient_local', 7)]


def test_qos_parses_integer_enums_of_older_bags():
    old = yaml.safe_dump([{
        'history': 1, 'depth': 5, 'reliability': 2, 'durability': 1,
        'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 1, 'nsec': 5},
        'liveliness': 3, 'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False}])
    (p,) = qos.parse_profiles(old)
    assert (p['history'], p['reliability'], p['durability'], p['liveliness']) == \
        ('keep_last', 'best_effort', 'transient_local', 'manual_by_topic')
    assert p['lifespan'] == {'sec': 1, 'nsec': 5}


def test_qos_errors_are_clear():
    with pytest.raises(qos.QosFormatError, match='depth'):
        qos.parse_profiles('- history: keep_last\n')
    with pytest.raises(qos.QosFormatError, match='reliability'):
        bad = qos.default_profile()
        bad['reliability'] = 'sometimes'
        qos.dump_profiles([bad])
    assert qos.parse_profiles('') == []


def test_qos_rclpy_round_trip():
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    profile = QoSProfile(depth=42, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=1, nanoseconds=250))
    as_dict = qos.profile_from_rclpy(profile)
    assert as_dict['deadline'] == {'sec': 1, 'nsec': 250}
    from orthowrist_ros.runtime.bag_qos import profile_to_rclpy
    back = profile_to_rclpy(as_dict)
    assert back.depth == 42 and back.reliability == ReliabilityPolicy.BEST_EFFORT
    assert back.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert back.deadline.nanoseconds == 1_000_000_250
    assert qos.profile_from_rclpy(back) == as_dict
