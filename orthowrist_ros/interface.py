"""The names everyone relies on: topics, frame, refusal kinds, stamps (no ROS import).

Topic names are relative, so namespaces and remapping work; every message's header stamp is
that of the tool set-point it derives from (docs/interface.md). A refused message is counted
per reason class (`Refusal.kind`), the constants below. Stamps travel as (sec, nanosec) pairs
of integers; a stream's stamps must increase while it is live (`StampOrder`).
"""

from typing import NamedTuple, Optional, Sequence, Tuple

FRAME = 'wrist_base'
TOOL_JOINT = 'tool'
TOOL_SETPOINT = 'tool_setpoint'
TOOL_DIRECTION_GOAL = 'tool_direction_goal'
JOINT_COMMANDS = 'joint_commands'
TOOL_WRENCH = 'tool_wrench'
TORQUE_COMMANDS = 'torque_commands'
JOINT_STATES = 'joint_states'
DIAGNOSTICS = '/diagnostics'
# motor_node's drive state (diagnostic_msgs/DiagnosticStatus, reliable, transient local,
# depth 1), sent on every change of its mode or lifecycle state: keys 'mode' and 'reason'.
DRIVE_STATE = 'drive_state'
# Each model node's model set (rcl_interfaces/ParameterEvent, its parameters as
# new_parameters; reliable, transient local, depth 1), sent at start and on each change of it
# (runtime/model_sync.py).
MODEL_PARAMETERS = 'model_parameters'
# trajectory_node's joint_trajectory_controller interface (private names, as JTC's):
# control_msgs/action/FollowJointTrajectory, trajectory_msgs/JointTrajectory in, and
# control_msgs/msg/JointTrajectoryControllerState out.
FOLLOW_JOINT_TRAJECTORY = '~/follow_joint_trajectory'
JOINT_TRAJECTORY = '~/joint_trajectory'
CONTROLLER_STATE = '~/controller_state'
# Lifecycle states of motor_node beyond the drive's modes (model/drive_modes.py).
UNCONFIGURED, FINALIZED = 'unconfigured', 'finalized'
# The drive states in which the drive cannot follow commands: trajectory_node refuses a start,
# a resume and a direction goal while the last drive state is one of them.
CANNOT_FOLLOW_MODES = frozenset({'inactive', 'safe_stop', UNCONFIGURED, FINALIZED})
# A backward jump of the node clock beyond this [ns] is a new time line for motor_node (its
# drives hold where they are; the next command starts a new stream); less is waited out.
CLOCK_JUMP_BACK_NS = 10_000_000

# Diagnostic levels as ints (the message field itself is a byte).
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}

# Commands and states: reliable, keep-last, volatile (docs/interface.md). 100 deep: 0.1 s at 1 kHz,
# so a process stalled for tens of ms (common on a shared VM) loses nothing; the drives run on
# the stamps, so a late command still counts, and old ones are refused by stamp order.
COMMAND_DEPTH = 100

QUATERNION_TOLERANCE = 1e-6  # | |q| - 1 | allowed in a set-point orientation

# Reason classes of a refused message: every node counts its refusals per class on
# /diagnostics (`rejected.<kind>`), so a flood of one kind of bad input is told from another.
MALFORMED = 'malformed'  # wrong number of points, transforms or values
WRONG_JOINTS = 'joint_names'
NON_FINITE = 'non_finite'
NOT_UNIT = 'not_unit'  # orientation quaternion (or direction) not of unit length
OUTSIDE_WORKSPACE = 'outside_workspace'
OUT_OF_ORDER = 'out_of_order'  # stamp not after the last accepted one
WRONG_FRAME = 'frame'
BEYOND_BOUND = 'beyond_bound'  # finite, but beyond a declared bound
BAD_STAMP = 'stamp'  # header.stamp nanosec not below 1e9
OVERSIZE = 'oversize'  # serialized message above its topic's size bound, never deserialized
INCONSISTENT = 'inconsistent'  # passive joints not those of the actuators' IK
CANNOT_FOLLOW = 'cannot_follow'  # a start, resume or goal while the drive cannot follow
NO_CLOCK = 'no_clock'  # a start, resume or goal under sim time before the first /clock
STAMP_WINDOW = 'stamp_window'  # a stamp outside the drive clock's window (lead, age)

# Largest serialized message taken per topic [bytes], checked before any deserialization
# (a tool_setpoint of 10^5 points, 18 MB, took 7.4 s to deserialize). The chain's messages
# are one point of a few joints, a few hundred bytes as this suite sends them; the bound leaves
# room for long frame ids and names from other publishers.
MAX_MESSAGE_BYTES = 16384

Stamp = Tuple[int, int]  # header stamp (sec, nanosec), as the byte path reads it
NO_STAMP: Stamp = (0, 0)
Vec3 = Tuple[float, float, float]


# The values the chain's steps hand each other (typed; bytes only at the edges, wire/codec).

class Setpoint(NamedTuple):
    """A tool-direction set-point (tool_setpoint), in wrist_base.

    v: the unit tool direction; vd [1/s], vdd [1/s^2]: its first two time derivatives.
    """

    stamp: Stamp
    v: Vec3
    vd: Vec3
    vdd: Vec3


class JointCommand(NamedTuple):
    """Joint motion of one set-point (joint_commands), JOINT_NAMES order (4 joints).

    q [rad], qd [rad/s], qdd [rad/s^2]; the set-point's stamp.
    """

    stamp: Stamp
    q: Tuple[float, ...]
    qd: Tuple[float, ...]
    qdd: Tuple[float, ...]


class TorqueCommand(NamedTuple):
    """Actuator command of one set-point (torque_commands), ACTUATOR_NAMES order (2 joints).

    q [rad], qd [rad/s]: the reference; tau [N m]: the feed-forward torque.
    """

    stamp: Stamp
    q: Tuple[float, ...]
    qd: Tuple[float, ...]
    tau: Tuple[float, ...]


class MeasuredState(NamedTuple):
    """The wrist's measured state (joint_states), in the message's joint order.

    q [rad], qd [rad/s], effort [N m]: as sent (measurements, unchecked); the stamp of the
    command they answer.
    """

    stamp: Stamp
    q: Sequence[float]
    qd: Sequence[float]
    effort: Sequence[float]


def stamp_pair_nanoseconds(stamp: Stamp) -> int:
    """Return a (sec, nanosec) stamp as integer nanoseconds."""
    return stamp[0] * 1_000_000_000 + stamp[1]


def stamp_pair_seconds(stamp: Stamp) -> float:
    """Return a (sec, nanosec) stamp as float seconds (as stamp_seconds does a Time)."""
    return stamp[0] + stamp[1] * 1e-9


def stamp_reason(stamp: Stamp) -> Optional['Refusal']:
    """Why a (sec, nanosec) header stamp is refused (nanosec >= 1e9), or None.

    builtin_interfaces/Time keeps nanosec below one second; 4e9 would otherwise read as +4 s.
    """
    if 0 <= stamp[1] < 1_000_000_000:
        return None
    return Refusal(f'header.stamp nanosec {stamp[1]} is not below 1e9 (sec {stamp[0]})',
                   BAD_STAMP)


def size_reason(data: bytes, type_name: str, max_bytes: int = MAX_MESSAGE_BYTES
                ) -> Optional['Refusal']:
    """Why a serialized message is refused unread (above max_bytes), or None."""
    if len(data) <= max_bytes:
        return None
    return Refusal(f'{len(data)} bytes of {type_name} above the bound of {max_bytes} bytes; '
                   f'refused before deserialization', OVERSIZE)


class Refusal(str):
    """Why a message is refused: the text (a str, for logs) and its reason class `kind`."""

    kind: str

    def __new__(cls, text: str, kind: str) -> 'Refusal':
        """Reason `text` of class `kind` (one of the constants above)."""
        obj = super().__new__(cls, text)
        obj.kind = kind
        return obj


def stamp_order_reason(stamp_ns: int, last_ns: Optional[int]) -> Optional[Refusal]:
    """Why a stamp is out of order: not after the last accepted stamp `last_ns` (None: any)."""
    if last_ns is None or stamp_ns > last_ns:
        return None
    return Refusal(f'stamp {stamp_ns * 1e-9:.9f} s is not after the last accepted '
                   f'{last_ns * 1e-9:.9f} s', OUT_OF_ORDER)


class StampOrder:
    """Stamps of one input must increase while it is live.

    A stamp not after the last accepted one is refused while that one is younger than
    `timeout` s (node clock): a late, duplicated or reordered message of the running stream.
    After a pause (the input went stale) or when the node clock went backwards (a replay
    started over under use_sim_time), any stamp starts a new sequence, so a restarted
    publisher or replay is taken up instead of refused for ever.

    A step checks a message's stamp with `check` and, once it has accepted the message,
    `take`s it.
    """

    def __init__(self, timeout: float) -> None:
        """Let inputs older than `timeout` [s] no longer bind the order."""
        self.timeout = timeout
        self.last_ns: Optional[int] = None
        self.checked_ns = 0  # the stamp of the last `check`, what `take` accepts
        self._accepted_at = 0.0

    def check(self, stamp: Stamp, now: float) -> Optional[Refusal]:
        """Why a message stamped (sec, nanosec) `stamp`, arriving at now [s], is out of order.

        None if it is in order; its stamp is kept for `take` either way.
        """
        stamp_ns = self.checked_ns = stamp[0] * 1_000_000_000 + stamp[1]
        last = self.last_ns
        if last is None or not 0.0 <= now - self._accepted_at <= self.timeout:
            return None
        return stamp_order_reason(stamp_ns, last)

    def take(self, now: float) -> None:
        """Record that the message `check` saw last was accepted at now [s]."""
        self.last_ns = self.checked_ns
        self._accepted_at = now
