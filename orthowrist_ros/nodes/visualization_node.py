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
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

from geometry_msgs.msg import PoseStamped, TransformStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

try:  # a ROS 2 install has it; here `make ros-tools` builds it (../shared/vendor)
    from tf2_msgs.msg import TFMessage
except ImportError:  # no /tf then: one line says so (_build_tf)
    TFMessage = None

from ..model import geometry as geo
from ..model.rms_window import RmsWindow
from ..model.kinematics import ACTUATOR_NAMES, JOINT_NAMES
from ..model.parameters import WRIST, WristParameters
from ..model.tf_tree import TfTree
from ..model.urdf import urdf_joints, urdf_text
from ..wire.codec import deserialized, JOINT_STATE, JOINT_STATE_LAYOUT
from ..wire import cdr
from ..wire.markers import MarkerBuilder, rotation_quaternion, UNKNOWN
from ..interface import FRAME, JOINT_STATES, MALFORMED, NON_FINITE, Refusal, size_reason
from ..runtime.spin import COMMAND_QOS, run_main
from ..runtime.launch_args import NodeSpecs
from ..runtime.fast_log import FastLogger
from ..runtime.log_throttle import LogThrottle
from ..runtime.parameters import NodeParameters, RMS_WINDOW, Spec, wrist_of
from ..runtime.model_swap import ModelSwap
from ..runtime.model_sync import ModelSync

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


def publish_robot_description(node: Node, params: WristParameters, publisher=None,
                              text: Optional[str] = None):
    """Publish the URDF of `params` on `robot_description` of `node`; return the publisher.

    The publisher (created when None) is reliable and transient local, so a subscriber that
    comes later (RViz, robot_state_publisher, the recorder) still receives it. text: the URDF
    when already made (description_text of the same params).
    """
    if publisher is None:
        publisher = node.create_publisher(String, ROBOT_DESCRIPTION, DESCRIPTION_QOS)
    if text is None:
        text = description_text(params, node.get_fully_qualified_name())
    publisher.publish(String(data=text))
    return publisher


def description_text(params: WristParameters, node_name: str) -> str:
    """Return the URDF of `params` as node `node_name` (fully qualified) publishes it."""
    return urdf_text(params, source=f'the parameters of {node_name}')


class VisualModel(NamedTuple):
    """What a wrist set rebuilds in visualization_node, made off the executor (build_visual)."""

    wrist: WristParameters
    builder: MarkerBuilder
    description: Optional[str]  # the URDF, when robot_description is on
    tf: Optional[Tuple[TfTree, object]]  # the tree and its /tf layout, when tf is on


def build_visual(values: Dict[str, Any], node_name: str) -> VisualModel:
    """Build the markers, URDF and TF tree of a values snapshot (pure; raises ConfigError)."""
    wrist = wrist_of(values, f'{node_name} parameters')
    description = description_text(wrist, node_name) if values['robot_description'] else None
    tf = None
    if values['tf'] and TFMessage is not None:
        tree = TfTree(urdf_joints(wrist), JOINT_NAMES)
        tf = (tree, cdr.tf_message_layout(tree.moving_frames()))
    return VisualModel(wrist, MarkerBuilder(wrist), description, tf)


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
        # The model set alike on its peers; its `<node>: model` on a publisher of its own.
        self.model_sync = ModelSync(self, self.params, diagnostics=True)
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
        # A wrist set's markers, URDF and TF tree are built off the executor (ModelSwap), as
        # dynamics_node's and motor_node's models: this node shares the chain's executor.
        self.model_swap = ModelSwap(self, self.params.values, build_visual, self._install,
                                    lambda: self.wrist.to_flat(), name='visual model')
        self._install(build_visual(dict(self.params.values), self.get_fully_qualified_name()))
        self.create_subscription(JointState, JOINT_STATES, self.joint_states_callback,
                                 COMMAND_QOS, raw=True)

    # What a parameter change rebuilds (Spec.rebuilds), one handler a group.

    def _wrist_changed(self) -> None:
        self.model_swap.request(dict(self.params.values), self.get_fully_qualified_name())

    def _install(self, model: VisualModel) -> None:
        # On the executor, between two cycles: assignments and the two latched publications.
        self.wrist = model.wrist
        self.limits = (self.wrist.actuators.continuous_torque, self.wrist.actuators.max_torque)
        self.builder = model.builder
        self._set_trail()
        self._set_rms()
        self._set_timer()
        self._set_description(model.description)
        self._build_tf(static=True, tree=model.tf)

    def _set_trail(self) -> None:
        self.trail = geo.TipTrail(self.params.trail_duration)

    def _set_rms(self) -> None:
        self.rms = [RmsWindow(self.params.rms_window) for _ in ACTUATOR_NAMES]

    def _set_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(1.0 / self.params.rate, self.timer_callback)

    def _set_description(self, text: Optional[str] = None) -> None:
        if self.params.robot_description:
            self._description_pub = publish_robot_description(self, self.wrist,
                                                              self._description_pub, text)

    def _set_tf(self) -> None:
        self._build_tf(static=True)

    def _set_tf_rate(self) -> None:
        self._build_tf(static=False)

    def _build_tf(self, static: bool, tree: Optional[Tuple[TfTree, object]] = None) -> None:
        # The tree and its layout from the URDF's joints (tree: already made of self.wrist);
        # tf_rate only changes the period. static: /tf_static sent again (else only when it
        # never was).
        self._tf_period = round(1e9 / self.params.tf_rate)  # [ns]
        self._tf_last = None
        self._tf_layout = None
        if not self.params.tf:
            return
        if TFMessage is None:
            self._log.warning('tf', TF_MISSING)
            return
        if tree is None:
            made = TfTree(urdf_joints(self.wrist), JOINT_NAMES)
            tree = (made, cdr.tf_message_layout(made.moving_frames()))
        self.tf_tree, self._tf_layout = tree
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
