"""The bodies of the wrist: their orientations, angular velocities, accelerations, Jacobians.

Batch functions (numpy, no ROS) on the joints of kinematics.py: q = (q1, q2, th3, th4) (N, 4)
[rad], the actuators qa = (q1, q2) (N, 2); bodies in kinematics.BODY_NAMES order, every
vector in wrist_base. The dynamics (dynamics.py), the display shapes and the URDF's checks
read them.
"""

from typing import Tuple

import numpy as np

from .kinematics import (
    _as_rows, E1, E2, forward_kinematics, inverse_kinematics, passive_jacobian)


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                     np.stack([z, s, c], -1)], -2)


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(a), np.ones_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)


def body_rotations(q: np.ndarray) -> np.ndarray:
    """Body orientations (N, 4, 3, 3) in wrist_base, bodies in BODY_NAMES order.

    R_p1 = Rot(e1, q1), R_p2 = Rot(e2, q2), R_t = R_p1 Rot(x, th3), R_d = R_p2 Rot(-y, th4).
    """
    q = _as_rows(q, 4, 'q')
    r_p1 = _rot_y(-q[:, 0])
    r_p2 = _rot_x(q[:, 1])
    r_t = r_p1 @ _rot_x(q[:, 2])
    r_d = r_p2 @ _rot_y(-q[:, 3])
    return np.stack([r_p1, r_p2, r_t, r_d], axis=1)


def passive_axes(q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Axes e3 (in proximal_1) and e4 (in proximal_2) expressed in wrist_base, each (N, 3)."""
    q = _as_rows(q, 4, 'q')
    s1, c1, s2, c2 = np.sin(q[:, 0]), np.cos(q[:, 0]), np.sin(q[:, 1]), np.cos(q[:, 1])
    z = np.zeros_like(s1)
    return np.stack([c1, z, s1], axis=1), np.stack([z, -c2, -s2], axis=1)


def body_velocities(q: np.ndarray, qd: np.ndarray,
                    qdd: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Angular velocity and acceleration of each body (each (N, 4, 3)) in wrist_base.

    q, qd, qdd: all four joints (N, 4). The distal's rotation is taken through chain 2.
    """
    q, qd, qdd = _as_rows(q, 4, 'q'), _as_rows(qd, 4, 'qd'), _as_rows(qdd, 4, 'qdd')
    e3, e4 = passive_axes(q)
    w_p1 = qd[:, :1] * E1
    w_p2 = qd[:, 1:2] * E2
    w_t = w_p1 + qd[:, 2:3] * e3
    w_d = w_p2 + qd[:, 3:4] * e4
    a_p1 = qdd[:, :1] * E1
    a_p2 = qdd[:, 1:2] * E2
    # e3 and e4 turn with their proximal: de/dt = w_p x e.
    a_t = a_p1 + qdd[:, 2:3] * e3 + qd[:, 2:3] * np.cross(w_p1, e3)
    a_d = a_p2 + qdd[:, 3:4] * e4 + qd[:, 3:4] * np.cross(w_p2, e4)
    return np.stack([w_p1, w_p2, w_t, w_d], axis=1), np.stack([a_p1, a_p2, a_t, a_d], axis=1)


def body_jacobians(qa: np.ndarray) -> np.ndarray:
    """J_b (N, 4, 3, 2): angular velocity of each body per actuator rate (q1', q2')."""
    qa = _as_rows(qa, 2, 'qa')
    n = qa.shape[0]
    q = inverse_kinematics(forward_kinematics(qa))
    e3, e4 = passive_axes(q)
    jp = passive_jacobian(qa)
    jac = np.zeros((n, 4, 3, 2))
    jac[:, 0, :, 0] = E1
    jac[:, 1, :, 1] = E2
    jac[:, 2] = e3[:, :, None] * jp[:, None, 0, :]
    jac[:, 2, :, 0] += E1
    jac[:, 3] = e4[:, :, None] * jp[:, None, 1, :]
    jac[:, 3, :, 1] += E2
    return jac
