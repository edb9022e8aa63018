"""dynamics_node: joint_commands (+ tool_wrench) -> torque_commands, with saturation diagnostics.

Subscribes `joint_commands` (trajectory_msgs/JointTrajectory) and `tool_wrench`
(geometry_msgs/WrenchStamped: force [N] and torque [N m] at the tool tip, frame wrist_base),
publishes `torque_commands` (sensor_msgs/JointState: actuator_1, actuator_2 with the commanded
position [rad], velocity [rad/s] and the feed-forward torque at the joint [N m] as effort),
stamped with the set-point stamp of the command; both as CDR bytes (messages, wire). With
`forward_command_topic` set, the two torques also go out as std_msgs/Float64MultiArray for a
ros2_control forward_command_controller (e.g. `effort_controller/commands`).

Diagnostics per actuator (docs/interface.md): `dynamics_node: actuator_N torque` (ERROR above the
peak torque), `... torque_rms` (WARN above the continuous rating, RMS over `rms_window` s of
set-point time), `... speed` (WARN above nominal, ERROR above max joint speed = motor rpm /
gear ratio), plus `workspace` (ERROR for a command outside the cone) and STALE inputs.
Refused inputs publish nothing, are logged (throttled) and counted per reason class in the
input's `rejected.<kind>` key-values: a joint command that is malformed, non-finite (any field,
effort too), out of order, badly stamped or oversize (messages), outside the workspace (the
tilt of the actuator angles through the FK, `workspace.max_tilt`), with passive joints other
than the actuators' IK gives (`inconsistent`), with an actuator rate beyond `max_rate_factor`
times the motor's max joint speed or an acceleration beyond `max_joint_acceleration`
(`beyond_bound`); a tool_wrench in another frame, non-finite or beyond its bounds (wrench.py).
What goes out is bounded: torques clamped to +-`actuators.max_torque` (ERROR status
`torque_commands clamp` naming the clamp), rates within the refusal bound, all finite.
"""

import math
from typing import Any, Callable, Dict, NamedTuple, Optional, Sequence, Union

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ..model.actuators import DriveLimits
from ..model.rms_window import RmsPair
from ..model.dynamics import WristModel
from ..model.dynamics_kernel import PointDynamics
from ..model.command_envelope import clamp, CommandBounds, joint_command_reason
from ..model.kinematics import ACTUATOR_NAMES, tool_direction_point
from ..interface import ERROR, OK
from ..runtime.diagnostics import (
    diagnostic_prefix, DiagnosticsPublisher, InputMonitor, LimitMonitor, status, Status)
from ..wire.codec import joint_command_value, torque_command_data
from ..interface import (
    JOINT_COMMANDS, JointCommand, NON_FINITE, OUTSIDE_WORKSPACE, Refusal, StampOrder, TOOL_WRENCH,
    TORQUE_COMMANDS, TorqueCommand)
from ..runtime.spin import COMMAND_QOS, run_main
from ..runtime.launch_args import NodeSpecs
from ..runtime.node_base import NodeBase
from ..runtime.raw_publish import raw_sender
from ..runtime.cycle_timing import TIMING_SPECS
from ..model.parameters import ConfigError, WRIST, WristParameters
from ..runtime.parameters import (
    DIAGNOSTICS, DIAGNOSTICS_RATE, MAX_JOINT_ACCELERATION, NodeParameters, RMS_WINDOW,
    Spec, wrist_of)
from ..runtime.model_sync import ModelSync
from ..runtime.model_swap import ModelSwap
from ..runtime.wrench_input import resistible_of, ToolWrenchInput, WRENCH, WRENCH_SPECS

SPECS = (
    DIAGNOSTICS_RATE,
    *TIMING_SPECS,
    Spec('input_timeout', 0.1,
         'joint_commands older than this are reported STALE [s] (node clock)', 0.001, 60.0,
         rebuilds='timeouts'),
    RMS_WINDOW,
    Spec('forward_command_topic', '',
         'Also publish the torques as Float64MultiArray on this topic (empty: off)',
         rebuilds='forward_topic'),
    Spec('max_rate_factor', 1.5,
         'A joint command with an actuator rate beyond this times the max joint speed '
         '(actuators.max_motor_speed_rpm / gear_ratio) is refused [-]', 1.0, 10.0,
         rebuilds='motion_bounds'),
    MAX_JOINT_ACCELERATION,
)
# What `dynamics_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('dynamics_node', SPECS + WRENCH_SPECS, shared=True)


class DynamicsModel(NamedTuple):
    """What dynamics_node builds of the wrist parameters (build_model), installed whole."""

    wrist: WristParameters
    point: PointDynamics
    limits: DriveLimits
    resistible: float  # [N m] the moment about O the drives resist over the cone


def build_model(values: Dict[str, Any]) -> DynamicsModel:
    """Build dynamics_node's model of its parameter values (pure; raises ConfigError).

    Checked before it may serve: the feed-forward at rest finite.
    """
    wrist = wrist_of(values, 'dynamics_node parameters')
    point = PointDynamics(WristModel.from_parameters(wrist))
    tau = point.torques((0.0,) * 4, (0.0,) * 4, (0.0,) * 4)
    if not all(math.isfinite(x) for x in tau):
        raise ConfigError(f'the feed-forward at rest is not finite: {tau}')
    return DynamicsModel(wrist, point, DriveLimits.from_parameters(wrist.actuators),
                         resistible_of(wrist, point))


class DynamicsNode(NodeBase, Node):
    """Feed-forward torques of the commanded motion and their check against the drives."""

    def __init__(self, node_name: str = 'dynamics_node', **kwargs) -> None:
        """Declare parameters, build the model, create topics and diagnostics."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS + WRENCH_SPECS, handlers={
            WRIST: self._wrist_changed, 'rms': self._set_rms, 'motion_bounds': self._set_bounds,
            'timeouts': self._timeouts_changed, 'forward_topic': self._set_forward_topic,
            WRENCH: self._wrench_timeout_changed, DIAGNOSTICS: self._diagnostics_rate_changed})
        self.model_sync = ModelSync(self, self.params)  # the model set alike on its peers
        name = diagnostic_prefix(self)
        self.torque = [LimitMonitor(f'{name}: {a} torque', 'N m', None, what='torque')
                       for a in ACTUATOR_NAMES]
        self.torque_rms = [LimitMonitor(f'{name}: {a} torque_rms', 'N m', None,
                                        what='RMS torque') for a in ACTUATOR_NAMES]
        self.speed = [LimitMonitor(f'{name}: {a} speed', 'rad/s', None, what='speed')
                      for a in ACTUATOR_NAMES]
        self.commands = InputMonitor(f'{name}: joint_commands input', JOINT_COMMANDS,
                                     self.params.input_timeout)
        self.wrench = ToolWrenchInput(name, self.params)
        self._order = StampOrder(self.params.input_timeout)
        self.outside = 0
        self._outside_latched: Optional[str] = None
        self.published = 0
        self.clamped = 0  # torque commands sent clamped to the drive's peak torque
        self._clamp_latched: Optional[str] = None
        # The next step in this process (runtime/direct_link.py), handed each command, its
        # bytes and the clock it was taken at; None: none.
        self.downstream: Optional[Callable[[TorqueCommand, bytes, float], None]] = None
        self._build()
        self.model_swap = ModelSwap(self, self.params.values, build_model, self._install,
                                    lambda: self.wrist_in_force.to_flat())
        self._forward = Float64MultiArray()
        self._forward_pub = None
        self._pub = self.create_publisher(JointState, TORQUE_COMMANDS, COMMAND_QOS)
        self._send = raw_sender(self._pub)
        self._set_forward_topic()
        self.create_subscription(JointTrajectory, JOINT_COMMANDS,
                                 self.guarded(self.joint_commands_callback),
                                 COMMAND_QOS, raw=True)
        self.create_subscription(WrenchStamped, TOOL_WRENCH,
                                 self.guarded(self.tool_wrench_callback),
                                 COMMAND_QOS)
        self.diagnostics = DiagnosticsPublisher(self, self.params.diagnostics_rate,
                                                self._statuses, (JOINT_COMMANDS, TOOL_WRENCH))

    # ---------------------------------------------------------------------------------------
    # Parameters: what a change rebuilds (Spec.rebuilds), one handler a group

    def _build(self) -> None:
        self._install(build_model(self.params.values))

    def _install(self, model: 'DynamicsModel') -> None:
        # On the executor, between two cycles (runtime/model_swap.py): assignments only.
        wrist = model.wrist
        self.wrist_in_force = wrist
        self.point = model.point
        self.limits = model.limits
        self.tool_length = wrist.tool_length
        self.max_tilt = wrist.max_tilt
        lim = self.limits
        for i in range(2):
            self.torque[i].set_limits(lim.max_torque, None)
            self.torque_rms[i].set_limits(None, lim.continuous_torque)
            self.speed[i].set_limits(lim.max_speed, lim.nominal_speed)
        self._set_rms()
        self._set_bounds()
        self.wrench.take_wrist(wrist.tool_length, model.resistible)

    def _wrist_changed(self) -> None:
        # The model of the new values is built off the executor; the old one serves until
        # it is installed whole.
        self.model_swap.request(dict(self.params.values))

    def _set_rms(self) -> None:
        self.rms = RmsPair(self.params.rms_window)

    def _set_bounds(self) -> None:
        self.bounds = CommandBounds(self.max_tilt,
                                    self.params.max_rate_factor * self.limits.max_speed,
                                    self.params.max_joint_acceleration)

    def _set_forward_topic(self) -> None:
        if self._forward_pub is not None:
            self.destroy_publisher(self._forward_pub)
            self._forward_pub = None
        topic = self.params.forward_command_topic
        if topic:
            self._forward_pub = self.create_publisher(Float64MultiArray, topic, COMMAND_QOS)

    def _timeouts_changed(self) -> None:
        self.commands.timeout = self._order.timeout = self.params.input_timeout

    def _wrench_timeout_changed(self) -> None:
        self.wrench.timeout_changed()

    def _diagnostics_rate_changed(self) -> None:
        self.diagnostics.set_rate(self.params.diagnostics_rate)

    # ---------------------------------------------------------------------------------------
    # Callbacks

    def tool_wrench_callback(self, msg: WrenchStamped) -> None:
        """Store the tool-tip wrench (force [N], torque [N m] in wrist_base)."""
        reason = self.wrench.update(msg, self.clock_seconds())
        if reason is not None:
            # The previous valid wrench stays in force until it times out.
            self.log_throttle.error('tool_wrench', f'tool_wrench refused: {reason}')

    def joint_commands_callback(self, data: bytes) -> None:
        """Feed-forward torque of one serialized joint command; check it and publish it."""
        self.take(joint_command_value(data), self.clock_seconds())

    def take(self, command: Union[JointCommand, Refusal], now: float) -> None:
        """Step one joint command (or the refusal its reading gave); send its torque command.

        now [s]: the node clock. What the direct chain (runtime/direct_link.py) hands on.
        """
        out = command if type(command) is Refusal else self.step(command, now)
        if type(out) is Refusal:
            self._refuse(out)
            return
        data = torque_command_data(out)
        self._send(data)
        if self._forward_pub is not None:
            self._forward.data = out.tau
            self._forward_pub.publish(self._forward)
        self.published += 1
        if self.downstream is not None:
            self.downstream(out, data, now)

    def step(self, command: JointCommand, now: float) -> Union[TorqueCommand, Refusal]:
        """Return the torque command of a joint command at now [s] (node clock), or why not.

        The torque is clamped to the drives' peak (counted, reported); statistics updated.
        """
        q, qd, qdd = command.q, command.qd, command.qdd
        reason = joint_command_reason(q, qd, qdd, self.bounds)
        if reason is not None:
            return reason
        stamp = command.stamp
        reason = self._order.check(stamp, now)
        if reason is not None:
            return reason
        ext = None
        if self.wrench.value is not None:
            ext = self.wrench.moment(tool_direction_point(q), self.tool_length, now)
        tau1, tau2 = self.point.torques(q, qd, qdd, ext)
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            return Refusal(f'feed-forward torque ({tau1}, {tau2}) is not finite', NON_FINITE)
        self._order.take(now)
        # Alive only once validated: a flood of bad messages must not hide a stale stream.
        self.commands.received(now)
        t = stamp[0] + stamp[1] * 1e-9  # interface.stamp_pair_seconds
        self.torque[0].update(tau1)
        self.torque[1].update(tau2)
        rms1, rms2 = self.rms.add(t, tau1, tau2)
        self.torque_rms[0].update(rms1)
        self.torque_rms[1].update(rms2)
        self.speed[0].update(qd[0])
        self.speed[1].update(qd[1])
        limit = self.limits.max_torque
        if abs(tau1) > limit or abs(tau2) > limit:
            self.clamped += 1
            self._clamp_latched = (f'torque ({tau1:.4g}, {tau2:.4g}) N m clamped to the '
                                   f'drives\' peak +-{limit:.4g} N m (actuators.max_torque)')
            tau1, tau2 = clamp(tau1, limit), clamp(tau2, limit)
        return TorqueCommand(stamp, q[:2], qd[:2], (tau1, tau2))

    def _refuse(self, reason: str) -> None:
        if getattr(reason, 'kind', None) == OUTSIDE_WORKSPACE:
            self.outside += 1
            self._outside_latched = f'refused: {reason}'
        self.refuse(self.commands, 'joint_commands', reason)

    # ---------------------------------------------------------------------------------------
    # Diagnostics

    def _statuses(self, now: float) -> Sequence[Status]:
        out = []
        for i in range(2):
            out += [self.torque[i].report(), self.torque_rms[i].report(),
                    self.speed[i].report()]
        name = f'{diagnostic_prefix(self)}: workspace'
        values = {'max_tilt_deg': math.degrees(self.max_tilt), 'count_outside': self.outside}
        clamp_name = f'{diagnostic_prefix(self)}: torque_commands clamp'
        clamp_values = {'limit': self.limits.max_torque, 'count_clamped': self.clamped,
                        'published': self.published, 'unit': 'N m'}
        if self._clamp_latched:
            out.append(status(clamp_name, ERROR, self._clamp_latched, clamp_values))
            self._clamp_latched = None
        else:
            out.append(status(clamp_name, OK, 'torque commands within the drives\' peak',
                              clamp_values))
        if self._outside_latched:
            out.append(status(name, ERROR, self._outside_latched, values))
            self._outside_latched = None
        else:
            out.append(status(name, OK, 'commands inside the workspace', values))
        out.append(self.commands.report(now))
        out.append(self.wrench.report(now))
        out.append(self.fault_report())
        return out


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run dynamics_node as its own process."""
    return run_main(lambda: [DynamicsNode()], args, [NODE_SPECS], __doc__.split('\n\n')[0])


if __name__ == '__main__':
    raise SystemExit(main())
