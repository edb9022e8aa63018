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

from ..interface import ERROR, OK, WARN
from .drive_envelope import DriveEnvelope, SafeStopLatch
from .references import HoldReference, rejoin_reference, RejoinReference, stop_reference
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


class ModeLimits(NamedTuple):
    """The limits the modes plan and detect with (motor_node's parameters of the same names)."""

    timeout: float  # command_timeout: silence [s] that starts a stop
    max_step: float  # longest simulated interval per update [s]; longer is a time jump
    max_command_age: float  # the longest gap [s] integrated through before a jump
    rejoin_velocity: float  # rate limit of the rejoin's offset [rad/s]
    stop_acceleration: float  # [rad/s^2], of the stop and the rejoin
    stop_jerk: float  # [rad/s^3], of the stop and the rejoin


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
        self.resumes = 0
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
                       ) -> Tuple[Optional[Tuple[str, str]], Pair]:
        """Check a command stamped t [s] (q1, q2, qd1, qd2, tau1, tau2) against the envelope.

        Return ((kind, text) or None, the acceleration [rad/s^2] the last two commands imply,
        zero unless following within max_step).
        """
        acc, step = (0.0, 0.0), None
        ref = self.reference
        dt = t - ref.stamp if self.mode in COMMANDED else 0.0
        if 0.0 < dt <= self.limits.max_step:
            acc = ((values[2] - ref.qd[0]) / dt, (values[3] - ref.qd[1]) / dt)
            if dt <= self.limits.timeout:  # (a longer gap is a stop and a rejoin)
                step = ((values[0] - ref.q[0]) / dt, (values[1] - ref.q[1]) / dt)
        return self.envelope.command_reason(values[0:2], values[2:4], values[4:6], acc,
                                            step), acc

    def command(self, t: float, values: Sequence[float], acc: Pair, now: float
                ) -> Optional[bool]:
        """Advance the wrist to a checked command's stamp t [s] and adopt the command.

        Return None when the update latched the safe stop (no state to publish), else whether
        the command is the first after holding (answered even if its stamp goes back).
        """
        self.watchdog.received(now)
        sim, limits, ref = self.sim, self.limits, self.reference
        first = self.mode == HOLDING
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
        if self.mode in (STOPPING, STOPPED):
            self._start_rejoin(t, command)
        elif self.mode == RESUMING and t < ref.end:
            self.reference = RejoinReference(command, ref.start, ref.profile, sim.point)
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
        # Follow the reference up to set-point time t, then stop from its state there.
        ref = self.reference
        if not self.advance(t, now):
            return
        limits = self.limits
        self.reference = stop_reference(ref, t, self.sim.point, self.envelope.max_rate,
                                        limits.stop_acceleration, limits.stop_jerk)
        self.mode = STOPPING
        self.stops += 1
        profile = self.reference.profile
        self.events.append(Event(
            'error', f'{why}: controlled stop from '
            f'{[round(w, 3) for w in profile.at_time(0.0)[1]]} rad/s in {profile.duration:.3f} s'
            + (f' (fallback plan: {profile.fallback})' if profile.fallback else ''), True))

    def _start_rejoin(self, t: float, command: CommandReference) -> None:
        # The wrist rests where the stop left it, the commands are elsewhere by now: catch up
        # within the stop limits instead of a step the servo would answer at peak torque.
        limits = self.limits
        self.reference = rejoin_reference(command, t, self.sim, limits.rejoin_velocity,
                                          limits.stop_acceleration, limits.stop_jerk)
        self.mode = RESUMING
        self.resumes += 1
        profile = self.reference.profile
        self.events.append(Event(
            'warn', 'torque_commands resumed after the controlled stop: rejoining them from an '
            f'offset of {[round(x, 4) for x in profile.at_time(0.0)[0]]} rad in '
            f'{profile.duration:.3f} s'
            + (f' (fallback plan: {profile.fallback})' if profile.fallback else ''), True))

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
