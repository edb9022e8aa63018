"""CDR encodings of the hot-path messages, packed and unpacked with `struct` (no ROS import).

The four messages of the 1 kHz chain have a fixed shape when this suite sends them: frame
`wrist_base`, set joint names, one trajectory point, sequences of set length. Their CDR bytes
(plain CDR, little-endian, as rmw_fastrtps writes them) are then a template with the numbers
at set byte offsets. Packing and unpacking those numbers costs a fraction of building the
rclpy message and converting it per message and hop, which was a good part of the per-cycle
budget (tools/profile_cycle.py, docs/performance.md).

A received message is only read by its layout when every length, count and name in it is the
expected one; `FixedLayout.unpack` returns None otherwise and the caller deserializes it in
full (rclpy) and checks it field by field. Padding bytes are never compared (rmw leaves them
uninitialised). Offsets here count from the start of the serialized message, including its
4-byte encapsulation header; CDR aligns from the end of that header.
"""

import struct
from typing import Callable, Dict, List, Optional, Sequence, Tuple

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR_LE, no options
_HEADER = len(ENCAPSULATION)
_U32 = struct.Struct('<I')
_I32 = struct.Struct('<i')


class CdrWriter:
    """CDR bytes of a message body written field by field, from byte `at` of the body.

    Alignment counts from the end of the encapsulation header (`at` = 0 there); padding is
    zeros. For messages of variable shape (markers, diagnostics) built without rclpy.
    """

    def __init__(self, at: int = 0) -> None:
        """Start writing at body offset `at`."""
        self.at, self.data = at, bytearray()

    def align(self, size: int) -> 'CdrWriter':
        """Pad to a multiple of `size` bytes."""
        self.data += bytes(-(self.at + len(self.data)) % size)
        return self

    def octet(self, value: int) -> 'CdrWriter':
        """Write one byte (0..255)."""
        self.data.append(value)
        return self

    def u32(self, value: int) -> 'CdrWriter':
        """Write a uint32 (aligned to 4)."""
        self.align(4).data += _U32.pack(value)
        return self

    def i32(self, value: int) -> 'CdrWriter':
        """Write an int32 (aligned to 4)."""
        self.align(4).data += _I32.pack(value)
        return self

    def string(self, text: str) -> 'CdrWriter':
        """Write a string: its UTF-8 length + 1 (uint32), the bytes and a NUL."""
        data = text.encode()
        self.u32(len(data) + 1).data += data + b'\x00'
        return self

    def bytes(self) -> bytes:
        """Return the bytes written."""
        return bytes(self.data)


class FixedLayout:
    """A message's CDR bytes when all its strings and sequences have set lengths.

    Built once, field by field in message order (`time`, `string`, `strings`, `uint32`,
    `doubles`); then `pack(*values)` writes the variable fields (int32 / uint32 / float64) in
    that order and `unpack(data)` returns them, or None when the data has another layout.
    `span(name)` is where a named group of variables (a `time`, or `doubles` given a name)
    lies in the values that pack takes and unpack returns.
    """

    def __init__(self, type_name: str) -> None:
        """Start the layout of `type_name` (e.g. 'sensor_msgs/msg/JointState')."""
        self.type_name = type_name
        self._template = bytearray(ENCAPSULATION)
        self._constants: List[Tuple[int, bytes, str]] = [(0, ENCAPSULATION, 'encapsulation')]
        self._fields: List[Tuple[int, str, str]] = []  # (offset, struct code, field)
        self._spans: Dict[str, slice] = {}  # group name: its values' slice

    # ---------------------------------------------------------------------------------------
    # Building

    def _align(self, size: int) -> None:
        self._template += bytes((-(len(self._template) - _HEADER)) % size)

    def _constant(self, data: bytes, field: str) -> None:
        self._constants.append((len(self._template), data, field))
        self._template += data

    def _variable(self, code: str, field: str) -> None:
        self._fields.append((len(self._template), code, field))
        self._template += bytes(struct.calcsize(code))

    def _group(self, name: Optional[str], start: int) -> None:
        if name is not None:
            if name in self._spans:
                raise ValueError(f'{self.type_name} has a group {name!r} already')
            self._spans[name] = slice(start, len(self._fields))

    def uint32(self, value: int, field: str) -> 'FixedLayout':
        """Add a uint32 that must equal value (a sequence length)."""
        self._align(4)
        self._constant(struct.pack('<I', value), field)
        return self

    def string(self, text: str, field: str) -> 'FixedLayout':
        """Add a string that must equal text."""
        data = text.encode()
        self.uint32(len(data) + 1, f'{field} length')
        self._constant(data + b'\x00', field)
        return self

    def strings(self, texts: Sequence[str], field: str) -> 'FixedLayout':
        """Add a string sequence that must equal texts."""
        self.uint32(len(texts), f'{field} length')
        for i, text in enumerate(texts):
            self.string(text, f'{field}[{i}]')
        return self

    def time(self, field: str) -> 'FixedLayout':
        """Add a builtin_interfaces Time or Duration: int32 sec, uint32 nanosec (variables).

        Its two values are the group `field` (span).
        """
        self._align(4)
        start = len(self._fields)
        self._variable('i', f'{field}.sec')
        self._variable('I', f'{field}.nanosec')
        self._group(field, start)
        return self

    def doubles(self, fields: Sequence[str], sequence: Optional[str] = None,
                group: Optional[str] = None) -> 'FixedLayout':
        """Add float64 variables; with `sequence`, as a float64[] of exactly len(fields).

        Their values are the group `group` (default: `sequence`; none without either).
        """
        if sequence is not None:
            self.uint32(len(fields), f'{sequence} length')
        if fields:  # an empty float64[] is its length alone
            self._align(8)
        start = len(self._fields)
        for field in fields:
            self._variable('d', field)
        self._group(group if group is not None else sequence, start)
        return self

    def build(self) -> 'FixedLayout':
        """Freeze the layout: the byte size, the structs that read and write it."""
        self.size = len(self._template)
        self.template = bytes(self._template)
        self.arity = len(self._fields)  # the number of values
        # Adjacent constants compare, and are written, as one run.
        merged: List[Tuple[int, bytes, str]] = []
        for offset, data, field in self._constants:
            if merged and merged[-1][0] + len(merged[-1][1]) == offset:
                merged[-1] = (merged[-1][0], merged[-1][1] + data, merged[-1][2])
            else:
                merged.append((offset, data, field))
        variables = [(offset, code, None) for offset, code, _ in self._fields]
        constants = [(offset, f'{len(data)}s', data) for offset, data, _ in merged]
        self._reader = _struct(variables, self.size)
        # The constants read by one struct and compared as one tuple.
        self._constant_reader = _struct(constants, self.size)
        self._constant_values = tuple(data for _, data, _ in merged)
        self.pack = _packer(sorted(variables + constants), self.size)
        return self

    # ---------------------------------------------------------------------------------------
    # Use

    def span(self, name: str) -> slice:
        """Return where group `name` lies in the values pack takes and unpack returns."""
        try:
            return self._spans[name]
        except KeyError:
            raise KeyError(f'{self.type_name} layout has no group {name!r} (groups: '
                           f'{", ".join(self._spans)})') from None

    def pack(self, *values) -> bytes:
        """Return the message's bytes with the variable fields = values (in field order).

        (build() replaces this with a function of exactly that many arguments that packs them
        with one struct call.)
        """
        raise RuntimeError(f'{self.type_name} layout is not built')

    def unpack(self, data: bytes) -> Optional[tuple]:
        """Return the variable fields of data, or None when data is not of this layout.

        Bytes after the layout are ignored, as a CDR reader does: rclpy sizes a buffer by an
        estimate that aligns empty sequences too (a JointTrajectory of 232 bytes in 236).
        """
        if len(data) < self.size or \
                self._constant_reader.unpack_from(data) != self._constant_values:
            return None
        return self._reader.unpack_from(data)

    def mismatch(self, data: bytes) -> str:
        """Say where data first departs from this layout: the field and its byte offset."""
        for offset, expected, field in self._constants:
            got = data[offset:offset + len(expected)]
            if got != expected:
                if len(got) < len(expected):
                    break
                return (f'{field} at byte {offset} is {got.hex()} where this layout has '
                        f'{expected.hex()}')
        if len(data) < self.size:
            return f'{len(data)} bytes where this layout has {self.size}'
        return 'none'


def _struct(items: Sequence[Tuple[int, str, object]], size: int) -> struct.Struct:
    # A little-endian struct of (offset, code, _) items, sorted, the bytes between them (and
    # up to size) skipped: read as nothing, written as zeros (as the template has them).
    fmt, at = ['<'], 0
    for offset, code, _ in items:
        if offset > at:
            fmt.append(f'{offset - at}x')
        fmt.append(code)
        at = offset + struct.calcsize(code)
    if size > at:
        fmt.append(f'{size - at}x')
    return struct.Struct(''.join(fmt))


def _packer(items: Sequence[Tuple[int, str, Optional[bytes]]], size: int) -> Callable:
    # pack(v0, ..., vN-1): the whole message by one struct call, the variables (items without
    # data) from the arguments, the constants (items with data) filled in. Generated, as a
    # struct call cannot interleave fixed arguments: about half what a template copy and one
    # pack_into per run of variables cost (timeit a tool_setpoint to see it).
    whole = _struct(items, size)
    names, arguments, scope = [], [], {'_pack': whole.pack}
    for _, _, data in items:
        if data is None:
            names.append(f'v{len(names)}')
            arguments.append(names[-1])
        else:
            key = f'_c{len(scope)}'
            scope[key] = data
            arguments.append(key)
    exec(f'def pack({", ".join(names)}):\n    return _pack({", ".join(arguments)})\n', scope)
    return scope['pack']


# ---------------------------------------------------------------------------------------------
# Counts read before a deserialization

_U32 = struct.Struct('<I')


def _count(data: bytes, at: int) -> Tuple[Optional[int], int]:
    # The uint32 at `at` aligned to 4 (from the end of the header), and the offset after it;
    # None when the data ends first.
    at += (-(at - _HEADER)) % 4
    if at + 4 > len(data):
        return None, at
    return _U32.unpack_from(data, at)[0], at + 4


def names_count(data: bytes) -> Tuple[Optional[int], int]:
    """(count, offset after it) of the string[] that follows a message's std_msgs/Header.

    The joint names of a JointTrajectory or MultiDOFJointTrajectory, the names of a
    JointState; None when the data ends first.
    """
    length, at = _count(data, _HEADER + 8)  # after header.stamp: header.frame_id's length
    if length is None:
        return None, at
    return _count(data, at + length)


def trajectory_counts(data: bytes, max_names: int) -> Tuple[Optional[int], Optional[int], int]:
    """(joint names, points, offset after the points' count) of a trajectory's CDR bytes.

    A JointTrajectory or MultiDOFJointTrajectory, read without deserializing it (rclpy's
    deserialization costs per point: a large message under the size bound would take more
    than a 1 kHz period; tools/profile_refusals.py). A count is None where the data ends
    first; the points' also when there are more than `max_names` names (not walked).
    """
    names, at = names_count(data)
    if names is None or names > max_names:
        return names, None, at
    for _ in range(names):
        length, at = _count(data, at)
        if length is None:
            return names, None, at
        at += length
    points, at = _count(data, at)
    return names, points, at


# Bytes of the sequence elements of a MultiDOFJointTrajectoryPoint (all float64, 8-aligned).
_TRANSFORM, _TWIST = 56, 48


def multi_dof_point_counts(data: bytes, at: int) -> Optional[Tuple[int, int, int]]:
    """Count the transforms, velocities and accelerations of the point at offset `at`.

    A MultiDOFJointTrajectoryPoint; `at`: the offset after the points' count
    (trajectory_counts). None when the data ends first.
    """
    counts = []
    for size in (_TRANSFORM, _TWIST, _TWIST):
        n, at = _count(data, at)
        if n is None:
            return None
        counts.append(n)
        if n:
            at += (-(at - _HEADER)) % 8 + n * size
    return counts[0], counts[1], counts[2]


def _point_doubles(layout: FixedLayout, joints: Sequence[str], kinds: Sequence[str],
                   point: str) -> None:
    for kind in kinds:
        layout.doubles([f'{point}.{kind}[{j}]' for j in range(len(joints))], f'{point}.{kind}')


def setpoint_layout(frame: str, joint: str) -> FixedLayout:
    """trajectory_msgs/MultiDOFJointTrajectory: one point, one transform, velocity, accel.

    Fields (groups): header.stamp (sec, nanosec), points[0].transforms[0].translation (x y z),
    .rotation (x y z w), points[0].velocities[0].linear (x y z), .angular (x y z),
    points[0].accelerations[0].linear, .angular, points[0].time_from_start (sec, nanosec).
    """
    p = 'points[0]'
    layout = FixedLayout('trajectory_msgs/msg/MultiDOFJointTrajectory').time('header.stamp')
    layout.string(frame, 'header.frame_id').strings([joint], 'joint_names')
    layout.uint32(1, 'points length').uint32(1, f'{p}.transforms length')
    for part, axes in (('translation', 'xyz'), ('rotation', 'xyzw')):
        group = f'{p}.transforms[0].{part}'
        layout.doubles([f'{group}.{c}' for c in axes], group=group)
    for kind in ('velocities', 'accelerations'):
        layout.uint32(1, f'{p}.{kind} length')
        for part in ('linear', 'angular'):
            group = f'{p}.{kind}[0].{part}'
            layout.doubles([f'{group}.{c}' for c in 'xyz'], group=group)
    return layout.time(f'{p}.time_from_start').build()


def joint_trajectory_layout(frame: str, joints: Sequence[str]) -> FixedLayout:
    """trajectory_msgs/JointTrajectory: one point, positions, velocities, accelerations.

    Fields (groups): header.stamp (sec, nanosec), points[0].positions, .velocities,
    .accelerations (one per joint; no efforts), points[0].time_from_start (sec, nanosec).
    """
    layout = FixedLayout('trajectory_msgs/msg/JointTrajectory').time('header.stamp')
    layout.string(frame, 'header.frame_id').strings(joints, 'joint_names')
    layout.uint32(1, 'points length')
    _point_doubles(layout, joints, ('positions', 'velocities', 'accelerations'), 'points[0]')
    layout.doubles([], 'points[0].effort')
    return layout.time('points[0].time_from_start').build()


def joint_state_layout(frame: str, joints: Sequence[str]) -> FixedLayout:
    """sensor_msgs/JointState: a position, velocity and effort per joint.

    Fields (groups): header.stamp (sec, nanosec), position, velocity, effort (one per joint).
    """
    layout = FixedLayout('sensor_msgs/msg/JointState').time('header.stamp')
    layout.string(frame, 'header.frame_id').strings(joints, 'name')
    for kind in ('position', 'velocity', 'effort'):
        layout.doubles([f'{kind}[{j}]' for j in range(len(joints))], kind)
    return layout.build()


def tf_message_layout(frames: Sequence[Tuple[str, str]]) -> FixedLayout:
    """tf2_msgs/TFMessage: one TransformStamped per (parent frame, child frame).

    Fields per transform k (groups transforms[k].header.stamp, transforms[k].transform):
    the stamp (sec, nanosec), then translation (x y z) and rotation (x y z w).
    """
    layout = FixedLayout('tf2_msgs/msg/TFMessage').uint32(len(frames), 'transforms length')
    for k, (parent, child) in enumerate(frames):
        at = f'transforms[{k}]'
        layout.time(f'{at}.header.stamp').string(parent, f'{at}.header.frame_id')
        layout.string(child, f'{at}.child_frame_id')
        layout.doubles([f'{at}.transform.{part}.{c}' for part, axes in
                        (('translation', 'xyz'), ('rotation', 'xyzw')) for c in axes],
                       group=f'{at}.transform')
    return layout.build()
