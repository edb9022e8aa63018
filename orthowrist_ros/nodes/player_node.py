"""player_node: replay a rosbag2 MCAP bag with its original timing and recorded QoS.

Messages are published as raw CDR bytes, each topic with the QoS recorded in its
offered_qos_profiles (history/depth that DDS discovery does not carry become keep_last
`queue_depth`). Optionally /clock (rosgraph_msgs/Clock) carries the bag time for nodes with
use_sim_time; the bag's own /clock is then not replayed. `~/pause` and `~/resume`
(std_srvs/srv/Trigger, as rosbag2's player names them) hold and continue the playback: a
player started with `start_paused` waits for `~/resume`; while paused /clock stands still, and
the rest of the bag plays on from where it paused, with its timing.
"""

import sys
import time
from typing import Any, Dict, List, Optional

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from orthowrist_ros.bag import qos as qos_yaml
from orthowrist_ros.bag.playback import parse_remaps, Playback
from orthowrist_ros.bag.reader import Channel
from orthowrist_ros.bag.schema import message_class
from orthowrist_ros.runtime.bag_qos import profile_to_rclpy
from orthowrist_ros.runtime.launch_args import NodeSpecs
from orthowrist_ros.runtime.spin import run_until_done
from orthowrist_ros.runtime.parameters import NodeParameters, Spec

CLOCK_TOPIC = '/clock'


def replay_qos(qos_profiles_yaml: str, queue_depth: int) -> QoSProfile:
    """Return QoS to republish with: the recorded profile(s); reliable/latched only if all were."""
    try:
        profiles = qos_yaml.parse_profiles(qos_profiles_yaml)
    except qos_yaml.QosFormatError:
        profiles = []
    if not profiles:
        return QoSProfile(depth=queue_depth)
    reliable = all(p['reliability'] != 'best_effort' for p in profiles)
    latched = all(p['durability'] == 'transient_local' for p in profiles)
    first = dict(profiles[0])
    first['reliability'] = 'reliable' if reliable else 'best_effort'
    first['durability'] = 'transient_local' if latched else 'volatile'
    if first['history'] not in ('keep_last', 'keep_all'):
        first['history'] = 'keep_last'
    if first['depth'] <= 0:
        first['depth'] = queue_depth
    if first['liveliness'] not in ('automatic', 'manual_by_topic'):
        first['liveliness'] = 'automatic'
    return profile_to_rclpy(first)


SPECS = (
    Spec('bag', '', 'path of the .mcap bag to play', read_only=True),
    Spec('rate', 1.0, 'playback speed factor (1 = recorded timing); at most 100: a 1 kHz bag '
         'at 100 kHz already takes the player a whole core', 0.001, 100.0, read_only=True),
    Spec('loop', False, 'start again after the last message', read_only=True),
    Spec('topics', [''], 'bag topics to play; empty = all but /parameter_events and '
         'model_parameters (played only when named)', read_only=True),
    Spec('remap', [''], "'bag_topic:=published_topic' entries", read_only=True),
    Spec('start_offset', 0.0, 'seconds of bag time skipped from the first message', 0.0, 1e9,
         read_only=True),
    Spec('clock_frequency', 0.0, 'Hz of /clock publishing (bag time); 0 = no /clock', 0.0,
         1000.0, read_only=True),
    Spec('queue_depth', 100, 'history depth (messages) when the bag does not say', 1, 100000,
         read_only=True),
    Spec('tick_period', 0.001, 'seconds between two checks for due messages', 0.0005, 1.0,
         read_only=True),
    Spec('start_paused', False, 'create every publisher, then wait for ~/resume before playing',
         read_only=True),
    Spec('start_delay', 0.0, 'seconds to wait (for subscribers to match) before playing', 0.0,
         3600.0, read_only=True),
)
# What `player_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('player', SPECS)


class PlayerNode(Node):
    """Node `player`: publishes the messages of `bag` as recorded."""

    def __init__(self, **kwargs: Any) -> None:
        """
        Declare the parameters and open the bag.

        :param kwargs: forwarded to rclpy.node.Node (context, namespace, parameter_overrides).
        :raises BagFormatError: not an MCAP bag (names the file). OSError: unreadable file.
        """
        super().__init__('player', **kwargs)
        self.params = p = NodeParameters(self, SPECS, shared=False)  # all read-only
        bag, rate, loop = p.bag, p.rate, p.loop
        topics, remap = p.topics, p.remap
        start_offset = p.start_offset
        self.clock_frequency = p.clock_frequency
        self.queue_depth = p.queue_depth
        tick = p.tick_period
        self.paused = p.start_paused
        self._paused_at: Optional[float] = None  # monotonic [s] a pause of the playing began
        delay = p.start_delay
        if not bag:
            raise ValueError('parameter bag (path of the .mcap to play) is empty')
        self.remaps = parse_remaps(remap)
        exclude = [CLOCK_TOPIC] if self.clock_frequency > 0 else []
        self.playback = Playback(bag, topics=[t for t in topics if t] or None, rate=rate,
                                 start_offset=start_offset, loop=loop, exclude=exclude)
        self._publishers_by_channel: Dict[int, Any] = {}
        self._reported = 0
        self._clock_pub = None
        if self.clock_frequency > 0:
            from rosgraph_msgs.msg import Clock
            self._clock_pub = self.create_publisher(
                Clock, CLOCK_TOPIC, QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                                               reliability=ReliabilityPolicy.RELIABLE,
                                               durability=DurabilityPolicy.VOLATILE))
            self.create_timer(1.0 / self.clock_frequency, self.publish_clock)
        self._start_at = time.monotonic() + delay
        self.prepare(all_channels=self.paused)
        self.get_logger().info(f'playing {bag} at rate {rate}')
        self.create_timer(tick, self.step)
        self.create_service(Trigger, '~/pause', self.pause_callback)
        self.create_service(Trigger, '~/resume', self.resume_callback)

    def pause(self) -> bool:
        """Hold the playback where it is; False when already paused."""
        if self.paused:
            return False
        self.paused = True
        self._paused_at = time.monotonic()
        return True

    def resume(self) -> bool:
        """Start playing (after start_paused) or go on after a pause; False when playing."""
        if not self.paused:
            return False
        if self._paused_at is not None:
            self.playback.delay(time.monotonic() - self._paused_at)
            self._paused_at = None
        self.paused = False
        return True

    def pause_callback(self, request: Trigger.Request, response: Trigger.Response
                       ) -> Trigger.Response:
        """Serve ~/pause."""
        response.success = self.pause()
        response.message = 'paused' if response.success else 'already paused'
        return response

    def resume_callback(self, request: Trigger.Request, response: Trigger.Response
                        ) -> Trigger.Response:
        """Serve ~/resume."""
        response.success = self.resume()
        response.message = 'playing' if response.success else 'not paused'
        return response

    @property
    def finished(self) -> bool:
        """Whether every message has been published (never, with loop)."""
        return self.playback.finished

    @property
    def damage(self) -> List[str]:
        """Damage found in the bag so far (file and byte offset)."""
        return [str(d) for d in self.playback.damage]

    def publisher_for(self, channel: Channel) -> Any:
        """Return the publisher of a bag channel (created on first use, remapped, recorded QoS)."""
        pub = self._publishers_by_channel.get(channel.id)
        if pub is None:
            name = self.remaps.get(channel.topic, channel.topic)
            qos = replay_qos(channel.qos_profiles_yaml, self.queue_depth)
            pub = self.create_publisher(message_class(channel.type_name), name, qos)
            self._publishers_by_channel[channel.id] = pub
        return pub

    def prepare(self, all_channels: bool = False) -> None:
        """Create publishers up front (so subscribers match early).

        They are created for the channels declared before the first message, or with
        `all_channels` for every channel of the bag.
        """
        for _ in self.playback.reader.messages():
            if not all_channels:
                break
        for channel in self.playback.reader.channels.values():
            if self.playback.plays(channel.topic):
                self.publisher_for(channel)

    def step(self) -> None:
        """Publish every message that is due now."""
        now = time.monotonic()
        if self.paused or now < self._start_at:
            return
        for msg in self.playback.due(now):
            self.publisher_for(msg.channel).publish(msg.data)
        if len(self.playback.damage) > self._reported:
            for item in self.playback.damage[self._reported:]:
                self.get_logger().error(f'bag damaged: {item}; playing the readable part')
            self._reported = len(self.playback.damage)

    def publish_clock(self) -> None:
        """Publish the current bag time on /clock."""
        now = self._paused_at if self._paused_at is not None else time.monotonic()
        stamp = self.playback.bag_time_ns(now)
        if self._clock_pub is None or stamp is None or self.finished:
            return
        from rosgraph_msgs.msg import Clock
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
        self._clock_pub.publish(msg)

    def report(self) -> dict:
        """Return {published: {topic: count}, loops, finished, damage}."""
        return {'published': dict(self.playback.published), 'loops': self.playback.loops,
                'finished': self.finished, 'damage': self.damage}


def main(args: Optional[List[str]] = None) -> int:
    """Play until the bag ends (or SIGINT / SIGTERM / SIGHUP); exit 1 if the bag is damaged."""
    from orthowrist_ros.bag.reader import BagFormatError

    def finish(node: PlayerNode) -> int:
        for item in node.damage:
            print(f'player_node: {item}', file=sys.stderr)
        return 1 if node.damage else 0
    return run_until_done('player_node', PlayerNode, [NODE_SPECS], __doc__.split('\n\n')[0],
                          args, lambda node: node.finished, finish,
                          fatal=(BagFormatError, OSError, ValueError), poll=0.01)


if __name__ == '__main__':
    sys.exit(main())
