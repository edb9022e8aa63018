"""Online estimation of the wrist's base parameters: recursive least squares (no ROS).

Why recursive least squares with exponential forgetting, in information form, and not a
Kalman filter: the parameters are constant between changes (a payload step, wear) that come
unannounced and of unknown size, so a Kalman filter's process noise would be a guess; the
forgetting factor lambda states the same thing as one memory, T = dt / (1 - lambda). The
information form holds R = sum lambda^(k-i) Y_i^T Y_i and r = sum lambda^(k-i) Y_i^T tau_i (a
rank-2 update per sample, O(n^2)); the estimate solves R theta = r only when it is asked for
(decimated). So with lambda = 1 it is exactly batch least squares on the same data (no
initial covariance biasing it, tested), the excitation's condition number is R's own (its
columns normalised), and holding still cannot wind a covariance up: R only decays, its
condition number grows, and the estimate is refused as "not exciting enough" instead of being
trusted. The uncertainty of each estimate is sigma^2 R^-1, sigma^2 the weighted residual over
the effective number of samples less the parameters, times `correlation` when the rows' noise
is not white (low-passed rows share it: they inform less than as many independent ones).
A sample held back (held out) can be added later at the weight it would have had (`add_aged`).

`BaseParameters` is the structure: which of the 45 linear parameters (41 inertial, 4 gear
friction: model/identification.py) are identifiable from the wrist's torques at all, selected
once by the offline identification's pivoted QR on a rich random set of states in the cone,
and how the others enter (Y_dep = Y_base B). The estimator works on the base parameters
beta = theta_base + B theta_dep.
"""

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from . import identification as idf
from . import kinematics as kin
from .parameters import WristParameters
from ..errors import InputError

N_FULL = idf.N_PARAMS + len(idf.FRICTION_NAMES)  # 45: inertial, then gear friction
FULL_NAMES = idf.PARAM_NAMES + idf.FRICTION_NAMES
# Largest condition number of the (column-normalised) weighted regressor an estimate is
# trusted at (the square root of its information matrix's); beyond it the data leave some
# combination of base parameters undetermined.
MAX_CONDITION = 1.0e3


@dataclass(frozen=True)
class BaseParameters:
    """The identifiable combinations of the full parameter vector (FULL_NAMES order).

    base: indices of the base parameters (the pivoted QR's order); dependent: the others;
    combination B (len(base), len(dependent)) with Y_dep = Y_base B; scale: the parameter
    magnitudes the selection was made in.
    """

    base: Tuple[int, ...]
    dependent: Tuple[int, ...]
    combination: np.ndarray
    scale: np.ndarray

    @classmethod
    def structural(cls, params: WristParameters, samples: int = 600, seed: int = 0,
                   max_tilt: Optional[float] = None) -> 'BaseParameters':
        """Select the base parameters from random states inside the cone (seeded).

        Directions uniformly in the cone of half-angle max_tilt (default the parameters'),
        actuator rates up to 8 rad/s and accelerations up to 80 rad/s^2: what no motion can
        separate stays dependent, whatever the trajectory.
        """
        rng = np.random.default_rng(seed)
        tilt = params.max_tilt if max_tilt is None else max_tilt
        cos_t = rng.uniform(math.cos(tilt), 1.0, samples)
        az = rng.uniform(-math.pi, math.pi, samples)
        sin_t = np.sqrt(1.0 - cos_t ** 2)
        v = np.stack([sin_t * np.cos(az), sin_t * np.sin(az), -cos_t], axis=1)
        qa = kin.inverse_kinematics(v)[:, :2]
        q, qd, qdd = kin.actuator_motion(qa, rng.uniform(-8.0, 8.0, (samples, 2)),
                                         rng.uniform(-80.0, 80.0, (samples, 2)))
        y = idf.full_regressor(idf.regressor_fast(q, qd, qdd, params.gravity), qd)
        scale = parameter_scale(params)
        info = idf.base_parameters(y.reshape(-1, N_FULL), scale)
        return cls(tuple(info['base']), tuple(info['dependent']),
                   np.asarray(info['combination']), scale)

    @property
    def size(self) -> int:
        """Number of base parameters."""
        return len(self.base)

    def names(self) -> Tuple[str, ...]:
        """Name each base parameter: the full parameter it is selected by."""
        return tuple(FULL_NAMES[k] for k in self.base)

    def reduce(self, y: np.ndarray) -> np.ndarray:
        """Return the base columns (..., len(base)) of a full regressor (..., 45)."""
        return y[..., list(self.base)]

    def beta(self, theta: np.ndarray) -> np.ndarray:
        """Return the base values beta = theta_base + B theta_dep of a full theta (45,)."""
        return theta[list(self.base)] + self.combination @ theta[list(self.dependent)]

    def full(self, beta: np.ndarray, prior: np.ndarray) -> np.ndarray:
        """Return a full theta (45,) of base values beta, the dependent ones from `prior`."""
        theta = np.array(prior, dtype=float)
        theta[list(self.base)] = beta - self.combination @ theta[list(self.dependent)]
        return theta

    def null(self) -> np.ndarray:
        """Return columns (45, len(dependent)) of the directions no torque sees."""
        return idf.null_directions(N_FULL, self.base, self.combination)


def parameter_scale(params: WristParameters) -> np.ndarray:
    """Return typical magnitudes (45,) of the parameters: the prior's, floored (as offline)."""
    prior = np.concatenate([idf.theta_from_params(params), np.zeros(4)])
    return np.maximum(np.abs(prior), np.concatenate([idf._SCALE_FLOOR, idf._FRICTION_FLOOR]))


def full_theta(params: WristParameters, friction: Sequence[float]) -> np.ndarray:
    """Return the parameter vector (45,) of a parameter set and gear friction (FRICTION_NAMES)."""
    return np.concatenate([idf.theta_from_params(params), np.asarray(friction, dtype=float)])


@dataclass(frozen=True)
class Estimate:
    """One estimate of the base parameters and how far to trust it.

    values, std: the estimate and its standard deviation per base parameter (NaN when not
    excited); condition: of the column-normalised information matrix (inf when singular);
    samples: the effective (forgetting-weighted) number of torque rows; residual_rms [N m];
    excited: condition <= the estimator's max_condition and more rows than parameters;
    precision: the inverse of the estimate's covariance, R / sigma^2 (None when not excited).
    """

    values: np.ndarray
    std: np.ndarray
    condition: float
    samples: float
    residual_rms: float
    excited: bool
    precision: Optional[np.ndarray] = None

    @property
    def reason(self) -> str:
        """Why the estimate is not to be trusted ('' when it is)."""
        if self.excited:
            return ''
        return (f'not exciting enough: condition number {self.condition:.3g} of the '
                f'excitation over {self.samples:.0f} torque samples')


class RecursiveLeastSquares:
    """Exponentially weighted least squares in information form (module doc).

    forgetting lambda in (0, 1]: the weight of a sample decays by lambda per added sample
    (lambda = 1: ordinary least squares). Rows whose regressor or torque is not finite are
    skipped and counted.
    """

    def __init__(self, n: int, forgetting: float = 1.0,
                 max_condition: float = MAX_CONDITION, correlation: float = 1.0) -> None:
        """Start empty for n parameters.

        correlation: how many rows the noise of one independent row spreads over (the rows'
        noise low-passed: 1 + 2 sum of its autocorrelation at the rows' lags; 1: white).
        """
        if not (0.0 < forgetting <= 1.0):
            raise InputError(f'forgetting factor must lie in (0, 1], got {forgetting}')
        if n < 1:
            raise InputError(f'the estimator needs at least one parameter, got {n}')
        self.n = n
        self.forgetting = float(forgetting)
        self.max_condition = float(max_condition)
        if not (math.isfinite(correlation) and correlation >= 1.0):
            raise InputError(f'noise correlation must be >= 1, got {correlation}')
        self.correlation = float(correlation)
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self.info = np.zeros((self.n, self.n))
        self.rhs = np.zeros(self.n)
        self.energy = 0.0  # weighted sum of tau^2
        self.weight = 0.0  # effective number of rows
        self.skipped = 0
        self.added = 0  # samples added in time (add): the forgetting's clock

    def add(self, y: np.ndarray, tau: np.ndarray) -> bool:
        """Add one sample's rows y (m, n) and torques tau (m,); False if skipped (not finite)."""
        y = np.asarray(y, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if not (np.isfinite(y).all() and np.isfinite(tau).all()):
            self.skipped += 1
            return False
        lam = self.forgetting
        if lam != 1.0:
            self.info *= lam
            self.rhs *= lam
            self.energy *= lam
            self.weight *= lam
        self.info += y.T @ y
        self.rhs += y.T @ tau
        self.energy += float(tau @ tau)
        self.weight += tau.size
        self.added += 1
        return True

    def add_aged(self, y: np.ndarray, tau: np.ndarray, weight: float) -> bool:
        """Add one earlier sample's rows (m, n) and torques (m,) at `weight` in (0, 1].

        weight: what it would weigh now had it been added in its time (lambda to the number
        of samples added since: `added` then and now); nothing decays.
        False if skipped (not finite, or a weight outside (0, 1]).
        """
        y = np.asarray(y, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if not (np.isfinite(y).all() and np.isfinite(tau).all() and 0.0 < weight <= 1.0):
            self.skipped += 1
            return False
        self.info += weight * (y.T @ y)
        self.rhs += weight * (y.T @ tau)
        self.energy += weight * float(tau @ tau)
        self.weight += weight * tau.size
        return True

    def add_batch(self, y: np.ndarray, tau: np.ndarray) -> int:
        """Add N samples y (N, m, n), tau (N, m) in order; return how many were taken."""
        taken = 0
        for k in range(y.shape[0]):
            taken += self.add(y[k], tau[k])
        return taken

    def condition(self) -> float:
        """Give the weighted regressor's condition number, columns normalised (inf: singular).

        The square root of the column-normalised information matrix's.
        """
        d = np.sqrt(np.diag(self.info))
        if not (d > 0.0).all():
            return math.inf
        s = np.linalg.eigvalsh(self.info / np.outer(d, d))
        return math.inf if s[0] <= 0.0 else math.sqrt(float(s[-1] / s[0]))

    def estimate(self) -> Estimate:
        """Solve for the parameters, with their uncertainty and the excitation's condition."""
        cond = self.condition()
        nan = np.full(self.n, math.nan)
        if not (math.isfinite(cond) and cond <= self.max_condition and self.weight > self.n):
            return Estimate(nan, nan, cond, self.weight, math.nan, False)
        d = np.sqrt(np.diag(self.info))
        scaled = self.info / np.outer(d, d)
        chol = np.linalg.cholesky(scaled)
        z = np.linalg.solve(chol, self.rhs / d)
        theta = np.linalg.solve(chol.T, z) / d
        residual = max(0.0, self.energy - float(theta @ self.rhs))
        # The variance of the estimate: sigma^2 R^-1 with sigma^2 per row, times the rows'
        # noise correlation (correlated rows inform less than as many independent ones).
        sigma2 = self.correlation * residual / max(self.weight - self.n, 1.0)
        inv = np.linalg.inv(scaled) / np.outer(d, d)
        std = np.sqrt(np.maximum(np.diag(inv), 0.0) * sigma2)
        return Estimate(theta, std, cond, self.weight, math.sqrt(residual / self.weight), True,
                        self.info / max(sigma2, 1e-300))
