"""The 1 kHz chain's steps called in turn in one process, as ros2_control chains controllers.

Where trajectory_node, ik_node, dynamics_node and motor_node share a process (wrist_bringup,
the bench), `chain_direct` hands each step's output bytes straight to the next step's topic
callback: the trajectory tick runs the IK, the dynamics and the motor in that one callback,
with no DDS take and no executor dispatch between them. Each node still publishes every
message on its topic (the recorder, other processes and tools see them as before) and its
callback does the same checks, refusals, stamps and diagnostics as when the message comes
over the topic.

The copy of each message that DDS delivers to a subscription in the same process must not be
taken a second time, and it is the copy that costs: a take and an executor dispatch per hop,
as much as the hop it replaces (docs/performance.md). rclpy 7.1 gives no way to stop the copy
at the middleware (no ignore-local-publications option, no publisher gid in the message
info, and the EventsExecutor runs no callback that takes a message info). So a
`DirectLink` keeps the consumer's subscription only while a publisher other than the chain's
own is on the topic (another process, a tool, a player): it checks the graph every
`WATCH_PERIOD` s on the consumer's clock, subscribes when one appears and unsubscribes when
the last one goes. While subscribed, it knows this process's copies by their content: it
keeps the bytes it handed on, in order, and drops the first message from the topic equal to
the oldest of them (the chain's publishers send exactly these bytes and DDS delivers one
writer's messages in order). A message from anyone else differs (another stamp, at least)
and is taken as over the topic. A copy that never arrives (the queue overran) is passed over
when a later one does; at most `COMMAND_DEPTH` copies are awaited. An outside publisher is
heard from the first check after it is discovered (up to WATCH_PERIOD plus discovery; the
messages it sends before that are not received, as for any late-joining volatile reader).
"""

import gc
import time
from collections import deque
from typing import Callable, Deque, List, Optional, Sequence, Tuple

from ..interface import COMMAND_DEPTH, JOINT_COMMANDS, TOOL_SETPOINT, TORQUE_COMMANDS

Step = Callable[[bytes], None]

CHAINS = ('direct', 'topics')
WATCH_PERIOD = 0.1  # [s] between two looks for a publisher outside the chain


class DirectLink:
    """One hop of the chain in one process: producer bytes to the consumer's callback.

    producer: a node with a `downstream` hook and one publisher on `topic`; consumer: the
    node with a subscription to `topic` whose callback `callback` is. The consumer's
    subscription then exists only while a publisher outside the chain does (module doc).
    """

    def __init__(self, producer, consumer, topic: str, callback: Step,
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
        self.producer = producer
        producer.downstream = self.send
        self.watch()
        self._timer = consumer.create_timer(watch_period, self.watch_callback)

    @property
    def subscribed(self) -> bool:
        """Whether the consumer subscribes to the topic now (an outside publisher is on it)."""
        return self._subscribed

    def send(self, data: bytes) -> None:
        """Hand `data` (just published on the topic) to the consumer now."""
        if self._subscribed:
            sent = self._sent
            sent.append(data)
            if len(sent) > self.depth:
                sent.popleft()
                self.never_arrived += 1
        self.handed += 1
        self.callback(data)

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

    def watch_callback(self) -> None:
        """Look for outside publishers now, or in the chain's slack.

        A graph query costs ~0.2 ms once the caches are cold: the three links' timers, due
        together, would delay a tick.
        """
        if self.slack is not None:
            self.slack.submit(self.watch, self._watch_fault)
        else:
            self.watch()

    def _watch_fault(self, exc: Exception) -> None:
        on_fault = getattr(self.consumer, 'on_fault', None)
        if on_fault is not None:
            on_fault(f'{self.topic} link watch raised {type(exc).__name__}: {exc}')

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
        self.consumer.destroy_timer(self._timer)
        for sub in [s for s in self.consumer.subscriptions if s.topic_name == self.topic]:
            self.consumer.destroy_subscription(sub)
        msg_type, qos, raw = self._spec
        self.consumer.create_subscription(msg_type, self.topic, self.callback, qos, raw=raw)
        self._sub = None
        self._subscribed = False
        self._sent.clear()

    def counts(self) -> dict:
        """Handed on, copies dropped, copies given up, taken from other publishers."""
        return {'handed': self.handed, 'echoes': self.echoes,
                'never_arrived': self.never_arrived, 'from_topic': self.from_topic,
                'subscribed': self._subscribed}


GC_OVERDUE = 10  # a collection waits for a slot without a job up to this many thresholds
# The slacks that hold the cyclic collector now: one gc per process, so with two chains
# (two suites) off is theirs while any of them holds it, and every holder collects.
_GC_HOLDERS: List['CycleSlack'] = []
SLOT_PERIOD = 0.01  # [s] about: the slack's slots come every this many ticks' periods


class CycleSlack:
    """Work that can wait a few ms, run in the slack of the direct chain's period.

    What it takes off the 1 kHz path: a step's diagnostics publication (0.3 - 0.9 ms once the
    caches are cold), a link's graph watch (0.1 - 0.6 ms cold) and the cyclic collector's
    passes (0.1 - 1.6 ms young, 1.5 - 3.4 ms middle generation). On their own timers they fire
    at any phase of the tick grid, often just before or inside a cycle, which they delay.

    The slack runs them in *slots*: a timer of about SLOT_PERIOD, a whole number of the
    trajectory's tick periods, created right after a cycle that ended within the first half of
    its period, so that it fires at that phase of every tenth tick or so: after the cycle and
    after the executor has handed its messages to the process's own readers (a job run inside
    the tick would delay those). Each slot runs the oldest job waiting, or else a garbage
    collection that is due; an exception goes to the job's on_fault. A slot that comes more
    than half a tick after the last cycle ended runs nothing and has the slots set anew. The
    timers of the diagnostics publishers and of the links submit here while attached.

    The reports matter most when the chain stops (a hung source: every input goes STALE), so a
    job never waits for cycles that do not come: it runs at once when no cycle ended within
    `max_wait_ns` (clock_ns, steady), and a job submitted again while it still waits runs
    then. The queue holds at most one job per submitter. While attached the slack turns
    automatic collection off and collects, in slots without a job, the generation CPython
    would have (gc's own counts and thresholds); a chain that stops cycling gives collection
    back at the next job submitted, the next cycle takes it again, and detach gives it back.
    """

    def __init__(self, max_wait_ns: int = 50_000_000,
                 clock_ns: Callable[[], int] = time.monotonic_ns) -> None:
        """Start with no job; jobs wait for a slot while a cycle ended within max_wait_ns."""
        self._jobs: Deque[Tuple[Callable[[], None], Callable[[Exception], None]]] = deque()
        self.max_wait_ns = max_wait_ns
        self.clock_ns = clock_ns
        self._last_cycle_ns: Optional[int] = None
        self.run = 0  # jobs run in a slot
        self.run_at_once = 0  # jobs run when submitted: no cycle to wait for
        self.steps: List = []  # nodes whose diagnostics publish in the slots
        self.trajectory = None
        self.collections = [0, 0, 0]  # collections run in the slack, per generation
        self._gc_taken = False
        self._slot_timer = None
        self._tick_ns = 0  # the tick period the slot timer was made for [ns]
        self._rephase = False
        self.missed_slots = 0  # slots that came too long after a cycle, skipped
        self.slot_callback: Callable[[], None] = self.slot  # what the slot timers call (the
        # bench wraps it to account the slots' CPU; each new slot timer takes it)

    def submit(self, job: Callable[[], None], on_fault: Callable[[Exception], None]) -> None:
        """Run `job` in a coming slot, or now if the chain is not cycling."""
        for k, (queued, _) in enumerate(self._jobs):
            if queued == job:  # still waiting a whole period later: no slot comes
                del self._jobs[k]
                self._run_at_once(job, on_fault)
                return
        last = self._last_cycle_ns
        if last is None or self.clock_ns() - last > self.max_wait_ns:
            if self._gc_taken:
                gc.enable()  # no cycle to collect after: CPython's own collection again
            self._run_at_once(job, on_fault)
            return
        self._jobs.append((job, on_fault))

    def after_cycle(self) -> None:
        """Note that a cycle ended (trajectory_node.after_tick); start the slots if not yet."""
        self._last_cycle_ns = self.clock_ns()
        if self._gc_taken and gc.isenabled():
            gc.disable()
        traj = self.trajectory
        tick = getattr(traj, 'tick_period_ns', 0)
        if (tick != self._tick_ns or self._rephase) and hasattr(traj, 'create_timer'):
            # First cycle, a new tick rate, or slots that came at a bad phase: new slots at
            # this phase, if this cycle ended early in its period (a late one would put the
            # slots just before the next tick).
            stamp = traj.last_stamp_ns
            if tick > 0 and stamp is not None and traj.clock_ns() - stamp > tick // 2:
                return
            if self._slot_timer is not None:
                traj.destroy_timer(self._slot_timer)
            self._tick_ns, self._rephase = tick, False
            period = tick * max(1, round(SLOT_PERIOD * 1e9 / tick)) if tick > 0 else 1e7
            self._slot_timer = traj.create_timer(period * 1e-9, self.slot_callback)

    def slot(self) -> None:
        """Run the oldest job waiting, or collect garbage if due (right after a cycle only)."""
        last = self._last_cycle_ns
        if self._tick_ns > 0 and (last is None or self.clock_ns() - last > self._tick_ns // 2):
            # Not just after a cycle (the slot's phase drifted, the chain stalled): nothing
            # now; the next cycle that ends early sets the slots anew.
            self.missed_slots += 1
            self._rephase = True
            return
        ran = False
        if self._jobs:
            job, on_fault = self._jobs.popleft()
            self.run += 1
            self._call(job, on_fault)
            ran = True
        if self._gc_taken and not gc.isenabled():
            # After a job only when far overdue (jobs in every slot).
            self._collect_if_due(GC_OVERDUE if ran else 1)

    def _collect_if_due(self, factor: int) -> None:
        # CPython's choice (gcmodule.c, collect_generations) by gc's counts and thresholds:
        # the oldest generation whose count exceeds its threshold, once the youngest's does.
        t0, t1, t2 = self._thresholds
        c0, c1, c2 = gc.get_count()
        if t0 <= 0 or c0 <= factor * t0:
            return
        generation = 2 if (c1 > t1 and c2 > t2) else 1 if c1 > t1 else 0
        gc.collect(generation)
        self.collections[generation] += 1

    def _run_at_once(self, job, on_fault) -> None:
        self.run_at_once += 1
        self._call(job, on_fault)

    @staticmethod
    def _call(job, on_fault) -> None:
        try:
            job()
        except Exception as exc:  # a slot must not fail for a report
            on_fault(exc)

    def attach(self, trajectory, steps: Sequence) -> None:
        """Hear each cycle of `trajectory`'s tick; take the steps' diagnostics."""
        trajectory.after_tick = self.after_cycle
        self.trajectory = trajectory
        self.steps = list(steps)
        for node in self.steps:
            node.cycle_slack = self  # what their DiagnosticsPublisher reads (now or made later)
        # A process with collection off keeps it off (not ours to run), unless another slack
        # turned it off.
        if gc.isenabled() or _GC_HOLDERS:
            self._thresholds = gc.get_threshold()
            self._gc_taken = True
            _GC_HOLDERS.append(self)
            gc.disable()

    def serve(self, node) -> None:
        """Also run `node`'s slack-aware work in the slots (visualization_node's drawing)."""
        if node not in self.steps:
            self.steps.append(node)
        node.cycle_slack = self  # cleared by detach, as the steps'

    def detach(self) -> None:
        """Give each publisher its timer's publication and CPython its collection back."""
        if self._gc_taken:
            self._gc_taken = False
            _GC_HOLDERS.remove(self)
            if not _GC_HOLDERS:  # else another chain's slots collect
                gc.enable()
        if self._slot_timer is not None:
            self.trajectory.destroy_timer(self._slot_timer)
            self._slot_timer = None
        if self.trajectory is not None and self.trajectory.after_tick == self.after_cycle:
            self.trajectory.after_tick = None
        for node in self.steps:
            if getattr(node, 'cycle_slack', None) is self:
                node.cycle_slack = None
        self.steps = []
        while self._jobs:  # what waits runs now (not through slot(): it may skip at any phase)
            job, on_fault = self._jobs.popleft()
            self._run_at_once(job, on_fault)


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
    hops = ((trajectory, ik, TOOL_SETPOINT, ik.tool_setpoint_callback),
            (ik, dynamics, JOINT_COMMANDS, dynamics.joint_commands_callback),
            (dynamics, motor, TORQUE_COMMANDS, motor.torque_commands_callback))
    links = [DirectLink(*hop) for hop in hops if _same_topic(hop[0], hop[1], hop[3])]
    if len(links) == len(hops) and hasattr(trajectory, 'after_tick'):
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
