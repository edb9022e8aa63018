"""Identification of the inertial parameters from recorded joint states and efforts.

The actuator torque is linear in the inertial parameters (gravity and the tool load known):

    tau(q, q', q'') = Y(q, q', q'') theta + tau_ext(q, M_ext)

with, per moving body in BODY_NAMES order and in its body frame, theta_b = (m, m c_x, m c_y,
m c_z, I_O,xx, I_O,yy, I_O,zz, I_O,xy, I_O,xz, I_O,yz) (inertia about the wrist centre O) and
finally the actuator inertia at the joint J_act: 41 parameters. Column k of Y is the model's
own inverse dynamics (dynamics.inverse_dynamics_joints) of a model whose theta is the k-th unit
vector, so Y theta reproduces the model exactly. The masses never enter (every body rotates
about O, only m c and I_O do), and the closed chain makes more combinations inseparable.

From the data: positions and velocities of joint_states, accelerations by Savitzky-Golay
differentiation of the measured velocities, efforts of the actuators. A rank-revealing pivoted
QR of the column-scaled regressor selects the base parameters; the remaining columns are
linear combinations of them (reported as the combinations the data cannot separate). The
least-squares solution is mapped back to a full set as the one closest (in parameter units
scaled by the prior's magnitudes) to the prior config; when that set is not physical (COM
inertia not positive definite or breaking the triangle inequality) it is moved inside the
data's null space, which changes no fitted torque, until it is.
"""

import math
import textwrap
from typing import Any, Callable, Dict, Optional, Sequence

import numpy as np

from . import bagdata
from ..model import dynamics as dyn
from ..model import kinematics as kin
from ..model.parameters import ConfigError, WristParameters, dump_parameters
# The parameter vector, base-parameter selection and physical checks the online identifier
# shares (model/identification.py).
from ..model.identification import (
    _FRICTION_FLOOR, _null_space, _SCALE_FLOOR, base_parameters, COULOMB_SPEED, FRICTION_NAMES,
    friction_regressor, N_PARAMS, PARAM_NAMES, params_from_theta, physical_projection,
    physical_violation, theta_from_params)
from ..errors import InputError

Progress = Optional[Callable[[str], None]]


# --------------------------------------------------------------------------------------------
# Regressor

def regressor(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
              gravity: Sequence[float] = (0.0, 0.0, -9.81),
              template: Optional[WristParameters] = None) -> np.ndarray:
    """Y (N, 2, 41): actuator torques [N m] per unit of each parameter of PARAM_NAMES.

    q [rad], qd [rad/s], qdd [rad/s^2]: all four joints (N, 4), closure-consistent; gravity in
    wrist_base [m/s^2]. Built from dynamics.inverse_dynamics_joints column by column.
    """
    from ..model.parameters import default_parameters

    template = template or default_parameters()
    g = np.asarray(gravity, dtype=float)
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    y = np.zeros((q.shape[0], 2, N_PARAMS))
    for k in range(N_PARAMS):
        if k < 40 and k % 10 == 0:
            continue  # masses never enter (bodies rotate about O): column stays zero
        theta = np.zeros(N_PARAMS)
        theta[k] = 1.0
        y[:, :, k] = dyn.inverse_dynamics_joints(_linear_model(theta, g, template), q, qd, qdd)
    return y


def _linear_model(theta: np.ndarray, gravity: np.ndarray,
                  template: WristParameters) -> dyn.WristModel:
    inertia_o, first, masses = [], [], []
    for b in range(4):
        th = theta[10 * b:10 * b + 10]
        ixx, iyy, izz, ixy, ixz, iyz = th[4:10]
        inertia_o.append([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        first.append(th[1:4])
        masses.append(th[0])
    return dyn.WristModel(template, np.array(inertia_o, dtype=float), np.array(first),
                          np.array(masses), gravity, float(theta[-1]), template.tool_length)


def external_torques(q: np.ndarray, ext_moment: Optional[np.ndarray],
                     template: WristParameters) -> np.ndarray:
    """Actuator torques (N, 2) [N m] of an external moment about O on the terminal alone."""
    q = np.atleast_2d(q)
    if ext_moment is None:
        return np.zeros((q.shape[0], 2))
    zero = np.zeros_like(q)
    model = _linear_model(np.zeros(N_PARAMS), np.zeros(3), template)
    return dyn.inverse_dynamics_joints(model, q, zero, zero, ext_moment)


# --------------------------------------------------------------------------------------------
# Data from bags

def samples_from_bag(path: str, params: WristParameters, window: int = 15,
                     order: int = 3) -> Dict[str, np.ndarray]:
    """Identification samples of one bag: {t [s], q, qd, qdd (N, 4), tau (N, 2), ext (N, 2)}.

    q, qd: measured (joint_states); qdd: Savitzky-Golay derivative of qd over `window`
    samples; tau: delivered actuator efforts; ext: torques of the recorded tool wrench (if
    any, held from the last message). Samples within half a window of a segment end or with
    a missing value are dropped. 'damage': the bag's damage lines (bagdata.BagData.damage).
    """
    data = bagdata.load_bag(path, ['joint_states', 'tool_wrench'])
    data.require('joint_states')
    js = data.joint_states
    t = data.seconds(js.stamp_ns)
    q, qd = js.position, js.velocity
    tau = js.third[:, :2]
    bad = [name for name, arr in (('position', q), ('velocity', qd), ('effort', tau))
           if np.isnan(arr).all()]
    if bad:
        raise bagdata.BagDataError(f'{path}: joint_states carry no {", ".join(bad)}')
    qdd = bagdata.savgol_derivative(qd, t, window, order)
    keep = np.isfinite(q).all(1) & np.isfinite(qd).all(1) & np.isfinite(tau).all(1) \
        & np.isfinite(qdd).all(1)
    half = window // 2
    for seg in bagdata.segments(t):
        keep[seg.start:seg.start + half] = False
        keep[max(seg.start, seg.stop - half):seg.stop] = False
    ext = None
    if data.wrench is not None and np.any(data.wrench != 0.0):
        idx = np.clip(np.searchsorted(data.wrench_ns, js.stamp_ns, side='right') - 1, 0, None)
        held = data.wrench[idx]
        held[js.stamp_ns < data.wrench_ns[0]] = 0.0
        v, _ = kin.chain_directions(q)
        ext = dyn.tool_tip_moment(v, held[:, :3], params.tool_length, held[:, 3:])
    ext_tau = external_torques(q, ext, params)
    if keep.sum() < 10:
        raise bagdata.BagDataError(f'{path}: only {int(keep.sum())} usable joint_states '
                                   'samples (need at least 10)')
    return {'t': t[keep], 'q': q[keep], 'qd': qd[keep], 'qdd': qdd[keep], 'tau': tau[keep],
            'ext': ext_tau[keep], 'damage': list(data.damage)}


def holdout_mask(t: np.ndarray, fraction: float, block: float = 0.1) -> np.ndarray:
    """Held-out samples: every round(1 / fraction)-th block of `block` [s] (interleaved)."""
    if fraction <= 0.0:
        return np.zeros(t.size, dtype=bool)
    if fraction >= 1.0:
        raise InputError(f'the held-out fraction must lie in [0, 1), got {fraction}')
    every = max(2, int(round(1.0 / fraction)))
    blocks = np.floor((t - t.min()) / block).astype(int)
    return blocks % every == every - 1


# --------------------------------------------------------------------------------------------
# Base parameters and least squares

def describe_combinations(info: Dict[str, Any], names: Sequence[str] = PARAM_NAMES,
                          threshold: float = 1e-3) -> Dict[str, Any]:
    """Human-readable base parameters and the combinations the data cannot separate.

    Returns {base: ['p + 0.5 q - ...' per base parameter], unidentifiable: [dependent
    parameters with no effect on any torque], absorbed: {dependent: 'enters as ... of base'}}.
    """
    base, dep, comb = info['base'], info['dependent'], info['combination']
    texts = []
    for i, k in enumerate(base):
        parts = [names[k]]
        for j, d in enumerate(dep):
            c = comb[i, j]
            if abs(c) > threshold:
                parts.append(f'{"+" if c > 0 else "-"} {abs(c):.6g} {names[d]}')
        texts.append(' '.join(parts))
    zero = [names[d] for j, d in enumerate(dep) if np.all(np.abs(comb[:, j]) <= threshold)]
    absorbed = {}
    for j, d in enumerate(dep):
        terms = [f'{comb[i, j]:+.6g} {names[k]}' for i, k in enumerate(base)
                 if abs(comb[i, j]) > threshold]
        if terms:
            absorbed[names[d]] = ' '.join(terms)
    return {'base': texts, 'unidentifiable': zero, 'absorbed': absorbed}


def identify_samples(samples: Sequence[Dict[str, np.ndarray]], prior: WristParameters,
                     holdout: float = 0.25, friction: bool = True,
                     progress: Progress = None) -> Dict[str, Any]:
    """Least-squares identification from prepared samples (see samples_from_bag).

    Every round(1 / holdout)-th 0.1 s block of every sample set is kept out of the fit and
    used to validate it. With `friction`, a viscous and a Coulomb coefficient per actuator
    (FRICTION_NAMES; the efforts are delivered drive torques, which also overcome the gear
    friction) are identified along. Returns a dict with the identified parameters, theta,
    friction, base-parameter information and training / held-out relative RMS errors.
    """
    names = PARAM_NAMES + (FRICTION_NAMES if friction else ())
    n_par = len(names)
    ys, taus, masks = [], [], []
    for k, s in enumerate(samples):
        y = regressor(s['q'], s['qd'], s['qdd'], prior.gravity, prior)
        if friction:
            y = np.concatenate([y, friction_regressor(s['qd'])], axis=2)
        ys.append(y)
        taus.append(s['tau'] - s['ext'])
        masks.append(holdout_mask(s['t'], holdout))
        if progress is not None:
            progress(f'identify: regressor {k + 1}/{len(samples)} ({s["t"].size} samples)')
    y_all = np.concatenate(ys)
    tau_all = np.concatenate(taus)
    held = np.concatenate(masks)
    train = ~held
    if train.sum() < 10:
        raise InputError(f'only {int(train.sum())} training samples; lower --holdout')
    prior_theta = np.concatenate([theta_from_params(prior), np.zeros(n_par - N_PARAMS)])
    scale = np.maximum(np.abs(prior_theta),
                       np.concatenate([_SCALE_FLOOR, _FRICTION_FLOOR])[:n_par])
    y_train = y_all[train].reshape(-1, n_par)
    t_train = tau_all[train].reshape(-1)
    info = base_parameters(y_train, scale)
    rank = info['rank']
    base = info['base']
    beta = np.linalg.lstsq(y_train[:, base], t_train, rcond=None)[0]
    # Closest least-squares solution to the prior in scaled units (truncated SVD).
    u, s, vt = np.linalg.svd(y_train * scale[None, :], full_matrices=False)
    rhs = u[:, :rank].T @ (t_train - y_train @ prior_theta)
    theta = prior_theta + scale * (vt[:rank].T @ (rhs / s[:rank]))
    if progress is not None:
        progress(f'identify: rank {rank} of {n_par}, mapping to a physical set')
    null = _null_space(y_train, scale, rank)
    theta_phys = physical_projection(theta, null, prior_theta)
    physical = physical_violation(theta_phys) == 0.0
    try:
        params = params_from_theta(theta_phys[:N_PARAMS], prior, source='identified')
    except ConfigError as exc:
        raise InputError(f'the identified parameters are not physical and no physical set '
                         f'with the same torques was found ({exc}); the model does not '
                         'explain the efforts (unmodelled friction or load?)') from None

    def rel_rms(mask: np.ndarray) -> Dict[str, Any]:
        if not mask.any():
            return {'samples': 0, 'relative_rms': None, 'per_actuator': None}
        pred = np.einsum('nak,k->na', y_all[mask], theta_phys)
        err = pred - tau_all[mask]
        per = np.sqrt(np.mean(err ** 2, axis=0)) / np.sqrt(np.mean(tau_all[mask] ** 2, axis=0))
        tot = math.sqrt(float(np.mean(err ** 2))) / math.sqrt(float(np.mean(tau_all[mask] ** 2)))
        return {'samples': int(mask.sum()), 'relative_rms': tot, 'per_actuator': per.tolist()}

    return {
        'params': params, 'theta': theta_phys, 'theta_least_squares': theta,
        'prior_theta': prior_theta, 'physical': physical, 'rank': rank,
        'base_indices': base, 'base_values': beta.tolist(),
        'combinations': describe_combinations(info, names),
        'names': names,
        'friction': dict(zip(FRICTION_NAMES, theta_phys[N_PARAMS:].tolist())),
        'singular_values': info['singular'],
        'train': rel_rms(train), 'holdout': rel_rms(held), 'holdout_fraction': holdout,
        'prior': prior.source,
    }


def identify_bags(paths: Sequence[str], prior: WristParameters, holdout: float = 0.25,
                  window: int = 15, friction: bool = True,
                  progress: Progress = None) -> Dict[str, Any]:
    """Identify from bags (joint_states positions, velocities, efforts); see identify_samples."""
    samples = []
    for k, path in enumerate(paths):
        samples.append(samples_from_bag(path, prior, window))
        if progress is not None:
            progress(f'identify: read {k + 1}/{len(paths)} {path}')
    result = identify_samples(samples, prior, holdout, friction, progress)
    result['bags'] = [str(p) for p in paths]
    result['damage'] = [line for s in samples for line in s['damage']]
    result['window'] = window
    return result


def predict_bag(path: str, params: WristParameters, window: int = 15,
                friction: Optional[Dict[str, float]] = None) -> Dict[str, Any]:
    """Measure how well `params` predict a bag's efforts.

    Gear `friction` (FRICTION_NAMES -> value) is included; the result is the relative RMS
    error (total, per actuator).
    """
    s = samples_from_bag(path, params, window)
    model = dyn.WristModel.from_parameters(params)
    pred = dyn.inverse_dynamics_joints(model, s['q'], s['qd'], s['qdd']) + s['ext']
    if friction:
        coef = np.array([friction.get(n, 0.0) for n in FRICTION_NAMES])
        pred = pred + friction_regressor(s['qd']) @ coef
    err = pred - s['tau']
    return {'bag': str(path), 'samples': int(s['t'].size),
            'relative_rms': math.sqrt(float(np.mean(err ** 2)) / float(np.mean(s['tau'] ** 2))),
            'per_actuator': (np.sqrt(np.mean(err ** 2, axis=0))
                             / np.sqrt(np.mean(s['tau'] ** 2, axis=0))).tolist()}


# --------------------------------------------------------------------------------------------
# Output

def summary(result: Dict[str, Any]) -> Dict[str, Any]:
    """JSON-ready summary of an identification result."""
    return {
        'bags': result.get('bags', []), 'out': result.get('out'), 'prior': result['prior'],
        'damage': result.get('damage', []),
        'rank': result['rank'], 'parameters': len(result['names']),
        'friction': result['friction'],
        'base_parameters': result['combinations']['base'],
        'base_values': result['base_values'],
        'unidentifiable': result['combinations']['unidentifiable'],
        'absorbed': result['combinations']['absorbed'],
        'physical': result['physical'],
        'train': result['train'], 'holdout': result['holdout'],
        'holdout_fraction': result['holdout_fraction'],
        'theta': dict(zip(result['names'], result['theta'].tolist())),
        'mapping': 'full set = least-squares solution closest to the prior (scaled by the '
                   "prior's magnitudes), moved within the data's null space to a physical set "
                   'if needed',
    }


def config_text(result: Dict[str, Any]) -> str:
    """Return the identified config (docs/interface.md) with a header saying how it was made."""
    h = result['holdout']
    err = 'n/a' if h['relative_rms'] is None else f'{100.0 * h["relative_rms"]:.3f} %'
    unident = result['combinations']['unidentifiable']
    paragraphs = [
        'Wrist parameters identified by `orthowrist identify` (docs/interface.md, SI units).',
        f'Bags: {", ".join(result.get("bags", []))}',
        *(f'DAMAGED (identified from the readable part): {line}'
          for line in result.get('damage', [])),
        f'Prior (start and tie-break): {result["prior"]}. Regressor rank {result["rank"]} of '
        f'{len(result["names"])} linear parameters'
        + (' (41 inertial, 4 gear friction).' if result['friction'] else '.'),
        'Not identifiable at all (no effect on the torques): '
        + (', '.join(unident) if unident else 'none') + '.',
        f'{len(result["names"]) - result["rank"] - len(unident)} further parameters enter only in '
        'combination with the base ones (see `orthowrist identify --json`).',
        'The full set is the least-squares solution closest to the prior, moved within the '
        "data's null space (no fitted torque changes) to the nearest physically valid set; "
        'masses and the split of combined parameters are chosen, not measured.',
        f'Held-out relative RMS torque error: {err} ({h["samples"]} samples); training: '
        f'{100.0 * result["train"]["relative_rms"]:.3f} %.',
    ]
    if result['friction']:
        paragraphs.append(
            'Gear friction identified along (tau_f = f_v q\' + f_c tanh(q\' / '
            f'{COULOMB_SPEED:g} rad/s)); not part of this schema, it belongs to the motor '
            'node: ' + ', '.join(f'{k} {v:.4g}' for k, v in result['friction'].items()) + '.')
    header = '\n'.join(textwrap.fill(line, 97, break_on_hyphens=False) for line in paragraphs)
    return dump_parameters(result['params'], header)


def format_text(result: Dict[str, Any]) -> str:
    """Plain-text report of an identification."""
    lines = [f'identified from {", ".join(result.get("bags", []))} (prior {result["prior"]})',
             *(f'DAMAGED: {line}' for line in result.get('damage', [])),
             f'regressor rank {result["rank"]} of {len(result["names"])}; base parameters:']
    lines += [f'  {t}' for t in result['combinations']['base']]
    lines.append('not identifiable: ' + (', '.join(result['combinations']['unidentifiable'])
                                         or 'none'))
    h = result['holdout']
    if h['relative_rms'] is not None:
        lines.append(f'held-out relative RMS error {100 * h["relative_rms"]:.3f} % '
                     f'({h["samples"]} samples), training '
                     f'{100 * result["train"]["relative_rms"]:.3f} %')
    lines.append(f'physical: {result["physical"]}')
    if result['friction']:
        lines.append('gear friction: ' + ', '.join(f'{k} {v:.4g}'
                                                   for k, v in result['friction'].items()))
    if result.get('out'):
        lines.append(f'wrote {result["out"]}')
    return '\n'.join(lines)
