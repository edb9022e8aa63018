"""The fixed CDR layouts against rclpy's own serialization, and the byte path's refusals."""

import math
import random
import struct

import pytest
from geometry_msgs.msg import Transform, Twist
from hypothesis import given, settings, strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import (
    JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory,
    MultiDOFJointTrajectoryPoint)

from orthowrist_ros.model.kinematics import ACTUATOR_NAMES, ik_point, JOINT_NAMES
from orthowrist_ros.model.terminal_orientation import terminal_point
import builders
from orthowrist_ros.wire import codec
from orthowrist_ros import interface
from orthowrist_ros.wire import cdr as wire

RNG = random.Random(7)


def _setpoint(v=(0.3, -0.2, -0.93), stamp=(17, 123456789)):
    n = math.sqrt(sum(c * c for c in v))
    v = tuple(c / n for c in v)
    q, qd, qdd = ik_point(v, (0.4, 0.1, 0.15), (-1.0, 2.0, 0.5))
    quat, w, dw = terminal_point(q, qd, qdd)
    msg = builders.new_setpoint_message()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    builders.fill_setpoint(msg, quat, w, dw, v, 0.15)
    return msg, (quat, w, dw, v)


def _joint_command(values):
    msg = builders.new_joint_command()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 5, 6
    p = msg.points[0]
    p.positions, p.velocities, p.accelerations = values[0:4], values[4:8], values[8:12]
    return msg


def _joint_state(names, values, frame='wrist_base'):
    msg = JointState()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_797_000_000, 999_999_999
    msg.name = list(names)
    k = len(names)
    msg.position, msg.velocity, msg.effort = values[:k], values[k:2 * k], values[2 * k:3 * k]
    return msg


def _random(k):
    return [RNG.uniform(-10.0, 10.0) for _ in range(k)]


def test_packed_bytes_deserialize_to_the_same_message():
    # Our bytes, read by rclpy, and rclpy's bytes, read by us: the same numbers, bit for bit.
    msg, (quat, w, dw, v) = _setpoint()
    data = codec.setpoint_bytes(17 * 1_000_000_000 + 123456789, quat, w, dw, v, 0.15)
    assert deserialize_message(data, MultiDOFJointTrajectory) == msg
    layout = codec.SETPOINT_LAYOUT
    assert layout.unpack(serialize_message(msg)) == layout.unpack(data)

    for _ in range(20):
        values = _random(12)
        typed = _joint_command(values)
        data = codec.joint_command_bytes((5, 6), values[0:4], values[4:8], values[8:12])
        assert deserialize_message(data, JointTrajectory) == typed
        f = codec.JOINT_COMMAND_LAYOUT.unpack(serialize_message(typed))
        jc = codec.JOINT_COMMAND
        assert f[jc.positions] + f[jc.velocities] + f[jc.accelerations] == tuple(values)

        values = _random(6)
        typed = _joint_state(ACTUATOR_NAMES, values)
        data = codec.torque_command_bytes((1_797_000_000, 999_999_999), values[0:2],
                                          values[2:4], values[4:6])
        assert deserialize_message(data, JointState) == typed
        assert codec.read_torque_command_data(serialize_message(typed)) == (
            None, (1_797_000_000, 999_999_999), tuple(values))

        values = _random(12)
        typed = _joint_state(JOINT_NAMES, values)
        data = codec.joint_state_bytes((1_797_000_000, 999_999_999), values[0:4],
                                       values[4:8], values[8:12])
        assert deserialize_message(data, JointState) == typed


def test_each_pack_and_read_pair_names_the_same_fields():
    # What each *_bytes packs, read back by the names of codec's *Fields (the readers'
    # vocabulary), group by group; the names tile the values in packing order.
    sp = codec.SETPOINT
    f = codec.SETPOINT_LAYOUT.unpack(codec.setpoint_bytes(
        17 * 1_000_000_000 + 5, (0.1, 0.2, 0.3, 0.9), (1.0, 2.0, 3.0), (4.0, 5.0, 6.0),
        (0.5, 0.25, -0.75), 2.0))
    assert f[sp.stamp] == (17, 5) and f[sp.time_from_start] == (0, 0)
    assert f[sp.translation] == (1.0, 0.5, -1.5) and f[sp.rotation] == (0.1, 0.2, 0.3, 0.9)
    assert f[sp.angular_velocity] == (1.0, 2.0, 3.0)
    assert f[sp.angular_acceleration] == (4.0, 5.0, 6.0)
    assert f[sp.linear_velocity] == f[sp.linear_acceleration] == (0.0, 0.0, 0.0)
    jc = codec.JOINT_COMMAND
    f = codec.JOINT_COMMAND_LAYOUT.unpack(codec.joint_command_bytes(
        (3, 4), (1.0, 2.0, 3.0, 4.0), (5.0, 6.0, 7.0, 8.0), (9.0, 10.0, 11.0, 12.0)))
    assert (f[jc.stamp], f[jc.positions], f[jc.velocities], f[jc.accelerations],
            f[jc.time_from_start]) == ((3, 4), (1.0, 2.0, 3.0, 4.0), (5.0, 6.0, 7.0, 8.0),
                                       (9.0, 10.0, 11.0, 12.0), (0, 0))
    for fields, layout, pack, k in (
            (codec.TORQUE_COMMAND, codec.TORQUE_COMMAND_LAYOUT, codec.torque_command_bytes, 2),
            (codec.JOINT_STATE, codec.JOINT_STATE_LAYOUT, codec.joint_state_bytes, 4)):
        q, qd, tau = ([float(i + j * k) for i in range(k)] for j in range(3))
        f = layout.unpack(pack((7, 8), q, qd, tau))
        assert (f[fields.stamp], f[fields.position], f[fields.velocity], f[fields.effort]) == (
            (7, 8), tuple(q), tuple(qd), tuple(tau))
    for fields, layout in ((codec.SETPOINT, codec.SETPOINT_LAYOUT),
                           (codec.JOINT_COMMAND, codec.JOINT_COMMAND_LAYOUT),
                           (codec.TORQUE_COMMAND, codec.TORQUE_COMMAND_LAYOUT),
                           (codec.JOINT_STATE, codec.JOINT_STATE_LAYOUT)):
        assert [i for span in fields for i in range(span.start, span.stop)] == list(
            range(layout.arity))
    with pytest.raises(KeyError, match='no group'):
        codec.JOINT_STATE_LAYOUT.span('positions')
    with pytest.raises(ValueError, match='does not tile'):
        codec._tiling(codec.JointStateFields, codec.JOINT_STATE_LAYOUT, 'header.stamp',
                      'velocity', 'position', 'effort')


def test_layout_offsets_follow_cdr_alignment():
    # float64 aligned to 8 from the end of the encapsulation header; counts and strings to 4.
    layout = wire.FixedLayout('x').time('t').string('ab', 's').doubles(['a', 'b'], 'seq')
    layout.build()
    # header 4 | sec 4 nanosec 8 | len 12, 'ab\0' 16..19 | pad | len 20 | pad 24 | doubles 28
    assert layout.size == 44
    data = layout.pack(-3, 4, 1.5, -2.5)
    assert data[:4] == wire.ENCAPSULATION
    assert struct.unpack_from('<iI', data, 4) == (-3, 4)
    assert struct.unpack_from('<I', data, 20) == (2,)
    assert struct.unpack_from('<2d', data, 28) == (1.5, -2.5)
    assert layout.unpack(data) == (-3, 4, 1.5, -2.5)
    assert layout.unpack(data + b'\x00' * 4) == (-3, 4, 1.5, -2.5)  # a reader's slack


@pytest.mark.parametrize('change', ['frame', 'names', 'extra_joint', 'endianness'])
def test_other_shapes_are_not_read_by_the_layout_but_in_full(change):
    values = _random(6)
    typed = _joint_state(ACTUATOR_NAMES, values)
    if change == 'frame':
        typed.header.frame_id = ''
    elif change == 'names':
        typed.name = ['actuator_2', 'actuator_1']
    elif change == 'extra_joint':
        typed.name = list(JOINT_NAMES[:3])
        typed.position, typed.velocity, typed.effort = values[:2] + [0.0], values[2:4] + [0.0], \
            values[4:6] + [0.0]
    data = serialize_message(typed)
    if change == 'endianness':
        data = b'\x00\x00' + data[2:]  # claims big-endian: not our layout
    assert codec.TORQUE_COMMAND_LAYOUT.unpack(data) is None
    reason, stamp, got = codec.read_torque_command_data(data)
    typed_reason, typed_values = codec.read_torque_command(typed, ACTUATOR_NAMES)
    if change == 'endianness':
        assert reason is not None  # big-endian read of little-endian numbers: some refusal
        return
    assert (reason, got) == (typed_reason, typed_values)
    if reason is None:
        assert stamp == (1_797_000_000, 999_999_999)
    else:
        assert reason.kind == interface.WRONG_JOINTS


def test_byte_path_refuses_as_the_typed_path():
    # Each bad set-point refused for the same reason class by bytes and by the typed reader.
    cases = []
    msg, _ = _setpoint()
    msg.points[0].transforms[0].rotation.w = float('nan')
    cases.append((msg, interface.NON_FINITE))
    msg, _ = _setpoint()
    msg.points[0].transforms[0].rotation.w *= 1.01
    cases.append((msg, interface.NOT_UNIT))
    msg, _ = _setpoint()
    msg.header.frame_id = 'world'
    cases.append((msg, interface.WRONG_FRAME))
    msg, _ = _setpoint()
    msg.joint_names = ['wrist']
    cases.append((msg, interface.WRONG_JOINTS))
    msg, _ = _setpoint()
    msg.points = msg.points * 2
    cases.append((msg, interface.MALFORMED))
    for msg, kind in cases:
        reason = codec.read_setpoint_data(serialize_message(msg))[0]
        assert reason is not None and reason.kind == kind, (kind, reason)
        assert codec.read_setpoint(msg)[0].kind == kind
    msg, _ = _setpoint()
    reason, stamp, v, vd, vdd = codec.read_setpoint_data(serialize_message(msg))
    assert reason is None and stamp == (17, 123456789)
    assert (v, vd, vdd) == codec.read_setpoint(msg)[1:]

    values = _random(12)
    values[7] = float('inf')
    data = codec.joint_command_bytes((5, 6), values[0:4], values[4:8], values[8:12])
    assert codec.read_joint_command_data(data)[0].kind == interface.NON_FINITE
    typed = _joint_command(values[:12])
    typed.joint_names = list(reversed(JOINT_NAMES))
    reason = codec.read_joint_command_data(serialize_message(typed))[0]
    assert reason.kind == interface.WRONG_JOINTS


def test_truncated_bytes_are_refused_naming_the_field_and_byte():
    msg, _ = _setpoint()
    data = serialize_message(msg)
    reason = codec.read_setpoint_data(data[:30])[0]
    assert reason.kind == interface.MALFORMED
    assert '30 bytes do not deserialize as trajectory_msgs/msg/MultiDOFJointTrajectory' in reason
    assert 'where this layout has 228' in reason
    # A count that is not ours, and the data too short for what it claims.
    bad = bytearray(data)
    bad[44:48] = struct.pack('<I', 1000)
    reason = codec.read_setpoint_data(bytes(bad))[0]
    assert reason.kind == interface.MALFORMED
    assert 'points length at byte 44 is e8030000 where this layout has 01000000' in reason


def test_random_damage_never_raises():
    # Every flipped byte gives either a reading or a refusal, never an exception.
    readers = [(codec.read_setpoint_data, serialize_message(_setpoint()[0])),
               (codec.read_joint_command_data, serialize_message(_joint_command(_random(12)))),
               (codec.read_torque_command_data,
                serialize_message(_joint_state(ACTUATOR_NAMES, _random(6))))]
    refused = 0
    for read, data in readers:
        for _ in range(300):
            bad = bytearray(data)
            for _ in range(RNG.randint(1, 4)):
                bad[RNG.randrange(len(bad))] = RNG.randrange(256)
            cut = RNG.choice([len(bad), RNG.randrange(len(bad))])
            reason = read(bytes(bad[:cut]))[0]
            refused += reason is not None
    assert refused > 300  # many of the damaged messages were refused (not all: pads, values)


_TEXT = st.text(max_size=9)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(_TEXT, st.lists(_TEXT, max_size=6), st.integers(0, 3), st.integers(0, 3),
       st.integers(0, 3), st.integers(0, 3))
def test_counts_read_before_deserializing_are_rclpys(frame, names, points, transforms,
                                                     velocities, accelerations):
    # The counts of the byte path's pre-check against rclpy's serialization, and every cut of
    # those bytes read without an exception.
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id, msg.joint_names = frame, names
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform()] * transforms
    point.velocities, point.accelerations = [Twist()] * velocities, [Twist()] * accelerations
    msg.points = [point] * points
    data = serialize_message(msg)
    assert wire.names_count(data)[0] == len(names)
    count, got, at = wire.trajectory_counts(data, 6)
    assert (count, got) == (len(names), points)
    if points:
        assert wire.multi_dof_point_counts(data, at) == (transforms, velocities, accelerations)
    if names:
        assert wire.trajectory_counts(data, len(names) - 1)[1] is None  # not walked
    typed = JointTrajectory()
    typed.header.frame_id, typed.joint_names = frame, names
    typed.points = [JointTrajectoryPoint(positions=[1.0] * transforms)] * points
    assert wire.trajectory_counts(serialize_message(typed), 6)[:2] == (len(names), points)
    for cut in range(len(data)):
        wire.multi_dof_point_counts(data[:cut], wire.trajectory_counts(data[:cut], 6)[2])


def test_many_points_or_names_are_refused_by_their_counts_undeserialized(monkeypatch):
    # 60 points of a tool_setpoint (11 kB, under the size bound) took rclpy 1.5 ms to
    # deserialize, 150 of a joint command 1.7 ms, 1800 joint names 0.4 ms: a hundred times a
    # message of the chain. Their counts refuse them first, in the typed path's classes.
    calls = []
    monkeypatch.setattr(codec, 'deserialize_message',
                        lambda *args: calls.append(args) or pytest.fail('deserialized'))
    cases = []
    msg, _ = _setpoint()
    msg.points = msg.points * 60
    cases.append((codec.read_setpoint_data, msg, interface.MALFORMED, 'got 60'))
    msg, _ = _setpoint()
    msg.points[0].transforms = msg.points[0].transforms * 150
    cases.append((codec.read_setpoint_data, msg, interface.MALFORMED, 'got 150, 1, 1'))
    msg, _ = _setpoint()
    msg.joint_names = ['tool'] * 1200
    cases.append((codec.read_setpoint_data, msg, interface.WRONG_JOINTS, 'got 1200 names'))
    msg = _joint_command(_random(12))
    msg.points = msg.points * 100
    cases.append((codec.read_joint_command_data, msg, interface.MALFORMED, 'got 100'))
    msg = _joint_command(_random(12))
    msg.joint_names = ['abc'] * 1800
    cases.append((codec.read_joint_command_data, msg, interface.WRONG_JOINTS, 'got 1800'))
    msg = _joint_state(ACTUATOR_NAMES, _random(6))
    msg.name = ['b'] * 1500
    cases.append((codec.read_torque_command_data, msg, interface.WRONG_JOINTS, 'got 1500'))
    for read, msg, kind, words in cases:
        data = serialize_message(msg)
        assert len(data) <= interface.MAX_MESSAGE_BYTES
        reason = read(data)[0]
        assert reason.kind == kind and words in reason, reason
    assert calls == []


def test_a_long_frame_id_is_refused_with_a_short_text():
    # The typed inputs (tool_wrench, tool_direction_goal) have no size bound: a 1 MB frame id
    # was repeated whole in the refusal text (2.5 ms a message, kept on the monitor).
    from geometry_msgs.msg import Vector3Stamped, WrenchStamped
    frame = 'x' * 1_000_000
    wrench, goal = WrenchStamped(), Vector3Stamped()
    wrench.header.frame_id = goal.header.frame_id = frame
    setpoint, _ = _setpoint()
    setpoint.header.frame_id = frame
    for reason in (codec.wrench_reason(wrench, 1.0, 1.0),
                   codec.read_direction_goal(goal, 1.0)[0], codec.read_setpoint(setpoint)[0]):
        assert reason.kind == interface.WRONG_FRAME and len(reason) < 200, reason[:200]
        assert '(1000000 characters)' in reason
