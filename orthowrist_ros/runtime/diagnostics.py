"""Diagnostics shared by the nodes: limit monitors, input staleness, the /diagnostics array.

Statuses follow docs/interface.md: one per actuator and limit, named `<node>: actuator_N <limit>`,
with key-values `value`, `limit`, `margin` (limit - value, negative when exceeded) and counts.
Levels: WARN above the continuous rating or nominal speed, ERROR above peak torque or max
speed, STALE when an input stopped arriving. Monitors are updated on the hot path with plain
floats and latch the worst value until the next publication, so a one-sample spike between two
publications (1 Hz by default, `diagnostics_rate`) is not lost.

The statuses are plain `Status` objects (the fields of diagnostic_msgs/DiagnosticStatus) and
the array goes out as CDR bytes written here, not as an rclpy message: converting the typed
array was a third of a publication. Cold, between two ticks, a publication still costs a good
part of a period (docs/performance.md): in bringup's direct chain it runs in the chain's slack
(runtime/cycle_slack.CycleSlack).
"""

import struct
from collections import Counter
from typing import Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ..interface import DIAGNOSTICS as DIAGNOSTICS_TOPIC
from ..interface import ERROR, OK, STALE, WARN
from .fast_log import logger_of
from ..wire.cdr import CdrWriter, ENCAPSULATION


class KeyValue(NamedTuple):
    """One key-value of a status (diagnostic_msgs/KeyValue's fields)."""

    key: str
    value: str


class Status:
    """One diagnostic status: diagnostic_msgs/DiagnosticStatus's fields, plain Python.

    level: one byte (bytes([OK .. STALE])), as the message stores it; values: KeyValue list.
    """

    __slots__ = ('level', 'name', 'message', 'hardware_id', 'values')

    def __init__(self, level: bytes, name: str, message: str, hardware_id: str,
                 values: List[KeyValue]) -> None:
        """Hold the fields as given."""
        self.level, self.name, self.message = level, name, message
        self.hardware_id, self.values = hardware_id, values

    def __repr__(self) -> str:
        """Show the fields."""
        return (f'Status(level={self.level!r}, name={self.name!r}, message={self.message!r}, '
                f'hardware_id={self.hardware_id!r}, values={self.values!r})')


_LEVEL_BYTES = tuple(bytes([k]) for k in range(256))


def status(name: str, level: int, message: str, values: Dict[str, object],
           hardware_id: str = '') -> Status:
    """Build a status with key-values formatted as strings.

    An empty hardware_id is the publishing node's full name (DiagnosticsPublisher).
    """
    return Status(_LEVEL_BYTES[level], name, message, hardware_id,
                  [KeyValue(k, _fmt(v)) for k, v in values.items()])


def diagnostic_array_bytes(stamp_ns: int, statuses: Sequence[Status],
                           hardware_id: str = '') -> bytes:
    """CDR bytes of a diagnostic_msgs/DiagnosticArray: header stamp_ns [ns], no frame.

    A status without a hardware_id gets `hardware_id`. The bytes of wire.cdr.CdrWriter
    written field by field, the strings packed in one pass (a node's report holds a few
    hundred: it runs in a slot of the chain's slack).
    """
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    parts = [ENCAPSULATION, _HEADER.pack(sec, nanosec, 1, len(statuses))]
    add, u32 = parts.append, _U32.pack
    at = 20  # the body's offset: stamp, an empty frame_id and the count written
    for s in statuses:
        add(s.level)
        at += 1
        for text in (s.name, s.message, s.hardware_id or hardware_id):
            data = text.encode()
            pad = -at % 4
            add(_PADS[pad] + u32(len(data) + 1) + data + b'\x00')
            at += pad + 5 + len(data)
        pad = -at % 4
        add(_PADS[pad] + u32(len(s.values)))
        at += pad + 4
        for key, value in s.values:
            for text in (key, value):
                data = text.encode()
                pad = -at % 4
                add(_PADS[pad] + u32(len(data) + 1) + data + b'\x00')
                at += pad + 5 + len(data)
    return b''.join(parts)


def _diagnostic_array_writer(stamp_ns: int, statuses: Sequence[Status],
                             hardware_id: str = '') -> bytes:
    # diagnostic_array_bytes field by field with CdrWriter: its second method (the tests).
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    w = CdrWriter().i32(sec).u32(nanosec).string('').u32(len(statuses))
    for s in statuses:
        hw = s.hardware_id or hardware_id
        w.octet(s.level[0]).string(s.name).string(s.message).string(hw)
        w.u32(len(s.values))
        for key, value in s.values:
            w.string(key).string(value)
    return ENCAPSULATION + w.bytes()


# The header (stamp, frame_id '' as its length 1, a NUL and padding) and the status count.
_HEADER = struct.Struct('<iII4xI')
_U32 = struct.Struct('<I')
_PADS = (b'', b'\x00', b'\x00\x00', b'\x00\x00\x00')


def diagnostic_prefix(node) -> str:
    """Return the prefix of a node's status names: its full name without the leading '/'.

    diagnostic_updater names a status '<node name>: <task>'; with the namespace in it two
    wrists side by side ('left/motor_node: state', 'right/motor_node: state') do not share
    names, and in the root namespace the name is the node's ('motor_node: state').
    """
    return node.get_fully_qualified_name().lstrip('/')


class GraphWatch:
    """What the graph says about a node: another node of its full name, its inputs' sources.

    Asked at each diagnostics publication (DiagnosticsPublisher, off the control path: in the
    direct chain's slack): `<node>: name` is ERROR while another node of the same full name is
    on the graph (two simulations would interleave on one topic), logged once when it
    appears; `<node>: sources` is ERROR while a command topic of `topics` has more than one
    publisher, naming their nodes and counts (get_publishers_info_by_topic), OK with one.
    """

    def __init__(self, node: Node, topics: Sequence[str] = ()) -> None:
        """Watch `node` and its command `topics` (names as in the code; resolved here)."""
        self.node = node
        self.topics = tuple(node.resolve_topic_name(t) for t in topics)
        self.duplicates = 0  # other nodes of this full name at the last look
        self.sources: Dict[str, Dict[str, int]] = {}  # topic -> publisher node -> count
        self._logged = False

    def statuses(self) -> List[Status]:
        """Look at the graph now; return the name status and, with topics, the sources one."""
        node = self.node
        prefix = diagnostic_prefix(node)
        full = node.get_fully_qualified_name()
        name, namespace = node.get_name(), node.get_namespace()
        same = sum(1 for n, ns in node.get_node_names_and_namespaces()
                   if n == name and ns == namespace)
        self.duplicates = max(0, same - 1)
        if self.duplicates:
            text = (f'{self.duplicates} other node(s) named {full} on the graph: two '
                    'instances of one node (their topics interleave)')
            if not self._logged:
                logger_of(node).error(text)
                self._logged = True
            out = [status(f'{prefix}: name', ERROR, text,
                          {'name': full, 'nodes_of_this_name': same})]
        else:
            self._logged = False
            out = [status(f'{prefix}: name', OK, f'no other node named {full}',
                          {'name': full, 'nodes_of_this_name': same})]
        if not self.topics:
            return out
        values: Dict[str, object] = {}
        crowded = []
        for topic in self.topics:
            counts = Counter(_full_name(i.node_namespace, i.node_name)
                             for i in node.get_publishers_info_by_topic(topic))
            self.sources[topic] = dict(counts)
            values[f'publishers.{topic}'] = sum(counts.values())
            values[f'nodes.{topic}'] = ', '.join(f'{k} ({v})' for k, v in sorted(counts.items()))
            if sum(counts.values()) > 1:
                crowded.append(f'{topic} has {sum(counts.values())} publishers: '
                               + ', '.join(f'{k} ({v})' for k, v in sorted(counts.items())))
        if crowded:
            out.append(status(f'{prefix}: sources', ERROR, '; '.join(crowded), values))
        else:
            out.append(status(f'{prefix}: sources', OK, 'at most one publisher per command '
                              'topic', values))
        return out


class _Publication:
    """One publication of a DiagnosticsPublisher: collect, graph, timing, model, send.

    Staged (`advance`), each step is a job of the chain's slack of its own (a step is a
    fraction of a period; all at once were over one); `finish` runs what is left at once (the
    slack gone, or the next report due while this one still waits for slots). The stamp is
    that of the collection.
    """

    STEPS = ('collect', 'look_at_graph', 'add_timing', 'add_model', 'send')

    def __init__(self, publisher: 'DiagnosticsPublisher') -> None:
        """Start a publication of `publisher`'s statuses."""
        self.publisher = publisher
        self.done = 0  # steps run
        self.now_ns = 0
        self.statuses: List[Status] = []

    def advance(self) -> None:
        """Run the next step; the one after in the slack's next slot, or at once without it."""
        if self.done >= len(self.STEPS):
            return  # finished at once meanwhile: this job is stale
        self._step()
        if self.done < len(self.STEPS):
            slack = self.publisher.slack
            if slack is None:
                self.finish()  # out of the chain since: the rest at once
            else:
                slack.submit(self.advance, self.publisher.fault)

    def finish(self) -> None:
        """Run every step left now."""
        while self.done < len(self.STEPS):
            self._step()

    def _step(self) -> None:
        step = self.STEPS[self.done]
        self.done += 1
        getattr(self, step)()

    def collect(self) -> None:
        """Collect the node's statuses at the node clock now."""
        publisher = self.publisher
        self.now_ns = publisher.node.get_clock().now().nanoseconds
        self.statuses = list(publisher.collect(self.now_ns * 1e-9))

    def look_at_graph(self) -> None:
        """Add the graph's statuses (GraphWatch)."""
        self.statuses += self.publisher.graph.statuses()

    def add_timing(self) -> None:
        """Add the node's timing status (a chain node's)."""
        self.statuses += self.publisher._timing_status()

    def add_model(self) -> None:
        """Add the node's model status (a model node's)."""
        self.statuses += self.publisher._model_status()

    def send(self) -> None:
        """Publish the statuses (unless the publisher was destroyed meanwhile)."""
        publisher = self.publisher
        if publisher.pub is None:
            return  # destroyed while the publication waited in the slack (motor's cleanup)
        publisher.last = self.statuses
        publisher.pub.publish(diagnostic_array_bytes(self.now_ns, self.statuses,
                                                     publisher.hardware_id))


def _full_name(namespace: str, name: str) -> str:
    return f'{namespace.rstrip("/")}/{name}'


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)


def level_of(msg) -> int:
    """Level of a status (Status or DiagnosticStatus) as an int (they store a byte)."""
    lv = msg.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)


class LimitMonitor:
    """|value| against a WARN limit and an ERROR limit (either may be None), latched.

    update() counts samples above each limit; report() returns the status of the worst
    sample since the previous report and starts a new latch period.
    """

    def __init__(self, name: str, unit: str, error_limit: Optional[float],
                 warn_limit: Optional[float] = None, what: str = 'value') -> None:
        """Monitor `name` [unit]: ERROR above error_limit, WARN above warn_limit."""
        self.name = name
        self.unit = unit
        self.what = what
        self.set_limits(error_limit, warn_limit)
        self.count_error = 0
        self.count_warn = 0
        self.samples = 0
        self.peak = 0.0  # largest |value| since start
        self._latched = 0.0
        self._last = 0.0

    def set_limits(self, error_limit: Optional[float], warn_limit: Optional[float]) -> None:
        """Change the limits (after a parameter change)."""
        self.error_limit = error_limit
        self.warn_limit = warn_limit

    def update(self, value: float) -> int:
        """Record one sample; return its level."""
        a = abs(value)
        self._last = a
        self.samples += 1
        if a > self._latched:
            self._latched = a
        if a > self.peak:
            self.peak = a
        if self.error_limit is not None and a > self.error_limit:
            self.count_error += 1
            return ERROR
        if self.warn_limit is not None and a > self.warn_limit:
            self.count_warn += 1
            return WARN
        return OK

    def level(self, value: float) -> int:
        """Level of a value against the limits, without recording it."""
        if self.error_limit is not None and value > self.error_limit:
            return ERROR
        if self.warn_limit is not None and value > self.warn_limit:
            return WARN
        return OK

    def report(self) -> Status:
        """Return the status of the worst sample since the previous report; reset the latch."""
        worst = self._latched
        self._latched = self._last
        lv = self.level(worst)
        values: Dict[str, object] = {'value': worst}
        limit = self.error_limit if self.error_limit is not None else self.warn_limit
        if self.error_limit is not None:
            values['limit'] = self.error_limit
            values['margin'] = self.error_limit - worst
        if self.warn_limit is not None:
            key = 'limit' if self.error_limit is None else 'warn_limit'
            values[key] = self.warn_limit
            values['margin' if self.error_limit is None else 'warn_margin'] = (
                self.warn_limit - worst)
        values.update({'peak': self.peak, 'count_above_limit': self.count_error,
                       'count_above_warn': self.count_warn, 'samples': self.samples,
                       'unit': self.unit})
        if lv == ERROR:
            message = f'{self.what} {worst:.4g} {self.unit} above limit {limit:.4g}'
        elif lv == WARN:
            message = (f'{self.what} {worst:.4g} {self.unit} above rating '
                       f'{self.warn_limit:.4g}')
        else:
            message = f'{self.what} within limits'
        return status(self.name, lv, message, values)


class InputMonitor:
    """Whether an input keeps arriving: STALE after `timeout` s without a message.

    Times come from the node clock (use_sim_time aware) as float seconds.
    """

    def __init__(self, name: str, topic: str, timeout: float) -> None:
        """Watch `topic` under status `name`."""
        self.name = name
        self.topic = topic
        self.timeout = timeout
        self.last: Optional[float] = None
        self.count = 0
        self.rejected = 0
        self.rejected_by: Dict[str, int] = {}  # per reason class (interface.Refusal.kind)
        self.last_error = ''
        self._error_latched = False

    def received(self, now: float) -> None:
        """Record that a message arrived at time now [s]."""
        self.last = now
        self.count += 1

    def reject(self, reason: str, kind: Optional[str] = None) -> None:
        """Note that a message arrived and was refused for `reason` (ERROR until the next report).

        It is counted under `kind`, else the reason's own `kind` (interface.Refusal), else
        'invalid', so a flood shows on /diagnostics as `rejected.<kind>` key-values.
        """
        kind = kind or getattr(reason, 'kind', None) or 'invalid'
        self.rejected_by[kind] = self.rejected_by.get(kind, 0) + 1
        self.rejected += 1
        self.last_error = reason
        self._error_latched = True

    def stale(self, now: float) -> bool:
        """Whether the input stopped arriving (or never arrived)."""
        return self.last is None or now - self.last > self.timeout

    def report(self, now: float) -> Status:
        """STALE, ERROR (a refused message since the last report) or OK."""
        age = float('inf') if self.last is None else now - self.last
        values = {'topic': self.topic, 'messages': self.count, 'rejected': self.rejected,
                  'age': age, 'timeout': self.timeout}
        for kind in sorted(self.rejected_by):
            values[f'rejected.{kind}'] = self.rejected_by[kind]
        if self._error_latched:
            self._error_latched = False
            values['last_error'] = self.last_error
            return status(self.name, ERROR, f'refused: {self.last_error}', values)
        if self.last is None:
            return status(self.name, STALE, f'no {self.topic} received yet', values)
        if age > self.timeout:
            return status(self.name, STALE,
                          f'{self.topic} stopped arriving {age:.3f} s ago', values)
        return status(self.name, OK, f'{self.topic} arriving', values)


class DiagnosticsPublisher:
    """Publishes the statuses of a node's monitors on /diagnostics at a fixed rate."""

    def __init__(self, node: Node, rate: float,
                 collect: Callable[[float], List[Status]], sources: Sequence[str] = ()) -> None:
        """collect(now [s]) -> statuses, called on a timer of `rate` [Hz] on the node clock.

        The graph's statuses (GraphWatch: the node's name, the publishers of its command
        topics `sources`), a chain node's `<node>: timing` (NodeBase.timing_report) and a
        model node's `<node>: model` (its `model_sync`, runtime/model_sync.py) are added to
        them; a status without a hardware_id gets the node's full name.
        """
        self.node = node
        self.collect = collect
        self.graph = GraphWatch(node, sources)
        self.hardware_id = node.get_fully_qualified_name()
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                         QoSProfile(depth=10))
        self.timer = node.create_timer(1.0 / rate, self.timer_callback)
        self.last: List[Status] = []
        self._staged: Optional[_Publication] = None  # the publication in the slack's jobs

    def set_rate(self, rate: float) -> None:
        """Change the publication rate [Hz]."""
        self.node.destroy_timer(self.timer)
        self.timer = self.node.create_timer(1.0 / rate, self.timer_callback)

    def destroy(self) -> None:
        """Destroy the timer and the publisher; a publication waiting in the slack is dropped."""
        self.node.destroy_timer(self.timer)
        self.node.destroy_publisher(self.pub)
        self.pub = None

    @property
    def slack(self):
        """The node's chain.CycleSlack while it is a step of bringup's direct chain, or None.

        The timer then only asks for a publication, made in a slot of the chain's slack. Read
        from the node (CycleSlack.attach sets it there), so a publisher made again (motor_node's
        configure) is in the slack too.
        """
        return getattr(self.node, 'cycle_slack', None)

    def timer_callback(self) -> None:
        """Publish now, or in the chain's slack (never raises: a fault goes to the node)."""
        self.publish_soon()

    def publish_soon(self) -> None:
        """Publish now, or in the chain's coming slots when in it (never raises, as the timer).

        What a callback of the control path calls for an immediate report: a publication
        (docs/performance.md, the chain's slack) in the direct chain's tick would delay the
        next cycle. In the slack it is five jobs (_Publication), each well within a slot; one
        still waiting for slots when the next is due is finished first, at once (slots that do
        not come, a chain that cycles late, never hold a report back more than a period).
        """
        if self.slack is not None:
            staged = self._staged
            if staged is not None and staged.done < len(staged.STEPS):
                try:
                    staged.finish()
                except Exception as exc:  # as in a slot
                    self.fault(exc)
            self.slack.submit(self._start_publication, self.fault)
            return
        try:
            self.publish()
        except Exception as exc:  # a report must not end the spin of the control path
            self.fault(exc)

    def _start_publication(self) -> None:
        if self.pub is not None:
            self._staged = _Publication(self)
            self._staged.advance()

    def fault(self, exc: Exception) -> None:
        """Report an exception of a publication to the node's on_fault, else log it."""
        reason = f'diagnostics publication raised {type(exc).__name__}: {exc}'
        on_fault = getattr(self.node, 'on_fault', None)
        if on_fault is not None:
            on_fault(reason)
        else:
            logger_of(self.node).error(reason)

    def publish(self) -> None:
        """Collect and publish now (also called directly for an immediate report)."""
        if self.pub is not None:
            _Publication(self).finish()

    def _timing_status(self) -> List[Status]:
        # A chain node's `<node>: timing` (NodeBase.timing_report).
        timing = getattr(self.node, 'timing_report', None)
        report = timing() if timing is not None else None
        return [] if report is None else [report]

    def _model_status(self) -> List[Status]:
        # A model node's `<node>: model` (its model_sync, runtime/model_sync.py).
        sync = getattr(self.node, 'model_sync', None)
        return [] if sync is None else [sync.report()]

    def worst(self) -> Tuple[int, str]:
        """Worst level of the last publication and the name of that status."""
        best = (OK, '')
        for s in self.last:
            lv = level_of(s)
            if lv > best[0]:
                best = (lv, s.name)
        return best
