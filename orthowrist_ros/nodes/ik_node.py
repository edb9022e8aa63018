"""ik_node: tool_setpoint -> joint_commands (closed-form inverse kinematics, per message).

Subscribes `tool_setpoint` (trajectory_msgs/MultiDOFJointTrajectory) and publishes
`joint_commands` (trajectory_msgs/JointTrajectory: positions [rad], velocities [rad/s],
accelerations [rad/s^2] of actuator_1, actuator_2, passive_3, passive_4), stamped with the
set-point's stamp. A set-point that is malformed, non-finite, has a non-unit orientation or
points outside the workspace cone (`workspace.max_tilt`), has joint names other than
['tool'], another frame, a non-finite translation or linear part, a stamp with nanosec >=
1e9 or not after the last accepted one (interface.StampOrder), or is above the size bound
(`oversize`, refused before deserialization) is refused: it is logged (throttled), counted
per reason class (`rejected.<kind>` key-values) and reported as ERROR on /diagnostics, and
nothing is published for it, so downstream keeps the last valid command. Both topics go as
CDR bytes (wire/codec); between the bytes, the step works on typed values (interface.Setpoint
in, JointCommand out), which the direct chain hands on without packing them again.
"""

import math
from typing import Callable, Optional, Sequence, Union

from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from ..model.kinematics import check_direction_point, ik_point
from ..runtime.diagnostics import diagnostic_prefix, DiagnosticsPublisher, InputMonitor, Status
from ..wire.codec import joint_command_data, setpoint_value
from ..interface import (
    JOINT_COMMANDS, JointCommand, NO_STAMP, NON_FINITE, Refusal, Setpoint,
    Stamp, StampOrder, TOOL_SETPOINT)
from ..runtime.spin import COMMAND_QOS, run_main
from ..runtime.launch_args import NodeSpecs
from ..runtime.node_base import NodeBase
from ..runtime.raw_publish import raw_sender
from ..runtime.cycle_timing import TIMING_SPECS
from ..model.parameters import WRIST
from ..runtime.parameters import DIAGNOSTICS, DIAGNOSTICS_RATE, NodeParameters, Spec
from ..runtime.model_sync import ModelSync

SPECS = (
    DIAGNOSTICS_RATE,
    *TIMING_SPECS,
    Spec('input_timeout', 0.1,
         'tool_setpoint older than this is reported STALE [s] (node clock)', 0.001, 60.0,
         rebuilds='timeouts'),
)
# What `ik_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('ik_node', SPECS, shared=True)
_isfinite = math.isfinite


class IkNode(NodeBase, Node):
    """Inverse kinematics of the tool set-point, one message in, one message out."""

    def __init__(self, node_name: str = 'ik_node', **kwargs) -> None:
        """Declare parameters, create the subscription, the publisher and diagnostics."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS, handlers={
            WRIST: self._wrist_changed, 'timeouts': self._timeouts_changed,
            DIAGNOSTICS: self._diagnostics_rate_changed})
        self.model_sync = ModelSync(self, self.params)  # the model set alike on its peers
        self._max_tilt = self.params.workspace.max_tilt
        self.published = 0
        self.input = InputMonitor(f'{diagnostic_prefix(self)}: tool_setpoint input', TOOL_SETPOINT,
                                  self.params.input_timeout)
        self.last_rejection: Optional[str] = None
        self._order = StampOrder(self.params.input_timeout)
        # The next step in this process (runtime/direct_link.py), handed each command, its
        # bytes and the clock it was taken at; None: none.
        self.downstream: Optional[Callable[[JointCommand, bytes, float], None]] = None
        self._pub = self.create_publisher(JointTrajectory, JOINT_COMMANDS, COMMAND_QOS)
        self._send = raw_sender(self._pub)
        self._sub = self.create_subscription(MultiDOFJointTrajectory, TOOL_SETPOINT,
                                             self.guarded(self.tool_setpoint_callback),
                                             COMMAND_QOS, raw=True)
        self.diagnostics = DiagnosticsPublisher(self, self.params.diagnostics_rate,
                                                self._statuses, (TOOL_SETPOINT,))

    # What a parameter change rebuilds (Spec.rebuilds), one handler a group.

    def _wrist_changed(self) -> None:
        self._max_tilt = self.params.workspace.max_tilt

    def _timeouts_changed(self) -> None:
        self.input.timeout = self._order.timeout = self.params.input_timeout

    def _diagnostics_rate_changed(self) -> None:
        self.diagnostics.set_rate(self.params.diagnostics_rate)

    def tool_setpoint_callback(self, data: bytes) -> None:
        """Convert one serialized set-point; refuse a bad one and keep the last valid command."""
        self.take(setpoint_value(data), self.clock_seconds())

    def take(self, setpoint: Union[Setpoint, Refusal], now: float) -> None:
        """Step one set-point (or the refusal its reading gave) and send its joint command.

        now [s]: the node clock. What the direct chain (runtime/direct_link.py) hands on.
        """
        out = setpoint if type(setpoint) is Refusal else self.step(setpoint, now)
        if type(out) is Refusal:
            self._refuse(out, getattr(setpoint, 'stamp', NO_STAMP))
            return
        data = joint_command_data(out)
        self._send(data)
        self.published += 1
        if self.downstream is not None:
            self.downstream(out, data, now)

    def step(self, setpoint: Setpoint, now: float) -> Union[JointCommand, Refusal]:
        """Return the joint command of a set-point at now [s] (node clock), or why not."""
        v = setpoint.v
        reason = check_direction_point(v, self._max_tilt)
        if reason is not None:
            return reason
        reason = self._order.check(setpoint.stamp, now)
        if reason is not None:
            return reason
        q, qd, qdd = ik_point(v, setpoint.vd, setpoint.vdd)
        # Finite set-points can still overflow (w = 1e308): nothing non-finite goes out.
        if not all(map(_isfinite, q + qd + qdd)):
            return Refusal(f'joint motion of the set-point is not finite (q {q}, qd {qd}, '
                           f'qdd {qdd})', NON_FINITE)
        self._order.take(now)
        # Alive only once validated: a flood of bad messages must not hide a stale stream.
        self.input.received(now)
        return JointCommand(setpoint.stamp, q, qd, qdd)

    def _refuse(self, reason: str, stamp: Stamp) -> None:
        what = f'tool_setpoint {stamp[0]}.{stamp[1]:09d}'
        self.last_rejection = f'{what} refused: {reason}'
        self.refuse(self.input, what, reason)

    def _statuses(self, now: float) -> Sequence[Status]:
        return [self.input.report(now), self.fault_report()]


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run ik_node as its own process."""
    return run_main(lambda: [IkNode()], args, [NODE_SPECS], __doc__.split('\n\n')[0])


if __name__ == '__main__':
    raise SystemExit(main())
