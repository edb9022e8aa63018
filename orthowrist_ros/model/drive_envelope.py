"""The drive's safety envelope: what a command may ask and what the wrist may do.

Plain Python, no ROS; floats in, a reason (or None) out, so the drive can check every command
and every simulated state in a few microseconds. Angles [rad], rates [rad/s], accelerations
[rad/s^2], torques [N m], times [s].

Two layers, each with its own margin beyond the workspace cone (half-angle `max_tilt` about
the downward tool axis):
- a *command* is refused (the drive keeps following what it had, and stops when nothing valid
  arrives) when a value is not finite, its tool direction (from the actuator angles through
  the closed-form FK) tilts beyond `max_tilt + command_margin`, a rate, or the rate implied by
  the position step from the previous command, exceeds `max_rate`, or the acceleration implied
  by two commands exceeds `max_acceleration`;
- a *state* that is not finite, tilts beyond `max_tilt + state_margin` or moves faster than
  `max_state_rate` is a fault: the drive latches a safe stop (brakes, commands refused) until
  it is reset.
"""

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from ..interface import BEYOND_BOUND, NON_FINITE, OUTSIDE_WORKSPACE
from .kinematics import actuator_tilt


@dataclass(frozen=True)
class DriveEnvelope:
    """Bounds of the drive's commands and state (see the module docstring)."""

    max_tilt: float
    command_margin: float
    state_margin: float
    max_rate: float
    max_acceleration: float
    max_state_rate: float
    max_torque: float

    def __post_init__(self) -> None:
        """Refuse bounds that are not positive and finite."""
        for name in ('max_tilt', 'max_rate', 'max_acceleration', 'max_state_rate',
                     'max_torque'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'envelope {name} must be positive and finite, got {value}')
        for name in ('command_margin', 'state_margin'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'envelope {name} must be >= 0 and finite, got {value}')

    def command_reason(self, q: Sequence[float], qd: Sequence[float], tau: Sequence[float],
                       qdd: Optional[Sequence[float]] = None,
                       step_rate: Optional[Sequence[float]] = None
                       ) -> Optional[Tuple[str, str]]:
        """(reason class, text) why the actuator command is refused, or None.

        The classes are those of orthowrist_ros/interface.py (non_finite, outside_workspace,
        beyond_bound), so a node counts the refusal without reading the text.

        q, qd, tau: the command's positions, rates and feed-forward torques; qdd: the
        acceleration implied by the last two commands' rates, step_rate: the rate implied by
        their positions (both None for a command that has no predecessor in the stream).
        """
        values = (*q, *qd, *tau)
        if not all(math.isfinite(x) for x in values):
            return NON_FINITE, f'non-finite command {[float(x) for x in values]}'
        tilt = actuator_tilt(q[0], q[1])
        if tilt > self.max_tilt + self.command_margin:
            return OUTSIDE_WORKSPACE, (
                f'position ({q[0]:.6g}, {q[1]:.6g}) rad tilts the tool '
                f'{math.degrees(tilt):.2f} deg, beyond the cone of '
                f'{math.degrees(self.max_tilt):.2f} + {math.degrees(self.command_margin):.2f} deg')
        for i, w in enumerate(qd):
            if abs(w) > self.max_rate:
                return BEYOND_BOUND, (f'actuator_{i + 1} rate {w:.6g} rad/s beyond the bound '
                                      f'{self.max_rate:.6g} rad/s')
        for i, w in enumerate(step_rate or ()):
            if not abs(w) <= self.max_rate:
                return BEYOND_BOUND, (f'actuator_{i + 1} position steps at {w:.6g} rad/s from '
                                      f'the last command, beyond the bound {self.max_rate:.6g}'
                                      ' rad/s')
        for i, a in enumerate(qdd or ()):
            if not abs(a) <= self.max_acceleration:  # also an infinite or NaN estimate
                return BEYOND_BOUND, (
                    f'actuator_{i + 1} acceleration {a:.6g} rad/s^2 (from the last two commands) '
                    f'beyond the bound {self.max_acceleration:.6g} rad/s^2')
        return None

    def state_reason(self, q: Sequence[float], qd: Sequence[float]) -> Optional[str]:
        """Why the wrist's state (actuator angles q, rates qd) is a fault, or None."""
        if not all(math.isfinite(x) for x in (*q, *qd)):
            return f'non-finite state q = {list(q)}, qd = {list(qd)}'
        tilt = actuator_tilt(q[0], q[1])
        if tilt > self.max_tilt + self.state_margin:
            return (f'the wrist tilts {math.degrees(tilt):.2f} deg at q = ({q[0]:.6g}, '
                    f'{q[1]:.6g}) rad, beyond the cone of {math.degrees(self.max_tilt):.2f} + '
                    f'{math.degrees(self.state_margin):.2f} deg')
        for i, w in enumerate(qd):
            if abs(w) > self.max_state_rate:
                return (f'actuator_{i + 1} moves at {w:.6g} rad/s, beyond '
                        f'{self.max_state_rate:.6g} rad/s')
        return None

    def clamp_torque(self, tau: float) -> float:
        """Limit a finite feed-forward torque [N m] to +-max_torque."""
        return max(-self.max_torque, min(self.max_torque, tau))

    def clamp_rate(self, w: float) -> float:
        """Limit a finite rate [rad/s] to +-max_rate (planning inputs)."""
        return max(-self.max_rate, min(self.max_rate, w))


def stamp_window_reason(stamp: float, now: float, max_lead: float,
                        max_age: float) -> Optional[str]:
    """Why a command stamped `stamp` [s] is outside the drive's window around `now` [s], or None.

    A command from the future (beyond `max_lead`, the clock skew allowed) would make the drive
    integrate a gap that has not happened; one older than `max_age` describes a past the wrist
    has left. Both are refused rather than followed.
    """
    if stamp > now + max_lead:
        return (f"stamped {stamp - now:.6g} s ahead of this node's clock (more than "
                f'{max_lead:.6g} s)')
    if stamp < now - max_age:
        return f'stamped {now - stamp:.6g} s in the past (more than {max_age:.6g} s)'
    return None


class SafeStopLatch:
    """A latched fault: once tripped it stays until reset, and remembers the first reason."""

    def __init__(self) -> None:
        """Start clear."""
        self.reason: Optional[str] = None
        self.trips = 0

    @property
    def latched(self) -> bool:
        """Whether a safe stop is latched."""
        return self.reason is not None

    def trip(self, reason: str) -> bool:
        """Latch with `reason`; return True when this trip latched it (False: already latched)."""
        if self.reason is not None:
            return False
        self.reason = reason
        self.trips += 1
        return True

    def reset(self) -> Optional[str]:
        """Clear the latch; return the reason it held (None when it was clear)."""
        reason, self.reason = self.reason, None
        return reason
