"""Small numpy optimisers, and the fit of the inertial parameters to the paper's torques.

scipy is not a dependency; `nelder_mead` (derivative-free simplex) and `levenberg_marquardt`
(damped Gauss-Newton with forward-difference Jacobians) cover the few small problems here.
"""

from typing import Callable, Optional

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
