"""A joint trajectory as joint_trajectory_controller (JTC) takes and plays it (plain numpy).

The semantics of ros2_controllers' joint_trajectory_controller (Jazzy) on the two actuated
joints actuator_1, actuator_2 (kinematics.ACTUATOR_NAMES), without ROS: the goal's points are
checked (`actuator_points`: joint names, sizes, times, finite values, the passive joints), the
trajectory is interpolated between them as JTC does (`JointTrajectory`: linear with positions
only, cubic with velocities, quintic with accelerations; the segment from the state the wrist
is in to the first point interpolated alike) and sampled before anything moves against the
workspace cone, the rate, acceleration and inverse-dynamics torque limits (`check`); the
tolerances and the verdict to go on, succeed or abort are in model/trajectory_tolerances.py.
Error codes are control_msgs' (the FollowJointTrajectory result).

Times are seconds passed explicitly: a trajectory's time 0 is the instant of the state it
starts from (`before`), the time its first set-point is played; `start_offset` places the
points' time_from_start 0 on that time line (the header stamp less that instant, 0 for a
trajectory stamped 0, which starts now).

Passive joints (passive_3, passive_4) follow from the actuators: a goal may name them, and is
then accepted only if each point's passive positions are those of the actuators' closure
(kinematics.passive_motion_point) within `passive_tolerance` [rad]; their velocities and
accelerations are not used. A goal without both actuators is refused (INVALID_JOINTS).
"""

import bisect
import math
from dataclasses import dataclass
from typing import Generator, List, Optional, Sequence, Tuple

import numpy as np

from . import kinematics as kin
from .dynamics import inverse_dynamics_joints
from ..interface import Refusal
from .tool_trajectory import CHECK_CHUNK, MAX_CHECK_SAMPLES, ToolTrajectory
from .trajectory_segments import segments_coefficients
from ..errors import InputError

# control_msgs/action/FollowJointTrajectory result codes.
SUCCESSFUL = 0
INVALID_GOAL = -1
INVALID_JOINTS = -2
OLD_HEADER_TIMESTAMP = -3
PATH_TOLERANCE_VIOLATED = -4
GOAL_TOLERANCE_VIOLATED = -5
CODE_NAMES = {SUCCESSFUL: 'SUCCESSFUL', INVALID_GOAL: 'INVALID_GOAL',
              INVALID_JOINTS: 'INVALID_JOINTS', OLD_HEADER_TIMESTAMP: 'OLD_HEADER_TIMESTAMP',
              PATH_TOLERANCE_VIOLATED: 'PATH_TOLERANCE_VIOLATED',
              GOAL_TOLERANCE_VIOLATED: 'GOAL_TOLERANCE_VIOLATED'}

ACTUATORS = kin.ACTUATOR_NAMES
PASSIVE = kin.JOINT_NAMES[2:]
# JTC's test for a zero velocity at the trajectory's end (std::numeric_limits<float>::epsilon).
FLOAT_EPSILON = 1.1920929e-07

Pair = Tuple[float, float]
# A check samples a trajectory at most MAX_CHECK_SAMPLES times, in chunks of CHECK_CHUNK
# samples (its memory bounded): the bounds of the node's pre-flight (tool_trajectory.py).


class GoalRefusal(Refusal):
    """Why a goal is refused: a Refusal of kind the control_msgs result's name, lower case.

    code: the result's error code (control_msgs FollowJointTrajectory.Result); the text is
    its error_string, naming where.
    """

    code: int

    def __new__(cls, code: int, message: str) -> 'GoalRefusal':
        """Refuse with result `code` (one of CODE_NAMES) and error_string `message`."""
        obj = super().__new__(cls, message, CODE_NAMES[code].lower())
        obj.code = code
        return obj

    @property
    def message(self) -> str:
        """The error_string: the refusal's text."""
        return str(self)


@dataclass(frozen=True)
class TrajectoryPoint:
    """One point of a trajectory: time_from_start [s], positions [rad] and their rates.

    velocities [rad/s] and accelerations [rad/s^2] may be empty (as in trajectory_msgs), which
    chooses the interpolation of the segments the point bounds.
    """

    time_from_start: float
    positions: Tuple[float, ...]
    velocities: Tuple[float, ...] = ()
    accelerations: Tuple[float, ...] = ()
    effort: Tuple[float, ...] = ()


@dataclass(frozen=True)
class ActuatorState:
    """The actuators' positions [rad], rates [rad/s] and accelerations [rad/s^2]."""

    q: Pair
    qd: Pair = (0.0, 0.0)
    qdd: Pair = (0.0, 0.0)


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(x) for x in values)


def header_refusal(stamp: float, last_time_from_start: float, now: float
                   ) -> Optional[GoalRefusal]:
    """OLD_HEADER_TIMESTAMP for a stamped trajectory that ends before now, as JTC; or None.

    stamp [s] (0: start now, never old), the last point's time_from_start [s], now [s]: all on
    the node clock.
    """
    if stamp != 0.0 and stamp + last_time_from_start < now:
        return GoalRefusal(OLD_HEADER_TIMESTAMP,
                           f'the trajectory stamped {stamp:.6f} s ends at '
                           f'{stamp + last_time_from_start:.6f} s, before now ({now:.6f} s)')
    return None


def actuator_points(joint_names: Sequence[str], points: Sequence[TrajectoryPoint],
                    passive_tolerance: float = 1e-3,
                    allow_nonzero_velocity_at_trajectory_end: bool = False
                    ) -> Tuple[Optional[GoalRefusal], List[TrajectoryPoint]]:
    """Check a goal's names and points; return (refusal or None, the points on the actuators).

    As JTC's validate_trajectory_msg (no partial goals, no integration, no effort): unknown,
    repeated or missing joints INVALID_JOINTS; no points, a size that is not the names',
    times not strictly increasing (or negative), non-finite values, accelerations without
    velocities, a last point that still moves, passive positions off the actuators' closure
    INVALID_GOAL. The points returned hold actuator_1, actuator_2 in that order.
    """
    names = list(joint_names)
    if not names:
        return GoalRefusal(INVALID_JOINTS, 'the trajectory names no joints'), []
    for name in names:
        if name not in kin.JOINT_NAMES:
            return GoalRefusal(INVALID_JOINTS, f'unknown joint {name!r}: the wrist has '
                               f'{", ".join(kin.JOINT_NAMES)}'), []
        if names.count(name) > 1:
            return GoalRefusal(INVALID_JOINTS, f'joint {name!r} named twice'), []
    missing = [a for a in ACTUATORS if a not in names]
    if missing:
        return GoalRefusal(INVALID_JOINTS, f'the trajectory misses {", ".join(missing)}: '
                           f'it must command {" and ".join(ACTUATORS)} (partial goals are '
                           'refused, as allow_partial_joints_goal false)'), []
    if not points:
        return GoalRefusal(INVALID_GOAL, 'the trajectory has no points'), []
    n = len(names)
    index = [names.index(a) for a in ACTUATORS]
    passive = [(names.index(p), k) for k, p in enumerate(PASSIVE) if p in names]
    out: List[TrajectoryPoint] = []
    previous = None
    for i, p in enumerate(points):
        t = p.time_from_start
        if not math.isfinite(t) or t < 0.0:
            return GoalRefusal(INVALID_GOAL, f'point {i}: time_from_start {t} s is not a '
                               'finite time at or after the start'), []
        if previous is not None and t <= previous:
            return GoalRefusal(INVALID_GOAL, f'time_from_start is not strictly increasing: '
                               f'point {i - 1} at {previous} s, point {i} at {t} s'), []
        previous = t
        for field, values, required in (('positions', p.positions, True),
                                        ('velocities', p.velocities, False),
                                        ('accelerations', p.accelerations, False)):
            if (required or values) and len(values) != n:
                return GoalRefusal(INVALID_GOAL, f'point {i}: {len(values)} {field} for {n} '
                                   'joint names'), []
            if not _finite(values):
                return GoalRefusal(INVALID_GOAL, f'point {i}: {field} {list(values)} are not '
                                   'all finite'), []
        if p.effort:
            return GoalRefusal(INVALID_GOAL, f'point {i}: effort is given; the wrist takes '
                               'positions (with velocities, accelerations) only'), []
        if p.accelerations and not p.velocities:
            return GoalRefusal(INVALID_GOAL, f'point {i}: accelerations without velocities '
                               '(JTC interpolates no such segment)'), []
        q = tuple(float(p.positions[j]) for j in index)
        qd = tuple(float(p.velocities[j]) for j in index) if p.velocities else ()
        qdd = tuple(float(p.accelerations[j]) for j in index) if p.accelerations else ()
        if passive:
            closure = kin.passive_motion_point(q[0], q[1], 0.0, 0.0)[:2]
            for j, k in passive:
                off = float(p.positions[j]) - closure[k]
                if not abs(off) <= passive_tolerance:
                    return GoalRefusal(INVALID_GOAL, (
                        f'point {i}: {PASSIVE[k]} at {p.positions[j]:.6g} rad is not where the '
                        f'actuators put it ({closure[k]:.6g} rad, off by {off:.3g} rad, beyond '
                        f'passive_tolerance {passive_tolerance:g} rad)')), []
        out.append(TrajectoryPoint(float(t), q, qd, qdd))
    last = out[-1]
    if not allow_nonzero_velocity_at_trajectory_end:
        for j, w in enumerate(last.velocities):
            if abs(w) > FLOAT_EPSILON:
                return GoalRefusal(INVALID_GOAL, f'the last point (point {len(out) - 1}) has '
                                   f'{ACTUATORS[j]} velocity {w:.6g} rad/s, not 0'), []
    return None, out


def check_samples(duration: float, rate: float) -> int:
    """How many samples the check of a play of `duration` [s] takes at `rate` [Hz].

    MAX_CHECK_SAMPLES + 1 for a longer play (inf and NaN too): such a one is refused unsampled.
    """
    periods = duration * rate  # of set-points after the first [-]
    if not periods <= MAX_CHECK_SAMPLES - 1:
        return MAX_CHECK_SAMPLES + 1
    return max(2, int(math.ceil(periods)) + 1)


_D1 = np.arange(6.0)  # k: d/dtau of tau^k
_D2 = np.arange(6.0) * np.arange(-1.0, 5.0)  # k (k - 1)


class JointTrajectory:
    """The actuators' trajectory from the state `before` (time 0) through `points`.

    points: on the actuators (actuator_points), time_from_start strictly increasing;
    start_offset [s]: where their time_from_start 0 lies after time 0 (a header stamp less
    the instant of `before`; 0 for an unstamped trajectory). Segments ending at or before
    time 0 are never played (JTC samples from now); the first one played starts at `before`
    when the first point lies ahead, else wherever time 0 falls in the points' segments.
    """

    def __init__(self, points: Sequence[TrajectoryPoint], before: ActuatorState,
                 start_offset: float = 0.0) -> None:
        """Interpolate the segments (JTC's degrees) on the time line of `before`."""
        if not points:
            raise InputError('a joint trajectory needs at least one point')
        if not math.isfinite(start_offset):
            raise InputError(f'start_offset must be finite, got {start_offset}')
        self.points = list(points)
        self.before = before
        self.start_offset = float(start_offset)
        times = [start_offset + p.time_from_start for p in self.points]
        self.times = times  # of the points, on the time line of `before` [s]
        first = TrajectoryPoint(0.0, tuple(before.q), tuple(before.qd), tuple(before.qdd))
        if not self.points[0].velocities:
            first = TrajectoryPoint(0.0, tuple(before.q))  # JTC: the first point's degree
        elif not self.points[0].accelerations:
            first = TrajectoryPoint(0.0, tuple(before.q), tuple(before.qd))
        # Segments (start time, duration, coefficients, index of the point it ends at), the
        # coefficients of all at once (a goal may have many points).
        played = [i for i in range(1, len(self.points)) if times[i] > 0.0]
        starts = [self.points[i - 1] for i in played]
        ends = [self.points[i] for i in played]
        spans = [(times[i - 1], times[i] - times[i - 1]) for i in played]
        if times[0] > 0.0:
            starts, ends, spans, played = ([first] + starts, [self.points[0]] + ends,
                                           [(0.0, times[0])] + spans, [0] + played)
        # Coefficients of huge or tiny segments may overflow: check() refuses them by name.
        with np.errstate(all='ignore'):
            self._stacked = segments_coefficients(starts, ends, [d for _, d in spans])
        self.segments: List[Tuple[float, float, np.ndarray, int]] = [
            (t0, d, self._stacked[k], i) for k, ((t0, d), i) in enumerate(zip(spans, played))]
        self.duration = max(0.0, times[-1])  # of the play, from time 0 [s]
        self._starts = np.array([t0 for t0, _ in spans]) if spans else None
        self._start_list = [float(t0) for t0, _ in spans]
        # Where each segment ends [s] (the last: the play's end), for the rate steps.
        self._ends = [t0 + d for t0, d in spans[:-1]] + ([self.duration] if spans else [])
        # [segment][joint] -> (c0 .. c5) as floats: sample_point's Horner rule.
        self._coefficients = self._stacked.transpose(0, 2, 1).tolist()
        last = self.points[-1]
        self._end = (np.asarray(last.positions, float),
                     np.asarray(last.velocities or (0.0, 0.0), float),
                     np.asarray(last.accelerations or (0.0, 0.0), float))
        self._end_point = tuple(tuple(float(x) for x in e) for e in self._end)

    def segment_index(self, t: np.ndarray) -> np.ndarray:
        """Index of the segment each time t [s] lies in (-1 past the last point)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self._starts is None:
            return np.full(t.shape, -1)
        k = np.clip(np.searchsorted(self._starts, t, side='right') - 1, 0, None)
        return np.where(t >= self.duration, -1, k)

    def sample(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actuator q, qd, qdd (each (N, 2)) at times t (N,) [s] from the start state's time.

        Past the last point the last point is held (its velocities, zero when not given).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        q, qd, qdd = (np.empty((t.size, 2)) for _ in range(3))
        k = self.segment_index(t)
        end = k < 0
        q[end], qd[end], qdd[end] = self._end
        inside = ~end
        if inside.any():
            # Every sample's segment at once (no loop over the segments: a goal may have many).
            ki = k[inside]
            c = self._stacked[ki]  # (n, 6, 2)
            tau = t[inside] - self._starts[ki]
            powers = tau[:, None] ** np.arange(6.0)  # (n, 6)
            q[inside] = np.einsum('nk,nkj->nj', powers, c)
            qd[inside] = np.einsum('nk,nkj->nj', powers[:, :5], c[:, 1:] * _D1[1:, None])
            qdd[inside] = np.einsum('nk,nkj->nj', powers[:, :4], c[:, 2:] * _D2[2:, None])
        return q, qd, qdd

    def sample_point(self, t: float) -> Tuple[Pair, Pair, Pair]:
        """sample() at one time t [s] on floats: (q, qd, qdd) as 2-tuples.

        The per-set-point path (Horner's rule on the segment's coefficients, no arrays).
        """
        t = float(t)
        if not t < self.duration or not self._coefficients:
            return self._end_point
        k = max(bisect.bisect_right(self._start_list, t) - 1, 0)
        tau = t - self._start_list[k]
        out = []
        for c0, c1, c2, c3, c4, c5 in self._coefficients[k]:
            out.append((((((c5 * tau + c4) * tau + c3) * tau + c2) * tau + c1) * tau + c0,
                        (((5.0 * c5 * tau + 4.0 * c4) * tau + 3.0 * c3) * tau + 2.0 * c2) * tau
                        + c1,
                        ((20.0 * c5 * tau + 12.0 * c4) * tau + 6.0 * c3) * tau + 2.0 * c2))
        (q1, w1, a1), (q2, w2, a2) = out
        return (q1, q2), (w1, w2), (a1, a2)

    def describe(self, t: float) -> str:
        """Name where time t [s] lies: the points the segment joins, the time."""
        k = int(self.segment_index(np.array([t]))[0])
        if k < 0:
            return f'at the last point (point {len(self.points) - 1}, t = {t:.4f} s)'
        return f'{self._segment_words(k)} (t = {t:.4f} s)'

    def _segment_words(self, k: int) -> str:
        # Segment k by the points it joins.
        end = self.segments[k][3]
        if k == 0 and self.times[0] > 0.0:
            return 'between the start and point 0'
        return f'between points {end - 1} and {end}'

    def check(self, max_tilt: float, rate: float, max_rate: float, max_acceleration: float,
              max_torque: float, model=None, where: Sequence[Tuple[str, Pair]] = (),
              start_tolerance: float = math.inf) -> Optional[GoalRefusal]:
        """Sample the whole trajectory before anything moves; INVALID_GOAL naming where, or None.

        At the times the node plays it, k / rate [Hz] from time 0 (its ticks), and at the end:
        the tool direction (FK) tilted less than max_tilt [rad], |qd| <= max_rate [rad/s],
        |qdd| <= max_acceleration [rad/s^2] and, with `model` (a dynamics.WristModel), the
        inverse-dynamics torques (no load) within max_torque [N m]; a step of the rates at a
        point (a linear segment's corner, the start) taken as the acceleration of one period
        1 / rate within max_acceleration; and the trajectory's position at time 0 within
        start_tolerance [rad] of each (name, q) of `where` (the wrist measured, the set-point
        streamed). A segment whose interpolation is not finite (a first point 1e-300 s ahead,
        a velocity of 1e308 rad/s) is refused naming it, before any sample; so is a trajectory
        of more than MAX_CHECK_SAMPLES set-points, unsampled. Never raises on finite or
        non-finite values, and warns of none. In one call: check_steps with chunks of
        CHECK_CHUNK samples.
        """
        steps = self.check_steps(max_tilt, rate, max_rate, max_acceleration, max_torque, model,
                                 where, start_tolerance)
        while True:
            try:
                next(steps)
            except StopIteration as end:
                return end.value

    def check_steps(self, max_tilt: float, rate: float, max_rate: float,
                    max_acceleration: float, max_torque: float, model=None,
                    where: Sequence[Tuple[str, Pair]] = (), start_tolerance: float = math.inf,
                    chunk: Optional[int] = None
                    ) -> Generator[str, None, Optional[GoalRefusal]]:
        """check() a chunk of `chunk` samples (default CHECK_CHUNK) at a time, spread by a caller.

        A generator: per chunk, the rate steps up to its last sample and its samples'
        directions, rates and accelerations, then (yielding 'limits') the passive joints'
        motion of the samples before the first failure found, then (yielding 'kinematics')
        their inverse dynamics; 'chunk' is yielded before each chunk but the first (whose step
        also refuses a segment that is not finite, the start's distance and a trajectory of
        too many samples). It returns what check() returns, the same refusal whatever the
        chunk: the trajectory's first failure in time, a rate step before a sample at the same
        time, at one sample the direction, rate, acceleration, torque in this order.
        """
        chunk = CHECK_CHUNK if chunk is None else chunk
        if isinstance(chunk, bool) or not (isinstance(chunk, int) and chunk >= 1):
            raise InputError(f'check chunk must be a positive number of samples, got {chunk!r}')
        with np.errstate(all='ignore'):
            refusal = self._unsampled_refusal(rate, where, start_tolerance)
        if refusal is not None:
            return refusal
        n = check_samples(self.duration, rate)
        checked = -math.inf  # the rate steps up to this time passed [s]
        for start in range(0, n, chunk):
            if start:
                yield 'chunk'
            # The ticks the node plays the trajectory at (its path time k / rate), the last
            # one at the end: a limit touched between two of them is not played.
            t = np.minimum(np.arange(start, min(start + chunk, n)) / rate, self.duration)
            # The rate steps up to this chunk's last sample (the last chunk: all that are
            # left), then its samples' directions, rates and accelerations.
            until = float(t[-1]) if start + chunk < n else math.inf
            with np.errstate(all='ignore'):
                first = self._step_failure(checked, until, rate, max_acceleration)
                q, qd, qdd = self.sample(t)
                tilt, failure = self._kinematic_failure(q, qd, qdd, max_tilt, max_rate,
                                                        max_acceleration)
            # The samples before the first failure found may still fail the torque limit.
            before = t.size
            if first is not None and (failure is None or first[0] <= t[failure]):
                before = int(np.searchsorted(t, first[0], side='left'))
            elif failure is not None:
                before = failure
                first = (float(t[failure]), self._sample_refusal(
                    t[failure], q[failure], qd[failure], qdd[failure], tilt[failure], None,
                    failure, max_tilt, max_rate, max_acceleration, max_torque))
            if model is not None and before > 0:
                yield 'limits'
                with np.errstate(all='ignore'):
                    joints = kin.actuator_motion(q[:before], qd[:before], qdd[:before])
                yield 'kinematics'
                with np.errstate(all='ignore'):
                    tau = inverse_dynamics_joints(model, *joints)
                bad = np.flatnonzero(~(np.abs(tau) <= max_torque).all(1))
                if bad.size:
                    i = int(bad[0])
                    return self._sample_refusal(t[i], q[i], qd[i], qdd[i], tilt[i], tau, i,
                                                max_tilt, max_rate, max_acceleration,
                                                max_torque)
            if first is not None:
                return first[1]
            checked = until
        return None

    def samples(self, rate: float) -> int:
        """How many samples check() takes at `rate` [Hz] (check_samples)."""
        return check_samples(self.duration, rate)

    def _unsampled_refusal(self, rate: float, where: Sequence[Tuple[str, Pair]],
                           start_tolerance: float) -> Optional[GoalRefusal]:
        # What is refused before any sample: a segment whose interpolation is not finite, the
        # start away from `where`, more samples than a check takes.
        for k, (t0, dt, c, _) in enumerate(self.segments):
            if not np.isfinite(c).all():
                return GoalRefusal(INVALID_GOAL, (
                    f'{self._segment_words(k)} (t = {t0:.4f} s): the interpolation over '
                    f'{dt:.6g} s is not finite (it overflows)'))
        q0 = self.sample_point(0.0)[0]
        for name, here in where:
            for j in range(2):
                off = q0[j] - here[j]
                if not abs(off) <= start_tolerance:
                    return GoalRefusal(INVALID_GOAL, (
                        f'the trajectory starts {abs(off):.4g} rad from where the wrist is: '
                        f'{ACTUATORS[j]} at {q0[j]:.6g} rad at its start, {here[j]:.6g} rad '
                        f'{name}, beyond start_tolerance {start_tolerance:g} rad'))
        periods = self.duration * rate  # of set-points after the first [-]
        if check_samples(self.duration, rate) > MAX_CHECK_SAMPLES:
            return GoalRefusal(INVALID_GOAL, (
                f'the trajectory ends {self.duration:.6g} s after its start (its last point, '
                f'point {len(self.points) - 1}): at {rate:g} Hz {periods + 1:.6g} set-points, '
                f'more than the {MAX_CHECK_SAMPLES} a check samples'))
        return None

    def _kinematic_failure(self, q, qd, qdd, max_tilt, max_rate, max_acceleration):
        # The tool's tilt at the samples (FK) and the index of the first sample leaving the
        # cone or beyond the rate or acceleration limit, or None.
        v = kin.forward_kinematics(q)
        tilt = np.arccos(np.clip(-v[:, 2], -1.0, 1.0))
        bad = ~(tilt < max_tilt) | ~(np.abs(qd) <= max_rate).all(1) \
            | ~(np.abs(qdd) <= max_acceleration).all(1)
        found = np.flatnonzero(bad)
        return tilt, (int(found[0]) if found.size else None)

    def _sample_refusal(self, t, q, qd, qdd, tilt, tau, i, max_tilt, max_rate,
                        max_acceleration, max_torque) -> GoalRefusal:
        where = self.describe(t)
        if not tilt < max_tilt:
            return GoalRefusal(INVALID_GOAL, (
                f'{where}: the tool axis leaves the workspace cone, tilted '
                f'{math.degrees(tilt):.3f} deg from -z (actuators at {q[0]:.6g}, {q[1]:.6g} rad'
                f'), limit workspace.max_tilt {math.degrees(max_tilt):.3f} deg'))
        for what, unit, values, bound in (('rate', 'rad/s', qd, max_rate),
                                          ('acceleration', 'rad/s^2', qdd, max_acceleration),
                                          ('torque (inverse dynamics, no load)', 'N m',
                                           None if tau is None else tau[i], max_torque)):
            if values is None:
                continue
            for j in range(2):
                if not abs(values[j]) <= bound:
                    return GoalRefusal(INVALID_GOAL, (
                        f'{where}: {ACTUATORS[j]} {what} {values[j]:.6g} {unit} beyond the '
                        f'limit {bound:.6g} {unit}'))
        raise AssertionError('a sample refused without a reason')  # pragma: no cover

    def _step_failure(self, after: float, until: float, rate: float,
                      max_acceleration: float) -> Optional[Tuple[float, GoalRefusal]]:
        # The first step of the rates at a time in (after, until] (at time 0 from the start
        # state, at each point between two segments, at the last point) steeper than
        # max_acceleration over one period: (its time, the refusal), or None.
        times, left, names = [], [], []
        if after < 0.0 <= until:
            times.append(0.0)
            left.append(np.asarray(self.before.qd, float))
            names.append('at the start')
        if self.segments and self.duration > 0.0:
            ends, last = self._ends, len(self.segments) - 1
            lo, hi = bisect.bisect_right(ends, after), bisect.bisect_right(ends, until)
            if hi > lo:
                # The rates just before each corner: the segments' ends, at once.
                dt = np.array([seg[1] for seg in self.segments[lo:hi]])
                left.extend(np.einsum('sk,skj->sj', dt[:, None] ** np.arange(5.0),
                                      self._stacked[lo:hi, 1:] * _D1[1:, None]))
            for k in range(lo, hi):
                times.append(ends[k])
                end = self.segments[k][3]
                names.append(f'at point {end}' if k < last
                             else f'at the last point, point {end}')
        if not times:
            return None
        t = np.array(times)
        right = self.sample(t)[1]
        right[t >= self.duration] = self._end[1]
        for t_c, l_c, r_c, name in zip(times, left, right, names):
            for j in range(2):
                step = float(r_c[j] - l_c[j])
                if not abs(step) * rate <= max_acceleration:
                    return t_c, GoalRefusal(INVALID_GOAL, (
                        f'{name} (t = {t_c:.4f} s): {ACTUATORS[j]} rate steps by {step:.6g} '
                        f'rad/s, {abs(step) * rate:.6g} rad/s^2 over one set-point period (1 / '
                        f'{rate:g} Hz), beyond the acceleration limit {max_acceleration:.6g} '
                        'rad/s^2'))
        return None


# --------------------------------------------------------------------------------------------
# The plan trajectory_node plays: the tool direction of the actuators' trajectory

class JointTrajectoryPlan(ToolTrajectory):
    """A JointTrajectory as trajectory_node plays its plans: the tool direction by FK.

    sample_point(t) / sample(t) give v, dv/dt, d2v/dt2 (kinematics.forward_motion) of the
    actuators' trajectory at its time t [s]; `last_time` is the latest time sample_point was
    asked for (the time the node has played, None before its first set-point). The follower
    compares a measurement with `trajectory` at the measurement's own stamp.
    """

    def __init__(self, trajectory: JointTrajectory, name: str = 'follow_joint_trajectory'
                 ) -> None:
        """Play `trajectory` from its time 0."""
        self.trajectory = trajectory
        self.duration = trajectory.duration
        self.name = name
        self.last_time: Optional[float] = None

    def sample(self, t: np.ndarray):
        """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) at times t (N,) [s]."""
        return kin.forward_motion(*self.trajectory.sample(t))

    def sample_point(self, t: float):
        """One sample (v, vd, vdd) as 3-tuples at time t [s]; kept as the played time."""
        t = min(max(float(t), 0.0), self.duration)
        self.last_time = t
        (q1, q2), (w1, w2), (a1, a2) = self.trajectory.sample_point(t)
        return kin.forward_motion_values(q1, q2, w1, w2, a1, a2)
