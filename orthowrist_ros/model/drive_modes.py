"""The drive's modes: what the simulated drives follow, and when they stop, rejoin or brake.

Plain Python, no ROS; every time [s] is passed in. Two time bases meet here: set-point time
(the commands' stamps, the simulation's own time while commands flow) and the node clock
(`now`). While the drives run on their own (holding, stopping, stopped, safe stop) the
simulation time is `now - offset`.

The modes (`DriveModes.mode`) and their transitions:
- inactive -> holding (activate): hold the present position with the gravity feed-forward;
- holding / stopped -> following / rejoining (a command): the first command re-bases a resting
  wrist onto the commands' time; after a stop the drives rejoin the commands through an offset
  a jerk-limited profile brings to zero, instead of a step;
- following / rejoining -> stopping (no command for `timeout`, or a gap of more than `timeout`
  in the commands' stamps): a jerk-limited stop from the reference's state; stopping ->
  stopped at its end;
- any -> safe stop (a simulated state outside the envelope, a failed step, a fault the node
  reports): the wrist is braked at its last safe position, at rest; holding after a reset.
What a transition has to say is queued in `events` for the node to log.
"""

import math
from typing import Callable, List, NamedTuple, Optional, Sequence, Tuple

from ..interface import BEYOND_BOUND, ERROR, OK, Refusal, WARN
from .drive_envelope import DriveEnvelope, SafeStopLatch
from .references import HoldReference, plan_rejoin, plan_stop, RejoinReference
from .simulator import CommandReference, WristSimulator
from .watchdog import CommandWatchdog

Pair = Tuple[float, float]

FOLLOWING, HOLDING, STOPPING, STOPPED = 'following', 'holding', 'stopping', 'stopped'
INACTIVE, RESUMING, SAFE_STOP = 'inactive', 'rejoining', 'safe_stop'
# What the state status says of each mode.
MODE_TEXT = {
    FOLLOWING: 'following commands', HOLDING: 'holding (no command yet)',
    STOPPING: 'command timeout: stopping', STOPPED: 'stopped after command timeout, holding',
    INACTIVE: 'inactive', RESUMING: 'commands resumed: rejoining them',
    SAFE_STOP: 'safe stop latched'}
COMMANDED = (FOLLOWING, RESUMING)
RESTING = (HOLDING, STOPPED)
SAFE_STOP_KIND = 'safe_stop'  # refusal class of commands while the safe stop is latched
# Over a gap in the stamps, a position step may differ from what the two commands' rates give
# by at most this many periods of the stream (its shortest recent stamp gap, at least the
# nominal period) at the envelope's rate bound, however far apart their stamps are.
STEP_PERIODS = 3
# The learnt period relaxes by this factor per command, so one short gap (a burst, a faster
# start) does not narrow the window of the stream for good.
PERIOD_RELAX = 1.05


class ModeLimits(NamedTuple):
    """The limits the modes plan and detect with (motor_node's parameters of the same names)."""

    timeout: float  # command_timeout: silence [s] that starts a stop
    max_step: float  # longest simulated interval per update [s]; longer is a time jump
    max_command_age: float  # the longest gap [s] integrated through before a jump
    rejoin_velocity: float  # rate limit of the rejoin's offset [rad/s]
    stop_acceleration: float  # [rad/s^2], of the stop and the rejoin
    stop_jerk: float  # [rad/s^3], of the stop and the rejoin
    period: float = 0.0  # the nominal command period [s] (1 / rate): the step window's floor


class Event(NamedTuple):
    """What a transition reports, for the node's log.

    level: 'warn' or 'error'; throttled: whether a repetition within a second may be dropped
    (stops and rejoins; never the safe stop).
    """

    level: str
    text: str
    throttled: bool


Load = Callable[[Pair, Pair, float], Optional[Sequence[float]]]


def _no_load(position: Pair, velocity: Pair, now: float) -> None:
    return None


class DriveModes:
    """The drives' reference and mode over a simulated wrist (constant limits, changing state).

    `load(position, velocity, now)` gives the external moment on the wrist at its present state
    (or None); `on_step(torque_saturated, speed_limited)` receives each update's counts.
    """

    def __init__(self, sim: WristSimulator, envelope: DriveEnvelope, limits: ModeLimits,
                 load: Load = _no_load,
                 on_step: Optional[Callable[[Sequence[int], Sequence[int]], None]] = None,
                 safe_stop: Optional[SafeStopLatch] = None) -> None:
        """Drive `sim` inside `envelope` with `limits`; inactive until `activate`.

        `safe_stop` is the latch to share (the node's, which outlives a rebuild), or a new one.
        """
        self.sim, self.envelope, self.limits = sim, envelope, limits
        self.load, self.on_step = load, on_step
        self.safe_stop = SafeStopLatch() if safe_stop is None else safe_stop
        self.watchdog = CommandWatchdog(limits.timeout)
        self.mode = INACTIVE
        self.reference = self.hold_reference()
        self.offset = 0.0  # node clock - simulation time while the drives run on their own
        self.safe = sim.position  # the last position known inside the envelope
        self.stops = 0
        self.resumes = 0  # rejoins after a stop
        self.takeups = 0  # blends onto a first command that is not where the wrist rests
        self.period: Optional[float] = None  # the stream's recent shortest stamp gap [s]
        self.events: List[Event] = []

    # ---------------------------------------------------------------------------------------
    # Set-up

    def set_limits(self, limits: ModeLimits) -> None:
        """Adopt new limits (the watchdog's timeout with them)."""
        self.limits = limits
        self.watchdog.timeout = limits.timeout

    def rebind(self, sim: WristSimulator, envelope: DriveEnvelope) -> None:
        """Drive another simulator and envelope (rebuilt parameters); a rest is held anew."""
        self.sim, self.envelope = sim, envelope
        if self.mode in RESTING:
            self.reference = self.hold_reference()

    def reset(self, t: float, q: Pair) -> None:
        """Put the wrist at rest at actuator angles q [rad] at time t [s]; clear the latch."""
        self.sim.reset(t, q)
        self.safe_stop.reset()
        self.safe = (q[0], q[1])
        self.reference = self.hold_reference()

    def hold_reference(self) -> HoldReference:
        """Hold the present position with the model's (gravity) feed-forward."""
        q = self.sim.position
        return HoldReference(q, self.sim.point.inverse(q[0], q[1], 0.0, 0.0, 0.0, 0.0))

    def hold(self, mode: str, now: float) -> None:
        """Hold at rest in `mode` (holding or stopped) on the node clock from now [s]."""
        self.mode = mode
        self.reference = self.hold_reference()
        self.offset = now - self.sim.t

    def activate(self, now: float) -> Optional[str]:
        """Hold until the first command; clear a latch and return the reason it held."""
        cleared = self.safe_stop.reset()
        self.hold(HOLDING, now)
        return cleared

    def deactivate(self) -> None:
        """Stop taking commands; the simulation pauses."""
        self.mode = INACTIVE

    def reset_safe_stop(self, now: float) -> Optional[str]:
        """Clear the latch (the reason it held is returned); commands are then rejoined."""
        reason = self.safe_stop.reset()
        self.hold(STOPPED, now)
        return reason

    # ---------------------------------------------------------------------------------------
    # Commands

    def command_reason(self, t: float, values: Sequence[float]
                       ) -> Tuple[Optional[Refusal], Pair]:
        """Check a command stamped t [s] (q1, q2, qd1, qd2, tau1, tau2) against the envelope.

        Return (the Refusal or None, the acceleration [rad/s^2] the last two commands imply,
        zero unless following within max_step).
        """
        acc, step = (0.0, 0.0), None
        ref = self.reference
        dt = t - ref.stamp if self.mode in COMMANDED else 0.0
        if 0.0 < dt <= self.limits.max_step:
            acc = ((values[2] - ref.qd[0]) / dt, (values[3] - ref.qd[1]) / dt)
            if dt <= self.limits.timeout:  # (a longer gap is a stop and a rejoin)
                period = max(self.limits.period, self.period or 0.0)
                window = dt if period <= 0.0 else min(dt, STEP_PERIODS * period)
                step = ((values[0] - ref.q[0]) / dt, (values[1] - ref.q[1]) / dt)
                if window < dt:
                    refused = self._step_reason(values, dt, window)
                    if refused is not None:
                        return refused, acc
        return self.envelope.command_reason(values[0:2], values[2:4], values[4:6], acc,
                                            step), acc

    def _step_reason(self, values: Sequence[float], dt: float, window: float
                     ) -> Optional[Refusal]:
        # A gap of several periods: a stream that skipped commands moved as its rates say
        # (the trapezoid of the two rates over the gap); one from a second source, stamped
        # ahead inside the stamp window, can be anywhere. The step may differ from what the
        # rates give by what the rate bound covers in a few periods, however long the gap.
        ref, bound = self.reference, self.envelope.max_rate * window
        for i in (0, 1):
            change = values[i] - ref.q[i]
            off = change - 0.5 * (ref.qd[i] + values[2 + i]) * dt
            if not abs(off) <= bound:
                return Refusal(
                    f'actuator_{i + 1} position steps {change:.6g} rad in {dt * 1e3:.3f} ms '
                    f'from the last command, {off:.6g} rad off what the two rates give: more '
                    f'than {self.envelope.max_rate:.6g} rad/s over {STEP_PERIODS} periods of '
                    f'the stream ({window * 1e3:.3f} ms) allow (a second source on '
                    'torque_commands?)', BEYOND_BOUND)
        return None

    def command(self, t: float, values: Sequence[float], acc: Pair, now: float
                ) -> Optional[bool]:
        """Advance the wrist to a checked command's stamp t [s] and adopt the command.

        Return None when the update latched the safe stop (no state to publish), else whether
        the command is the first after holding (answered even if its stamp goes back).
        """
        self.watchdog.received(now)
        sim, limits, ref = self.sim, self.limits, self.reference
        first = self.mode == HOLDING
        if self.mode in COMMANDED and 0.0 < t - ref.stamp <= limits.timeout:
            gap = t - ref.stamp
            self.period = gap if self.period is None else min(PERIOD_RELAX * self.period, gap)
        elif self.mode not in COMMANDED:
            self.period = None  # a new stream: its period is learnt anew
        if self.mode in RESTING and t < sim.t:
            # The wrist rests on the node clock and the command (stamped at its tick, sent a
            # little later) is behind that: re-based onto the commands' time (exact at rest),
            # or the drives would ignore them until it caught up.
            sim.t = t
        if self.mode in COMMANDED and t - ref.stamp > limits.timeout:
            # A gap in the stream's own time (its source skipped ticks, e.g. after a stall of
            # this very process): no command covered it, so the drives stop as they would
            # have, from a timeout after the last command, and then rejoin this one.
            self._brake(ref.stamp + limits.timeout,
                        f'a gap of {t - ref.stamp:.3f} s in the torque_commands stamps', now)
            step = limits.max_step
            # Integrated through in at most max_command_age / max_step slices, then jumped.
            for _ in range(int(limits.max_command_age / step) + 2):
                if not t - sim.t > step:
                    break
                self.advance(sim.t + step, now)
        if not self.advance(t, now):
            return None
        if self.mode == STOPPING and t >= self.reference.end:
            self.mode = STOPPED
        clamp = self.envelope.clamp_torque
        command = CommandReference(t, values[0:2], values[2:4],
                                   (clamp(values[4]), clamp(values[5])), acc)
        ref = self.reference
        if self.mode in (STOPPING, STOPPED) or first:
            self._start_rejoin(t, command, first)
        elif self.mode == RESUMING and t < ref.end:
            self.reference = RejoinReference(ref.own, command, ref.start, ref.profile,
                                             sim.point)
        else:
            self.reference = command
            self.mode = FOLLOWING
        self.safe = sim.position
        return first

    # ---------------------------------------------------------------------------------------
    # The drives on their own

    def ticks_due(self, now: float) -> bool:
        """Whether the tick timer must run at now [s]: not commanded, or half a timeout silent."""
        silence = self.watchdog.silence(now)
        return self.mode not in COMMANDED or silence > 0.5 * self.limits.timeout

    def tick(self, now: float) -> Optional[float]:
        """Detect a command timeout at now [s]; advance the wrist while not commanded.

        Return the simulation time [s] of the state to publish, None while commands flow.
        """
        if self.mode in COMMANDED:
            if not self.watchdog.expired(now):
                return None
            self._start_stop(now)
        t = now - self.offset
        if self.advance(t, now) and self.mode in (HOLDING, STOPPED, STOPPING):
            self.safe = self.sim.position
        if self.mode == STOPPING and t >= self.reference.end:
            self.mode = STOPPED
        return t

    def advance(self, t_end: float, now: float) -> bool:
        """Advance the wrist to t_end [s]; False when it is braked or left the envelope."""
        sim = self.sim
        if self.safe_stop.latched:
            sim.t = max(sim.t, t_end)  # braked: time passes, the wrist does not move
            return False
        if t_end - sim.t > self.limits.max_step:
            # A gap longer than max_step (paused clock, first command of a new run): jump.
            sim.t = t_end
            return True
        safe = sim.position
        try:
            report = sim.advance(t_end, self.reference, self.load(safe, sim.velocity, now))
        except (ArithmeticError, ValueError) as exc:  # e.g. a singular mass matrix
            self.trip(f'the simulation step to {t_end:.6f} s failed: {exc!r}', now, safe)
            return False
        if self.on_step is not None:
            self.on_step(report.torque_saturated, report.speed_limited)
        reason = self.envelope.state_reason(sim.position, sim.velocity)
        if reason is not None:
            self.trip(reason, now, safe)
            return False
        return True

    def trip(self, reason: str, now: float, safe: Optional[Sequence[float]] = None) -> bool:
        """Latch the safe stop: brake at the last safe position, at rest (True if new)."""
        if not self.safe_stop.trip(reason):
            return False
        sim = self.sim
        q = safe if safe is not None else sim.position
        if self.envelope.state_reason(q, (0.0, 0.0)) is not None:
            q = self.safe
        sim.reset(sim.t if math.isfinite(sim.t) else now, q)
        self.reference = HoldReference(sim.position, (0.0, 0.0))
        self.offset = now - sim.t
        self.mode = SAFE_STOP
        self.events.append(Event('error', f'SAFE STOP latched: {reason}; commands refused '
                                 'until ~/reset_safe_stop or a deactivate / activate cycle',
                                 False))
        return True

    def _start_stop(self, now: float) -> None:
        # Map the node clock onto set-point time with the last command's transport delay,
        # follow the last command up to the detection, then brake from the reference state.
        # The stop starts at most a timeout after the last command (as for a gap in the
        # stamps): a late detection (a stall of this process) must not extrapolate the last
        # command further, the wrist would leave at speed what it followed.
        last = self.watchdog.last
        self.offset = last - self.reference.stamp
        self._brake(min(now - self.offset, self.reference.stamp + self.limits.timeout),
                    f'no torque_commands for {now - last:.3f} s', now)

    def _brake(self, t: float, why: str, now: float) -> None:
        # Follow the reference up to set-point time t at most, then stop from its state: the
        # stop (and the extrapolation before it) chosen inside the cone (references.plan_stop).
        ref, limits = self.reference, self.limits
        plan = plan_stop(ref, min(self.sim.t, t), t, self.sim.point, self.envelope,
                         limits.stop_acceleration, limits.stop_jerk)
        if not self.advance(plan.start, now):
            return
        self.reference = plan.reference
        self.mode = STOPPING
        self.stops += 1
        profile = self.reference.profile
        how = []
        if plan.start < t:
            how.append(f'braking {t - plan.start:.3f} s early')
        if plan.escalation > 1.0:
            how.append(f'{plan.escalation:g} x stop_acceleration to stay in the cone')
        if not plan.inside:
            how.append(f'no stop stays in the cone: the least tilt, '
                       f'{math.degrees(plan.max_tilt):.2f} deg')
        if profile.fallback:
            how.append(f'fallback plan: {profile.fallback}')
        self.events.append(Event(
            'error' if self._moving(profile) else 'warn', f'{why}: controlled stop from '
            f'{[round(w, 3) for w in profile.at_time(0.0)[1]]} rad/s in {profile.duration:.3f} s'
            + (f' ({"; ".join(how)})' if how else ''), True))

    @staticmethod
    def _moving(profile) -> bool:
        # Whether a stop brakes a motion (an error) or only confirms a rest (a warning).
        return any(abs(w) > 1e-6 for w in profile.at_time(0.0)[1])

    def _start_rejoin(self, t: float, command: CommandReference, first: bool) -> None:
        # The wrist rests (or stops) where its own reference has it, the commands are
        # elsewhere by now: blend onto them within the stop limits, inside the cone, instead
        # of a step the servo would answer at peak torque.
        limits, own = self.limits, self.reference
        blend = plan_rejoin(own, command, t, self.sim.point, self.envelope,
                            limits.rejoin_velocity, limits.stop_acceleration, limits.stop_jerk)
        if not first:
            self.resumes += 1
        if blend is None:  # the commands are where the wrist rests: follow them
            self.reference = command
            self.mode = FOLLOWING
            return
        self.reference = blend
        self.mode = RESUMING
        if first:
            self.takeups += 1
        p1, p2 = own.motion(t)[0:2]
        self.events.append(Event(
            'warn', f'torque_commands {"taken up" if first else "resumed after the stop"}: '
            'rejoining them from a distance of '
            f'{[round(command.q[0] - p1, 4), round(command.q[1] - p2, 4)]} rad in '
            f'{blend.profile.duration:.3f} s'
            + (f' (fallback plan: {blend.profile.fallback})' if blend.profile.fallback else ''),
            True))

    # ---------------------------------------------------------------------------------------
    # Report

    def describe(self, now: float) -> Tuple[int, str]:
        """Return the state's diagnostic level (interface OK / WARN / ERROR) and message."""
        mode = self.mode
        level = (ERROR if mode in (STOPPING, STOPPED, SAFE_STOP)
                 else WARN if mode == RESUMING else OK)
        message = MODE_TEXT[mode]
        last, timeout = self.watchdog.last, self.limits.timeout
        if mode == SAFE_STOP:
            message = (f'{message}: {self.safe_stop.reason} (call ~/reset_safe_stop or '
                       'cycle the lifecycle)')
        elif mode in COMMANDED and last is not None:
            silence = now - last
            if silence > min(0.1, timeout):
                level, message = WARN, (f'{message}: no command for {silence:.3f} s '
                                        f'(timeout {timeout:.3f} s)')
        return level, message

    # ---------------------------------------------------------------------------------------
    # The node clock

    def clock_jumped(self, now: float) -> None:
        """Take up a node clock that jumped (back, or sim time switched on or off) at now [s].

        Every node-clock time kept here (`offset`, the watchdog's) belongs to the old time line.
        The wrist is put at rest where it is (at its last safe position if that is outside the
        envelope) at simulation time now, and the next command is the first of a new stream:
        holding. Inactive and a latched safe stop stay so, braked at rest on the new time line.
        """
        sim = self.sim
        q = sim.position
        if self.envelope.state_reason(q, (0.0, 0.0)) is not None:
            q = self.safe
        sim.reset(now, q)
        self.safe = sim.position
        self.watchdog.restart()
        self.offset = 0.0
        if self.mode == SAFE_STOP:
            self.reference = HoldReference(sim.position, (0.0, 0.0))  # braked, as trip()
        elif self.mode == INACTIVE:
            self.reference = self.hold_reference()
        else:
            self.hold(HOLDING, now)
