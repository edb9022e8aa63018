"""The base of every tool-direction trajectory: sampling and the pre-flight.

A trajectory maps time t [s] (from its own start, passed explicitly) to the tool direction v
(unit, wrist_base) and its first and second time derivatives. The pre-flight (check,
check_steps) samples a whole plan before any motion against the workspace cone and the drives'
limits (limits.MotionLimits: rates, accelerations, inverse-dynamics torques). The trajectories
themselves: path_laws.py (Traj I, Traj II), moves.py (point-to-point moves, sequences).
"""

import math
from typing import Iterator, Optional, Tuple

import numpy as np

from . import kinematics as kin
from .dynamics import inverse_dynamics_joints
from .limits import LimitError, MotionLimits
from ..errors import InputError

Motion = Tuple[np.ndarray, np.ndarray, np.ndarray]  # v, dv/dt, d2v/dt2, each (N, 3)
Vec3 = Tuple[float, float, float]
PointMotion = Tuple[Vec3, Vec3, Vec3]

# Pre-flight samples per batch: bounds the memory of the inverse dynamics of long plans.
CHECK_CHUNK = 20000
# Pre-flight samples of one plan at most (1000 s of plan at 1 kHz; tools/profile_goals.py
# times the check). The check runs in the callback that starts the plan, before its first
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
        for _ in self.check_steps(max_tilt, rate, limits, CHECK_CHUNK):
            pass

    def check_steps(self, max_tilt: float, rate: float = 1000.0,
                    limits: Optional[MotionLimits] = None, chunk: int = CHECK_CHUNK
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
