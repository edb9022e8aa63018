"""The chain's messages: packed and read as CDR bytes, typed ones checked.

Conversions are float-only (no numpy) because they run once per message at 1 kHz:

- `tool_setpoint` (trajectory_msgs/MultiDOFJointTrajectory, frame `wrist_base`): one point,
  joint 'tool'; rotation = terminal orientation R_t with v = R_t (0, 0, -1); translation =
  tool tip L v [m]; velocities[0].angular = terminal angular velocity w [rad/s];
  accelerations[0].angular = dw/dt [rad/s^2]. Spin about v carries no information for the
  2-DOF wrist and drops out of the direction motion.
- `joint_commands` (trajectory_msgs/JointTrajectory): one point with positions [rad],
  velocities [rad/s], accelerations [rad/s^2] of actuator_1, actuator_2, passive_3, passive_4.

On the 1 kHz chain the nodes send and take these messages as CDR bytes (`wire`): `*_bytes`
packs what a node sends, `read_*_data` reads what it takes, by the fixed layout when the
message has it and else deserialized in full and checked field by field (`read_*`, which also
serve typed messages), so any publisher's message is read and refused alike; one whose
counts alone refuse it (points, a set-point's transforms, more than 64 names) is not
deserialized. `SETPOINT`,
`JOINT_COMMAND`, `TORQUE_COMMAND` and `JOINT_STATE` name where each group of fields lies in
a layout's values: the one vocabulary of each `*_bytes` and `read_*_data` pair.
"""

import math
from typing import NamedTuple, Optional, Sequence, Tuple, Union

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from ..interface import (
    BEYOND_BOUND, FRAME, JointCommand, MALFORMED, MAX_MESSAGE_BYTES, MeasuredState, NO_STAMP,
    NON_FINITE, NOT_UNIT, QUATERNION_TOLERANCE, Refusal, Setpoint, size_reason, Stamp,
    stamp_reason, TOOL_JOINT, TorqueCommand, WRONG_FRAME, WRONG_JOINTS)
from ..model.kinematics import ACTUATOR_NAMES, check_direction_point, JOINT_NAMES
from ..model.terminal_orientation import direction_motion_point, terminal_point_of_direction
from . import cdr

Vec = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]
_isfinite = math.isfinite

# The fixed CDR layouts of the chain's messages as this suite sends them.
SETPOINT_LAYOUT = cdr.setpoint_layout(FRAME, TOOL_JOINT)
JOINT_COMMAND_LAYOUT = cdr.joint_trajectory_layout(FRAME, JOINT_NAMES)
TORQUE_COMMAND_LAYOUT = cdr.joint_state_layout(FRAME, ACTUATOR_NAMES)
JOINT_STATE_LAYOUT = cdr.joint_state_layout(FRAME, JOINT_NAMES)


# Each layout's values by name: where each group of fields lies in the values its `*_bytes`
# packs and its `read_*_data` reads (the layout's groups, cdr.FixedLayout.span), in value
# order, so that the packing order is this tuple's order.

class SetpointFields(NamedTuple):
    """The groups of SETPOINT_LAYOUT's values (slices): tool_setpoint's one point."""

    stamp: slice  # header.stamp: sec, nanosec
    translation: slice  # tool tip x, y, z [m]
    rotation: slice  # terminal orientation x, y, z, w
    linear_velocity: slice  # x, y, z (0: unused)
    angular_velocity: slice  # w x, y, z [rad/s]
    linear_acceleration: slice  # x, y, z (0: unused)
    angular_acceleration: slice  # dw/dt x, y, z [rad/s^2]
    time_from_start: slice  # sec, nanosec (0)


class JointTrajectoryFields(NamedTuple):
    """The groups of JOINT_COMMAND_LAYOUT's values (slices): joint_commands' one point."""

    stamp: slice  # header.stamp: sec, nanosec
    positions: slice  # [rad], JOINT_NAMES order
    velocities: slice  # [rad/s]
    accelerations: slice  # [rad/s^2]
    time_from_start: slice  # sec, nanosec (0)


class JointStateFields(NamedTuple):
    """The groups of a JointState layout's values (slices): torque_commands, joint_states."""

    stamp: slice  # header.stamp: sec, nanosec
    position: slice  # [rad], the layout's joint order
    velocity: slice  # [rad/s]
    effort: slice  # [N m]


def _tiling(kind, layout: cdr.FixedLayout, *groups: str):
    # kind's slices: the layout's groups, checked to tile its values in kind's order.
    spans = [layout.span(group) for group in groups]
    if spans[0].start != 0 or spans[-1].stop != layout.arity or \
            any(a.stop != b.start for a, b in zip(spans, spans[1:])):
        raise ValueError(f'{kind.__name__} does not tile {layout.type_name} in order')
    return kind(*spans)


_P = 'points[0]'
SETPOINT = _tiling(SetpointFields, SETPOINT_LAYOUT, 'header.stamp',
                   f'{_P}.transforms[0].translation', f'{_P}.transforms[0].rotation',
                   f'{_P}.velocities[0].linear', f'{_P}.velocities[0].angular',
                   f'{_P}.accelerations[0].linear', f'{_P}.accelerations[0].angular',
                   f'{_P}.time_from_start')
JOINT_COMMAND = _tiling(JointTrajectoryFields, JOINT_COMMAND_LAYOUT, 'header.stamp',
                        f'{_P}.positions', f'{_P}.velocities', f'{_P}.accelerations',
                        f'{_P}.time_from_start')
TORQUE_COMMAND = _tiling(JointStateFields, TORQUE_COMMAND_LAYOUT, 'header.stamp', 'position',
                         'velocity', 'effort')
JOINT_STATE = _tiling(JointStateFields, JOINT_STATE_LAYOUT, 'header.stamp', 'position',
                      'velocity', 'effort')
# Every double of a set-point, every joint value of a joint command (positions to
# accelerations) and every value of a torque command: each checked finite at once.
_SETPOINT_DOUBLES = slice(SETPOINT.translation.start, SETPOINT.angular_acceleration.stop)
_JOINT_COMMAND_VALUES = slice(JOINT_COMMAND.positions.start, JOINT_COMMAND.accelerations.stop)
_TORQUE_COMMAND_VALUES = slice(TORQUE_COMMAND.position.start, TORQUE_COMMAND.effort.stop)


def setpoint_bytes(stamp_ns: int, quat: Sequence[float], w: Vec, dw: Vec, v: Vec,
                   tool_length: float) -> bytes:
    """Pack the tool_setpoint CDR bytes (what fill_setpoint writes), stamped stamp_ns [ns].

    quat: terminal orientation (x, y, z, w); w [rad/s], dw [rad/s^2]: its angular velocity
    and acceleration; v: the tool direction (translation = tool_length [m] v); all in
    wrist_base. The values go in SETPOINT's order.
    """
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return SETPOINT_LAYOUT.pack(sec, nanosec, tool_length * v[0], tool_length * v[1],
                                tool_length * v[2], quat[0], quat[1], quat[2], quat[3],
                                0.0, 0.0, 0.0, w[0], w[1], w[2], 0.0, 0.0, 0.0,
                                dw[0], dw[1], dw[2], 0, 0)


_ZERO = (0.0, 0.0, 0.0)


def _finite_reason(rotation: Quat, w: Vec, dw: Vec, ignored: Sequence[float]
                   ) -> Optional[Refusal]:
    # Why a set-point's values are not all finite, or None; shared by the typed and the byte
    # path. ignored: the fields the IK does not use (translation, linear parts), checked alike.
    values = rotation + w + dw
    if not all(map(_isfinite, values)):
        return Refusal(f'non-finite value in {[round(c, 6) for c in values]}', NON_FINITE)
    if not all(map(_isfinite, ignored)):
        return Refusal('non-finite translation or linear velocity / acceleration in '
                       f'{list(ignored)}', NON_FINITE)
    return None


def _direction_motion(rotation: Quat, w: Vec, dw: Vec
                      ) -> Tuple[Optional[Refusal], Vec, Vec, Vec]:
    # The unit check, then the direction motion of finite values (kinematics).
    x, y, z, qw = rotation
    norm = math.sqrt(x * x + y * y + z * z + qw * qw)
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        return (Refusal(f'orientation quaternion is not unit (norm {norm:.9g})', NOT_UNIT),
                _ZERO, _ZERO, _ZERO)
    return (None,) + direction_motion_point(rotation, w, dw)


def _shown(text: str, most: int = 64) -> str:
    # repr of at most `most` characters of a received string: the refusal text of a huge frame
    # id (typed subscriptions have no size bound) is kept and logged (tools/profile_refusals.py).
    if len(text) <= most:
        return repr(text)
    return f'{text[:most]!r}... ({len(text)} characters)'


def _stamp_of(msg) -> Stamp:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


def read_setpoint(msg: MultiDOFJointTrajectory) -> Tuple[Optional[Refusal], Vec, Vec, Vec]:
    """(reason or None, v, dv/dt, d2v/dt2) of a tool_setpoint message.

    Refuses a message without exactly one point carrying a transform, a velocity and an
    acceleration, with a non-finite value or with a non-unit orientation quaternion. The
    workspace check is left to the caller (it needs the limit).
    """
    zero = _ZERO
    if len(msg.points) != 1:
        return Refusal(f'expected one point, got {len(msg.points)}', MALFORMED), zero, zero, zero
    if len(msg.joint_names) != 1 or msg.joint_names[0] != TOOL_JOINT:
        return (Refusal(f'expected joint_names [{TOOL_JOINT!r}], got {list(msg.joint_names)}',
                        WRONG_JOINTS), zero, zero, zero)
    if msg.header.frame_id not in ('', FRAME):
        return (Refusal(f'frame {_shown(msg.header.frame_id)} is not {FRAME!r}', WRONG_FRAME),
                zero, zero, zero)
    reason = stamp_reason(_stamp_of(msg))
    if reason is not None:
        return reason, zero, zero, zero
    point = msg.points[0]
    if not (len(point.transforms) == len(point.velocities) == len(point.accelerations) == 1):
        return Refusal('expected one transform, velocity and acceleration, got '
                       f'{len(point.transforms)}, {len(point.velocities)}, '
                       f'{len(point.accelerations)}', MALFORMED), zero, zero, zero
    r = point.transforms[0].rotation
    wm = point.velocities[0].angular
    am = point.accelerations[0].angular
    tr = point.transforms[0].translation
    lv = point.velocities[0].linear
    la = point.accelerations[0].linear
    rotation, w, dw = (r.x, r.y, r.z, r.w), (wm.x, wm.y, wm.z), (am.x, am.y, am.z)
    reason = _finite_reason(rotation, w, dw,
                            (tr.x, tr.y, tr.z, lv.x, lv.y, lv.z, la.x, la.y, la.z))
    if reason is not None:
        return reason, zero, zero, zero
    return _direction_motion(rotation, w, dw)


def deserialized(data: bytes, msg_type, layout: cdr.FixedLayout):
    """(reason, message) of bytes not of the fixed layout: rclpy's deserialization, or why not.

    The reason names where the bytes leave `layout` (the field and the byte offset).
    """
    try:
        return None, deserialize_message(data, msg_type)
    except Exception as exc:  # rclpy raises its RMWError (and others) on bad CDR
        return Refusal(f'{len(data)} bytes do not deserialize as {layout.type_name} '
                       f'({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ""}'
                       f'); against the layout this suite sends, '
                       f'{layout.mismatch(data)}', MALFORMED), None


# Joint names walked to reach a trajectory's points' count before deserializing it; more are
# refused as such (wrong joints) unread.
_MAX_WALKED_NAMES = 64


def _counts_reason(data: bytes, joints: Sequence[str], layout: cdr.FixedLayout,
                   multi_dof: bool) -> Optional[Refusal]:
    # Why a trajectory's bytes are refused by their counts alone, or None (deserialize them):
    # rclpy's deserialization costs by the point, so a many-point message under the size bound
    # would cost many set-points (tools/profile_refusals.py). Points before names, as read_*
    # do; the text says where the bytes leave `layout`, as a failed deserialization's does.
    names, points, at = cdr.trajectory_counts(data, _MAX_WALKED_NAMES)
    if points is None:
        if names is not None and names > _MAX_WALKED_NAMES:
            return Refusal(f'expected joint_names {list(joints)}, got {names} names; '
                           f'{layout.mismatch(data)}', WRONG_JOINTS)
        return None  # the data ends first: the deserialization says where
    if points != 1:
        return Refusal(f'expected one point, got {points}; {layout.mismatch(data)}',
                       MALFORMED)
    counts = cdr.multi_dof_point_counts(data, at) if multi_dof else None
    if counts is not None and counts != (1, 1, 1):
        return Refusal('expected one transform, velocity and acceleration, got '
                       f'{counts[0]}, {counts[1]}, {counts[2]}; {layout.mismatch(data)}',
                       MALFORMED)
    return None


def read_setpoint_data(data: bytes) -> Tuple[Optional[Refusal], Stamp, Vec, Vec, Vec]:
    """(reason or None, stamp, v, dv/dt, d2v/dt2) of a serialized tool_setpoint (read_setpoint).

    Bytes above MAX_MESSAGE_BYTES are refused unread, a stamp with nanosec >= 1e9 refused.
    """
    if len(data) > MAX_MESSAGE_BYTES:
        return size_reason(data, SETPOINT_LAYOUT.type_name), NO_STAMP, _ZERO, _ZERO, _ZERO
    f = SETPOINT_LAYOUT.unpack(data)
    if f is not None:
        sp = SETPOINT
        stamp, rotation = f[sp.stamp], f[sp.rotation]
        w, dw = f[sp.angular_velocity], f[sp.angular_acceleration]
        # All the doubles finite (the common case) checked at once; else which, as typed.
        if all(map(_isfinite, f[_SETPOINT_DOUBLES])):
            reason, v, vd, vdd = _direction_motion(rotation, w, dw)
        else:
            reason, v, vd, vdd = _finite_reason(
                rotation, w, dw, f[sp.translation] + f[sp.linear_velocity]
                + f[sp.linear_acceleration]), _ZERO, _ZERO, _ZERO
    else:
        reason = _counts_reason(data, (TOOL_JOINT,), SETPOINT_LAYOUT, True)
        if reason is None:
            reason, msg = deserialized(data, MultiDOFJointTrajectory, SETPOINT_LAYOUT)
        if reason is not None:
            return reason, NO_STAMP, _ZERO, _ZERO, _ZERO
        reason, v, vd, vdd = read_setpoint(msg)
        stamp = _stamp_of(msg)
    if reason is None:
        reason = stamp_reason(stamp)
    return reason, stamp, v, vd, vdd


def read_joint_command(msg: JointTrajectory
                       ) -> Tuple[Optional[Refusal], Sequence[float], Sequence[float],
                                  Sequence[float]]:
    """(reason or None, q, qd, qdd) of a joint_commands message, in JOINT_NAMES order."""
    empty: Sequence[float] = ()
    if len(msg.points) != 1:
        return (Refusal(f'expected one point, got {len(msg.points)}', MALFORMED),
                empty, empty, empty)
    if list(msg.joint_names) != list(JOINT_NAMES):
        return (Refusal(f'expected joints {list(JOINT_NAMES)}, got {list(msg.joint_names)}',
                        WRONG_JOINTS), empty, empty, empty)
    reason = stamp_reason(_stamp_of(msg))
    if reason is not None:
        return reason, empty, empty, empty
    p = msg.points[0]
    if not (len(p.positions) == len(p.velocities) == len(p.accelerations) == 4):
        return (Refusal('expected 4 positions, velocities and accelerations, got '
                        f'{len(p.positions)}, {len(p.velocities)}, {len(p.accelerations)}',
                        MALFORMED), empty, empty, empty)
    if len(p.effort) not in (0, 4):
        return (Refusal(f'expected no effort or 4, got {len(p.effort)}', MALFORMED),
                empty, empty, empty)
    for seq in (p.positions, p.velocities, p.accelerations, p.effort):
        for c in seq:
            if not math.isfinite(c):
                return Refusal('non-finite joint command', NON_FINITE), empty, empty, empty
    return None, p.positions, p.velocities, p.accelerations


def joint_command_bytes(stamp: Stamp, q: Sequence[float], qd: Sequence[float],
                        qdd: Sequence[float]) -> bytes:
    """Pack the joint_commands CDR bytes: four joints' q [rad], qd [rad/s], qdd [rad/s^2].

    In JOINT_NAMES order; the values go in JOINT_COMMAND's order.
    """
    return JOINT_COMMAND_LAYOUT.pack(stamp[0], stamp[1], q[0], q[1], q[2], q[3],
                                     qd[0], qd[1], qd[2], qd[3], qdd[0], qdd[1], qdd[2], qdd[3],
                                     0, 0)


def read_joint_command_data(data: bytes
                            ) -> Tuple[Optional[Refusal], Stamp, Sequence[float], Sequence[float],
                                       Sequence[float]]:
    """(reason or None, stamp, q, qd, qdd) of serialized joint_commands (read_joint_command)."""
    if len(data) > MAX_MESSAGE_BYTES:
        return size_reason(data, JOINT_COMMAND_LAYOUT.type_name), NO_STAMP, (), (), ()
    f = JOINT_COMMAND_LAYOUT.unpack(data)
    if f is not None:
        if not all(map(_isfinite, f[_JOINT_COMMAND_VALUES])):
            return Refusal('non-finite joint command', NON_FINITE), NO_STAMP, (), (), ()
        jc = JOINT_COMMAND
        stamp = f[jc.stamp]
        return (stamp_reason(stamp), stamp, f[jc.positions], f[jc.velocities],
                f[jc.accelerations])
    reason = _counts_reason(data, JOINT_NAMES, JOINT_COMMAND_LAYOUT, False)
    if reason is None:
        reason, msg = deserialized(data, JointTrajectory, JOINT_COMMAND_LAYOUT)
    if reason is not None:
        return reason, NO_STAMP, (), (), ()
    reason, q, qd, qdd = read_joint_command(msg)
    stamp = _stamp_of(msg)
    return reason, stamp, q, qd, qdd


def read_torque_command(msg: JointState, names: Sequence[str]
                        ) -> Tuple[Optional[Refusal], Tuple[float, ...]]:
    """(reason or None, (q1, q2, qd1, qd2, tau1, tau2)) of a torque_commands message.

    names: the actuator names the message must carry, exactly (no other, none twice), each
    with a position, velocity and effort; every value finite.
    """
    n = len(names)
    if list(msg.name) != list(names):
        return Refusal(f'expected joints {list(names)}, got {list(msg.name)}', WRONG_JOINTS), ()
    if len(msg.position) != n or len(msg.velocity) != n or len(msg.effort) != n:
        return Refusal(f'expected {n} positions, velocities and efforts, got '
                       f'{len(msg.position)}, {len(msg.velocity)}, {len(msg.effort)}',
                       MALFORMED), ()
    values = (msg.position[0], msg.position[1], msg.velocity[0], msg.velocity[1],
              msg.effort[0], msg.effort[1])
    if not all(math.isfinite(x) for x in values):
        return Refusal(f'non-finite command {values}', NON_FINITE), ()
    return stamp_reason(_stamp_of(msg)), values


def read_torque_command_data(data: bytes, names: Sequence[str] = ACTUATOR_NAMES
                             ) -> Tuple[Optional[Refusal], Stamp, Tuple[float, ...]]:
    """(reason or None, stamp, values) of serialized torque_commands (read_torque_command)."""
    if len(data) > MAX_MESSAGE_BYTES:
        return size_reason(data, TORQUE_COMMAND_LAYOUT.type_name), NO_STAMP, ()
    ours = names is ACTUATOR_NAMES or tuple(names) == ACTUATOR_NAMES
    f = TORQUE_COMMAND_LAYOUT.unpack(data) if ours else None
    if f is not None:
        values = f[_TORQUE_COMMAND_VALUES]  # position, velocity, effort: two actuators each
        if not all(map(_isfinite, values)):
            return Refusal(f'non-finite command {values}', NON_FINITE), NO_STAMP, ()
        stamp = f[TORQUE_COMMAND.stamp]
        return stamp_reason(stamp), stamp, values
    count = cdr.names_count(data)[0]
    if count is not None and count > _MAX_WALKED_NAMES:
        # Refused unread, as read_torque_command would (deserializing costs by the name).
        return (Refusal(f'expected joints {list(names)}, got {count} names; '
                        f'{TORQUE_COMMAND_LAYOUT.mismatch(data)}', WRONG_JOINTS), NO_STAMP, ())
    reason, msg = deserialized(data, JointState, TORQUE_COMMAND_LAYOUT)
    if reason is not None:
        return reason, NO_STAMP, ()
    reason, values = read_torque_command(msg, names)
    stamp = _stamp_of(msg)
    return reason, stamp, values


def torque_command_bytes(stamp: Stamp, q: Sequence[float], qd: Sequence[float],
                         tau: Sequence[float]) -> bytes:
    """Pack the torque_commands CDR bytes: two actuators' q [rad], qd [rad/s], tau [N m].

    In ACTUATOR_NAMES order; the values go in TORQUE_COMMAND's order.
    """
    return TORQUE_COMMAND_LAYOUT.pack(stamp[0], stamp[1], q[0], q[1], qd[0], qd[1],
                                      tau[0], tau[1])


def joint_state_bytes(stamp: Stamp, q: Sequence[float], qd: Sequence[float],
                      tau: Sequence[float]) -> bytes:
    """Pack the joint_states CDR bytes: four joints' q [rad], qd [rad/s], effort [N m].

    In JOINT_NAMES order; the values go in JOINT_STATE's order.
    """
    return JOINT_STATE_LAYOUT.pack(stamp[0], stamp[1], q[0], q[1], q[2], q[3],
                                   qd[0], qd[1], qd[2], qd[3], tau[0], tau[1], tau[2], tau[3])


def read_joint_state_data(data: bytes) -> Tuple[Optional[Refusal], Stamp, Sequence[float],
                                                Sequence[float], Sequence[float]]:
    """(reason or None, stamp, positions, velocities, efforts) of serialized joint_states.

    The values as sent, unchecked (these are measurements to look at, not commands), in the
    message's joint order; refused only when the bytes do not deserialize.
    """
    if len(data) > MAX_MESSAGE_BYTES:
        return size_reason(data, JOINT_STATE_LAYOUT.type_name), NO_STAMP, (), (), ()
    f = JOINT_STATE_LAYOUT.unpack(data)
    if f is not None:
        js = JOINT_STATE
        return None, f[js.stamp], f[js.position], f[js.velocity], f[js.effort]
    reason, msg = deserialized(data, JointState, JOINT_STATE_LAYOUT)
    if reason is not None:
        return reason, NO_STAMP, (), (), ()
    return None, _stamp_of(msg), msg.position, msg.velocity, msg.effort


def wrench_reason(msg: WrenchStamped, max_force: float, max_moment: float,
                  tool_length: float = 0.0, max_total: float = math.inf) -> Optional[Refusal]:
    """Return why a tool_wrench is refused, or None.

    Reasons: frame, stamp (nanosec >= 1e9), non-finite, |f| > max_force [N], |m| >
    max_moment [N m] or |m| + tool_length |f| (its largest moment about O [N m], tool
    length [m]) > max_total (what the drives resist); an absurd load would become an absurd
    torque command and push the wrist out of its workspace.
    """
    if msg.header.frame_id not in ('', FRAME):
        return Refusal(f'frame {_shown(msg.header.frame_id)} is not {FRAME!r}', WRONG_FRAME)
    reason = stamp_reason((msg.header.stamp.sec, msg.header.stamp.nanosec))
    if reason is not None:
        return reason
    f, m = msg.wrench.force, msg.wrench.torque
    values = (f.x, f.y, f.z, m.x, m.y, m.z)
    if not all(math.isfinite(c) for c in values):
        return Refusal(f'non-finite wrench {values}', NON_FINITE)
    force = math.sqrt(f.x * f.x + f.y * f.y + f.z * f.z)
    moment = math.sqrt(m.x * m.x + m.y * m.y + m.z * m.z)
    if force > max_force:
        return Refusal(f'force {force:.6g} N beyond the bound {max_force:.6g} N', BEYOND_BOUND)
    if moment > max_moment:
        return Refusal(f'moment {moment:.6g} N m beyond the bound {max_moment:.6g} N m',
                       BEYOND_BOUND)
    total = moment + tool_length * force
    if total > max_total:
        return Refusal(f'moment {moment:.6g} N m + tool length {tool_length:.6g} m x force '
                       f'{force:.6g} N = {total:.6g} N m about O beyond the {max_total:.6g} N m '
                       f'the drives resist in the workspace (actuators.max_torque less '
                       f'gravity)', BEYOND_BOUND)
    return None


def read_direction_goal(msg: Vector3Stamped, max_tilt: float
                        ) -> Tuple[Optional[Refusal], Vec]:
    """(reason or None, unit direction) of a tool_direction_goal.

    Its length carries no meaning (a user need not normalise it); a zero or non-finite
    vector, another frame or a direction outside the cone of half-angle max_tilt is refused.
    """
    v = (msg.vector.x, msg.vector.y, msg.vector.z)
    if msg.header.frame_id not in ('', FRAME):
        return Refusal(f'frame {_shown(msg.header.frame_id)} is not {FRAME!r}', WRONG_FRAME), v
    reason = stamp_reason(_stamp_of(msg))
    if reason is not None:
        return reason, v
    if not all(math.isfinite(c) for c in v):
        return Refusal(f'non-finite direction {list(v)}', NON_FINITE), v
    big = max(abs(v[0]), abs(v[1]), abs(v[2]))
    if not big > 1e-9:
        return Refusal(f'direction {list(v)} has no length', NOT_UNIT), v
    # Scaled first, so that 1e308 components neither overflow nor lose the direction.
    u = (v[0] / big, v[1] / big, v[2] / big)
    norm = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    v = (u[0] / norm, u[1] / norm, u[2] / norm)
    return check_direction_point(v, max_tilt), v


# The typed values of the chain (interface.Setpoint, JointCommand, TorqueCommand): what a
# step reads from its topic's bytes (or why they are refused) and the bytes it sends.

def setpoint_value(data: bytes) -> Union[Setpoint, Refusal]:
    """Return the set-point of serialized tool_setpoint bytes, or why they are refused."""
    reason, stamp, v, vd, vdd = read_setpoint_data(data)
    return Setpoint(stamp, v, vd, vdd) if reason is None else reason


def setpoint_data(setpoint: Setpoint, tool_length: float) -> bytes:
    """Pack a set-point as tool_setpoint CDR bytes (its orientation from the direction motion).

    tool_length [m]: the translation is the tool tip, tool_length v (wrist_base).
    """
    stamp, v = setpoint.stamp, setpoint.v
    quat, w, dw = terminal_point_of_direction(v, setpoint.vd, setpoint.vdd)
    return SETPOINT_LAYOUT.pack(stamp[0], stamp[1], tool_length * v[0], tool_length * v[1],
                                tool_length * v[2], quat[0], quat[1], quat[2], quat[3],
                                0.0, 0.0, 0.0, w[0], w[1], w[2], 0.0, 0.0, 0.0,
                                dw[0], dw[1], dw[2], 0, 0)


def joint_command_value(data: bytes) -> Union[JointCommand, Refusal]:
    """Return the joint command of serialized joint_commands bytes, or why they are refused."""
    reason, stamp, q, qd, qdd = read_joint_command_data(data)
    return JointCommand(stamp, tuple(q), tuple(qd), tuple(qdd)) if reason is None else reason


def joint_command_data(command: JointCommand) -> bytes:
    """Pack a joint command as joint_commands CDR bytes."""
    return joint_command_bytes(command.stamp, command.q, command.qd, command.qdd)


def torque_command_value(data: bytes, names: Sequence[str] = ACTUATOR_NAMES
                         ) -> Union[TorqueCommand, Refusal]:
    """Return the torque command of serialized torque_commands bytes, or why refused.

    names: the actuator names the message must carry, exactly (read_torque_command).
    """
    reason, stamp, values = read_torque_command_data(data, names)
    if reason is not None:
        return reason
    return TorqueCommand(stamp, values[0:2], values[2:4], values[4:6])


def torque_command_data(command: TorqueCommand) -> bytes:
    """Pack a torque command as torque_commands CDR bytes."""
    return torque_command_bytes(command.stamp, command.q, command.qd, command.tau)


def measured_state_value(data: bytes) -> Union[MeasuredState, Refusal]:
    """Return the measured state of serialized joint_states bytes, or why they are refused."""
    reason, stamp, q, qd, effort = read_joint_state_data(data)
    if reason is not None:
        return reason
    return MeasuredState(stamp, q, qd, effort)
