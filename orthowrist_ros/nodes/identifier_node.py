"""identifier_node: online identification of the wrist, a gated update of the feed-forward.

Subscribes `joint_states` (the drive's measured positions [rad] and efforts [N m]) and
`tool_wrench` (a known load, taken off the efforts) and runs model/online_identifier.py on them
in a worker thread of its own (at the lowest priority), off the executor: the worker takes
the joint_states that wait (runtime/polled_subscription.py: no executor wakes for them) every
WORKER_PERIOD into a queue of `queue_size` samples (the oldest dropped and counted when the
worker falls behind; the subscription's history holds as many), and keeps to `max_cpu` of
one core (it sleeps for what it used beyond it). It runs as a process of its own
(wrist.launch.py, and wrist_bringup starts it as one): its numerics must not hold the
interpreter of the 1 kHz chain. Every
`update_period` s the worker estimates and the gate (model/gate.py) decides; an accepted set
is applied, from the executor, to `dynamics_node`'s wrist parameters (its inertial ones: each
body's mass, com, inertia and actuators.inertia_at_joint) in one
`set_parameters_atomically` call, so `ros2 param get` shows what is in force, and the gear
friction it learned to `motor_node`'s friction.* (the drive's compensation; '' leaves it);
the identifier takes the set as in force only once dynamics_node accepted it. Every decision
(applied, refused and the rule and why, with its numbers) goes to /diagnostics at once
(`identifier_node: decision`), as do the estimate (`... estimate`: condition number, samples,
residual, "not exciting enough"), the input and the worker's CPU and queue. `~/rollback`
(std_srvs/Trigger) puts the configured parameters (this node's own wrist parameters and
friction.*, the same files as the others) back on both nodes.

With `apply` false it decides and reports, and changes nothing.
"""

import math
import threading
import time
from collections import deque
from typing import Any, Deque, Dict, List, Optional, Sequence, Tuple

from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterEvent
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, qos_profile_parameter_events, QoSProfile, ReliabilityPolicy)
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..interface import JOINT_STATES, MODEL_PARAMETERS, stamp_pair_nanoseconds, TOOL_WRENCH
from ..model.gate import Decision, GateLimits
from ..model.kinematics import BODY_NAMES, tool_direction_point
from ..model.model_set import is_peer, plain, split_name, unfollowed
from ..model.online_identifier import external_torques, IdentifierSettings, OnlineIdentifier
from ..model.parameters import ConfigError, WRIST, WristParameters
from ..runtime.diagnostics import (
    diagnostic_prefix, DiagnosticsPublisher, InputMonitor, OK, status, Status, WARN)
from ..runtime.launch_args import NodeSpecs
from ..runtime.model_sync import live_nodes, MODEL_READER_QOS
from ..runtime.node_base import NodeBase
from ..runtime.parameters import DIAGNOSTICS, DIAGNOSTICS_RATE, NodeParameters, Spec
from ..runtime.polled_subscription import PolledSubscription
from ..runtime.realtime import lowest_priority
from ..runtime.spin import COMMAND_QOS, run_main
from ..runtime.wrench_input import ToolWrenchInput, WRENCH, WRENCH_SPECS
from ..wire.codec import read_joint_state_data

IDENTIFIER = 'identifier'  # what a change rebuilds: the identifier, learning afresh
WORKER_PERIOD = 0.05  # [s] the worker takes what waits this often
WORKER_BATCH = 500  # samples the worker takes at most between two waits
APPLY_PERIOD = 0.1  # [s] the executor looks for the worker's decisions this often
# [s] after an application (or a rollback) the peers of dynamics_node must hold it: they
# follow within a follow window (model_set.FOLLOW_WINDOW_S), a refusal keeps their values.
CONFIRM_S = 2.0

SPECS = (
    DIAGNOSTICS_RATE,
    Spec('dynamics_node', 'dynamics_node', 'Node whose wrist parameters an accepted set '
         'replaces (relative: in this namespace)'),
    Spec('motor_node', 'motor_node', "Node whose friction.* (the drive's compensation) the "
         "learned gear friction replaces ('': none)"),
    Spec('apply', True, 'Apply accepted sets (false: decide and report only)'),
    Spec('friction.viscous', 0.05, "Configured gear viscous friction (the drive's "
         'compensation, motor_node friction.viscous) [N m s/rad]', 0.0, 100.0,
         rebuilds=IDENTIFIER),
    Spec('friction.coulomb', 0.3, 'Configured gear Coulomb friction (motor_node '
         'friction.coulomb) [N m]', 0.0, 100.0, rebuilds=IDENTIFIER),
    Spec('update_period', 1.0, 'Time between estimates and decisions [s] (sample time)',
         0.1, 60.0, rebuilds=IDENTIFIER),
    Spec('memory', 30.0, 'Memory of the recursive estimator (forgetting) [s]', 0.5, 1000.0,
         rebuilds=IDENTIFIER),
    Spec('decimation', 4, 'Every this-many-th filtered sample enters the estimator', 1, 100,
         rebuilds=IDENTIFIER),
    Spec('half_window', 12, 'Half-width of the low-pass of the regressor and efforts '
         '[samples]', 2, 200, rebuilds=IDENTIFIER),
    Spec('margin', 0.02, 'An estimate must beat the set in force on held-out data by this '
         'share of its RMS error [-]', 0.0, 0.9, rebuilds=IDENTIFIER),
    Spec('max_step', 2.0, 'Largest move of a base parameter, in its magnitudes [-]',
         0.01, 100.0, rebuilds=IDENTIFIER),
    Spec('max_cpu', 0.1, 'Share of one core the worker may take [-]', 0.01, 1.0),
    Spec('queue_size', 5000, 'joint_states samples waiting for the worker at most',
         10, 1000000),
    Spec('input_timeout', 0.5, 'joint_states older than this are reported STALE [s]',
         0.001, 60.0, rebuilds='timeouts'),
)
NODE_SPECS = NodeSpecs('identifier_node', SPECS + WRENCH_SPECS, shared=True)


# The wrist parameters the gate changes on dynamics_node.
INERTIAL_NAMES = tuple([f'{b}.{k}' for b in BODY_NAMES for k in ('mass', 'com', 'inertia')]
                       + ['actuators.inertia_at_joint'])


def inertial_parameters(params: WristParameters) -> List[Parameter]:
    """Return the inertial parameters of a set as rclpy Parameters (what the gate changes)."""
    flat = params.to_flat()
    return [Parameter(n, value=flat[n] if not isinstance(flat[n], list)
                      else [float(x) for x in flat[n]]) for n in INERTIAL_NAMES]


def _inertial_values(params: WristParameters) -> Dict[str, Any]:
    # The inertial values of a set as a parameter event carries them (plain floats, lists).
    flat = params.to_flat()
    return {n: plain(flat[n]) for n in INERTIAL_NAMES}


def friction_parameters(friction: Sequence[float]) -> List[Parameter]:
    """Return motor_node's friction.* of learned per-actuator friction (their means, >= 0)."""
    return [Parameter('friction.viscous', value=max(0.0, 0.5 * (friction[0] + friction[1]))),
            Parameter('friction.coulomb', value=max(0.0, 0.5 * (friction[2] + friction[3])))]


def _answer(future) -> Tuple[Any, Optional[str]]:
    """Return (the response, why it is not a success or None) of a parameters call's future.

    A call that raised (its client destroyed, the context shut down) is a failure as a
    refusal is: its done callback must not raise into the executor.
    """
    try:
        response = future.result()
    except Exception as exc:
        return None, f'the call failed: {type(exc).__name__}: {exc}'
    if response is None:
        return None, 'no answer'
    if not response.result.successful:
        return response, response.result.reason or 'refused without a reason'
    return response, None


class IdentifierNode(NodeBase, Node):
    """Online identification in a worker thread; accepted sets applied through parameters."""

    def __init__(self, node_name: str = 'identifier_node', start_worker: bool = True,
                 **kwargs) -> None:
        """Declare parameters, subscribe, create the services' clients and the worker."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS + WRENCH_SPECS, handlers={
            WRIST: self._wrist_changed, IDENTIFIER: self._build,
            'timeouts': self._timeouts_changed, WRENCH: self._wrench_timeout_changed,
            DIAGNOSTICS: self._diagnostics_rate_changed})
        name = diagnostic_prefix(self)
        self.input = InputMonitor(f'{name}: joint_states input', JOINT_STATES,
                                  self.params.input_timeout)
        self.wrench = ToolWrenchInput(name, self.params)
        self._lock = threading.Lock()  # the identifier: the worker's and the executor's
        self._queue: Deque[tuple] = deque(maxlen=int(self.params.queue_size))
        # Decisions waiting for the executor, with the generation of the identifier that made
        # them: one of a configuration since replaced (_build) was judged against sets no
        # longer configured and is dropped.
        self._decisions: Deque[Tuple[int, Decision]] = deque()
        self.generation = 0
        self.queued = self.overflowed = 0
        self.applied = self.refused = self.failed = 0  # failed: applications, rollbacks
        self.worker_errors = 0  # worker steps that raised (the samples of the batch lost)
        self.worker_error = ''
        self.last_decision: Optional[Decision] = None
        self.decision_text = 'no decision yet'
        self._pending: Optional[Any] = None  # the future of an application in flight
        # The inertial values of the sets sent to dynamics_node and not answered yet (an
        # application, a rollback): their parameter events are no change by another.
        self._sent: List[Dict[str, Any]] = []
        self.cpu_share = 0.0
        self.priority = ''  # the worker thread's scheduling (runtime/realtime.lowest_priority)
        self._stop = threading.Event()
        self._build()
        self._dyn_client = self.create_client(
            SetParametersAtomically,
            f'{self.params["dynamics_node"]}/set_parameters_atomically')
        motor = self.params['motor_node']
        self._motor_client = (self.create_client(
            SetParametersAtomically, f'{motor}/set_parameters_atomically') if motor else None)
        # joint_states taken by the worker, in batches, not by the executor: at 1 kHz the
        # executor's wake-up and dispatch per message cost more than the sample's numerics.
        self._samples = PolledSubscription(self, JointState, JOINT_STATES, QoSProfile(
            depth=int(self.params.queue_size), history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
        self.create_subscription(WrenchStamped, TOOL_WRENCH,
                                 self.guarded(self.tool_wrench_callback), COMMAND_QOS)
        self.create_service(Trigger, '~/rollback', self.guarded_service(self.rollback_callback))
        # dynamics_node's inertial parameters set by another (`ros2 param set`, a peer
        # followed, a failed build set back): the gate judges from what is in force.
        target = self.params['dynamics_node']
        self._dynamics_name = (target if target.startswith('/') else
                               f'{self.get_namespace().rstrip("/")}/{target}')
        self.create_subscription(ParameterEvent, '/parameter_events',
                                 self.guarded(self.parameter_events_callback),
                                 qos_profile_parameter_events)
        # The peers' model sets (model_parameters, transient local): whether each followed
        # an application (a peer's own validation may refuse what dynamics_node took).
        self._peer_sets: Dict[str, Dict[str, Any]] = {}
        self._confirm: Optional[Tuple[float, Dict[str, Any]]] = None  # (deadline [s], sent)
        self.unfollowed = 0  # applications a peer did not follow
        self.create_subscription(ParameterEvent, MODEL_PARAMETERS,
                                 self.guarded(self.model_parameters_callback),
                                 MODEL_READER_QOS)
        self.create_timer(APPLY_PERIOD, self.guarded(self._apply_timer))
        self.diagnostics = DiagnosticsPublisher(self, self.params.diagnostics_rate,
                                                self._statuses, ())
        self._worker: Optional[threading.Thread] = None
        if start_worker:
            self._worker = threading.Thread(target=self._work, name='identifier',
                                            daemon=True)
            self._worker.start()

    # ---------------------------------------------------------------------------------------
    # Parameters

    def _settings(self) -> IdentifierSettings:
        p = self.params
        return IdentifierSettings(
            half_window=int(p.half_window), decimation=int(p.decimation), memory=p.memory,
            update_period=p.update_period,
            gate=GateLimits(margin=p.margin, max_step=p.max_step))

    def _configured_friction(self) -> Tuple[float, float, float, float]:
        v, c = self.params['friction.viscous'], self.params['friction.coulomb']
        return (v, v, c, c)

    def _build(self) -> None:
        with self._lock:
            self.identifier = OnlineIdentifier(self.params.wrist(), self._configured_friction(),
                                               self._settings())
            self._drop_decisions()

    def _drop_decisions(self) -> None:
        # A new generation (with the lock held): the decisions waiting, and an application
        # in flight, were judged against a set no longer in force (a reconfiguration, a
        # rollback) and are dropped, not adopted.
        self.generation += 1
        self._decisions.clear()

    # What a parameter change rebuilds (Spec.rebuilds), one handler a group. The wrist or the
    # identifier's settings: a new configuration, learned afresh (_build).

    def _timeouts_changed(self) -> None:
        self.input.timeout = self.params.input_timeout

    def _wrench_timeout_changed(self) -> None:
        self.wrench.timeout_changed()

    def _wrist_changed(self) -> None:
        self.wrench.wrist_changed()
        self._build()

    def _diagnostics_rate_changed(self) -> None:
        self.diagnostics.set_rate(self.params.diagnostics_rate)

    # ---------------------------------------------------------------------------------------
    # Inputs: joint_states queued by the worker (take_samples), tool_wrench by the executor

    def joint_states_callback(self, data: bytes) -> None:
        """Queue one serialized joint_states sample (positions and efforts; take_samples)."""
        reason, pair, position, velocity, effort = read_joint_state_data(data)
        if reason is not None or len(position) < 4 or len(effort) < 2:
            return
        now = self.clock_seconds()
        self.input.received(now)
        ext = (0.0, 0.0)
        if self.wrench.value is not None:
            moment = self.wrench.moment(tool_direction_point(position), self.wrench.tool_length,
                                        now)
            if moment is not None:
                ext = external_torques(tuple(position[:4]), moment)
        if len(self._queue) == self._queue.maxlen:
            self.overflowed += 1
        self._queue.append((stamp_pair_nanoseconds(pair) * 1e-9, (position[0], position[1]),
                            (velocity[0], velocity[1]) if len(velocity) >= 2 else (0.0, 0.0),
                            (effort[0], effort[1]), ext))
        self.queued += 1

    def tool_wrench_callback(self, msg: WrenchStamped) -> None:
        """Take the known load at the tool tip (taken off the efforts)."""
        reason = self.wrench.update(msg, self.clock_seconds())
        if reason is not None:
            self.log_throttle.error('tool_wrench', f'tool_wrench refused: {reason}')

    # ---------------------------------------------------------------------------------------
    # The worker thread: the identification, within max_cpu of a core

    def _work(self) -> None:
        # The lowest priority for this thread: the executor's callbacks and, on a shared
        # core, the 1 kHz chain go first (not allowed: the CPU bound still holds).
        self.priority = lowest_priority()
        wall0, cpu0 = time.monotonic(), time.thread_time()
        while not self._stop.is_set():
            self.work_step(WORKER_BATCH)
            wall, cpu = time.monotonic() - wall0, time.thread_time() - cpu0
            if wall > 1.0:
                self.cpu_share = cpu / wall
                wall0, cpu0 = time.monotonic(), time.thread_time()
                over = 0.0
            else:
                over = cpu / self.params.max_cpu - wall
            # What waits is taken in batches, every WORKER_PERIOD: fewer wake-ups, the caches
            # warm over a batch. Behind (a batch left some): only the CPU bound's wait.
            pause = min(max(over, 0.0), 0.5)
            self._stop.wait(pause + (0.0005 if len(self._queue) >= WORKER_BATCH
                                     else WORKER_PERIOD))

    def work_step(self, batch: int) -> None:
        """Run one step of the worker loop: take, step_worker; an exception counted, not raised."""
        try:
            self.take_samples()
            self.step_worker(batch)
        except Exception as exc:  # the worker never dies silently: the node reports it
            self.worker_errors += 1
            self.worker_error = f'the worker raised {type(exc).__name__}: {exc}'

    def take_samples(self) -> int:
        """Queue the joint_states waiting in the subscription (the worker's; tests)."""
        return self._samples.take_all(self.joint_states_callback, self._queue.maxlen)

    def step_worker(self, batch: int) -> int:
        """Feed up to `batch` queued samples to the identifier (the worker's step; tests)."""
        done = 0
        while self._queue and done < batch:
            sample = self._queue.popleft()
            with self._lock:
                decision = self.identifier.add(*sample)
                generation = self.generation
            done += 1
            if decision is not None:
                self._decisions.append((generation, decision))
            if done % 50 == 0:
                time.sleep(0.0)  # the executor takes the interpreter between batches
        return done

    # ---------------------------------------------------------------------------------------
    # Decisions (executor): apply, report

    def _apply_timer(self) -> None:
        self.check_followed(self.clock_seconds())
        if self._pending is not None or not self._decisions:
            return
        generation, decision = self._decisions.popleft()
        if generation != self.generation:
            return  # made before a reconfiguration (the worker's race with _build)
        self.last_decision = decision
        if not decision.accepted:
            self.refused += 1
            self._report(f'refused ({decision.rule}): {decision.reason}')
            return
        if not self.params.apply:
            self._report(f'accepted, not applied (apply false): {decision.reason}')
            return
        if not self._dyn_client.service_is_ready():
            self.failed += 1
            self._report(f'accepted, not applied: {self.params["dynamics_node"]} '
                         'set_parameters_atomically is not available')
            return
        sent = _inertial_values(decision.params)
        request = SetParametersAtomically.Request(
            parameters=[p.to_parameter_msg() for p in inertial_parameters(decision.params)])
        self._sent.append(sent)
        self._pending = self._dyn_client.call_async(request)
        self._pending.add_done_callback(self.guarded(
            lambda f: self._applied(f, decision, generation, sent)))

    def _answered(self, sent: Dict[str, Any]) -> None:
        if sent in self._sent:
            self._sent.remove(sent)

    def _applied(self, future, decision: Decision, generation: int,
                 sent: Optional[Dict[str, Any]] = None) -> None:
        self._pending = None
        self._answered(sent)
        result, why = _answer(future)
        if why is not None:
            self.failed += 1
            self._report(f'accepted, refused by {self.params["dynamics_node"]}: {why}')
            return
        if generation != self.generation:
            # dynamics_node took a set judged against the configuration before: the identifier
            # (rebuilt, learning afresh) keeps the configured set in force, ~/rollback aligns.
            self.failed += 1
            self._report(f'applied to {self.params["dynamics_node"]} but not adopted: '
                         'identifier_node was reconfigured or rolled back meanwhile')
            return
        with self._lock:
            self.identifier.adopt(decision)
        self.applied += 1
        self.expect_followed(sent or {}, self.clock_seconds())
        why = self._set_friction(decision.friction)
        self._report(f'applied: {decision.reason}' + (
            '' if why is None else f'; friction not applied: {why}'))

    def _set_friction(self, friction: Sequence[float]) -> Optional[str]:
        # Send the friction to motor_node ('' for motor_node: none to send); return why it
        # could not be sent, or None. Its refusal comes later (_friction_set).
        if self._motor_client is None:
            return None
        if not self._motor_client.service_is_ready():
            self.failed += 1
            return f'{self.params["motor_node"]} set_parameters_atomically is not available'
        future = self._motor_client.call_async(SetParametersAtomically.Request(
            parameters=[p.to_parameter_msg() for p in friction_parameters(friction)]))
        future.add_done_callback(self.guarded(self._friction_set))
        return None

    def _friction_set(self, future) -> None:
        _, why = _answer(future)
        if why is not None:
            self.failed += 1
            self._report(f'{self.decision_text}; friction refused by '
                         f'{self.params["motor_node"]}: {why}')

    def parameter_events_callback(self, msg: ParameterEvent) -> None:
        """Take dynamics_node's inertial parameters set by another as the set in force."""
        if msg.node != self._dynamics_name:
            return
        changed = {p.name: plain(parameter_value_to_python(p.value))
                   for p in msg.changed_parameters if p.name in INERTIAL_NAMES}
        if not changed or any(all(sent.get(n) == v for n, v in changed.items())
                              for sent in self._sent):
            return  # nothing the gate changes, or this node's own set on its way
        with self._lock:
            flat = self.identifier.params.to_flat()
            if all(plain(flat[n]) == v for n, v in changed.items()):
                return  # in force here already (an application adopted)
            try:
                params = WristParameters.from_flat({**flat, **changed},
                                                   source=f'{self._dynamics_name} parameters')
            except ConfigError as exc:  # dynamics_node took it; nothing to judge from here
                self.failed += 1
                self._report(f'{self._dynamics_name} set {", ".join(changed)}, not taken as '
                             f'in force: {exc}')
                return
            self.identifier.take_in_force(params)
            self._drop_decisions()  # judged against the set gone
        self._report(f'{self._dynamics_name} set {", ".join(changed)} (not by the gate): '
                     'the gate judges from it')

    def model_parameters_callback(self, msg: ParameterEvent) -> None:
        """Keep a peer's model set (its inertial values) as it published it."""
        if msg.node == self._dynamics_name or not is_peer(self._dynamics_name, msg.node):
            return
        self._peer_sets[msg.node] = {
            p.name: plain(parameter_value_to_python(p.value))
            for p in msg.new_parameters if p.name in INERTIAL_NAMES}

    def expect_followed(self, sent: Dict[str, Any], now: float) -> None:
        """Check at now + CONFIRM_S [s] that dynamics_node's peers hold `sent` (applied)."""
        self._confirm = (now + CONFIRM_S, dict(sent))

    def check_followed(self, now: float) -> None:
        """Once the confirmation is due at now [s]: report the peers that did not follow.

        Peers no longer on the graph are forgotten first (their last set is no model in
        force). A peer that refused keeps its values, and its `<node>: model` says why.
        """
        if self._confirm is None or now < self._confirm[0]:
            return
        sent, self._confirm = self._confirm[1], None
        live = live_nodes(self)
        for peer in [p for p in self._peer_sets if p not in live]:
            del self._peer_sets[peer]
        missed = unfollowed(sent, self._peer_sets)
        if not missed:
            return
        self.unfollowed += 1
        self._report(f'{self.decision_text}; not followed by ' + '; '.join(
            f'{peer} ({", ".join(names)} differ; its `{split_name(peer)[1]}: model` says why)'
            for peer, names in sorted(missed.items())))

    def _report(self, text: str) -> None:
        self.decision_text = text
        self.log_throttle.info('decision', text)
        self.diagnostics.publish_soon()

    def rollback_callback(self, request: Trigger.Request,
                          response: Trigger.Response) -> Trigger.Response:
        """Put the configured parameters back on dynamics_node (and motor_node's friction)."""
        if not self._dyn_client.service_is_ready():
            response.success = False
            response.message = f'{self.params["dynamics_node"]} is not available'
            return response
        with self._lock:
            configured = self.identifier.configured
            self._drop_decisions()  # judged against the set in force before the rollback
        params: List[ParameterMsg] = [p.to_parameter_msg()
                                      for p in inertial_parameters(configured)]
        sent = _inertial_values(configured)
        self._sent.append(sent)
        future = self._dyn_client.call_async(SetParametersAtomically.Request(
            parameters=params))

        def done(f) -> None:
            self._answered(sent)
            _, why = _answer(f)
            if why is None:
                with self._lock:
                    self.identifier.rollback()
                    self._drop_decisions()  # those made while it was on its way
                self.expect_followed(sent, self.clock_seconds())
                why = self._set_friction(self._configured_friction())
                self._report('rolled back to the configured parameters' + (
                    '' if why is None else f'; friction not rolled back: {why}'))
            else:
                self.failed += 1
                self._report(f'rollback refused by {self.params["dynamics_node"]}: {why}')
        future.add_done_callback(self.guarded(done))
        response.success = True
        response.message = 'rolling back to the configured parameters'
        return response

    # ---------------------------------------------------------------------------------------
    # Diagnostics

    def _statuses(self, now: float) -> Sequence[Status]:
        name = diagnostic_prefix(self)
        with self._lock:
            ident = self.identifier
            est = ident.last_estimate
            stats = {'samples': ident.samples, 'dropped': ident.dropped,
                     'restarts': ident.restarts,
                     'fitted': ident.fitted, 'held_out': ident.held,
                     'changes_detected': ident.changes}
            prediction = ident.prediction()
        out = [self.input.report(now), self.wrench.report(now)]
        if est is None:
            out.append(status(f'{name}: estimate', OK, 'no estimate yet', stats))
        else:
            values = dict(stats, condition=est.condition, rows=est.samples,
                          residual_rms=est.residual_rms,
                          holdout_relative_error=prediction)
            out.append(status(f'{name}: estimate', OK if est.excited else WARN,
                              'estimate trusted' if est.excited else est.reason, values))
        d = self.last_decision
        values = {'applied': self.applied, 'refused': self.refused, 'failed': self.failed,
                  'unfollowed': self.unfollowed, 'rule': d.rule if d is not None else ''}
        if d is not None:
            values.update({k: v for k, v in d.numbers.items() if math.isfinite(v)})
        level = OK if d is None or d.accepted or d.rule in ('excitation', 'floor') else WARN
        out.append(status(f'{name}: decision', level, self.decision_text, values))
        errors = self.worker_errors
        out.append(status(f'{name}: worker', WARN if errors else OK,
                          f'cpu {100 * self.cpu_share:.1f} % of a core' + (
                              f'; {errors} step(s) raised, the last: {self.worker_error}'
                              if errors else ''),
                          {'cpu_share': self.cpu_share, 'priority': self.priority,
                           'queued': self.queued,
                           'overflowed': self.overflowed, 'waiting': len(self._queue),
                           'errors': errors}))
        out.append(self.fault_report())
        return out

    def destroy_node(self) -> None:
        """Stop the worker, then destroy the node."""
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=2.0)
        self._samples.destroy()
        super().destroy_node()


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run identifier_node as its own process."""
    return run_main(lambda: [IdentifierNode()], args, [NODE_SPECS], __doc__.split('\n\n')[0])


if __name__ == '__main__':
    raise SystemExit(main())
