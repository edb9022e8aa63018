"""Closed-form kinematics of the Orthoglide 5-axis spherical parallel wrist (numpy, no ROS).

Frame `wrist_base`: origin at the wrist centre O, z up. At the zero configuration every body
frame coincides with `wrist_base` and the tool axis is v = (0, 0, -1). Joint vector
q = (q1, q2, th3, th4) = (actuator_1, actuator_2, passive_3, passive_4) [rad]. Actuator
coordinates qa = (q1, q2) are the generalised coordinates of the 2-DOF closed chain.

    base -R(e1, q1)- proximal_1 -R(e3, th3)- terminal -R(v)- distal -R(e4, th4)- proximal_2
         -R(e2, q2)- base

Batch functions take (N, 3) directions and (N, 4) / (N, 2) joint arrays; `ik_point` is the lean
per-sample path for nodes (plain floats, no array allocation). The bodies' orientations and
motion are body_kinematics.py's; the terminal's orientation as a tool set-point carries it
(quaternion, angular velocity) is terminal_orientation.py's.
"""

import math
from typing import Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError, OrthowristError
from ..interface import NON_FINITE, NOT_UNIT, OUTSIDE_WORKSPACE, Refusal

Vec = Tuple[float, float, float]

JOINT_NAMES = ('actuator_1', 'actuator_2', 'passive_3', 'passive_4')
ACTUATOR_NAMES = JOINT_NAMES[:2]
BODY_NAMES = ('proximal_1', 'proximal_2', 'terminal', 'distal')

TOOL_AXIS_BODY = np.array([0.0, 0.0, -1.0])  # v in the terminal (and distal) frame
E1 = np.array([0.0, -1.0, 0.0])  # actuator 1 axis, fixed in the base
E2 = np.array([1.0, 0.0, 0.0])  # actuator 2 axis, fixed in the base
E3_BODY = np.array([1.0, 0.0, 0.0])  # passive 3 axis in proximal_1
E4_BODY = np.array([0.0, -1.0, 0.0])  # passive 4 axis in proximal_2

UNIT_TOLERANCE = 1e-6  # |v| must be 1 to this (absolute) tolerance


class WorkspaceError(OrthowristError, ValueError):
    """A tool direction that is non-finite, not a unit vector, or outside the workspace."""


def _as_rows(a: np.ndarray, width: int, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise InputError(f'{name} must have shape (N, {width}), got {np.shape(a)}')
    return a


def tilt_angle(v: np.ndarray) -> np.ndarray:
    """Tilt of the tool axis from -z [rad], (N,) for (N, 3) unit directions."""
    v = _as_rows(v, 3, 'v')
    return np.arccos(np.clip(-v[:, 2], -1.0, 1.0))


def singularity_margin(v: np.ndarray) -> np.ndarray:
    """Angular distance [rad] from the singular great circle vz = 0, (N,).

    Every serial and parallel singularity lies on that circle; positive in the (singularity
    free) lower hemisphere, negative above it. Joint rates grow like 1 / sin(margin).
    """
    v = _as_rows(v, 3, 'v')
    return np.arcsin(np.clip(-v[:, 2], -1.0, 1.0))


def check_directions(v: np.ndarray, max_tilt: float = math.pi / 2,
                     name: str = 'tool direction', first: int = 0) -> np.ndarray:
    """Validate (N, 3) tool directions; return them as a float array.

    Raises WorkspaceError naming the first offending sample index and its direction when a
    direction is non-finite, not of unit length, or tilted max_tilt [rad] or more from -z.
    first: the index of v[0] in the caller's samples (a chunk of a longer plan), so that the
    index named is the caller's.
    """
    v = _as_rows(v, 3, name)
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise WorkspaceError(f'{name} sample {first + i} is not finite: {v[i].tolist()}')
    norm = np.linalg.norm(v, axis=1)
    bad = np.abs(norm - 1.0) > UNIT_TOLERANCE
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise WorkspaceError(f'{name} sample {first + i} is not a unit vector: '
                             f'{v[i].tolist()} (norm {norm[i]:.9g})')
    tilt = np.arccos(np.clip(-v[:, 2], -1.0, 1.0))
    out = tilt >= max_tilt
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise WorkspaceError(
            f'{name} sample {first + i} leaves the workspace: {np.round(v[i], 6).tolist()} is '
            f'tilted {math.degrees(tilt[i]):.3f} deg from -z, limit '
            f'{math.degrees(max_tilt):.3f} deg (singular circle vz = 0 at 90 deg)')
    return v


# --------------------------------------------------------------------------------------------
# Position level

def inverse_kinematics(v: np.ndarray) -> np.ndarray:
    """All four joint angles (N, 4) [rad] for unit tool directions v (N, 3) in wrist_base."""
    v = _as_rows(v, 3, 'v')
    vx, vy, vz = v[:, 0], v[:, 1], v[:, 2]
    return np.stack([np.arctan2(vx, -vz), np.arctan2(vy, -vz),
                     np.arcsin(np.clip(vy, -1.0, 1.0)), np.arcsin(np.clip(vx, -1.0, 1.0))],
                    axis=1)


def forward_kinematics(qa: np.ndarray) -> np.ndarray:
    """Tool direction v (N, 3) from the actuator angles qa = (q1, q2) (N, 2) [rad]."""
    qa = _as_rows(qa, 2, 'qa')
    s1, c1, s2, c2 = np.sin(qa[:, 0]), np.cos(qa[:, 0]), np.sin(qa[:, 1]), np.cos(qa[:, 1])
    u = np.stack([s1 * c2, c1 * s2, -c1 * c2], axis=1)
    return u / np.sqrt(1.0 - (s1 * s2) ** 2)[:, None]


def chain_directions(q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Tool direction through chain 1 (q1, th3) and through chain 2 (q2, th4), each (N, 3)."""
    q = _as_rows(q, 4, 'q')
    s1, c1, s2, c2 = np.sin(q[:, 0]), np.cos(q[:, 0]), np.sin(q[:, 1]), np.cos(q[:, 1])
    s3, c3, s4, c4 = np.sin(q[:, 2]), np.cos(q[:, 2]), np.sin(q[:, 3]), np.cos(q[:, 3])
    return (np.stack([s1 * c3, s3, -c1 * c3], axis=1),
            np.stack([s4, s2 * c4, -c2 * c4], axis=1))


# --------------------------------------------------------------------------------------------
# Rates and accelerations (analytic)

def inverse_rates(v: np.ndarray, vd: np.ndarray) -> np.ndarray:
    """Joint rates (N, 4) [rad/s] from v and dv/dt (N, 3) [1/s]."""
    v, vd = _as_rows(v, 3, 'v'), _as_rows(vd, 3, 'vd')
    vx, vy, vz = v.T
    dx, dy, dz = vd.T
    return np.stack([(vx * dz - vz * dx) / (vx * vx + vz * vz),
                     (vy * dz - vz * dy) / (vy * vy + vz * vz),
                     dy / np.sqrt(1.0 - vy * vy),
                     dx / np.sqrt(1.0 - vx * vx)], axis=1)


def inverse_accelerations(v: np.ndarray, vd: np.ndarray, vdd: np.ndarray) -> np.ndarray:
    """Joint accelerations (N, 4) [rad/s^2] from v, dv/dt, d2v/dt2 (N, 3)."""
    v, vd, vdd = _as_rows(v, 3, 'v'), _as_rows(vd, 3, 'vd'), _as_rows(vdd, 3, 'vdd')
    vx, vy, vz = v.T
    dx, dy, dz = vd.T
    ax, ay, az = vdd.T

    def atan2_acc(a, da, dda):
        # d2/dt2 atan2(a, -vz) = d/dt (n / d), n = a vz' - vz a', d = a^2 + vz^2
        n = a * dz - vz * da
        dn = a * az - vz * dda
        d = a * a + vz * vz
        dd = 2.0 * (a * da + vz * dz)
        return (dn * d - n * dd) / (d * d)

    def asin_acc(a, da, dda):
        c2 = 1.0 - a * a
        c = np.sqrt(c2)
        return dda / c + da * da * a / (c2 * c)

    return np.stack([atan2_acc(vx, dx, ax), atan2_acc(vy, dy, ay),
                     asin_acc(vy, dy, ay), asin_acc(vx, dx, ax)], axis=1)


def ik_motion(v: np.ndarray, vd: np.ndarray, vdd: np.ndarray,
              max_tilt: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint positions, rates and accelerations (each (N, 4)) from the tool direction motion.

    With max_tilt [rad] given the directions are validated first (WorkspaceError).
    """
    if max_tilt is not None:
        check_directions(v, max_tilt)
    return inverse_kinematics(v), inverse_rates(v, vd), inverse_accelerations(v, vd, vdd)


def _u_and_derivatives(qa):
    s1, c1, s2, c2 = np.sin(qa[:, 0]), np.cos(qa[:, 0]), np.sin(qa[:, 1]), np.cos(qa[:, 1])
    u = np.stack([s1 * c2, c1 * s2, -c1 * c2], axis=1)
    u1 = np.stack([c1 * c2, -s1 * s2, s1 * c2], axis=1)  # du/dq1
    u2 = np.stack([-s1 * s2, c1 * c2, c1 * s2], axis=1)  # du/dq2
    u12 = np.stack([-c1 * s2, -s1 * c2, -s1 * s2], axis=1)  # d2u/dq1dq2 (d2u/dqi2 = -u)
    return u, u1, u2, u12


def tool_jacobian(qa: np.ndarray) -> np.ndarray:
    """dv/dqa (N, 3, 2): tool direction rate per actuator rate."""
    qa = _as_rows(qa, 2, 'qa')
    u, u1, u2, _ = _u_and_derivatives(qa)
    r = np.linalg.norm(u, axis=1)
    v = u / r[:, None]
    du = np.stack([u1, u2], axis=2)  # (N, 3, 2)
    # d(u/|u|) = (I - v v^T) du / |u|
    return (du - v[:, :, None] * np.einsum('ni,nij->nj', v, du)[:, None, :]) / r[:, None, None]


def forward_motion(qa: np.ndarray, qad: np.ndarray,
                   qadd: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) from actuator motion (each (N, 2))."""
    qa, qad, qadd = _as_rows(qa, 2, 'qa'), _as_rows(qad, 2, 'qad'), _as_rows(qadd, 2, 'qadd')
    u, u1, u2, u12 = _u_and_derivatives(qa)
    w1, w2 = qad[:, :1], qad[:, 1:]
    ud = u1 * w1 + u2 * w2
    udd = (u1 * qadd[:, :1] + u2 * qadd[:, 1:] - u * (w1 * w1 + w2 * w2) + 2.0 * u12 * w1 * w2)
    r = np.linalg.norm(u, axis=1)[:, None]
    v = u / r
    vud = np.sum(v * ud, axis=1, keepdims=True)
    vd = (ud - v * vud) / r
    # Second derivative of the normalisation N(u) = u / |u|.
    vudd = np.sum(v * udd, axis=1, keepdims=True)
    udud = np.sum(ud * ud, axis=1, keepdims=True)
    vdd = (udd - v * vudd) / r - (2.0 * ud * vud + v * udud - 3.0 * v * vud * vud) / (r * r)
    return v, vd, vdd


def passive_jacobian(qa: np.ndarray) -> np.ndarray:
    """d(th3, th4)/d(q1, q2) (N, 2, 2): passive joint rates per actuator rate."""
    qa = _as_rows(qa, 2, 'qa')
    jv = tool_jacobian(qa)
    v = forward_kinematics(qa)
    c3 = np.sqrt(1.0 - v[:, 1] ** 2)
    c4 = np.sqrt(1.0 - v[:, 0] ** 2)
    return np.stack([jv[:, 1, :] / c3[:, None], jv[:, 0, :] / c4[:, None]], axis=1)


def actuator_motion(qa: np.ndarray, qad: np.ndarray,
                    qadd: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All four joints' positions, rates, accelerations (each (N, 4)) from actuator motion."""
    return ik_motion(*forward_motion(qa, qad, qadd))


# --------------------------------------------------------------------------------------------
# Lean per-sample path (nodes): plain floats, no arrays

def ik_point(v: Tuple[float, float, float], vd: Tuple[float, float, float],
             vdd: Tuple[float, float, float]) -> Tuple[Tuple[float, ...], Tuple[float, ...],
                                                       Tuple[float, ...]]:
    """Joint positions, rates, accelerations (each a 4-tuple) for one tool direction sample.

    Same formulas as inverse_kinematics / inverse_rates / inverse_accelerations; the caller
    validates v (see check_direction_point).
    """
    vx, vy, vz = v
    dx, dy, dz = vd
    ax, ay, az = vdd
    q = (math.atan2(vx, -vz), math.atan2(vy, -vz), math.asin(vy), math.asin(vx))
    d1 = vx * vx + vz * vz
    d2 = vy * vy + vz * vz
    n1 = vx * dz - vz * dx
    n2 = vy * dz - vz * dy
    c3s = 1.0 - vy * vy
    c4s = 1.0 - vx * vx
    c3 = math.sqrt(c3s)
    c4 = math.sqrt(c4s)
    qd = (n1 / d1, n2 / d2, dy / c3, dx / c4)
    qdd = (((vx * az - vz * ax) * d1 - n1 * 2.0 * (vx * dx + vz * dz)) / (d1 * d1),
           ((vy * az - vz * ay) * d2 - n2 * 2.0 * (vy * dy + vz * dz)) / (d2 * d2),
           ay / c3 + dy * dy * vy / (c3s * c3),
           ax / c4 + dx * dx * vx / (c4s * c4))
    return q, qd, qdd


def forward_motion_point(qa: Tuple[float, float], qad: Tuple[float, float],
                         qadd: Tuple[float, float]) -> Tuple[Tuple[float, ...], ...]:
    """Tool direction v, dv/dt, d2v/dt2 (3-tuples) from one actuator motion sample.

    Same formulas as forward_motion: v = u / |u|, u = (s1 c2, c1 s2, -c1 c2).
    """
    q1, q2 = qa
    w1, w2 = qad
    a1, a2 = qadd
    s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    ux, uy, uz = s1 * c2, c1 * s2, -c1 * c2
    u1x, u1y, u1z = c1 * c2, -s1 * s2, s1 * c2
    u2x, u2y, u2z = -s1 * s2, c1 * c2, c1 * s2
    ww, w12 = w1 * w1 + w2 * w2, 2.0 * w1 * w2
    udx, udy, udz = u1x * w1 + u2x * w2, u1y * w1 + u2y * w2, u1z * w1 + u2z * w2
    uddx = u1x * a1 + u2x * a2 - ux * ww - c1 * s2 * w12
    uddy = u1y * a1 + u2y * a2 - uy * ww - s1 * c2 * w12
    uddz = u1z * a1 + u2z * a2 - uz * ww - s1 * s2 * w12
    r = math.sqrt(1.0 - (s1 * s2) ** 2)
    vx, vy, vz = ux / r, uy / r, uz / r
    vud = vx * udx + vy * udy + vz * udz
    vudd = vx * uddx + vy * uddy + vz * uddz
    k = (udx * udx + udy * udy + udz * udz - 3.0 * vud * vud) / (r * r)
    c = 2.0 * vud / (r * r)
    return ((vx, vy, vz),
            ((udx - vx * vud) / r, (udy - vy * vud) / r, (udz - vz * vud) / r),
            ((uddx - vx * vudd) / r - c * udx - vx * k, (uddy - vy * vudd) / r - c * udy - vy * k,
             (uddz - vz * vudd) / r - c * udz - vz * k))


def forward_motion_values(q1: float, q2: float, w1: float, w2: float, a1: float, a2: float
                          ) -> Tuple[Tuple[float, float, float], ...]:
    """forward_motion of one sample on floats: the batch's arithmetic, operation for operation.

    (v, dv/dt, d2v/dt2) as 3-tuples from actuator angles q [rad], rates w [rad/s] and
    accelerations a [rad/s^2]. Every product, sum and quotient is forward_motion's in its
    order (numpy's three-term sums and norms add left to right), so the bits are the batch's
    wherever numpy's sin and cos are the C library's (test_trajectory_point checks both).
    forward_motion_point is the cheaper form with |u| = sqrt(1 - s1^2 s2^2), to rounding.
    """
    s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    ux, uy, uz = s1 * c2, c1 * s2, -c1 * c2
    u1x, u1y, u1z = c1 * c2, -s1 * s2, s1 * c2
    u2x, u2y, u2z = -s1 * s2, c1 * c2, c1 * s2
    u12x, u12y, u12z = -c1 * s2, -s1 * c2, -s1 * s2
    udx, udy, udz = u1x * w1 + u2x * w2, u1y * w1 + u2y * w2, u1z * w1 + u2z * w2
    ww = w1 * w1 + w2 * w2
    uddx = u1x * a1 + u2x * a2 - ux * ww + 2.0 * u12x * w1 * w2
    uddy = u1y * a1 + u2y * a2 - uy * ww + 2.0 * u12y * w1 * w2
    uddz = u1z * a1 + u2z * a2 - uz * ww + 2.0 * u12z * w1 * w2
    r = math.sqrt(ux * ux + uy * uy + uz * uz)
    vx, vy, vz = ux / r, uy / r, uz / r
    vud = vx * udx + vy * udy + vz * udz
    vudd = vx * uddx + vy * uddy + vz * uddz
    udud = udx * udx + udy * udy + udz * udz
    rr = r * r
    return ((vx, vy, vz),
            ((udx - vx * vud) / r, (udy - vy * vud) / r, (udz - vz * vud) / r),
            ((uddx - vx * vudd) / r
             - (2.0 * udx * vud + vx * udud - 3.0 * vx * vud * vud) / rr,
             (uddy - vy * vudd) / r
             - (2.0 * udy * vud + vy * udud - 3.0 * vy * vud * vud) / rr,
             (uddz - vz * vudd) / r
             - (2.0 * udz * vud + vz * udud - 3.0 * vz * vud * vud) / rr))


def actuator_motion_point(qa: Tuple[float, float], qad: Tuple[float, float],
                          qadd: Tuple[float, float]) -> Tuple[Tuple[float, ...], ...]:
    """All four joints' positions, rates, accelerations (4-tuples) from one actuator sample."""
    return ik_point(*forward_motion_point(qa, qad, qadd))


def passive_motion_point(q1: float, q2: float, w1: float, w2: float, a1: float = 0.0,
                         a2: float = 0.0) -> Tuple[float, float, float, float, float, float]:
    """Passive joints (th3, th4) [rad], rates [rad/s], accelerations [rad/s^2] in closed form.

    From one actuator sample q [rad], q' [rad/s], q'' [rad/s^2] (floats), without the tool
    direction: with r^2 = 1 - s1^2 s2^2, sin th3 = c1 s2 / r, cos th3 = c2 / r,
    sin th4 = s1 c2 / r, cos th4 = c1 / r, so th3 = atan2(c1 s2, c2), th4 = atan2(s1 c2, c1)
    and th3' = (c1 q2' - s1 s2 c2 q1') / r^2, th4' = (c2 q1' - s1 c1 s2 q2') / r^2. Returns
    (th3, th4, th3', th4', th3'', th4''). The same motion as actuator_motion_point for
    |q1|, |q2| < pi / 2 (the lower hemisphere's assembly mode), to rounding.
    """
    s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    s12 = s1 * s2
    rr = 1.0 - s12 * s12
    n3 = c1 * w2 - s12 * c2 * w1
    n4 = c2 * w1 - s12 * c1 * w2
    d3, d4 = n3 / rr, n4 / rr
    # d(r^2)/dt and the numerators' derivatives, for the accelerations.
    drr = -2.0 * s12 * (c1 * s2 * w1 + s1 * c2 * w2)
    w12 = w1 * w2
    dn3 = (c1 * a2 - s1 * w12 - c1 * s2 * c2 * w1 * w1 - s1 * (c2 * c2 - s2 * s2) * w12
           - s12 * c2 * a1)
    dn4 = (c2 * a1 - s2 * w12 - (c1 * c1 - s1 * s1) * s2 * w12 - s1 * c1 * c2 * w2 * w2
           - s12 * c1 * a2)
    return (math.atan2(c1 * s2, c2), math.atan2(s1 * c2, c1), d3, d4,
            (dn3 - d3 * drr) / rr, (dn4 - d4 * drr) / rr)


def check_direction_point(v: Tuple[float, float, float], max_tilt: float
                          ) -> Optional[Refusal]:
    """Why one tool direction is unusable (non-finite, not unit, outside), or None if fine."""
    vx, vy, vz = v
    if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(vz)):
        return Refusal(f'tool direction {list(v)} is not finite', NON_FINITE)
    norm = math.sqrt(vx * vx + vy * vy + vz * vz)
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        return Refusal(f'tool direction {list(v)} is not a unit vector (norm {norm:.9g})',
                       NOT_UNIT)
    tilt = math.acos(max(-1.0, min(1.0, -vz)))
    if tilt >= max_tilt:
        return Refusal(f'tool direction {[round(c, 6) for c in v]} is tilted '
                       f'{math.degrees(tilt):.3f} deg from -z, outside the workspace limit '
                       f'{math.degrees(max_tilt):.3f} deg', OUTSIDE_WORKSPACE)
    return None


def tool_direction_point(q: Sequence[float]) -> Vec:
    """Tool axis v (unit, wrist_base) of the four joints q [rad] through chain 1.

    v = Rot(-y, q1) Rot(x, th3) (0, 0, -1) = (s1 c3, s3, -c1 c3), q1 = q[0], th3 = q[2] (the
    joint order of JOINT_NAMES); what the actuators' FK gives where q is consistent.
    """
    q1, th3 = q[0], q[2]
    c3 = math.cos(th3)
    return (math.sin(q1) * c3, math.sin(th3), -math.cos(q1) * c3)


def actuator_tilt(q1: float, q2: float) -> float:
    """Tilt [rad] of the tool axis from straight down, from the actuator angles (FK).

    v = (s1 c2, c1 s2, -c1 c2) / sqrt(1 - s1^2 s2^2); tilt = acos(-v_z). At the parallel
    singularity (|s1 s2| = 1) and for non-finite angles the tilt is pi (outside any cone).
    """
    s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    d = 1.0 - (s1 * s2) ** 2
    if not d > 1e-15:  # also False for NaN
        return math.pi
    return math.acos(max(-1.0, min(1.0, c1 * c2 / math.sqrt(d))))
