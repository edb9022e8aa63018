"""The closed-form torque kernel of the wrist's dynamics, and its per-sample path (no ROS).

One kernel, worked in body frames, serves the batch path (dynamics.py
`inverse_dynamics_joints`, numpy columns) and the per-message path (`PointDynamics`, plain
Python floats: the nodes and the simulator, every command). dynamics.py holds the model
(`WristModel`), the batch functions and the independent checks the kernel is tested against
(virtual power with explicit body matrices, Newton-Euler). `inertial_model` gives the bodies'
constants about O, for WristModel and for the parameters' inertia check (parameters.py), which
this module needs no model for.
"""

import math
from typing import Any, NamedTuple, Optional, Protocol, Sequence, Tuple

import numpy as np

from . import kinematics as kin


class InertialModel(Protocol):
    """What the kernel reads of a model (dynamics.WristModel, or an Inertias)."""

    inertia_o: np.ndarray  # (4, 3, 3) about O, body frames [kg m^2]
    first_moment: np.ndarray  # (4, 3) m c in body frames [kg m]
    gravity: np.ndarray  # (3,) [m/s^2]
    actuator_inertia: float  # at the joint [kg m^2]


class Inertias(NamedTuple):
    """The moving bodies' inertial constants about O (an InertialModel), from inertial_model."""

    inertia_o: np.ndarray  # (4, 3, 3) about O, body frames [kg m^2]
    first_moment: np.ndarray  # (4, 3) m c in body frames [kg m]
    masses: np.ndarray  # (4,) [kg]
    gravity: np.ndarray  # (3,) [m/s^2]
    actuator_inertia: float  # at the joint [kg m^2]


def inertial_model(bodies: Sequence[Any], gravity: np.ndarray,
                   actuator_inertia: float) -> Inertias:
    """Return the inertial constants about O of the four moving bodies (kin.BODY_NAMES order).

    bodies: each with mass [kg], com (3,) [m] and inertia (3, 3) about the COM [kg m^2], in
    its body frame (parameters.BodyParameters); gravity (3,) [m/s^2] in wrist_base;
    actuator_inertia [kg m^2] at the joint.
    """
    inertia_o, first, masses = [], [], []
    for b in bodies:
        c = b.com
        # Parallel-axis theorem: I_O = I_com + m (|c|^2 1 - c c^T).
        inertia_o.append(b.inertia + b.mass * (c @ c * np.eye(3) - np.outer(c, c)))
        first.append(b.mass * c)
        masses.append(b.mass)
    return Inertias(np.array(inertia_o), np.array(first), np.array(masses), gravity.copy(),
                    actuator_inertia)


# --------------------------------------------------------------------------------------------
# Closed-form torque kernel, shared by the batch path (numpy columns) and the per-sample path
# (Python floats). Everything is worked in body frames, where the joint axes are constant:
#   proximal_1: w = (0, -q1', 0);   e1 = (0, -1, 0)
#   proximal_2: w = (q2', 0, 0);    e2 = (1, 0, 0)
#   terminal:   w = (th3', -c3 q1', s3 q1');   e3 = (1, 0, 0), e1 = (0, -c3, s3)
#   distal:     w = (c4 q2', -th4', -s4 q2');  e4 = (0, -1, 0), e2 = (c4, 0, -s4)
# and the body-frame angular acceleration is the time derivative of these. The passive rates
# follow from the closure s3 = s2 c4, s4 = s1 c3:
#   [c3, s2 s4; s1 s3, c4] (th3', th4') = (c2 c4 q2', c1 c3 q1').

class KernelConstants(NamedTuple):
    """The constants the float kernel reads, by name (a tuple: the kernel unpacks it at once).

    Per moving body (p1 = proximal_1, p2 = proximal_2, t = terminal, d = distal): the inertia
    about O in its body frame [kg m^2] (xx, yy, zz, xy, xz, yz) and its first moment m c
    [kg m] (hx, hy, hz); then gravity [m/s^2] and the actuator inertia at the joint [kg m^2].
    """

    p1xx: float
    p1yy: float
    p1zz: float
    p1xy: float
    p1xz: float
    p1yz: float
    h1x: float
    h1y: float
    h1z: float
    p2xx: float
    p2yy: float
    p2zz: float
    p2xy: float
    p2xz: float
    p2yz: float
    h2x: float
    h2y: float
    h2z: float
    txx: float
    tyy: float
    tzz: float
    txy: float
    txz: float
    tyz: float
    htx: float
    hty: float
    htz: float
    dxx: float
    dyy: float
    dzz: float
    dxy: float
    dxz: float
    dyz: float
    hdx: float
    hdy: float
    hdz: float
    gx: float
    gy: float
    gz: float
    j_act: float


def _kernel_constants(model: InertialModel) -> KernelConstants:
    """Return the kernel's constants of a model (inertias about O, m c, g, J_act), by name."""
    out = []
    for b in range(4):
        i = model.inertia_o[b]
        out += [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
        out += list(model.first_moment[b])
    out += list(model.gravity)
    out.append(model.actuator_inertia)
    return KernelConstants(*(float(x) for x in out))


def _body_moment(inertia, h, w, a, g):
    # M = I a + w x (I w) - h x g, everything in the body frame (floats or arrays).
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    hx, hy, hz = h
    wx, wy, wz = w
    ax, ay, az = a
    gx, gy, gz = g
    iwx = ixx * wx + ixy * wy + ixz * wz
    iwy = ixy * wx + iyy * wy + iyz * wz
    iwz = ixz * wx + iyz * wy + izz * wz
    return (ixx * ax + ixy * ay + ixz * az + wy * iwz - wz * iwy - (hy * gz - hz * gy),
            ixy * ax + iyy * ay + iyz * az + wz * iwx - wx * iwz - (hz * gx - hx * gz),
            ixz * ax + iyz * ay + izz * az + wx * iwy - wy * iwx - (hx * gy - hy * gx))


def _passive_jacobian(s1, c1, s2, c2, s3, c3, s4, c4):
    # d(th3, th4)/d(q1, q2) from the closure s3 = s2 c4, s4 = s1 c3 (floats or columns).
    inv = 1.0 / (c3 * c4 - s1 * s2 * s3 * s4)
    return (-s2 * s4 * c1 * c3 * inv, c2 * c4 * c4 * inv,
            c1 * c3 * c3 * inv, -s1 * s3 * c2 * c4 * inv)


def _torque_kernel(k, q, qd, qdd, ext, sin, cos):
    # Actuator torques (tau1, tau2) from the kernel constants k and the four joints' motion;
    # works on floats (sin, cos = math.*) and on numpy columns (np.*) alike.
    q1, q2, q3, q4 = q
    s1, c1, s2, c2 = sin(q1), cos(q1), sin(q2), cos(q2)
    s3, c3, s4, c4 = sin(q3), cos(q3), sin(q4), cos(q4)
    trig = (s1, c1, s2, c2, s3, c3, s4, c4)
    return _torque_kernel_trig(k, trig, _passive_jacobian(*trig), qd, qdd, ext)


def _torque_kernel_trig(k, trig, jp, qd, qdd, ext):
    # The kernel on the joints' sines and cosines trig and the passive Jacobian jp, so that
    # forward() evaluates them once for its three kernel calls (same arithmetic, same bits).
    (p1xx, p1yy, p1zz, p1xy, p1xz, p1yz, h1x, h1y, h1z,
     p2xx, p2yy, p2zz, p2xy, p2xz, p2yz, h2x, h2y, h2z,
     txx, tyy, tzz, txy, txz, tyz, htx, hty, htz,
     dxx, dyy, dzz, dxy, dxz, dyz, hdx, hdy, hdz,
     gx, gy, gz, j_act) = k
    s1, c1, s2, c2, s3, c3, s4, c4 = trig
    w1, w2, w3, w4 = qd
    a1, a2, a3, a4 = qdd
    # Gravity in the proximal frames (R_p1 = Rot_y(-q1), R_p2 = Rot_x(q2)).
    g1x, g1z = c1 * gx + s1 * gz, c1 * gz - s1 * gx
    g2y, g2z = c2 * gy + s2 * gz, c2 * gz - s2 * gy
    # Proximals: single-axis bodies, only the moment along their own axis matters.
    tau1 = p1yy * a1 + h1z * g1x - h1x * g1z + j_act * a1
    tau2 = p2xx * a2 - (h2y * g2z - h2z * g2y) + j_act * a2
    # Terminal.
    mtx, mty, mtz = _body_moment(
        (txx, tyy, tzz, txy, txz, tyz), (htx, hty, htz),
        (w3, -c3 * w1, s3 * w1),
        (a3, s3 * w3 * w1 - c3 * a1, s3 * a1 + c3 * w3 * w1),
        (g1x, c3 * gy + s3 * g1z, c3 * g1z - s3 * gy))
    # Distal.
    mdx, mdy, mdz = _body_moment(
        (dxx, dyy, dzz, dxy, dxz, dyz), (hdx, hdy, hdz),
        (c4 * w2, -w4, -s4 * w2),
        (c4 * a2 - s4 * w4 * w2, -a4, -s4 * a2 - c4 * w4 * w2),
        (c4 * gx + s4 * g2z, g2y, c4 * g2z - s4 * gx))
    jp00, jp01, jp10, jp11 = jp
    te3 = mtx
    de4 = -mdy
    if ext is not None:
        mx, my, mz = ext
        te3 = te3 - (c1 * mx + s1 * mz)  # e3 = (c1, 0, s1) in wrist_base
        tau1 = tau1 + my  # - e1 . M_ext, e1 = (0, -1, 0)
    tau1 = tau1 + (s3 * mtz - c3 * mty) + jp00 * te3 + jp10 * de4
    tau2 = tau2 + (c4 * mdx - s4 * mdz) + jp01 * te3 + jp11 * de4
    return tau1, tau2


def _mass_column(k, trig, jp, a1, a2, a3, a4):
    # _torque_kernel_trig at rest without gravity (a column of M): the terms it drops are
    # exact zeros there, so the sums, and the result, are the same. k's gravity is unused.
    (p1xx, p1yy, p1zz, p1xy, p1xz, p1yz, h1x, h1y, h1z,
     p2xx, p2yy, p2zz, p2xy, p2xz, p2yz, h2x, h2y, h2z,
     txx, tyy, tzz, txy, txz, tyz, htx, hty, htz,
     dxx, dyy, dzz, dxy, dxz, dyz, hdx, hdy, hdz,
     gx, gy, gz, j_act) = k
    s1, c1, s2, c2, s3, c3, s4, c4 = trig
    jp00, jp01, jp10, jp11 = jp
    # Terminal and distal body accelerations at rest; M = I a.
    ax, ay, az = a3, -c3 * a1, s3 * a1
    mtx = txx * ax + txy * ay + txz * az
    mty = txy * ax + tyy * ay + tyz * az
    mtz = txz * ax + tyz * ay + tzz * az
    ax, ay, az = c4 * a2, -a4, -s4 * a2
    mdx = dxx * ax + dxy * ay + dxz * az
    mdy = dxy * ax + dyy * ay + dyz * az
    mdz = dxz * ax + dyz * ay + dzz * az
    de4 = -mdy
    return (p1yy * a1 + j_act * a1 + (s3 * mtz - c3 * mty) + jp00 * mtx + jp10 * de4,
            p2xx * a2 + j_act * a2 + (c4 * mdx - s4 * mdz) + jp01 * mtx + jp11 * de4)


def _mass(k, trig, jp):
    # (m11, m12, m22) of M from its two columns (unit acceleration of each actuator).
    j00, j01, j10, j11 = jp
    m11, m21 = _mass_column(k, trig, jp, 1.0, 0.0, j00, j10)
    m12, m22 = _mass_column(k, trig, jp, 0.0, 1.0, j01, j11)
    return m11, 0.5 * (m12 + m21), m22


def _trig_point(q):
    # Sines and cosines of the four joint angles (floats), in the kernel's order.
    sin, cos = math.sin, math.cos
    return (sin(q[0]), cos(q[0]), sin(q[1]), cos(q[1]), sin(q[2]), cos(q[2]), sin(q[3]),
            cos(q[3]))


def _forward_point(k: KernelConstants):
    """Return forward(q1, q2, w1, w2, t1, t2, ext) -> (a1, a2) with k's constants bound.

    PointDynamics.forward's float path in one function: the passive joints' trigonometry and
    motion in closed form from s1, c1, s2, c2 (kinematics.passive_motion_point: with
    r = sqrt(1 - s1^2 s2^2), s3 = c1 s2 / r, c3 = c2 / r, s4 = s1 c2 / r, c4 = c1 / r), then
    _torque_kernel_trig at zero actuator acceleration (h) and _mass (M) term by term in their
    order, and the 2 x 2 solve. The constants are closure cells, read without unpacking.
    """
    (p1xx, p1yy, p1zz, p1xy, p1xz, p1yz, h1x, h1y, h1z,
     p2xx, p2yy, p2zz, p2xy, p2xz, p2yz, h2x, h2y, h2z,
     txx, tyy, tzz, txy, txz, tyz, htx, hty, htz,
     dxx, dyy, dzz, dxy, dxz, dyz, hdx, hdy, hdz,
     gx, gy, gz, j_act) = k
    m1, m2 = p1yy + j_act, p2xx + j_act
    sin, cos, sqrt = math.sin, math.cos, math.sqrt

    def forward(q1: float, q2: float, w1: float, w2: float, t1: float, t2: float,
                ext: Optional[Sequence[float]] = None) -> Tuple[float, float]:
        s1, c1, s2, c2 = sin(q1), cos(q1), sin(q2), cos(q2)
        s12 = s1 * s2
        rr = 1.0 - s12 * s12
        r = sqrt(rr)
        s3, c3, s4, c4 = c1 * s2 / r, c2 / r, s1 * c2 / r, c1 / r
        # Passive Jacobian d(th3, th4)/d(q1, q2) and the passive rates and accelerations at
        # zero actuator acceleration.
        jp00, jp01 = -s12 * c2 / rr, c1 / rr
        jp10, jp11 = c2 / rr, -s12 * c1 / rr
        w12 = w1 * w2
        w3 = jp00 * w1 + jp01 * w2
        w4 = jp10 * w1 + jp11 * w2
        drr = -2.0 * s12 * (c1 * s2 * w1 + s1 * c2 * w2)
        b3 = (-s1 * w12 - c1 * s2 * c2 * w1 * w1 - s1 * (c2 * c2 - s2 * s2) * w12
              - w3 * drr) / rr
        b4 = (-s2 * w12 - (c1 * c1 - s1 * s1) * s2 * w12 - s1 * c1 * c2 * w2 * w2
              - w4 * drr) / rr
        # Gravity in the proximal frames; the proximals' moments along their axes.
        g1x, g1z = c1 * gx + s1 * gz, c1 * gz - s1 * gx
        g2y, g2z = c2 * gy + s2 * gz, c2 * gz - s2 * gy
        h1 = h1z * g1x - h1x * g1z
        h2 = -(h2y * g2z - h2z * g2y)
        # Terminal: M = I a + w x (I w) - h x g in its frame.
        wx, wy, wz = w3, -c3 * w1, s3 * w1
        ax, ay, az = b3, s3 * w3 * w1, c3 * w3 * w1
        gtx, gty, gtz = g1x, c3 * gy + s3 * g1z, c3 * g1z - s3 * gy
        iwx = txx * wx + txy * wy + txz * wz
        iwy = txy * wx + tyy * wy + tyz * wz
        iwz = txz * wx + tyz * wy + tzz * wz
        mtx = txx * ax + txy * ay + txz * az + wy * iwz - wz * iwy - (hty * gtz - htz * gty)
        mty = txy * ax + tyy * ay + tyz * az + wz * iwx - wx * iwz - (htz * gtx - htx * gtz)
        mtz = txz * ax + tyz * ay + tzz * az + wx * iwy - wy * iwx - (htx * gty - hty * gtx)
        # Distal.
        wx, wy, wz = c4 * w2, -w4, -s4 * w2
        ax, ay, az = -s4 * w4 * w2, -b4, -c4 * w4 * w2
        gdx, gdy, gdz = c4 * gx + s4 * g2z, g2y, c4 * g2z - s4 * gx
        iwx = dxx * wx + dxy * wy + dxz * wz
        iwy = dxy * wx + dyy * wy + dyz * wz
        iwz = dxz * wx + dyz * wy + dzz * wz
        mdx = dxx * ax + dxy * ay + dxz * az + wy * iwz - wz * iwy - (hdy * gdz - hdz * gdy)
        mdy = dxy * ax + dyy * ay + dyz * az + wz * iwx - wx * iwz - (hdz * gdx - hdx * gdz)
        mdz = dxz * ax + dyz * ay + dzz * az + wx * iwy - wy * iwx - (hdx * gdy - hdy * gdx)
        te3, de4 = mtx, -mdy
        if ext is not None:
            mx, my, mz = ext
            te3 = te3 - (c1 * mx + s1 * mz)  # e3 = (c1, 0, s1) in wrist_base
            h1 = h1 + my  # - e1 . M_ext, e1 = (0, -1, 0)
        h1 = h1 + (s3 * mtz - c3 * mty) + jp00 * te3 + jp10 * de4
        h2 = h2 + (c4 * mdx - s4 * mdz) + jp01 * te3 + jp11 * de4
        # M from its columns (unit actuator accelerations from rest, as _mass_column).
        ax, ay, az = jp00, -c3, s3
        mtx = txx * ax + txy * ay + txz * az
        mty = txy * ax + tyy * ay + tyz * az
        mtz = txz * ax + tyz * ay + tzz * az
        de4 = -(dyy * -jp10)
        m11 = m1 + (s3 * mtz - c3 * mty) + jp00 * mtx + jp10 * de4
        m21 = (c4 * (dxy * -jp10) - s4 * (dyz * -jp10)) + jp01 * mtx + jp11 * de4
        mtx, mty, mtz = txx * jp01, txy * jp01, txz * jp01
        ax, ay, az = c4, -jp11, -s4
        mdx = dxx * ax + dxy * ay + dxz * az
        mdy = dxy * ax + dyy * ay + dyz * az
        mdz = dxz * ax + dyz * ay + dzz * az
        de4 = -mdy
        m12 = (s3 * mtz - c3 * mty) + jp00 * mtx + jp10 * de4
        m22 = m2 + (c4 * mdx - s4 * mdz) + jp01 * mtx + jp11 * de4
        m12 = 0.5 * (m12 + m21)
        r1, r2 = t1 - h1, t2 - h2
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    return forward


class PointDynamics:
    """Lean per-sample dynamics for the nodes and the simulator: plain Python floats.

    Built once from a WristModel; `torques` evaluates the same closed-form kernel as
    inverse_dynamics_joints for one sample of the four joints, `inverse` and `forward` work
    in actuator coordinates (the passive joints from the closed-form kinematics), the mass
    matrix from its two columns (unit accelerations from rest).
    """

    __slots__ = ('_k', 'model', '_forward')

    def __init__(self, model: InertialModel) -> None:
        """Precompute the constants of `model` (a dynamics.WristModel, or an Inertias)."""
        self.model = model
        self._k = _kernel_constants(self.model)
        self._forward = _forward_point(self._k)

    def inverse(self, q1: float, q2: float, w1: float, w2: float, a1: float, a2: float,
                ext: Optional[Sequence[float]] = None) -> Tuple[float, float]:
        """Actuator torques [N m] for actuator motion (q [rad], q' [rad/s], q'' [rad/s^2]).

        ext: moment about O of the external load on the terminal (wrist_base) [N m].
        """
        q, qd, qdd = kin.actuator_motion_point((q1, q2), (w1, w2), (a1, a2))
        return _torque_kernel(self._k, q, qd, qdd, ext, math.sin, math.cos)

    def mass_matrix(self, q: Sequence[float]) -> Tuple[float, float, float]:
        """(m11, m12, m22) [kg m^2] of M at the four joint angles q, actuator inertia in."""
        trig = _trig_point(q)
        return _mass(self._k, trig, _passive_jacobian(*trig))

    def forward(self, q1: float, q2: float, w1: float, w2: float, t1: float, t2: float,
                ext: Optional[Sequence[float]] = None) -> Tuple[float, float]:
        """Actuator accelerations [rad/s^2] under actuator torques (t1, t2) [N m].

        q [rad], w [rad/s] of the actuators (|q1|, |q2| < pi / 2); ext: moment about O of the
        external load on the terminal (wrist_base) [N m]. M qa'' + h = tau solved with h and
        M in one pass, the passive joints in closed form (_forward_point); the same as
        forward_general to rounding.
        """
        return self._forward(q1, q2, w1, w2, t1, t2, ext)

    def forward_general(self, q1: float, q2: float, w1: float, w2: float, t1: float,
                        t2: float, ext: Optional[Sequence[float]] = None) -> Tuple[float, float]:
        """Return forward's accelerations [rad/s^2], the passive joints through v (ik_point).

        The general path: kinematics.actuator_motion_point, then _torque_kernel_trig and
        _mass; kept as the second method forward is tested against.
        """
        q, qd, qdd = kin.actuator_motion_point((q1, q2), (w1, w2), (0.0, 0.0))
        trig = _trig_point(q)
        jp = _passive_jacobian(*trig)
        h1, h2 = _torque_kernel_trig(self._k, trig, jp, qd, qdd, ext)
        m11, m12, m22 = _mass(self._k, trig, jp)
        r1, r2 = t1 - h1, t2 - h2
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    def torques(self, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float],
                ext_moment: Optional[Sequence[float]] = None) -> Tuple[float, float]:
        """Return the actuator torques [N m] of one sample as a 2-tuple (tau1, tau2).

        q [rad], qd [rad/s], qdd [rad/s^2]: 4-sequences (q1, q2, th3, th4) as in
        `joint_commands`; ext_moment: moment about O of the external load on the terminal,
        (mx, my, mz) in wrist_base [N m], e.g. from tool_tip_moment_point.
        """
        return _torque_kernel(self._k, q, qd, qdd, ext_moment, math.sin, math.cos)


def tool_tip_moment_point(v: Sequence[float], force: Sequence[float], tool_length: float,
                          torque: Optional[Sequence[float]] = None) -> Tuple[float, float, float]:
    """Per-sample tool_tip_moment: L v x f (+ torque) about O [N m], floats in wrist_base."""
    vx, vy, vz = v
    fx, fy, fz = force
    m = (tool_length * (vy * fz - vz * fy), tool_length * (vz * fx - vx * fz),
         tool_length * (vx * fy - vy * fx))
    if torque is None:
        return m
    return (m[0] + torque[0], m[1] + torque[1], m[2] + torque[2])
