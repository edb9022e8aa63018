"""visualization_node: joint_states -> markers of the mechanism, the tool pose, the URDF.

Subscribes `joint_states` (sensor_msgs/JointState, all four joints) and publishes, at `rate`
(default 30 Hz) and only when a new joint state came in:

- `wrist_markers` (visualization_msgs/MarkerArray, frame `wrist_base`): the links as in the
  URDF (model.geometry: arcs, pins, the tool), the tool axis, a fading trail of the tool tip
  over `trail_duration` s, the workspace cone, the centres of mass, and each actuator housing
  coloured by its torque margin as the diagnostics levels: green, amber when the RMS torque
  over `rms_window` s exceeds the continuous rating, red when |torque| exceeds the peak
  rating (grey while a state carries no effort). RViz and Foxglove draw a MarkerArray in a
  fixed frame without TF.
- `tool_pose` (geometry_msgs/PoseStamped, frame `wrist_base`): the tool tip L v and the
  terminal orientation (v = R (0, 0, -1)).
- `robot_description` (std_msgs/String, reliable, transient local, once and again after a
  change of a wrist parameter) when `robot_description` is true: the URDF of the node's wrist
  parameters (model.urdf), so the description and the model never disagree and every bag has
  it. `publish_robot_description` does the same for any node.
- `/tf_static` and `/tf` (tf2_msgs/TFMessage) when `tf` is true, as robot_state_publisher sends
  them from the same URDF (model.tf_tree): the fixed joint (tool_tip) once on /tf_static
  (reliable, transient local: a later subscriber gets it; again after a change of a wrist
  parameter), the four revolute joints on /tf, decimated from joint_states to at most
  `tf_rate` by the joint states' stamps (a stamp that goes back publishes at once). Frames
  are the URDF's link names, so RViz's RobotModel and Foxglove's 3D panel move the URDF.
  Without the tf2_msgs package both are off, and one warning says so.

Stamps are those of the joint state drawn (the set-point stamp, interface.md). Times of the
trail and the RMS window are those stamps.
"""

import math
import struct
from typing import List, Optional, Sequence, Tuple

import numpy as np

from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

try:  # a ROS 2 install has it; here `make ros-tools` builds it (../shared/vendor)
    from tf2_msgs.msg import TFMessage
except ImportError:  # no /tf then: one line says so (_build_tf)
    TFMessage = None

from ..model import geometry as geo
from ..model.actuators import RmsWindow
from ..model.kinematics import ACTUATOR_NAMES, JOINT_NAMES
from ..model.parameters import WRIST, WristParameters
from ..model.tf_tree import TfTree
from ..model.urdf import LINK_COLOURS, urdf_joints, urdf_text
from ..wire.codec import deserialized, JOINT_STATE, JOINT_STATE_LAYOUT
from ..wire import cdr
from ..interface import FRAME, JOINT_STATES, MALFORMED, NON_FINITE, Refusal, size_reason
from ..runtime.spin import COMMAND_QOS, run_main
from ..runtime.launch_args import NodeSpecs
from ..runtime.fast_log import FastLogger
from ..runtime.log_throttle import LogThrottle
from ..runtime.parameters import NodeParameters, RMS_WINDOW, Spec

WRIST_MARKERS = 'wrist_markers'
TOOL_POSE = 'tool_pose'
ROBOT_DESCRIPTION = 'robot_description'
# tf2_ros's topics: absolute, as every TF listener subscribes them.
TF, TF_STATIC = '/tf', '/tf_static'
# As robot_state_publisher offers it: a late subscriber (RViz, the recorder) still gets it.
DESCRIPTION_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_MISSING = ('the tf2_msgs package is not installed, so /tf and /tf_static are off (a ROS 2 '
              'install has it; here `make ros-tools` builds it from ../shared/vendor)')
# tf2_ros's StaticTransformBroadcaster and TransformBroadcaster QoS (robot_state_publisher's).
TF_STATIC_QOS = DESCRIPTION_QOS
TF_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)

# tool_pose's CDR bytes: the stamp, the position and the orientation vary.
TOOL_POSE_LAYOUT = (cdr.FixedLayout('geometry_msgs/msg/PoseStamped').time('header.stamp')
                    .string(FRAME, 'header.frame_id')
                    .doubles([f'pose.{c}' for c in ('position.x', 'position.y', 'position.z',
                                                    'orientation.x', 'orientation.y',
                                                    'orientation.z', 'orientation.w')],
                             group='pose').build())

SPECS = (
    Spec('rate', 30.0, 'Rate of wrist_markers and tool_pose [Hz]', 0.1, 200.0,
         rebuilds='timer'),
    Spec('trail_duration', 2.0, 'Age of the oldest tool-tip point of the trail [s]', 0.0,
         60.0, rebuilds='trail'),
    RMS_WINDOW,  # the same window as dynamics_node's torque_rms status
    Spec('robot_description', True,
         'Publish the URDF of the wrist parameters on robot_description (transient local)',
         rebuilds='description'),
    Spec('tf', True, "Publish the URDF's joints on /tf (moving) and /tf_static (fixed, "
         'transient local), as robot_state_publisher', rebuilds='tf'),
    Spec('tf_rate', 50.0, 'Most /tf messages per second, decimated from joint_states by '
         'their stamps [Hz]', 1.0, 1000.0, rebuilds='tf_rate'),
)
# What `visualization_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('visualization_node', SPECS, shared=True)

UNKNOWN = -1  # no effort in the joint state: the margin is not known
UNKNOWN_COLOUR = (0.6, 0.6, 0.6, 1.0)
AXIS_COLOUR = (1.0, 0.85, 0.1, 1.0)
TRAIL_COLOUR = (0.95, 0.25, 0.55)
CONE_COLOUR = (0.5, 0.5, 0.55, 0.35)
COM_COLOUR = (0.1, 0.1, 0.1, 1.0)


def publish_robot_description(node: Node, params: WristParameters, publisher=None):
    """Publish the URDF of `params` on `robot_description` of `node`; return the publisher.

    The publisher (created when None) is reliable and transient local, so a subscriber that
    comes later (RViz, robot_state_publisher, the recorder) still receives it.
    """
    if publisher is None:
        publisher = node.create_publisher(String, ROBOT_DESCRIPTION, DESCRIPTION_QOS)
    source = f'the parameters of {node.get_fully_qualified_name()}'
    publisher.publish(String(data=urdf_text(params, source=source)))
    return publisher


# The joint_states layout's fields (codec.JOINT_STATE), the actuators' efforts first.
_JS_STAMP, _JS_POSITION = JOINT_STATE.stamp, JOINT_STATE.position
_JS_EFFORT = slice(JOINT_STATE.effort.start, JOINT_STATE.effort.start + len(ACTUATOR_NAMES))


def read_joint_state(data: bytes) -> Tuple[Optional[Refusal], Tuple[int, int], tuple, tuple]:
    """Return (reason or None, stamp, q of JOINT_NAMES [rad], actuator efforts [N m] or ()).

    Any joint order and extra joints are read by name; missing joints, non-finite angles or
    bytes that do not deserialize give a reason.
    """
    f = JOINT_STATE_LAYOUT.unpack(data)
    if f is not None:
        stamp, q, effort = f[_JS_STAMP], f[_JS_POSITION], f[_JS_EFFORT]
    else:
        reason = size_reason(data, JOINT_STATE_LAYOUT.type_name)
        if reason is None:
            reason, msg = deserialized(data, JointState, JOINT_STATE_LAYOUT)
        if reason is not None:
            return reason, (0, 0), (), ()
        index = {name: i for i, name in enumerate(msg.name)}
        missing = [n for n in JOINT_NAMES if n not in index]
        if missing or len(msg.position) != len(msg.name):
            return Refusal(f'joint_states without a position for {missing or "every joint"} '
                           f'(names {list(msg.name)}, {len(msg.position)} positions)',
                           MALFORMED), (0, 0), (), ()
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        q = tuple(msg.position[index[n]] for n in JOINT_NAMES)
        effort = (tuple(msg.effort[index[n]] for n in ACTUATOR_NAMES)
                  if len(msg.effort) == len(msg.name) else ())
    if not all(math.isfinite(x) for x in q):
        return Refusal(f'joint_states position {list(q)} is not finite', NON_FINITE), stamp, (), ()
    return None, stamp, tuple(q), tuple(effort)


def _colour(rgba: Sequence[float]) -> ColorRGBA:
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _rgba(rgba: Sequence[float]) -> Tuple[float, float, float, float]:
    return tuple(float(c) for c in rgba[:4])


def _point(p: Sequence[float]) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _set_points(points: List[Point], values) -> None:
    # In place: a message's constructor costs more than setting three floats.
    for pt, (x, y, z) in zip(points, values.tolist()):
        pt.x, pt.y, pt.z = x, y, z


def z_to_quaternion(d: Sequence[float]) -> Tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of the shortest rotation turning +z onto unit d."""
    dx, dy, dz = (float(c) for c in d)
    if dz < -1.0 + 1e-12:
        return (1.0, 0.0, 0.0, 0.0)  # half a turn about x
    # q = (z x d, 1 + z . d), normalised
    x, y, w = -dy, dx, 1.0 + dz
    n = math.sqrt(x * x + y * y + w * w)
    return (x / n, y / n, 0.0, w / n)


def rotation_quaternion(r: Sequence[float]) -> Tuple[float, float, float, float]:
    """Return the unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (9 floats, rows).

    kin.matrix_to_quaternion (Shepperd's method, the same branch choice) on plain floats.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    tr = r00 + r11 + r22
    big = max(tr, r00, r11, r22)
    if tr == big:
        s = 2.0 * math.sqrt(1.0 + tr)
        x, y, z, w = (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s
    elif r00 == big:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        x, y, z, w = 0.25 * s, (r10 + r01) / s, (r20 + r02) / s, (r21 - r12) / s
    elif r11 == big:
        s = 2.0 * math.sqrt(1.0 + r11 - r22 - r00)
        x, y, z, w = (r01 + r10) / s, 0.25 * s, (r21 + r12) / s, (r02 - r20) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        x, y, z, w = (r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s
    if w < 0.0:
        return (-x, -y, -z, -w)
    return (x, y, z, w)


def cylinder_values(ends, diameter: float) -> Tuple[float, ...]:
    """Pose and scale (10 floats) of a CYLINDER marker between the end points (2, 3) [m].

    Position (centre), orientation (+z onto the axis, z_to_quaternion), scale (d, d, length).
    """
    (ax, ay, az), (bx, by, bz) = ends.tolist()
    dx, dy, dz = bx - ax, by - ay, bz - az
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length <= 0.0:  # a tool no longer than the terminal arc's radius
        dx, dy, dz, length = 0.0, 0.0, 1.0, 1.0e-9
    return ((ax + bx) / 2.0, (ay + by) / 2.0, (az + bz) / 2.0,
            *z_to_quaternion((dx / length, dy / length, dz / length)),
            float(diameter), float(diameter), length)


def label_text(name: str, torque: float) -> str:
    """Return the text of an actuator's label for its torque [N m] (NaN: no effort)."""
    return f'{name} {torque:.2f} N m' if math.isfinite(torque) else f'{name} (no effort)'


_U32 = struct.Struct('<I')
_I32 = struct.Struct('<i')
_STAMP = struct.Struct('<iI')
_BODY = struct.Struct('<10d4f')  # pose (position, orientation), scale, color
_AXIS = struct.Struct('<6d')  # the tool axis arrow's two points
_POINT = struct.Struct('<3d')
_COLOR = struct.Struct('<4f')
_PADS = tuple(bytes(k) for k in range(8))
_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR little-endian, as rmw_fastrtps writes


class _MarkerWire:
    """One Marker's CDR pieces: constants from the typed marker, the rest set per frame.

    Per frame: `action`, `body` (_BODY: pose, scale, color), `points` (n Points' float64
    bytes), `colors` (m ColorRGBAs' float32 bytes) and `text` (CDR string).
    """

    def __init__(self, m: Marker) -> None:
        """Take every field of `m` that the frames do not set; set theirs as in `m`."""
        empty = (m.texture.data, m.uv_coordinates, m.mesh_file.data)
        if any(len(x) for x in empty):
            raise ValueError('a marker with texture, uv or mesh data has no wire form here')
        # header.frame_id, ns, id, type: after the 8-byte stamp, at a 4-aligned offset.
        self.ids = (cdr.CdrWriter().string(m.header.frame_id).string(m.ns).i32(m.id)
                    .i32(m.type).bytes())
        # lifetime, frame_locked, and the padding to the points' length (4-aligned).
        self.locked = (cdr.CdrWriter().i32(m.lifetime.sec).u32(m.lifetime.nanosec).bytes()
                       + bytes((1 if m.frame_locked else 0,)) + bytes(3))
        t = m.texture
        # texture_resource .. uv_coordinates: always from a 4-aligned offset.
        self.texture = (cdr.CdrWriter().string(m.texture_resource).i32(t.header.stamp.sec)
                        .u32(t.header.stamp.nanosec).string(t.header.frame_id)
                        .string(t.format).u32(0).u32(0).bytes())
        # mesh_resource .. mesh_use_embedded_materials, by the offset modulo 4 after the text.
        self.mesh = tuple(cdr.CdrWriter(k).string(m.mesh_resource)
                          .string(m.mesh_file.filename).u32(0).bytes()
                          + bytes((1 if m.mesh_use_embedded_materials else 0,))
                          for k in range(4))
        self.action = m.action
        p, o, c = m.pose.position, m.pose.orientation, m.color
        self.body = _BODY.pack(p.x, p.y, p.z, o.x, o.y, o.z, o.w, m.scale.x, m.scale.y,
                               m.scale.z, c.r, c.g, c.b, c.a)
        self.set_points(len(m.points), b''.join(_POINT.pack(a.x, a.y, a.z) for a in m.points))
        self.set_colors(len(m.colors), b''.join(_COLOR.pack(c.r, c.g, c.b, c.a)
                                                for c in m.colors))
        self.set_text(m.text)

    def set_points(self, n: int, data: bytes) -> None:
        """Set the points: n Points as 3 n float64 (x, y, z each)."""
        self.n, self.points = n, data

    def set_colors(self, n: int, data: bytes) -> None:
        """Set the colors: n ColorRGBAs as 4 n float32 (r, g, b, a each)."""
        self.colors = _U32.pack(n) + data

    def set_text(self, text: str) -> None:
        """Set the text."""
        self.text = cdr.CdrWriter().string(text).bytes()


def serialize_markers(markers: Sequence[_MarkerWire], stamp: Tuple[int, int]) -> bytes:
    """Return the CDR bytes of a MarkerArray of `markers`, each stamped `stamp` (sec, ns)."""
    head = _STAMP.pack(*stamp)
    out = [_ENCAPSULATION, _U32.pack(len(markers))]
    at = 4  # in the body, after the markers' count
    for m in markers:
        pad = -at & 3  # a marker starts with an int32
        at += pad + 12 + len(m.ids)  # stamp, frame_id .. type, action
        pad8 = -at & 7  # the pose's float64s
        out += (_PADS[pad], head, m.ids, _I32.pack(m.action), _PADS[pad8], m.body, m.locked)
        at += pad8 + _BODY.size + len(m.locked)
        if m.n:
            pad = -(at + 4) & 7  # the points' float64s
            out += (_U32.pack(m.n), _PADS[pad], m.points)
            at += 4 + pad + len(m.points)
        else:
            out.append(_PADS[4])
            at += 4
        out += (m.colors, m.texture, m.text)
        at += len(m.colors) + len(m.texture) + len(m.text)
        mesh = m.mesh[at & 3]
        out.append(mesh)
        at += len(mesh)
    return b''.join(out)


class MarkerBuilder:
    """MarkerArray of one MechanismPose (plain conversion; the geometry is model.geometry).

    `build` updates typed markers in place; `serialize` writes the same MarkerArray's CDR
    bytes (the node publishes those: a typed MarkerArray's conversion in publish costs more
    than everything else the node does).
    """

    def __init__(self, params: WristParameters, arc_points: int = 13) -> None:
        """Make every marker; fix what does not move (the cone, the centres of mass)."""
        self.params = params
        self.arc_points = arc_points
        self.coms = {b.name: b.com for b in params.bodies}
        self.mechanism = geo.Mechanism(params.tool_length, self.coms, arc_points)
        self.rim = geo.workspace_rim(params.max_tilt, params.tool_length)
        self.array = MarkerArray()
        mk = self._marker
        self.links = []
        for i, arc in enumerate(geo.ARCS):
            m = mk('links', i, Marker.LINE_STRIP, LINK_COLOURS[arc.body])
            m.scale.x = geo.LINK_THICKNESS
            m.points = [Point() for _ in range(arc_points)]
            self.links.append(m)
        self.pins = [mk('pins', i, Marker.CYLINDER, LINK_COLOURS['wrist_base'])
                     for i in range(len(geo.PINS))]
        self.tool = mk('tool', 0, Marker.CYLINDER, LINK_COLOURS['tool'])
        self.housings = [mk('actuators', i, Marker.CYLINDER, UNKNOWN_COLOUR)
                         for i in range(len(geo.HOUSINGS))]
        self.labels = []
        for i, seg in enumerate(geo.HOUSINGS):
            label = mk('labels', i, Marker.TEXT_VIEW_FACING, UNKNOWN_COLOUR)
            label.pose.position = _point([1.15 * c for c in seg.b])
            label.scale.z = 0.015
            self.labels.append(label)
        self.axis = mk('tool_axis', 0, Marker.ARROW, AXIS_COLOUR)
        self.axis.points = [Point(), Point()]
        self.axis.scale.x, self.axis.scale.y, self.axis.scale.z = 0.003, 0.008, 0.015
        self.trail = mk('trail', 0, Marker.LINE_STRIP, TRAIL_COLOUR + (1.0,))
        self.trail.scale.x = 0.003
        rim = mk('workspace', 0, Marker.LINE_STRIP, CONE_COLOUR)
        rim.scale.x = 0.0015
        rim.points = [_point(p) for p in self.rim]
        sides = mk('workspace', 1, Marker.LINE_LIST, CONE_COLOUR)
        sides.scale.x = 0.0015
        for p in self.rim[:-1:6]:
            sides.points += [Point(), _point(p)]
        self.com_marker = mk('coms', 0, Marker.SPHERE_LIST, COM_COLOUR)
        self.com_marker.scale.x = self.com_marker.scale.y = self.com_marker.scale.z = 0.008
        self.com_marker.points = [Point() for _ in self.coms]
        self.array.markers = (self.links + self.pins + [self.tool] + self.housings
                              + self.labels + [self.axis, self.trail, rim, sides,
                                               self.com_marker])
        self._wire_init()

    def _marker(self, ns: str, mid: int, kind: int, rgba) -> Marker:
        m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
        m.header.frame_id = FRAME
        m.pose.orientation.w = 1.0
        m.color = _colour(rgba)
        return m

    def _wire_init(self) -> None:
        # The wire form of every marker as the constructor left it; what moves is set per
        # frame, the housings' and labels' pose, scale and colour per level.
        self.wire = [_MarkerWire(m) for m in self.array.markers]
        at = {id(m): w for m, w in zip(self.array.markers, self.wire)}
        self._wire_links = [at[id(m)] for m in self.links]
        self._wire_cylinders = [(at[id(m)], c) for m, c in zip(
            self.pins + [self.tool], [_rgba(LINK_COLOURS['wrist_base'])] * len(self.pins)
            + [_rgba(LINK_COLOURS['tool'])])]
        self._wire_axis, self._wire_trail = at[id(self.axis)], at[id(self.trail)]
        self._wire_coms = at[id(self.com_marker)]
        self._wire_housings, self._wire_labels = [], []
        colours = dict(geo.LEVEL_COLOURS)
        for i, seg in enumerate(geo.HOUSINGS):
            shape = cylinder_values(self.mechanism.housings[seg.name], seg.diameter)
            label = self.labels[i]
            p = label.pose.position
            place = (p.x, p.y, p.z, 0.0, 0.0, 0.0, 1.0, label.scale.x, label.scale.y,
                     label.scale.z)
            bodies = {level: (_BODY.pack(*shape, *_rgba(c)), _BODY.pack(*place, *_rgba(c)))
                      for level, c in colours.items()}
            self._wire_housings.append((at[id(self.housings[i])], at[id(label)], bodies,
                                        (_BODY.pack(*shape, *UNKNOWN_COLOUR),
                                         _BODY.pack(*place, *UNKNOWN_COLOUR))))
        r, g, b = TRAIL_COLOUR
        self._trail_rgb = np.array([r, g, b], dtype=np.float32)

    @staticmethod
    def _place_cylinder(m: Marker, ends, diameter: float) -> None:
        v = cylinder_values(ends, diameter)
        p, o, sc = m.pose.position, m.pose.orientation, m.scale
        p.x, p.y, p.z, o.x, o.y, o.z, o.w, sc.x, sc.y, sc.z = v

    def build(self, header, pose: geo.MechanismPose, trail: geo.TipTrail, now: float,
              levels: Sequence[int], torques: Sequence[float]) -> MarkerArray:
        """Return every marker for `pose`; levels and torques [N m] per actuator.

        The same MarkerArray object every call (publish it before the next build).
        """
        for m in self.array.markers:
            m.header = header
        for m, arc in zip(self.links, geo.ARCS):
            _set_points(m.points, pose.arcs[arc.body])
        for m, seg in zip(self.pins, geo.PINS):
            self._place_cylinder(m, pose.pins[seg.name], seg.diameter)
        self._place_cylinder(self.tool, pose.tool, geo.TOOL_DIAMETER)
        for i, seg in enumerate(geo.HOUSINGS):
            self._place_cylinder(self.housings[i], pose.housings[seg.name], seg.diameter)
            colour = _colour(geo.LEVEL_COLOURS.get(levels[i], UNKNOWN_COLOUR))
            self.housings[i].color = self.labels[i].color = colour
            self.labels[i].text = label_text(seg.name, torques[i])
        tip = self.axis.points[1]
        tip.x, tip.y, tip.z = (1.25 * c for c in pose.tool_tip.tolist())
        tail = trail.points()
        if len(tail) >= 2:
            self.trail.action = Marker.ADD
            self.trail.points = [_point(p) for p in tail.tolist()]
            r, g, b = TRAIL_COLOUR
            self.trail.colors = [ColorRGBA(r=r, g=g, b=b, a=a)
                                 for a in trail.alphas(now).tolist()]
        else:
            self.trail.action = Marker.DELETE
            self.trail.points, self.trail.colors = [], []
        _set_points(self.com_marker.points, np.array(list(pose.coms.values())))
        return self.array

    def serialize(self, stamp: Tuple[int, int], pose: geo.MechanismPose, trail: geo.TipTrail,
                  now: float, levels: Sequence[int], torques: Sequence[float]) -> bytes:
        """Return the CDR bytes of what `build` returns for the same arguments.

        stamp: (sec, nanosec) of every marker's header.
        """
        for w, arc in zip(self._wire_links, geo.ARCS):
            points = pose.arcs[arc.body]
            w.set_points(len(points), points.tobytes())
        ends = [pose.pins[seg.name] for seg in geo.PINS] + [pose.tool]
        diameters = [seg.diameter for seg in geo.PINS] + [geo.TOOL_DIAMETER]
        for (w, colour), e, d in zip(self._wire_cylinders, ends, diameters):
            w.body = _BODY.pack(*cylinder_values(e, d), *colour)
        for i, (housing, label, bodies, unknown) in enumerate(self._wire_housings):
            housing.body, label.body = bodies.get(levels[i], unknown)
            label.set_text(label_text(geo.HOUSINGS[i].name, torques[i]))
        x, y, z = pose.tool_tip.tolist()
        self._wire_axis.set_points(2, _AXIS.pack(0.0, 0.0, 0.0, 1.25 * x, 1.25 * y, 1.25 * z))
        w = self._wire_trail
        if len(trail) >= 2:
            w.action = Marker.ADD
            tail = trail.points()
            w.set_points(len(tail), tail.tobytes())
            colors = np.empty((len(tail), 4), dtype=np.float32)
            colors[:, :3] = self._trail_rgb
            colors[:, 3] = trail.alphas(now)
            w.set_colors(len(tail), colors.tobytes())
        else:
            w.action = Marker.DELETE
            w.set_points(0, b'')
            w.set_colors(0, b'')
        coms = np.array(list(pose.coms.values()))
        self._wire_coms.set_points(len(coms), coms.tobytes())
        return serialize_markers(self.wire, stamp)


class VisualizationNode(Node):
    """Markers and tool pose of the measured joint states, the URDF on robot_description."""

    cycle_slack = None  # the direct chain's chain.CycleSlack when composed with it (serve)
    faults = 0  # drawings that raised in the slack (class default; per instance once set)

    def __init__(self, node_name: str = 'visualization_node', **kwargs) -> None:
        """Declare parameters, publish the URDF, subscribe joint_states, start the timer."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS, handlers={
            WRIST: self._wrist_changed, 'rms': self._set_rms, 'trail': self._set_trail,
            'timer': self._set_timer, 'description': self._set_description,
            'tf': self._set_tf, 'tf_rate': self._set_tf_rate})
        self._latest: Optional[tuple] = None  # (stamp, q, effort)
        self._drawn_stamp: Optional[Tuple[int, int]] = None
        self.rejected = 0
        self.published = 0
        self._log = LogThrottle(FastLogger(self.get_logger(), skip=1))
        self._description_pub = None
        self._markers_pub = self.create_publisher(MarkerArray, WRIST_MARKERS, 10)
        self._pose_pub = self.create_publisher(PoseStamped, TOOL_POSE, 10)
        self._tf_pub = self._tf_static_pub = None
        self._tf_last = None  # stamp [ns] of the last /tf (None: publish the next state)
        self.tf_published = 0
        self._timer = None
        self._wrist_changed()
        self.create_subscription(JointState, JOINT_STATES, self.joint_states_callback,
                                 COMMAND_QOS, raw=True)

    # What a parameter change rebuilds (Spec.rebuilds), one handler a group.

    def _wrist_changed(self) -> None:
        self.wrist = self.params.wrist()
        self.limits = (self.wrist.actuators.continuous_torque, self.wrist.actuators.max_torque)
        self.builder = MarkerBuilder(self.wrist)
        self._set_trail()
        self._set_rms()
        self._set_timer()
        self._set_description()
        self._build_tf(static=True)

    def _set_trail(self) -> None:
        self.trail = geo.TipTrail(self.params.trail_duration)

    def _set_rms(self) -> None:
        self.rms = [RmsWindow(self.params.rms_window) for _ in ACTUATOR_NAMES]

    def _set_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(1.0 / self.params.rate, self.timer_callback)

    def _set_description(self) -> None:
        if self.params.robot_description:
            self._description_pub = publish_robot_description(self, self.wrist,
                                                              self._description_pub)

    def _set_tf(self) -> None:
        self._build_tf(static=True)

    def _set_tf_rate(self) -> None:
        self._build_tf(static=False)

    def _build_tf(self, static: bool) -> None:
        # The tree and its layout from the URDF's joints; tf_rate only changes the period.
        # static: /tf_static sent again (else only when it never was).
        self._tf_period = round(1e9 / self.params.tf_rate)  # [ns]
        self._tf_last = None
        self._tf_layout = None
        if not self.params.tf:
            return
        if TFMessage is None:
            self._log.warning('tf', TF_MISSING)
            return
        self.tf_tree = TfTree(urdf_joints(self.wrist), JOINT_NAMES)
        self._tf_layout = cdr.tf_message_layout(self.tf_tree.moving_frames())
        if self._tf_pub is None:
            self._tf_pub = self.create_publisher(TFMessage, TF, TF_QOS)
        if static or self._tf_static_pub is None:
            if self._tf_static_pub is None:
                self._tf_static_pub = self.create_publisher(TFMessage, TF_STATIC,
                                                            TF_STATIC_QOS)
            self._tf_static_pub.publish(self.static_tf_message())

    def static_tf_message(self) -> 'TFMessage':
        """Return /tf_static's message: every fixed joint of the URDF, stamped now."""
        now = self.get_clock().now().to_msg()
        msg = TFMessage()
        for parent, child, ((x, y, z), (qx, qy, qz, qw)) in self.tf_tree.static_transforms():
            t = TransformStamped(child_frame_id=child)
            t.header.stamp, t.header.frame_id = now, parent
            tr, r = t.transform.translation, t.transform.rotation
            tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w = x, y, z, qx, qy, qz, qw
            msg.transforms.append(t)
        return msg

    def publish_tf(self, stamp: Tuple[int, int], q: Sequence[float]) -> None:
        """Publish the moving joints' transforms for q (JOINT_NAMES order [rad]) on /tf."""
        values = self.tf_tree.moving_values(q)
        sec, nanosec = int(stamp[0]), int(stamp[1])
        packed = []
        for k in range(len(self.tf_tree.moving)):
            packed += (sec, nanosec, *values[7 * k:7 * k + 7])
        self._tf_pub.publish(self._tf_layout.pack(*packed))
        self.tf_published += 1

    def joint_states_callback(self, data: bytes) -> None:
        """Keep the newest state and feed the RMS windows (set-point time)."""
        f = JOINT_STATE_LAYOUT.unpack(data)
        # The 1 kHz common case inline: the layout's bytes, finite angles (x - x is 0).
        q = f[_JS_POSITION] if f is not None else None
        if q is not None and (q[0] - q[0]) + (q[1] - q[1]) + (q[2] - q[2]) \
                + (q[3] - q[3]) == 0.0:
            stamp, effort = f[_JS_STAMP], f[_JS_EFFORT]
        else:
            reason, stamp, q, effort = read_joint_state(data)
            if reason is not None:
                self.rejected += 1
                self._log.warning('joint_states', f'joint_states refused: {reason}')
                return
        t = stamp[0] + stamp[1] * 1e-9
        for rms, tau in zip(self.rms, effort):
            if tau - tau == 0.0:  # finite
                rms.add(t, tau)
        self._latest = (stamp, q, effort)
        # /tf decimated by the stamps (set-point time: a replay or sim time alike); a stamp
        # that goes back (a looping replay) publishes at once.
        if self._tf_layout is not None:
            ns = stamp[0] * 1_000_000_000 + stamp[1]  # integers: exact periods
            if self._tf_last is None or not 0 <= ns - self._tf_last < self._tf_period:
                self._tf_last = ns
                self.publish_tf(stamp, q)

    def levels(self, effort: Sequence[float]) -> List[int]:
        """Margin level of each actuator for the newest efforts (UNKNOWN without effort)."""
        if len(effort) != len(ACTUATOR_NAMES):
            return [UNKNOWN] * len(ACTUATOR_NAMES)
        cont, peak = self.limits
        return [geo.torque_level(tau, self.rms[i].value, cont, peak)
                for i, tau in enumerate(effort)]

    def timer_callback(self) -> None:
        """Publish the markers and the tool pose of the newest joint state, if any is new.

        Composed with the direct chain (wrist_bringup), the drawing (a fraction of a period;
        docs/performance.md) runs in the chain's slack, just after a cycle
        (runtime/cycle_slack.CycleSlack), not at whatever phase the timer has against the ticks.
        """
        if self._latest is None or self._latest[0] == self._drawn_stamp:
            return
        slack = self.cycle_slack
        if slack is not None:
            slack.submit(self.draw, self._draw_fault)
        else:
            self.draw()

    def _draw_fault(self, exc: Exception) -> None:
        self.faults += 1
        self._log.error('draw', f'drawing raised {type(exc).__name__}: {exc}')

    def draw(self) -> None:
        """Publish the markers and the tool pose of the newest joint state, if not drawn."""
        if self._latest is None or self._latest[0] == self._drawn_stamp:
            return
        stamp, q, effort = self._latest
        self._drawn_stamp = stamp
        t = stamp[0] + stamp[1] * 1e-9
        pose = self.builder.mechanism.pose(q)
        self.trail.add(t, pose.tool_tip.tolist())
        stamp = (int(stamp[0]), int(stamp[1]))
        torques = list(effort) if effort else [math.nan] * len(ACTUATOR_NAMES)
        # As bytes: rclpy's conversion of a typed MarkerArray costs ~10 times the serializing.
        self._markers_pub.publish(self.builder.serialize(stamp, pose, self.trail, t,
                                                         self.levels(effort), torques))
        x, y, z = pose.tool_tip.tolist()
        terminal = pose.rotations[geo.BODY_INDEX['terminal']].ravel().tolist()
        self._pose_pub.publish(TOOL_POSE_LAYOUT.pack(*stamp, x, y, z,
                                                     *rotation_quaternion(terminal)))
        self.published += 1


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run visualization_node as its own process."""
    return run_main(lambda: [VisualizationNode()], args, [NODE_SPECS],
                    __doc__.split('\n\n')[0])


if __name__ == '__main__':
    raise SystemExit(main())
