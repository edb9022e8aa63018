"""motor_node: the simulated harmonic drives and wrist (a lifecycle / managed node).

Subscribes `torque_commands` (sensor_msgs/JointState: actuator_1, actuator_2 commanded
position [rad], velocity [rad/s], feed-forward torque [N m]) and publishes `joint_states`
(all four joints: measured position [rad], velocity [rad/s]; effort = torque the drive
delivers at the joint [N m], passive joints 0).

The wrist's closed-chain forward dynamics (model/simulator.py, `integrator` at `internal_rate`:
Heun at 1 kHz by default, bench/plant.py) with the drive servo, saturation and gear friction
of model/actuators.py, built off the executor on a wrist change (runtime/motor_model.py).

The drive's modes (holding, following, stopping, stopped, rejoining, safe stop) are the plain
state machine of model/drive_modes.py, its envelope model/drive_envelope.py; this node
converts the messages, keeps the clocks and timers, publishes, logs and reports. The time base,
the command timeout and the rejoin, the envelope and the safe stop, `drive_state` and clock
jumps: docs/interface.md, "motor_node: how the drive behaves".
"""

from dataclasses import replace
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

from geometry_msgs.msg import WrenchStamped
from rclpy.clock import ClockChange, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..interface import JOINT_STATES, Refusal, Stamp, StampOrder
from ..interface import MeasuredState, TorqueCommand
from ..interface import TOOL_WRENCH, TORQUE_COMMANDS
from ..interface import CLOCK_JUMP_BACK_NS, FINALIZED, UNCONFIGURED
from ..model.drive_envelope import DriveEnvelope, SafeStopLatch, stamp_window_reason
from ..model.drive_modes import DriveModes, HOLDING, INACTIVE, MODE_TEXT, ModeLimits
from ..model.drive_modes import SAFE_STOP, SAFE_STOP_KIND
from ..model.drive_config import drive_envelope, drive_parameters_reason
from ..model.kinematics import forward_motion_point
from ..model.parameters import WRIST
from ..model.simulator import joint_state, WristSimulator
from ..wire.codec import joint_state_bytes, torque_command_value
from ..interface import OK
from ..runtime.diagnostics import (
    diagnostic_prefix, DiagnosticsPublisher, InputMonitor, status, Status)
from ..runtime.drive_state import DriveStateTopic
from ..runtime.drive_statistics import DriveStatistics
from ..runtime.guard import guard_lifecycle_service, trigger_transition
from ..runtime.launch_args import NodeSpecs
from ..runtime.node_base import NodeBase
from ..runtime.raw_publish import raw_sender
from ..runtime.cycle_timing import TIMING_SPECS
from ..runtime.parameters import DIAGNOSTICS, DIAGNOSTICS_RATE, NodeParameters, Spec
from ..runtime.model_swap import ModelSwap
from ..runtime.motor_model import build_motor_model, keep_sensor, MotorModel
from ..runtime.model_sync import ModelSync
from ..runtime.drive_parameters import (
    DRIVE, DRIVE_SPECS, ENVELOPE, MODE_LIMITS, PER_MESSAGE, STATISTICS, TICK_TIMER, WATCHDOG)
from ..runtime.plant_parameters import PLANT_SPECS
from ..runtime.spin import COMMAND_QOS, run_main
from ..runtime.wrench_input import ToolWrenchInput, WRENCH, WRENCH_SPECS

SPECS = DRIVE_SPECS + (
    DIAGNOSTICS_RATE,
    *TIMING_SPECS,
    Spec('autostart', True, 'main(): configure and activate at start'),
)
# The simulated wrist as it is (runtime/plant_parameters.py): a change rebuilds the drive.
SPECS += tuple(replace(spec, rebuilds=DRIVE) for spec in PLANT_SPECS)
# What `motor_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('motor_node', SPECS + WRENCH_SPECS, shared=True)


class MotorNode(NodeBase, LifecycleNode):
    """Simulated harmonic drives of the two actuators and the wrist they move."""

    # The command being taken: (q1, q2, qd1, qd2, tau1, tau2) and the acceleration it implies
    # [rad/s^2], set by _command_reason once it passed.
    _values: Tuple[float, ...] = ()
    _acceleration: Tuple[float, float] = (0.0, 0.0)

    def __init__(self, node_name: str = 'motor_node', **kwargs) -> None:
        """Declare parameters (configuration happens in on_configure)."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS + WRENCH_SPECS, handlers={
            WRIST: self._wrist_changed, DRIVE: self._rebuild, ENVELOPE: self._envelope_changed,
            MODE_LIMITS: self._mode_limits_changed, PER_MESSAGE: self._per_message_parameters,
            STATISTICS: self._statistics_changed, TICK_TIMER: self._tick_timer_changed,
            WATCHDOG: self._watchdog_changed, WRENCH: self._wrench_timeout_changed,
            DIAGNOSTICS: self._diagnostics_rate_changed}, check=drive_parameters_reason)
        self.model_sync = ModelSync(self, self.params)  # the model set alike on its peers
        # The simulated wrist: the model it started with, changed by plant.* only (a later
        # change of the model is what the controller believes, not what the wrist is).
        self._plant_wrist = self.params.wrist()
        self.modes: Optional[DriveModes] = None  # the mode machine, from configure
        self.envelope: Optional[DriveEnvelope] = None
        self.safe_stop = SafeStopLatch()  # shared with the modes; outlives a rebuild
        self._active = False
        self._js_pub = None
        self._send_state = None  # its raw send (runtime/raw_publish.py)
        # The measured state's reader in this process (runtime/direct_link.py: trajectory_node's
        # take_measured), handed each state, its bytes and the clock [s]; None: none.
        self.downstream: Optional[Callable[[MeasuredState, bytes, float], None]] = None
        self._sub = None
        self._timer = None  # the tick timer; None while commands flow
        self._last_state_ns: Optional[int] = None  # stamp of the last joint_states published
        self._watchdog = None
        self.diagnostics = None
        self.stats = DriveStatistics(self.params.rms_window)
        self.published = 0
        self.received = 0
        self.unanswered = 0  # commands followed without a state (older than the last state)
        self.faults = 0  # exceptions caught in callbacks (each latches the safe stop)
        self.input = InputMonitor(f'{diagnostic_prefix(self)}: torque_commands input',
                                  TORQUE_COMMANDS, self.params.command_timeout)
        self._order = StampOrder(self.params.command_timeout)
        self._per_message_parameters()
        self.wrench = ToolWrenchInput(diagnostic_prefix(self), self.params)
        self.wrist = self.params.wrist()
        # What a model is built from: the wrist's and the drive's (plant's) values; those of
        # the model in force are what a failed build or install sets back.
        self._model_keys = [n for n, spec in self.params.specs.items()
                            if WRIST in spec.rebuilds or DRIVE in spec.rebuilds]
        self._in_force = {n: self.params.values[n] for n in self._model_keys}
        self.model_swap = ModelSwap(self, self.params.values, self._make, self._install,
                                    lambda: dict(self._in_force))
        self.create_subscription(WrenchStamped, TOOL_WRENCH,
                                 self.guarded(self.tool_wrench_callback), COMMAND_QOS)
        self.create_service(Trigger, '~/reset_safe_stop',
                            self.guarded_service(self.reset_safe_stop_callback))
        guard_lifecycle_service(self)
        self._drive_state_setup()

    # ---------------------------------------------------------------------------------------
    # What the modes hold, read by the diagnostics and the tests

    @property
    def mode(self) -> str:
        """Give the drive's mode of model/drive_modes.py; inactive before configure."""
        return INACTIVE if self.modes is None else self.modes.mode

    @property
    def sim(self) -> Optional[WristSimulator]:
        """The simulated wrist, None before configure."""
        return None if self.modes is None else self.modes.sim

    @property
    def stops(self) -> int:
        """Controlled stops since configure."""
        return 0 if self.modes is None else self.modes.stops

    @property
    def resumes(self) -> int:
        """Rejoins of the commands after a stop, since configure."""
        return 0 if self.modes is None else self.modes.resumes

    @property
    def torque_saturated(self) -> List[int]:
        """Substeps of each drive at its torque limit since configure."""
        return self.stats.torque_saturated

    @property
    def speed_limited(self) -> List[int]:
        """Substeps of each drive at its speed limit since configure."""
        return self.stats.speed_limited

    # ---------------------------------------------------------------------------------------
    # Nothing escapes a callback: an exception latches the safe stop and is answered.

    def on_fault(self, reason: str) -> None:
        """Latch the safe stop on an exception a callback raised (NodeBase.guarded)."""
        self.faults += 1
        try:
            self.trip(reason)
        except Exception as exc:  # even the trip failed: keep the reason, stop advancing
            self.safe_stop.trip(f'{reason}; and the safe stop raised {exc!r}')
            if self.modes is not None:
                self.modes.mode = SAFE_STOP

    def trip(self, reason: str) -> None:
        """Latch the safe stop with `reason`: the wrist braked at its last safe position."""
        if self.modes is None:
            if self.safe_stop.trip(reason):
                self.log.error(f'SAFE STOP latched: {reason}')
                self.publish_drive_state()  # unconfigured, with the reason
            return
        self.modes.trip(reason, self.clock_seconds())
        self._resume_ticks()
        self._log_events()

    def _log_events(self) -> None:
        events, self.modes.events = self.modes.events, []
        logger = self.log
        for event in events:
            if not event.throttled:
                logger.error(event.text)
            elif event.level == 'error':  # one line a second per level (log_throttle.py)
                self.log_throttle.error('event.error', event.text)
            else:
                self.log_throttle.warning('event.warn', event.text)
        self.publish_drive_state()  # each mode change with an event (stops, the safe stop)

    # ---------------------------------------------------------------------------------------
    # Lifecycle

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the simulator at the initial position; create topics and timers."""
        try:
            self._build()
        except ValueError as exc:
            self.log.error(f'configure failed: {exc}')
            self.publish_drive_state()
            return TransitionCallbackReturn.FAILURE
        q0 = self.params.initial_position
        self.modes.reset(self.clock_seconds(), (q0[0], q0[1]))
        self._last_state_ns = None
        self._js_pub = self.create_lifecycle_publisher(JointState, JOINT_STATES, COMMAND_QOS)
        self._send_state = raw_sender(self._js_pub)
        self._sub = self.create_subscription(JointState, TORQUE_COMMANDS,
                                             self.guarded(self.torque_commands_callback),
                                             COMMAND_QOS, raw=True)
        self._timer = self._create_tick_timer()
        self._watchdog = self.create_timer(self.params.command_timeout / 4.0,
                                           self.guarded(self._watchdog_callback))
        self.diagnostics = DiagnosticsPublisher(self, self.params.diagnostics_rate,
                                                self._statuses, (TORQUE_COMMANDS, TOOL_WRENCH))
        self.publish_drive_state()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Accept commands; hold the current position until the first one (clears a latch)."""
        self._active = True
        cleared = self.modes.activate(self.clock_seconds())
        if cleared is not None:
            self.log.warn(f'safe stop cleared by activation (it held: {cleared})')
        self._resume_ticks()
        self.publish_drive_state()
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Refuse commands; the simulation pauses (brakes)."""
        self._active = False
        self.modes.deactivate()
        self.publish_drive_state()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop topics, timers and the simulator."""
        self._teardown()
        self.publish_drive_state()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Do the same as cleanup."""
        self._active = False
        self._teardown()
        self._finalized = True
        self.publish_drive_state()
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
        # A wrist build pending is dropped: installed now it would make a simulator for an
        # unconfigured node; configure builds from the values, the newest among them.
        self.model_swap.supersede()
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        if self._watchdog is not None:
            self.destroy_timer(self._watchdog)
            self._watchdog = None
        if self._sub is not None:
            self.destroy_subscription(self._sub)
            self._sub = None
        if self._js_pub is not None:
            self.destroy_lifecycle_publisher(self._js_pub)
            self._js_pub = None
        if self.diagnostics is not None:
            self.diagnostics.destroy()
            self.diagnostics = None
        self.modes = None

    # ---------------------------------------------------------------------------------------
    # Parameters and model

    def _build_envelope(self) -> DriveEnvelope:
        self.envelope = drive_envelope(self.wrist, self.params.values)
        return self.envelope

    def _limits(self) -> ModeLimits:
        p = self.params
        return ModeLimits(p.command_timeout, p.max_step, p.max_command_age, p.rejoin_velocity,
                          p.stop_acceleration, p.stop_jerk, 1.0 / p.rate)

    def _build(self) -> None:
        # Here, on the executor (configure): what a change asked for off the executor is
        # superseded, these values hold it too.
        wrist_pending = self.model_swap.pending
        self.model_swap.supersede()
        self._install(self._make(dict(self.params.values), wrist_pending))

    def _make(self, values: Dict[str, Any], wrist_changed: bool
              ) -> Tuple[MotorModel, Dict[str, Any]]:
        # (the model, the values it was built from); nothing changes
        return (build_motor_model(values, self._plant_wrist, wrist_changed),
                {n: values[n] for n in self._model_keys})

    def _install(self, made: Tuple[MotorModel, Dict[str, Any]]) -> None:
        # On the executor, between two cycles: the state carried over, assignments.
        built, values = made
        self.wrist, self.model, self.plant_spec = built.wrist, built.model, built.spec
        self.envelope = envelope = built.envelope
        sim = built.sim
        self.stats = DriveStatistics(self.params.rms_window)
        if built.resistible is not None:
            self.wrench.take_wrist(built.wrist.tool_length, built.resistible)
        if self.modes is None:
            self.modes = DriveModes(sim, envelope, self._limits(), self._load,
                                    self.stats.add_step, self.safe_stop)
        else:
            # Keep the state (and the sensor when it measures alike); swap model and drive.
            old = self.modes.sim
            keep_sensor(sim, old, built)
            sim.reset(old.t, old.true_position, old.true_velocity)
            self.modes.on_step = self.stats.add_step
            self.modes.rebind(sim, envelope)
        self._in_force = values

    def _load(self, position, velocity, now: float) -> Optional[Sequence[float]]:
        # The load's moment about O at the wrist's present tool direction, held over the
        # update (at most a few ms, as the real load changes slowly against it).
        if self.wrench.value is None or not self._plant_wrench:
            return None
        v = forward_motion_point(position, velocity, (0.0, 0.0))[0]
        return self.wrench.moment(v, self.wrist.tool_length, now)

    def _per_message_parameters(self) -> None:
        # What every command or update reads, kept as plain values (set again on a change).
        p = self.params
        self._stamp_window = (p.max_command_lead, p.max_command_age)
        self._plant_wrench = bool(p.plant_wrench)

    # What a parameter change rebuilds (Spec.rebuilds), one handler a group. Before configure
    # (no modes) there is nothing to rebuild: on_configure builds from the values then.

    def _wrist_changed(self) -> None:
        if self.modes is None:
            self.wrench.wrist_changed()  # configure builds the rest
            return
        # Built off the executor; the old model serves until it is installed whole.
        self.model_swap.request(dict(self.params.values), True)

    def _rebuild(self) -> None:
        # A drive parameter (the friction compensation a gate's set changes with the wrist,
        # the gains): built off the executor too, the old model serving until then. With a
        # wrist change pending (asked for by this set or earlier) this build holds it.
        if self.modes is not None:
            self.model_swap.request(dict(self.params.values), self.model_swap.pending)

    def _envelope_changed(self) -> None:
        if self.modes is not None:
            self.modes.envelope = self._build_envelope()

    def _mode_limits_changed(self) -> None:
        if self.modes is not None:
            self.modes.set_limits(self._limits())

    def _statistics_changed(self) -> None:
        self.stats = DriveStatistics(self.params.rms_window)
        if self.modes is not None:
            self.modes.on_step = self.stats.add_step

    def _tick_timer_changed(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = self._create_tick_timer()

    def _watchdog_changed(self) -> None:
        self.input.timeout = self._order.timeout = self.params.command_timeout
        if self._watchdog is not None:
            self.destroy_timer(self._watchdog)
            self._watchdog = self.create_timer(self.params.command_timeout / 4.0,
                                               self.guarded(self._watchdog_callback))

    def _wrench_timeout_changed(self) -> None:
        self.wrench.timeout_changed()

    def _diagnostics_rate_changed(self) -> None:
        if self.diagnostics is not None:
            self.diagnostics.set_rate(self.params.diagnostics_rate)

    # ---------------------------------------------------------------------------------------
    # Topics, timers, services

    def _create_tick_timer(self):
        return self.create_timer(1.0 / self.params.rate, self.guarded(self.timer_callback))

    def _resume_ticks(self) -> None:
        if self._timer is None and self._watchdog is not None:
            self._timer = self._create_tick_timer()

    def reset_safe_stop_callback(self, request: Trigger.Request,
                                 response: Trigger.Response) -> Trigger.Response:
        """Clear a latched safe stop (std_srvs/Trigger); the drives then hold and rejoin."""
        if not self.safe_stop.latched:
            response.success, response.message = True, 'no safe stop latched'
            return response
        if self.modes is None or not self._active:
            response.success = False
            response.message = f'not active ({self.mode}): activate to clear the safe stop'
            return response
        reason = self.modes.reset_safe_stop(self.clock_seconds())
        self._resume_ticks()
        self.log.warn(f'safe stop reset (it held: {reason})')
        self.publish_drive_state()
        response.success, response.message = True, f'safe stop cleared (it held: {reason})'
        return response

    def _publish_state(self, t: float, stamp: Stamp, stamp_ns: int, now: float,
                       first: bool = False) -> None:
        sim = self.modes.sim
        if not first and self._last_state_ns is not None and stamp_ns <= self._last_state_ns:
            # joint_states never go back in time (a command older than the state already
            # published, e.g. after a stop the wrist's clock ran ahead of the commands'), but
            # for the first command of a stream, answered as every command is: the holding
            # states before it were stamped on the node clock, it on its set-point's.
            self.unanswered += 1
            return
        self._last_state_ns = stamp_ns
        (q1, q2), (w1, w2) = sim.position, sim.velocity
        pos, vel = joint_state(q1, q2, w1, w2)
        tau1, tau2 = sim.torque
        effort = (tau1, tau2, 0.0, 0.0)
        data = joint_state_bytes(stamp, pos, vel, effort)
        self._send_state(data)
        self.published += 1
        self.stats.add_state(t, (tau1, tau2), (w1, w2))
        if self.downstream is not None:
            self.downstream(MeasuredState(stamp, pos, vel, effort), data, now)

    def tool_wrench_callback(self, msg: WrenchStamped) -> None:
        """Take the load at the tool tip (force [N], torque [N m], wrist_base) for the plant."""
        reason = self.wrench.update(msg, self.clock_seconds())
        if reason is not None:
            self.log_throttle.error('tool_wrench', f'tool_wrench refused: {reason}')

    def torque_commands_callback(self, data: bytes) -> None:
        """Advance the wrist to the serialized command's stamp, publish, adopt the command."""
        if self._active and self.modes is not None:
            self.take(torque_command_value(data), self.clock_seconds())

    def take(self, command: Union[TorqueCommand, Refusal], now: float) -> None:
        """Step one torque command (or the refusal its reading gave); publish joint_states.

        now [s]: the node clock. What the direct chain (runtime/direct_link.py) hands on.
        """
        modes = self.modes
        if not self._active or modes is None:
            return
        reason = command if type(command) is Refusal else self._command_reason(command, now)
        if reason is not None:
            self.refuse(self.input, 'torque_commands', reason)
            return
        stamp = command.stamp
        stamp_ns = self._order.checked_ns  # its stamp [ns], as _command_reason's check read it
        self._order.take(now)
        self.input.received(now)
        self.received += 1
        t = stamp_ns * 1e-9
        first = modes.command(t, self._values, self._acceleration, now)
        if modes.events:
            self._log_events()
        if first is None:  # the safe stop latched: the wrist is braked, the ticks report it
            self._resume_ticks()
            return
        self._publish_state(t, stamp, stamp_ns, now, first)
        if self._timer is not None:
            # Commands drive the simulation now: the tick timer would only check the timeout,
            # which the watchdog does at a quarter of the timeout instead. Destroyed, not
            # cancelled: a cancelled timer reset later under load sometimes stayed silent
            # with the EventsExecutor (test_faults_restart).
            self.destroy_timer(self._timer)
            self._timer = None

    def _command_reason(self, command: TorqueCommand, now: float) -> Optional[Refusal]:
        # Why a torque command is refused now [s], or None (then its values and acceleration
        # are in _values and _acceleration).
        if self.safe_stop.latched:
            return Refusal(f'safe stop latched ({self.safe_stop.reason})', SAFE_STOP_KIND)
        order = self._order.check(command.stamp, now)  # and its stamp [ns], for take
        t = self._order.checked_ns * 1e-9
        reason = stamp_window_reason(t, now, *self._stamp_window)
        if reason is not None:
            return reason
        if order is not None:  # the simulation cannot go back in time: dropped, not obeyed
            return order
        values = command.q + command.qd + command.tau
        reason, acc = self.modes.command_reason(t, values)
        if reason is not None:
            return reason
        self._values, self._acceleration = values, acc
        return None

    def _watchdog_callback(self) -> None:
        # Runs at command_timeout / 4: restart the tick timer once the commands are half a
        # timeout silent, so the timeout is detected by the tick as before (at `rate`).
        if self._timer is not None or not self._active or self.modes is None:
            return
        if self.modes.ticks_due(self.clock_seconds()):
            self._resume_ticks()

    def timer_callback(self) -> None:
        """Detect a command timeout; advance the wrist on its own while not commanded."""
        modes = self.modes
        if not self._active or modes is None:
            return
        now = self.clock_seconds()
        t = modes.tick(now)
        if modes.events:
            self._log_events()
        if t is not None:
            # Stamp = simulated time, on the set-point time base (node clock - transport delay).
            stamp_ns = int(round(t * 1e9))
            self._publish_state(t, divmod(stamp_ns, 1_000_000_000), stamp_ns, now)

    # ---------------------------------------------------------------------------------------
    # Diagnostics

    def _statuses(self, now: float) -> Sequence[Status]:
        name = diagnostic_prefix(self)
        out = []
        if self.modes is not None:
            out.extend(self.stats.statuses(name, self.modes.sim.drive.limits))
        out.append(self.wrench.report(now))
        mode = self.mode
        if mode == INACTIVE:
            out.append(status(self.input.name, OK, 'inactive: torque_commands not taken',
                              {'topic': TORQUE_COMMANDS}))
        elif mode == HOLDING:
            out.append(status(self.input.name, OK, 'waiting for the first command',
                              {'topic': TORQUE_COMMANDS}))
        else:
            out.append(self.input.report(now))
        if self.modes is None:
            level, message = OK, MODE_TEXT[INACTIVE]
        else:
            level, message = self.modes.describe(now)
        self.publish_drive_state()  # the mode changes no event reports (holding -> following)
        out.append(status(f'{name}: state', level, message,
                          {'mode': mode, 'stops': self.stops, 'resumes': self.resumes,
                           'commands': self.received, 'unanswered': self.unanswered,
                           'safe_stops': self.safe_stop.trips, 'faults': self.faults,
                           'safe_stop_reason': self.safe_stop.reason or ''}))
        return out

    # ---------------------------------------------------------------------------------------
    # The drive's state for the upstream nodes, and the node clock's jumps

    def _drive_state_setup(self) -> None:
        # drive_state from construction (unconfigured) on; the clock's jumps taken up.
        self._finalized = False
        self._drive_state = DriveStateTopic(self)
        self.publish_drive_state()
        # Kept: the handler is unregistered when the handle goes.
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-CLOCK_JUMP_BACK_NS),
                          on_clock_change=True), post_callback=self.guarded(self._clock_jumped))

    @property
    def drive_state(self) -> Tuple[str, str]:
        """Give (mode, reason) as drive_state says: the mode or lifecycle state, and the reason.

        The reason is that of a latched safe stop, whatever the mode (it holds inactive and
        unconfigured too; activation, ~/reset_safe_stop and configure clear it), else ''.
        """
        if self._finalized:
            mode = FINALIZED
        elif self.modes is None:
            mode = UNCONFIGURED
        else:
            mode = self.modes.mode
        return mode, (self.safe_stop.reason or '') if self.safe_stop.latched else ''

    def publish_drive_state(self) -> None:
        """Publish drive_state when the mode, the lifecycle state or the reason changed."""
        self._drive_state.publish(*self.drive_state)

    def _clock_jumped(self, jump: TimeJump) -> None:
        # The node clock went back (beyond CLOCK_JUMP_BACK_NS) or sim time was switched on or
        # off: the drives hold where they are, the next command starts a new stream.
        modes = self.modes
        if modes is None:
            return
        modes.clock_jumped(self.clock_seconds())
        self._last_state_ns = None  # the states of the new time line are published
        if self._active:
            self._resume_ticks()
        switched = jump.clock_change in (ClockChange.ROS_TIME_ACTIVATED,
                                         ClockChange.ROS_TIME_DEACTIVATED)
        what = ('sim time switched ' + ('on' if jump.clock_change
                                        == ClockChange.ROS_TIME_ACTIVATED else 'off')
                if switched else f'the node clock jumped by {jump.delta.nanoseconds * 1e-9:.3f} s')
        self.log.warn(f'{what}: the drives hold where they are; the next command starts a new '
                      'stream')
        self.publish_drive_state()


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run motor_node as its own process; configure and activate unless autostart is false."""
    def build():
        node = MotorNode()
        if node.params.autostart and trigger_transition(node, 'configure'):
            trigger_transition(node, 'activate')
        return [node]
    return run_main(build, args, [NODE_SPECS], __doc__.split('\n\n')[0])


if __name__ == '__main__':
    raise SystemExit(main())
