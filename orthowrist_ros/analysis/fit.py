"""Small numpy optimisers, and the fit of the inertial parameters to the paper's torques.

scipy is not a dependency; `nelder_mead` (derivative-free simplex) and `levenberg_marquardt`
(damped Gauss-Newton with forward-difference Jacobians) cover the few small problems here.
"""

from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np


def nelder_mead(fun: Callable[[np.ndarray], float], x0: np.ndarray, step: float = 0.1,
                max_evals: int = 10000, tol: float = 1e-10) -> np.ndarray:
    """Minimise fun from x0 with the Nelder-Mead simplex (standard coefficients).

    step: initial simplex edge along each axis (in x units); stops when the simplex's spread
    of values falls below tol or after max_evals evaluations. Returns the best point.
    """
    x0 = np.asarray(x0, dtype=float)
    n = x0.size
    if n == 0:
        return x0.copy()
    simplex = np.vstack([x0] + [x0 + step * np.eye(n)[i] for i in range(n)])
    values = np.array([fun(x) for x in simplex])
    evals = n + 1
    while evals < max_evals:
        order = np.argsort(values)
        simplex, values = simplex[order], values[order]
        if abs(values[-1] - values[0]) <= tol * (1.0 + abs(values[0])):
            break
        centroid = simplex[:-1].mean(axis=0)
        worst = simplex[-1]
        xr = centroid + (centroid - worst)
        fr = fun(xr)
        evals += 1
        if fr < values[0]:
            xe = centroid + 2.0 * (centroid - worst)
            fe = fun(xe)
            evals += 1
            simplex[-1], values[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < values[-2]:
            simplex[-1], values[-1] = xr, fr
        else:
            xc = centroid + 0.5 * ((xr if fr < values[-1] else worst) - centroid)
            fc = fun(xc)
            evals += 1
            if fc < min(fr, values[-1]):
                simplex[-1], values[-1] = xc, fc
            else:
                simplex[1:] = simplex[0] + 0.5 * (simplex[1:] - simplex[0])
                values[1:] = [fun(x) for x in simplex[1:]]
                evals += n
    return simplex[int(np.argmin(values))].copy()


def levenberg_marquardt(residuals: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
                        max_iter: int = 200, step: float = 1e-6, tol: float = 1e-12,
                        callback: Optional[Callable[[int, float], None]] = None
                        ) -> np.ndarray:
    """Minimise ||residuals(x)||^2 from x0 (forward-difference Jacobian of width `step`).

    callback(iteration, cost) is called after each accepted step. Returns the best point.
    """
    x = np.asarray(x0, dtype=float).copy()
    r = residuals(x)
    cost = float(r @ r)
    lam = 1e-3
    for it in range(max_iter):
        jac = np.empty((r.size, x.size))
        for k in range(x.size):
            dx = np.zeros_like(x)
            dx[k] = step * max(1.0, abs(x[k]))
            jac[:, k] = (residuals(x + dx) - r) / dx[k]
        g = jac.T @ r
        h = jac.T @ jac
        improved = False
        for _ in range(20):
            delta = np.linalg.solve(h + lam * np.diag(np.diag(h) + 1e-12), -g)
            xn = x + delta
            rn = residuals(xn)
            cn = float(rn @ rn)
            if cn < cost:
                improved = True
                small = cost - cn <= tol * (1.0 + cost)
                x, r, cost = xn, rn, cn
                lam = max(lam / 3.0, 1e-12)
                break
            lam *= 4.0
        if callback is not None:
            callback(it, cost)
        if not improved or small:
            break
    return x


# --------------------------------------------------------------------------------------------
# Fit of the inertial parameters to the paper's published gamma = 45 deg torque peaks

# docs/model.md, Table 2, gamma = 45 deg: (R [m], T1 [N m], T2 [N m]), no external force.
PAPER_GAMMA45 = ((0.25, 0.94, 1.73), (0.15, 1.23, 2.37), (0.10, 1.79, 3.62),
                 (0.05, 5.58, 10.38))
PREDICT_GAMMAS_DEG = (30.0, 60.0)
COM_RANGE = (0.01, 0.06)  # [m] |c| of each body (docs/model.md: offsets of 1-6 cm)
MASS_RANGE = (0.3, 3.0)  # [kg]
_PRIOR_WEIGHT = 0.02  # pull towards the prior per scaled unit (keeps the fit determinate)


def _body_x0(mass: float, com: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    # x = (log m, c [m] (3), lower Cholesky factor of S = tr(I)/2 - I (6)), I about the COM.
    s = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    chol = np.linalg.cholesky(s)
    return np.array([np.log(mass), *com, chol[0, 0], chol[1, 0], chol[1, 1], chol[2, 0],
                     chol[2, 1], chol[2, 2]])


def _body_values(x: np.ndarray):
    mass = float(np.exp(x[0]))
    com = x[1:4]
    chol = np.array([[x[4], 0.0, 0.0], [x[5], x[6], 0.0], [x[7], x[8], x[9]]])
    s = chol @ chol.T
    # I = tr(S) 1 - S: positive definite with the triangle inequality for any S > 0.
    inertia = np.trace(s) * np.eye(3) - s
    return mass, com, inertia


def _theta(x: np.ndarray, j_act: float) -> np.ndarray:
    out = []
    for b in range(4):
        mass, com, i_com = _body_values(x[10 * b:10 * b + 10])
        i_o = i_com + mass * (com @ com * np.eye(3) - np.outer(com, com))
        out += [mass, *(mass * com), i_o[0, 0], i_o[1, 1], i_o[2, 2], i_o[0, 1], i_o[0, 2],
                i_o[1, 2]]
    out.append(j_act)
    return np.array(out)


def _x_params(x: np.ndarray, template: Any, source: str) -> Any:
    from ..model.kinematics import BODY_NAMES
    from ..model.parameters import WristParameters

    flat = template.to_flat()
    for b, body in enumerate(BODY_NAMES):
        mass, com, i = _body_values(x[10 * b:10 * b + 10])
        flat[f'{body}.mass'] = mass
        flat[f'{body}.com'] = [float(c) for c in com]
        flat[f'{body}.inertia'] = [
            float(v) for v in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])]
    return WristParameters.from_flat(flat, source=source)


def _rounded(params: Any, digits: int = 6) -> Any:
    # The same set with inertial values rounded to `digits` significant digits (tidy YAML).
    from ..model.parameters import WristParameters

    flat = params.to_flat()
    for name, value in flat.items():
        if name.split('.')[-1] in ('mass', 'com', 'inertia'):
            flat[name] = (float(f'{value:.{digits}g}') if isinstance(value, float)
                          else [float(f'{v:.{digits}g}') for v in value])
    return WristParameters.from_flat(flat, source=params.source)


def _paper_regressors(gammas_deg, radii, template) -> Dict[Tuple[float, float], np.ndarray]:
    from . import identify, tables

    out = {}
    for gamma in gammas_deg:
        for radius in radii:
            _, q, qd, qdd = tables.traj_two_joint_motion(radius, np.radians(gamma), 'paper')
            out[(gamma, radius)] = identify.regressor(q, qd, qdd, template.gravity, template)
    return out


def fit_paper(prior: Any, progress: Optional[Callable[[str], None]] = None,
              restarts: int = 4, seed: int = 0) -> Dict[str, Any]:
    """Fit physical inertial parameters to the paper's gamma = 45 deg torque peaks.

    Torques by the paper's method (101 samples per revolution, numpy.gradient twice) through
    the linear regressor; the actuator inertia stays the prior's (the paper's reading of its
    Table 1). Constraints by construction: masses exp(.) > 0, COM inertias tr(S) 1 - S with
    S = L L^T (positive definite, triangle inequality); by penalty: masses in MASS_RANGE and
    |COM| in COM_RANGE. Least squares (Levenberg-Marquardt) on the relative peak errors plus a
    weak pull towards the prior; `restarts` extra starts perturbed around it (fixed seed).
    Returns {params, x, rows (the fitted rows), predictions (gamma 30 / 60 rows),
    rms_relative_error}.
    """
    radii = [r for r, _, _ in PAPER_GAMMA45]
    targets = np.array([[t1, t2] for _, t1, t2 in PAPER_GAMMA45])
    regs = _paper_regressors([45.0], radii, prior)
    ys = [regs[(45.0, r)] for r in radii]
    j_act = prior.actuators.inertia_at_joint
    x0 = np.concatenate([_body_x0(b.mass, b.com, b.inertia) for b in prior.bodies])
    scale = np.array(([0.5] + [0.02] * 3 + [0.01] * 6) * 4)

    def peaks(x: np.ndarray) -> np.ndarray:
        th = _theta(x, j_act)
        return np.array([np.abs(y @ th).max(axis=0) for y in ys])

    def residuals(x: np.ndarray) -> np.ndarray:
        rel = (peaks(x) / targets - 1.0).ravel()
        pen = []
        for b in range(4):
            xb = x[10 * b:10 * b + 10]
            mass, com, _ = _body_values(xb)
            norm = float(np.linalg.norm(com))
            pen += [10.0 * max(0.0, COM_RANGE[0] - norm) / COM_RANGE[0],
                    10.0 * max(0.0, norm - COM_RANGE[1]) / COM_RANGE[1],
                    10.0 * max(0.0, MASS_RANGE[0] - mass), 10.0 * max(0.0, mass - MASS_RANGE[1])]
        prior_pull = _PRIOR_WEIGHT * (x - x0) / scale
        return np.concatenate([rel, pen, prior_pull])

    rng = np.random.default_rng(seed)
    starts = [x0] + [x0 + scale * rng.normal(0.0, 0.5, x0.size) for _ in range(restarts)]
    best, best_cost = None, np.inf
    for k, start in enumerate(starts):
        x = levenberg_marquardt(residuals, start, max_iter=150)
        r = residuals(x)
        cost = float(r @ r)
        if progress is not None:
            rel = r[:8]
            progress(f'paper fit: start {k + 1}/{len(starts)}, RMS relative error '
                     f'{100.0 * np.sqrt(np.mean(rel ** 2)):.2f} %')
        if cost < best_cost:
            best, best_cost = x, cost
    params = _rounded(_x_params(best, prior, 'paper fit'))
    from ..model.identification import theta_from_params

    th = theta_from_params(params)
    fitted = np.array([np.abs(y @ th).max(axis=0) for y in ys])
    rows = []
    for (radius, t1, t2), got in zip(PAPER_GAMMA45, fitted):
        rows.append({'gamma_deg': 45.0, 'radius_m': radius, 'paper': [t1, t2],
                     'fit': got.tolist(),
                     'residual_pct': (100.0 * (got / np.array([t1, t2]) - 1.0)).tolist()})
    from . import tables

    predictions = []
    for row in tables.table2_rows(params, 'paper', PREDICT_GAMMAS_DEG, tables.TABLE2_RADII_M):
        predictions.append({'gamma_deg': row['gamma_deg'], 'radius_m': row['radius_m'],
                            'max_torque': row['max_torque'], 'max_power': row['max_power']})
    # Cross-check the regressor peaks against the tables' own computation.
    check = tables.table2_rows(params, 'paper', [45.0], radii)
    for row, c in zip(rows, check):
        if not np.allclose(row['fit'], c['max_torque'], rtol=1e-9, atol=1e-12):
            raise RuntimeError('paper fit: regressor and table2_rows disagree '
                               f'({row["fit"]} against {c["max_torque"]})')
    rel = np.array([r['residual_pct'] for r in rows]).ravel() / 100.0
    return {'params': params, 'x': best, 'rows': rows, 'predictions': predictions,
            'rms_relative_error': float(np.sqrt(np.mean(rel ** 2))),
            'prior': prior.source, 'actuator_inertia': j_act}


def _bodies_text(params: Any) -> List[str]:
    out = []
    for b in params.bodies:
        eig = np.linalg.eigvalsh(b.inertia)
        out.append(f'{b.name}: m {b.mass:.3f} kg, |c| {100 * np.linalg.norm(b.com):.2f} cm, '
                   f'principal moments {", ".join(f"{e:.2e}" for e in eig)} kg m^2')
    return out


def config_text(result: Dict[str, Any]) -> str:
    """Return the config/paper_fit.yaml text: header with the residuals and predictions, values."""
    from ..model.parameters import dump_parameters

    lines = [
        "Wrist parameters fitted to the paper's published gamma = 45 deg Table 2 torque peaks",
        '(docs/model.md), with the paper\'s method: 101 samples per revolution of Traj II',
        '(V = 1 m/s), rates and accelerations by numpy.gradient applied twice. Generated by',
        '`orthowrist paper-fit --out config/paper_fit.yaml` from the prior '
        f'{result["prior"]};',
        'Levenberg-Marquardt on the relative peak errors with a weak pull towards the prior.',
        f'Constraints: masses in {MASS_RANGE[0]:g}-{MASS_RANGE[1]:g} kg, |COM| in '
        f'{100 * COM_RANGE[0]:g}-{100 * COM_RANGE[1]:g} cm (penalty), COM inertias positive',
        'definite with the triangle inequality (I = tr(S) 1 - S, S = L L^T). Actuator inertia',
        f'kept at {result["actuator_inertia"]:g} kg m^2 at the joint (the paper\'s Table 1 '
        'value read at the joint).',
        'Not CAD values: eight numbers do not determine 40 inertial parameters; this is one',
        'physical set that reproduces them.',
        '',
        'Residuals (fit against paper), gamma = 45 deg:',
    ]
    for r in result['rows']:
        lines.append(f'  R = {r["radius_m"]:.2f} m: T1 {r["fit"][0]:.3f} vs {r["paper"][0]:.2f} '
                     f'({r["residual_pct"][0]:+.1f} %), T2 {r["fit"][1]:.3f} vs '
                     f'{r["paper"][1]:.2f} ({r["residual_pct"][1]:+.1f} %)')
    lines.append(f'  RMS relative error {100 * result["rms_relative_error"]:.2f} %')
    lines.append('Predicted (paper method), not fitted: max |T1|, |T2| [N m]:')
    for p in result['predictions']:
        lines.append(f'  gamma = {p["gamma_deg"]:g} deg, R = {p["radius_m"]:.2f} m: '
                     f'T1 {p["max_torque"][0]:.3f}, T2 {p["max_torque"][1]:.3f}')
    lines.append('Bodies:')
    lines += [f'  {t}' for t in _bodies_text(result['params'])]
    return dump_parameters(result['params'], '\n'.join(lines))


def summary(result: Dict[str, Any]) -> Dict[str, Any]:
    """JSON-ready summary of a paper fit."""
    return {'prior': result['prior'], 'out': result.get('out'), 'rows': result['rows'],
            'predictions': result['predictions'],
            'rms_relative_error': result['rms_relative_error'],
            'bodies': _bodies_text(result['params']),
            'parameters': result['params'].to_flat()}


def format_text(result: Dict[str, Any]) -> str:
    """Plain-text report of a paper fit (the config header without the '#')."""
    text = config_text(result)
    return '\n'.join(line[2:] if line.startswith('# ') else line.lstrip('#')
                     for line in text.splitlines() if line.startswith('#'))
