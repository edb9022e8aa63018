"""player_node: republishes a bag's raw messages with recorded QoS, remapping and /clock."""

from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from orthowrist_ros.bag import qos as qos_yaml
from orthowrist_ros.bag.writer import Rosbag2McapWriter

pytestmark = pytest.mark.ros
T0 = 1_700_000_000 * 10 ** 9


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    """20 JointStates (reliable) and 2 latched best-effort Strings over 0.2 s of bag time."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    path = tmp_path / 'play.mcap'
    reliable = qos_yaml.dump_profiles([qos_yaml.default_profile('reliable', 'volatile', 0)])
    latched = qos_yaml.dump_profiles([qos_yaml.default_profile('best_effort',
                                                               'transient_local', 1)])
    with Rosbag2McapWriter(path, chunk_size=1024) as writer:
        js = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState', reliable)
        text = writer.add_topic('/mode', 'std_msgs/msg/String', latched)
        for i in range(20):
            msg = JointState(name=['actuator_1'], position=[0.1 * i])
            msg.header.stamp.sec = i
            writer.write(js, serialize_message(msg), T0 + i * 10_000_000)
            if i % 10 == 0:
                writer.write(text, serialize_message(String(data=f'mode {i}')),
                             T0 + i * 10_000_000 + 1)
    return path


def test_replays_remapped_with_recorded_qos_and_clock(ros_context, bag, spin):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from orthowrist_ros.nodes.player_node import PlayerNode

    player = PlayerNode(context=ros_context, parameter_overrides=[
        Parameter('bag', value=str(bag)), Parameter('rate', value=2.0),
        Parameter('remap', value=['/joint_states:=replayed']),
        Parameter('clock_frequency', value=200.0), Parameter('start_paused', value=True)])
    sink = Node('sink', context=ros_context)
    states, modes, clocks = [], [], []
    sink.create_subscription(JointState, 'replayed', states.append, QoSProfile(depth=100))
    sink.create_subscription(String, 'mode', modes.append, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    sink.create_subscription(Clock, '/clock', clocks.append, 10)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(player)
    executor.add_node(sink)
    try:
        assert spin(executor, lambda: sink.count_publishers('/replayed') == 1
                    and sink.count_publishers('/mode') == 1
                    and sink.count_publishers('/clock') == 1, 10.0)
        infos = {name: sink.get_publishers_info_by_topic(name)[0]
                 for name in ('/replayed', '/mode')}
        player.resume()
        assert spin(executor, lambda: player.finished and len(states) == 20
                    and len(modes) == 2, 15.0)
        report = player.report()
    finally:
        executor.shutdown(timeout_sec=1.0)
        player.destroy_node()
        sink.destroy_node()
    assert [m.position[0] for m in states] == pytest.approx([0.1 * i for i in range(20)])
    assert [m.header.stamp.sec for m in states] == list(range(20))
    assert [m.data for m in modes] == ['mode 0', 'mode 10']
    assert report == {'published': {'/joint_states': 20, '/mode': 2}, 'loops': 0,
                      'finished': True, 'damage': []}
    mode_qos = infos['/mode'].qos_profile
    assert mode_qos.reliability == ReliabilityPolicy.BEST_EFFORT
    assert mode_qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert infos['/replayed'].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    stamps = [c.clock.sec * 10 ** 9 + c.clock.nanosec for c in clocks]
    assert stamps and stamps == sorted(stamps)
    assert all(T0 <= s <= T0 + 200_000_000 for s in stamps)


def test_topic_selection_and_damaged_bag(ros_context, bag, tmp_path, spin):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from orthowrist_ros.bag.reader import BagReader
    from orthowrist_ros.nodes.player_node import PlayerNode

    cut = tmp_path / 'cut.mcap'
    data = bag.read_bytes()
    cut.write_bytes(data[:len(data) // 2])  # the tail, summary included, is gone
    readable = sum(1 for m in BagReader(cut).messages() if m.channel.topic == '/joint_states')
    assert 0 < readable < 20
    player = PlayerNode(context=ros_context, parameter_overrides=[
        Parameter('bag', value=str(cut)), Parameter('rate', value=5.0),
        Parameter('topics', value=['/joint_states']), Parameter('start_paused', value=True)])
    sink = Node('sink', context=ros_context)
    states = []
    sink.create_subscription(JointState, '/joint_states', states.append, 100)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(player)
    executor.add_node(sink)
    try:
        assert spin(executor, lambda: sink.count_publishers('/joint_states') == 1, 10.0)
        assert sink.count_publishers('/mode') == 0
        player.resume()
        assert spin(executor, lambda: player.finished and len(states) == readable, 15.0)
        report = player.report()
    finally:
        executor.shutdown(timeout_sec=1.0)
        player.destroy_node()
        sink.destroy_node()
    assert report['published'] == {'/joint_states': readable}
    assert report['damage'] and str(cut) in report['damage'][0]
    assert 'at byte' in report['damage'][0]


def test_resume_and_pause_services(ros_context, bag, spin):
    # start_paused waits for ~/resume; ~/pause holds the playback and /clock; resumed, the
    # rest plays on, every message once.
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from orthowrist_ros.nodes.player_node import PlayerNode

    player = PlayerNode(context=ros_context, parameter_overrides=[
        Parameter('bag', value=str(bag)), Parameter('rate', value=0.25),
        Parameter('topics', value=['/joint_states']), Parameter('clock_frequency', value=100.0),
        Parameter('start_paused', value=True)])
    sink = Node('sink', context=ros_context)
    states, clocks = [], []
    sink.create_subscription(JointState, '/joint_states', states.append, 100)
    sink.create_subscription(Clock, '/clock', clocks.append, 100)
    clients = {name: sink.create_client(Trigger, f'/player/{name}')
               for name in ('pause', 'resume')}
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(player)
    executor.add_node(sink)

    def call(name):
        future = clients[name].call_async(Trigger.Request())
        assert spin(executor, future.done, 10.0)
        return future.result()
    try:
        assert spin(executor, lambda: all(c.service_is_ready() for c in clients.values())
                    and sink.count_publishers('/joint_states') == 1, 10.0)
        spin(executor, lambda: False, 0.2)
        assert states == [] and player.paused
        assert (call('pause').success, call('pause').message) == (False, 'already paused')
        answer = call('resume')
        assert (answer.success, answer.message) == (True, 'playing')
        assert spin(executor, lambda: len(states) >= 3, 10.0)
        assert call('pause').success
        spin(executor, lambda: False, 0.05)  # what was sent before the pause arrives
        held, ticks = len(states), len(clocks)
        assert spin(executor, lambda: len(clocks) >= ticks + 10, 10.0)  # 0.1 s of /clock
        assert len(states) == held < 20
        standing = {c.clock.sec * 10 ** 9 + c.clock.nanosec for c in clocks[ticks:]}
        assert len(standing) == 1  # the bag time stands while paused
        assert not call('pause').success
        assert call('resume').success and not call('resume').success
        assert spin(executor, lambda: player.finished and len(states) == 20, 15.0)
    finally:
        executor.shutdown(timeout_sec=1.0)
        player.destroy_node()
        sink.destroy_node()
    assert [m.header.stamp.sec for m in states] == list(range(20))
    stamps = [c.clock.sec * 10 ** 9 + c.clock.nanosec for c in clocks]
    assert stamps == sorted(stamps)  # a pause holds the clock; it never goes back
