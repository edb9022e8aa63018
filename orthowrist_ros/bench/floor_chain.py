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


ROLES = ('ik', 'dynamics', 'motor', 'source')  # the relays in chain order, then the source


def build_floor_chain(context, rate_hz: float, roles=ROLES) -> List:
    """Build the source and three relays on `context` (topics as the pipeline's).

    roles: which of them (ROLES), for a process that runs one of the chain's steps.
    """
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

    makers = {
        'ik': lambda: FloorRelay('floor_ik', TOOL_SETPOINT, MultiDOFJointTrajectory,
                                 JOINT_COMMANDS, JointTrajectory, JOINT_COMMAND_LAYOUT),
        'dynamics': lambda: FloorRelay('floor_dynamics', JOINT_COMMANDS, JointTrajectory,
                                       TORQUE_COMMANDS, JointState, TORQUE_COMMAND_LAYOUT),
        'motor': lambda: FloorRelay('floor_motor', TORQUE_COMMANDS, JointState, JOINT_STATES,
                                    JointState, JOINT_STATE_LAYOUT),
        'source': FloorSource}
    return [makers[role]() for role in roles]


def main(argv=None) -> int:
    """Run one step of the floor chain as a process: `python -m ...floor_chain ROLE RATE`.

    Spins on the executor $ORTHOWRIST_EXECUTOR names (as the node executables) until
    SIGINT or SIGTERM; the bench's multi-process floor starts one per role.
    """
    import os
    import signal
    import sys

    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from ..runtime.spin import make_executor

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2 or args[0] not in ROLES:
        print(f'usage: python -m orthowrist_ros.bench.floor_chain {{{",".join(ROLES)}}} RATE',
              file=sys.stderr)
        return 2
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        nodes = build_floor_chain(context, float(args[1]), (args[0],))
        executor = make_executor(context, os.environ.get('ORTHOWRIST_EXECUTOR', 'events'))
        for node in nodes:
            executor.add_node(node)
        while not stop:
            executor.spin_once(timeout_sec=0.05)
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
