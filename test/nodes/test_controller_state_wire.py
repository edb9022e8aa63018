"""~/controller_state's CDR bytes against rclpy's serialization of the same message."""

from hypothesis import given, settings, strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from orthowrist_ros.wire.controller_state import ControllerStateBytes
from helpers import require_vendored_package

_value = st.floats(allow_nan=False, width=64)
_pair = st.tuples(_value, _value)


def _typed(stamp_ns, q, qd, qdd, measured, scale):
    # The message as rclpy's types build it (what the server published before the bytes).
    from control_msgs.msg import JointTrajectoryControllerState
    msg = JointTrajectoryControllerState()
    msg.joint_names = ['actuator_1', 'actuator_2']
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    for point in (msg.reference, msg.output):
        point.positions, point.velocities, point.accelerations = list(q), list(qd), list(qdd)
    if measured is not None:
        mq, mqd = measured
        msg.feedback.positions, msg.feedback.velocities = list(mq), list(mqd)
        msg.error.positions = [a - b for a, b in zip(q, mq)]
        msg.error.velocities = [a - b for a, b in zip(qd, mqd)]
    msg.speed_scaling_factor = scale
    return msg


def _fields(msg):
    def point(p):
        return (list(p.positions), list(p.velocities), list(p.accelerations),
                list(p.effort), p.time_from_start.sec, p.time_from_start.nanosec)
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id,
            list(msg.joint_names), point(msg.reference), point(msg.feedback),
            point(msg.error), point(msg.output), list(msg.multi_dof_joint_names),
            [(len(p.transforms), len(p.velocities), len(p.accelerations))
             for p in (msg.multi_dof_reference, msg.multi_dof_feedback, msg.multi_dof_error,
                       msg.multi_dof_output)], msg.speed_scaling_factor)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2 ** 31 * 10 ** 9 - 1), _pair, _pair, _pair,
       st.one_of(st.none(), st.tuples(_pair, _pair)), st.floats(0.0, 1.0))
def test_bytes_equal_rclpy_serialization(stamp_ns, q, qd, qdd, measured, scale):
    # The same fields read back by rclpy (its bytes are not compared: its padding is
    # uninitialised and its buffer sized by an estimate, here longer than the message).
    require_vendored_package('control_msgs.msg')
    from control_msgs.msg import JointTrajectoryControllerState
    data = ControllerStateBytes(('actuator_1', 'actuator_2')).pack(
        stamp_ns, q, qd, qdd, measured, scale)
    typed = _typed(stamp_ns, q, qd, qdd, measured, scale)
    assert len(data) <= len(serialize_message(typed))
    back = deserialize_message(data, JointTrajectoryControllerState)
    assert repr(_fields(back)) == repr(_fields(typed))  # inf - inf: NaN on both sides
