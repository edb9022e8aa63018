"""An excitation trajectory for identification: a finite Fourier series of the tool direction.

The horizontal components of the tool direction follow

    v_x(t) = w(t) sum_k (a_k sin(k W t) + b_k cos(k W t)),   v_y alike (c_k, d_k),
    v_z = -sqrt(1 - v_x^2 - v_y^2),

W = 2 pi / period, k = 1..K, with the window w(t) rising from 0 to 1 over `ramp` s at the start
and falling back at the end (a quintic smoothstep: w, w', w'' continuous), so the motion
starts and ends at rest at v = (0, 0, -1). The series' amplitude (sum of |coefficients| per
axis) keeps the tilt within `max_tilt`. The coefficients EXCITATION_COEFFICIENTS were chosen
by `design` (a seeded random search) for a small condition number of the base-parameter
regressor (model/estimator.py) over one period, within the rate and acceleration bounds;
`regressor_condition` reports it.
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

PERIOD = 1.25  # [s]
HARMONICS = 5
RAMP = 1.0  # [s]
MAX_TILT = math.radians(45.0)  # [rad]: the series' tilt bound (the cone is 75 deg)
MAX_RATE = 5.0  # [rad/s] per actuator, within the 8.5 rad/s of the drives
MAX_ACCELERATION = 100.0  # [rad/s^2]
# (a_1..a_K, b_1..b_K, c_1..c_K, d_1..d_K): design(seed=2, candidates=100), the best of seeds
# 0 - 2, rounded to 1e-5 (module doc; test_excitation.py checks its condition number).
EXCITATION_COEFFICIENTS: Tuple[float, ...] = (
    0.04226, 0.04687, 0.01175, 0.03354, 0.06096, -0.23866, 0.00078, -0.02148, -0.01294,
    -0.03078, 0.00681, -0.01674, -0.02735, -0.00824, -0.01537, -0.30379, 0.06985, -0.01312,
    -0.03078, 0.00795)


def _smoothstep(u: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    # 10 u^3 - 15 u^4 + 6 u^5 on [0, 1] and its first two derivatives in u; 0 below, 1 above.
    u = np.clip(u, 0.0, 1.0)
    return (u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


class ExcitationTrajectory(ToolTrajectory):
    """The Fourier excitation (module doc): `cycles` periods between the two ramps."""

    name = 'excitation'

    def __init__(self, coefficients: Sequence[float] = (), cycles: float = 24.0,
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
    t = np.arange(trajectory.ramp, trajectory.duration - trajectory.ramp, 1.0 / rate)
    q, qd, qdd = kin.ik_motion(*trajectory.sample(t))
    y = base.reduce(idf.full_regressor(idf.regressor_fast(q, qd, qdd, params.gravity), qd))
    y = y.reshape(-1, base.size)
    y = y / np.linalg.norm(y, axis=0)[None, :]
    s = np.linalg.svd(y, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0.0 else math.inf


def design(seed: int = 0, candidates: int = 200, harmonics: int = HARMONICS,
           period: float = PERIOD, params=None) -> Tuple[Tuple[float, ...], float]:
    """Search seeded random coefficients for the least regressor condition number.

    Each candidate's coefficients are scaled to the tilt bound, then down until the
    actuator rates and accelerations (one period, 100 Hz) are within MAX_RATE and
    MAX_ACCELERATION. Returns (coefficients, condition number).
    """
    params = params or default_parameters()
    base = BaseParameters.structural(params)
    rng = np.random.default_rng(seed)
    best: Tuple[Optional[Tuple[float, ...]], float] = (None, math.inf)
    bound = math.sin(MAX_TILT) / math.sqrt(2.0)
    for _ in range(candidates):
        c = rng.standard_normal((4, harmonics)) / np.arange(1, harmonics + 1)
        c[0:2] *= bound / np.abs(c[0:2]).sum()
        c[2:4] *= bound / np.abs(c[2:4]).sum()
        trial = ExcitationTrajectory(tuple(c.reshape(-1)), 1.0, period)
        t = np.arange(0.0, trial.duration, 0.01)
        _, qd, qdd = kin.ik_motion(*trial.sample(t))
        shrink = min(1.0, MAX_RATE / np.abs(qd[:, :2]).max(),
                     math.sqrt(MAX_ACCELERATION / np.abs(qdd[:, :2]).max()))
        if shrink < 1.0:
            trial = ExcitationTrajectory(tuple((c * shrink).reshape(-1)), 1.0, period)
        cond = regressor_condition(trial, params, base=base)
        if cond < best[1]:
            best = (tuple(float(x) for x in trial.coefficients.reshape(-1)), cond)
    return best  # type: ignore[return-value]


# Before design() has been run: one harmonic per axis in quadrature (a cone sweep).
_FALLBACK = (0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
             0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0)
