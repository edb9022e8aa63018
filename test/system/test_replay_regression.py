"""Replay regression: a reference bag's set-points through ik_node and dynamics_node again.

The player publishes only the recorded `tool_setpoint` stream (and, for the machining bag,
`tool_wrench`) of bags/reference_*.mcap into an ik_node and a dynamics_node with the
parameters the bags were made with (bags/reference_wrist.yaml). Joint commands and
feed-forward torques are deterministic functions of the set-point, the wrench and the
parameters, so the regenerated `joint_commands` and `torque_commands` equal the recorded ones,
matched by header stamp. If an intended change of the IK or the dynamics moves them, record
the bags again (`make reference-bags`, bags/README.md).
"""

import itertools
import os
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest
from helpers import ROOT

pytestmark = [pytest.mark.ros, pytest.mark.slow]

BAGS = ROOT / 'bags'
PARAMS = BAGS / 'reference_wrist.yaml'
TOLERANCE = 1e-9
# Machining bag: the recorded torques include the wrench once it reached dynamics_node;
# compare the set-points from this long after the first recorded wrench.
WRENCH_SETTLE_NS = 100_000_000
_RUNS = itertools.count()


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _commands(msg) -> Tuple[float, ...]:
    p = msg.points[0]
    return tuple(p.positions) + tuple(p.velocities) + tuple(p.accelerations)


def _torques(msg) -> Tuple[float, ...]:
    return tuple(msg.position) + tuple(msg.velocity) + tuple(msg.effort)


def recorded(bag: Path) -> Dict[str, Dict[int, Tuple[float, ...]]]:
    """The bag's joint_commands and torque_commands by stamp, the tool_wrench log times."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from orthowrist_ros.bag.reader import BagReader

    out: Dict[str, dict] = {'joint_commands': {}, 'torque_commands': {}, 'tool_wrench': {},
                            'tool_setpoint': {}}
    for m in BagReader(bag).messages():
        topic = m.channel.topic.lstrip('/')
        if topic == 'joint_commands':
            msg = deserialize_message(m.data, JointTrajectory)
            out[topic][_stamp(msg)] = _commands(msg)
        elif topic == 'torque_commands':
            msg = deserialize_message(m.data, JointState)
            out[topic][_stamp(msg)] = _torques(msg)
        elif topic in ('tool_wrench', 'tool_setpoint'):
            out[topic][m.log_time_ns] = ()
    return out


@pytest.fixture
def replay_context(domain_id):
    """Private context on the test's domain whose global arguments load the bag parameters."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(args=['replay', '--ros-args', '--params-file', str(PARAMS)], context=context,
               domain_id=domain_id)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def replay(context, spin, bag: Path, topics: List[str], rate: float = 1.0
           ) -> Tuple[Dict[int, tuple], Dict[int, tuple], dict]:
    """Play `topics` of `bag` into ik_node + dynamics_node; return what they published."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from orthowrist_ros.nodes.dynamics_node import DynamicsNode
    from orthowrist_ros.nodes.ik_node import IkNode
    from orthowrist_ros.runtime.spin import make_executor
    from orthowrist_ros.nodes.player_node import PlayerNode

    # Own namespace, /diagnostics remapped into it: other test runs on the machine may share
    # the ROS domain, and their set-points must not reach these nodes (nor ours theirs).
    ns = f'/replay_{os.getpid()}_{next(_RUNS)}'
    iso = {'context': context, 'namespace': ns,
           'cli_args': ['--ros-args', '-r', f'/diagnostics:={ns}/diagnostics']}
    ik = IkNode(**iso)
    dynamics = DynamicsNode(**iso)
    player = PlayerNode(**iso, parameter_overrides=[
        Parameter('bag', value=str(bag)), Parameter('topics', value=topics),
        Parameter('remap', value=[f'{t}:={t.lstrip("/")}' for t in topics]),
        Parameter('rate', value=rate), Parameter('start_paused', value=True)])
    sink = Node('sink', **iso)
    commands: Dict[int, tuple] = {}
    torques: Dict[int, tuple] = {}
    qos = QoSProfile(depth=100000, reliability=ReliabilityPolicy.RELIABLE)
    sink.create_subscription(JointTrajectory, 'joint_commands',
                             lambda m: commands.__setitem__(_stamp(m), _commands(m)), qos)
    sink.create_subscription(JointState, 'torque_commands',
                             lambda m: torques.__setitem__(_stamp(m), _torques(m)), qos)
    nodes = [ik, dynamics, player, sink]
    # EventsExecutor: a fraction of the per-callback cost of the SingleThreadedExecutor, so
    # the depth-10 queues do not overrun at 1 kHz on a loaded machine
    executor = make_executor(context, 'events')
    for node in nodes:
        executor.add_node(node)
    try:
        assert spin(executor, lambda: ik.count_publishers('tool_setpoint') == 1
                    and sink.count_publishers('torque_commands') == 1
                    and dynamics.count_publishers('tool_wrench') == (
                        1 if '/tool_wrench' in topics else 0), 10.0)
        player.resume()
        assert spin(executor, lambda: player.finished, 60.0), 'the bag did not play to its end'
        n = player.report()['published']['/tool_setpoint']
        spin(executor, lambda: len(torques) >= n, 5.0)
        report = player.report()
        report['ik_published'] = ik.published
        report['dynamics_published'] = dynamics.published
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
    return commands, torques, report


def _max_difference(regenerated: Dict[int, tuple], recorded: Dict[int, tuple],
                    stamps) -> float:
    a = np.array([regenerated[s] for s in stamps])
    b = np.array([recorded[s] for s in stamps])
    assert a.shape == b.shape and a.shape[0] == len(stamps)
    return float(np.abs(a - b).max())


@pytest.mark.parametrize('name, wrench', [('reference_traj2_r015_g45.mcap', False),
                                          ('reference_traj2_wrench.mcap', True)])
def test_replayed_setpoints_regenerate_the_recorded_commands(replay_context, spin, name,
                                                             wrench):
    bag = BAGS / name
    truth = recorded(bag)
    topics = ['/tool_setpoint'] + (['/tool_wrench'] if wrench else [])
    commands, torques, report = replay(replay_context, spin, bag, topics, rate=0.5)
    n_setpoints = len(truth['tool_setpoint'])
    assert report['published']['/tool_setpoint'] == n_setpoints
    assert report['damage'] == []
    # The depth-10 queues drop messages when a loaded machine stalls the executor for more
    # than 10 ms / rate; what arrives must be equal, and most of it must arrive.
    assert len(commands) >= 0.5 * n_setpoints and len(torques) >= 0.5 * n_setpoints
    common = sorted(set(commands) & set(truth['joint_commands']))
    assert len(common) >= 0.5 * len(truth['joint_commands'])
    d_commands = _max_difference(commands, truth['joint_commands'], common)
    common_t = sorted(set(torques) & set(truth['torque_commands']))
    if wrench:
        assert truth['tool_wrench'], 'the machining bag holds no tool_wrench'
        first = min(truth['tool_wrench']) + WRENCH_SETTLE_NS
        common_t = [s for s in common_t if s >= first]
    assert len(common_t) >= 0.45 * len(truth['torque_commands'])
    d_torques = _max_difference(torques, truth['torque_commands'], common_t)
    print(f'{name}: {len(common)} joint_commands, max |difference| {d_commands:.3g}; '
          f'{len(common_t)} torque_commands, max |difference| {d_torques:.3g}')
    assert d_commands <= TOLERANCE
    assert d_torques <= TOLERANCE
    if wrench:
        # The wrench matters: the torques differ from the ones without it.
        peak = max(abs(v[5]) for s, v in truth['torque_commands'].items() if s in common_t)
        assert peak > 2.0  # N m; without the load the feed-forward peak is 1.3 N m
