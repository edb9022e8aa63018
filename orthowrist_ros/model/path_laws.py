"""Path trajectories: a geometric path v(d) with a timing law d(t); the paper's Traj I and II.

The timing law has a constant rate d' in the steady part and, when ramp limits are given,
jerk-limited start and stop computed with ruckig (the paper starts at full speed; a machine
cannot). Times [s] from the trajectory's start, passed explicitly; directions in wrist_base.
"""

import math
from typing import Callable, Optional, Tuple

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

from . import kinematics as kin
from .limits import RampLimits
from .tool_trajectory import Motion, PointMotion, ToolTrajectory
from ..errors import InputError

PathFunction = Callable[[np.ndarray], Motion]  # d -> v, dv/dd, d2v/dd2
PathPoint = Callable[[float], PointMotion]  # the same path for one float d


class TimingLaw:
    """d(t) [rad]: constant rate [rad/s] with optional jerk-limited ramps at both ends.

    With `outside` ramps, the ramps extend the path before d_start and after d_end so that
    [d_start, d_end] is traversed entirely at the constant rate (periodic paths); otherwise
    they take place inside [d_start, d_end].
    """

    def __init__(self, d_start: float, d_end: float, rate: float,
                 ramp: Optional[Tuple[float, float]] = None, outside: bool = False) -> None:
        """Plan the timing; ramp = (max d'' [rad/s^2], max d''' [rad/s^3]) or None."""
        if not (math.isfinite(rate) and rate > 0.0):
            raise InputError(f'path rate must be positive and finite, got {rate}')
        if not d_end > d_start:
            raise InputError(f'path end {d_end} must lie after its start {d_start}')
        self.rate = rate
        self.ramp_time = 0.0
        self.ramp_length = 0.0
        self._ramp: Optional[Trajectory] = None
        if ramp is not None:
            self._ramp = _velocity_ramp(rate, *ramp)
            self.ramp_time = self._ramp.duration
            self.ramp_length = self._ramp.at_time(self.ramp_time)[0][0]
        if outside:
            self.d_first, self.d_final = d_start - self.ramp_length, d_end + self.ramp_length
        else:
            self.d_first, self.d_final = d_start, d_end
            if d_end - d_start < 2.0 * self.ramp_length:
                raise InputError(
                    f'path of {d_end - d_start:.4f} rad is too short for start and stop ramps '
                    f'of {self.ramp_length:.4f} rad each at rate {rate:.4f} rad/s')
        cruise = (self.d_final - self.d_first - 2.0 * self.ramp_length) / rate
        self.steady_start = self.ramp_time
        self.steady_end = self.ramp_time + cruise
        self.duration = cruise + 2.0 * self.ramp_time

    def evaluate(self, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d, d', d'' (each (N,)) at times t (N,) [s]; held at the ends outside [0, T]."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        d = self.d_first + self.ramp_length + self.rate * (t - self.ramp_time)
        dd = np.full_like(t, self.rate)
        ddd = np.zeros_like(t)
        if self._ramp is not None:
            for mask, mirror in ((t < self.ramp_time, False),
                                 (t > self.duration - self.ramp_time, True)):
                for i in np.flatnonzero(mask):
                    tau = self.duration - t[i] if mirror else t[i]
                    (p,), (vel,), (acc,) = self._ramp.at_time(tau)
                    if mirror:
                        d[i], dd[i], ddd[i] = self.d_final - p, vel, -acc
                    else:
                        d[i], dd[i], ddd[i] = self.d_first + p, vel, acc
        return d, dd, ddd

    def evaluate_point(self, t: float) -> Tuple[float, float, float]:
        """evaluate() at one time t [s] in floats: the same arithmetic without arrays."""
        t = min(max(float(t), 0.0), self.duration)
        d = self.d_first + self.ramp_length + self.rate * (t - self.ramp_time)
        dd, ddd = self.rate, 0.0
        if self._ramp is not None:
            if t < self.ramp_time:
                (p,), (vel,), (acc,) = self._ramp.at_time(t)
                d, dd, ddd = self.d_first + p, vel, acc
            if t > self.duration - self.ramp_time:
                (p,), (vel,), (acc,) = self._ramp.at_time(self.duration - t)
                d, dd, ddd = self.d_final - p, vel, -acc
        return d, dd, ddd


def _velocity_ramp(rate: float, max_acc: float, max_jerk: float) -> Trajectory:
    """Ruckig jerk-limited velocity change from rest to `rate` (1 DOF, velocity interface)."""
    inp = InputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_velocity, inp.target_acceleration = [rate], [0.0]
    inp.max_velocity = [rate * 1.0001]
    inp.max_acceleration, inp.max_jerk = [max_acc], [max_jerk]
    traj = Trajectory(1)
    try:
        result = Ruckig(1).calculate(inp, traj)
    except Exception as exc:  # RuckigError (not a ValueError) on inputs it cannot take
        raise InputError(f'ruckig could not plan the ramp to {rate} rad/s: {exc}') from None
    if result not in (Result.Working, Result.Finished):
        raise InputError(f'ruckig could not plan the ramp to {rate} rad/s: {result}')
    return traj


class PathTrajectory(ToolTrajectory):
    """A geometric path v(d) traversed with a TimingLaw."""

    def __init__(self, name: str, path: PathFunction, timing: TimingLaw,
                 path_angle: Optional[Callable[[float], float]] = None,
                 path_point: Optional[PathPoint] = None) -> None:
        """Combine a path function d -> (v, dv/dd, d2v/dd2) with its timing law.

        path_point: the same path for one float d (the nodes' per-set-point path, where a
        one-element numpy evaluation costs more than the float arithmetic); None falls back to
        `path`.
        """
        self.name = name
        self.path = path
        self.path_point = path_point
        self.timing = timing
        self.duration = timing.duration
        self.rate = timing.rate
        self._path_angle = path_angle

    def sample(self, t: np.ndarray) -> Motion:
        """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) at times t (N,) [s]."""
        d, dd, ddd = self.timing.evaluate(np.atleast_1d(t))
        v, v1, v2 = self.path(d)
        return v, v1 * dd[:, None], v2 * (dd * dd)[:, None] + v1 * ddd[:, None]

    def sample_point(self, t: float) -> PointMotion:
        """One sample (v, vd, vdd) at time t [s]: sample()'s arithmetic on floats."""
        if self.path_point is None:
            return super().sample_point(t)
        d, dd, ddd = self.timing.evaluate_point(t)
        v, v1, v2 = self.path_point(d)
        dd2 = dd * dd
        return (v, (v1[0] * dd, v1[1] * dd, v1[2] * dd),
                (v2[0] * dd2 + v1[0] * ddd, v2[1] * dd2 + v1[1] * ddd,
                 v2[2] * dd2 + v1[2] * ddd))

    def steady_mask(self, t: np.ndarray) -> np.ndarray:
        """Which times t [s] lie in the constant-rate part (outside the ramps)."""
        t = np.asarray(t, dtype=float)
        return (t >= self.timing.steady_start) & (t <= self.timing.steady_end)

    def describe_time(self, t: float) -> str:
        """Name the path parameter (and path angle) at time t [s]."""
        d = float(self.timing.evaluate(np.array([t]))[0][0])
        text = f' (t = {t:.4f} s, d = {d:.4f} rad = {math.degrees(d):.2f} deg'
        if self._path_angle is not None:
            text += f', path angle psi = {math.degrees(self._path_angle(d)):.2f} deg'
        return text + ')'


def _ramp_in_path_units(ramp: Optional[RampLimits], radius: float):
    return None if ramp is None else (ramp.acceleration / radius, ramp.jerk / radius)


def _check_radius_speed(radius: float, speed: float) -> None:
    if not (math.isfinite(radius) and radius > 0.0):
        raise InputError(f'trajectory radius must be positive and finite, got {radius} m')
    if not (math.isfinite(speed) and speed > 0.0):
        raise InputError(f'tool-tip speed must be positive and finite, got {speed} m/s')


def traj_two(radius: float, gamma: float, speed: float = 1.0, revolutions: float = 1.0,
             ramp: Optional[RampLimits] = None) -> PathTrajectory:
    """Traj II: circle in the horizontal plane, v = (sin g cos d, sin g sin d, -cos g).

    radius R [m], cone half-angle gamma [rad], tool-tip speed V [m/s], d' = V / R. With a
    ramp the whole `revolutions` are at constant speed and the ramps lie before and after.
    """
    _check_radius_speed(radius, speed)
    if not (math.isfinite(gamma) and 0.0 <= gamma < math.pi / 2):
        raise InputError(f'Traj II cone half-angle must lie in [0, 90) deg, got '
                         f'{math.degrees(gamma)} deg')
    if not (math.isfinite(revolutions) and revolutions > 0.0):
        raise InputError(f'revolutions must be positive, got {revolutions}')
    sg, cg = math.sin(gamma), math.cos(gamma)

    def path(d: np.ndarray) -> Motion:
        s, c = np.sin(d), np.cos(d)
        z = np.zeros_like(d)
        return (np.stack([sg * c, sg * s, np.full_like(d, -cg)], 1),
                np.stack([-sg * s, sg * c, z], 1), np.stack([-sg * c, -sg * s, z], 1))

    def path_point(d: float) -> PointMotion:
        s, c = math.sin(d), math.cos(d)
        return (sg * c, sg * s, -cg), (-sg * s, sg * c, 0.0), (-sg * c, -sg * s, 0.0)

    timing = TimingLaw(0.0, 2.0 * math.pi * revolutions, speed / radius,
                       _ramp_in_path_units(ramp, radius), outside=True)
    return PathTrajectory(f'Traj II (R = {radius} m, gamma = {math.degrees(gamma):.1f} deg)',
                          path, timing, path_point=path_point)


TRAJ_ONE_START = math.pi / 6
TRAJ_ONE_END = 5.0 * math.pi / 6


def traj_one(radius: float, speed: float = 1.0, form: str = 'intended',
             ramp: Optional[RampLimits] = None,
             max_tilt: Optional[float] = None) -> PathTrajectory:
    """Traj I: semicircle in the vertical YZ plane, d from pi/6 to 5 pi/6, d' = (2/3) V / R.

    form 'intended': v = (0, -cos d, -sin d), 120 deg through the vertical, 30 deg clear of
    the singular circle. form 'literal' (as printed in the paper): v = (0, -sin d, -cos d),
    which passes through the singular v = (0, -1, 0) at d = pi/2; with max_tilt [rad] given it
    is refused here, before any motion, with a WorkspaceError that says where it leaves.
    Ramps (if any) lie inside the path.
    """
    _check_radius_speed(radius, speed)
    if form == 'intended':
        def path(d: np.ndarray) -> Motion:
            s, c = np.sin(d), np.cos(d)
            z = np.zeros_like(d)
            return (np.stack([z, -c, -s], 1), np.stack([z, s, -c], 1),
                    np.stack([z, c, s], 1))

        def path_point(d: float) -> PointMotion:
            s, c = math.sin(d), math.cos(d)
            return (0.0, -c, -s), (0.0, s, -c), (0.0, c, s)
    elif form == 'literal':
        def path(d: np.ndarray) -> Motion:
            s, c = np.sin(d), np.cos(d)
            z = np.zeros_like(d)
            return (np.stack([z, -s, -c], 1), np.stack([z, -c, s], 1),
                    np.stack([z, s, c], 1))

        def path_point(d: float) -> PointMotion:
            s, c = math.sin(d), math.cos(d)
            return (0.0, -s, -c), (0.0, -c, s), (0.0, s, c)
    else:
        raise InputError(f"Traj I form must be 'intended' or 'literal', got {form!r}")
    timing = TimingLaw(TRAJ_ONE_START, TRAJ_ONE_END, (2.0 / 3.0) * speed / radius,
                       _ramp_in_path_units(ramp, radius), outside=False)
    traj = PathTrajectory(f'Traj I {form} (R = {radius} m)', path, timing,
                          path_angle=lambda d: 1.5 * (d - TRAJ_ONE_START),
                          path_point=path_point)
    if max_tilt is not None:
        try:
            traj.check(max_tilt)
        except kin.WorkspaceError as exc:
            if form != 'literal':
                raise
            raise kin.WorkspaceError(
                f'{exc}. The literal form of Traj I passes through the singular direction '
                f'(0, -1, 0) at d = pi/2 (psi = 90 deg); use the intended form '
                f'v = (0, -cos d, -sin d)') from None
    return traj
