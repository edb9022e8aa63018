"""Tool-direction trajectories: the paper's test paths, jerk-limited timing, point-to-point moves.

All trajectories map time t [s] (from their own start, passed explicitly) to the tool direction
v (unit, wrist_base) and its first and second time derivatives. Path trajectories follow a
geometric path v(d) with a timing law d(t): constant rate d' in the steady part and, when ramp
limits are given, jerk-limited start and stop computed with ruckig (the paper starts at full
speed; a machine cannot). Point-to-point moves are planned with ruckig in actuator space, time
synchronised in both actuators and within their velocity, acceleration and jerk limits.
"""

import bisect
import math
from dataclasses import dataclass
from typing import Callable, Iterator, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Trajectory

from . import kinematics as kin
from .profiles import plan_velocity_change
from ..errors import InputError, OrthowristError

Motion = Tuple[np.ndarray, np.ndarray, np.ndarray]  # v, dv/dt, d2v/dt2, each (N, 3)
PathFunction = Callable[[np.ndarray], Motion]  # d -> v, dv/dd, d2v/dd2
Vec3 = Tuple[float, float, float]
PointMotion = Tuple[Vec3, Vec3, Vec3]
PathPoint = Callable[[float], PointMotion]  # the same path for one float d


@dataclass(frozen=True)
class RampLimits:
    """Jerk-limited start and stop of a path, as tool-tip limits along the path.

    acceleration [m/s^2] and jerk [m/s^3] of the tool tip's path speed; a path of radius R
    turns them into d'' <= acceleration / R and d''' <= jerk / R.
    """

    acceleration: float = 5.0
    jerk: float = 250.0

    def __post_init__(self) -> None:
        """Refuse non-positive or non-finite limits."""
        for name in ('acceleration', 'jerk'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f'ramp {name} must be positive and finite, got {value}')


@dataclass(frozen=True)
class JointLimits:
    """Per-actuator limits of a point-to-point move: [rad/s], [rad/s^2], [rad/s^3]."""

    velocity: float = 3.0
    acceleration: float = 40.0
    jerk: float = 1500.0

    def __post_init__(self) -> None:
        """Refuse non-positive or non-finite limits."""
        for name in ('velocity', 'acceleration', 'jerk'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f'joint {name} limit must be positive and finite, got {value}')


@dataclass(frozen=True)
class MotionLimits:
    """What the drives can do, per actuator: rate [rad/s], acceleration [rad/s^2], torque [N m].

    `model` (a dynamics.WristModel) turns the motion into torques by inverse dynamics; None
    skips the torque check.
    """

    max_rate: float
    max_acceleration: float
    max_torque: float
    model: object = None


class LimitError(OrthowristError, ValueError):
    """A plan beyond the drives' rate, acceleration or torque, naming where."""


# Pre-flight samples per batch: bounds the memory of the inverse dynamics of long plans.
_CHECK_CHUNK = 20000
# Pre-flight samples of one plan at most (1000 s of plan at 1 kHz; 0.4 - 1.6 us a sample on
# the development VM). The check runs in the callback that starts the plan, before its first
# set-point: in range parameters make plans of days (Traj II at 0.001 m/s, 1000 revolutions:
# 9.4e8 samples, 7.5 GB and minutes of checking), which would stall the node and every node
# of its process. Such a plan is refused unsampled.
MAX_CHECK_SAMPLES = 1_000_000


class ToolTrajectory:
    """Base of every trajectory: duration, batch and single-sample evaluation, pre-flight."""

    name = 'trajectory'
    duration: float = 0.0

    def sample(self, t: np.ndarray) -> Motion:
        """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) at times t (N,) [s]."""
        raise NotImplementedError

    def sample_point(self, t: float) -> Tuple[Tuple[float, ...], ...]:
        """One sample (v, vd, vdd) as 3-tuples of floats at time t [s]."""
        v, vd, vdd = self.sample(np.array([float(t)]))
        return tuple(v[0].tolist()), tuple(vd[0].tolist()), tuple(vdd[0].tolist())

    def check(self, max_tilt: float, rate: float = 1000.0,
              limits: Optional[MotionLimits] = None) -> None:
        """Pre-flight: raise naming where the trajectory leaves the workspace or the limits.

        Samples the whole trajectory at `rate` [Hz] (and its end point) before any motion:
        WorkspaceError for a direction outside the cone; with `limits`, LimitError for an
        actuator rate, acceleration or inverse-dynamics torque (no external load) beyond them,
        naming the sample, its time and the value; InputError, unsampled, for a plan of more
        than MAX_CHECK_SAMPLES samples. The refusal names the plan's first failing sample (at
        one sample: direction, rate, acceleration, torque, actuator_1 first), whatever the
        samples' chunks.
        """
        for _ in self.check_steps(max_tilt, rate, limits, _CHECK_CHUNK):
            pass

    def check_steps(self, max_tilt: float, rate: float = 1000.0,
                    limits: Optional[MotionLimits] = None, chunk: int = _CHECK_CHUNK
                    ) -> Iterator[str]:
        """check() in steps: yields between its stages, so that a caller can spread it.

        Per `chunk` of samples: the sampling (then the directions), the IK and the rate and
        acceleration limits, the inverse dynamics and the torque limit; the name of the
        stage just done is yielded after each but the plan's last. Exhausted without raising:
        the whole plan passed, with the same checks and words as check(). The node's goals
        are checked so, a step per tick after its set-points are out (stepwise_plan.py).
        """
        if not (math.isfinite(self.duration) and self.duration >= 0.0):
            raise InputError(f'{self.name} has no finite duration ({self.duration} s)')
        if not (isinstance(chunk, int) and chunk >= 1):
            raise InputError(f'pre-flight chunk must be a positive number of samples, got '
                             f'{chunk!r}')
        n = max(2, int(math.ceil(self.duration * rate)) + 1)
        if n > MAX_CHECK_SAMPLES:
            raise InputError(f'{self.name}: {self.duration:.6g} s at {rate:g} Hz is {n} '
                             f'set-points, more than the {MAX_CHECK_SAMPLES} a pre-flight '
                             'checks; refused before any motion')
        t_all = np.linspace(0.0, self.duration, n)
        dynamics = limits is not None and limits.model is not None
        for start in range(0, n, chunk):
            if start:
                yield 'chunk'
            t = t_all[start:start + chunk]
            v, vd, vdd = self.sample(t)
            # The plan's first failing sample whatever the chunk (a later stage looks only
            # before the failures found so far; at one sample directions, rate, acceleration,
            # torque in this order): (index in the chunk, the exception) or None.
            failure = None
            try:
                kin.check_directions(v, max_tilt, name=f'{self.name} direction', first=start)
            except kin.WorkspaceError as exc:
                i = _first_index(exc)  # of the plan
                where = ''
                if i is not None and 0 <= i - start < t.size:
                    where = f'{self.describe_time(t[i - start])} (sample {i} of the plan)'
                failure = (i - start if where else 0,
                           kin.WorkspaceError(f'{exc}{where}; refused before any motion'))
            if limits is not None and (failure is None or failure[0] > 0):
                yield 'directions'
                with np.errstate(all='ignore'):
                    q, qd, qdd = kin.ik_motion(v, vd, vdd)
                failure = self._bound_failure(t, start, 'rate', 'rad/s', qd[:, :2],
                                              limits.max_rate, failure)
                failure = self._bound_failure(t, start, 'acceleration', 'rad/s^2', qdd[:, :2],
                                              limits.max_acceleration, failure)
                if dynamics and (failure is None or failure[0] > 0):
                    yield 'kinematics'
                    from .dynamics import inverse_dynamics_joints
                    with np.errstate(all='ignore'):
                        tau = inverse_dynamics_joints(limits.model, q, qd, qdd)
                    failure = self._bound_failure(t, start, 'torque (inverse dynamics, no load)',
                                                  'N m', tau, limits.max_torque, failure)
            if failure is not None:
                raise failure[1]

    def _bound_failure(self, t: np.ndarray, start: int, what: str, unit: str,
                       values: np.ndarray, bound: float, failure):
        # The first sample of the chunk beyond `bound` before failure's (or failure).
        end = t.size if failure is None else failure[0]
        bad = ~(np.abs(values[:end]) <= bound)  # NaN counts as beyond
        if not bad.any():
            return failure
        i, j = np.argwhere(bad)[0]
        return i, LimitError(
            f'{self.name}: actuator_{j + 1} {what} {values[i, j]:.6g} {unit} beyond the '
            f'limit {bound:.6g} {unit} at sample {start + i}{self.describe_time(t[i])}'
            f'; refused before any motion')

    def describe_time(self, t: float) -> str:
        """Extra words naming where time t [s] lies (overridden by path trajectories)."""
        return f' (t = {t:.4f} s)'


def _first_index(exc: Exception) -> Optional[int]:
    words = str(exc).split()
    for a, b in zip(words, words[1:]):
        if a == 'sample' and b.isdigit():
            return int(b)
    return None


# --------------------------------------------------------------------------------------------
# Timing law of a path parameter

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


# --------------------------------------------------------------------------------------------
# Path trajectories

class PathTrajectory(ToolTrajectory):
    """A geometric path v(d) traversed with a TimingLaw."""

    def __init__(self, name: str, path: PathFunction, timing: TimingLaw,
                 path_angle: Optional[Callable[[float], float]] = None,
                 path_point: Optional[PathPoint] = None) -> None:
        """Combine a path function d -> (v, dv/dd, d2v/dd2) with its timing law.

        path_point: the same path for one float d (the nodes' per-set-point path, where a
        one-element numpy evaluation costs ~100 us); None falls back to `path`.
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


# --------------------------------------------------------------------------------------------
# Point-to-point moves in actuator space

class JointMove(ToolTrajectory):
    """Ruckig move of (q1, q2), time synchronised, mapped to the tool direction by FK."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, limits: JointLimits,
                 start_rate: Sequence[float] = (0.0, 0.0),
                 start_accel: Sequence[float] = (0.0, 0.0)) -> None:
        """Plan from actuator state `start` [rad] (+ rates, accelerations) to rest at `goal`."""
        inp = InputParameter(2)
        inp.current_position = [float(x) for x in start]
        inp.current_velocity = [float(x) for x in start_rate]
        inp.current_acceleration = [float(x) for x in start_accel]
        inp.target_position = [float(x) for x in goal]
        inp.target_velocity, inp.target_acceleration = [0.0, 0.0], [0.0, 0.0]
        inp.max_velocity = [limits.velocity] * 2
        inp.max_acceleration = [limits.acceleration] * 2
        inp.max_jerk = [limits.jerk] * 2
        self._traj = Trajectory(2)
        try:
            result = Ruckig(2).calculate(inp, self._traj)
        except Exception as exc:  # RuckigError (not a ValueError) on inputs it cannot take
            raise InputError(f'ruckig could not plan the move from {list(start)} to '
                             f'{list(goal)} rad: {exc}'.splitlines()[0]) from None
        if result not in (Result.Working, Result.Finished):
            raise InputError(f'ruckig could not plan the move from {list(start)} to '
                             f'{list(goal)} rad: {result}')
        self.duration = self._traj.duration
        self.limits = limits
        self.goal = np.asarray(goal, dtype=float)
        self.name = 'point-to-point move'

    def joint_sample(self, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actuator positions, rates, accelerations (each (N, 2)) at times t [s]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        at = self._traj.at_time
        # One array from ruckig's lists (0.56 ms for 221 samples, against 0.86 assigning
        # each sample's rows into a preallocated array).
        out = np.array([at(ti) for ti in t.tolist()], dtype=float).reshape(t.size, 3, 2)
        return out[:, 0], out[:, 1], out[:, 2]

    def sample(self, t: np.ndarray) -> Motion:
        """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) at times t (N,) [s]."""
        return kin.forward_motion(*self.joint_sample(t))

    def sample_point(self, t: float) -> PointMotion:
        """One sample (v, vd, vdd) at time t [s]: sample()'s arithmetic on floats.

        The node's per-set-point path: a one-element numpy evaluation cost 60 - 100 us a tick.
        """
        t = min(max(float(t), 0.0), self.duration)
        (q1, q2), (w1, w2), (a1, a2) = self._traj.at_time(t)
        return kin.forward_motion_values(q1, q2, w1, w2, a1, a2)


def point_to_point(v_start: Sequence[float], v_goal: Sequence[float],
                   limits: JointLimits = JointLimits(), max_tilt: Optional[float] = None,
                   start_rate: Sequence[float] = (0.0, 0.0),
                   start_accel: Sequence[float] = (0.0, 0.0),
                   check_path: bool = True) -> JointMove:
    """Smooth move from tool direction v_start to rest at v_goal (unit vectors, wrist_base).

    With max_tilt [rad] both ends and (check_path) the whole move are checked before it is
    returned; check_path=False where the caller pre-flights the move itself (the node samples
    it at its rate against the limits too: checking it here first doubled a goal's planning).
    start_rate / start_accel: actuator rates [rad/s] and accelerations at the start.
    """
    ends = np.array([v_start, v_goal], dtype=float)
    kin.check_directions(ends, math.pi / 2 if max_tilt is None else max_tilt,
                         name='move end point (0 start, 1 goal)')
    qa = kin.inverse_kinematics(ends)[:, :2]
    move = JointMove(qa[0], qa[1], limits, start_rate, start_accel)
    if max_tilt is not None and check_path:
        move.check(max_tilt)
    return move


class Sequence_(ToolTrajectory):
    """Segments played one after another (each ends where the next starts)."""

    def __init__(self, segments: List[ToolTrajectory], name: str = 'waypoints') -> None:
        """Chain `segments` in time."""
        if not segments:
            raise InputError('a trajectory sequence needs at least one segment')
        self.segments = segments
        self.starts = np.cumsum([0.0] + [s.duration for s in segments])
        self._starts = [float(x) for x in self.starts]
        self.duration = float(self.starts[-1])
        self.name = name

    def sample(self, t: np.ndarray) -> Motion:
        """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) at times t (N,) [s]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        idx = np.clip(np.searchsorted(self.starts, t, side='right') - 1, 0,
                      len(self.segments) - 1)
        out = [np.empty((t.size, 3)) for _ in range(3)]
        for k in np.unique(idx):
            m = idx == k
            for o, part in zip(out, self.segments[k].sample(t[m] - self.starts[k])):
                o[m] = part
        return out[0], out[1], out[2]

    def sample_point(self, t: float) -> PointMotion:
        """One sample (v, vd, vdd) at time t [s]: sample()'s segment choice on floats."""
        t = min(max(float(t), 0.0), self.duration)
        k = min(max(bisect.bisect_right(self._starts, t) - 1, 0), len(self.segments) - 1)
        return self.segments[k].sample_point(t - self._starts[k])


def waypoints(directions: Sequence[Sequence[float]], limits: JointLimits = JointLimits(),
              max_tilt: Optional[float] = None) -> Sequence_:
    """Stop-and-go moves through a list of tool directions (at least two)."""
    dirs = np.asarray(directions, dtype=float)
    if dirs.ndim != 2 or dirs.shape[1] != 3 or dirs.shape[0] < 2:
        raise InputError(f'waypoints must be a list of at least two 3-vectors, got shape '
                         f'{dirs.shape}')
    kin.check_directions(dirs, math.pi / 2 if max_tilt is None else max_tilt,
                         name='waypoint')
    return Sequence_([point_to_point(a, b, limits, max_tilt) for a, b in zip(dirs, dirs[1:])])


# --------------------------------------------------------------------------------------------
# Time scaling of a running path (pause, stop, resume)

def time_scaling(position: float, rate: float, acceleration: float, target: float,
                 max_acceleration: float, max_jerk: float):
    """(profile, fell back) of a change of the path's time rate s' to `target`.

    profiles.plan_velocity_change on the one coordinate s: jerk-limited with ruckig, its
    inputs cleaned, and a bounded fallback when it cannot plan, so a pause or a stop never
    fails.
    """
    prof = plan_velocity_change([position], [rate], [acceleration], max_acceleration, max_jerk,
                                [target])
    return prof, prof.fallback is not None


# --------------------------------------------------------------------------------------------
# Set-point tables (what the trajectory node publishes)

class SetpointTable(NamedTuple):
    """A trajectory sampled at a fixed rate, as `tool_setpoint` carries it (wrist_base)."""

    time: np.ndarray  # (N,) [s] from the trajectory start
    quaternion: np.ndarray  # (N, 4) terminal orientation (x, y, z, w)
    angular_velocity: np.ndarray  # (N, 3) [rad/s]
    angular_acceleration: np.ndarray  # (N, 3) [rad/s^2]
    tool_tip: np.ndarray  # (N, 3) [m], L v
    direction: np.ndarray  # (N, 3) v


def setpoint_table(trajectory: ToolTrajectory, rate: float,
                   tool_length: float) -> SetpointTable:
    """Sample `trajectory` at `rate` [Hz] from 0 to its end (inclusive), vectorised."""
    if not (math.isfinite(rate) and rate > 0.0):
        raise InputError(f'set-point rate must be positive, got {rate} Hz')
    n = int(math.floor(trajectory.duration * rate + 1e-9)) + 1
    t = np.arange(n) / rate
    if t[-1] < trajectory.duration:
        t = np.append(t, trajectory.duration)
    v, vd, vdd = trajectory.sample(t)
    rot, w, a = kin.terminal_motion(v, vd, vdd)
    return SetpointTable(t, kin.matrix_to_quaternion(rot), w, a, tool_length * v, v)


def terminal_point_of_direction(v: Vec3, vd: Vec3, vdd: Vec3
                                ) -> Tuple[Tuple[float, float, float, float], Vec3, Vec3]:
    """Terminal orientation (x, y, z, w), angular velocity [rad/s], acceleration [rad/s^2].

    Of one tool direction sample v (unit, wrist_base), dv/dt [1/s], d2v/dt2 [1/s^2], as a
    `tool_setpoint` carries it: kinematics.terminal_point(*kinematics.ik_point(v, vd, vdd))
    bit for bit, computing only the joints it needs (actuator_1, passive_3: R_t = Rot(e1, q1)
    Rot(x, th3)), with the same arithmetic. The caller keeps v inside the workspace.
    """
    vx, vy, vz = v
    dx, dy, dz = vd
    ax, ay, az = vdd
    # ik_point's q1, th3 and their rates and accelerations.
    q1, th3 = math.atan2(vx, -vz), math.asin(vy)
    d1 = vx * vx + vz * vz
    n1 = vx * dz - vz * dx
    c3s = 1.0 - vy * vy
    c3 = math.sqrt(c3s)
    w1, w3 = n1 / d1, dy / c3
    a1 = ((vx * az - vz * ax) * d1 - n1 * 2.0 * (vx * dx + vz * dz)) / (d1 * d1)
    a3 = ay / c3 + dy * dy * vy / (c3s * c3)
    # terminal_point: the quaternion of Rot(-y, q1) Rot(x, th3), w_t and a_t.
    qy, qw = -math.sin(0.5 * q1), math.cos(0.5 * q1)
    bx, bw = math.sin(0.5 * th3), math.cos(0.5 * th3)
    s1, c1 = math.sin(q1), math.cos(q1)
    return ((qw * bx, bw * qy, -qy * bx, qw * bw), (w3 * c1, -w1, w3 * s1),
            (a3 * c1 - w3 * w1 * s1, -a1, a3 * s1 + w3 * w1 * c1))
