"""The safety gate between an online estimate and the feed-forward (no ROS).

An estimate of the base parameters (model/estimator.py) becomes a parameter set the
feed-forward may use only when every rule holds, checked in this order (the first that fails
is the reason):

1. **excited**: the estimator trusts it (the excitation's condition number within bound);
2. **finite**: every value and its uncertainty finite;
3. **held out**: at least `min_holdout` torque rows of recent data it was not fitted on, on
   which the rules below judge it;
4. **beyond the floor** (`floor_reason`): the set in force is kept when the estimate changes
   the torques it predicts on the held-out states, Y (beta_estimate - beta_in_force) (no
   measurement noise in it), by less than `floor_relative` of the held-out torque RMS plus
   `floor_absolute` RMS (both zero: the rule is off): each replacement costs every model node
   a rebuild, and a change that small is beneath what the tracking resolves;
5. **physically consistent**: some physical full set has these base values. The base values
   with the dependent parameters of the set in force are projected (the offline
   identification's Dykstra projection in pseudo-inertia coordinates, model/identification.py)
   within the null space, which changes no torque, onto the physical sets (every scaled
   pseudo-inertia at least PSEUDO_FLOOR); the result must predict the held-out torques as
   the estimate does, within `consistency` of their RMS (noise may put an estimate just
   outside the physical sets; a set no physical one is near is refused). The result then
   passes the shared parameter validators (model/parameters.py: masses, positive definite
   inertias with the triangle inequality, the inertia floor), its friction is non-negative,
   and the mass matrix is positive definite with margin over the whole cone (its least
   eigenvalue on the cone grid at least `min_inertia`);
6. **bounded step**: no base parameter moves by more than `max_step` times its magnitude
   (its value in force, at least the typical magnitude of the parameter it is selected by)
   from the set in force;
7. **better**: on the held-out data its torque prediction's RMS error is at most
   (1 - `margin`) times that of the set in force, and significantly so: the mean of the
   per-row reductions of the squared error at least `significance` standard errors (a
   paired test, so that noise on the efforts does not pass for an improvement). Or, when
   the set in force is itself an estimate of the same plant (its precision given), a
   **refinement**: its held-out RMS error no larger than that of the set in force, and its
   predicted torques more certain by `refinement` (`prediction_spread`, the RMS over the
   held-out states of their standard deviation, at most 1 - `refinement` times the set in
   force's). Once the set in force errs by less than the effort noise, no held-out set a
   few seconds long can find a better estimate significantly better; an estimate of more
   data is better in expectation, and the held-out data still refuse one that is worse.

Every decision, accepted or refused, carries the numbers it was judged on.
"""

import math
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import numpy as np

from . import identification as idf
from .command_envelope import smallest_inertia
from .dynamics import WristModel
from .dynamics_kernel import PointDynamics
from .estimator import BaseParameters, Estimate
from .parameters import ConfigError, MIN_JOINT_INERTIA, WristParameters

Friction4 = Tuple[float, float, float, float]  # FRICTION_NAMES order


@dataclass(frozen=True)
class GateLimits:
    """The gate's bounds (module doc): fractions [-], inertia [kg m^2], rows."""

    margin: float = 0.02
    significance: float = 3.0
    floor_relative: float = 0.001
    floor_absolute: float = 2e-4  # [N m]
    max_step: float = 2.0
    min_inertia: float = 2.0 * MIN_JOINT_INERTIA
    consistency: float = 0.05
    min_holdout: int = 100
    iterations: int = 300
    refinement: float = 0.2


@dataclass(frozen=True)
class Decision:
    """What the gate decided about one estimate, and the numbers it judged.

    accepted: whether `params` and `friction` may replace the set in force; rule: the first
    rule that failed ('' when accepted), reason: why, in words; theta: the full physical set
    (45,) judged (None when the rule failed before it existed); precision: the estimate's
    (Estimate.precision) when accepted, what the set's refinements are judged against.
    """

    accepted: bool
    rule: str
    reason: str
    params: Optional[WristParameters] = None
    friction: Optional[Friction4] = None
    theta: Optional[np.ndarray] = None
    numbers: Dict[str, float] = field(default_factory=dict)
    precision: Optional[np.ndarray] = None


def _enough_mass(theta: np.ndarray) -> np.ndarray:
    """Raise each body's mass to what its first moment and inertia about O need.

    The masses enter no torque (every body rotates about O): raising one is a move in the
    null space. A body's scaled pseudo-inertia [[S, h / L], [h^T / L, m]] (S = (tr(I_O) / 2 -
    I_O) / L^2) has its least eigenvalue at least PSEUDO_FLOOR when S - FLOOR 1 is positive
    definite and m >= FLOOR + (h / L)^T (S - FLOOR 1)^-1 (h / L) (the Schur complement).
    """
    out = np.array(theta, dtype=float)
    floor, length = idf.PSEUDO_FLOOR, idf.PSEUDO_LENGTH
    for b in range(4):
        th = out[10 * b:10 * b + 10]
        ixx, iyy, izz, ixy, ixz, iyz = th[4:10]
        i_o = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        sigma = (0.5 * np.trace(i_o) * np.eye(3) - i_o) / length ** 2 - floor * np.eye(3)
        if not np.linalg.eigvalsh(sigma)[0] > 0.0:
            continue  # no mass makes this body physical: the projection decides
        h = th[1:4] / length
        need = floor + float(h @ np.linalg.solve(sigma, h))
        out[10 * b] = max(th[0], need * (1.0 + 1e-6) + 1e-12)
    return out


def floor_reason(change_rms: float, torque_rms: float,
                 limits: GateLimits = GateLimits()) -> Optional[str]:
    """Return why the set in force is kept (the estimate changes it within the floor), or None.

    change_rms: the RMS [N m] over the held-out rows of the difference of the torques the
    estimate and the set in force predict (Y (beta_estimate - beta_in_force): no measurement
    noise in it); torque_rms: the held-out torques' RMS [N m]. A change under floor_relative
    x torque_rms + floor_absolute is not worth a replacement.
    """
    values = (change_rms, torque_rms)
    if not all(math.isfinite(x) and x >= 0.0 for x in values):
        return None  # nothing to judge by: the other rules decide
    floor = limits.floor_relative * torque_rms + limits.floor_absolute
    if not change_rms < floor:  # (a floor of zero: the rule is off)
        return None
    return (f'the parameters in force predict the held-out torques within the floor: the '
            f'estimate changes them by {change_rms:.3g} N m RMS, at most '
            f'{100 * limits.floor_relative:g} % of the torque RMS {torque_rms:.4g} N m + '
            f'{limits.floor_absolute:g} N m = {floor:.3g} N m')


def prediction_spread(y: np.ndarray, precision: np.ndarray) -> float:
    """Return the RMS [N m] over rows y (N, n) of the predicted torques' standard deviation.

    precision (n, n): the inverse of the base values' covariance (Estimate.precision). NaN
    when it is not finite or not invertible (no spread to compare).
    """
    try:
        with np.errstate(all='ignore'):
            cov = np.linalg.inv(np.asarray(precision, dtype=float))
            value = float(np.mean(np.einsum('ij,jk,ik->i', y, cov, y)))
    except (np.linalg.LinAlgError, ValueError):
        return math.nan
    return math.sqrt(value) if math.isfinite(value) and value >= 0.0 else math.nan


def _refuse(rule: str, reason: str, numbers: Dict[str, float],
            theta: Optional[np.ndarray] = None) -> Decision:
    return Decision(False, rule, reason, theta=theta, numbers=numbers)


def judge(estimate: Estimate, base: BaseParameters, in_force: np.ndarray,
          template: WristParameters, y_hold: np.ndarray, tau_hold: np.ndarray,
          limits: GateLimits = GateLimits(),
          in_force_precision: Optional[np.ndarray] = None) -> Decision:
    """Judge an estimate against the full set in force (45,) on held-out data.

    y_hold (N, m, len(base)) base regressor rows and tau_hold (N, m) [N m] torques of recent
    samples the estimate was not fitted on; template: the parameters in force (the
    non-inertial values and max_tilt the cone check uses); in_force_precision: the
    precision (Estimate.precision) of the estimate the set in force was made of, None when
    it is no estimate of this plant (configured, set by another, or before a plant change):
    then only rule 7's significance test replaces it.
    """
    numbers: Dict[str, float] = {'condition': float(estimate.condition),
                                 'samples': float(estimate.samples)}
    if not estimate.excited:
        return _refuse('excitation', estimate.reason, numbers)
    beta = np.asarray(estimate.values, dtype=float)
    if not (np.isfinite(beta).all() and np.isfinite(estimate.std).all()):
        return _refuse('finite', 'the estimate is not finite', numbers)
    scale_b = base.scale[list(base.base)]
    y = np.asarray(y_hold, dtype=float).reshape(-1, base.size)
    tau = np.asarray(tau_hold, dtype=float).reshape(-1)
    keep = np.isfinite(tau) & np.isfinite(y).all(axis=1)
    y, tau = y[keep], tau[keep]
    numbers['holdout_rows'] = float(tau.size)
    if tau.size < limits.min_holdout:
        return _refuse('holdout', f'only {tau.size} held-out torque rows (at least '
                       f'{limits.min_holdout})', numbers)
    # 4. Beyond the floor: the set in force against the raw estimate (cheap, before the
    # projection).
    rms = math.sqrt(float(np.mean(tau ** 2)))
    e_old = (tau - y @ base.beta(in_force)) ** 2
    in_force_rms = math.sqrt(float(np.mean(e_old)))
    estimate_rms = math.sqrt(float(np.mean((tau - y @ beta) ** 2)))
    numbers.update(in_force_rms=in_force_rms, estimate_rms=estimate_rms, torque_rms=rms)
    change = math.sqrt(float(np.mean((y @ (beta - base.beta(in_force))) ** 2)))
    numbers['predicted_change'] = change
    why = floor_reason(change, rms, limits)
    if why is not None:
        return _refuse('floor', why, numbers)
    # 5. Physically consistent.
    try:
        with np.errstate(all='ignore'):  # values far off: judged by what comes out
            naive = _enough_mass(base.full(beta, in_force))
            if idf.smallest_pseudo_eigenvalue(naive) >= idf.PSEUDO_FLOOR \
                    and naive[idf.N_PARAMS - 1:].min() >= 0.0:
                theta = naive  # physical with the dependent parameters in force
            else:
                theta = idf.physical_projection(naive, base.null(), in_force,
                                                iterations=limits.iterations)
            shift = math.sqrt(float(np.mean((y @ (base.beta(theta) - beta)) ** 2))) \
                / max(rms, 1e-12)
            pseudo_min = idf.smallest_pseudo_eigenvalue(theta)
    except (np.linalg.LinAlgError, ArithmeticError, ValueError) as exc:
        # Values no physical set is near (the projection's eigen-decompositions do not
        # converge on them): no set to judge.
        return _refuse('physical', f'not physically consistent: the projection onto the '
                       f'physical sets failed ({type(exc).__name__}: {exc})', numbers)
    numbers['physical_shift'] = shift
    numbers['pseudo_min'] = pseudo_min
    if not (np.isfinite(theta).all() and shift <= limits.consistency):
        return _refuse('physical', f'not physically consistent: the nearest physical set '
                       f'predicts the held-out torques {100 * shift:.3g} % (RMS) away from the '
                       f'estimate (at most {100 * limits.consistency:g} %)', numbers, theta)
    try:
        params = idf.params_from_theta(theta[:idf.N_PARAMS], template, source='identified')
    except ConfigError as exc:
        return _refuse('physical', f'not physically consistent: {exc}', numbers, theta)
    friction = tuple(float(x) for x in theta[idf.N_PARAMS:])
    if not all(x >= 0.0 for x in friction):
        return _refuse('physical', f'negative gear friction {friction}', numbers, theta)
    low, where = smallest_inertia(PointDynamics(WristModel.from_parameters(params)),
                                  template.max_tilt)
    numbers['min_inertia'] = float(low)
    if not low >= limits.min_inertia:
        return _refuse('mass_matrix', f"the mass matrix's least eigenvalue {low:.3g} kg m^2 "
                       f'at q = {[round(x, 3) for x in where]} rad is below '
                       f'{limits.min_inertia:g} kg m^2', numbers, theta)
    # 6. Bounded step.
    old_beta = base.beta(in_force)
    moves = np.abs(base.beta(theta) - old_beta) / np.maximum(np.abs(old_beta), scale_b)
    step = float(np.max(moves))
    numbers['step'] = step
    if not step <= limits.max_step:
        k = int(np.argmax(moves))
        return _refuse('step', f'the step from the parameters in force is {step:.3g} times '
                       f"{base.names()[k]}'s magnitude (at most {limits.max_step:g})",
                       numbers, theta)
    # 7. Better on held-out data: by `margin`, and significantly (a paired test of the
    # squared errors: noise on the efforts must not pass for an improvement).
    e_new = (tau - y @ base.beta(theta)) ** 2
    new, old = math.sqrt(float(np.mean(e_new))), math.sqrt(float(np.mean(e_old)))
    gain = e_old - e_new
    z = float(np.mean(gain)) / max(float(np.std(gain)) / math.sqrt(gain.size), 1e-300)
    numbers.update(holdout_rms=new, significance=z)
    if in_force_precision is not None and estimate.precision is not None:
        # A refinement: the set in force is an estimate of the same plant whose error is
        # within the effort noise, so no held-out test can find this one significantly
        # better; it is taken when the held-out data do not find it worse and its predicted
        # torques are more certain by `refinement` (more data, the memory not yet full).
        s_new = prediction_spread(y, estimate.precision)
        s_old = prediction_spread(y, in_force_precision)
        numbers.update(spread=s_new, in_force_spread=s_old)
        if new <= old and s_new <= (1.0 - limits.refinement) * s_old:  # (False if NaN)
            return Decision(True, '', f'a refinement: its predicted torques {s_new:.3g} N m '
                            f'(standard deviation, RMS) against {s_old:.3g} N m in force, '
                            f'held-out RMS error {new:.4g} against {old:.4g} N m', params,
                            friction, theta, numbers, estimate.precision)
    if not (new <= (1.0 - limits.margin) * old and z >= limits.significance):
        return _refuse('better', f'held-out RMS error {new:.4g} N m does not beat the '
                       f'parameters in force ({old:.4g} N m) by {100 * limits.margin:g} % '
                       f'with significance {limits.significance:g} (z = {z:.3g})', numbers,
                       theta)
    return Decision(True, '', f'held-out RMS error {new:.4g} N m against {old:.4g} N m in '
                    f'force (z = {z:.3g})', params, friction, theta, numbers,
                    estimate.precision)
