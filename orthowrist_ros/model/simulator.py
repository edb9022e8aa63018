"""Simulated wrist: closed-chain forward dynamics integrated with the two harmonic drives.

Plain Python/numpy, no ROS; time is passed in explicitly [s]. The mechanism is the 2-DOF closed
chain of dynamics.py (generalised coordinates qa = (q1, q2)),

    M(qa) qa'' = tau_drive - tau_friction(qa') - h(qa, qa') + J_t^T M_ext

integrated by semi-implicit (symplectic) Euler at `internal_rate` [Hz] (>= 5 kHz), the drive
servo evaluated at every substep as a drive's inner loop does. M and h are evaluated afresh at
every substep by `PointModel`, a float-only evaluation of the same virtual-power model as
dynamics.py (tested against it), because the batch functions cost ~0.6 ms per call.
"""

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from .actuators import DriveModel, VelocityProfile
from .dynamics import WristModel

Pair = Tuple[float, float]


class PointModel:
    """Float-only closed-chain dynamics of one state (no numpy in the hot path).

    Same model as dynamics.WristModel: every body rotates about O; moments are formed in body
    frames (I_O constant there) and mapped to the actuators through the body Jacobians.
    """

    def __init__(self, model: WristModel) -> None:
        """Copy the constant model into plain floats."""
        self.model = model
        self._bodies = []
        for b in range(4):
            i = model.inertia_o[b]
            mc = model.first_moment[b]
            self._bodies.append((float(i[0, 0]), float(i[1, 1]), float(i[2, 2]),
                                 float(i[0, 1]), float(i[0, 2]), float(i[1, 2]),
                                 float(mc[0]), float(mc[1]), float(mc[2])))
        self._g = tuple(float(x) for x in model.gravity)
        self._j_act = float(model.actuator_inertia)

    def evaluate(self, q1: float, q2: float, w1: float, w2: float, a1: float, a2: float,
                 ext: Optional[Sequence[float]] = None,
                 with_mass: bool = False) -> Tuple[float, ...]:
        """Actuator torques (t1, t2) [N m] for actuator motion (q, q', q'') [rad, /s, /s^2].

        ext: moment about O [N m] of the external load on the terminal (wrist_base). With
        with_mass, also returns the mass matrix entries (m11, m12, m22) [kg m^2].
        """
        s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
        # Tool direction v = u / |u| and its derivatives (kinematics.forward_motion).
        ux, uy, uz = s1 * c2, c1 * s2, -c1 * c2
        r = math.sqrt(1.0 - (s1 * s2) ** 2)
        vx, vy, vz = ux / r, uy / r, uz / r
        u1x, u1y, u1z = c1 * c2, -s1 * s2, s1 * c2
        u2x, u2y, u2z = -s1 * s2, c1 * c2, c1 * s2
        u12x, u12y, u12z = -c1 * s2, -s1 * c2, -s1 * s2
        p1 = vx * u1x + vy * u1y + vz * u1z
        p2 = vx * u2x + vy * u2y + vz * u2z
        jv1x, jv1y = (u1x - vx * p1) / r, (u1y - vy * p1) / r
        jv2x, jv2y = (u2x - vx * p2) / r, (u2y - vy * p2) / r
        c3s, c4s = 1.0 - vy * vy, 1.0 - vx * vx
        c3, c4 = math.sqrt(c3s), math.sqrt(c4s)
        s3, s4 = vy, vx
        # Passive rates per actuator rate: th3' = P00 w1 + P01 w2, th4' = P10 w1 + P11 w2.
        p00, p01 = jv1y / c3, jv2y / c3
        p10, p11 = jv1x / c4, jv2x / c4
        # dv/dt and d2v/dt2 (second derivative of the normalisation, as in forward_motion).
        udx, udy, udz = u1x * w1 + u2x * w2, u1y * w1 + u2y * w2, u1z * w1 + u2z * w2
        ww, w12 = w1 * w1 + w2 * w2, 2.0 * w1 * w2
        uddx = u1x * a1 + u2x * a2 - ux * ww + u12x * w12
        uddy = u1y * a1 + u2y * a2 - uy * ww + u12y * w12
        uddz = u1z * a1 + u2z * a2 - uz * ww + u12z * w12
        vud = vx * udx + vy * udy + vz * udz
        vudd = vx * uddx + vy * uddy + vz * uddz
        udud = udx * udx + udy * udy + udz * udz
        k = (udud - 3.0 * vud * vud) / (r * r)
        vdx, vdy = (udx - vx * vud) / r, (udy - vy * vud) / r
        vddx = (uddx - vx * vudd) / r - (2.0 * udx * vud) / (r * r) - vx * k
        vddy = (uddy - vy * vudd) / r - (2.0 * udy * vud) / (r * r) - vy * k
        th3d, th4d = vdy / c3, vdx / c4
        th3dd = vddy / c3 + vdy * vdy * vy / (c3s * c3)
        th4dd = vddx / c4 + vdx * vdx * vx / (c4s * c4)

        # World-frame angular velocities, accelerations and Jacobian columns of each body:
        # e3 = (c1, 0, s1), e4 = (0, -c2, -s2), E1 = -y, E2 = +x.
        gx, gy, gz = self._g
        b_p1, b_p2, b_t, b_d = self._bodies
        t1 = t2 = m11 = m12 = m22 = 0.0

        # proximal_1: R = Roty(-q1); R^T x = (c1 x + s1 z, y, -s1 x + c1 z)
        def to_p1(x, y, z):
            return c1 * x + s1 * z, y, -s1 * x + c1 * z

        # proximal_2: R = Rotx(q2); R^T x = (x, c2 y + s2 z, -s2 y + c2 z)
        def to_p2(x, y, z):
            return x, c2 * y + s2 * z, -s2 * y + c2 * z

        def to_t(x, y, z):
            x, y, z = to_p1(x, y, z)
            return x, c3 * y + s3 * z, -s3 * y + c3 * z

        def to_d(x, y, z):
            x, y, z = to_p2(x, y, z)
            return c4 * x + s4 * z, y, -s4 * x + c4 * z

        bodies = (
            (b_p1, to_p1, (0.0, -w1, 0.0), (0.0, -a1, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 0.0)),
            (b_p2, to_p2, (w2, 0.0, 0.0), (a2, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
            (b_t, to_t, (th3d * c1, -w1, th3d * s1),
             (th3dd * c1 - th3d * w1 * s1, -a1, th3dd * s1 + th3d * w1 * c1),
             (p00 * c1, -1.0, p00 * s1), (p01 * c1, 0.0, p01 * s1)),
            (b_d, to_d, (w2, -th4d * c2, -th4d * s2),
             (a2, -th4dd * c2 + th4d * w2 * s2, -th4dd * s2 - th4d * w2 * c2),
             (0.0, -p10 * c2, -p10 * s2), (1.0, -p11 * c2, -p11 * s2)),
        )
        for (ixx, iyy, izz, ixy, ixz, iyz, mx, my, mz), to_body, w, a, j1, j2 in bodies:
            wx, wy, wz = to_body(*w)
            ax, ay, az = to_body(*a)
            bgx, bgy, bgz = to_body(gx, gy, gz)
            iwx = ixx * wx + ixy * wy + ixz * wz
            iwy = ixy * wx + iyy * wy + iyz * wz
            iwz = ixz * wx + iyz * wy + izz * wz
            # M_b = I a + w x I w - m c x g (body frame)
            mbx = (ixx * ax + ixy * ay + ixz * az + wy * iwz - wz * iwy
                   - (my * bgz - mz * bgy))
            mby = (ixy * ax + iyy * ay + iyz * az + wz * iwx - wx * iwz
                   - (mz * bgx - mx * bgz))
            mbz = (ixz * ax + iyz * ay + izz * az + wx * iwy - wy * iwx
                   - (mx * bgy - my * bgx))
            j1x, j1y, j1z = to_body(*j1)
            j2x, j2y, j2z = to_body(*j2)
            t1 += j1x * mbx + j1y * mby + j1z * mbz
            t2 += j2x * mbx + j2y * mby + j2z * mbz
            if with_mass:
                i1x = ixx * j1x + ixy * j1y + ixz * j1z
                i1y = ixy * j1x + iyy * j1y + iyz * j1z
                i1z = ixz * j1x + iyz * j1y + izz * j1z
                i2x = ixx * j2x + ixy * j2y + ixz * j2z
                i2y = ixy * j2x + iyy * j2y + iyz * j2z
                i2z = ixz * j2x + iyz * j2y + izz * j2z
                m11 += j1x * i1x + j1y * i1y + j1z * i1z
                m12 += j1x * i2x + j1y * i2y + j1z * i2z
                m22 += j2x * i2x + j2y * i2y + j2z * i2z
        if ext is not None:
            ex, ey, ez = ext
            t1 -= p00 * c1 * ex - ey + p00 * s1 * ez
            t2 -= p01 * c1 * ex + p01 * s1 * ez
        j = self._j_act
        t1 += j * a1
        t2 += j * a2
        if with_mass:
            return t1, t2, m11 + j, m12, m22 + j
        return t1, t2

    def inverse(self, q1: float, q2: float, w1: float, w2: float, a1: float, a2: float,
                ext: Optional[Sequence[float]] = None) -> Pair:
        """Actuator torques [N m] for the given actuator motion (inverse dynamics)."""
        return self.evaluate(q1, q2, w1, w2, a1, a2, ext)

    def forward(self, q1: float, q2: float, w1: float, w2: float, t1: float, t2: float,
                ext: Optional[Sequence[float]] = None) -> Pair:
        """Actuator accelerations [rad/s^2] under actuator torques (t1, t2) [N m]."""
        h1, h2, m11, m12, m22 = self.evaluate(q1, q2, w1, w2, 0.0, 0.0, ext, True)
        r1, r2 = t1 - h1, t2 - h2
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


class CommandReference:
    """Servo reference from one command: position extrapolated from the command's stamp.

    A drive interpolates between command updates; extrapolating with the commanded rate (and
    the acceleration estimated from the previous command, when given) from the command's own
    stamp keeps the reference on time whatever the transport delay.
    """

    def __init__(self, stamp: float, q: Pair, qd: Pair, tau: Pair,
                 qdd: Pair = (0.0, 0.0)) -> None:
        """Command of time `stamp` [s]: positions [rad], rates [rad/s], torques [N m],
        accelerations [rad/s^2]."""
        self.stamp = stamp
        self.q, self.qd, self.tau, self.qdd = q, qd, tau, qdd

    def at(self, t: float) -> Tuple[float, float, float, float, float, float]:
        """(q1, q2, qd1, qd2, tau1, tau2) of the reference at time t [s]."""
        dt = t - self.stamp
        a1, a2 = self.qdd
        return (self.q[0] + (self.qd[0] + 0.5 * a1 * dt) * dt,
                self.q[1] + (self.qd[1] + 0.5 * a2 * dt) * dt,
                self.qd[0] + a1 * dt, self.qd[1] + a2 * dt, self.tau[0], self.tau[1])


class StopReference:
    """Servo reference of a controlled stop: jerk-limited profile, model feed-forward.

    The feed-forward is the inverse dynamics of the profile itself, so the drives hold the
    wrist against gravity during and after the stop.
    """

    def __init__(self, start: float, profile: VelocityProfile, point: PointModel) -> None:
        """Profile starting at time `start` [s]."""
        self.start = start
        self.profile = profile
        self.point = point

    @property
    def end(self) -> float:
        """Time [s] the stop is complete."""
        return self.start + self.profile.duration

    def at(self, t: float) -> Tuple[float, float, float, float, float, float]:
        """(q1, q2, qd1, qd2, tau1, tau2) of the reference at time t [s]."""
        (p1, p2), (v1, v2), (a1, a2) = self.profile.at_time(t - self.start)
        tau1, tau2 = self.point.inverse(p1, p2, v1, v2, a1, a2)
        return p1, p2, v1, v2, tau1, tau2


@dataclass
class StepReport:
    """What happened during one advance: substeps and how many saturated, per actuator."""

    substeps: int = 0
    torque_saturated: Tuple[int, int] = (0, 0)
    speed_limited: Tuple[int, int] = (0, 0)


class WristSimulator:
    """State of the simulated wrist and its drives, advanced to explicit times [s]."""

    def __init__(self, model: WristModel, drive: DriveModel, internal_rate: float = 5000.0,
                 q: Pair = (0.0, 0.0), qd: Pair = (0.0, 0.0), t: float = 0.0) -> None:
        """Start at time t with actuator angles q [rad] and rates qd [rad/s]."""
        if not (math.isfinite(internal_rate) and internal_rate >= 5000.0):
            raise ValueError(f'internal rate must be >= 5000 Hz, got {internal_rate}')
        self.point = PointModel(model)
        self.drive = drive
        self.internal_rate = float(internal_rate)
        self.reset(t, q, qd)

    def reset(self, t: float, q: Pair, qd: Pair = (0.0, 0.0)) -> None:
        """Put the wrist at rest (or at rates qd) at q [rad] at time t [s]."""
        self.t = float(t)
        self.q1, self.q2 = float(q[0]), float(q[1])
        self.qd1, self.qd2 = float(qd[0]), float(qd[1])
        self.qdd1 = self.qdd2 = 0.0
        self.tau1 = self.tau2 = 0.0  # delivered drive torques [N m]

    @property
    def position(self) -> Pair:
        """Actuator angles [rad]."""
        return self.q1, self.q2

    @property
    def velocity(self) -> Pair:
        """Actuator rates [rad/s]."""
        return self.qd1, self.qd2

    @property
    def acceleration(self) -> Pair:
        """Actuator accelerations of the last substep [rad/s^2]."""
        return self.qdd1, self.qdd2

    @property
    def torque(self) -> Pair:
        """Delivered drive torques of the last substep [N m]."""
        return self.tau1, self.tau2

    def advance(self, t_end: float, reference, ext: Optional[Sequence[float]] = None
                ) -> StepReport:
        """Integrate from the current time to t_end [s] following `reference`.

        reference.at(t) -> (q1, q2, qd1, qd2, tau1, tau2) is evaluated at every substep.
        ext: external moment about O on the terminal [N m], held over the interval.
        Nothing happens when t_end is not after the current time.
        """
        span = t_end - self.t
        report = StepReport()
        if not span > 0.0:
            return report
        n = int(math.ceil(span * self.internal_rate - 1e-9))
        dt = span / n
        drive, point = self.drive, self.point
        friction = drive.friction
        q1, q2, qd1, qd2 = self.q1, self.q2, self.qd1, self.qd2
        sat1 = sat2 = lim1 = lim2 = 0
        t = self.t
        tau1 = tau2 = qdd1 = qdd2 = 0.0
        for _ in range(n):
            r1, r2, rd1, rd2, ff1, ff2 = reference.at(t)
            tau1, s1, l1 = drive.servo(r1, rd1, ff1, q1, qd1)
            tau2, s2, l2 = drive.servo(r2, rd2, ff2, q2, qd2)
            sat1 += s1
            sat2 += s2
            lim1 += l1
            lim2 += l2
            qdd1, qdd2 = point.forward(q1, q2, qd1, qd2, tau1 - friction.torque(qd1),
                                       tau2 - friction.torque(qd2), ext)
            # Semi-implicit Euler: rates first, positions with the new rates.
            qd1 += qdd1 * dt
            qd2 += qdd2 * dt
            q1 += qd1 * dt
            q2 += qd2 * dt
            t += dt
        self.q1, self.q2, self.qd1, self.qd2 = q1, q2, qd1, qd2
        self.qdd1, self.qdd2 = qdd1, qdd2
        self.tau1, self.tau2 = tau1, tau2
        self.t = t_end
        report.substeps = n
        report.torque_saturated = (sat1, sat2)
        report.speed_limited = (lim1, lim2)
        return report


def joint_state(q1: float, q2: float, w1: float, w2: float) -> Tuple[Tuple[float, ...],
                                                                     Tuple[float, ...]]:
    """All four joint positions [rad] and rates [rad/s] from the actuator state (floats)."""
    s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
    ux, uy, uz = s1 * c2, c1 * s2, -c1 * c2
    r = math.sqrt(1.0 - (s1 * s2) ** 2)
    vx, vy, vz = ux / r, uy / r, uz / r
    udx = c1 * c2 * w1 - s1 * s2 * w2
    udy = -s1 * s2 * w1 + c1 * c2 * w2
    udz = s1 * c2 * w1 + c1 * s2 * w2
    vud = vx * udx + vy * udy + vz * udz
    vdx, vdy = (udx - vx * vud) / r, (udy - vy * vud) / r
    th3, th4 = math.asin(vy), math.asin(vx)
    return ((q1, q2, th3, th4),
            (w1, w2, vdy / math.sqrt(1.0 - vy * vy), vdx / math.sqrt(1.0 - vx * vx)))
