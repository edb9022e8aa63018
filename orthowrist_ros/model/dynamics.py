"""Rigid-body dynamics of the closed spherical chain about the fixed centre O (numpy, no ROS).

Generalised coordinates are the actuator angles qa = (q1, q2) [rad]; the passive joints follow
from the closed-form kinematics. Every body rotates about O, so for body b

    M_b = I_O,b a_b + w_b x (I_O,b w_b) - m_b c_b x g        (joint moments needed about O)

and the actuator torques [N m] follow from virtual power

    tau = sum_b J_b^T M_b - J_t^T M_ext + J_act qa''

with M_ext the external moment about O on the terminal (machining force at the tool tip).
`newton_euler` solves the 12 x 12 moment balance of the four bodies instead and also returns
the joint reaction moments; both must agree. `WristModel` is the constant model; the functions
take the changing state explicitly.

`inverse_dynamics_joints` (batch, numpy columns) and `PointDynamics.torques` (one sample,
plain Python floats: the nodes' per-message path) evaluate one closed-form kernel worked in
body frames (dynamics_kernel.py); `inverse_dynamics_reference` is the same virtual-power
sum written with explicit (N, 4, 3, 3) body inertias and Jacobians, kept as an independent
check.
"""

from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import numpy as np

from . import kinematics as kin
from .body_kinematics import body_jacobians, body_rotations, body_velocities, passive_axes
from .dynamics_kernel import _kernel_constants, _torque_kernel, inertial_model
from .parameters import default_parameters, WristParameters
from ..errors import InputError

# Joints of the closed chain in the Newton-Euler balance: (name, parent, child), bodies
# indexed as kin.BODY_NAMES (0 p1, 1 p2, 2 terminal, 3 distal), -1 is the base.
NE_JOINTS = (('actuator_1', -1, 0), ('actuator_2', -1, 1), ('passive_3', 0, 2),
             ('tool_axis', 2, 3), ('passive_4', 1, 3))


@dataclass(frozen=True)
class WristModel:
    """Constant dynamic model: inertias about O in body frames, first moments, gravity."""

    params: WristParameters
    inertia_o: np.ndarray  # (4, 3, 3) about O, body frames [kg m^2]
    first_moment: np.ndarray  # (4, 3) m c in body frames [kg m]
    masses: np.ndarray  # (4,) [kg]
    gravity: np.ndarray  # (3,) [m/s^2]
    actuator_inertia: float  # at the joint [kg m^2]
    tool_length: float  # [m]

    @classmethod
    def from_parameters(cls, params: Optional[WristParameters] = None) -> 'WristModel':
        """Precompute the constant model from validated parameters (defaults if None)."""
        params = params or default_parameters()
        bodies = inertial_model(params.bodies, params.gravity, params.actuators.inertia_at_joint)
        return cls(params, bodies.inertia_o, bodies.first_moment, bodies.masses, bodies.gravity,
                   bodies.actuator_inertia, params.tool_length)


# --------------------------------------------------------------------------------------------
# External load at the tool tip

def machining_force(v: np.ndarray, e3: np.ndarray, magnitude: float) -> np.ndarray:
    """Return the paper's cutting force f_c = F_c (e3 + v + e3 x v) [N], (N, 3)."""
    v, e3 = np.atleast_2d(v), np.atleast_2d(e3)
    return magnitude * (e3 + v + np.cross(e3, v))


def tool_tip_moment(v: np.ndarray, force: np.ndarray, tool_length: float,
                    torque: Optional[np.ndarray] = None) -> np.ndarray:
    """Moment about O [N m] (N, 3) of a wrench at the tool tip L v: L v x f (+ torque)."""
    m = tool_length * np.cross(np.atleast_2d(v), np.atleast_2d(force))
    return m if torque is None else m + np.atleast_2d(torque)


# --------------------------------------------------------------------------------------------
# Body-level quantities

def _world_inertia(model: WristModel, rot: np.ndarray) -> np.ndarray:
    # R I R^T for each sample and body: (N, 4, 3, 3)
    return np.einsum('nbij,bjk,nblk->nbil', rot, model.inertia_o, rot, optimize=True)


def body_moments(model: WristModel, q: np.ndarray, qd: np.ndarray,
                 qdd: np.ndarray) -> np.ndarray:
    """M_b (N, 4, 3) [N m]: moment about O the joints must apply to each body (wrist_base).

    q, qd, qdd: all four joints (N, 4).
    """
    rot = body_rotations(q)
    w, a = body_velocities(q, qd, qdd)
    inertia = _world_inertia(model, rot)
    first = np.einsum('nbij,bj->nbi', rot, model.first_moment)  # m c in wrist_base
    iw = np.einsum('nbij,nbj->nbi', inertia, w)
    return (np.einsum('nbij,nbj->nbi', inertia, a) + np.cross(w, iw)
            - np.cross(first, model.gravity))


def _external(model, q, ext_moment):
    if ext_moment is None:
        return None
    ext = np.atleast_2d(np.asarray(ext_moment, dtype=float))
    return np.broadcast_to(ext, (q.shape[0], 3))


def inverse_dynamics(model: WristModel, qa: np.ndarray, qad: np.ndarray, qadd: np.ndarray,
                     ext_moment: Optional[np.ndarray] = None) -> np.ndarray:
    """Actuator torques (N, 2) [N m], virtual-power form.

    qa, qad, qadd: actuator angles, rates, accelerations (N, 2). ext_moment: moment about O
    of the external load on the terminal (N, 3) or (3,) [N m], e.g. tool_tip_moment(...).
    """
    q, qd, qdd = kin.actuator_motion(qa, qad, qadd)
    return inverse_dynamics_joints(model, q, qd, qdd, ext_moment)


def inverse_dynamics_joints(model: WristModel, q: np.ndarray, qd: np.ndarray,
                            qdd: np.ndarray,
                            ext_moment: Optional[np.ndarray] = None) -> np.ndarray:
    """Actuator torques (N, 2) [N m] from all four joints' motion (N, 4), virtual power.

    q [rad], qd [rad/s], qdd [rad/s^2]: (q1, q2, th3, th4) per row, consistent with the
    closure (as from the inverse kinematics). ext_moment: (N, 3) or (3,) moment about O of
    the external load on the terminal, in wrist_base [N m]. Evaluated column-wise with the
    same closed-form kernel as PointDynamics (no per-body matrix products).
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    for name, x in (('q', q), ('qd', qd), ('qdd', qdd)):
        if x.ndim != 2 or x.shape[1] != 4:
            raise InputError(f'{name} must have shape (N, 4), got {x.shape}')
    ext = _external(model, q, ext_moment)
    tau = np.empty((q.shape[0], 2))
    tau[:, 0], tau[:, 1] = _torque_kernel(
        _kernel_constants(model), q.T, qd.T, qdd.T, None if ext is None else ext.T,
        np.sin, np.cos)
    return tau


def inverse_dynamics_reference(model: WristModel, q: np.ndarray, qd: np.ndarray,
                               qdd: np.ndarray,
                               ext_moment: Optional[np.ndarray] = None) -> np.ndarray:
    """Compute virtual-power torques (N, 2) [N m] by explicit body matrices and Jacobians.

    Slower than inverse_dynamics_joints (einsum over (N, 4, 3, 3) inertias); kept as an
    independent check of the closed-form kernel.
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    jac = body_jacobians(q[:, :2])
    moments = body_moments(model, q, qd, qdd)
    tau = np.einsum('nbik,nbi->nk', jac, moments)
    ext = _external(model, q, ext_moment)
    if ext is not None:
        tau -= np.einsum('nik,ni->nk', jac[:, 2], ext)
    return tau + model.actuator_inertia * qdd[:, :2]


def _perpendicular_basis(axis: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    # Two unit vectors orthogonal to each (N, 3) unit axis.
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    b1 = np.cross(axis, helper)
    b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
    return b1, np.cross(axis, b1)


def joint_axes(q: np.ndarray) -> np.ndarray:
    """Axes (N, 5, 3) of the joints of NE_JOINTS in wrist_base."""
    q = np.atleast_2d(q)
    n = q.shape[0]
    e3, e4 = passive_axes(q)
    v = -body_rotations(q)[:, 2, :, 2]
    return np.stack([np.broadcast_to(kin.E1, (n, 3)), np.broadcast_to(kin.E2, (n, 3)),
                     e3, v, e4], axis=1)


def newton_euler(model: WristModel, qa: np.ndarray, qad: np.ndarray, qadd: np.ndarray,
                 ext_moment: Optional[np.ndarray] = None
                 ) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
    """Actuator torques (N, 2) and joint reaction moments, from the moment balance about O.

    Unknowns: the two actuator torques and two reaction-moment components orthogonal to each
    of the five joint axes (12); equations: moment balance of the four moving bodies (12).
    Returns tau and {joint name: (N, 3) moment the joint applies to its child body [N m]}
    (the actuator torque along the axis included for the actuated joints).
    """
    q, qd, qdd = kin.actuator_motion(qa, qad, qadd)
    n = q.shape[0]
    rhs = body_moments(model, q, qd, qdd)  # (N, 4, 3): net joint moment on each body
    ext = _external(model, q, ext_moment)
    if ext is not None:
        rhs = rhs.copy()
        rhs[:, 2] -= ext
    axes = joint_axes(q)
    a = np.zeros((n, 12, 12))
    columns = []  # per joint: list of (N, 3) direction columns
    for j in range(5):
        b1, b2 = _perpendicular_basis(axes[:, j])
        cols = [b1, b2]
        if j < 2:
            cols = [axes[:, j]] + cols  # actuator torque along the axis
        columns.append(cols)
    col = 0
    unknowns = []
    for j, (_, parent, child) in enumerate(NE_JOINTS):
        for vec in columns[j]:
            a[:, 3 * child:3 * child + 3, col] += vec
            if parent >= 0:
                a[:, 3 * parent:3 * parent + 3, col] -= vec
            unknowns.append(j)
            col += 1
    x = np.linalg.solve(a, rhs.reshape(n, 12)[:, :, None])[:, :, 0]
    tau = x[:, [0, 3]] + model.actuator_inertia * qdd[:, :2]
    reactions = {}
    col = 0
    for j, (name, _, _) in enumerate(NE_JOINTS):
        m = np.zeros((n, 3))
        for vec in columns[j]:
            m += x[:, col:col + 1] * vec
            col += 1
        reactions[name] = m
    return tau, reactions


# --------------------------------------------------------------------------------------------
# Forward dynamics, energy

def mass_matrix(model: WristModel, qa: np.ndarray) -> np.ndarray:
    """Joint-space inertia M(qa) (N, 2, 2) [kg m^2], actuator inertia included."""
    qa = np.atleast_2d(np.asarray(qa, dtype=float))
    q = kin.inverse_kinematics(kin.forward_kinematics(qa))
    jac = body_jacobians(qa)
    inertia = _world_inertia(model, body_rotations(q))
    m = np.einsum('nbik,nbij,nbjl->nkl', jac, inertia, jac, optimize=True)
    return m + model.actuator_inertia * np.eye(2)


def bias_torques(model: WristModel, qa: np.ndarray, qad: np.ndarray,
                 ext_moment: Optional[np.ndarray] = None) -> np.ndarray:
    """h(qa, qa') (N, 2) [N m] such that M qa'' + h = tau (velocity product, gravity, load)."""
    qa = np.atleast_2d(np.asarray(qa, dtype=float))
    return inverse_dynamics(model, qa, qad, np.zeros_like(qa), ext_moment)


def forward_dynamics(model: WristModel, qa: np.ndarray, qad: np.ndarray, tau: np.ndarray,
                     ext_moment: Optional[np.ndarray] = None) -> np.ndarray:
    """Actuator accelerations (N, 2) [rad/s^2] under actuator torques tau (N, 2) [N m]."""
    m = mass_matrix(model, qa)
    h = bias_torques(model, qa, qad, ext_moment)
    return np.linalg.solve(m, (np.atleast_2d(tau) - h)[:, :, None])[:, :, 0]


def energy(model: WristModel, qa: np.ndarray, qad: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Return the kinetic and potential energies [J], each (N,); potential 0 with COMs at O."""
    qa = np.atleast_2d(np.asarray(qa, dtype=float))
    qad = np.atleast_2d(np.asarray(qad, dtype=float))
    m = mass_matrix(model, qa)
    kinetic = 0.5 * np.einsum('ni,nij,nj->n', qad, m, qad)
    q = kin.inverse_kinematics(kin.forward_kinematics(qa))
    first = np.einsum('nbij,bj->nbi', body_rotations(q), model.first_moment)
    potential = -np.einsum('nbi,i->n', first, model.gravity)
    return kinetic, potential


def external_power(qa: np.ndarray, qad: np.ndarray, ext_moment: np.ndarray) -> np.ndarray:
    """Power [W] (N,) of the external moment about O on the terminal: M_ext . w_t."""
    jac = body_jacobians(np.atleast_2d(qa))
    w_t = np.einsum('nij,nj->ni', jac[:, 2], np.atleast_2d(qad))
    return np.einsum('ni,ni->n', np.broadcast_to(ext_moment, w_t.shape), w_t)
