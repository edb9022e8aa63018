"""The drive's safety envelope: what a command may ask and what the wrist may do.

Plain Python, no ROS; floats in, a reason (or None) out, so the drive can check every command
and every simulated state cheaply (tools/profile_motor_callback.py). Angles [rad], rates
[rad/s], accelerations [rad/s^2], torques [N m], times [s].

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
from typing import Optional, Sequence

from ..interface import BEYOND_BOUND, NON_FINITE, OUTSIDE_WORKSPACE, Refusal, STAMP_WINDOW
from .kinematics import actuator_tilt
from .limits import check_bounds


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
        check_bounds(self, ('max_tilt', 'max_rate', 'max_acceleration', 'max_state_rate',
                            'max_torque'),
                     'envelope {name} must be positive and finite, got {value}')
        check_bounds(self, ('command_margin', 'state_margin'),
                     'envelope {name} must be >= 0 and finite, got {value}', zero=True)
        # The cone tests compare cosines (no acos per check); not fields, so not compared.
        object.__setattr__(self, '_cos_command', math.cos(self.max_tilt + self.command_margin))
        object.__setattr__(self, '_cos_state', math.cos(self.max_tilt + self.state_margin))
        object.__setattr__(self, '_open_command', self.max_tilt + self.command_margin >= math.pi)
        object.__setattr__(self, '_open_state', self.max_tilt + self.state_margin >= math.pi)

    def command_reason(self, q: Sequence[float], qd: Sequence[float], tau: Sequence[float],
                       qdd: Optional[Sequence[float]] = None,
                       step_rate: Optional[Sequence[float]] = None
                       ) -> Optional[Refusal]:
        """Why the actuator command is refused, or None.

        The Refusal's kind is a class of orthowrist_ros/interface.py (non_finite,
        outside_workspace, beyond_bound), so a node counts the refusal without reading the text.

        q, qd, tau: the command's positions, rates and feed-forward torques; qdd: the
        acceleration implied by the last two commands' rates, step_rate: the rate implied by
        their positions (both None for a command that has no predecessor in the stream).
        """
        q1, q2 = q
        w1, w2 = qd
        f1, f2 = tau
        # x - x is 0.0 exactly for a finite x and NaN for an infinite or NaN one.
        if not (q1 - q1) + (q2 - q2) + (w1 - w1) + (w2 - w2) + (f1 - f1) + (f2 - f2) == 0.0:
            values = (*q, *qd, *tau)
            return Refusal(f'non-finite command {[float(x) for x in values]}', NON_FINITE)
        if not (self._open_command or _within(q1, q2, self._cos_command)):
            tilt = actuator_tilt(q1, q2)
            if tilt <= self.max_tilt + self.command_margin:  # pointing inside, off the branch
                return Refusal(
                    f'position ({q1:.6g}, {q2:.6g}) rad is off the working branch '
                    '|q1|, |q2| < pi/2 (the drives would cross the singular circle)',
                    OUTSIDE_WORKSPACE)
            return Refusal(
                f'position ({q1:.6g}, {q2:.6g}) rad tilts the tool '
                f'{math.degrees(tilt):.2f} deg, beyond the cone of '
                f'{math.degrees(self.max_tilt):.2f} + {math.degrees(self.command_margin):.2f} deg',
                OUTSIDE_WORKSPACE)
        max_rate = self.max_rate
        if not (abs(w1) <= max_rate and abs(w2) <= max_rate):
            for i, w in enumerate(qd):
                if abs(w) > max_rate:
                    return Refusal(f'actuator_{i + 1} rate {w:.6g} rad/s beyond the '
                                   f'bound {max_rate:.6g} rad/s', BEYOND_BOUND)
        if step_rate is not None and not (abs(step_rate[0]) <= max_rate
                                          and abs(step_rate[1]) <= max_rate):
            for i, w in enumerate(step_rate):
                if not abs(w) <= max_rate:
                    return Refusal(f'actuator_{i + 1} position steps at {w:.6g} rad/s '
                                   f'from the last command, beyond the bound '
                                   f'{max_rate:.6g} rad/s', BEYOND_BOUND)
        bound = self.max_acceleration
        if qdd is not None and not (abs(qdd[0]) <= bound and abs(qdd[1]) <= bound):
            for i, a in enumerate(qdd):
                if not abs(a) <= bound:  # also an infinite or NaN estimate
                    return Refusal(
                        f'actuator_{i + 1} acceleration {a:.6g} rad/s^2 (from the last two '
                        f'commands) beyond the bound {bound:.6g} rad/s^2', BEYOND_BOUND)
        return None

    def state_reason(self, q: Sequence[float], qd: Sequence[float]) -> Optional[Refusal]:
        """Why the wrist's state (actuator angles q, rates qd) is a fault, or None."""
        q1, q2 = q
        w1, w2 = qd
        if not (q1 - q1) + (q2 - q2) + (w1 - w1) + (w2 - w2) == 0.0:
            return Refusal(f'non-finite state q = {list(q)}, qd = {list(qd)}', NON_FINITE)
        if not (self._open_state or _within(q1, q2, self._cos_state)):
            tilt = actuator_tilt(q1, q2)
            if tilt <= self.max_tilt + self.state_margin:
                return Refusal(f'the wrist is off the working branch |q1|, |q2| < pi/2 at q = '
                               f'({q1:.6g}, {q2:.6g}) rad', OUTSIDE_WORKSPACE)
            return Refusal(f'the wrist tilts {math.degrees(tilt):.2f} deg at q = ({q1:.6g}, '
                           f'{q2:.6g}) rad, beyond the cone of {math.degrees(self.max_tilt):.2f}'
                           f' + {math.degrees(self.state_margin):.2f} deg', OUTSIDE_WORKSPACE)
        bound = self.max_state_rate
        if not (abs(w1) <= bound and abs(w2) <= bound):
            for i, w in enumerate(qd):
                if abs(w) > bound:
                    return Refusal(f'actuator_{i + 1} moves at {w:.6g} rad/s, beyond '
                                   f'{bound:.6g} rad/s', BEYOND_BOUND)
        return None

    def in_command_cone(self, q1: float, q2: float) -> bool:
        """Whether actuator angles q1, q2 [rad] tilt the tool within the commands' cone."""
        return self._open_command or _within(q1, q2, self._cos_command)

    def clamp_torque(self, tau: float) -> float:
        """Limit a finite feed-forward torque [N m] to +-max_torque."""
        return max(-self.max_torque, min(self.max_torque, tau))


def _within(q1: float, q2: float, cos_bound: float) -> bool:
    # Whether the tool tilt of actuator angles (q1, q2) (finite) is at most the bound whose
    # cosine is cos_bound: -v_z = c1 c2 / sqrt(1 - s1^2 s2^2) >= cos_bound, as
    # kinematics.actuator_tilt computes it (the parallel singularity is outside); a cone below
    # 90 deg only on the branch |q1|, |q2| < pi/2 the wrist works on: (pi, pi) points the tool
    # straight down too, but no drive gets there without crossing the singular circle. There
    # tan^2 tilt = tan^2 q1 + tan^2 q2, a convex function: the cone is convex in actuator
    # space, so a segment (or a blend) of two points inside stays inside.
    if cos_bound > 0.0 and not (abs(q1) < _HALF_PI and abs(q2) < _HALF_PI):
        return False
    s1, s2 = math.sin(q1), math.sin(q2)
    d = 1.0 - (s1 * s2) ** 2
    return d > 1e-15 and math.cos(q1) * math.cos(q2) >= cos_bound * math.sqrt(d)


_HALF_PI = 0.5 * math.pi


def stamp_window_reason(stamp: float, now: float, max_lead: float,
                        max_age: float) -> Optional[Refusal]:
    """Why a command stamped `stamp` [s] is outside the drive's window around `now` [s], or None.

    A command from the future (beyond `max_lead`, the clock skew allowed) would make the drive
    integrate a gap that has not happened; one older than `max_age` describes a past the wrist
    has left. Both are refused rather than followed.
    """
    if stamp > now + max_lead:
        return Refusal(f"stamped {stamp - now:.6g} s ahead of this node's clock (more than "
                       f'{max_lead:.6g} s)', STAMP_WINDOW)
    if stamp < now - max_age:
        return Refusal(f'stamped {now - stamp:.6g} s in the past (more than {max_age:.6g} s)',
                       STAMP_WINDOW)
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
