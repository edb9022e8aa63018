"""The command envelope upstream of the drives: what a joint command or a load may be.

Plain floats, no ROS (the nodes call these per message). A joint command (q, q', q'' of
actuator_1, actuator_2, passive_3, passive_4) is inside the envelope when every value is
finite, the tool direction of the actuator angles (forward kinematics) lies inside the
workspace cone, the passive joints are those the actuators' inverse kinematics gives, and the
actuator rates and accelerations are within their bounds. The loads a drive pair can resist
and the smallest joint inertia of a parameter set are computed over the cone here too.
"""

import functools
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from ..interface import BEYOND_BOUND, INCONSISTENT, NON_FINITE, OUTSIDE_WORKSPACE, Refusal
from . import kinematics as kin

# Passive joints of a command must match the actuators' IK to this [rad, rad/s, rad/s^2]
# (relative to 1 + |value|): the round trip FK -> IK of ik_node's output is ~1e-15.
CONSISTENCY_TOLERANCE = 1e-6


_isfinite = math.isfinite


@dataclass(frozen=True)
class CommandBounds:
    """Bounds of one joint command: cone half-angle [rad], actuator rate [rad/s], accel."""

    max_tilt: float
    max_rate: float
    max_acceleration: float


def joint_command_reason(q: Sequence[float], qd: Sequence[float], qdd: Sequence[float],
                         bounds: CommandBounds) -> Optional[Refusal]:
    """Why a four-joint command leaves the envelope (a Refusal of its class), or None.

    q [rad], qd [rad/s], qdd [rad/s^2]: 4-sequences in joint_commands order. Checks, in
    order: finite; |q1|, |q2| < pi/2 and the FK direction of (q1, q2) tilted less than
    bounds.max_tilt from -z; |q1'|, |q2'| <= max_rate; |q1''|, |q2''| <= max_acceleration;
    the passive positions, rates and accelerations equal to the actuators' IK.
    """
    if not (all(map(_isfinite, q)) and all(map(_isfinite, qd)) and all(map(_isfinite, qdd))):
        return Refusal(f'non-finite joint command q = {list(q)}, '
                       f'qd = {list(qd)}, qdd = {list(qdd)}', NON_FINITE)
    q1, q2 = q[0], q[1]
    if not (abs(q1) < 0.5 * math.pi and abs(q2) < 0.5 * math.pi):
        return Refusal(f'actuator angles ({q1:.6g}, {q2:.6g}) rad are beyond '
                       f'+-90 deg, outside the workspace', OUTSIDE_WORKSPACE)
    tilt = kin.actuator_tilt(q1, q2)
    if tilt >= bounds.max_tilt:
        return Refusal(
            f'command at actuator angles ({q1:.6g}, {q2:.6g}) rad points {math.degrees(tilt):.3f}'
            f' deg from -z, outside the {math.degrees(bounds.max_tilt):.3f} deg cone',
            OUTSIDE_WORKSPACE)
    w1, w2, a1, a2 = qd[0], qd[1], qdd[0], qdd[1]
    max_rate, max_acceleration = bounds.max_rate, bounds.max_acceleration
    # Within every bound (the common case) at once; else the first one left, in order.
    if not (abs(w1) <= max_rate and abs(a1) <= max_acceleration and abs(w2) <= max_rate
            and abs(a2) <= max_acceleration):
        for i in range(2):
            if abs(qd[i]) > max_rate:
                return Refusal(f'actuator_{i + 1} rate {qd[i]:.6g} rad/s beyond the '
                               f'bound {max_rate:.6g} rad/s', BEYOND_BOUND)
            if abs(qdd[i]) > max_acceleration:
                return Refusal(f'actuator_{i + 1} acceleration {qdd[i]:.6g} rad/s^2 '
                               f'beyond the bound {max_acceleration:.6g} rad/s^2', BEYOND_BOUND)
    # The actuators' IK of the passive joints in closed form (|q1|, |q2| < pi / 2 here).
    p3, p4, r3, r4, c3, c4 = kin.passive_motion_point(q1, q2, w1, w2, a1, a2)
    tol = CONSISTENCY_TOLERANCE
    # Consistent (the common case) at once; else the first joint that is not, in order.
    # (A NaN of the IK compares as consistent either way, as it always did.)
    if (abs(q[2] - p3) <= tol * (1.0 + abs(p3)) and abs(q[3] - p4) <= tol * (1.0 + abs(p4))
            and abs(qd[2] - r3) <= tol * (1.0 + abs(r3))
            and abs(qd[3] - r4) <= tol * (1.0 + abs(r4))
            and abs(qdd[2] - c3) <= tol * (1.0 + abs(c3))
            and abs(qdd[3] - c4) <= tol * (1.0 + abs(c4))):
        return None
    full = ((q1, q2, p3, p4), (w1, w2, r3, r4), (a1, a2, c3, c4))
    for k, got in enumerate((q, qd, qdd)):
        want = full[k]
        if (abs(got[2] - want[2]) > tol * (1.0 + abs(want[2]))
                or abs(got[3] - want[3]) > tol * (1.0 + abs(want[3]))):
            j = 2 if abs(got[2] - want[2]) > tol * (1.0 + abs(want[2])) else 3
            what = ('position', 'rate', 'acceleration')[k]
            return Refusal(
                f'passive_{j + 1} {what} {got[j]:.9g} is not the {want[j]:.9g} the '
                f'actuators\' inverse kinematics give (tolerance {tol:g} relative)', INCONSISTENT)
    return None


def clamp(value: float, limit: float) -> float:
    """Value limited to [-limit, limit] (limit >= 0)."""
    return limit if value > limit else -limit if value < -limit else value


@functools.lru_cache(maxsize=8)
def cone_grid(max_tilt: float, tilts: int = 8, azimuths: int = 24
              ) -> Tuple[Tuple[float, float, float, float], ...]:
    """Joint positions q (4-tuples) of directions on a polar grid of the cone, edge included.

    Kept for the last few cones (immutable): a parameter check walks it on the executor.
    """
    out = []
    for it in range(tilts):
        t = max_tilt * it / (tilts - 1) * (1.0 - 1e-9)
        for ia in range(azimuths if it else 1):
            a = 2.0 * math.pi * ia / azimuths
            v = (math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t))
            out.append(kin.ik_point(v, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))[0])
    return tuple(out)


def resistible_moment(dynamics, max_torque: float, max_tilt: float) -> float:
    """Largest external moment about O [N m] the drives hold anywhere in the cone, at rest.

    dynamics: a dynamics_kernel.PointDynamics. Over a grid of the cone: the actuator torque per
    N m of external moment (the largest row norm of d tau / d m, i.e. any direction of the
    moment) and the gravity torque at rest; the moment that keeps gravity plus load within
    max_torque [N m] everywhere, 0 when gravity alone needs all of it.
    """
    zero = (0.0, 0.0, 0.0, 0.0)
    gain, gravity = 0.0, 0.0
    for q in cone_grid(max_tilt):
        g = dynamics.torques(q, zero, zero, None)
        cols = [dynamics.torques(q, zero, zero, e)
                for e in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))]
        for i in range(2):
            gravity = max(gravity, abs(g[i]))
            gain = max(gain, math.sqrt(sum((c[i] - g[i]) ** 2 for c in cols)))
    if not gain > 0.0:
        return 0.0
    return max(0.0, (max_torque - gravity) / gain)


def smallest_inertia(dynamics, max_tilt: float
                     ) -> Tuple[float, Tuple[float, float, float, float]]:
    """Smallest eigenvalue of M(q) [kg m^2] over a grid of the cone and the q it is at."""
    best, where = math.inf, (0.0, 0.0, 0.0, 0.0)
    for q in cone_grid(max_tilt):
        m11, m12, m22 = dynamics.mass_matrix(q)
        half = 0.5 * (m11 + m22)
        low = half - math.sqrt(max(0.0, half * half - (m11 * m22 - m12 * m12)))
        if not low >= best:  # NaN counts as the worst
            best, where = low, q
    return best, where
