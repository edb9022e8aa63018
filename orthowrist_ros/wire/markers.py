"""The wrist's markers (visualization_msgs/MarkerArray) built once and packed as CDR bytes.

`MarkerBuilder` holds the markers of a wrist's links (model/geometry: arcs, pins, the tool),
the tool axis, the tip's trail, the workspace cone, the centres of mass and the actuator
housings coloured by torque margin; `serialize` packs a pose's MarkerArray with struct into
the bytes rclpy would serialize (tested against it), so visualization_node's drawing costs
little per frame.
"""

import math
import struct
from typing import List, Sequence, Tuple

import numpy as np

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..model import geometry as geo
from ..model.parameters import WristParameters
from ..model.urdf import LINK_COLOURS
from ..interface import FRAME
from . import cdr

UNKNOWN = -1  # no effort in the joint state: the margin is not known
UNKNOWN_COLOUR = (0.6, 0.6, 0.6, 1.0)
AXIS_COLOUR = (1.0, 0.85, 0.1, 1.0)
TRAIL_COLOUR = (0.95, 0.25, 0.55)
CONE_COLOUR = (0.5, 0.5, 0.55, 0.35)
COM_COLOUR = (0.1, 0.1, 0.1, 1.0)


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

    terminal_orientation.matrix_to_quaternion (Shepperd's method, the same branch choice) on
    plain floats.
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
