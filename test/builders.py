"""Message builders the tests use (the nodes send bytes, codec.py; these build typed ones)."""

from typing import Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Transform, Twist
from trajectory_msgs.msg import (
    JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory,
    MultiDOFJointTrajectoryPoint)

from orthowrist_ros.interface import FRAME, TOOL_JOINT
from orthowrist_ros.model.kinematics import JOINT_NAMES

Vec = Tuple[float, float, float]


def new_setpoint_message() -> MultiDOFJointTrajectory:
    """Create a tool_setpoint message with its one point preallocated."""
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = FRAME
    msg.joint_names = [TOOL_JOINT]
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform()]
    point.velocities = [Twist()]
    point.accelerations = [Twist()]
    msg.points = [point]
    return msg


def fill_setpoint(msg: MultiDOFJointTrajectory, quat: Sequence[float], w: Vec, dw: Vec,
                  v: Vec, tool_length: float) -> None:
    """Write orientation, tool tip L v [m], w [rad/s], dw/dt [rad/s^2] into the message."""
    point = msg.points[0]
    tf = point.transforms[0]
    tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = quat
    tf.translation.x = tool_length * v[0]
    tf.translation.y = tool_length * v[1]
    tf.translation.z = tool_length * v[2]
    ang = point.velocities[0].angular
    ang.x, ang.y, ang.z = w
    acc = point.accelerations[0].angular
    acc.x, acc.y, acc.z = dw


def new_joint_command() -> JointTrajectory:
    """Create a joint_commands message with its one point preallocated (four joints)."""
    msg = JointTrajectory()
    msg.header.frame_id = FRAME
    msg.joint_names = list(JOINT_NAMES)
    msg.points = [JointTrajectoryPoint()]
    return msg


def stamp_seconds(stamp: Time) -> float:
    """Return a header stamp as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_nanoseconds(stamp: Time) -> int:
    """Return a header stamp as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec
