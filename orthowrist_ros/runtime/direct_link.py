"""The 1 kHz chain's steps called in turn in one process, as ros2_control chains controllers.

Where trajectory_node, ik_node, dynamics_node and motor_node share a process (wrist_bringup,
the bench), `chain_direct` hands each step's typed output (interface.Setpoint, JointCommand,
TorqueCommand) straight to the next step's `take(value, now)`, and motor_node's measured state
(MeasuredState) back to trajectory_node's: the trajectory tick runs the IK, the dynamics and
the motor in that one callback, with no DDS take, no executor dispatch and no
unpacking between them. Each node still publishes every message on its topic (the recorder,
other processes and tools see them as before) and its step does the same checks, refusals,
stamps and diagnostics as when the message comes over the topic (its callback reads the bytes
into the typed value, or the refusal, and takes that).

The copy of each message that DDS delivers to a subscription in the same process must not be
taken a second time, and it is the copy that costs: a take and an executor dispatch per hop,
as much as the hop it replaces (docs/performance.md). rclpy 7.1 gives no way to stop the copy
at the middleware (no ignore-local-publications option, no publisher gid in the message
info, and the EventsExecutor runs no callback that takes a message info). So a
`DirectLink` keeps the consumer's subscription only while a publisher other than the chain's
own is on the topic (another process, a tool, a player): it checks the graph every
`WATCH_PERIOD` s on the consumer's clock, subscribes when one appears and unsubscribes when
the last one goes. While subscribed, it knows this process's copies by their content: it
keeps the bytes of what it handed on, in order, and drops the first message from the topic
equal to the oldest of them (the chain's publishers send exactly these bytes and DDS delivers
one writer's messages in order). A message from anyone else differs (another stamp, at least)
and is taken as over the topic. A copy that never arrives (the queue overran) is passed over
when a later one does; at most `COMMAND_DEPTH` copies are awaited. An outside publisher is
heard from the first check after it is discovered (up to WATCH_PERIOD plus discovery; the
messages it sends before that are not received, as for any late-joining volatile reader).

Readers in the process that only look (bringup's summary, visualization_node) are handed the
bytes by the link too (`observe`): their subscription, a DDS copy and a dispatch per message,
goes; they get what the consumer gets, in order.
"""

from collections import deque
from typing import Any, Callable, Deque, List, NamedTuple, Optional, Sequence

from rclpy.clock import ClockType, JumpThreshold

from ..interface import (
    COMMAND_DEPTH, JOINT_COMMANDS, JOINT_STATES, TOOL_SETPOINT, TORQUE_COMMANDS)
from .cycle_slack import CycleSlack
from .guard import guarded

Step = Callable[[bytes], None]  # a consumer's topic callback: the serialized message
Take = Callable[[Any, float], None]  # a consumer's take(value, now [s]): the typed value

CHAINS = ('direct', 'topics')
WATCH_PERIOD = 0.1  # [s] between two looks for a publisher outside the chain


class _Observer(NamedTuple):
    # A reader that only looks (DirectLink.observe): its subscription's spec, to make it again
    # at close, and its callback guarded (call).
    node: Any
    msg_type: Any
    qos: Any
    callback: Step
    call: Step


class DirectLink:
    """One hop of the chain in one process: producer bytes to the consumer's callback.

    producer: a node with a `downstream` hook (called with each value and its bytes) and one
    publisher on `topic`; consumer: the node with a subscription to `topic` whose callback
    `callback` is, and `take`, the step it calls with the value and its own clock [s]. The
    consumer's subscription then exists only while a publisher outside the chain does.
    """

    def __init__(self, producer, consumer, topic: str, callback: Step, take: Take,
                 depth: int = COMMAND_DEPTH, watch_period: float = WATCH_PERIOD) -> None:
        """Chain producer -> consumer (`topic` as named in the code, remapped or not).

        Look for outside publishers every watch_period [s]; await at most `depth` copies.
        """
        sub = _subscription(consumer, callback)
        self.topic = sub.topic_name  # resolved (namespace, remapping)
        self.consumer = consumer
        # The subscription's own callback: where the consumer guards it (guard.py), a step
        # handed on directly is guarded alike.
        self.callback = sub.callback
        guarded = getattr(consumer, 'guarded', None)
        self.take = guarded(take) if guarded is not None and sub.callback is not callback \
            else take
        self._clock_seconds = consumer.clock_seconds
        self._same_clock = _same_clock(producer, consumer)
        # A switch of use_sim_time on either node: look again at once.
        self._jump_handles = [node.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=None, on_clock_change=True),
            post_callback=self._clock_changed)
            for node in (producer, consumer) if hasattr(node, 'get_clock')]
        self.depth = depth
        self._spec = (sub.msg_type, sub.qos_profile, sub.raw)
        self._sent: Deque[bytes] = deque()
        self._subscribed = False
        self._sub = None  # the link's own subscription, while an outside publisher is on
        self.slack: Optional[CycleSlack] = None  # the chain's, once the whole cycle is direct
        self.handed = 0  # messages handed on directly
        self.echoes = 0  # their copies from the topic, dropped
        self.never_arrived = 0  # copies given up (a later one arrived, or too many awaited)
        self.from_topic = 0  # messages of other publishers, taken from the topic
        # Other readers of the topic in this process, handed the bytes instead (observe).
        self._observers: List[_Observer] = []
        self.observer_faults = 0  # exceptions an observer's callback raised (caught)
        self.producer = producer
        producer.downstream = self.send
        self._count_readers()
        self.watch()
        self._timer = consumer.create_timer(watch_period, self.watch_callback)

    @property
    def subscribed(self) -> bool:
        """Whether the consumer subscribes to the topic now (an outside publisher is on it)."""
        return self._subscribed

    def send(self, value: Any, data: bytes, now: Optional[float] = None) -> None:
        """Hand `value` (its bytes `data` just published on the topic) to the consumer now.

        now [s]: the producer's clock when it took its input; the consumer's step takes it as
        its own (one time for the cycle, as ros2_control gives every chained controller) while
        the two clocks read the same source, else reads its own.
        """
        if self._subscribed:
            sent = self._sent
            sent.append(data)
            if len(sent) > self.depth:
                sent.popleft()
                self.never_arrived += 1
        self.handed += 1
        self.take(value, now if now is not None and self._same_clock else self._clock_seconds())
        for observer in self._observers:
            observer.call(data)

    def observe(self, node) -> bool:
        """Hand `node`'s reader of the topic the bytes instead of its subscription's copy.

        A reader that only looks (bringup's summary, visualization_node): its callback gets
        every message the consumer gets, handed on or from another publisher, in order, after
        the consumer's step. Return whether `node` had a raw subscription to the topic.
        """
        subs = [sub for sub in node.subscriptions
                if sub.topic_name == self.topic and sub.raw]
        for sub in subs:
            # Guarded: it runs inside the producer's step now, whose work must go on.
            self._observers.append(_Observer(node, sub.msg_type, sub.qos_profile, sub.callback,
                                             guarded(sub.callback, self._observer_fault)))
            node.destroy_subscription(sub)
        self._count_readers()
        return bool(subs)

    def _observer_fault(self, reason: str) -> None:
        self.observer_faults += 1
        if self.observer_faults == 1:  # the first in words; the count in counts()
            self.consumer.get_logger().error(f'{self.topic} observer: {reason}')

    def _count_readers(self, chained: bool = True) -> None:
        # The producer's count of its readers in this process handed its messages without a
        # subscription (trajectory_node's start wait counts them with its subscriptions).
        if hasattr(self.producer, 'chained_readers'):
            self.producer.chained_readers = 1 + len(self._observers) if chained else 0

    def is_echo(self, data: bytes) -> bool:
        """Whether `data` from the topic is this process's copy of a message handed on."""
        sent = self._sent
        if not sent:
            return False
        if sent[0] == data:
            sent.popleft()
            self.echoes += 1
            return True
        if data not in sent:
            return False
        # Earlier copies did not arrive (a queue overran): this one did.
        while sent.popleft() != data:
            self.never_arrived += 1
        self.echoes += 1
        return True

    def topic_callback(self, data: bytes) -> None:
        """Take a message from the topic unless it is the copy of one handed on."""
        if self.is_echo(data):
            return
        self.from_topic += 1
        self.callback(data)
        for observer in self._observers:
            observer.call(data)

    def watch_callback(self) -> None:
        """Look for outside publishers now, or in the chain's slack.

        A graph query is slow once the caches are cold (orthowrist bench pipeline: chain_slack):
        the three links' timers, due together, would delay a tick.
        """
        if self.slack is not None:
            self.slack.submit(self.watch, self._watch_fault)
        else:
            self.watch()

    def _watch_fault(self, exc: Exception) -> None:
        on_fault = getattr(self.consumer, 'on_fault', None)
        if on_fault is not None:
            on_fault(f'{self.topic} link watch raised {type(exc).__name__}: {exc}')

    def _clock_changed(self, jump) -> None:
        self._same_clock = _same_clock(self.producer, self.consumer)

    def watch(self) -> None:
        """Subscribe while a publisher other than the producer is on the topic, else not."""
        consumer = self.consumer
        outside = consumer.count_publishers(self.topic) > 1
        for sub in [s for s in consumer.subscriptions if s.topic_name == self.topic]:
            # The consumer's own (it subscribes again after a lifecycle re-configure), and
            # the link's when no one outside publishes.
            if not outside or sub is not self._sub:
                consumer.destroy_subscription(sub)
        if not outside:
            self._sub = None
        elif self._sub is None:
            msg_type, qos, raw = self._spec
            self._sent.clear()  # copies of what was sent before it do not come
            self._sub = consumer.create_subscription(msg_type, self.topic, self.topic_callback,
                                                     qos, raw=raw)
        self._subscribed = outside

    def close(self) -> None:
        """Unchain: the producer no longer hands on; the consumer subscribes as before."""
        if self.slack is not None:
            self.slack.detach()
            self.slack = None
        if self.producer.downstream == self.send:
            self.producer.downstream = None
            self._count_readers(chained=False)
        for handle in self._jump_handles:
            handle.unregister()
        self._jump_handles = []
        self.consumer.destroy_timer(self._timer)
        for sub in [s for s in self.consumer.subscriptions if s.topic_name == self.topic]:
            self.consumer.destroy_subscription(sub)
        msg_type, qos, raw = self._spec
        self.consumer.create_subscription(msg_type, self.topic, self.callback, qos, raw=raw)
        for observer in self._observers:
            observer.node.create_subscription(observer.msg_type, self.topic, observer.callback,
                                              observer.qos, raw=True)
        self._observers = []
        self._sub = None
        self._subscribed = False
        self._sent.clear()

    def counts(self) -> dict:
        """Handed on, copies dropped, copies given up, taken from others, observer faults."""
        return {'handed': self.handed, 'echoes': self.echoes,
                'observer_faults': self.observer_faults,
                'never_arrived': self.never_arrived, 'from_topic': self.from_topic,
                'subscribed': self._subscribed}


def _same_clock(producer, consumer) -> bool:
    # Whether the two nodes' clocks read one source: both ROS time, both with sim time or both
    # without, and neither node's clock_ns replaced on the instance (a test's fake clock).
    clocks = []
    for node in (producer, consumer):
        if 'clock_ns' in vars(node) or not hasattr(node, 'get_clock'):
            return False
        clock = node.get_clock()
        if clock.clock_type != ClockType.ROS_TIME:
            return False
        clocks.append(clock.handle.get_ros_time_override_is_enabled())
    return clocks[0] == clocks[1]


def _subscription(node, callback: Step):
    # The consumer's subscription of the chained input: the one its callback serves (its topic
    # may be remapped).
    for sub in node.subscriptions:
        if sub.callback == callback or getattr(sub.callback, '__wrapped__', None) == callback:
            return sub
    raise ValueError(f'{node.get_name()} has no subscription with {callback.__name__} to chain')


def chain_direct(trajectory, ik, dynamics, motor) -> List[DirectLink]:
    """Chain the four steps in one process (motor_node configured: it subscribes then).

    A hop whose producer publishes on another topic than its consumer takes (a remapping)
    is not chained: those two talk over their topics as before.
    """
    hops = ((trajectory, ik, TOOL_SETPOINT, ik.tool_setpoint_callback, ik.take),
            (ik, dynamics, JOINT_COMMANDS, dynamics.joint_commands_callback, dynamics.take),
            (dynamics, motor, TORQUE_COMMANDS, motor.torque_commands_callback, motor.take))
    links = [DirectLink(*hop) for hop in hops if _same_topic(hop[0], hop[1], hop[3])]
    cycle = len(links) == len(hops)
    # The feedback: motor_node's states to trajectory_node's one reader of them (the action's
    # tolerances, the first plan's start), in the motor's step instead of a dispatch a cycle.
    if hasattr(trajectory, 'take_measured') and _same_topic(
            motor, trajectory, trajectory.joint_states_callback):
        links.append(DirectLink(motor, trajectory, JOINT_STATES,
                                trajectory.joint_states_callback, trajectory.take_measured))
    if cycle and hasattr(trajectory, 'after_tick'):
        # The whole cycle runs in the trajectory's tick: its end is the cycle's end (a
        # producer without the hook, a test's feeder, leaves the reports on their timers).
        slack = CycleSlack()
        slack.attach(trajectory, (trajectory, ik, dynamics, motor))
        for hop in links:
            hop.slack = slack
    return links


def _same_topic(producer, consumer, callback: Step) -> bool:
    taken = _subscription(consumer, callback).topic_name
    return any(pub.topic_name == taken for pub in producer.publishers)


def unchain(links: Sequence[DirectLink]) -> None:
    """Undo chain_direct: every step takes its input from its topic again."""
    for hop in links:
        hop.close()
