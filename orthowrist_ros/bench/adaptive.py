"""What online identification buys under a plant that is not the model (no ROS).

The chain's arithmetic without the transport: 1 kHz set-points of a trajectory, the IK
(kinematics.ik_point), the feed-forward of a believed model (PointDynamics.torques), and the
drives and the plant of motor_node (a CommandReference per command, SensedSimulator with the
plant of config/mismatch.yaml and its sensors). Phases:

1. `excitation` (model/excitation.py) with the nominal (mismatched) feed-forward, the online
   identifier (model/online_identifier.py) fed every joint_states sample as identifier_node
   is; each accepted decision replaces the feed-forward and the drive's friction
   compensation at once, as the node's parameter update does ('learned': what is in force
   at its end); then `task_revolutions` of Traj II, the identifier running on ('learned_task':
   what is in force then). The excitation (model/excitation.py, designed for the least
   torque prediction variance over its envelope; condition number ~65) has the set learned
   on it alone predict Traj II's torques within a fraction of a percent; tracking within the
   oracle's asks for ~0.3 % at kp = 400 N m/rad. What is left is the effort noise over 30 s
   (the rows' own bias is not: fitted to the plant's delivered torques, the same rows give a
   set that tracks better than the oracle, whose own error is mostly the simulator's Heun
   step, docs/model.md), which Traj II, at 6.7 rad/s beyond the excitation's MAX_RATE,
   weighs otherwise. The task's own data pin those down;
2. Traj II (R = 0.15 m, gamma = 45 deg, 1 m/s, two revolutions with ramps) under each belief:
   no feed-forward (and no friction compensation), the nominal one, the learned ones and the
   oracle (the plant's own parameters and friction): tracking RMS and max per actuator;
   the learned parameters' torque prediction on that held-out run (the measured efforts
   against Y theta with the accelerations estimated as the identifier does, on the rows it
   keeps: none across a rate reversal), and the plant's own parameters' (the floor);
3. a payload step (the payload's mass up by `payload_step` kg, unannounced) during more
   excitation, the identifier running on: the time until the held-out prediction error of
   the parameters in force is back under 5 %.

cpu_percent: the identifier's CPU time (thread time) over the simulated time of the samples it
was fed, 1 kHz joint_states: the share of one core it takes. Every applied set is checked
again (validators, M(q) positive definite over the cone): unsafe_updates counts failures.
"""

import math
import time
from collections import deque
from dataclasses import replace
from typing import Any, Deque, Dict, List, Optional, Sequence

import numpy as np

from ..model import identification as idf
from ..model.actuators import DriveLimits, DriveModel, Friction, ServoGains
from ..model.command_envelope import smallest_inertia
from ..model.dynamics import WristModel
from ..model.dynamics_kernel import PointDynamics
from ..model.estimator import full_theta
from ..model.excitation import ExcitationTrajectory, PERIOD
from ..model.kinematics import ik_point
from ..model.online_identifier import IdentifierSettings, OnlineIdentifier
from ..model.parameters import (
    default_parameters, MIN_JOINT_INERTIA, read_ros_parameters, reasons, WristParameters)
from ..model.plant import DriveSensor, plant_friction, plant_model, PlantSpec, SensedSimulator
from ..model.simulator import CommandReference
from ..model.limits import RampLimits
from ..model.path_laws import traj_two

RATE = 1000.0  # [Hz]
KP, KD = 400.0, 5.0  # motor_node's defaults
FRICTION = Friction(0.05, 0.3, 0.01)  # motor_node's friction.* (the compensation model)
TARGET_ERROR = 0.05  # held-out relative RMS the payload step must return under


def mismatch_spec(path: Optional[str] = None) -> PlantSpec:
    """Return the PlantSpec of a parameter file's motor_node section (config/mismatch.yaml)."""
    from pathlib import Path

    from ..runtime.plant_parameters import PLANT_SPECS

    path = path or str(Path(__file__).resolve().parents[2] / 'config' / 'mismatch.yaml')
    values = {s.name: s.default for s in PLANT_SPECS}
    values.update({k: v for k, v in read_ros_parameters(path, '/**/motor_node').items()
                   if k.startswith('plant.')})
    return PlantSpec.from_values(values)


class _Loop:
    """motor_node's drives and plant, commanded at 1 kHz with a believed feed-forward."""

    def __init__(self, params: WristParameters, spec: PlantSpec, seed_offset: int = 0
                 ) -> None:
        self.params = params
        self.spec = replace(spec, noise_seed=spec.noise_seed + seed_offset)
        self.model = WristModel.from_parameters(params)
        self.sim: Optional[SensedSimulator] = None
        self.belief(params, FRICTION, True)
        self.t = 0.0

    def belief(self, params: Optional[WristParameters], compensation: Friction,
               feed_forward: bool, plant_params: Optional[WristModel] = None) -> None:
        """Set what the controller believes (None: the plant's own, the oracle)."""
        self.ff = (PointDynamics(plant_params) if params is None
                   else PointDynamics(WristModel.from_parameters(params)))
        drive = DriveModel(DriveLimits.from_parameters(self.params.actuators),
                           ServoGains(KP, KD), plant_friction(FRICTION, self.spec), feed_forward,
                           compensation, 50.0)
        old = self.sim
        sensor = old.sensor if old is not None else DriveSensor(
            self.spec, self.params.actuators.gear_ratio)
        self.sim = SensedSimulator(self.model, drive, RATE, method='rk2',
                                   plant=plant_model(self.model, self.spec), sensor=sensor)
        if old is not None:
            self.sim.reset(old.t, old.true_position, old.true_velocity)

    def payload(self, mass: float) -> None:
        """Change the plant's payload mass [kg] at once, the state kept."""
        self.spec = replace(self.spec, payload_mass=mass)
        old = self.sim
        self.sim = SensedSimulator(self.model, old.drive, RATE, method='rk2',
                                   plant=plant_model(self.model, self.spec), sensor=old.sensor)
        self.sim.reset(old.t, old.true_position, old.true_velocity)

    def start_at(self, trajectory) -> None:
        """Put the wrist at rest where `trajectory` starts (a test run's set-up)."""
        q = ik_point(*trajectory.sample_point(0.0))[0]
        self.sim.reset(self.sim.t, (q[0], q[1]))
        hold = CommandReference(self.sim.t, (q[0], q[1]), (0.0, 0.0),
                                self.ff.torques(q, (0.0,) * 4, (0.0,) * 4))
        t0 = self.sim.t
        for k in range(1, 301):
            self.sim.advance(t0 + k / RATE, hold)

    def run(self, trajectory, on_state=None) -> Dict[str, Any]:
        """Follow `trajectory` from the wrist's rest; tracking errors [rad] per actuator."""
        t0 = self.sim.t
        ref = None
        sq, peak, n = [0.0, 0.0], [0.0, 0.0], 0
        samples: List[tuple] = []
        steps = int(round(trajectory.duration * RATE))
        for k in range(steps + 1):
            t = t0 + k / RATE
            v, vd, vdd = trajectory.sample_point(k / RATE)
            q, qd, qdd = ik_point(v, vd, vdd)
            tau = self.ff.torques(q, qd, qdd)
            sim = self.sim  # a new belief (an applied estimate) swaps the simulator
            if ref is not None:
                sim.advance(t, ref)
                (m1, m2), (w1, w2), (e1, e2) = sim.position, sim.velocity, sim.torque
                for i, m in enumerate((m1, m2)):
                    err = m - q[i]
                    sq[i] += err * err
                    peak[i] = max(peak[i], abs(err))
                n += 1
                samples.append((t, m1, m2, w1, w2, e1, e2, sim.tau1, sim.tau2))
                if on_state is not None:
                    on_state(t, (m1, m2), (w1, w2), (e1, e2))
            acc = (0.0, 0.0) if ref is None else ((qd[0] - ref.qd[0]) * RATE,
                                                  (qd[1] - ref.qd[1]) * RATE)
            ref = CommandReference(t, (q[0], q[1]), (qd[0], qd[1]), tau, acc)
        # Come to rest where the trajectory ended (it ends at rest).
        for k in range(1, 200):
            self.sim.advance(ref.stamp + k / RATE, ref)
        return {'rms': [math.sqrt(s / max(n, 1)) for s in sq], 'max': peak,
                'samples': samples}


class _Rows(OnlineIdentifier):
    """The identifier's filtered rows of a run, all collected (none fitted, none judged)."""

    def __init__(self, params: WristParameters, base) -> None:
        super().__init__(params, (0.0,) * 4, IdentifierSettings(update_period=1e9), base)
        self.rows: List[tuple] = []

    def _use(self, t, rows, tau) -> None:
        self.rows.append((rows, tau))


def _prediction_error(samples: Sequence[tuple], theta: np.ndarray, params: WristParameters,
                      base) -> Dict[str, Any]:
    """Relative RMS error [%] of the base rows times theta against the efforts of a run.

    The identifier's own filtering (model/online_identifier.py) of the reported samples:
    against the reported efforts ('measured') and the plant's delivered torques ('delivered').
    """
    out = {}
    for name, col in (('measured', 5), ('delivered', 7)):
        rows = _Rows(params, base)
        for x in samples:
            rows.add(x[0], (x[1], x[2]), (x[3], x[4]), (x[col], x[col + 1]))
        y = np.array([r[0] for r in rows.rows])
        ref = np.array([r[1] for r in rows.rows])
        # The rows the identifier leaves out (rate reversals: NaN) are left out here too.
        keep = np.isfinite(ref).all(axis=1)
        y, ref = y[keep], ref[keep]
        err = y @ base.beta(theta) - ref
        per = np.sqrt(np.mean(err ** 2, axis=0)) / np.sqrt(np.mean(ref ** 2, axis=0))
        total = math.sqrt(float(np.mean(err ** 2)) / float(np.mean(ref ** 2)))
        out[name] = {'total': 100.0 * total, 'per_actuator': (100.0 * per).tolist()}
    return out


def _safe(params: WristParameters) -> bool:
    if reasons(params.to_flat()):
        return False
    low, _ = smallest_inertia(PointDynamics(WristModel.from_parameters(params)),
                              params.max_tilt)
    return low >= MIN_JOINT_INERTIA


def _compensation(friction: Sequence[float]) -> Friction:
    # The drive has one friction model for both actuators (motor_node's friction.*).
    return Friction(max(0.0, 0.5 * (friction[0] + friction[1])),
                    max(0.0, 0.5 * (friction[2] + friction[3])), FRICTION.smoothing_speed)


def bench_adaptive(spec: Optional[PlantSpec] = None, excitation_s: float = 30.0,
                   payload_step: float = 0.5, after_step_s: float = 12.0,
                   settings: IdentifierSettings = IdentifierSettings(),
                   plot: Optional[str] = None, revolutions: float = 2.0,
                   task_revolutions: float = 10.0) -> Dict[str, Any]:
    """Run the phases of the module doc; return the measured numbers (and write the plot).

    revolutions: of each Traj II run; task_revolutions: of Traj II the identifier runs on
    after the excitation, before the 'learned_task' run (0: none).
    """
    params = default_parameters()
    spec = spec or mismatch_spec()
    loop = _Loop(params, spec)
    friction0 = (FRICTION.viscous, FRICTION.viscous, FRICTION.coulomb, FRICTION.coulomb)
    ident = OnlineIdentifier(params, friction0, settings)
    plant = plant_model(loop.model, spec)
    true_fr = plant_friction(FRICTION, spec)
    theta_true = np.concatenate([idf.theta_from_model(plant), [
        true_fr.viscous, true_fr.viscous, true_fr.coulomb, true_fr.coulomb]])
    history: List[Dict[str, float]] = []
    unsafe = [0]
    cpu = [0.0]
    fed = [0]
    truth = [ident.base.beta(theta_true)]
    recent: Deque[tuple] = deque(maxlen=int(RATE))  # the last second: the plant's torques

    def on_state(t, q, w, e):
        start = time.thread_time()
        d = ident.add(t, q, w, e)
        if d is not None and d.accepted:
            if not _safe(d.params):
                unsafe[0] += 1
            ident.adopt(d)
            loop.belief(d.params, _compensation(d.friction), True)
            # The identifier's step is timed; the re-belief is the node's parameter update.
        cpu[0] += time.thread_time() - start
        fed[0] += 1
        recent.append((t, q[0], q[1], w[0], w[1], e[0], e[1], loop.sim.tau1, loop.sim.tau2))
        if d is not None:
            beta = ident.base.beta(ident.in_force)
            pred = _prediction_error(recent, ident.in_force, params, ident.base)
            history.append({
                't': t, 'accepted': float(d.accepted),
                'parameter_error': float(np.linalg.norm(beta - truth[0])
                                         / np.linalg.norm(truth[0])),
                'prediction_error': pred['delivered']['total'],
                'prediction_error_measured': pred['measured']['total'],
                'condition': float(d.numbers.get('condition', math.inf))})

    exc = ExcitationTrajectory(cycles=max(1.0, (excitation_s - 2.0) / PERIOD))
    loop.run(exc, on_state)
    learned = ident.params, ident.friction
    learned_theta = ident.in_force.copy()
    # Phase 1b: the task itself (Traj II) with the identifier on: what the excitation leaves
    # poorly determined, in the directions Traj II uses, its own data pin down.
    task = None
    if task_revolutions > 0.0:
        loop.start_at(traj_two(0.15, math.radians(45.0), 1.0, task_revolutions,
                               RampLimits(5.0, 250.0)))
        loop.run(traj_two(0.15, math.radians(45.0), 1.0, task_revolutions,
                          RampLimits(5.0, 250.0)), on_state)
        task = ident.params, ident.friction, ident.in_force.copy()
    # Phase 2: Traj II under each belief (the identifier does not run here).
    traj = traj_two(0.15, math.radians(45.0), 1.0, revolutions, RampLimits(5.0, 250.0))
    cases = {'none': (params, Friction(), False), 'nominal': (params, FRICTION, True),
             'learned': (learned[0], _compensation(learned[1]), True),
             'oracle': (None, Friction(true_fr.viscous, true_fr.coulomb,
                                       FRICTION.smoothing_speed), True)}
    if task is not None:
        cases['learned_task'] = (task[0], _compensation(task[1]), True)
    tracking, tracking_max, learned_run, task_run = {}, {}, None, None
    for k, (name, (p, comp, ff)) in enumerate(cases.items()):
        runner = _Loop(params, spec, seed_offset=10 + k)
        runner.belief(p, comp, ff, plant)
        runner.start_at(traj)
        r = runner.run(traj)
        tracking[name] = [1e3 * x for x in r['rms']]
        tracking_max[name] = [1e3 * x for x in r['max']]
        if name == 'learned':
            learned_run = r['samples']
        if name == 'learned_task':
            task_run = r['samples']
    prediction = _prediction_error(learned_run, learned_theta, params, ident.base)
    nominal_prediction = _prediction_error(learned_run, full_theta(params, friction0), params,
                                           ident.base)
    # The plant's own parameters through the same rows: the floor of the measurement (the
    # rows' finite differences and filtering, the integration of the plant).
    truth_prediction = _prediction_error(learned_run, theta_true, params, ident.base)
    # Traj II's own data fitted: a new run of the same path (other noise), not held out.
    task_prediction = (None if task is None else _prediction_error(
        task_run, task[2], params, ident.base)['delivered']['total'])
    # Phase 3: the payload step during more excitation, the identifier running on.
    step_t = loop.sim.t
    loop.payload(spec.payload_mass + payload_step)
    truth[0] = ident.base.beta(np.concatenate([
        idf.theta_from_model(plant_model(loop.model, loop.spec)), theta_true[idf.N_PARAMS:]]))
    loop.run(ExcitationTrajectory(cycles=max(1.0, (after_step_s - 2.0) / PERIOD)), on_state)
    reconverge = None
    after = [h for h in history if h['t'] > step_t]
    for k, h in enumerate(after):
        if all(x['prediction_error'] < 100.0 * TARGET_ERROR for x in after[k:]):
            reconverge = h['t'] - step_t
            break
    result = {
        'tracking_rms_mrad': tracking, 'tracking_max_mrad': tracking_max,
        'prediction_error_percent': prediction['delivered']['total'],
        'prediction_error_percent_per_actuator': prediction['delivered']['per_actuator'],
        'prediction_error_percent_measured': prediction['measured']['total'],
        'nominal_prediction_error_percent': nominal_prediction['delivered']['total'],
        'truth_prediction_error_percent': truth_prediction['delivered']['total'],
        'task_prediction_error_percent': task_prediction,
        'task_revolutions': task_revolutions,
        'payload_step_kg': payload_step, 'payload_step_reconverge_s': reconverge,
        'unsafe_updates': unsafe[0], 'applied': ident.applied, 'refused': ident.refused,
        'cpu_percent': 100.0 * cpu[0] / (fed[0] / RATE) if fed[0] else None,
        'excitation_s': exc.duration, 'history': history,
        'learned_friction': list(learned[1]),
        'true_friction': [true_fr.viscous, true_fr.viscous, true_fr.coulomb, true_fr.coulomb],
    }
    if plot:
        _plot(history, step_t, plot)
        result['plot'] = plot
    return result


def _plot(history: List[Dict[str, float]], step_t: float, path: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = [h['t'] for h in history]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.semilogy(t, [h['prediction_error'] for h in history], '.-',
                label="against the plant's torques")
    a1.semilogy(t, [h['prediction_error_measured'] for h in history], '.-', alpha=0.6,
                label='against the reported (noisy) efforts')
    a1.legend(loc='upper right', fontsize=8)
    a1.axhline(100.0 * TARGET_ERROR, color='k', lw=0.8, ls='--')
    a1.set_ylabel('torque prediction error, last 1 s [%]')
    a2.semilogy(t, [h['parameter_error'] for h in history], '.-')
    a2.set_ylabel('base-parameter error [-]')
    a2.set_xlabel('time [s]')
    for ax in (a1, a2):
        ax.axvline(step_t, color='r', lw=0.8)
        ax.grid(True, which='both', alpha=0.3)
    a1.set_title('online identification under config/mismatch.yaml (red: payload step)')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
