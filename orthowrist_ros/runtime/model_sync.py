"""A node's model parameters kept alike with its peers' (model/model_set.py): the ROS glue.

Each node that holds the model set (trajectory_node, ik_node, dynamics_node, motor_node,
visualization_node) registers one `ModelSync` after its NodeParameters. It

- subscribes `/parameter_events` (rcl_interfaces/ParameterEvent, which rclpy publishes for
  every set): when a peer (a model node of the same namespace) changed model parameters, it
  applies those whose value differs from its own to itself in one
  `set_parameters_atomically` call, so its own validators run and `ros2 param get` shows what
  is in force. An atomic set (the identification gate's) is one event, applied as one. An
  equal value is ignored (no echo); a refused one leaves the node's values as they were and
  is reported, as is a parameter followed too often (model_set.FollowGuard): logged and
  published at once at most once per REPORT_PERIOD (a flood of events is counted, its last
  refusal named in the status); held back by the follow rate alone, a peer's newest values
  are followed a window later (deferred_callback), those it still holds;
- publishes its model set on `model_parameters` (a ParameterEvent listing them as
  new_parameters, reliable and transient local) at start and after each change of it, and
  reads its peers' there: transient local, so a node started later (or a peer started later)
  gets each peer's last set whatever the start order, which /parameter_events (volatile,
  published at declaration, before a later peer subscribes) does not give;
- reports `<node>: model` on /diagnostics (model_set.ModelView.status) with the node's other
  statuses (DiagnosticsPublisher reads `node.model_sync`), or with a publisher of its own for
  a node that has none (visualization_node).

Nothing of it runs on the control path: its callbacks run on the rare parameter events and
model messages, its status at the diagnostics' rate. The plant's own parameters (`plant.*`)
are not in the set: never followed, never compared.
"""

import time
from typing import Any, Dict, List, Optional, Sequence, Set

from rcl_interfaces.msg import ParameterEvent, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, qos_profile_parameter_events, QoSProfile, ReliabilityPolicy)

from ..interface import ERROR, MODEL_PARAMETERS
from ..model.model_set import (
    echoes, FOLLOW_WINDOW_S, FollowGuard, is_model_parameter, is_peer, model_values, ModelView,
    refusal, SETTLE_S, to_follow)
from .diagnostics import diagnostic_prefix, DiagnosticsPublisher, status, Status
from .fast_log import logger_of
from .guard import guarded
from .parameters import DIAGNOSTICS_RATE, NodeParameters

PARAMETER_EVENTS = '/parameter_events'
NOT_SET = 0  # rcl_interfaces/ParameterType PARAMETER_NOT_SET: no value to take
REPORT_PERIOD = 1.0  # [s] at least between two refusals logged and published at once
# model_parameters: each node's last set kept for a later subscriber (the writer's depth 1).
MODEL_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The reader's depth: the topic has no key, so a reader of depth 1 keeps one sample of all its
# writers together, and the peers' last sets, delivered at once to a node that starts, would
# overwrite one another (its own among them) before a callback takes them.
MODEL_READER_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)


def live_nodes(node: Node) -> Set[str]:
    """Return the full names of the nodes on `node`'s graph now."""
    return {f'{ns.rstrip("/")}/{n}' for n, ns in node.get_node_names_and_namespaces()}


def _value(msg: Any) -> Any:
    # A ParameterValue message as a plain Python value (arrays as lists).
    value = parameter_value_to_python(msg)
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return list(value)


class ModelSync:
    """Keep a node's model parameters alike with its peers'; report `<node>: model`."""

    def __init__(self, node: Node, params: NodeParameters, diagnostics: bool = False,
                 clock=time.monotonic) -> None:
        """Register on `node` (whose parameters `params` are); publish its model set.

        diagnostics: publish `<node>: model` with a DiagnosticsPublisher of its own (at
        the default diagnostics_rate), for a node that has none. clock() -> [s]: the
        monotonic clock of the settling and follow bounds (not the node clock: a paused
        /clock must not hold a status).
        """
        self.node = node
        self.params = params
        self.name = node.get_fully_qualified_name()
        self.clock = clock
        self.view = ModelView(model_values(params.values))
        self.guard = FollowGuard()
        for name, value in self.view.own.items():
            self.guard.held(name, value, clock())
        self.faults = 0
        self._logged = ''
        self._reported_at: Optional[float] = None  # when a refusal was last reported at once
        self._unreported = 0  # refusals since then, in the status only
        # A peer's newest changes blocked by the follow rate only (not by the returns: a
        # loop), followed once the window has passed: a fast origin's last set must not be
        # left unfollowed for ever. One timer, made once and reset (the EventsExecutor keeps
        # every timer ever made).
        self._deferred: Dict[str, Dict[str, Any]] = {}
        # Made at the first deferral, then reset (the EventsExecutor keeps every timer made;
        # one per node more on the clock makes its timers manager print a warning on stdout).
        self._deferred_timer = None
        node.add_post_set_parameters_callback(self._post_set)
        self._pub = node.create_publisher(ParameterEvent, MODEL_PARAMETERS, MODEL_QOS)
        self._sub = node.create_subscription(
            ParameterEvent, MODEL_PARAMETERS,
            guarded(self.model_parameters_callback, self._fault), MODEL_READER_QOS)
        node.create_subscription(ParameterEvent, PARAMETER_EVENTS,
                                 guarded(self.parameter_events_callback, self._fault),
                                 qos_profile_parameter_events)
        self._diagnostics = (DiagnosticsPublisher(node, DIAGNOSTICS_RATE.default,
                                                  lambda now: [])
                             if diagnostics else None)
        self.publish()

    # ---------------------------------------------------------------------------------------
    # Peers

    def parameter_events_callback(self, msg: ParameterEvent) -> None:
        """Apply a peer's change of model parameters to this node (atomically), or report it."""
        if not is_peer(self.name, msg.node):
            return
        now = self.clock()
        declared = {p.name: _value(p.value) for p in msg.new_parameters
                    if is_model_parameter(p.name) and p.value.type != NOT_SET}
        if declared:  # a peer declaring after this node subscribed: its start values
            self.view.hear(msg.node, declared, now)
        changed = {p.name: _value(p.value) for p in msg.changed_parameters
                   if is_model_parameter(p.name) and p.value.type != NOT_SET}
        if not changed:
            return
        before = self.view.peers.get(msg.node)
        self.view.hear(msg.node, changed, now)
        self._follow(msg.node, changed, now, before)

    def _follow(self, peer: str, changed: Dict[str, Any], now: float,
                before: Optional[Dict[str, Any]] = None) -> None:
        own = self.params.values
        asked = to_follow(own, changed)
        for name in echoes(own, before, asked, self.guard, now):
            del asked[name]  # the peer following an earlier set of this node's: stale
        if not asked:
            return  # equal values: this node's own change coming back, or already taken
        blocked = self.guard.blocked(asked, now)
        if blocked:
            why = '; '.join(sorted(set(blocked.values())))
            if all(reason.startswith('followed ') for reason in blocked.values()):
                # The rate only: the newest values of this peer are followed later.
                self._deferred[peer] = {**self._deferred.get(peer, {}), **asked}
                if self._deferred_timer is None:
                    self._deferred_timer = self.node.create_timer(
                        FOLLOW_WINDOW_S, guarded(self.deferred_callback, self._fault))
                elif self._deferred_timer.is_canceled():
                    self._deferred_timer.reset()
            self._refused(refusal(peer, {n: asked[n] for n in blocked}, own, (
                f'{why} (peers set different values at once?): not followed; set one value '
                'on one node')))
            return
        try:
            result = self.node.set_parameters_atomically(
                [Parameter(name, value=value) for name, value in asked.items()])
        except Exception as exc:  # rclpy's own refusals (a type) raise instead of answering
            result = SetParametersResult(successful=False,
                                         reason=f'{type(exc).__name__}: {exc}')
        if result.successful:
            self.view.followed += 1
            logger_of(self.node).info(f'model: took {", ".join(asked)} from {peer}')
        else:
            self._refused(refusal(peer, asked, own, result.reason))

    def deferred_callback(self) -> None:
        """Follow the peers' changes the follow rate held back (the timer, a window later)."""
        if self._deferred_timer is not None:
            self._deferred_timer.cancel()
        deferred, self._deferred = self._deferred, {}
        for peer, changed in deferred.items():
            values = self.view.peers.get(peer, {})
            # Only what the peer still holds (a later change of it was followed or deferred).
            still = {n: v for n, v in changed.items() if values.get(n, v) == v}
            if still:
                self._follow(peer, still, self.clock())

    def _refused(self, record) -> None:
        # Kept at once (the status names the last); logged and published at once at most once
        # per REPORT_PERIOD: a flood of events (a rogue publisher, a loop) would otherwise
        # log and publish the node's whole diagnostics for each.
        self.view.refuse(record)
        now = self.clock()
        if self._reported_at is not None and now - self._reported_at < REPORT_PERIOD:
            self._unreported += 1
            return
        more = (f' (and {self._unreported} more refused since the last logged)'
                if self._unreported else '')
        self._reported_at, self._unreported = now, 0
        logger_of(self.node).error(f'model: {record.text()}{more}')
        diagnostics = self._diagnostics or getattr(self.node, 'diagnostics', None)
        if diagnostics is not None:
            diagnostics.publish_soon()  # at once (in the chain's slack when in it)

    def model_parameters_callback(self, msg: ParameterEvent) -> None:
        """Take a peer's whole model set (its start values, or those after a change)."""
        if not is_peer(self.name, msg.node):
            return
        self.view.hear(msg.node, {p.name: _value(p.value) for p in msg.new_parameters},
                       self.clock(), whole=True)

    # ---------------------------------------------------------------------------------------
    # This node

    def _post_set(self, params: Sequence[Parameter]) -> None:
        # After an accepted set: rclpy calls the post-set callbacks last registered first, so
        # NodeParameters may not hold the new values yet; they are the parameters given.
        changed = {p.name: p.value for p in params if is_model_parameter(p.name)}
        if changed:
            now = self.clock()
            for name, value in changed.items():
                self.guard.held(name, value, now)
            self.view.set_own({**self.view.own, **changed}, now)
            self.publish()

    def publish(self) -> None:
        """Publish this node's model set on `model_parameters` (transient local)."""
        msg = ParameterEvent(node=self.name, stamp=self.node.get_clock().now().to_msg())
        msg.new_parameters = [Parameter(name, value=value).to_parameter_msg()
                              for name, value in self.view.own.items()]
        self._pub.publish(msg)

    def _fault(self, reason: str) -> None:
        # A callback of this helper raised: counted and logged, never the node's on_fault
        # (motor_node's latches a safe stop; a parameter message is no reason to stop).
        self.faults += 1
        logger_of(self.node).error(f'model: {reason}')

    def _forget_gone(self, now: float) -> None:
        # A peer destroyed keeps no transient-local message for later nodes; forget it here
        # too once it is off the graph (and first heard of long enough ago: a peer just
        # started may not be on this node's graph yet).
        if self._sub.get_publisher_count() > len(self.view.peers):
            return  # each peer's writer still matched (and this node's own): none left
        live = live_nodes(self.node)
        for peer in list(self.view.peers):
            if peer not in live and now - self.view.seen.get(peer, now) >= SETTLE_S:
                self.view.forget(peer)

    def report(self) -> Status:
        """Return `<node>: model` (model_set.ModelView.status); log an ERROR once per text."""
        now = self.clock()
        self._forget_gone(now)
        level, text, values = self.view.status(now)
        values = dict(values, faults=self.faults)
        if level == ERROR and text != self._logged:
            logger_of(self.node).error(f'model: {text}')
        self._logged = text if level == ERROR else ''
        return status(f'{diagnostic_prefix(self.node)}: model', level, text, values)

    @property
    def peers(self) -> List[str]:
        """The peers heard of, by full name."""
        return sorted(self.view.peers)
