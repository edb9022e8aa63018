"""Point-to-point moves, sequences of them, waypoints, and the time scaling of a running path.

Point-to-point moves are planned with ruckig in actuator space, time synchronised in both
actuators and within their velocity, acceleration and jerk limits (limits.JointLimits), and
mapped to the tool direction (unit, wrist_base) by the forward kinematics. time_scaling plans
a jerk-limited change of a path's time rate (a pause, a stop, a resume: path_time.py).
"""

import bisect
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from . import kinematics as kin
from .limits import JointLimits
from .profiles import plan_velocity_change
from .tool_trajectory import Motion, PointMotion, ToolTrajectory
from ..errors import InputError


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
        # One array from ruckig's lists: cheaper than assigning each sample's rows into a
        # preallocated array (tools/profile_goals.py).
        out = np.array([at(ti) for ti in t.tolist()], dtype=float).reshape(t.size, 3, 2)
        return out[:, 0], out[:, 1], out[:, 2]

    def sample(self, t: np.ndarray) -> Motion:
        """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) at times t (N,) [s]."""
        return kin.forward_motion(*self.joint_sample(t))

    def sample_point(self, t: float) -> PointMotion:
        """One sample (v, vd, vdd) at time t [s]: sample()'s arithmetic on floats.

        The node's per-set-point path, where a one-element numpy evaluation costs more than
        the float arithmetic (tools/profile_cycle.py).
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
