"""An excitation trajectory for identification: a finite Fourier series of the tool direction.

The horizontal components of the tool direction follow

    v_x(t) = w(t) sum_k (a_k sin(k W t) + b_k cos(k W t)),   v_y alike (c_k, d_k),
    v_z = -sqrt(1 - v_x^2 - v_y^2),

W = 2 pi / period, k = 1..K, with the window w(t) rising from 0 to 1 over `ramp` s at the start
and falling back at the end (a quintic smoothstep: w, w', w'' continuous), so the motion
starts and ends at rest at v = (0, 0, -1). The series' amplitude (sum of |coefficients| per
axis) keeps the tilt within `max_tilt`. The coefficients EXCITATION_COEFFICIENTS were chosen
by `design`: Nelder-Mead from seeded random starts on the mean variance of the torques a
least-squares fit over one period would predict, under white effort noise, on random states
of the envelope (the cone of MAX_TILT, rates within MAX_RATE, accelerations within
MAX_ACCELERATION; `prediction_variance`), each candidate scaled to the tilt bound and down
into the rate and acceleration bounds. That criterion rather than the condition number of the
column-normalised base regressor (model/estimator.py; `regressor_condition` reports it): the
condition number does not change when the motion is scaled, so it cannot prefer the larger
torques that the effort noise disturbs less, and it weighs every combination of base
parameters alike, whatever the torques' dependence on it; minimising the prediction
variance lowers the condition number too. Five harmonics of 2.5 s keep the band within 2 Hz:
ten harmonics reach a lower variance, but their jerk makes the rows' bias (finite differences
and filtering against the drive's 1 kHz commands) large enough for the gate to apply fits of
it on a plant equal to the model (docs/model.md, "The excitation").
"""

import math
from typing import Optional, Sequence, Tuple

import numpy as np

from . import identification as idf
from . import kinematics as kin
from .estimator import BaseParameters
from .parameters import default_parameters
from .tool_trajectory import Motion, ToolTrajectory
from ..errors import InputError

PERIOD = 2.5  # [s]
HARMONICS = 5
RAMP = 1.0  # [s]
MAX_TILT = math.radians(45.0)  # [rad]: the series' tilt bound (the cone is 75 deg)
MAX_RATE = 5.0  # [rad/s] per actuator, within the 8.5 rad/s of the drives
MAX_ACCELERATION = 100.0  # [rad/s^2]
# (a_1..a_K, b_1..b_K, c_1..c_K, d_1..d_K): design(seed=0, starts=4, evaluations=3000,
# harmonics=5, period=2.5) rounded to 1e-5 (module doc; test_excitation.py checks its
# condition number and prediction variance).
EXCITATION_COEFFICIENTS: Tuple[float, ...] = (
    -0.01287, 0.00002, 0.00000, 0.00000, 0.14970, -0.00712, 0.00000, -0.33012, -0.00006,
    0.00010, -0.18326, 0.00002, -0.00005, -0.00005, 0.00000, 0.00000, 0.00000, -0.00808,
    0.00000, 0.30853)


def _smoothstep(u: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    # 10 u^3 - 15 u^4 + 6 u^5 on [0, 1] and its first two derivatives in u; 0 below, 1 above.
    u = np.clip(u, 0.0, 1.0)
    return (u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


class ExcitationTrajectory(ToolTrajectory):
    """The Fourier excitation (module doc): `cycles` periods between the two ramps."""

    name = 'excitation'

    def __init__(self, coefficients: Sequence[float] = (), cycles: float = 12.0,
                 period: float = PERIOD, ramp: float = RAMP) -> None:
        """Build from 4 K coefficients (default EXCITATION_COEFFICIENTS); cycles of period s."""
        coefficients = tuple(coefficients or EXCITATION_COEFFICIENTS or _FALLBACK)
        if len(coefficients) % 4 or not coefficients:
            raise InputError(f'excitation: expected 4 K Fourier coefficients, got '
                             f'{len(coefficients)}')
        if not all(math.isfinite(x) for x in coefficients):
            raise InputError('excitation: the Fourier coefficients must be finite')
        for name, value in (('cycles', cycles), ('period', period), ('ramp', ramp)):
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f'excitation {name}: {value!r} must be positive')
        k = len(coefficients) // 4
        c = np.array(coefficients, dtype=float).reshape(4, k)
        for axis, (sin_c, cos_c) in (('x', (c[0], c[1])), ('y', (c[2], c[3]))):
            amplitude = float(np.abs(sin_c).sum() + np.abs(cos_c).sum())
            if amplitude > math.sin(MAX_TILT) / math.sqrt(2.0) + 1e-4:
                raise InputError(f'excitation: the {axis} series reaches {amplitude:.4g}, '
                                 f'beyond sin({math.degrees(MAX_TILT):g} deg) / sqrt 2')
        self.coefficients = c
        self.period, self.ramp, self.cycles = float(period), float(ramp), float(cycles)
        self.duration = 2.0 * self.ramp + self.cycles * self.period

    def _window(self, t: np.ndarray):
        w0, w1, w2 = _smoothstep(t / self.ramp)
        e0, e1, e2 = _smoothstep((self.duration - t) / self.ramp)
        r = 1.0 / self.ramp
        return (w0 * e0, r * (w1 * e0 - w0 * e1),
                r * r * (w2 * e0 - 2.0 * w1 * e1 + w0 * e2))

    def sample(self, t: np.ndarray) -> Motion:
        """Tool direction v, dv/dt, d2v/dt2 (each (N, 3)) at times t (N,) [s]."""
        t = np.clip(np.asarray(t, dtype=float).reshape(-1), 0.0, self.duration)
        a, b, c, d = self.coefficients
        om = 2.0 * math.pi / self.period * np.arange(1, a.size + 1)
        arg = np.outer(t, om)
        sn, cs = np.sin(arg), np.cos(arg)
        fx = sn @ a + cs @ b
        fxd = (cs * om) @ a - (sn * om) @ b
        fxdd = -(sn * om * om) @ a - (cs * om * om) @ b
        fy = sn @ c + cs @ d
        fyd = (cs * om) @ c - (sn * om) @ d
        fydd = -(sn * om * om) @ c - (cs * om * om) @ d
        w0, w1, w2 = self._window(t)
        x, xd, xdd = w0 * fx, w1 * fx + w0 * fxd, w2 * fx + 2.0 * w1 * fxd + w0 * fxdd
        y, yd, ydd = w0 * fy, w1 * fy + w0 * fyd, w2 * fy + 2.0 * w1 * fyd + w0 * fydd
        s = 1.0 - x * x - y * y
        sd = -2.0 * (x * xd + y * yd)
        sdd = -2.0 * (xd * xd + x * xdd + yd * yd + y * ydd)
        r = np.sqrt(s)
        z, zd, zdd = -r, -sd / (2.0 * r), -(sdd / (2.0 * r) - sd * sd / (4.0 * s * r))
        return (np.stack([x, y, z], axis=1), np.stack([xd, yd, zd], axis=1),
                np.stack([xdd, ydd, zdd], axis=1))


def regressor_condition(trajectory: ExcitationTrajectory, params=None, rate: float = 100.0,
                        base=None) -> float:
    """Return the column-normalised base regressor's condition number over the trajectory.

    Sampled at `rate` [Hz] between the ramps; the base parameters of `params` (defaults).
    """
    params = params or default_parameters()
    base = base or BaseParameters.structural(params)
    y = _rows(trajectory, params, base, rate)
    y = y / np.linalg.norm(y, axis=0)[None, :]
    s = np.linalg.svd(y, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0.0 else math.inf


def _rows(trajectory: ExcitationTrajectory, params, base, rate: float) -> np.ndarray:
    # The base regressor rows (2 N, n) between the ramps, sampled at rate [Hz].
    t = np.arange(trajectory.ramp, trajectory.duration - trajectory.ramp, 1.0 / rate)
    q, qd, qdd = kin.ik_motion(*trajectory.sample(t))
    y = base.reduce(idf.full_regressor(idf.regressor_fast(q, qd, qdd, params.gravity), qd))
    return y.reshape(-1, base.size)


def envelope_rows(params=None, base=None, samples: int = 400, seed: int = 0) -> np.ndarray:
    """Return base regressor rows (2 samples, n) of seeded random states of the envelope.

    Directions uniform in the cone of MAX_TILT, actuator rates uniform within MAX_RATE and
    accelerations within MAX_ACCELERATION: the states a task inside the excitation's own
    bounds may visit, whatever the task.
    """
    params = params or default_parameters()
    base = base or BaseParameters.structural(params)
    rng = np.random.default_rng(seed)
    cos_t = rng.uniform(math.cos(MAX_TILT), 1.0, samples)
    az = rng.uniform(-math.pi, math.pi, samples)
    sin_t = np.sqrt(1.0 - cos_t ** 2)
    v = np.stack([sin_t * np.cos(az), sin_t * np.sin(az), -cos_t], axis=1)
    qa = kin.inverse_kinematics(v)[:, :2]
    q, qd, qdd = kin.actuator_motion(qa, rng.uniform(-MAX_RATE, MAX_RATE, (samples, 2)),
                                     rng.uniform(-MAX_ACCELERATION, MAX_ACCELERATION,
                                                 (samples, 2)))
    y = base.reduce(idf.full_regressor(idf.regressor_fast(q, qd, qdd, params.gravity), qd))
    return y.reshape(-1, base.size)


def prediction_variance(trajectory: ExcitationTrajectory, params=None, rate: float = 100.0,
                        base=None, envelope: Optional[np.ndarray] = None) -> float:
    """Return the mean variance of the torques least squares predicts over the envelope [-].

    Identified from the trajectory's rows between the ramps (sampled at `rate` [Hz]) under
    white effort noise: the mean over the envelope's rows y (envelope_rows) of
    N y (Y^T Y)^-1 y^T, N the number of rows of Y, in units of the noise's variance, so
    independent of the rate and the trajectory's length. Unlike the condition number it sees
    the torques' size against the noise and weighs the directions by what the envelope's
    torques depend on.
    """
    params = params or default_parameters()
    base = base or BaseParameters.structural(params)
    envelope = envelope_rows(params, base) if envelope is None else envelope
    y = _rows(trajectory, params, base, rate)
    try:
        solved = np.linalg.solve(y.T @ y, envelope.T)
    except np.linalg.LinAlgError:
        return math.inf
    return float(y.shape[0] * np.einsum('ij,ji->', envelope, solved) / envelope.shape[0])


def _feasible(c: np.ndarray, period: float) -> ExcitationTrajectory:
    # The coefficients (4, K) scaled to the tilt bound, then down until the actuator rates
    # and accelerations (one period with its ramps, 1 kHz as the pre-flight samples) are
    # within the bounds (the accelerations are not linear in the scale: repeated).
    bound = math.sin(MAX_TILT) / math.sqrt(2.0)
    c = np.array(c, dtype=float)
    for rows in (slice(0, 2), slice(2, 4)):
        total = np.abs(c[rows]).sum()
        c[rows] *= bound / total if total > 0.0 else 0.0
    trial = ExcitationTrajectory(tuple(c.reshape(-1)), 1.0, period)
    t = np.arange(0.0, trial.duration, 0.001)
    for _ in range(8):
        _, qd, qdd = kin.ik_motion(*trial.sample(t))
        shrink = min(MAX_RATE / np.abs(qd[:, :2]).max(),
                     math.sqrt(MAX_ACCELERATION / np.abs(qdd[:, :2]).max()))
        if shrink >= 1.0:
            break
        c *= 0.999 * shrink
        trial = ExcitationTrajectory(tuple(c.reshape(-1)), 1.0, period)
    return trial


def _nelder_mead(cost, x0: np.ndarray, evaluations: int, step: float = 0.5) -> np.ndarray:
    # Nelder-Mead with the dimension-adapted coefficients (Gao and Han 2012), a fixed budget
    # of evaluations: deterministic, so design() is reproducible.
    n = x0.size
    alpha, gamma, rho, sigma = 1.0, 1.0 + 2.0 / n, 0.75 - 0.5 / n, 1.0 - 1.0 / n
    simplex = [x0] + [x0 + step * np.eye(n)[i] * max(abs(x0[i]), 0.1) for i in range(n)]
    values = [cost(x) for x in simplex]
    used = n + 1
    while used < evaluations:
        order = np.argsort(values)
        simplex = [simplex[i] for i in order]
        values = [values[i] for i in order]
        centre = np.mean(simplex[:-1], axis=0)
        xr = centre + alpha * (centre - simplex[-1])
        fr = cost(xr)
        used += 1
        if values[0] <= fr < values[-2]:
            simplex[-1], values[-1] = xr, fr
        elif fr < values[0]:
            xe = centre + gamma * (xr - centre)
            fe = cost(xe)
            used += 1
            simplex[-1], values[-1] = (xe, fe) if fe < fr else (xr, fr)
        else:
            outside = fr < values[-1]
            xc = centre + rho * ((xr if outside else simplex[-1]) - centre)
            fc = cost(xc)
            used += 1
            if fc < (fr if outside else values[-1]):
                simplex[-1], values[-1] = xc, fc
            else:
                for i in range(1, n + 1):
                    simplex[i] = simplex[0] + sigma * (simplex[i] - simplex[0])
                    values[i] = cost(simplex[i])
                used += n
    return simplex[int(np.argmin(values))]


def design(seed: int = 0, starts: int = 4, evaluations: int = 2000,
           harmonics: int = HARMONICS, period: float = PERIOD, params=None
           ) -> Tuple[Tuple[float, ...], float]:
    """Minimise the envelope's torque prediction variance over the coefficients.

    From `starts` seeded random coefficient sets (the k-th harmonic's scaled by 1 / k),
    Nelder-Mead on the log of prediction_variance, each evaluation's coefficients scaled to
    the tilt bound and down into MAX_RATE and MAX_ACCELERATION (_feasible), `evaluations`
    per start. Returns (coefficients, prediction variance) of the best.
    """
    params = params or default_parameters()
    base = BaseParameters.structural(params)
    envelope = envelope_rows(params, base)
    rng = np.random.default_rng(seed)

    def shape(x: np.ndarray) -> np.ndarray:
        return x.reshape(4, harmonics)

    def cost(x: np.ndarray) -> float:
        value = prediction_variance(_feasible(shape(x), period), params, base=base,
                                    envelope=envelope)
        return math.log(value) if value > 0.0 else math.inf

    best: Tuple[Optional[Tuple[float, ...]], float] = (None, math.inf)
    for _ in range(starts):
        x0 = (rng.standard_normal((4, harmonics)) / np.arange(1, harmonics + 1)).reshape(-1)
        x = _nelder_mead(cost, x0, evaluations)
        trial = _feasible(shape(x), period)
        value = prediction_variance(trial, params, base=base, envelope=envelope)
        if value < best[1]:
            best = (tuple(float(v) for v in trial.coefficients.reshape(-1)), value)
    return best  # type: ignore[return-value]


# Before design() has been run: one harmonic per axis in quadrature (a cone sweep).
_FALLBACK = (0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
             0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0)
