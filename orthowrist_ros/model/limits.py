"""What a plan may ask of the wrist: path speed ramps, move limits, the drives' limits.

RampLimits (the jerk-limited start and stop of a path), JointLimits (a point-to-point move's
actuator limits), MotionLimits (what the drives can do, checked by the pre-flight,
tool_trajectory.py) and LimitError (a plan beyond them). Plain values, no ROS.
"""

import math
from dataclasses import dataclass
from typing import Iterable

from ..errors import InputError, OrthowristError


def check_bounds(owner: object, names: Iterable[str], message: str,
                 zero: bool = False) -> None:
    """Refuse the first field of `owner` in `names` not finite and > 0 (>= 0 with `zero`).

    Raise InputError(message.format(name=..., value=...)): the message names the field.
    """
    for name in names:
        value = getattr(owner, name)
        if not (math.isfinite(value) and (value >= 0.0 if zero else value > 0.0)):
            raise InputError(message.format(name=name, value=value))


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
        check_bounds(self, ('acceleration', 'jerk'),
                     'ramp {name} must be positive and finite, got {value}')


@dataclass(frozen=True)
class JointLimits:
    """Per-actuator limits of a point-to-point move: [rad/s], [rad/s^2], [rad/s^3]."""

    velocity: float = 3.0
    acceleration: float = 40.0
    jerk: float = 1500.0

    def __post_init__(self) -> None:
        """Refuse non-positive or non-finite limits."""
        check_bounds(self, ('velocity', 'acceleration', 'jerk'),
                     'joint {name} limit must be positive and finite, got {value}')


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
