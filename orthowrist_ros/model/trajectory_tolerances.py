"""JTC's tolerances of a joint trajectory and the verdict on a goal (plain numpy).

As ros2_controllers' joint_trajectory_controller (tolerances.hpp): the defaults from its
parameters (`default_tolerances`), a goal's overrides over them (`goal_tolerances`: > 0 the
value, 0 the default, -1 erases), and the decision to go on, succeed or abort, a pure function
of the desired and actual state of the actuators and the time (`tolerance_verdict`), with
control_msgs' result codes (model/joint_trajectory.py).
"""

import math
from dataclasses import dataclass
from typing import NamedTuple, Optional, Sequence, Tuple

from ..errors import InputError
from .joint_trajectory import (
    ACTUATORS, FLOAT_EPSILON, GOAL_TOLERANCE_VIOLATED, Pair, PASSIVE, PATH_TOLERANCE_VIOLATED,
    SUCCESSFUL)


@dataclass(frozen=True)
class StateTolerance:
    """|error| bounds of one joint [rad], [rad/s], [rad/s^2]; 0 is not enforced."""

    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0


@dataclass(frozen=True)
class Tolerances:
    """Path (while moving) and goal (after the last point) tolerances per actuator.

    goal_time [s]: how long after the last point the goal tolerance may take to be met (0:
    not bounded by the goal, bounded by the caller's settle limit, see tolerance_verdict).
    """

    path: Tuple[StateTolerance, StateTolerance]
    goal: Tuple[StateTolerance, StateTolerance]
    goal_time: float = 0.0


def default_tolerances(trajectory: Pair, goal: Pair, stopped_velocity: float,
                       goal_time: float) -> Tolerances:
    """Build JTC's default tolerances from its parameters.

    trajectory, goal: constraints.<joint>.trajectory / .goal [rad] per actuator;
    stopped_velocity: stopped_velocity_tolerance [rad/s] (the goal's velocity bound);
    goal_time: constraints.goal_time [s].
    """
    return Tolerances(tuple(StateTolerance(position=p) for p in trajectory),
                      tuple(StateTolerance(position=p, velocity=stopped_velocity)
                            for p in goal), goal_time)


ERASE = -1.0


def resolve_tolerance(default: float, value: float) -> float:
    """Resolve a goal's tolerance over its default, as JTC: > 0 it, 0 the default, -1 none.

    Any other negative value raises InputError (JTC: an illegal tolerance).
    """
    if value > 0.0:
        return value
    if abs(value - ERASE) < FLOAT_EPSILON:
        return 0.0
    if value < 0.0 or not math.isfinite(value):
        raise InputError(f'illegal tolerance {value}')
    return default


JointTolerance = Tuple[str, float, float, float]  # name, position, velocity, acceleration


def goal_tolerances(defaults: Tolerances, path: Sequence[JointTolerance],
                    goal: Sequence[JointTolerance], goal_time: float
                    ) -> Tuple[Tolerances, Optional[str]]:
    """Give the goal's tolerances over the defaults (JTC's get_segment_tolerances of a goal).

    Returns (tolerances, why the defaults were kept or None). As JTC, an illegal value or a
    joint that is not the controller's makes the whole goal use the defaults; passive joints
    are passed over (they follow from the actuators).
    """
    try:
        time = resolve_tolerance(defaults.goal_time, goal_time)
    except InputError:
        return defaults, f'illegal goal_time_tolerance {goal_time} s: the default tolerances'
    result = {}
    for which, given, base in (('path_tolerance', path, defaults.path),
                               ('goal_tolerance', goal, defaults.goal)):
        tol = list(base)
        for name, position, velocity, acceleration in given:
            if name in PASSIVE:
                continue
            if name not in ACTUATORS:
                return defaults, (f"joint '{name}' in goal.{which} does not exist: the "
                                  'default tolerances')
            j = ACTUATORS.index(name)
            try:
                tol[j] = StateTolerance(
                    resolve_tolerance(base[j].position, position),
                    resolve_tolerance(base[j].velocity, velocity),
                    resolve_tolerance(base[j].acceleration, acceleration))
            except InputError as exc:
                return defaults, (f"joint '{name}' in goal.{which}: {exc}: the default "
                                  'tolerances')
        result[which] = tuple(tol)
    return Tolerances(result['path_tolerance'], result['goal_tolerance'], time), None


def within(error_q: Sequence[float], error_qd: Sequence[float],
           tolerance: Sequence[StateTolerance]) -> Optional[str]:
    """Which bound an error breaks (naming the joint, error and tolerance), or None.

    Accelerations are not measured (joint_states has none): their tolerances are not checked.
    """
    for j, tol in enumerate(tolerance):
        if tol.position > 0.0 and not abs(error_q[j]) <= tol.position:
            return (f'{ACTUATORS[j]} position error {error_q[j]:.6g} rad beyond '
                    f'{tol.position:g} rad')
        if tol.velocity > 0.0 and not abs(error_qd[j]) <= tol.velocity:
            return (f'{ACTUATORS[j]} velocity error {error_qd[j]:.6g} rad/s beyond '
                    f'{tol.velocity:g} rad/s')
    return None


class Verdict(NamedTuple):
    """What a goal comes to now: code None goes on; else its result code and error_string."""

    code: Optional[int]
    message: str = ''


def tolerance_verdict(desired_q: Sequence[float], desired_qd: Sequence[float],
                      actual_q: Sequence[float], actual_qd: Sequence[float],
                      past_end: Optional[float], tolerances: Tolerances,
                      settle_timeout: float, first_sample: bool = False) -> Verdict:
    """Go on, succeed or abort, as JTC's update decides, from the state and the time.

    desired / actual: the actuators' q [rad], qd [rad/s]; past_end [s]: time since the last
    point (None before it). Before it (and at the first sample) the path tolerance holds,
    else PATH_TOLERANCE_VIOLATED. From it: inside the goal tolerance SUCCESSFUL; outside
    GOAL_TOLERANCE_VIOLATED once past_end exceeds goal_time, or, with goal_time 0 (which JTC
    waits on for ever), settle_timeout [s]; else go on.
    """
    eq = (desired_q[0] - actual_q[0], desired_q[1] - actual_q[1])
    eqd = (desired_qd[0] - actual_qd[0], desired_qd[1] - actual_qd[1])
    if past_end is None or first_sample:
        broken = within(eq, eqd, tolerances.path)
        if broken is not None:
            return Verdict(PATH_TOLERANCE_VIOLATED,
                           f'Aborted due to path tolerance violation: {broken}')
    if past_end is None:
        return Verdict(None)
    broken = within(eq, eqd, tolerances.goal)
    if broken is None:
        return Verdict(SUCCESSFUL, 'Goal successfully reached!')
    limit = tolerances.goal_time if tolerances.goal_time > 0.0 else settle_timeout
    if past_end > limit:
        which = 'goal_time_tolerance' if tolerances.goal_time > 0.0 else 'settle_timeout'
        return Verdict(GOAL_TOLERANCE_VIOLATED,
                       f'Aborted due to {which} exceeding by {past_end - limit:.6f} seconds '
                       f'({past_end:.6f} s after the last point): {broken}')
    return Verdict(None)
