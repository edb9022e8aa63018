"""Servo references of the drives beyond a plain command: hold, stop, rejoin.

Plain Python, no ROS. A reference's `at(t)` gives (q1, q2, qd1, qd2, tau1, tau2) at time t
[s]: actuator angles [rad], rates [rad/s] and the feed-forward torque [N m] the drive servo
follows (simulator.CommandReference and StopReference are the other two).
"""

import math
from typing import NamedTuple, Optional, Sequence, Tuple

from .drive_envelope import DriveEnvelope
from .dynamics_kernel import PointDynamics
from .kinematics import actuator_tilt
from .profiles import plan_to_rest, plan_velocity_change
from .simulator import CommandReference, StopReference

Sample = Tuple[float, float, float, float, float, float]
# (q1, q2, qd1, qd2, qdd1, qdd2): positions [rad], rates [rad/s], accelerations [rad/s^2].
Motion = Tuple[float, float, float, float, float, float]


class HoldReference:
    """Hold a position at rest with a constant (gravity) feed-forward."""

    def __init__(self, q: Tuple[float, float], tau: Tuple[float, float]) -> None:
        """Hold actuator angles q [rad] with feed-forward tau [N m]."""
        self.value = (q[0], q[1], 0.0, 0.0, tau[0], tau[1])

    def at(self, t: float) -> Sample:
        """Return the held sample, whatever t."""
        return self.value

    def motion(self, t: float) -> Motion:
        """(q1, q2, 0, 0, 0, 0): the held position at rest, whatever t."""
        return self.value[0], self.value[1], 0.0, 0.0, 0.0, 0.0


class RejoinReference:
    """Rejoin the commands: a blend from the drive's own reference onto the commands.

    r(t) = (1 - s(t)) own(t) + s(t) command(t), with s a jerk-limited profile from 0 (at rest,
    so r starts on the own reference's position, rate and acceleration) to 1 (at rest, so r
    ends on the commands'). The workspace cone is convex in actuator space (tan^2 q1 +
    tan^2 q2 <= tan^2 tilt below 90 deg), so r stays inside it whenever both references do:
    the own one (a checked stop, or a hold at a safe position) and the command (checked
    against the envelope). Feed-forward: the model's inverse dynamics of r plus s times what
    the command carries beyond the model's own (a tool load the drive cannot know).
    """

    def __init__(self, own, command: CommandReference, start: float, profile,
                 point: PointDynamics) -> None:
        """Blend from `own` onto `command` along `profile` (s - 1, profiles.py) from `start`."""
        self.own, self.command, self.start, self.profile = own, command, start, profile
        self.point = point
        # What the acceleration estimate and a new stop read from the current reference.
        self.stamp, self.q, self.qd, self.qdd = command.stamp, command.q, command.qd, command.qdd

    @property
    def end(self) -> float:
        """Time [s] the blend is complete (the reference is the commands' from then on)."""
        return self.start + self.profile.duration

    def motion(self, t: float) -> Motion:
        """(q1, q2, qd1, qd2, qdd1, qdd2) of the blend at t [s]."""
        (x,), (sd,), (sdd,) = self.profile.at_time(t - self.start)
        s = 1.0 + x
        p1, p2, v1, v2, b1, b2 = self.own.motion(t)
        c1, c2, w1, w2, a1, a2 = self.command.motion(t)
        u = 1.0 - s
        return (u * p1 + s * c1, u * p2 + s * c2,
                u * v1 + s * w1 + sd * (c1 - p1), u * v2 + s * w2 + sd * (c2 - p2),
                u * b1 + s * a1 + 2.0 * sd * (w1 - v1) + sdd * (c1 - p1),
                u * b2 + s * a2 + 2.0 * sd * (w2 - v2) + sdd * (c2 - p2))

    def blend(self, t: float) -> float:
        """Return the share s in [0, 1] of the commands in the reference at t [s]."""
        return 1.0 + self.profile.at_time(t - self.start)[0][0]

    def at(self, t: float) -> Sample:
        """Return the blend at t, with its feed-forward."""
        r1, r2, rd1, rd2, ra1, ra2 = self.motion(t)
        s = self.blend(t)
        command = self.command
        c1, c2, w1, w2, a1, a2 = command.motion(t)
        f1, f2 = command.tau
        m1, m2 = self.point.inverse(c1, c2, w1, w2, a1, a2)
        b1, b2 = self.point.inverse(r1, r2, rd1, rd2, ra1, ra2)
        return r1, r2, rd1, rd2, b1 + s * (f1 - m1), b2 + s * (f2 - m2)


# Samples of a stop's path checked against the cone (and its end).
STOP_SAMPLES = 24
# Samples of the commands' extrapolation followed before a stop, checked against the cone.
EXTRAPOLATION_SAMPLES = 8
# Below these a rejoin's distance [rad] and rate mismatch [rad/s] are rounding: followed.
ZERO_DISTANCE, ZERO_RATE = 1e-9, 1e-9


class StopPlan(NamedTuple):
    """A controlled stop chosen inside the workspace cone (see `plan_stop`)."""

    start: float  # set-point time [s] the brake begins (up to it the reference is followed)
    reference: StopReference
    escalation: float  # the stop's deceleration over stop_acceleration (1: as configured)
    max_tilt: float  # the largest tool tilt [rad] along the extrapolation and the stop
    inside: bool  # whether both stay inside the cone plus the command margin


def stop_reference(reference, t: float, point: PointDynamics, max_rate: float,
                   max_acceleration: float, max_jerk: float) -> StopReference:
    """Plan a controlled stop from `reference`'s state at time t [s] (never fails).

    The stop starts from the reference's position, its rates limited to +-max_rate [rad/s]
    and its acceleration to twice max_acceleration [rad/s^2] (the planner brings it within the
    limit first), so an extreme command cannot make an absurd plan; a failed ruckig plan is
    the planner's constant-deceleration fallback. The workspace is not looked at: see
    `plan_stop`.
    """
    q1, q2, w1, w2, a1, a2 = reference.motion(t)
    rates = tuple(max(-max_rate, min(max_rate, w)) for w in (w1, w2))
    acc = tuple(max(-2.0 * max_acceleration, min(2.0 * max_acceleration, a)) for a in (a1, a2))
    profile = plan_velocity_change((q1, q2), rates, acc, max_acceleration, max_jerk)
    return StopReference(t, profile, point)


def _path_tilt(points: Sequence[Tuple[float, float]], envelope: DriveEnvelope
               ) -> Tuple[float, bool]:
    # The largest tilt [rad] of actuator positions, and whether all are in the command cone.
    inside = all(envelope.in_command_cone(q1, q2) for q1, q2 in points)
    return max(actuator_tilt(q1, q2) for q1, q2 in points), inside


def plan_stop(reference, earliest: float, latest: float, point: PointDynamics,
              envelope: DriveEnvelope, max_acceleration: float, max_jerk: float) -> StopPlan:
    """Plan a controlled stop of `reference` that stays inside the cone (never fails).

    The drive has followed `reference` up to set-point time `earliest` [s] and would brake at
    `latest` [s] (the command timeout's detection). The stop is the first, in this order, whose
    extrapolated approach and whose path both stay inside the cone plus the command margin:
    braking at `latest`, then earlier (half way, then at `earliest`: the commands'
    extrapolation may point out of the cone), each with stop_acceleration and stop_jerk, then
    with the deceleration doubled (the jerk times four, so the stop keeps its shape at half
    the length) up to the envelope's acceleration bound. A stop the configured limits keep
    inside is the configured one. When none stays inside (a wrist at the rim moving out at
    speed), the one of the smallest tilt is taken and `inside` says so: the safe-stop latch,
    with its wider margin, is then the last line.
    """
    cap = max(envelope.max_acceleration, max_acceleration)
    span = max(latest - earliest, 0.0)
    best: Optional[StopPlan] = None
    for share in (1.0, 0.5, 0.0):
        start = earliest + share * span
        approach = [reference.motion(earliest + span * share * k / EXTRAPOLATION_SAMPLES)[0:2]
                    for k in range(EXTRAPOLATION_SAMPLES + 1)]
        approach_tilt, approach_inside = _path_tilt(approach, envelope)
        factor = 1.0
        while True:
            stop = stop_reference(reference, start, point, envelope.max_rate,
                                  factor * max_acceleration, factor * factor * max_jerk)
            profile = stop.profile
            path = [tuple(profile.at_time(profile.duration * k / STOP_SAMPLES)[0])
                    for k in range(STOP_SAMPLES + 1)]
            tilt, inside = _path_tilt(path, envelope)
            plan = StopPlan(start, stop, factor, max(tilt, approach_tilt),
                            inside and approach_inside)
            if plan.inside:
                return plan
            if best is None or plan.max_tilt < best.max_tilt:
                best = plan
            if factor * max_acceleration >= cap:
                break
            factor = min(2.0 * factor, cap / max_acceleration)
    return best


def plan_rejoin(own, command: CommandReference, t: float, point: PointDynamics,
                envelope: DriveEnvelope, max_velocity: float, max_acceleration: float,
                max_jerk: float) -> Optional[RejoinReference]:
    """Plan the blend from `own` (a stop or a hold) onto `command` from t [s] (never fails).

    None when the command is where `own` is, at its rate (nothing to blend: follow it). The
    blend's share s is a jerk-limited rise from 0 to 1 (profiles.plan_to_rest of s - 1) whose
    limits make the blend's own contribution to the reference's rate, s' |command - own|, at
    most max_velocity [rad/s] and to its acceleration, s'' |command - own| + 2 s' |command' -
    own'|, at most max_acceleration [rad/s^2], at the present distance and rate mismatch (a
    distance that grows during the blend raises its share in proportion). Inside the cone by
    construction (see RejoinReference) when `own` is.
    """
    p1, p2, v1, v2, _, _ = own.motion(t)
    c1, c2, w1, w2, _, _ = command.motion(t)
    distance = max(abs(c1 - p1), abs(c2 - p2))
    mismatch = max(abs(w1 - v1), abs(w2 - v2))
    if not (math.isfinite(distance) and math.isfinite(mismatch)):
        return None  # not a state to blend from: the envelope refuses such commands anyway
    if distance <= ZERO_DISTANCE and mismatch <= ZERO_RATE:
        return None
    # Any two angles a drive can hold differ by less than a turn; the envelope refuses rates
    # beyond its bound, so a larger mismatch is no state to plan for (bounded planning).
    span = min(max(distance, ZERO_DISTANCE), 2.0 * math.pi)
    vmax = max_velocity / span
    if mismatch > 0.0:
        vmax = min(vmax, 0.25 * max_acceleration / min(mismatch, 4.0 * envelope.max_rate))
    profile = plan_to_rest((-1.0,), (0.0,), (0.0,), vmax, 0.5 * max_acceleration / span,
                           max_jerk / span)
    return RejoinReference(own, command, t, profile, point)
