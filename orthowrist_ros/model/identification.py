"""The linear parameters of the wrist's dynamics, their regressor and physical checks (no ROS).

The actuator torque is linear in the inertial parameters (gravity and the tool load known):

    tau(q, q', q'') = Y(q, q', q'') theta + tau_ext(q, M_ext)

with, per moving body in BODY_NAMES order and in its body frame, theta_b = (m, m c_x, m c_y,
m c_z, I_O,xx, I_O,yy, I_O,zz, I_O,xy, I_O,xz, I_O,yz) (inertia about the wrist centre O) and
finally the actuator inertia at the joint J_act: 41 parameters (PARAM_NAMES), then optionally
a viscous and a Coulomb gear friction coefficient per actuator (FRICTION_NAMES).

`regressor_point` / `regressor_rows` build Y in closed form: the kernel of
model/dynamics_kernel.py is linear in its constants, so each column is the kernel's body moment
for a unit inertia entry or a unit first moment, projected on the actuators, with the sines,
cosines and the passive Jacobian computed once per sample (analysis/identify.regressor, one
inverse dynamics per parameter, is the reference it is tested against). The base-parameter
selection (rank-revealing pivoted QR), the pseudo-inertia coordinates and the projection onto
the physical parameters are shared by the offline identification (analysis/identify.py) and the
online one (model/estimator.py, model/gate.py).
"""

import math
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from . import dynamics as dyn
from . import kinematics as kin
from .dynamics_kernel import _passive_jacobian
from .parameters import WristParameters

BODY_PARAMS = ('mass', 'mc_x', 'mc_y', 'mc_z', 'I_O_xx', 'I_O_yy', 'I_O_zz', 'I_O_xy',
               'I_O_xz', 'I_O_yz')
PARAM_NAMES = tuple(f'{b}.{p}' for b in kin.BODY_NAMES for p in BODY_PARAMS) + (
    'actuators.inertia_at_joint',)
N_PARAMS = len(PARAM_NAMES)
_SCALE_FLOOR = np.array(([1.0] + [0.02] * 3 + [2e-3] * 6) * 4 + [2e-3])
# Gear friction per actuator (the motor node's model): tau_f = f_v q' + f_c tanh(q' / v_s).
FRICTION_NAMES = ('actuator_1.viscous', 'actuator_2.viscous', 'actuator_1.coulomb',
                  'actuator_2.coulomb')
_FRICTION_FLOOR = np.array([0.05, 0.05, 0.3, 0.3])  # [N m s/rad], [N m]
COULOMB_SPEED = 0.01  # [rad/s], v_s
RANK_TOLERANCE = 1e-3  # residual column norm / largest column norm (scaled columns)


def theta_from_params(params: WristParameters) -> np.ndarray:
    """Return the 41 linear parameters (PARAM_NAMES order) of a parameter set, SI units."""
    return theta_from_model(dyn.WristModel.from_parameters(params))


def theta_from_model(model: dyn.WristModel) -> np.ndarray:
    """Return the 41 linear parameters (PARAM_NAMES order) of a WristModel, SI units."""
    out = []
    for b in range(4):
        i = model.inertia_o[b]
        out += [model.masses[b], *model.first_moment[b],
                i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    out.append(model.actuator_inertia)
    return np.array(out, dtype=float)


def body_values(theta: np.ndarray, body: int) -> Tuple[float, np.ndarray, np.ndarray]:
    """(mass [kg], com [m] (3,), inertia about the COM [kg m^2] (3, 3)) of one body of theta."""
    th = theta[10 * body:10 * body + 10]
    mass = float(th[0])
    first = th[1:4]
    ixx, iyy, izz, ixy, ixz, iyz = th[4:10]
    i_o = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    com = first / mass if mass > 0.0 else np.zeros(3)
    i_com = i_o - mass * (com @ com * np.eye(3) - np.outer(com, com))
    return mass, com, i_com


def params_from_theta(theta: np.ndarray, template: WristParameters,
                      source: str = 'identified') -> WristParameters:
    """Build WristParameters holding theta's inertial values; the rest from `template`.

    Raises ConfigError when theta is not physical (non-positive mass, COM inertia not positive
    definite or breaking the triangle inequality).
    """
    flat = template.to_flat()
    for b, body in enumerate(kin.BODY_NAMES):
        mass, com, i = body_values(theta, b)
        flat[f'{body}.mass'] = mass
        flat[f'{body}.com'] = com.tolist()
        flat[f'{body}.inertia'] = [
            float(x) for x in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])]
    flat['actuators.inertia_at_joint'] = float(theta[-1])
    return WristParameters.from_flat(flat, source=source)


def physical_violation(theta: np.ndarray) -> float:
    """Measure how far theta is from a physical set (0 when physical).

    The result is the sum of the violations of positive mass, positive definite COM inertia
    with the triangle inequality, J_act >= 0.
    """
    total = max(0.0, -theta[-1])
    for b in range(4):
        mass, _, i_com = body_values(theta, b)
        if mass <= 0.0:
            total += 1.0 - mass
            continue
        eig = np.linalg.eigvalsh(0.5 * (i_com + i_com.T))
        total += float(np.sum(np.maximum(0.0, -eig))) + (1e-300 if eig[0] <= 0.0 else 0.0)
        total += max(0.0, eig[2] - eig[0] - eig[1])
    return total


def friction_regressor(qd: np.ndarray) -> np.ndarray:
    """(N, 2, 4) torques [N m] per unit of FRICTION_NAMES at actuator rates qd (N, >= 2)."""
    y = np.zeros((qd.shape[0], 2, 4))
    for a in range(2):
        y[:, a, a] = qd[:, a]
        y[:, a, 2 + a] = np.tanh(qd[:, a] / COULOMB_SPEED)
    return y


def base_parameters(y: np.ndarray, scale: np.ndarray,
                    tolerance: float = RANK_TOLERANCE) -> Dict[str, Any]:
    """Rank-revealing pivoted QR (greedy Gram-Schmidt) of the column-scaled regressor.

    y: (M, 41) stacked rows; scale: (41,) parameter magnitudes. Returns {base: indices of the
    independent columns (in selection order), dependent: the others, combination: (len(base),
    len(dependent)) B with Y_dep = Y_base B (unscaled), rank, singular: relative singular
    values of the scaled regressor}.
    """
    ys = y * scale[None, :]
    norms = np.linalg.norm(ys, axis=0)
    top = float(norms.max()) if norms.size else 0.0
    residual = ys.copy()
    base: List[int] = []
    while True:
        rn = np.linalg.norm(residual, axis=0)
        rn[base] = 0.0
        k = int(np.argmax(rn))
        if top == 0.0 or rn[k] <= tolerance * top:
            break
        base.append(k)
        u = residual[:, k] / rn[k]
        residual -= np.outer(u, u @ residual)
    dependent = [k for k in range(y.shape[1]) if k not in base]
    comb = np.zeros((len(base), len(dependent)))
    if base and dependent:
        comb = np.linalg.lstsq(y[:, base], y[:, dependent], rcond=None)[0]
    sv = np.linalg.svd(ys, compute_uv=False)
    return {'base': base, 'dependent': dependent, 'combination': comb, 'rank': len(base),
            'singular': (sv / sv[0]).tolist() if sv.size and sv[0] > 0 else []}


PSEUDO_LENGTH = 0.05  # [m]: length scale making the pseudo-inertia entries commensurate
# [kg]: smallest eigenvalue of a scaled pseudo-inertia: keeps every body a solid (principal
# moments >= 2 FLOOR L^2 = 5e-5 kg m^2 and as much slack in the triangle inequality).
PSEUDO_FLOOR = 0.01


def _pseudo_blocks(theta: np.ndarray) -> List[np.ndarray]:
    # Scaled pseudo-inertia per body, J' = S [[Sigma, h], [h^T, m]] S, S = diag(1/L, 1/L,
    # 1/L, 1), Sigma = tr(I_O) / 2 - I_O: positive semi-definite iff the body is physical
    # (positive mass, COM inertia positive semi-definite with the triangle inequality).
    out = []
    s = np.array([1.0 / PSEUDO_LENGTH] * 3 + [1.0])
    for b in range(4):
        th = theta[10 * b:10 * b + 10]
        ixx, iyy, izz, ixy, ixz, iyz = th[4:10]
        i_o = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        j = np.zeros((4, 4))
        j[:3, :3] = 0.5 * np.trace(i_o) * np.eye(3) - i_o
        j[:3, 3] = j[3, :3] = th[1:4]
        j[3, 3] = th[0]
        out.append(s[:, None] * j * s[None, :])
    return out


_TRI = [(0, 0), (1, 1), (2, 2), (3, 3), (0, 1), (0, 2), (1, 2), (0, 3), (1, 3), (2, 3)]


def to_pseudo(theta: np.ndarray) -> np.ndarray:
    """Map theta to coordinates x whose Euclidean norm is a scaled pseudo-inertia norm.

    The first coordinates are the scaled pseudo-inertias, whose Frobenius norm the Euclidean
    norm becomes (off-diagonal entries weighted sqrt 2), then J_act / L^2 [kg], then any
    friction coefficients (theta[41:]) divided by their typical size.
    """
    x = []
    for j in _pseudo_blocks(theta):
        x += [j[a, b] * (1.0 if a == b else math.sqrt(2.0)) for a, b in _TRI]
    x.append(theta[N_PARAMS - 1] / PSEUDO_LENGTH ** 2)
    x += list(theta[N_PARAMS:] / _FRICTION_FLOOR[:theta.size - N_PARAMS])
    return np.array(x)


def _pseudo_matrix(n: int = N_PARAMS) -> np.ndarray:
    return np.stack([to_pseudo(e) for e in np.eye(n)], axis=1)


def from_pseudo(x: np.ndarray) -> np.ndarray:
    """Inverse of to_pseudo."""
    return np.linalg.solve(_pseudo_matrix(x.size), x)


_ROWS = np.array([r for r, _ in _TRI])
_COLS = np.array([c for _, c in _TRI])
_WEIGHT = np.array([1.0 if r == c else math.sqrt(2.0) for r, c in _TRI])


def _project_cone(x: np.ndarray) -> np.ndarray:
    # Nearest point with every scaled pseudo-inertia >= PSEUDO_FLOOR (eigenvalue clipping),
    # the four bodies' 4 x 4 blocks at once.
    out = x.copy()
    vals = x[:40].reshape(4, 10) / _WEIGHT
    j = np.zeros((4, 4, 4))
    j[:, _ROWS, _COLS] = vals
    j[:, _COLS, _ROWS] = vals
    w, v = np.linalg.eigh(j)
    j = np.einsum('bik,bk,bjk->bij', v, np.maximum(w, PSEUDO_FLOOR), v)
    out[:40] = (j[:, _ROWS, _COLS] * _WEIGHT).reshape(-1)
    out[40:] = np.maximum(out[40:], 0.0)  # J_act and friction coefficients >= 0
    return out


def physical_projection(theta_ls: np.ndarray, null: np.ndarray, theta_prior: np.ndarray,
                        iterations: int = 20000, tol: float = 1e-13) -> np.ndarray:
    """Return the physical set nearest the prior among those with the same fitted torques.

    Dykstra's alternating projections, in pseudo-inertia coordinates (to_pseudo), between the
    affine set theta_ls + span(null) (every point there predicts the training torques alike)
    and the convex cone of physical parameters (scaled pseudo-inertias positive definite).
    Returns a physical theta; when the two sets do not meet (noise pushed the least-squares
    solution out of the physical region), the physical point closest to the affine set.
    """
    t = _pseudo_matrix(theta_ls.size)
    x_ls = t @ theta_ls
    if null.shape[1]:
        basis, sv, _ = np.linalg.svd(t @ null, full_matrices=False)
        basis = basis[:, sv > 1e-12 * sv.max()]
    else:
        basis = np.zeros((x_ls.size, 0))

    def project_affine(x: np.ndarray) -> np.ndarray:
        return x_ls + basis @ (basis.T @ (x - x_ls))

    x = t @ theta_prior
    p = np.zeros_like(x)
    q = np.zeros_like(x)
    for _ in range(iterations):
        y = project_affine(x + p)
        p = x + p - y
        x_new = _project_cone(y + q)
        q = y + q - x_new
        change = float(np.linalg.norm(x_new - x))
        x = x_new
        if change < tol and np.linalg.norm(x - y) < 1e-9:
            break
    y = project_affine(x)
    if np.allclose(_project_cone(y), y, rtol=0.0, atol=1e-15):
        x = y
    return np.linalg.solve(t, x)


def _null_space(y: np.ndarray, scale: np.ndarray, rank: int) -> np.ndarray:
    # Columns: a basis (in parameter units) of the directions no torque of the data sees.
    _, _, vt = np.linalg.svd(y * scale[None, :], full_matrices=False)
    if vt.shape[0] < y.shape[1]:  # fewer rows than parameters: complete the basis
        _, _, vt = np.linalg.svd(np.vstack([y * scale[None, :],
                                            np.zeros((y.shape[1], y.shape[1]))]),
                                 full_matrices=False)
    return scale[:, None] * vt[rank:].T


# --------------------------------------------------------------------------------------------
# The regressor in closed form

def _unit_moments(w, a, g):
    # Body moments M = I a + w x (I w) - h x g (body frame) for a unit value of each of the
    # nine linear constants: I_O xx, yy, zz, xy, xz, yz, then h x, y, z (columns or floats).
    wx, wy, wz = w
    ax, ay, az = a
    gx, gy, gz = g
    return (
        (ax, wz * wx, -wy * wx),
        (-wz * wy, ay, wx * wy),
        (wy * wz, -wx * wz, az),
        (ay - wz * wx, ax + wz * wy, wx * wx - wy * wy),
        (az + wy * wx, wz * wz - wx * wx, ax - wy * wz),
        (wy * wy - wz * wz, az - wx * wy, ay + wx * wz),
        (0.0 * gx, gz, -gy),
        (-gz, 0.0 * gy, gx),
        (gy, -gx, 0.0 * gz),
    )


def regressor_rows(q, qd, qdd, gravity: Sequence[float], sin=math.sin, cos=math.cos
                   ) -> Tuple[List[Any], List[Any]]:
    """Return the rows (tau1, tau2) of Y as lists of N_PARAMS entries (floats or columns).

    q [rad], qd [rad/s], qdd [rad/s^2]: the four joints (q1, q2, th3, th4), closure-consistent,
    as 4-sequences of floats (sin, cos = math.*) or of numpy columns (np.sin, np.cos); gravity
    in wrist_base [m/s^2]. The masses' columns are zero (every body rotates about O).
    """
    gx, gy, gz = (float(x) for x in gravity)
    q1, q2, q3, q4 = q
    s1, c1, s2, c2 = sin(q1), cos(q1), sin(q2), cos(q2)
    s3, c3, s4, c4 = sin(q3), cos(q3), sin(q4), cos(q4)
    jp00, jp01, jp10, jp11 = _passive_jacobian(s1, c1, s2, c2, s3, c3, s4, c4)
    w1, w2, w3, w4 = qd
    a1, a2, a3, a4 = qdd
    zero = 0.0 * a1
    g1x, g1z = c1 * gx + s1 * gz, c1 * gz - s1 * gx
    g2y, g2z = c2 * gy + s2 * gz, c2 * gz - s2 * gy
    r1, r2 = [zero] * N_PARAMS, [zero] * N_PARAMS
    # Proximal 1: tau1 = I_yy a1 + h_z g1x - h_x g1z; proximal 2: tau2 = I_xx a2 - h_y g2z
    # + h_z g2y (the kernel's single-axis bodies).
    r1[1], r1[3], r1[5] = -g1z, g1x, a1
    r2[12], r2[13], r2[14] = -g2z, g2y, a2
    # Terminal: M projected as tau1 = s3 Mz - c3 My + jp00 Mx, tau2 = jp01 Mx.
    term = _unit_moments((w3, -c3 * w1, s3 * w1),
                         (a3, s3 * w3 * w1 - c3 * a1, s3 * a1 + c3 * w3 * w1),
                         (g1x, c3 * gy + s3 * g1z, c3 * g1z - s3 * gy))
    # Distal: tau1 = -jp10 My, tau2 = c4 Mx - s4 Mz - jp11 My.
    dist = _unit_moments((c4 * w2, -w4, -s4 * w2),
                         (c4 * a2 - s4 * w4 * w2, -a4, -s4 * a2 - c4 * w4 * w2),
                         (c4 * gx + s4 * g2z, g2y, c4 * g2z - s4 * gx))
    # Unit constants in kernel order (inertia xx..yz, then h) -> theta indices.
    order = (4, 5, 6, 7, 8, 9, 1, 2, 3)
    for k, (mx, my, mz) in zip(order, term):
        r1[20 + k] = s3 * mz - c3 * my + jp00 * mx
        r2[20 + k] = jp01 * mx
    for k, (mx, my, mz) in zip(order, dist):
        r1[30 + k] = -jp10 * my
        r2[30 + k] = c4 * mx - s4 * mz - jp11 * my
    r1[40], r2[40] = a1, a2
    return r1, r2


def regressor_point(q: Sequence[float], qd: Sequence[float], qdd: Sequence[float],
                    gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> np.ndarray:
    """Return Y (2, 41) of one sample [N m per parameter unit], the four joints as floats."""
    r1, r2 = regressor_rows(q, qd, qdd, gravity)
    return np.array((r1, r2), dtype=float)


def regressor_fast(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                   gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> np.ndarray:
    """Return Y (N, 2, 41) of N samples (joints (N, 4)): the closed form on numpy columns."""
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    n = q.shape[0]
    r1, r2 = regressor_rows(q.T, qd.T, qdd.T, gravity, np.sin, np.cos)
    y = np.empty((n, 2, N_PARAMS))
    for k in range(N_PARAMS):
        y[:, 0, k] = r1[k]
        y[:, 1, k] = r2[k]
    return y


def full_regressor(y: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Append the gear friction columns to Y (N, 2, 41): (N, 2, 45), qd the actuator rates."""
    return np.concatenate([y, friction_regressor(np.atleast_2d(qd))], axis=2)


def null_directions(n_params: int, base: Sequence[int], combination: np.ndarray) -> np.ndarray:
    """Return columns spanning the parameter directions no torque sees (Y_dep = Y_base B).

    For each dependent parameter j: its unit vector minus sum_i B[i, j] times base i's, so that
    Y theta is unchanged along each (parameter units).
    """
    base = list(base)
    dependent = [k for k in range(n_params) if k not in base]
    out = np.zeros((n_params, len(dependent)))
    for j, d in enumerate(dependent):
        out[d, j] = 1.0
        out[base, j] = -combination[:, j]
    return out


def smallest_pseudo_eigenvalue(theta: np.ndarray) -> float:
    """Return the least eigenvalue [kg] of the bodies' scaled pseudo-inertias (PSEUDO_LENGTH).

    Positive iff every body is physical (positive mass, COM inertia positive definite with the
    triangle inequality); the offline projection keeps it at least PSEUDO_FLOOR.
    """
    return min(float(np.linalg.eigvalsh(j)[0]) for j in _pseudo_blocks(theta))
