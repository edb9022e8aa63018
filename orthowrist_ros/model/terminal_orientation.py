"""The terminal's orientation and its motion <-> the tool direction and its derivatives.

A `tool_setpoint` carries the terminal body's orientation (a quaternion (x, y, z, w)), angular
velocity and acceleration in wrist_base; the tool direction is v = R (0, 0, -1) and a spin
about v does not change it. Batch functions take (N, 3) / (N, 3, 3) / (N, 4) arrays; the
`*_point` functions are the nodes' per-sample path on plain floats (the wire codec's).
"""

import math
from typing import Sequence, Tuple

import numpy as np

from .body_kinematics import body_rotations, body_velocities
from .kinematics import _as_rows, ik_motion, Vec


def terminal_motion(v: np.ndarray, vd: np.ndarray,
                    vdd: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the terminal motion for a tool direction motion.

    That is the terminal orientation (N, 3, 3), angular velocity and acceleration (N, 3), as
    carried by the `tool_setpoint` message (v = R (0, 0, -1)).
    """
    q, qd, qdd = ik_motion(v, vd, vdd)
    w, a = body_velocities(q, qd, qdd)
    return body_rotations(q)[:, 2], w[:, 2], a[:, 2]


def direction_motion(rot: np.ndarray, w: np.ndarray,
                     dw: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tool direction v, dv/dt, d2v/dt2 (N, 3) from terminal orientation and its motion.

    Spin about v does not change v; it drops out here.
    """
    v = np.asarray(rot, dtype=float)[..., :, 2] * -1.0
    w, dw = _as_rows(w, 3, 'w'), _as_rows(dw, 3, 'dw')
    v = _as_rows(v, 3, 'v')
    vd = np.cross(w, v)
    return v, vd, np.cross(dw, v) + np.cross(w, vd)


def quaternion_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) from unit quaternions (N, 4) as (x, y, z, w)."""
    quat = _as_rows(quat, 4, 'quaternion')
    x, y, z, w = quat.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)


def matrix_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """Convert rotation matrices (N, 3, 3) to unit quaternions (N, 4) as (x, y, z, w), w >= 0."""
    rot = np.asarray(rot, dtype=float).reshape(-1, 3, 3)
    tr = np.trace(rot, axis1=1, axis2=2)
    # Shepperd's method: pick the largest of w, x, y, z for numerical stability.
    cand = np.stack([tr, rot[:, 0, 0], rot[:, 1, 1], rot[:, 2, 2]], axis=1)
    k = np.argmax(cand, axis=1)
    out = np.empty((rot.shape[0], 4))
    for idx in range(4):
        m = k == idx
        if not m.any():
            continue
        r = rot[m]
        if idx == 0:
            s = 2.0 * np.sqrt(1.0 + tr[m])
            out[m] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / s, (r[:, 0, 2] - r[:, 2, 0]) / s,
                               (r[:, 1, 0] - r[:, 0, 1]) / s, 0.25 * s], 1)
        else:
            i = idx - 1
            j, l = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + r[:, i, i] - r[:, j, j] - r[:, l, l])
            vals = np.empty((r.shape[0], 4))
            vals[:, i] = 0.25 * s
            vals[:, j] = (r[:, j, i] + r[:, i, j]) / s
            vals[:, l] = (r[:, l, i] + r[:, i, l]) / s
            vals[:, 3] = (r[:, l, j] - r[:, j, l]) / s
            out[m] = vals
    out *= np.where(out[:, 3:] < 0, -1.0, 1.0)
    return out


# --------------------------------------------------------------------------------------------
# Lean per-sample path (nodes): plain floats, no arrays

def terminal_point(q: Sequence[float], qd: Sequence[float],
                   qdd: Sequence[float]) -> Tuple[Tuple[float, ...], Vec, Vec]:
    """Terminal orientation (x, y, z, w), angular velocity, acceleration from joint motion.

    q, qd, qdd: the four joints (kinematics.ik_point). R_t = Rot(e1, q1) Rot(x, th3), so its
    quaternion is the product of the two axis rotations; w_t = q1' e1 + th3' e3 and
    a_t = q1'' e1 + th3'' e3 + th3' (w_p1 x e3), with e1 = -y and e3 = (c1, 0, s1).
    """
    q1, th3 = q[0], q[2]
    ay, aw = -math.sin(0.5 * q1), math.cos(0.5 * q1)  # Rot(-y, q1) = (0, ay, 0, aw)
    bx, bw = math.sin(0.5 * th3), math.cos(0.5 * th3)  # Rot(x, th3) = (bx, 0, 0, bw)
    quat = (aw * bx, bw * ay, -ay * bx, aw * bw)
    s1, c1 = math.sin(q1), math.cos(q1)
    w1, w3, a1, a3 = qd[0], qd[2], qdd[0], qdd[2]
    w = (w3 * c1, -w1, w3 * s1)
    # w_p1 x e3 = (0, -w1, 0) x (c1, 0, s1) = (-w1 s1, 0, w1 c1)
    a = (a3 * c1 - w3 * w1 * s1, -a1, a3 * s1 + w3 * w1 * c1)
    return quat, w, a


def terminal_point_of_direction(v: Vec, vd: Vec, vdd: Vec
                                ) -> Tuple[Tuple[float, float, float, float], Vec, Vec]:
    """Terminal orientation (x, y, z, w), angular velocity [rad/s], acceleration [rad/s^2].

    Of one tool direction sample v (unit, wrist_base), dv/dt [1/s], d2v/dt2 [1/s^2], as a
    `tool_setpoint` carries it: terminal_point(*ik_point(v, vd, vdd))
    bit for bit, computing only the joints it needs (actuator_1, passive_3: R_t = Rot(e1, q1)
    Rot(x, th3)), with the same arithmetic. The caller keeps v inside the workspace.
    """
    vx, vy, vz = v
    dx, dy, dz = vd
    ax, ay, az = vdd
    # ik_point's q1, th3 and their rates and accelerations.
    q1, th3 = math.atan2(vx, -vz), math.asin(vy)
    d1 = vx * vx + vz * vz
    n1 = vx * dz - vz * dx
    c3s = 1.0 - vy * vy
    c3 = math.sqrt(c3s)
    w1, w3 = n1 / d1, dy / c3
    a1 = ((vx * az - vz * ax) * d1 - n1 * 2.0 * (vx * dx + vz * dz)) / (d1 * d1)
    a3 = ay / c3 + dy * dy * vy / (c3s * c3)
    # terminal_point: the quaternion of Rot(-y, q1) Rot(x, th3), w_t and a_t.
    qy, qw = -math.sin(0.5 * q1), math.cos(0.5 * q1)
    bx, bw = math.sin(0.5 * th3), math.cos(0.5 * th3)
    s1, c1 = math.sin(q1), math.cos(q1)
    return ((qw * bx, bw * qy, -qy * bx, qw * bw), (w3 * c1, -w1, w3 * s1),
            (a3 * c1 - w3 * w1 * s1, -a1, a3 * s1 + w3 * w1 * c1))


def direction_from_quaternion(x: float, y: float, z: float, w: float) -> Vec:
    """Tool axis v = R (0, 0, -1) for the quaternion (x, y, z, w) (|v| = |quat|^2)."""
    return (-2.0 * (x * z + y * w), -2.0 * (y * z - x * w), -(w * w - x * x - y * y + z * z))


def direction_motion_point(quat: Sequence[float], w: Vec, dw: Vec) -> Tuple[Vec, Vec, Vec]:
    """Tool direction v, dv/dt [1/s], d2v/dt2 [1/s^2] of one orientation sample (wrist_base).

    quat: terminal orientation (x, y, z, w), unit; w [rad/s], dw [rad/s^2]: its angular
    velocity and acceleration. v = R (0, 0, -1), v' = w x v, v'' = dw x v + w x v'
    (direction_motion for one sample, the cross products written out).
    """
    vx, vy, vz = v = direction_from_quaternion(quat[0], quat[1], quat[2], quat[3])
    wx, wy, wz = w
    ax, ay, az = dw
    dx, dy, dz = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
    return v, (dx, dy, dz), ((ay * vz - az * vy) + (wy * dz - wz * dy),
                             (az * vx - ax * vz) + (wz * dx - wx * dz),
                             (ax * vy - ay * vx) + (wx * dy - wy * dx))
