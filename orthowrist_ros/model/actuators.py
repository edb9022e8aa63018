"""Harmonic drive actuators: limits, servo law, friction, controlled stop.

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
from dataclasses import dataclass
from typing import Callable, List, Sequence, Tuple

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


def stop_profile(position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_acceleration: float,
                 max_jerk: float):
    """Plan a controlled, jerk-limited stop to rest of the actuators; never raises.

    A profile of model/profiles.py: ruckig's, or its bounded fallback (`fallback` says why).
    """
    return plan_velocity_change(position, velocity, acceleration, max_acceleration, max_jerk)
