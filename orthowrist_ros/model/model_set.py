"""The model set: the parameters that say what the controller believes, alike on its nodes.

trajectory_node, ik_node, dynamics_node, motor_node and visualization_node (MODEL_NODES) each
declare the wrist parameters (model/parameters.PARAMETERS), and motor_node the drive's friction
compensation (`friction.*`): together the model set, what the controller believes. A change
on one of these nodes (`ros2 param set`, the identification gate's atomic set) is applied by
its peers of the same namespace, each through its own parameters (runtime/model_sync.py); the
plant's own parameters (motor_node's `plant.*`, what the simulated wrist is) are not in the
set and are the only ones meant to differ.

Here, without ROS: which names are in the set and which nodes are peers, the difference of two
sets and their digest, what a peer's change asks a node to apply, a bound on how often one
parameter is followed (a loop of peers that set different values at once ends), and the
`<node>: model` status of a node's view of its peers. Times are passed in [s], on one
monotonic clock of the caller's.
"""

import hashlib
import json
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Deque, Dict, Iterable, List, Mapping, NamedTuple, Optional, Tuple

from ..interface import ERROR, OK
from .parameters import PARAMETERS

# The nodes that hold the model set, by the names the suite gives them: a node follows the
# changes of these in its own namespace.
MODEL_NODES = ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node',
               'visualization_node')
WRIST_NAMES = tuple(spec.name for spec in PARAMETERS)
# motor_node's friction compensation (runtime/drive_parameters.py): the drive's model of its
# gear friction, what the controller believes of it. `friction_compensation` (whether the
# drive adds it) is a setting, not a belief.
FRICTION_NAMES = ('friction.viscous', 'friction.coulomb', 'friction.smoothing_speed')
MODEL_NAMES = frozenset(WRIST_NAMES + FRICTION_NAMES)
PLANT_PREFIX = 'plant.'  # the plant's own parameters: never in the set
_ORDER = {name: i for i, name in enumerate(WRIST_NAMES + FRICTION_NAMES)}

# A difference with a peer within this long [s] of a change (here or there) is the peer
# following it (its event and its model message are on their way), not yet a disagreement.
SETTLE_S = 1.0
# At most FOLLOW_LIMIT follows of one parameter within FOLLOW_WINDOW_S [s]: two peers set to
# different values at once would otherwise follow each other for ever. The gate sets at most
# ten times a second (identifier_node update_period >= 0.1 s), new values each time.
FOLLOW_LIMIT = 20
FOLLOW_WINDOW_S = 1.0
# At most RETURN_LIMIT follows back to a value held within RETURN_WINDOW_S [s]: the same loop
# turning slowly (each follow a rebuild of tens of ms, across processes) alternates between the
# two values.
RETURN_LIMIT = 2
RETURN_WINDOW_S = 10.0
_LISTED = 3  # differing names named per peer in a status message


def is_model_parameter(name: str) -> bool:
    """Whether parameter `name` is in the model set (a plant.* one never is)."""
    return name in MODEL_NAMES and not name.startswith(PLANT_PREFIX)


def split_name(full: str) -> Tuple[str, str]:
    """Return (namespace, name) of a node's full name: '/left/motor_node' -> ('/left', ...)."""
    namespace, _, name = full.rpartition('/')
    return namespace or '/', name


def is_peer(own: str, other: str) -> bool:
    """Whether node `other` (full name) is a peer of node `own`: a model node of its namespace."""
    if other == own:
        return False
    namespace, name = split_name(other)
    return name in MODEL_NODES and namespace == split_name(own)[0]


def plain(value: Any) -> Any:
    """Return a parameter value as a plain float, list of floats, or the value (bool, str)."""
    if isinstance(value, bool) or isinstance(value, str) or value is None:
        return value
    if isinstance(value, (int, float)):
        return float(value)
    return [float(x) for x in value]


def _ordered(names: Iterable[str]) -> List[str]:
    return sorted(names, key=lambda n: (_ORDER.get(n, len(_ORDER)), n))


def model_values(values: Mapping[str, Any]) -> Dict[str, Any]:
    """Return the model parameters of a flat mapping, plain values, in the table's order."""
    return {name: plain(values[name]) for name in _ordered(values) if is_model_parameter(name)}


class Difference(NamedTuple):
    """One model parameter two nodes hold with different values."""

    name: str
    own: Any
    peer: Any


def differences(own: Mapping[str, Any], peer: Mapping[str, Any]) -> List[Difference]:
    """Return the model parameters both hold with different values, in the table's order."""
    return [Difference(name, plain(own[name]), plain(peer[name]))
            for name in _ordered(set(own) & set(peer))
            if is_model_parameter(name) and plain(own[name]) != plain(peer[name])]


def digest(values: Mapping[str, Any]) -> str:
    """Return 8 hex digits of SHA-256 of the wrist parameters of `values` (names and values).

    Only the wrist table (every model node declares it), so that equal digests on all nodes
    mean one model; floats as their shortest repr, so equal values give equal digests.
    """
    items = [[name, plain(values[name])] for name in WRIST_NAMES if name in values]
    text = json.dumps(items, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def format_value(value: Any) -> str:
    """Return a parameter value as a status shows it (floats as their shortest repr)."""
    value = plain(value)
    if isinstance(value, list):
        return '[' + ', '.join(repr(x) for x in value) + ']'
    return repr(value) if isinstance(value, float) else str(value)


def to_follow(own: Mapping[str, Any], changes: Mapping[str, Any]) -> Dict[str, Any]:
    """Return what a peer's `changes` ask a node holding `own` to apply: name -> value.

    The model parameters the node declares whose value differs from its own; an equal value
    (the node's own change coming back from a peer that followed it) asks nothing.
    """
    return {name: plain(value) for name, value in changes.items()
            if is_model_parameter(name) and name in own and plain(value) != plain(own[name])}


def echoes(own: Mapping[str, Any], peer_before: Optional[Mapping[str, Any]],
           asked: Mapping[str, Any], guard: 'FollowGuard', now: float) -> List[str]:
    """Return the names of `asked` (a peer's change to follow) that echo an earlier own set.

    A peer that follows this node's sets reports each on /parameter_events; when this node
    was set again before those came back, the peer's follow of an earlier set asks for a
    value this node held before its present one (guard.held_before), from a peer that did not
    hold the present one (peer_before: its values as last heard, None if never): following
    it would take the node back to a stale set. A peer that held the present value and then
    changed to an earlier one (a rollback, a user's set back) is no echo.
    """
    if peer_before is None:
        return []
    return [name for name, value in asked.items()
            if name in peer_before and name in own
            and plain(peer_before[name]) != plain(own[name])
            and guard.held_before(name, value, now)]


def unfollowed(sent: Mapping[str, Any], peers: Mapping[str, Mapping[str, Any]]
               ) -> Dict[str, List[str]]:
    """Return the peers whose model set does not hold `sent`, and the names that differ.

    sent: parameter values set on one node (an application); peers: each peer's last model
    set (full name: values), as it published it. A peer that does not hold a name of sent
    at all is not judged on it.
    """
    out = {}
    for peer, values in peers.items():
        names = [n for n, v in sent.items() if n in values and plain(values[n]) != plain(v)]
        if names:
            out[peer] = names
    return out


class FollowGuard:
    """Bounds on following one parameter: a rate, and how often it returns to a value.

    At most `limit` follows of a parameter within `window` [s] (a loop turning fast), and at
    most `returns` follows back to a value the node held within `memory` [s] (two peers set
    to different values at once follow each other between the two, however slowly). A gate
    sets new values each time; a rollback returns once.
    """

    def __init__(self, limit: int = FOLLOW_LIMIT, window: float = FOLLOW_WINDOW_S,
                 returns: int = RETURN_LIMIT, memory: float = RETURN_WINDOW_S) -> None:
        """Set the bounds (times: the caller's clock [s])."""
        self.limit, self.window = int(limit), float(window)
        self.returns, self.memory = int(returns), float(memory)
        self._times: Dict[str, Deque[float]] = {}  # name -> times followed
        self._returned: Dict[str, Deque[float]] = {}  # name -> times followed back
        self._held: Dict[str, Deque[Tuple[float, Any]]] = {}  # name -> (since, value)

    def held(self, name: str, value: Any, now: float) -> None:
        """Note that the node holds `value` for `name` from `now` on (a set or a follow)."""
        history = self._held.setdefault(name, deque())
        history.append((now, plain(value)))
        while len(history) > 1 and now - history[1][0] >= self.memory:
            history.popleft()  # held until the next one came: out of memory once that is

    def why_blocked(self, name: str, value: Any, now: float) -> Optional[str]:
        """Return why following `value` for `name` at `now` is past a bound, or None."""
        times = self._times.setdefault(name, deque())
        while times and now - times[0] >= self.window:
            times.popleft()
        if len(times) >= self.limit:
            return f'followed {self.limit} times within {self.window:g} s'
        if self._is_return(name, value, now):
            back = self._returned.setdefault(name, deque())
            while back and now - back[0] >= self.memory:
                back.popleft()
            if len(back) >= self.returns:
                return (f'back to a value held within {self.memory:g} s for the '
                        f'{self.returns + 1}. time')
        return None

    def held_before(self, name: str, value: Any, now: float) -> bool:
        """Whether `value` is one held before the present one, until less than memory ago."""
        return self._is_return(name, value, now)

    def _is_return(self, name: str, value: Any, now: float) -> bool:
        # Whether `value` is one held before the present one, until less than memory ago.
        history = list(self._held.get(name, ()))
        value = plain(value)
        return any(v == value and now - history[i + 1][0] < self.memory
                   for i, (_, v) in enumerate(history[:-1]))

    def blocked(self, asked: Mapping[str, Any], now: float) -> Dict[str, str]:
        """Return name -> why, for those of `asked` (name -> value) past a bound at `now`.

        When none is, each is counted as followed at `now`.
        """
        out = {}
        for name, value in asked.items():
            why = self.why_blocked(name, value, now)
            if why is not None:
                out[name] = why
        if not out:
            for name, value in asked.items():
                self._times.setdefault(name, deque()).append(now)
                if self._is_return(name, value, now):
                    self._returned.setdefault(name, deque()).append(now)
        return out


@dataclass(frozen=True)
class Refused:
    """A peer's change a node did not apply: the peer, the values asked and held, why."""

    peer: str
    asked: Mapping[str, Any]  # name -> the peer's value
    held: Mapping[str, Any]  # name -> the node's own value, kept
    reason: str

    def text(self) -> str:
        """Describe it: the peer, each parameter with both values, the reason."""
        pairs = ', '.join(f'{name} = {format_value(value)} (here {format_value(self.held[name])})'
                          for name, value in self.asked.items())
        return f"refused {self.peer}'s {pairs}: {self.reason}"


def refusal(peer: str, asked: Mapping[str, Any], own: Mapping[str, Any],
            reason: str) -> Refused:
    """Return the Refused record of `asked` (name -> the peer's value) against `own` values."""
    asked = {name: plain(value) for name, value in asked.items()}
    return Refused(peer, asked, {name: plain(own[name]) for name in asked}, reason)


@dataclass
class ModelView:
    """What a node knows of the model set: its own values, its peers', what it refused.

    own: the node's model values; peers: peer full name -> its model values (as last heard);
    changed: when [s] each own name last changed; seen: when each peer was first heard of;
    heard: when each peer's values last changed after that; refused: peer -> the last change
    of it not applied (until the values agree).
    """

    own: Dict[str, Any]
    peers: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    changed: Dict[str, float] = field(default_factory=dict)
    seen: Dict[str, float] = field(default_factory=dict)
    heard: Dict[str, float] = field(default_factory=dict)
    refused: Dict[str, Refused] = field(default_factory=dict)
    followed: int = 0  # peers' changes applied
    refusals: int = 0  # peers' changes refused
    version: int = 0  # counts the changes of the view (the status is kept between them)
    # The last status: ((version, followed, refusals), valid until [s], the status).
    _kept: Any = field(default=None, repr=False, compare=False)

    def set_own(self, values: Mapping[str, Any], now: float) -> None:
        """Take the node's model values after a change at `now` [s]."""
        new = model_values(values)
        for name, value in new.items():
            if self.own.get(name) != value:
                self.changed[name] = now
        self.own = new
        self.version += 1
        self._forget_settled()

    def hear(self, peer: str, values: Mapping[str, Any], now: float,
             whole: bool = False) -> None:
        """Take a peer's model values (all of them with `whole`, else a change) at `now` [s].

        A difference with a peer is reported SETTLE_S after the change that made it (the
        other node following it), and at once with the values a peer is first heard with.
        """
        new = model_values(values)
        self.version += 1
        if peer not in self.peers:
            # Its start values (or those it holds when this node starts): no change on its
            # way, so a difference is one at once.
            self.seen[peer] = now
            self.peers[peer] = new
            return
        old = self.peers[peer]
        known = new if whole else {**old, **new}
        if known != old:
            self.heard[peer] = now
        self.peers[peer] = known
        self._forget_settled()

    def forget(self, peer: str) -> None:
        """Drop a peer that left the graph."""
        self.version += 1
        self.peers.pop(peer, None)
        self.seen.pop(peer, None)
        self.heard.pop(peer, None)
        self.refused.pop(peer, None)

    def refuse(self, record: Refused) -> None:
        """Keep a peer's change not applied (the status names it until the values agree)."""
        self.refused[record.peer] = record
        self.refusals += 1
        self.version += 1

    def _forget_settled(self) -> None:
        # A refusal ends when the peer and this node hold the same values again.
        for peer, record in list(self.refused.items()):
            values = self.peers.get(peer, {})
            if all(values.get(n, self.own.get(n)) == self.own.get(n) for n in record.asked):
                del self.refused[peer]

    def _settles_at(self, peer: str, diff: List[Difference]) -> float:
        # When a difference with `peer` stops being a change on its way [s].
        return SETTLE_S + max([self.heard.get(peer, -math.inf)]
                              + [self.changed.get(d.name, -math.inf) for d in diff])

    def disagreements(self, now: float) -> Dict[str, List[Difference]]:
        """Return peer -> its differences not settling (SETTLE_S after a change) or refused."""
        return {peer: diff for peer, diff in self._differences().items()
                if peer in self.refused or now >= self._settles_at(peer, diff)}

    def _differences(self) -> Dict[str, List[Difference]]:
        out = {}
        for peer, values in self.peers.items():
            diff = differences(self.own, values)
            if diff:
                out[peer] = diff
        return out

    def status(self, now: float) -> Tuple[int, str, Dict[str, Any]]:
        """Return the `<node>: model` status at `now` [s]: (level, message, key-values).

        ERROR naming each refused change (the peer, the parameters and both values, the
        reason) and each peer that differs (the parameters, both values); else OK with the
        digest of the model in force and the peers that hold the same. Computed again only
        after a change of the view or the end of a settling window.
        """
        kept = self._kept
        counts = (self.version, self.followed, self.refusals)
        if kept is not None and kept[0] == counts and now < kept[1]:
            return kept[2]
        differing = self._differences()
        disagree = {}
        settling = []
        until = math.inf
        for peer, diff in differing.items():
            end = self._settles_at(peer, diff)
            if peer in self.refused or now >= end:
                disagree[peer] = diff
            else:
                settling.append(peer)
                until = min(until, end)
        result = self._status(disagree, sorted(settling))
        self._kept = (counts, until, result)
        return result

    def _status(self, disagree: Dict[str, List[Difference]],
                settling: List[str]) -> Tuple[int, str, Dict[str, Any]]:
        own_digest = digest(self.own)
        agreeing = sorted(p for p in self.peers if p not in disagree and p not in settling)
        values: Dict[str, Any] = {
            'digest': own_digest, 'peers': len(self.peers), 'agreeing': ', '.join(agreeing),
            'followed': self.followed, 'refused': self.refusals,
            'differing': '; '.join(f'{p}: ' + ', '.join(d.name for d in diff)
                                   for p, diff in sorted(disagree.items()))}
        for name in FRICTION_NAMES:
            if name in self.own:
                values[name] = self.own[name]
        if disagree:
            parts = [self.refused[p].text() for p in sorted(disagree) if p in self.refused]
            for peer, diff in sorted(disagree.items()):
                shown = ', '.join(f'{d.name} {format_value(d.peer)} (here {format_value(d.own)})'
                                  for d in diff[:_LISTED])
                more = f' and {len(diff) - _LISTED} more' if len(diff) > _LISTED else ''
                parts.append(f'differs from {peer}: {shown}{more}')
            return ERROR, '; '.join(parts), values
        text = f'model {own_digest}'
        text += f', as on {", ".join(agreeing)}' if agreeing else ', no peer seen'
        if settling:
            text += f'; {", ".join(settling)} following a change'
        return OK, text, values
