"""Jerk-limited motion profiles (ruckig) and the bounded planners that never fail.

Plain Python, no ROS. Units are those of the coordinates (rad for the drives, the path
parameter for the trajectory's time scaling): positions [u], rates [u/s], accelerations
[u/s^2], jerks [u/s^3]; times [s] since the start of a profile.

`VelocityProfile` and `PositionProfile` are thin ruckig wrappers that raise InputError when
ruckig cannot plan. The control path calls `plan_velocity_change` and `plan_to_rest` instead:
they clean their inputs, try ruckig, check what it returns (a finite duration within
`MAX_DURATION`), and otherwise fall back on a closed-form profile that always exists: a
constant acceleration to the target rate, or a quintic polynomial to rest whose duration is
stretched until its rates and accelerations are within the limits. An offset that is already
zero (to rounding: ruckig raises on offsets of 1e-14) is a hold of zero duration. Every
returned profile says in `fallback` why ruckig was not used (None when it was).
"""

import math
from typing import List, Optional, Sequence, Tuple

from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory

from ..errors import InputError
from ..interface import BEYOND_BOUND, Refusal

Triple = Tuple[Sequence[float], Sequence[float], Sequence[float]]

MAX_DURATION = 60.0  # [s] a plan longer than this is not a stop or a rejoin but a failure
# Below these an offset, rate or acceleration is rounding, not motion: a hold instead of a plan.
ZERO_POSITION, ZERO_VELOCITY, ZERO_ACCELERATION = 1e-12, 1e-9, 1e-6
# Beyond this magnitude an input is no state a drive can be in: a hold instead of a plan.
PLAN_RANGE = 1e6


def _limits_reason(**limits: float) -> Optional[Refusal]:
    for name, value in limits.items():
        if not (math.isfinite(value) and value > 0.0):
            return Refusal(f'{name} limit must be positive and finite, got {value}',
                           BEYOND_BOUND)
    return None


class VelocityProfile:
    """Jerk-limited change of the rates of n coordinates to a target rate (ruckig).

    Used for the drives' controlled stop (target rate 0, from whatever position, rate and
    acceleration they have) and for pausing a path in time. All coordinates finish together.
    """

    fallback: Optional[str] = None

    def __init__(self, position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_acceleration: float, max_jerk: float,
                 target_velocity: Optional[Sequence[float]] = None) -> None:
        """Plan from the current state to `target_velocity` (default all 0) at rest acceleration.

        max_acceleration [u/s^2] and max_jerk [u/s^3] apply to every coordinate; an initial
        acceleration beyond max_acceleration is brought back within it first. Raises
        InputError when the limits are not positive or ruckig cannot plan.
        """
        n = len(position)
        reason = _limits_reason(acceleration=max_acceleration, jerk=max_jerk)
        if reason is not None:
            raise InputError(f'stop limits: {reason}')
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
        self._traj = _calculate(inp, n, 'the rate change')
        self.duration = float(self._traj.duration)
        self._end = self._traj.at_time(self.duration)

    def at_time(self, t: float) -> Triple:
        """Positions, rates, accelerations at time t [s] since the start of the profile.

        After the end the coordinates keep the target rate from the final position.
        """
        if t <= self.duration:
            return self._traj.at_time(max(t, 0.0))
        p, v, _ = self._end
        dt = t - self.duration
        return [pi + vi * dt for pi, vi in zip(p, v)], list(v), [0.0] * len(v)


class PositionProfile:
    """Jerk-limited motion of n coordinates from a state (p, v, a) to rest at zero (ruckig).

    Used by the drives to rejoin a command stream after a controlled stop: the coordinates
    are the offset of the wrist from the commands, brought to zero within the limits, all
    finishing together.
    """

    fallback: Optional[str] = None

    def __init__(self, position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_velocity: float, max_acceleration: float,
                 max_jerk: float) -> None:
        """Plan from (position, velocity, acceleration) to (0, 0, 0) within the limits.

        max_velocity [u/s], max_acceleration [u/s^2], max_jerk [u/s^3] apply to every
        coordinate; an initial rate or acceleration beyond them is brought back first. Raises
        InputError when the limits are not positive or ruckig cannot plan.
        """
        n = len(position)
        reason = _limits_reason(velocity=max_velocity, acceleration=max_acceleration,
                                jerk=max_jerk)
        if reason is not None:
            raise InputError(f'rejoin limits: {reason}')
        inp = InputParameter(n)
        inp.synchronization = Synchronization.Time
        inp.current_position = [float(x) for x in position]
        inp.current_velocity = [float(x) for x in velocity]
        inp.current_acceleration = [float(x) for x in acceleration]
        inp.target_position = [0.0] * n
        inp.target_velocity = [0.0] * n
        inp.target_acceleration = [0.0] * n
        inp.max_velocity = [float(max_velocity)] * n
        inp.max_acceleration = [float(max_acceleration)] * n
        inp.max_jerk = [float(max_jerk)] * n
        self._traj = _calculate(inp, n, 'the rejoin')
        self.duration = float(self._traj.duration)
        self._n = n

    def at_time(self, t: float) -> Triple:
        """Positions, rates, accelerations at time t [s] since the start (zero after the end)."""
        if t <= self.duration:
            return self._traj.at_time(max(t, 0.0))
        zero = [0.0] * self._n
        return zero, zero, zero


def _calculate(inp: InputParameter, n: int, what: str) -> Trajectory:
    traj = Trajectory(n)
    try:
        result = Ruckig(n).calculate(inp, traj)
    except Exception as exc:  # RuckigError, or ValueError for a result code the enum lacks
        raise InputError(f'ruckig could not plan {what}: {exc}'.splitlines()[0]) from None
    if result not in (Result.Working, Result.Finished):
        raise InputError(f'ruckig could not plan {what}: {result}')
    if not (math.isfinite(traj.duration) and 0.0 <= traj.duration <= MAX_DURATION):
        raise InputError(f'ruckig planned {what} over {traj.duration} s '
                         f'(more than {MAX_DURATION} s)')
    return traj


class ConstantAccelerationProfile:
    """Rates change linearly to the target, all coordinates together: the fallback stop.

    Each coordinate i changes its rate from v0_i to vt_i with acceleration (vt_i - v0_i) / T,
    T = max_i |vt_i - v0_i| / max_acceleration, so none exceeds the limit; the initial
    acceleration is not matched (the one bounded step of the fallback).
    """

    def __init__(self, position: Sequence[float], velocity: Sequence[float],
                 target_velocity: Sequence[float], max_acceleration: float,
                 fallback: str) -> None:
        """Plan the change; `fallback` says why ruckig's profile is not used."""
        self.p0 = [float(x) for x in position]
        self.v0 = [float(x) for x in velocity]
        self.vt = [float(x) for x in target_velocity]
        change = max((abs(b - a) for a, b in zip(self.v0, self.vt)), default=0.0)
        self.duration = change / max_acceleration if change > 0.0 else 0.0
        self.acc = ([(b - a) / self.duration for a, b in zip(self.v0, self.vt)]
                    if self.duration > 0.0 else [0.0] * len(self.v0))
        self.fallback = fallback

    def at_time(self, t: float) -> Triple:
        """Positions, rates, accelerations at time t [s]; the target rate after the end."""
        t = max(t, 0.0)
        tc = min(t, self.duration)
        p, v = [], []
        for p0, v0, a, vt in zip(self.p0, self.v0, self.acc, self.vt):
            p.append(p0 + v0 * tc + 0.5 * a * tc * tc + vt * (t - tc))
            v.append(v0 + a * tc)
        return p, v, (list(self.acc) if t < self.duration else [0.0] * len(v))


class QuinticToRest:
    """Quintic polynomials from (p0, v0, 0) to rest at zero over one duration: the fallback.

    The initial acceleration is not matched (the one bounded step of the fallback: with it the
    rate would overshoot further the longer the profile). The duration starts from the limits
    and is doubled (at most 40 times, to at most 1e6 s) until every coordinate's sampled rate
    is within 1.05 max(limit, |v0|) and its acceleration within the limit, so the profile
    exists for any finite start.
    """

    def __init__(self, position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_velocity: float, max_acceleration: float,
                 fallback: str) -> None:
        """Plan to rest; `fallback` says why ruckig's profile is not used."""
        self.start = [(float(p), float(v), 0.0) for p, v in zip(position, velocity)]
        scale = max([abs(p) for p, _, _ in self.start] + [0.0])
        rate = max([abs(v) for _, v, _ in self.start] + [0.0])
        duration = max(1.875 * scale / max_velocity, math.sqrt(5.8 * scale / max_acceleration),
                       2.0 * rate / max_acceleration, 1e-3)
        duration = min(duration, 1e6)  # the bound of the doubling below
        for _ in range(40):
            self._set(duration)
            if duration >= 1e6 or self._within(max_velocity, max_acceleration):
                break
            duration = min(2.0 * duration, 1e6)
        self.fallback = fallback

    def _set(self, duration: float) -> None:
        self.duration = duration
        self._coef = []
        T = duration
        for p0, v0, a0 in self.start:
            # x(s) = p0 + v0 s + a0/2 s^2 + c3 s^3 + c4 s^4 + c5 s^5, x(T) = x'(T) = x''(T) = 0.
            c3 = (-20.0 * p0 - 12.0 * v0 * T - 3.0 * a0 * T * T) / (2.0 * T ** 3)
            c4 = (30.0 * p0 + 16.0 * v0 * T + 3.0 * a0 * T * T) / (2.0 * T ** 4)
            c5 = (-12.0 * p0 - 6.0 * v0 * T - a0 * T * T) / (2.0 * T ** 5)
            self._coef.append((p0, v0, 0.5 * a0, c3, c4, c5))

    def _within(self, max_velocity: float, max_acceleration: float) -> bool:
        for i, (_, v0, _) in enumerate(self.start):
            vlim = max(max_velocity, abs(v0)) * 1.05
            alim = max_acceleration * (1.0 + 1e-9)
            for k in range(65):
                _, v, a = self._eval(i, self.duration * k / 64.0)
                if abs(v) > vlim or abs(a) > alim:
                    return False
        return True

    def _eval(self, i: int, s: float) -> Tuple[float, float, float]:
        c0, c1, c2, c3, c4, c5 = self._coef[i]
        x = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
        v = c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
        a = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
        return x, v, a

    def at_time(self, t: float) -> Triple:
        """Positions, rates, accelerations at time t [s] (zero after the end)."""
        n = len(self.start)
        if t >= self.duration:
            return [0.0] * n, [0.0] * n, [0.0] * n
        s = max(t, 0.0)
        p: List[float] = []
        v: List[float] = []
        a: List[float] = []
        for i in range(n):
            x, xd, xdd = self._eval(i, s)
            p.append(x)
            v.append(xd)
            a.append(xdd)
        return p, v, a


class HoldProfile:
    """Zero motion of zero duration: an offset that is already zero (or cannot be trusted)."""

    duration = 0.0

    def __init__(self, n: int, fallback: Optional[str] = None) -> None:
        """Hold n coordinates at zero; `fallback` says why, when it stands for a failed plan."""
        self._zero = [0.0] * n
        self.fallback = fallback

    def at_time(self, t: float) -> Triple:
        """Zero positions, rates and accelerations."""
        return list(self._zero), list(self._zero), list(self._zero)


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(x) and abs(x) <= PLAN_RANGE for x in values)


def plan_velocity_change(position: Sequence[float], velocity: Sequence[float],
                         acceleration: Sequence[float], max_acceleration: float,
                         max_jerk: float, target_velocity: Optional[Sequence[float]] = None):
    """Plan a rate change like VelocityProfile; never raises (bounded fallback, see module).

    Non-finite positions or rates cannot be planned from: the profile holds them at zero rate
    (a `ConstantAccelerationProfile` of zero duration from the finite part) and says so.
    """
    n = len(position)
    target = [0.0] * n if target_velocity is None else [float(x) for x in target_velocity]
    reason = _limits_reason(acceleration=max_acceleration, jerk=max_jerk)
    if reason is not None or not (_finite(position) and _finite(velocity) and _finite(target)):
        why = reason or (f'non-finite state or beyond {PLAN_RANGE:g}: {list(position)}, '
                         f'{list(velocity)} -> {target}')
        safe = [x if math.isfinite(x) and abs(x) <= PLAN_RANGE else 0.0 for x in position]
        return ConstantAccelerationProfile(safe, [0.0] * n, [0.0] * n, 1.0, why)
    acc = [float(a) if math.isfinite(a) and abs(a) <= PLAN_RANGE else 0.0 for a in acceleration]
    try:
        return VelocityProfile(position, velocity, acc, max_acceleration, max_jerk, target)
    except ValueError as exc:
        return ConstantAccelerationProfile(position, velocity, target, max_acceleration,
                                           str(exc))


def plan_to_rest(position: Sequence[float], velocity: Sequence[float],
                 acceleration: Sequence[float], max_velocity: float, max_acceleration: float,
                 max_jerk: float):
    """Plan to rest at zero like PositionProfile; never raises (bounded fallback, see module)."""
    n = len(position)
    reason = _limits_reason(velocity=max_velocity, acceleration=max_acceleration,
                            jerk=max_jerk)
    if reason is not None:
        return HoldProfile(n, reason)
    if not (_finite(position) and _finite(velocity) and _finite(acceleration)):
        return HoldProfile(n, f'non-finite start or beyond {PLAN_RANGE:g}: {list(position)}, '
                              f'{list(velocity)}, {list(acceleration)}')
    # Rounding-size coordinates are zero (ruckig raises on offsets of 1e-14 rad, also beside
    # a real offset in another coordinate).
    position = [0.0 if abs(x) <= ZERO_POSITION else float(x) for x in position]
    velocity = [0.0 if abs(x) <= ZERO_VELOCITY else float(x) for x in velocity]
    acceleration = [0.0 if abs(x) <= ZERO_ACCELERATION else float(x) for x in acceleration]
    if not any(x != 0.0 for x in (*position, *velocity, *acceleration)):
        return HoldProfile(n)  # already at rest on the target: nothing to plan
    try:
        return PositionProfile(position, velocity, acceleration, max_velocity,
                               max_acceleration, max_jerk)
    except ValueError as exc:
        return QuinticToRest(position, velocity, acceleration, max_velocity, max_acceleration,
                             str(exc))
