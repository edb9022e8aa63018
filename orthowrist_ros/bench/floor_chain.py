"""The transport floor under the pipeline: a bare 3-hop rclpy chain doing no work.

`build_floor_chain(context, rate_hz)` makes four nodes in this process: a source whose timer
publishes `tool_setpoint` bytes of the suite's size (messages.SETPOINT_LAYOUT) on the same
absolute tick grid as trajectory_node (up to 5 ticks due per callback, oldest first), and
three relays that take the previous topic raw and publish the next one (`joint_commands`,
`torque_commands`, `joint_states`, each of the suite's size) with the same stamp, reading
nothing else and computing nothing. The bench's probe measures it exactly as it measures the
pipeline, on the same executor, so the ratio of the two in one run is what the pipeline costs
above what rclpy and DDS cost on this machine at that moment.
"""

from typing import List

from ..model.ticks import TickGrid
from ..nodes.trajectory_node import MAX_CATCH_UP


def build_floor_chain(context, rate_hz: float) -> List:
    """Build the source and three relays on `context` (topics as the pipeline's)."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

    from ..bag.schema import header_stamp_ns
    from ..wire.codec import (
        JOINT_COMMAND_LAYOUT, JOINT_STATE_LAYOUT, SETPOINT_LAYOUT, TORQUE_COMMAND_LAYOUT)
    from ..interface import JOINT_COMMANDS, JOINT_STATES, TOOL_SETPOINT, TORQUE_COMMANDS
    from ..runtime.spin import COMMAND_QOS

    # Variable fields after the stamp of each layout (as codec.*_bytes pack them).
    arity = {id(SETPOINT_LAYOUT): 21, id(JOINT_COMMAND_LAYOUT): 14,
             id(TORQUE_COMMAND_LAYOUT): 6, id(JOINT_STATE_LAYOUT): 12}

    def zeros(layout, sec, nanosec):
        return layout.pack(sec, nanosec, *([0] * arity[id(layout)]))

    class FloorSource(Node):
        """Publishes set-point-sized bytes stamped on the absolute tick grid."""

        def __init__(self) -> None:
            super().__init__('floor_source', context=context)
            self._pub = self.create_publisher(MultiDOFJointTrajectory, TOOL_SETPOINT,
                                              COMMAND_QOS)
            start = self.get_clock().now().nanoseconds
            self._timer = self.create_timer(1.0 / rate_hz, self.timer_callback)
            # trajectory_node's grid and catch-up, without its backlog skip.
            self._grid = TickGrid(self._timer.timer_period_ns, 10 ** 18, MAX_CATCH_UP)
            self._grid.start(start)

        def timer_callback(self) -> None:
            for tick in self._grid.due(self.get_clock().now().nanoseconds):
                self._pub.publish(zeros(SETPOINT_LAYOUT, *divmod(tick, 1_000_000_000)))

    class FloorRelay(Node):
        """Takes one topic raw, publishes the next with the same stamp, nothing else."""

        def __init__(self, name, source, source_type, target, target_type, layout) -> None:
            super().__init__(name, context=context)
            self._pub = self.create_publisher(target_type, target, COMMAND_QOS)
            self._layout = layout
            self._zeros = (0,) * arity[id(layout)]
            self.create_subscription(source_type, source, self.relay_callback, COMMAND_QOS,
                                     raw=True)

        def relay_callback(self, data: bytes) -> None:
            sec, nanosec = divmod(header_stamp_ns(data), 1_000_000_000)
            self._pub.publish(self._layout.pack(sec, nanosec, *self._zeros))

    return [FloorRelay('floor_ik', TOOL_SETPOINT, MultiDOFJointTrajectory, JOINT_COMMANDS,
                       JointTrajectory, JOINT_COMMAND_LAYOUT),
            FloorRelay('floor_dynamics', JOINT_COMMANDS, JointTrajectory, TORQUE_COMMANDS,
                       JointState, TORQUE_COMMAND_LAYOUT),
            FloorRelay('floor_motor', TORQUE_COMMANDS, JointState, JOINT_STATES, JointState,
                       JOINT_STATE_LAYOUT),
            FloorSource()]
