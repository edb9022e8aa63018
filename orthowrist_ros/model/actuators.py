"""Harmonic drive actuators: limits, servo law, friction, RMS window, jerk-limited stop.

Plain Python and numpy, no ROS. Everything is joint-side (after the gear): angles [rad], rates
[rad/s], torques [N m]. The per-sample functions take and return floats so that the simulator
can call them at several kHz without allocating arrays.

The drive servo is the usual position/velocity PD with a torque feed-forward,

    tau = tau_ff + kp (q_ref - q) + kd (qd_ref - qd)

limited to the peak torque, with the velocity reference clamped to the maximum joint speed and
a speed limiter that removes torque pushing the joint further beyond that speed, as a real
drive's speed limit does (a velocity loop on the limit, gain `speed_limit_gain`). The drive
may add its own identified friction model as a feed-forward (`compensation`). Friction in the
gear (viscous + Coulomb, the Coulomb part smoothed with tanh over a small speed so the
integrator sees a continuous force) is subtracted from the delivered torque by the
mechanism, not by the servo.
"""

import math
from collections import deque
from dataclasses import dataclass
from typing import Deque, List, Optional, Sequence, Tuple

from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory

from .parameters import ActuatorParameters


@dataclass(frozen=True)
class DriveLimits:
    """Joint-side ratings of one actuator: torques [N m], speeds [rad/s]."""

    max_torque: float
    continuous_torque: float
    max_speed: float
    nominal_speed: float

    @classmethod
    def from_parameters(cls, act: ActuatorParameters) -> 'DriveLimits':
        """Limits from the shared actuator parameters (motor rpm through the gear ratio)."""
        return cls(act.max_torque, act.continuous_torque, act.max_joint_speed,
                   act.nominal_joint_speed)


@dataclass(frozen=True)
class ServoGains:
    """Position gain kp [N m/rad] and velocity gain kd [N m s/rad] of the drive servo."""

    kp: float
    kd: float

    def __post_init__(self) -> None:
        """Refuse negative or non-finite gains."""
        for name in ('kp', 'kd'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'servo gain {name} must be finite and >= 0, got {value}')


@dataclass(frozen=True)
class Friction:
    """Gear friction: viscous [N m s/rad], Coulomb [N m], tanh smoothing speed [rad/s]."""

    viscous: float = 0.0
    coulomb: float = 0.0
    smoothing_speed: float = 0.01

    def __post_init__(self) -> None:
        """Refuse negative coefficients and a non-positive smoothing speed."""
        if not (self.viscous >= 0.0 and self.coulomb >= 0.0):
            raise ValueError(f'friction coefficients must be >= 0, got {self}')
        if not self.smoothing_speed > 0.0:
            raise ValueError(f'friction smoothing speed must be > 0, got {self.smoothing_speed}')

    def torque(self, qd: float) -> float:
        """Friction torque [N m] opposing motion at joint rate qd [rad/s] (same sign as qd)."""
        return self.viscous * qd + self.coulomb * math.tanh(qd / self.smoothing_speed)


@dataclass(frozen=True)
class DriveModel:
    """One harmonic drive: servo gains, limits, friction, and whether the feed-forward is used.

    `friction` is the gear's true friction (what the mechanism feels); `compensation` is the
    drive's own identified friction model, added as a feed-forward on the reference rate (zero
    coefficients: none). Both actuators of the wrist share one DriveModel (identical drives).
    """

    limits: DriveLimits
    gains: ServoGains
    friction: Friction = Friction()
    feed_forward: bool = True
    compensation: Friction = Friction()
    speed_limit_gain: float = 50.0  # [N m s/rad]

    def servo(self, q_ref: float, qd_ref: float, tau_ff: float, q: float,
              qd: float) -> Tuple[float, bool, bool]:
        """Delivered torque [N m] and (torque saturated, speed limited) flags for one sample.

        q_ref, qd_ref: reference position [rad] and rate [rad/s]; tau_ff: feed-forward torque
        [N m] (ignored when feed_forward is False); q, qd: measured state.
        """
        vmax = self.limits.max_speed
        if qd_ref > vmax:
            qd_ref = vmax
        elif qd_ref < -vmax:
            qd_ref = -vmax
        tau = (self.gains.kp * (q_ref - q) + self.gains.kd * (qd_ref - qd)
               + self.compensation.torque(qd_ref))
        if self.feed_forward:
            tau += tau_ff
        # Speed limiter, a velocity loop on the limit: the torque pushing outwards is capped
        # at speed_limit_gain (vmax - |qd|), so the joint settles at max speed instead of
        # overshooting it; torque braking back inside the limit always passes.
        speed_limited = False
        cap = self.speed_limit_gain * (vmax - qd)
        if tau > cap:
            tau = cap
            speed_limited = True
        else:
            cap = -self.speed_limit_gain * (vmax + qd)
            if tau < cap:
                tau = cap
                speed_limited = True
        peak = self.limits.max_torque
        if tau > peak:
            return peak, True, speed_limited
        if tau < -peak:
            return -peak, True, speed_limited
        return tau, False, speed_limited


class TrackingError:
    """RMS and maximum of measured - commanded actuator positions [rad] over paired samples."""

    def __init__(self, n: int = 2) -> None:
        """Start with no pair, for `n` actuators."""
        self.n = n
        self.reset()

    def reset(self) -> None:
        """Forget every pair."""
        self.pairs = 0
        self._sq = [0.0] * self.n
        self.max = [0.0] * self.n

    def add(self, commanded: Sequence[float], measured: Sequence[float]) -> None:
        """Add one pair of commanded and measured positions of the same set-point."""
        self.pairs += 1
        for i in range(self.n):
            e = measured[i] - commanded[i]
            self._sq[i] += e * e
            if abs(e) > self.max[i]:
                self.max[i] = abs(e)

    @property
    def rms(self) -> List[float]:
        """RMS error per actuator [rad] (NaN before the first pair)."""
        if not self.pairs:
            return [math.nan] * self.n
        return [math.sqrt(x / self.pairs) for x in self._sq]


class RmsWindow:
    """RMS of a signal over a sliding time window [s], O(1) per sample.

    Each sample is weighted by the time since the previous one (zero-order hold), so uneven
    sample spacing does not bias the RMS. The running sum is rebuilt from the stored samples
    every `len` updates so floating-point drift cannot accumulate.
    """

    def __init__(self, window: float) -> None:
        """Start empty with a window of `window` seconds (> 0)."""
        if not (math.isfinite(window) and window > 0.0):
            raise ValueError(f'RMS window must be positive and finite, got {window}')
        self.window = float(window)
        self._samples: Deque[Tuple[float, float, float]] = deque()  # (t, weight, w x^2)
        self._sum = 0.0
        self._weight = 0.0
        self._last_t: Optional[float] = None
        self._last_x2 = 0.0
        self._updates = 0

    def reset(self) -> None:
        """Forget every sample."""
        self._samples.clear()
        self._sum = self._weight = 0.0
        self._last_t = None
        self._last_x2 = 0.0
        self._updates = 0

    def add(self, t: float, x: float) -> float:
        """Add sample x at time t [s] (non-decreasing) and return the current RMS."""
        if self._last_t is None or t < self._last_t:
            # First sample (or time went backwards, e.g. a replayed clock): restart.
            self.reset()
            self._last_t = t
            self._samples.append((t, 0.0, 0.0))
            self._last_x2 = x * x
            return abs(x)
        dt = min(t - self._last_t, self.window)
        self._last_t = t
        entry = (t, dt, dt * x * x)
        self._samples.append(entry)
        self._sum += entry[2]
        self._weight += dt
        start = t - self.window
        samples = self._samples
        while samples and samples[0][0] <= start:
            _, w, s = samples.popleft()
            self._sum -= s
            self._weight -= w
        self._updates += 1
        if self._updates >= max(len(samples), 64):
            self._updates = 0
            self._sum = sum(s for _, _, s in samples)
            self._weight = sum(w for _, w, _ in samples)
        self._last_x2 = x * x
        return self.value

    @property
    def value(self) -> float:
        """Current RMS (the last sample's magnitude until the window holds any time)."""
        if self._weight <= 0.0:
            return math.sqrt(self._last_x2) if self._last_t is not None else 0.0
        return math.sqrt(max(self._sum, 0.0) / self._weight)


class VelocityProfile:
    """Jerk-limited change of the rates of n coordinates to a target rate (ruckig).

    Used for the drives' controlled stop (target rate 0, from whatever position, rate and
    acceleration they have) and for pausing a path in time. All coordinates finish together.
    """

    def __init__(self, position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_acceleration: float, max_jerk: float,
                 target_velocity: Optional[Sequence[float]] = None) -> None:
        """Plan from the current state to `target_velocity` (default all 0) at rest acceleration.

        max_acceleration [unit/s^2] and max_jerk [unit/s^3] apply to every coordinate; an
        initial acceleration beyond max_acceleration is brought back within it first.
        """
        n = len(position)
        if not (math.isfinite(max_acceleration) and max_acceleration > 0.0
                and math.isfinite(max_jerk) and max_jerk > 0.0):
            raise ValueError(f'stop limits must be positive, got acceleration '
                             f'{max_acceleration}, jerk {max_jerk}')
        inp = InputParameter(n)
        inp.control_interface = ControlInterface.Velocity
        inp.synchronization = Synchronization.Time
        inp.current_position = [float(x) for x in position]
        inp.current_velocity = [float(x) for x in velocity]
        inp.current_acceleration = [float(x) for x in acceleration]
        inp.target_velocity = ([0.0] * n if target_velocity is None
                               else [float(x) for x in target_velocity])
        inp.target_acceleration = [0.0] * n
        inp.max_velocity = [1e9] * n  # unused by the velocity interface, but required
        inp.max_acceleration = [float(max_acceleration)] * n
        inp.max_jerk = [float(max_jerk)] * n
        self._traj = Trajectory(n)
        result = Ruckig(n).calculate(inp, self._traj)
        if result not in (Result.Working, Result.Finished):
            raise ValueError(f'ruckig could not plan the rate change from {inp}: {result}')
        self.duration = float(self._traj.duration)
        self._end = self._traj.at_time(self.duration)

    def at_time(self, t: float) -> Tuple[Sequence[float], Sequence[float], Sequence[float]]:
        """Positions, rates, accelerations at time t [s] since the start of the profile.

        After the end the coordinates keep the target rate from the final position.
        """
        if t <= self.duration:
            return self._traj.at_time(max(t, 0.0))
        p, v, _ = self._end
        dt = t - self.duration
        return [pi + vi * dt for pi, vi in zip(p, v)], list(v), [0.0] * len(v)


def stop_profile(position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_acceleration: float,
                 max_jerk: float) -> VelocityProfile:
    """Plan a controlled, jerk-limited stop to rest of the actuators from their current state."""
    return VelocityProfile(position, velocity, acceleration, max_acceleration, max_jerk)


# Below this a coordinate of a rejoin profile is zero [rad, rad/s, rad/s^2]: rounding, not motion.
ROUNDING = 1e-12


def _snap(x: float) -> float:
    x = float(x)
    return 0.0 if abs(x) < ROUNDING else x


class PositionProfile:
    """Jerk-limited motion of n coordinates from a state (p, v, a) to rest at zero (ruckig).

    Used by the drives to rejoin a command stream after a controlled stop: the coordinates
    are the offset of the wrist from the commands, brought to zero within the limits, all
    finishing together.
    """

    def __init__(self, position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_velocity: float, max_acceleration: float,
                 max_jerk: float) -> None:
        """Plan from (position, velocity, acceleration) to (0, 0, 0) within the limits.

        max_velocity [unit/s], max_acceleration [unit/s^2], max_jerk [unit/s^3] apply to every
        coordinate; an initial rate or acceleration beyond them is brought back first.
        """
        n = len(position)
        for name, value in (('velocity', max_velocity), ('acceleration', max_acceleration),
                            ('jerk', max_jerk)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'rejoin {name} limit must be positive, got {value}')
        # An offset of rounding size (1e-14 rad after a stop at rest) is no offset: ruckig
        # 0.19 raises RuckigError on such inputs (step 2, t sync 0) instead of planning.
        state = [[_snap(x) for x in values] for values in (position, velocity, acceleration)]
        self._n = n
        if not any(x != 0.0 for values in state for x in values):
            self._traj = None
            self.duration = 0.0
            return
        inp = InputParameter(n)
        inp.synchronization = Synchronization.Time
        inp.current_position, inp.current_velocity, inp.current_acceleration = state
        inp.target_position = [0.0] * n
        inp.target_velocity = [0.0] * n
        inp.target_acceleration = [0.0] * n
        inp.max_velocity = [float(max_velocity)] * n
        inp.max_acceleration = [float(max_acceleration)] * n
        inp.max_jerk = [float(max_jerk)] * n
        self._traj = Trajectory(n)
        result = Ruckig(n).calculate(inp, self._traj)
        if result not in (Result.Working, Result.Finished):
            raise ValueError(f'ruckig could not plan the rejoin from {inp}: {result}')
        self.duration = float(self._traj.duration)

    def at_time(self, t: float) -> Tuple[Sequence[float], Sequence[float], Sequence[float]]:
        """Positions, rates, accelerations at time t [s] since the start (zero after the end)."""
        if self._traj is not None and t <= self.duration:
            return self._traj.at_time(max(t, 0.0))
        zero = [0.0] * self._n
        return zero, zero, zero
