"""Harmonic drive actuators: limits, servo law, friction, RMS window, controlled stop.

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
from typing import Callable, Deque, List, Optional, Sequence, Tuple

from .limits import check_bounds
from .parameters import ActuatorParameters
from .profiles import plan_velocity_change
from ..errors import InputError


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
        check_bounds(self, ('kp', 'kd'), 'servo gain {name} must be finite and >= 0, got {value}',
                     zero=True)


@dataclass(frozen=True)
class Friction:
    """Gear friction: viscous [N m s/rad], Coulomb [N m], tanh smoothing speed [rad/s]."""

    viscous: float = 0.0
    coulomb: float = 0.0
    smoothing_speed: float = 0.01

    def __post_init__(self) -> None:
        """Refuse negative coefficients and a non-positive smoothing speed."""
        if not (self.viscous >= 0.0 and self.coulomb >= 0.0):
            raise InputError(f'friction coefficients must be >= 0, got {self}')
        if not self.smoothing_speed > 0.0:
            raise InputError(f'friction smoothing speed must be > 0, got {self.smoothing_speed}')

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

    def servo_function(self) -> Callable[[float, float, float, float, float],
                                         Tuple[float, bool, bool]]:
        """Return servo as a function with this drive's constants bound (the same bits).

        servo_function()(q_ref, qd_ref, tau_ff, q, qd) == servo(q_ref, qd_ref, tau_ff, q, qd):
        the same arithmetic in the same order, without the attribute look-ups (the simulator
        calls it several times per substep). The drive is frozen, so the constants hold.
        """
        vmax, peak = self.limits.max_speed, self.limits.max_torque
        kp, kd, gain = self.gains.kp, self.gains.kd, self.speed_limit_gain
        cv, cc = self.compensation.viscous, self.compensation.coulomb
        cs = self.compensation.smoothing_speed
        feed_forward = self.feed_forward
        tanh = math.tanh

        def servo(q_ref: float, qd_ref: float, tau_ff: float, q: float,
                  qd: float) -> Tuple[float, bool, bool]:
            if qd_ref > vmax:
                qd_ref = vmax
            elif qd_ref < -vmax:
                qd_ref = -vmax
            tau = kp * (q_ref - q) + kd * (qd_ref - qd) + (cv * qd_ref + cc * tanh(qd_ref / cs))
            if feed_forward:
                tau += tau_ff
            speed_limited = False
            cap = gain * (vmax - qd)
            if tau > cap:
                tau = cap
                speed_limited = True
            else:
                cap = -gain * (vmax + qd)
                if tau < cap:
                    tau = cap
                    speed_limited = True
            if tau > peak:
                return peak, True, speed_limited
            if tau < -peak:
                return -peak, True, speed_limited
            return tau, False, speed_limited

        return servo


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
    sample spacing does not bias the RMS. Floating-point drift of the running sum (it adds and
    subtracts) cannot accumulate: a second sum adds only the samples that arrive after a
    checkpoint, and once every sample from before it has left the window, that sum (of exactly
    the window's samples, in order, with no subtraction) replaces the running one and a new
    checkpoint starts. So the sum is renewed once a window at the cost of one addition per
    sample, not rebuilt in one O(window) pass (a stall of the 1 kHz chain).

    Memory is bounded whatever the samples' times: a sample at the previous one's time (a
    repeated stamp; it has no weight) is taken without a new entry, exactly; and once the window
    holds MAX_SAMPLES entries a sample joins the newest entry when both fall in the same
    quantum of window / MAX_SAMPLES seconds (their weights and sums added, the entry leaving at
    its newest time), so at most about 2 MAX_SAMPLES entries are held. Up to MAX_SAMPLES
    samples per window (a 1 s window at up to 8 kHz, 8 s at 1 kHz) nothing is merged and the
    RMS is unchanged; beyond, a merged entry stays in the window at most one quantum longer
    than its oldest part would, a relative error of the window's weight below 1 / MAX_SAMPLES.
    """

    MAX_SAMPLES = 8192  # entries before samples of one quantum share one

    def __init__(self, window: float) -> None:
        """Start empty with a window of `window` seconds (> 0)."""
        if not (math.isfinite(window) and window > 0.0):
            raise InputError(f'RMS window must be positive and finite, got {window}')
        self.window = float(window)
        self._quantum = self.window / self.MAX_SAMPLES
        self._samples: Deque[Tuple[float, float, float]] = deque()  # (t, weight, w x^2)
        self._sum = 0.0
        self._weight = 0.0
        self._last_t: Optional[float] = None
        self._last_x2 = 0.0
        self._fresh = self._fresh_weight = 0.0  # sums of the samples since the checkpoint
        self._before = 0  # samples from before the checkpoint still in the window

    def reset(self) -> None:
        """Forget every sample."""
        self._samples.clear()
        self._sum = self._weight = 0.0
        self._last_t = None
        self._last_x2 = 0.0
        self._fresh = self._fresh_weight = 0.0
        self._before = 0

    def add(self, t: float, x: float) -> float:
        """Add sample x at time t [s] (non-decreasing) and return the current RMS."""
        last, window = self._last_t, self.window
        if last is None or not (last <= t and t - window < t):
            # First sample, time went backwards (e.g. a replayed clock), or a time the window
            # cannot hold (NaN never leaves it; inf, or t - window == t, empties it): restart.
            self.reset()
            self._last_t = t
            self._samples.append((t, 0.0, 0.0))
            self._before = 1  # the checkpoint: now
            self._last_x2 = x * x
            return abs(x)
        dt = t - last
        if window < dt:  # min(t - last, window), the same bits
            dt = window
        self._last_t = t
        s = dt * x * x
        samples = self._samples
        if dt == 0.0:
            pass  # a repeated time: no weight, nothing to hold (the newest entry is at t)
        elif len(samples) < self.MAX_SAMPLES or len(samples) <= self._before or (
                samples[-1][0] // self._quantum != t // self._quantum):
            samples.append((t, dt, s))
        else:
            # Full, and the newest entry (after the checkpoint: its sums are in the fresh
            # ones) is of this quantum: the sample joins it.
            _, w, s0 = samples[-1]
            samples[-1] = (t, w + dt, s0 + s)
        total = self._sum + s
        weight = self._weight + dt
        self._fresh += s
        self._fresh_weight += dt
        start = t - window
        # The newest sample (t > start) stays: the window is never empty here, and `_before`
        # never reaches zero outside this loop.
        while samples[0][0] <= start:
            _, w, s = samples.popleft()
            total -= s
            weight -= w
            self._before -= 1
            if not self._before:
                # Only samples since the checkpoint remain: their plain sum replaces the
                # running one; the next checkpoint is now.
                total, weight = self._fresh, self._fresh_weight
                self._fresh = self._fresh_weight = 0.0
                self._before = len(samples)
        self._sum, self._weight = total, weight
        self._last_x2 = x2 = x * x
        # self.value, inline.
        if weight <= 0.0:
            return math.sqrt(x2)
        return math.sqrt((0.0 if 0.0 > total else total) / weight)  # max(total, 0.0)

    @property
    def value(self) -> float:
        """Current RMS (the last sample's magnitude until the window holds any time)."""
        if self._weight <= 0.0:
            return math.sqrt(self._last_x2) if self._last_t is not None else 0.0
        return math.sqrt(max(self._sum, 0.0) / self._weight)


def stop_profile(position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_acceleration: float,
                 max_jerk: float):
    """Plan a controlled, jerk-limited stop to rest of the actuators; never raises.

    A profile of model/profiles.py: ruckig's, or its bounded fallback (`fallback` says why).
    """
    return plan_velocity_change(position, velocity, acceleration, max_acceleration, max_jerk)
