"""The chain's steps called in turn in one process (runtime/direct_link.py) against topics.

A feeder node stands in for trajectory_node: it publishes a reference bag's recorded
set-point bytes on tool_setpoint and, chained, hands each to ik_node's callback as
trajectory_node does. Direct and topic modes must regenerate the same torque_commands and
joint_states, bit for bit; refusals stop the chain for that message alone and are counted once;
a publisher outside the chain is still heard, once per message; and the bringup suite in
direct mode still records every topic, one message per set-point on each.
"""

import itertools
import os
import struct
from pathlib import Path
from typing import Dict, List

import pytest
from helpers import ROOT
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BAG = ROOT / 'bags' / 'reference_traj2_r015_g45.mcap'
_RUNS = itertools.count()
BURST = 20  # set-points sent between two spins (well inside the 100-deep queues)


def _stamp(data: bytes) -> int:
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def _setpoints(n: int) -> List[bytes]:
    """The bag's first n set-points, their stamps moved to start 5 s from now.

    The drive refuses commands stamped outside a window of its clock (max_command_lead and
    max_command_age, widened to 10 s by _Chain): the bag's own stamps are days old.
    """
    import time

    from orthowrist_ros.bag.reader import BagReader

    out = [m.data for m in BagReader(BAG).messages()
           if m.channel.topic.lstrip('/') == 'tool_setpoint']
    assert len(out) >= n
    shift = time.time_ns() + 5_000_000_000 - _stamp(out[0])
    moved = []
    for data in out[:n]:
        sec, nanosec = divmod(_stamp(data) + shift, 1_000_000_000)
        moved.append(data[:4] + struct.pack('<iI', sec, nanosec) + data[12:])
    return moved


class _Chain:
    """ik_node, dynamics_node, motor_node, a feeder and a collector in their own namespace."""

    def __init__(self, context, direct: bool) -> None:
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from orthowrist_ros.runtime.direct_link import chain_direct
        from orthowrist_ros.nodes.dynamics_node import DynamicsNode
        from orthowrist_ros.nodes.ik_node import IkNode
        from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
        from orthowrist_ros.nodes.motor_node import MotorNode

        # Own namespace: another test run on the machine may share the domain.
        self.ns = f'/chain_{os.getpid()}_{next(_RUNS)}'
        iso = {'context': context, 'namespace': self.ns,
               'cli_args': ['--ros-args', '-r', f'/diagnostics:={self.ns}/diagnostics']}
        self.ik = IkNode(**iso)
        self.dynamics = DynamicsNode(**iso)
        # A machine stalled for 50 ms must not stop one run's drives and not the other's.
        self.motor = MotorNode(**iso, parameter_overrides=[
            Parameter('command_timeout', value=10.0), Parameter('max_command_lead', value=10.0),
            Parameter('max_command_age', value=10.0)])
        self.motor.trigger_configure()
        self.motor.trigger_activate()
        self.feeder = Node('feeder', **iso)
        self.feeder.downstream = None
        self._pub = self.feeder.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint',
                                                 COMMAND_QOS)
        self.sink = Node('sink', **iso)
        self.torques: Dict[int, bytes] = {}
        self.states: Dict[int, bytes] = {}
        deep = 10000
        self.sink.create_subscription(JointState, 'torque_commands',
                                      lambda d: self.torques.__setitem__(_stamp(d), d), deep,
                                      raw=True)
        self.sink.create_subscription(JointState, 'joint_states',
                                      lambda d: self.states.__setitem__(_stamp(d), d), deep,
                                      raw=True)
        self.links = (chain_direct(self.feeder, self.ik, self.dynamics, self.motor)
                      if direct else [])
        self.nodes = [self.ik, self.dynamics, self.motor, self.feeder, self.sink]
        self.executor = make_executor(context)
        for node in self.nodes:
            self.executor.add_node(node)

    def send(self, data: bytes) -> None:
        """Publish one set-point and, chained, hand it on: what trajectory_node does."""
        self._pub.publish(data)
        if self.feeder.downstream is not None:
            from orthowrist_ros.wire.codec import setpoint_value
            self.feeder.downstream(setpoint_value(data), data)

    def feed(self, spin, setpoints: List[bytes]) -> None:
        """Send in bursts; after each, spin until the sink has the burst's answers."""
        # The motor holding on its own ticks first, as in any run (the first command's
        # joint_states carry the holding torque).
        assert spin(self.executor, lambda: self.sink.count_publishers('joint_states') == 1
                    and self.ik.count_publishers('tool_setpoint') >= 1
                    and len(self.states) >= 2, 10.0)
        for i in range(0, len(setpoints), BURST):
            burst = setpoints[i:i + BURST]
            for data in burst:
                self.send(data)
            stamps = [_stamp(d) for d in burst]
            assert spin(self.executor, lambda: all(
                s in self.torques and s in self.states for s in stamps), 10.0)

    def destroy(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()


def _values(chain: _Chain, stamps) -> Dict[int, tuple]:
    from orthowrist_ros.wire.codec import read_joint_state_data, read_torque_command_data

    out = {}
    for s in stamps:
        reason, _, tau = read_torque_command_data(chain.torques[s])
        assert reason is None
        reason, _, pos, vel, eff = read_joint_state_data(chain.states[s])
        assert reason is None
        out[s] = (tuple(tau), tuple(pos), tuple(vel), tuple(eff))
    return out


def test_direct_and_topic_modes_give_the_same_commands_and_states(ros_context, spin):
    setpoints = _setpoints(1500)
    stamps = [_stamp(d) for d in setpoints]
    results = {}
    for direct in (False, True):
        chain = _Chain(ros_context, direct)
        try:
            chain.feed(spin, setpoints)
            results[direct] = _values(chain, stamps)
            assert chain.dynamics.published == chain.motor.received == len(setpoints)
            # Each set-point is one timed cycle of ik_node and dynamics_node, whether it came
            # over the topic or was handed on (the `take` the link guards); the motor's own
            # ticks while it held come on top.
            total = {node: int({kv.key: kv.value for kv in node.timing_report().values}[
                'cycles_total']) for node in (chain.ik, chain.dynamics, chain.motor)}
            assert total[chain.ik] == total[chain.dynamics] == len(setpoints), total
            assert total[chain.motor] > len(setpoints)
            if direct:
                # Nothing outside the chain publishes set-points: no subscription, no copy.
                assert [hop.counts()['subscribed'] for hop in chain.links] == [False] * 3
                assert all(hop.handed == len(setpoints) for hop in chain.links)
        finally:
            chain.destroy()
    assert results[True] == results[False]  # exact, every value of every message
    moving = [v for v in results[True].values() if abs(v[1][0]) > 0.1]
    assert len(moving) > 500  # the bag's Traj II, not a resting wrist


@pytest.mark.parametrize('direct', [False, True])
def test_a_refused_setpoint_stops_the_chain_for_that_message_and_counts_once(
        ros_context, domain_id, spin, direct):
    import rclpy
    from rclpy.context import Context
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from orthowrist_ros.runtime.spin import COMMAND_QOS

    setpoints = _setpoints(200)
    chain = _Chain(ros_context, direct)
    # A publisher outside the chain (another participant): chained, ik_node subscribes, so
    # this process's copies of the set-points reach it too and must not be taken again.
    other = Context()
    rclpy.init(context=other, domain_id=domain_id)
    outsider = rclpy.create_node('outsider', namespace=chain.ns, context=other)
    outsider.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint', COMMAND_QOS)
    try:
        if direct:
            assert spin(chain.executor, lambda: chain.links[0].subscribed, 10.0)
        chain.feed(spin, setpoints[:100])
        # The 50th set-point again: out of order now, refused by ik_node.
        chain.send(setpoints[49])
        chain.feed(spin, setpoints[100:])
        spin(chain.executor, lambda: False, 0.3)  # any late copy would arrive meanwhile
        assert chain.ik.input.rejected == 1, chain.ik.input.rejected_by
        assert chain.ik.input.rejected_by == {'out_of_order': 1}
        assert chain.ik.published == chain.dynamics.published == 200
        assert chain.motor.received == 200 and len(chain.torques) == 200
        assert chain.dynamics.commands.rejected == chain.motor.input.rejected == 0
        if direct:
            hop = chain.links[0]
            assert hop.handed == 201 and hop.from_topic == 0
            assert hop.echoes + hop.never_arrived == 201
    finally:
        outsider.destroy_node()
        rclpy.shutdown(context=other)
        chain.destroy()


def test_an_outside_setpoint_is_taken_once(ros_context, domain_id, spin):
    import rclpy
    from rclpy.context import Context
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from orthowrist_ros.runtime.spin import COMMAND_QOS

    setpoints = _setpoints(150)
    chain = _Chain(ros_context, direct=True)
    other = Context()
    rclpy.init(context=other, domain_id=domain_id)
    outsider = rclpy.create_node('outsider', namespace=chain.ns, context=other)
    pub = outsider.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint', COMMAND_QOS)
    hop = chain.links[0]
    try:
        assert spin(chain.executor, lambda: hop.subscribed, 10.0)
        assert spin(chain.executor, lambda: pub.get_subscription_count() >= 1, 10.0)
        for i in range(0, len(setpoints), BURST):
            burst = setpoints[i:i + BURST]
            for data in burst:
                pub.publish(data)
            stamps = [_stamp(d) for d in burst]
            assert spin(chain.executor, lambda: all(s in chain.torques for s in stamps), 10.0)
        spin(chain.executor, lambda: False, 0.3)
        assert hop.from_topic == len(setpoints) and hop.handed == 0
        assert chain.ik.published == chain.dynamics.published == len(setpoints)
        assert chain.motor.received == len(setpoints) == len(chain.torques)
        # ik_node's output went on directly: dynamics_node heard no copy of it.
        assert not chain.links[1].subscribed and chain.links[1].handed == len(setpoints)
        assert chain.ik.input.rejected == 0
        # The outsider gone, the subscription goes too (checked every WATCH_PERIOD).
        outsider.destroy_node()
        outsider = None
        assert spin(chain.executor, lambda: not hop.subscribed, 10.0)
        assert not any(s.topic_name.endswith('/tool_setpoint')
                       for s in chain.ik.subscriptions)
    finally:
        if outsider is not None:
            outsider.destroy_node()
        rclpy.shutdown(context=other)
        chain.destroy()


def test_bringup_direct_mode_records_every_topic_once_per_setpoint(ros_context, spin,
                                                                   tmp_path):
    from orthowrist_ros.bag.reader import BagReader
    from orthowrist_ros.bringup.wrist_bringup import Suite
    from orthowrist_ros.runtime.spin import make_executor
    from orthowrist_ros.model.setpoint_stream import HOLDING

    overrides = {
        'trajectory_node': [Parameter('revolutions', value=0.3)],
        'recorder': [Parameter('output_dir', value=str(tmp_path)),
                     Parameter('discovery_period', value=0.05)],
    }
    chained = {'/tool_setpoint', '/joint_commands', '/torque_commands', '/joint_states'}
    suite = Suite(context=ros_context, overrides=overrides, record=True, chain='direct')
    assert suite.chain == 'direct' and len(suite.links) == 4
    feedback = suite.links[3]  # motor_node's states back to trajectory_node
    assert feedback.topic == '/joint_states' and feedback.consumer is suite.trajectory
    executor = make_executor(ros_context)
    try:
        for node in suite.nodes:
            executor.add_node(node)
        # The recorder subscribed to every topic first (it discovers them), then the start.
        assert spin(executor, lambda: chained <= {
            sub.topic_name for sub in suite.recorder.subscriptions}, 10.0)
        assert suite.trajectory.start()[0]
        assert spin(executor, lambda: suite.trajectory.state == HOLDING, 30.0)
        # No one else publishes joint_states: trajectory_node reads none from the topic; the
        # summary and visualization_node read the chain's topics through the links.
        assert not any(s.topic_name == '/joint_states' for s in suite.trajectory.subscriptions)
        for node in (suite.summary_node, suite.visualization):
            assert not chained & {s.topic_name for s in node.subscriptions}, node.get_name()
        # The start wait counts the set-points' readers: ik_node and the summary (and the
        # recorder's subscription); visualization_node reads joint_states only.
        assert suite.trajectory.chained_readers == 2
        assert suite.visualization._latest[0] == divmod(suite.motor._last_state_ns,
                                                        1_000_000_000)
        suite.trajectory._timer.cancel()
        spin(executor, lambda: False, 0.3)  # the recorder takes what is in flight
    finally:
        executor.shutdown(timeout_sec=1.0)
        report = suite.destroy()
    assert report is not None and report['received'] == report['written']
    counts: Dict[str, int] = {}
    stamps: Dict[str, set] = {}
    for m in BagReader(Path(report['path'])).messages():
        topic = m.channel.topic.lstrip('/')
        counts[topic] = counts.get(topic, 0) + 1
        if '/' + topic in chained:
            stamps.setdefault(topic, set()).add(_stamp(m.data))
    n = suite.trajectory.published
    assert n + suite.trajectory.skipped_ticks > 500  # a stall of a loaded host skips ticks
    assert counts['tool_setpoint'] == counts['joint_commands'] == counts['torque_commands'] == n
    assert suite.ik.published == suite.dynamics.published == suite.motor.received == n
    # The same stamps on all four; joint_states also has the motor's own ticks before the
    # first command (those from before the recorder subscribed are not in the bag).
    assert stamps['tool_setpoint'] == stamps['joint_commands'] == stamps['torque_commands']
    assert stamps['tool_setpoint'] <= stamps['joint_states']
    assert n < counts['joint_states'] <= suite.motor.published
    # Every state reached trajectory_node's reader handed on, none from the topic.
    assert n < feedback.handed <= suite.motor.published and feedback.from_topic == 0
    summary = suite.summary()
    assert summary['messages']['torque_commands'] == n
    assert summary['startup_latency_setpoint_to_torque_ms']['count'] > 0


def test_a_reconfigured_motor_stays_chained_without_its_own_subscription(ros_context, spin):
    setpoints = _setpoints(120)
    chain = _Chain(ros_context, direct=True)
    try:
        chain.feed(spin, setpoints[:60])
        motor = chain.motor
        motor.trigger_deactivate()
        motor.trigger_cleanup()
        motor.trigger_configure()  # subscribes to torque_commands again
        motor.trigger_activate()
        assert any(s.topic_name.endswith('/torque_commands') for s in motor.subscriptions)
        # The link's next look drops it: the chain hands the commands on, no copy is taken.
        assert spin(chain.executor, lambda: not any(
            s.topic_name.endswith('/torque_commands') for s in motor.subscriptions), 5.0)
        received = motor.received
        chain.feed(spin, setpoints[60:])
        assert motor.received - received == 60 and motor.input.rejected == 0
        assert chain.links[2].handed == 120 and chain.links[2].from_topic == 0
    finally:
        chain.destroy()


def test_a_remapped_hop_is_not_chained(ros_context):
    from rclpy.node import Node
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from orthowrist_ros.runtime.direct_link import chain_direct
    from orthowrist_ros.nodes.dynamics_node import DynamicsNode
    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.runtime.spin import COMMAND_QOS
    from orthowrist_ros.nodes.motor_node import MotorNode

    ns = f'/remap_{os.getpid()}_{next(_RUNS)}'
    iso = {'context': ros_context, 'namespace': ns}
    # ik_node takes its set-points from another topic than the source publishes on.
    ik = IkNode(**iso, cli_args=['--ros-args', '-r', 'tool_setpoint:=planned_setpoint'])
    dynamics, motor = DynamicsNode(**iso), MotorNode(**iso)
    motor.trigger_configure()
    source = Node('source', **iso)
    source.downstream = None
    source.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint', COMMAND_QOS)
    nodes = [ik, dynamics, motor, source]
    try:
        links = chain_direct(source, ik, dynamics, motor)
        assert [hop.topic for hop in links] == [f'{ns}/joint_commands', f'{ns}/torque_commands']
        assert source.downstream is None
        assert any(s.topic_name == f'{ns}/planned_setpoint' for s in ik.subscriptions)
    finally:
        for node in nodes:
            node.destroy_node()


def test_bringup_wires_the_drive_state_to_the_trajectory(ros_context, spin):
    # In one process too, a start while the motor cannot follow is refused, and a safe stop
    # mid-run pauses the path; the direct chain hands the commands on, drive_state is a topic.
    from orthowrist_ros.bringup.wrist_bringup import Suite
    from orthowrist_ros.runtime.spin import make_executor
    from orthowrist_ros.model.setpoint_stream import MOVING, PAUSED

    overrides = {'trajectory_node': [Parameter('revolutions', value=5.0)]}
    suite = Suite(context=ros_context, overrides=overrides, record=False, chain='direct',
                  visualization=False)
    executor = make_executor(ros_context)
    trajectory, motor = suite.trajectory, suite.motor
    try:
        for node in suite.nodes:
            executor.add_node(node)
        assert spin(executor, lambda: trajectory.drive_states, 5.0)
        assert trajectory.drive_refusal is None
        motor.trigger_deactivate()
        assert spin(executor, lambda: trajectory.drive_refusal is not None, 5.0)
        ok, message = trajectory.start()
        assert not ok and message == 'the drive cannot follow: /motor_node is inactive'
        motor.trigger_activate()
        assert spin(executor, lambda: trajectory.drive_refusal is None, 5.0)
        assert trajectory.start()[0]
        assert spin(executor, lambda: trajectory.plan_time > 0.6 and motor.mode == 'following',
                    10.0)
        motor.trip('a test fault')
        assert spin(executor, lambda: trajectory.state == PAUSED, 5.0)
        assert trajectory.state != MOVING and motor.mode == 'safe_stop'
    finally:
        executor.shutdown(timeout_sec=1.0)
        suite.destroy()


def test_a_chained_step_takes_the_cycle_time_only_while_the_clocks_agree(ros_context):
    # The producer's time is the consumer's while both read one source; a use_sim_time
    # switch of either is seen at once (a clock-change jump callback), not at the next watch.
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory

    from orthowrist_ros.interface import JOINT_COMMANDS
    from orthowrist_ros.runtime.direct_link import DirectLink
    from orthowrist_ros.runtime.node_base import NodeBase
    from orthowrist_ros.runtime.spin import COMMAND_QOS

    class Step(NodeBase, Node):
        downstream = None

    ns = f'/clocks_{os.getpid()}_{next(_RUNS)}'
    producer = Step('producer', namespace=ns, context=ros_context)
    producer.create_publisher(JointTrajectory, JOINT_COMMANDS, COMMAND_QOS)
    consumer = Step('consumer', namespace=ns, context=ros_context)
    taken = []

    def callback(data):
        pass

    consumer.create_subscription(JointTrajectory, JOINT_COMMANDS, callback, COMMAND_QOS,
                                 raw=True)
    link = DirectLink(producer, consumer, JOINT_COMMANDS, callback,
                      lambda value, now: taken.append(now))
    try:
        link.send('value', b'x', 123.0)
        assert taken == [123.0]
        assert consumer.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
        link.send('value', b'x', 124.0)
        assert taken[-1] == 0.0  # the consumer's sim clock, no /clock yet
        assert producer.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
        link.send('value', b'x', 125.0)
        assert taken[-1] == 125.0
        link.send('value', b'x')  # no time from the producer: the consumer's own
        assert taken[-1] == 0.0
    finally:
        link.close()
        producer.destroy_node()
        consumer.destroy_node()


def test_an_observer_that_raises_is_counted_and_the_chain_goes_on(ros_context, spin):
    # A reader that only looks gets the bytes inside the producer's step (DirectLink.observe):
    # its exception must not end that step, the rest of the cycle or the next message.
    from trajectory_msgs.msg import JointTrajectory
    from rclpy.node import Node

    from orthowrist_ros.runtime.direct_link import unchain
    from orthowrist_ros.runtime.spin import COMMAND_QOS

    chain = _Chain(ros_context, direct=True)
    looker = Node('looker', context=ros_context, namespace=chain.ns)
    seen = []

    def joint_commands_callback(data):
        seen.append(data)
        raise RuntimeError('a looker that breaks')
    looker.create_subscription(JointTrajectory, 'joint_commands', joint_commands_callback,
                               COMMAND_QOS, raw=True)
    hop = chain.links[1]
    try:
        assert hop.topic == f'{chain.ns}/joint_commands' and hop.observe(looker)
        assert not any(s.topic_name == hop.topic for s in looker.subscriptions)
        setpoints = _setpoints(20)
        chain.feed(spin, setpoints)  # every set-point answered by the motor
        assert len(seen) == 20 and hop.observer_faults == 20
        assert hop.counts()['observer_faults'] == 20
        unchain(chain.links)
        assert any(s.topic_name == hop.topic for s in looker.subscriptions)
    finally:
        looker.destroy_node()
        chain.destroy()
