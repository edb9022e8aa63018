"""Servo references of the drives beyond a plain command: hold, stop, rejoin.

Plain Python, no ROS. A reference's `at(t)` gives (q1, q2, qd1, qd2, tau1, tau2) at time t
[s]: actuator angles [rad], rates [rad/s] and the feed-forward torque [N m] the drive servo
follows (simulator.CommandReference and StopReference are the other two).
"""

import math
from typing import Tuple

from .dynamics import PointDynamics
from .profiles import plan_to_rest, plan_velocity_change
from .simulator import CommandReference, StopReference, WristSimulator

Sample = Tuple[float, float, float, float, float, float]


class HoldReference:
    """Hold a position at rest with a constant (gravity) feed-forward."""

    def __init__(self, q: Tuple[float, float], tau: Tuple[float, float]) -> None:
        """Hold actuator angles q [rad] with feed-forward tau [N m]."""
        self.value = (q[0], q[1], 0.0, 0.0, tau[0], tau[1])

    def at(self, t: float) -> Sample:
        """Return the held sample, whatever t."""
        return self.value


class RejoinReference:
    """Rejoin the commands: command + an offset a profile brings to zero.

    Feed-forward: the command's own torque (it may carry a tool load the drive cannot know)
    plus the model's difference between the blended motion and the commanded one.
    """

    def __init__(self, command: CommandReference, start: float, profile,
                 point: PointDynamics) -> None:
        """Blend `command` with the offset `profile` (a profiles.py plan) from time `start`."""
        self.command, self.start, self.profile, self.point = command, start, profile, point
        # What the acceleration estimate and a new stop read from the current reference.
        self.stamp, self.q, self.qd, self.qdd = command.stamp, command.q, command.qd, command.qdd

    @property
    def end(self) -> float:
        """Time [s] the offset is zero."""
        return self.start + self.profile.duration

    def at(self, t: float) -> Sample:
        """Return the command plus the offset at t, with the blended feed-forward."""
        q1, q2, w1, w2, f1, f2 = self.command.at(t)
        (e1, e2), (ed1, ed2), (edd1, edd2) = self.profile.at_time(t - self.start)
        a1, a2 = self.command.qdd
        r1, r2, rd1, rd2 = q1 + e1, q2 + e2, w1 + ed1, w2 + ed2
        b1, b2 = self.point.inverse(r1, r2, rd1, rd2, a1 + edd1, a2 + edd2)
        c1, c2 = self.point.inverse(q1, q2, w1, w2, a1, a2)
        return r1, r2, rd1, rd2, f1 + b1 - c1, f2 + b2 - c2


def stop_reference(reference, t: float, point: PointDynamics, max_rate: float,
                   max_acceleration: float, max_jerk: float) -> StopReference:
    """Plan a controlled stop from `reference`'s state at time t [s] (never fails).

    The stop starts from the reference's position, its rates limited to +-max_rate [rad/s]
    and its acceleration to twice max_acceleration [rad/s^2] (the planner brings it within the
    limit first), so an extreme command cannot make an absurd plan; a failed ruckig plan is
    the planner's constant-deceleration fallback.
    """
    q1, q2, w1, w2, _, _ = reference.at(t)
    rates = tuple(max(-max_rate, min(max_rate, w)) for w in (w1, w2))
    acc = tuple(max(-2.0 * max_acceleration, min(2.0 * max_acceleration, a))
                for a in reference.qdd)
    profile = plan_velocity_change((q1, q2), rates, acc, max_acceleration, max_jerk)
    return StopReference(t, profile, point)


def rejoin_reference(command: CommandReference, t: float, sim: WristSimulator,
                     max_velocity: float, max_acceleration: float,
                     max_jerk: float) -> RejoinReference:
    """Plan the rejoin of `command` from the simulated wrist's state at time t [s] (never fails).

    The offset (wrist - command) is brought to zero within the limits; its rate limit is at
    least the initial offset rate (no brake-back phase) and its initial acceleration is the
    command's, limited to +-max_acceleration. A zero offset is a hold, a failed ruckig plan the
    planner's quintic fallback.
    """
    q1, q2, w1, w2, _, _ = command.at(t)
    offset = (sim.position[0] - q1, sim.position[1] - q2)
    rate = (sim.velocity[0] - w1, sim.velocity[1] - w2)
    acc = tuple(max(-max_acceleration, min(max_acceleration, -a)) for a in command.qdd)
    vmax = max([max_velocity] + [abs(x) for x in rate if math.isfinite(x)])
    profile = plan_to_rest(offset, rate, acc, vmax, max_acceleration, max_jerk)
    return RejoinReference(command, t, profile, sim.point)
