"""motor_node: the simulated harmonic drives and wrist (a lifecycle / managed node).

Subscribes `torque_commands` (sensor_msgs/JointState: actuator_1, actuator_2 commanded
position [rad], velocity [rad/s], feed-forward torque [N m]) and publishes `joint_states`
(all four joints: measured position [rad], velocity [rad/s]; effort = torque the drive
delivers at the joint [N m], passive joints 0).

The wrist's closed-chain forward dynamics run in model/simulator.py at `internal_rate` with
`integrator` (Heun at 1 kHz by default, chosen by its error: bench/plant.py), with
the drive servo (PD on position and velocity plus the feed-forward, friction compensation),
torque and speed saturation and gear friction of model/actuators.py.

Time base: the simulation runs on set-point time. A command stamped t_k advances the wrist from
the previous command's stamp to t_k following the previous command (position extrapolated at
its commanded rate, as a drive interpolates), then `joint_states` stamped t_k goes out: the
measured state at the set-point time, so tracking error pairs up by stamp and transport delay
does not enter the physics. Without commands (before the first one, or after a timeout) a
timer at `rate` advances the simulation on the node clock; the first command, stamped at its
tick and sent a little later, re-bases the resting wrist's time onto the commands' time.

Command timeout: when no command arrived for `command_timeout` s (node clock) while this
process could listen (after a stall of this process the silence counts from its end: commands
sent meanwhile are still queued, or not yet sent by a source in the same process), the drives
stop in a controlled way: a jerk-limited profile (`stop_acceleration`, `stop_jerk`) from the
reference's position and rate to rest, followed with the model's feed-forward so the wrist
holds against gravity; diagnostics report the input STALE and the state ERROR until commands
resume. When commands return after such a stop, the drives do not jump to them: the
reference is the commands plus an offset (wrist minus command, in position, rate and
acceleration) that a jerk-limited profile (`rejoin_velocity`, `stop_acceleration`,
`stop_jerk`) brings to zero, with the model's feed-forward of the blended motion; the state
reports the rejoin (WARN) and then follows (OK). Commands are only accepted while the node is
active.
"""

import math
from typing import List, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from ..model.actuators import DriveLimits, DriveModel, Friction, RmsWindow, ServoGains
from ..model.actuators import PositionProfile, stop_profile
from ..model.dynamics import WristModel
from ..model.kinematics import ACTUATOR_NAMES, forward_motion_point
from ..model.simulator import CommandReference, joint_state, StopReference, WristSimulator
from .diagnostics import DiagnosticsPublisher, ERROR, InputMonitor, OK, status, WARN
from .messages import COMMAND_QOS, joint_state_bytes, JOINT_STATES, run_main, Stamp
from .messages import read_torque_command_data, stamp_pair_nanoseconds, stamp_pair_seconds
from .messages import StampOrder, TOOL_WRENCH
from .messages import TORQUE_COMMANDS
from .parameters import DIAGNOSTICS_RATE, NodeParameters, Spec
from .wrench import ToolWrenchInput, WRENCH_PARAMETERS, WRENCH_SPECS

SPECS = (
    Spec('rate', 1000.0, 'Simulation tick and joint_states rate without commands [Hz]',
         1.0, 10000.0),
    Spec('internal_rate', 1000.0, 'Integration and drive servo rate [Hz]', 1000.0, 100000.0),
    Spec('integrator', 'rk2', 'Integration method of the simulated wrist (rk2: Heun)',
         choices=('rk2', 'rk4', 'euler')),
    Spec('kp', 400.0, 'Drive position gain [N m/rad] (26 Hz, critically damped with the '
         "default wrist's ~0.015 kg m^2 at the joint)", 0.0, 1.0e6),
    Spec('kd', 5.0, 'Drive velocity gain [N m s/rad]', 0.0, 1.0e5),
    Spec('feed_forward', True, 'Add the feed-forward torque of torque_commands'),
    Spec('plant_wrench', True,
         'Apply tool_wrench to the simulated wrist, as the cutting load acts on the real one'),
    Spec('friction.viscous', 0.05, 'Gear viscous friction [N m s/rad]', 0.0, 100.0),
    Spec('friction.coulomb', 0.3, 'Gear Coulomb friction [N m]', 0.0, 100.0),
    Spec('friction.smoothing_speed', 0.01,
         'Speed over which the Coulomb friction builds up (tanh) [rad/s]', 1e-5, 10.0),
    Spec('friction_compensation', True,
         'Drive adds its identified friction model (the friction.* values) as feed-forward'),
    Spec('speed_limit_gain', 50.0, 'Gain of the speed limiter on max joint speed [N m s/rad]',
         0.0, 1.0e4),
    Spec('command_timeout', 0.05,
         'No torque_commands for this long [s] (node clock) starts a controlled stop',
         0.001, 60.0),
    Spec('stop_acceleration', 20.0, 'Deceleration limit of the controlled stop [rad/s^2]',
         0.01, 1.0e4),
    Spec('stop_jerk', 400.0, 'Jerk limit of the controlled stop [rad/s^3]', 0.01, 1.0e6),
    Spec('rejoin_velocity', 2.0, 'Commands resuming after a stop: rate limit of the catch-up '
         'onto them [rad/s] (its acceleration and jerk are the stop limits)', 0.01, 100.0),
    Spec('max_step', 0.1, 'Longest simulated interval per update [s]; a longer gap in the '
         'set-point time is a time jump (state held)', 0.001, 10.0),
    Spec('initial_position', [0.0, 0.0], 'Actuator angles at configure [rad]', -1.5, 1.5, 2),
    Spec('rms_window', 1.0, 'Window of the delivered RMS torque [s]', 0.01, 3600.0),
    DIAGNOSTICS_RATE,
    Spec('autostart', True, 'main(): configure and activate at start'),
)

FOLLOWING, HOLDING, STOPPING, STOPPED, INACTIVE = (
    'following commands', 'holding (no command yet)', 'command timeout: stopping',
    'stopped after command timeout, holding', 'inactive')
RESUMING = 'commands resumed: rejoining them'
COMMANDED = (FOLLOWING, RESUMING)


class _Hold:
    """Reference holding a position with a constant (gravity) feed-forward."""

    def __init__(self, q, tau) -> None:
        self.value = (q[0], q[1], 0.0, 0.0, tau[0], tau[1])

    def at(self, t: float):
        return self.value


class _Rejoin:
    """Reference rejoining the commands: command + an offset a profile brings to zero.

    Feed-forward: the command's own torque (it may carry a tool load the motor cannot know)
    plus the model's difference between the blended motion and the commanded one.
    """

    def __init__(self, command: CommandReference, start: float, profile: PositionProfile,
                 point) -> None:
        self.command, self.start, self.profile, self.point = command, start, profile, point
        # What the acceleration estimate and a new stop read from the current reference.
        self.stamp, self.qd, self.qdd = command.stamp, command.qd, command.qdd

    @property
    def end(self) -> float:
        return self.start + self.profile.duration

    def at(self, t: float):
        q1, q2, w1, w2, f1, f2 = self.command.at(t)
        (e1, e2), (ed1, ed2), (edd1, edd2) = self.profile.at_time(t - self.start)
        a1, a2 = self.command.qdd
        r1, r2, rd1, rd2 = q1 + e1, q2 + e2, w1 + ed1, w2 + ed2
        b1, b2 = self.point.inverse(r1, r2, rd1, rd2, a1 + edd1, a2 + edd2)
        c1, c2 = self.point.inverse(q1, q2, w1, w2, a1, a2)
        return r1, r2, rd1, rd2, f1 + b1 - c1, f2 + b2 - c2


class MotorNode(LifecycleNode):
    """Simulated harmonic drives of the two actuators and the wrist they move."""

    def __init__(self, node_name: str = 'motor_node', **kwargs) -> None:
        """Declare parameters (configuration happens in on_configure)."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS + WRENCH_SPECS,
                                     on_change=self._parameters_changed)
        self.mode = INACTIVE
        self.sim: Optional[WristSimulator] = None
        self._active = False
        self._js_pub = None
        self._sub = None
        self._timer = None  # the tick timer; None while commands flow
        self._last_check = -math.inf  # node clock [s] of the last command-timeout check
        self._listen_from = -math.inf  # end of this process's last stall [s] (see _silence)
        self._afresh_for: Optional[float] = None  # the command that stall was granted for
        self._watchdog = None
        self.diagnostics = None
        self.torque_saturated = [0, 0]  # substeps since configure
        self.speed_limited = [0, 0]
        self.published = 0
        self.received = 0
        self.stops = 0
        self.resumes = 0
        self.input = InputMonitor(f'{self.get_name()}: torque_commands input',
                                  TORQUE_COMMANDS, self.params['command_timeout'])
        self._order = StampOrder(self.params['command_timeout'])
        self.wrench = ToolWrenchInput(self.get_name(), self.params)
        self.create_subscription(WrenchStamped, TOOL_WRENCH, self.tool_wrench_callback,
                                 COMMAND_QOS)

    # ---------------------------------------------------------------------------------------
    # Lifecycle

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the simulator at the initial position; create topics and timers."""
        try:
            self._build()
        except ValueError as exc:
            self.get_logger().error(f'configure failed: {exc}')
            return TransitionCallbackReturn.FAILURE
        q0 = self.params['initial_position']
        self.sim.reset(self._clock_seconds(), (q0[0], q0[1]))
        self._reference = self._hold_reference()
        self._js_pub = self.create_lifecycle_publisher(JointState, JOINT_STATES, COMMAND_QOS)
        self._sub = self.create_subscription(JointState, TORQUE_COMMANDS,
                                             self.torque_commands_callback, COMMAND_QOS,
                                             raw=True)
        self._timer = self.create_timer(1.0 / self.params['rate'], self.timer_callback)
        self._watchdog = self.create_timer(self.params['command_timeout'] / 4.0,
                                           self._watchdog_callback)
        self.diagnostics = DiagnosticsPublisher(self, self.params['diagnostics_rate'],
                                                self._statuses)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Accept commands; hold the current position until the first one."""
        self._active = True
        self._enter_hold(HOLDING)
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Refuse commands; the simulation pauses (brakes)."""
        self._active = False
        self.mode = INACTIVE
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop topics, timers and the simulator."""
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Do the same as cleanup."""
        self._active = False
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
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
            self.destroy_timer(self.diagnostics.timer)
            self.destroy_publisher(self.diagnostics.pub)
            self.diagnostics = None
        self.sim = None
        self.mode = INACTIVE

    # ---------------------------------------------------------------------------------------
    # Parameters and model

    def _drive(self) -> DriveModel:
        p = self.params
        friction = Friction(p['friction.viscous'], p['friction.coulomb'],
                            p['friction.smoothing_speed'])
        return DriveModel(DriveLimits.from_parameters(self.wrist.actuators),
                          ServoGains(p['kp'], p['kd']), friction, bool(p['feed_forward']),
                          friction if p['friction_compensation'] else Friction(),
                          p['speed_limit_gain'])

    def _build(self) -> None:
        self.wrist = self.params.wrist()
        self.model = WristModel.from_parameters(self.wrist)
        drive = self._drive()
        if self.sim is None:
            self.sim = WristSimulator(self.model, drive, self.params['internal_rate'],
                                      method=self.params['integrator'])
        else:
            # Keep the state; swap the model and the drive.
            state = (self.sim.t, self.sim.position, self.sim.velocity)
            self.sim = WristSimulator(self.model, drive, self.params['internal_rate'],
                                      method=self.params['integrator'])
            self.sim.reset(state[0], state[1], state[2])
        self.rms = [RmsWindow(self.params['rms_window']) for _ in range(2)]
        self._period_peak = [0.0, 0.0]
        self._period_speed = [0.0, 0.0]
        self._period_sat = [0, 0]
        self._period_lim = [0, 0]

    def _parameters_changed(self, names: List[str]) -> None:
        self.input.timeout = self._order.timeout = self.params['command_timeout']
        self.wrench.parameters_changed()
        if self.sim is not None and any(n not in ('command_timeout', 'autostart', 'rate',
                                                  'diagnostics_rate', 'plant_wrench')
                                        and n not in WRENCH_PARAMETERS for n in names):
            self._build()
            if self.mode in (HOLDING, STOPPED):
                self._reference = self._hold_reference()
        if 'rate' in names and self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / self.params['rate'], self.timer_callback)
        if 'command_timeout' in names and self._watchdog is not None:
            self.destroy_timer(self._watchdog)
            self._watchdog = self.create_timer(self.params['command_timeout'] / 4.0,
                                               self._watchdog_callback)
        if 'diagnostics_rate' in names and self.diagnostics is not None:
            self.diagnostics.set_rate(self.params['diagnostics_rate'])

    # ---------------------------------------------------------------------------------------
    # Simulation

    def _clock_seconds(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _hold_reference(self) -> _Hold:
        q = self.sim.position
        return _Hold(q, self.sim.point.inverse(q[0], q[1], 0.0, 0.0, 0.0, 0.0))

    def _enter_hold(self, mode: str) -> None:
        self.mode = mode
        self._resume_ticks()
        self._reference = self._hold_reference()
        # Autonomous time: node clock, continuing from the simulation's own time.
        self._offset = self._clock_seconds() - self.sim.t

    def _advance(self, t_end: float) -> None:
        sim = self.sim
        if t_end - sim.t > self.params['max_step']:
            # A gap longer than max_step (paused clock, first command of a new run): jump.
            sim.t = t_end
            return
        ext = None
        if self.wrench.value is not None and self.params['plant_wrench']:
            # The load's moment about O at the wrist's present tool direction, held over the
            # update (at most a few ms, as the real load changes slowly against it).
            (q1, q2), (w1, w2) = sim.position, sim.velocity
            v = forward_motion_point((q1, q2), (w1, w2), (0.0, 0.0))[0]
            ext = self.wrench.moment(v, self.wrist.tool_length, self._clock_seconds())
        report = sim.advance(t_end, self._reference, ext)
        for i in range(2):
            self._period_sat[i] += report.torque_saturated[i]
            self._period_lim[i] += report.speed_limited[i]
            self.torque_saturated[i] += report.torque_saturated[i]
            self.speed_limited[i] += report.speed_limited[i]

    def _publish_state(self, t: float, stamp: Stamp) -> None:
        sim = self.sim
        (q1, q2), (w1, w2) = sim.position, sim.velocity
        pos, vel = joint_state(q1, q2, w1, w2)
        tau1, tau2 = sim.torque
        self._js_pub.publish(joint_state_bytes(stamp, pos, vel, (tau1, tau2, 0.0, 0.0)))
        self.published += 1
        for i, tau, w in ((0, tau1, w1), (1, tau2, w2)):
            self.rms[i].add(t, tau)
            if abs(tau) > self._period_peak[i]:
                self._period_peak[i] = abs(tau)
            if abs(w) > self._period_speed[i]:
                self._period_speed[i] = abs(w)

    def tool_wrench_callback(self, msg: WrenchStamped) -> None:
        """Take the load at the tool tip (force [N], torque [N m], wrist_base) for the plant."""
        reason = self.wrench.update(msg, self._clock_seconds())
        if reason is not None:
            self.get_logger().error(f'tool_wrench refused: {reason}', throttle_duration_sec=1.0)

    def torque_commands_callback(self, data: bytes) -> None:
        """Advance the wrist to the serialized command's stamp, publish, adopt the command."""
        if not self._active or self.sim is None:
            return
        now = self._clock_seconds()
        reason, stamp, values = read_torque_command_data(data, ACTUATOR_NAMES)
        if reason is None:
            stamp_ns = stamp_pair_nanoseconds(stamp)
            # The simulation cannot go back in time: a late command is dropped, not obeyed.
            reason = self._order.reason(stamp_ns, now)
        if reason is not None:
            self.input.reject(reason)
            self.get_logger().error(f'torque_commands refused: {reason}',
                                    throttle_duration_sec=1.0)
            return
        self._order.accept(stamp_ns, now)
        self.input.received(now)
        self.received += 1
        t = stamp_pair_seconds(stamp)
        ref = self._reference
        if self.mode == HOLDING and t < self.sim.t:
            # The first command: the wrist held at rest on the node clock, and the command
            # (stamped at its tick, sent a little later) is behind that. Re-based onto the
            # commands' time, or the drives would ignore them until it caught up. (The holding
            # states' stamps were node time: joint_states steps back once, by that lag.)
            self.sim.t = t
        if self.mode in COMMANDED and t - ref.stamp > self.input.timeout:
            # A gap in the stream's own time (its source skipped ticks, e.g. after a stall of
            # this very process): no command covered it, so the drives stop as they would
            # have, from a timeout after the last command, and then rejoin this one.
            self._brake(ref.stamp + self.input.timeout,
                        f'a gap of {t - ref.stamp:.3f} s in the torque_commands stamps')
            while t - self.sim.t > self.params['max_step']:  # a long gap: integrated through
                self._advance(self.sim.t + self.params['max_step'])
        self._advance(t)
        if self.mode == STOPPING and t >= self._reference.end:
            self.mode = STOPPED
        self._publish_state(t, stamp)
        # Acceleration from the last two commands (torque_commands carry none): a second
        # order extrapolation between commands and a continuous start of a timeout stop.
        acc = (0.0, 0.0)
        ref = self._reference
        if self.mode in COMMANDED and 0.0 < t - ref.stamp <= self.params['max_step']:
            dt = t - ref.stamp
            acc = ((values[2] - ref.qd[0]) / dt, (values[3] - ref.qd[1]) / dt)
        command = CommandReference(t, values[0:2], values[2:4], values[4:6], acc)
        if self.mode in (STOPPING, STOPPED):
            self._start_rejoin(t, command)
        elif self.mode == RESUMING and t < ref.end:
            self._reference = _Rejoin(command, ref.start, ref.profile, self.sim.point)
        else:
            self._reference = command
            self.mode = FOLLOWING
        if self._timer is not None:
            # Commands drive the simulation now: the tick timer would only check the timeout,
            # which the watchdog does at a quarter of the timeout instead. Destroyed, not
            # cancelled: a cancelled timer reset later under load sometimes stayed silent
            # with the EventsExecutor (test_faults_restart).
            self.destroy_timer(self._timer)
            self._timer = None

    def _resume_ticks(self) -> None:
        if self._timer is None and self._watchdog is not None:
            self._timer = self.create_timer(1.0 / self.params['rate'], self.timer_callback)

    def _silence(self, now: float) -> float:
        # How long [s] the commands have been silent while this process could listen (inf
        # before the first). A check that itself comes late (by over half a timeout) means
        # this process stalled, and commands sent meanwhile may wait in its queue or, in one
        # process, not be sent yet: the silence is counted afresh from the end of the stall,
        # once per command (a process late at every check still stops, a timeout later).
        last = self.input.last
        if (last is not None and last != self._afresh_for
                and now - self._last_check > 0.5 * self.input.timeout):
            self._listen_from, self._afresh_for = now, last
        self._last_check = now
        return math.inf if last is None else now - max(last, self._listen_from)

    def _watchdog_callback(self) -> None:
        # Runs at command_timeout / 4: restart the tick timer once the commands are half a
        # timeout silent, so the timeout is detected by the tick as before (at `rate`).
        if self._timer is not None or not self._active or self.sim is None:
            return
        silence = self._silence(self._clock_seconds())
        if self.mode not in COMMANDED or silence > 0.5 * self.input.timeout:
            self._resume_ticks()

    def _start_rejoin(self, t: float, command: CommandReference) -> None:
        # The wrist rests where the stop left it, the commands are elsewhere by now: catch up
        # within the stop limits instead of a step the servo would answer at peak torque.
        sim, p = self.sim, self.params
        q1, q2, w1, w2, _, _ = command.at(t)
        offset = (sim.position[0] - q1, sim.position[1] - q2)
        rate = (sim.velocity[0] - w1, sim.velocity[1] - w2)
        acc = (-command.qdd[0], -command.qdd[1])
        profile = PositionProfile(offset, rate, acc, p['rejoin_velocity'],
                                  p['stop_acceleration'], p['stop_jerk'])
        self._reference = _Rejoin(command, t, profile, sim.point)
        self.mode = RESUMING
        self.resumes += 1
        self.get_logger().warn(
            f'torque_commands resumed after the controlled stop: rejoining them from an offset '
            f'of {[round(x, 4) for x in offset]} rad in {profile.duration:.3f} s')

    def timer_callback(self) -> None:
        """Detect a command timeout; advance the wrist on its own while not commanded."""
        if not self._active or self.sim is None:
            return
        now = self._clock_seconds()
        if self.mode in COMMANDED:
            if self._silence(now) <= self.input.timeout:
                return
            self._start_stop(now)
        t = now - self._offset
        self._advance(t)
        if self.mode == STOPPING and t >= self._reference.end:
            self.mode = STOPPED
        # Stamp = simulated time, on the set-point time base (node clock - transport delay).
        self._publish_state(t, divmod(int(round(t * 1e9)), 1_000_000_000))

    def _start_stop(self, now: float) -> None:
        # Map the node clock onto set-point time with the last command's transport delay,
        # follow the last command up to the detection, then brake from the reference state.
        self._offset = self.input.last - self._reference.stamp
        self._brake(now - self._offset, f'no torque_commands for {now - self.input.last:.3f} s')

    def _brake(self, t: float, why: str) -> None:
        # Follow the reference up to set-point time t, then stop from its state there.
        ref = self._reference
        self._advance(t)
        q1, q2, w1, w2, _, _ = ref.at(t)
        limits = self.params
        profile = stop_profile((q1, q2), (w1, w2), ref.qdd, limits['stop_acceleration'],
                               limits['stop_jerk'])
        self._reference = StopReference(t, profile, self.sim.point)
        self.mode = STOPPING
        self.stops += 1
        self.get_logger().error(
            f'{why}: controlled stop from {[round(w1, 3), round(w2, 3)]} rad/s in '
            f'{profile.duration:.3f} s')

    # ---------------------------------------------------------------------------------------
    # Diagnostics

    def _statuses(self, now: float) -> Sequence[DiagnosticStatus]:
        name = self.get_name()
        out = []
        if self.sim is not None:
            limits = self.sim.drive.limits
            for i, act in enumerate(ACTUATOR_NAMES):
                peak, sat = self._period_peak[i], self._period_sat[i]
                level = ERROR if sat else OK
                out.append(status(
                    f'{name}: {act} torque', level,
                    f'torque saturated at {limits.max_torque:.4g} N m' if sat
                    else 'torque within limits',
                    {'value': peak, 'limit': limits.max_torque,
                     'margin': limits.max_torque - peak, 'saturated_substeps': sat,
                     'saturated_substeps_total': self.torque_saturated[i], 'unit': 'N m'}))
                rms = self.rms[i].value
                out.append(status(
                    f'{name}: {act} torque_rms', WARN if rms > limits.continuous_torque else OK,
                    'RMS torque above the continuous rating' if rms > limits.continuous_torque
                    else 'RMS torque within the continuous rating',
                    {'value': rms, 'limit': limits.continuous_torque,
                     'margin': limits.continuous_torque - rms, 'unit': 'N m'}))
                speed, lim = self._period_speed[i], self._period_lim[i]
                level = (ERROR if lim or speed > limits.max_speed
                         else WARN if speed > limits.nominal_speed else OK)
                out.append(status(
                    f'{name}: {act} speed', level,
                    'speed limited at max speed' if level == ERROR
                    else 'speed above nominal' if level == WARN else 'speed within limits',
                    {'value': speed, 'limit': limits.max_speed,
                     'margin': limits.max_speed - speed, 'warn_limit': limits.nominal_speed,
                     'speed_limited_substeps': lim,
                     'speed_limited_substeps_total': self.speed_limited[i], 'unit': 'rad/s'}))
                self._period_peak[i] = self._period_speed[i] = 0.0
                self._period_sat[i] = self._period_lim[i] = 0
        out.append(self.wrench.report(now))
        out.append(self.input.report(now) if self.mode != HOLDING else status(
            self.input.name, OK, 'waiting for the first command', {'topic': TORQUE_COMMANDS}))
        level = (ERROR if self.mode in (STOPPING, STOPPED)
                 else WARN if self.mode == RESUMING else OK)
        out.append(status(f'{name}: state', level, self.mode,
                          {'mode': self.mode, 'stops': self.stops, 'resumes': self.resumes,
                           'commands': self.received}))
        return out


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run motor_node as its own process; configure and activate unless autostart is false."""
    def build():
        node = MotorNode()
        if node.params['autostart']:
            node.trigger_configure()
            node.trigger_activate()
        return [node]
    return run_main(build, args)


if __name__ == '__main__':
    raise SystemExit(main())
