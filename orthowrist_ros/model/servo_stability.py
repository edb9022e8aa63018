"""Where the simulated drive servo is stable: its gains against the integrator and its step.

Plain Python, no ROS. The drive servo (actuators.py) on the wrist (simulator.py) is, about a
reference it follows, the linear loop

    M(q) e'' = -kp e - (kd + b) e'

(e the position error, b the gear's viscous friction), and, while the speed limiter acts, the
torque is k_s (vmax - q') instead: M q'' = -(k_s + b) q' + const, no position gain. The
servo's gains are multiples of the identity and M is symmetric positive definite, so the loop
splits into one mode per eigenvalue J of M: J e'' = -k e - d e', the state x = (e, e') with
x' = A x, A = [[0, 1], [-k / J, -d / J]].

The simulator integrates it with a fixed step h per substep. One step maps x to Phi(h) x:

- Heun (`rk2`): Phi = I + hA + (hA)^2 / 2;
- classical Runge-Kutta (`rk4`): Phi = I + hA + (hA)^2 / 2 + (hA)^3 / 6 + (hA)^4 / 24;
- semi-implicit Euler (`euler`): e' first, then e with the new e':
  Phi = [[1 - h^2 k / J, h - h^2 d / J], [-h k / J, 1 - h d / J]].

The discrete loop decays when both eigenvalues of Phi lie inside the unit circle; a pair
outside grows by that factor each step, which the torque limit turns into a chatter at the
peak torque. The margin asked here: the eigenvalues stay within the unit circle for a step
STEP_MARGIN times longer than the one taken. With kp = 0 (no position loop) one eigenvalue is
1 (the position is free), which passes. The step h is the simulator's own choice
(`simulator.substep_count`): 1 / internal_rate, shortened for the explicit RK schemes where
the damping is stiff (at most MAX_STIFF_SUBSTEPS per update), judged on the smallest
eigenvalue of M of its grid. Every eigenvalue of M(q) over the workspace cone matters (a
lighter mode is stiffer, a heavier one less damped), so the loop is checked on a geometric
grid between the smallest and the largest; the friction's Coulomb slope near rest, which the
simulator also sub-steps for, is not a gain of the servo and is left out.
"""

import math
from typing import NamedTuple, Optional, Sequence, Tuple

from .command_envelope import cone_grid
from .simulator import METHODS, substep_count
from ..errors import InputError
from ..interface import INCONSISTENT, Refusal

STEP_MARGIN = 1.25  # the loop must stay stable with a step this many times longer
INERTIA_SAMPLES = 9  # eigenvalues of M checked between the smallest and the largest
METHOD_NAMES = {'euler': 'semi-implicit Euler', 'rk2': 'Heun', 'rk4': 'RK4'}
_TOLERANCE = 1e-9  # a radius of 1 within rounding passes (the free position at kp = 0)

Matrix = Tuple[Tuple[float, float], Tuple[float, float]]


def step_map(method: str, stiffness: float, damping: float, inertia: float,
             h: float) -> Matrix:
    """One-step map Phi of J e'' = -k e - d e' integrated by `method` with step h [s].

    stiffness k [N m/rad], damping d [N m s/rad], inertia J [kg m^2]; state (e, e').
    """
    if method not in METHODS:
        raise InputError(f'integration method must be one of {METHODS}, got {method!r}')
    a, b = -stiffness / inertia, -damping / inertia  # A = [[0, 1], [a, b]]
    if method == 'euler':
        return ((1.0 + h * h * a, h + h * h * b), (h * a, 1.0 + h * b))
    # hA and its powers, 2 x 2 by hand.
    m = ((0.0, h), (h * a, h * b))
    terms = 2 if method == 'rk2' else 4
    out = [[1.0, 0.0], [0.0, 1.0]]
    power = ((1.0, 0.0), (0.0, 1.0))
    factorial = 1.0
    for k in range(1, terms + 1):
        power = _product(power, m)
        factorial *= k
        for i in range(2):
            for j in range(2):
                out[i][j] += power[i][j] / factorial
    return ((out[0][0], out[0][1]), (out[1][0], out[1][1]))


def _product(p: Matrix, q: Matrix) -> Matrix:
    return ((p[0][0] * q[0][0] + p[0][1] * q[1][0], p[0][0] * q[0][1] + p[0][1] * q[1][1]),
            (p[1][0] * q[0][0] + p[1][1] * q[1][0], p[1][0] * q[0][1] + p[1][1] * q[1][1]))


def spectral_radius(m: Matrix) -> float:
    """Largest |eigenvalue| of a real 2 x 2 matrix (closed form)."""
    trace = m[0][0] + m[1][1]
    det = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    disc = 0.25 * trace * trace - det
    if disc >= 0.0:
        root = math.sqrt(disc)
        return max(abs(0.5 * trace + root), abs(0.5 * trace - root))
    return math.sqrt(det)  # a complex pair: |lambda|^2 = det


class ServoPlant(NamedTuple):
    """What the servo's stability depends on besides its gains.

    inertia: smallest and largest eigenvalue of M(q) over the cone [kg m^2]; step_inertia:
    the simulator's own smallest (it sizes the substeps); viscous: gear friction
    [N m s/rad]; internal_rate [Hz]; method: 'rk2', 'rk4' or 'euler'.
    """

    inertia: Tuple[float, float]
    step_inertia: float
    viscous: float
    internal_rate: float
    method: str


class Instability(NamedTuple):
    """The worst mode of an unstable loop: where the step map leaves the unit circle."""

    regime: str  # 'following' or 'speed limited'
    inertia: float  # [kg m^2]
    step: float  # the substep [s]
    radius: float  # spectral radius of the step map at STEP_MARGIN x the step


def _inertias(low: float, high: float) -> Sequence[float]:
    if not high > low:
        return (low,)
    ratio = high / low
    n = INERTIA_SAMPLES
    return tuple(low * ratio ** (i / (n - 1)) for i in range(n))


FOLLOWING, SPEED_LIMITED = 'following', 'speed limited'


def _regime(plant: ServoPlant, regime: str, stiffness: float, damping: float,
            step_damping: float) -> Optional[Instability]:
    # The worst mode of one linear regime over the inertias, or None when all are stable.
    span = 1.0 / plant.internal_rate  # one base substep: the longest the rule gives
    n = substep_count(span, plant.internal_rate, step_damping, plant.step_inertia,
                      plant.method)
    h = span / n
    worst = None
    for inertia in _inertias(*plant.inertia):
        radius = spectral_radius(step_map(plant.method, stiffness, damping, inertia,
                                          STEP_MARGIN * h))
        if not radius <= 1.0 + _TOLERANCE and (worst is None or radius > worst.radius):
            worst = Instability(regime, inertia, h, radius)
    return worst


def _following(plant: ServoPlant, kp: float, kd: float) -> Optional[Instability]:
    return _regime(plant, FOLLOWING, kp, kd + plant.viscous, kd + plant.viscous)


def _limited(plant: ServoPlant, kd: float, gain: float) -> Optional[Instability]:
    return _regime(plant, SPEED_LIMITED, 0.0, gain + plant.viscous, kd + plant.viscous + gain)


def instability(plant: ServoPlant, kp: float, kd: float,
                speed_limit_gain: float) -> Optional[Instability]:
    """Return the worst unstable mode of the servo loop with these gains, or None if stable.

    Two regimes: following (kp, kd + viscous; substeps for kd + viscous) and speed limited
    (no position gain, speed_limit_gain + viscous; substeps for kd + viscous + the limiter's
    gain, as the simulator takes them near max speed).
    """
    found = [x for x in (_following(plant, kp, kd), _limited(plant, kd, speed_limit_gain))
             if x is not None]
    return max(found, key=lambda x: x.radius) if found else None


def _largest(stable, upper: float) -> float:
    # The largest x in [0, upper] with stable(x) (bisection in log), 0 when stable(0) fails.
    if stable(upper):
        return upper
    if not stable(0.0):
        return 0.0
    high, x = upper, upper
    while x > 1e-12 * upper and not stable(x):
        high, x = x, x / 10.0
    if not stable(x):
        return 0.0
    low = x
    for _ in range(100):
        mid = math.sqrt(low * high)
        if stable(mid):
            low = mid
        else:
            high = mid
        if high - low <= 1e-6 * high:
            break
    return low


def max_stable_kp(plant: ServoPlant, kd: float, upper: float = 1.0e6) -> float:
    """Largest kp [N m/rad] in [0, upper] whose following loop is stable with kd (0: none)."""
    return _largest(lambda kp: _following(plant, kp, kd) is None, upper)


def max_stable_kd(plant: ServoPlant, upper: float = 1.0e5) -> float:
    """Largest kd [N m s/rad] in [0, upper] stable without a position gain."""
    return _largest(lambda kd: _following(plant, 0.0, kd) is None, upper)


def max_stable_limit_gain(plant: ServoPlant, kd: float, upper: float = 1.0e4) -> float:
    """Largest speed_limit_gain [N m s/rad] in [0, upper] stable with kd (0: none)."""
    return _largest(lambda gain: _limited(plant, kd, gain) is None, upper)


def servo_reason(plant: ServoPlant, kp: float, kd: float, speed_limit_gain: float,
                 depends: str = '') -> Optional[Refusal]:
    """Why the servo gains are unstable on this plant and step, naming the bound, or None.

    depends: what the inertia comes from, for the message (e.g. the parameters' names).
    """
    worst = instability(plant, kp, kd, speed_limit_gain)
    if worst is None:
        return None
    step = (f'the {method_text(plant.method)} step {worst.step * 1e3:.4g} ms (internal_rate '
            f'{plant.internal_rate:g} Hz)')
    on = (f'the inertia {worst.inertia:.4g} kg m^2 (M(q) over the cone: '
          f'{plant.inertia[0]:.4g} - {plant.inertia[1]:.4g} kg m^2{depends})')
    where = (f'the step map has an eigenvalue of modulus {worst.radius:.4g} > 1 with a '
             f'{(STEP_MARGIN - 1.0) * 100:g} % longer step')
    if worst.regime == SPEED_LIMITED:
        bound = max_stable_limit_gain(plant, kd)
        return Refusal(
            f'speed_limit_gain {speed_limit_gain:g} N m s/rad (+ friction.viscous '
            f'{plant.viscous:g}) is unstable while the speed limiter acts, for {step} on '
            f'{on}: {where}; at this kd, step and inertia speed_limit_gain at most '
            f'{bound:.4g} N m s/rad (or raise internal_rate)', INCONSISTENT)
    kp_max = max_stable_kp(plant, kd)
    if kp_max <= 0.0:
        return Refusal(
            f'kd {kd:g} N m s/rad (+ friction.viscous {plant.viscous:g}) is unstable for '
            f'{step} on {on}: {where}; at this step and inertia kd at most '
            f'{max_stable_kd(plant):.4g} N m s/rad (or raise internal_rate)', INCONSISTENT)
    return Refusal(
        f'kp {kp:g} N m/rad with kd {kd:g} N m s/rad is unstable for {step} on {on}: '
        f'{where}; at this kd, step and inertia kp at most {kp_max:.4g} N m/rad (or raise '
        'internal_rate)', INCONSISTENT)


def method_text(method: str) -> str:
    """Return the integrator's name with its parameter value, e.g. 'Heun (rk2)'."""
    return f'{METHOD_NAMES[method]} ({method})'


def inertia_range(point, max_tilt: float) -> Tuple[float, float]:
    """Smallest and largest eigenvalue of M(q) [kg m^2] over a grid of the cone.

    point: a dynamics_kernel.PointDynamics.
    """
    low, high = math.inf, 0.0
    for q in cone_grid(max_tilt):
        m11, m12, m22 = point.mass_matrix(q)
        mean, half = 0.5 * (m11 + m22), math.hypot(0.5 * (m11 - m22), m12)
        low, high = min(low, mean - half), max(high, mean + half)
    return low, high
