"""visualization_node's CDR bytes against rclpy's serialization of the typed messages."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import geometry as geo
from orthowrist_ros.model.body_kinematics import body_rotations
from orthowrist_ros.model.terminal_orientation import matrix_to_quaternion
from orthowrist_ros.model.parameters import default_parameters

LEVELS = st.sampled_from([geo.OK, geo.WARN, geo.ERROR, -1])
# Torques whose labels differ in length (every offset modulo 4 after the text), and none.
TORQUES = st.one_of(st.just(math.nan),
                    st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False))


def _roundtrip(msg):
    from rclpy.serialization import deserialize_message, serialize_message

    return deserialize_message(serialize_message(msg), type(msg))


@settings(max_examples=60, deadline=None)
@given(q=st.lists(st.floats(-math.pi, math.pi), min_size=4, max_size=4),
       tool_length=st.sampled_from([0.15, 0.2, 0.07, 0.05]),
       arc_points=st.integers(2, 17), trail_points=st.integers(0, 40),
       levels=st.lists(LEVELS, min_size=2, max_size=2),
       torques=st.lists(TORQUES, min_size=2, max_size=2))
def test_serialized_markers_are_the_built_ones(q, tool_length, arc_points, trail_points,
                                               levels, torques):
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Header
    from visualization_msgs.msg import MarkerArray

    from orthowrist_ros.wire.markers import MarkerBuilder

    params = dataclasses.replace(default_parameters(), tool_length=tool_length)
    builder = MarkerBuilder(params, arc_points=arc_points)
    pose = builder.mechanism.pose(q)
    trail = geo.TipTrail(1.0)
    for k in range(trail_points):
        trail.add(0.05 * k, (0.01 * k, -0.02 * k, 0.1))
    now = 0.05 * trail_points
    stamp = (1_700_000_000, 123_456_789)
    data = builder.serialize(stamp, pose, trail, now, levels, torques)
    header = Header(frame_id='wrist_base')
    header.stamp.sec, header.stamp.nanosec = stamp
    built = _roundtrip(builder.build(header, pose, trail, now, levels, torques))
    got = deserialize_message(data, MarkerArray)
    assert len(got.markers) == len(built.markers)
    for a, b in zip(got.markers, built.markers):
        assert a == b, (b.ns, b.id)
    # The typed markers are the wire's template: a second frame does not carry the first.
    again = deserialize_message(builder.serialize(stamp, pose, geo.TipTrail(1.0), now, levels,
                                                  torques), MarkerArray)
    trail_marker = next(m for m in again.markers if m.ns == 'trail')
    assert trail_marker.action == trail_marker.DELETE and len(trail_marker.points) == 0


@settings(max_examples=200, deadline=None)
@given(q=st.lists(st.floats(-math.pi, math.pi), min_size=4, max_size=4))
def test_tool_pose_bytes_and_the_plain_quaternion(q):
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message

    from orthowrist_ros.nodes.visualization_node import TOOL_POSE_LAYOUT
    from orthowrist_ros.wire.markers import rotation_quaternion

    rot = body_rotations(np.array([q]))[0]
    for r in rot:
        expected = matrix_to_quaternion(r)[0]
        np.testing.assert_allclose(rotation_quaternion(r.ravel().tolist()), expected,
                                   rtol=0.0, atol=1e-15)
    x, y, z, w = rotation_quaternion(rot[2].ravel().tolist())
    msg = deserialize_message(TOOL_POSE_LAYOUT.pack(5, 6, 0.1, 0.2, 0.3, x, y, z, w),
                              PoseStamped)
    assert msg.header.frame_id == 'wrist_base'
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (5, 6)
    p, o = msg.pose.position, msg.pose.orientation
    assert (p.x, p.y, p.z, o.x, o.y, o.z, o.w) == (0.1, 0.2, 0.3, x, y, z, w)


@pytest.mark.parametrize('rot', [np.eye(3), np.diag([1.0, -1.0, -1.0]),
                                 np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])])
def test_the_plain_quaternion_on_every_branch(rot):
    from orthowrist_ros.wire.markers import rotation_quaternion

    np.testing.assert_array_equal(rotation_quaternion(rot.ravel().tolist()),
                                  matrix_to_quaternion(rot)[0])
