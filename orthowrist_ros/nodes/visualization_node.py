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

Stamps are those of the joint state drawn (the set-point stamp, interface.md). Times of the
trail and the RMS window are those stamps.
"""

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from geometry_msgs.msg import Point, PoseStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Header, String
from visualization_msgs.msg import Marker, MarkerArray

from ..model import geometry as geo
from ..model.actuators import RmsWindow
from ..model.kinematics import ACTUATOR_NAMES, JOINT_NAMES, matrix_to_quaternion
from ..model.parameters import WristParameters
from ..model.urdf import LINK_COLOURS, urdf_text
from .dynamics_node import SPECS as DYNAMICS_SPECS
from .codec import JOINT_STATE_LAYOUT
from ..interface import FRAME, JOINT_STATES
from .runtime import COMMAND_QOS, run_main
from .launch_args import NodeSpecs
from .parameters import NodeParameters, Spec

WRIST_MARKERS = 'wrist_markers'
TOOL_POSE = 'tool_pose'
ROBOT_DESCRIPTION = 'robot_description'
# As robot_state_publisher offers it: a late subscriber (RViz, the recorder) still gets it.
DESCRIPTION_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

# The same window as dynamics_node's torque_rms status (declared there, once).
RMS_WINDOW = next(s for s in DYNAMICS_SPECS if s.name == 'rms_window')
SPECS = (
    Spec('rate', 30.0, 'Rate of wrist_markers and tool_pose [Hz]', 0.1, 200.0),
    Spec('trail_duration', 2.0, 'Age of the oldest tool-tip point of the trail [s]', 0.0,
         60.0),
    RMS_WINDOW,
    Spec('robot_description', True,
         'Publish the URDF of the wrist parameters on robot_description (transient local)'),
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


def read_joint_state(data: bytes) -> Tuple[Optional[str], Tuple[int, int], tuple, tuple]:
    """Return (reason or None, stamp, q of JOINT_NAMES [rad], actuator efforts [N m] or ()).

    Any joint order and extra joints are read by name; missing joints, non-finite angles or
    bytes that do not deserialize give a reason.
    """
    f = JOINT_STATE_LAYOUT.unpack(data)
    if f is not None:
        stamp, q, effort = (f[0], f[1]), f[2:6], f[10:12]
    else:
        try:
            msg = deserialize_message(data, JointState)
        except Exception as exc:  # rclpy raises its RMWError (and others) on bad CDR
            return f'{len(data)} bytes do not deserialize as JointState ({exc})', (0, 0), (), ()
        index = {name: i for i, name in enumerate(msg.name)}
        missing = [n for n in JOINT_NAMES if n not in index]
        if missing or len(msg.position) != len(msg.name):
            return (f'joint_states without a position for {missing or "every joint"} '
                    f'(names {list(msg.name)}, {len(msg.position)} positions)'), (0, 0), (), ()
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        q = tuple(msg.position[index[n]] for n in JOINT_NAMES)
        effort = (tuple(msg.effort[index[n]] for n in ACTUATOR_NAMES)
                  if len(msg.effort) == len(msg.name) else ())
    if not all(math.isfinite(x) for x in q):
        return f'joint_states position {list(q)} is not finite', stamp, (), ()
    return None, stamp, tuple(q), tuple(effort)


def _colour(rgba: Sequence[float]) -> ColorRGBA:
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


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


class MarkerBuilder:
    """MarkerArray of one MechanismPose (plain conversion; the geometry is model.geometry).

    The markers are made once and updated in place: building ~17 Markers and ~250 Points per
    frame cost ~3 ms of the executor's thread, which the 1 kHz chain shares.
    """

    def __init__(self, params: WristParameters, arc_points: int = 13) -> None:
        """Make every marker; fix what does not move (the cone, the centres of mass)."""
        self.params = params
        self.arc_points = arc_points
        self.coms = {b.name: b.com for b in params.bodies}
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

    def _marker(self, ns: str, mid: int, kind: int, rgba) -> Marker:
        m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
        m.header.frame_id = FRAME
        m.pose.orientation.w = 1.0
        m.color = _colour(rgba)
        return m

    @staticmethod
    def _place_cylinder(m: Marker, ends, diameter: float) -> None:
        (ax, ay, az), (bx, by, bz) = ends.tolist()
        dx, dy, dz = bx - ax, by - ay, bz - az
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if length <= 0.0:  # a tool no longer than the terminal arc's radius
            dx, dy, dz, length = 0.0, 0.0, 1.0, 1.0e-9
        p = m.pose.position
        p.x, p.y, p.z = (ax + bx) / 2.0, (ay + by) / 2.0, (az + bz) / 2.0
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = z_to_quaternion((dx / length, dy / length, dz / length))
        m.scale.x = m.scale.y = float(diameter)
        m.scale.z = length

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
            self.labels[i].text = (f'{seg.name} {torques[i]:.2f} N m'
                                   if math.isfinite(torques[i]) else f'{seg.name} (no effort)')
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


class VisualizationNode(Node):
    """Markers and tool pose of the measured joint states, the URDF on robot_description."""

    def __init__(self, node_name: str = 'visualization_node', **kwargs) -> None:
        """Declare parameters, publish the URDF, subscribe joint_states, start the timer."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS, on_change=self._parameters_changed)
        self._latest: Optional[tuple] = None  # (stamp, q, effort)
        self._drawn_stamp: Optional[Tuple[int, int]] = None
        self.rejected = 0
        self.published = 0
        self._description_pub = None
        self._markers_pub = self.create_publisher(MarkerArray, WRIST_MARKERS, 10)
        self._pose_pub = self.create_publisher(PoseStamped, TOOL_POSE, 10)
        self._timer = None
        self._build(description=True)
        self.create_subscription(JointState, JOINT_STATES, self.joint_states_callback,
                                 COMMAND_QOS, raw=True)

    def _build(self, description: bool) -> None:
        self.wrist = self.params.wrist()
        self.limits = (self.wrist.actuators.continuous_torque, self.wrist.actuators.max_torque)
        self.builder = MarkerBuilder(self.wrist)
        self.trail = geo.TipTrail(self.params.trail_duration)
        self.rms = [RmsWindow(self.params.rms_window) for _ in ACTUATOR_NAMES]
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(1.0 / self.params.rate, self.timer_callback)
        if description and self.params.robot_description:
            self._description_pub = publish_robot_description(self, self.wrist,
                                                              self._description_pub)

    def _parameters_changed(self, names: List[str]) -> None:
        self._build(description=any(n not in ('rate', 'trail_duration', 'rms_window')
                                    for n in names))

    def joint_states_callback(self, data: bytes) -> None:
        """Keep the newest state and feed the RMS windows (set-point time)."""
        reason, stamp, q, effort = read_joint_state(data)
        if reason is not None:
            self.rejected += 1
            self.get_logger().warning(f'joint_states refused: {reason}',
                                      throttle_duration_sec=1.0)
            return
        t = stamp[0] + stamp[1] * 1e-9
        for i, tau in enumerate(effort):
            if math.isfinite(tau):
                self.rms[i].add(t, tau)
        self._latest = (stamp, q, effort)

    def levels(self, effort: Sequence[float]) -> List[int]:
        """Margin level of each actuator for the newest efforts (UNKNOWN without effort)."""
        if len(effort) != len(ACTUATOR_NAMES):
            return [UNKNOWN] * len(ACTUATOR_NAMES)
        cont, peak = self.limits
        return [geo.torque_level(tau, self.rms[i].value, cont, peak)
                for i, tau in enumerate(effort)]

    def timer_callback(self) -> None:
        """Publish the markers and the tool pose of the newest joint state, if any is new."""
        if self._latest is None or self._latest[0] == self._drawn_stamp:
            return
        stamp, q, effort = self._latest
        self._drawn_stamp = stamp
        t = stamp[0] + stamp[1] * 1e-9
        pose = geo.mechanism_pose(q, self.wrist.tool_length, self.builder.coms,
                                  self.builder.arc_points)
        self.trail.add(t, pose.tool_tip)
        header = Header(frame_id=FRAME)
        header.stamp.sec, header.stamp.nanosec = int(stamp[0]), int(stamp[1])
        torques = list(effort) if effort else [math.nan] * len(ACTUATOR_NAMES)
        self._markers_pub.publish(self.builder.build(header, pose, self.trail, t,
                                                     self.levels(effort), torques))
        msg = PoseStamped(header=header)
        msg.pose.position = _point(pose.tool_tip)
        x, y, z, w = matrix_to_quaternion(pose.rotations[geo.BODY_INDEX['terminal']])[0]
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = float(x), float(y), float(z), float(w)
        self._pose_pub.publish(msg)
        self.published += 1


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run visualization_node as its own process."""
    return run_main(lambda: [VisualizationNode()], args, [NODE_SPECS],
                    __doc__.split('\n\n')[0])


if __name__ == '__main__':
    raise SystemExit(main())
