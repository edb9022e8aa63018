"""Simulated wrist: closed-chain forward dynamics integrated with the two harmonic drives.

Plain Python/numpy, no ROS; time is passed in explicitly [s]. The mechanism is the 2-DOF closed
chain of dynamics.py (generalised coordinates qa = (q1, q2)),

    M(qa) qa'' = tau_drive - tau_friction(qa') - h(qa, qa') + J_t^T M_ext

integrated at `internal_rate` [Hz] (>= 1 kHz) by semi-implicit (symplectic) Euler, Heun
('rk2') or classical Runge-Kutta ('rk4'), the drive servo evaluated at every stage as a
drive's inner loop does. The explicit RK schemes ring where the damping is stiff: near rest
(the Coulomb friction's tanh, coulomb / smoothing_speed, ~30 N m s/rad on ~0.01 kg m^2) and
near max speed (the speed limiter's gain); there a step takes as many substeps as keep
substep x damping / inertia within STEP_STIFFNESS, the damping judged from the rates at the
step's start and, with the last acceleration held, at its end. M and h are evaluated afresh at
every substep by `dynamics_kernel.PointDynamics`, the float-only evaluation of the same
closed-form model as the batch functions (whose numpy overhead dominates at N = 1;
tools/profile_plant.py). M and h are the plant's (`plant`, model/plant.py) when the
mechanism is not the model the drives believe.
"""

import math
from typing import NamedTuple, Optional, Sequence, Tuple

from .actuators import DriveModel
from .profiles import VelocityProfile
from .dynamics import WristModel
from .dynamics_kernel import PointDynamics
from .kinematics import actuator_motion_point
from ..errors import InputError

Pair = Tuple[float, float]
_sin, _cos, _atan2 = math.sin, math.cos, math.atan2  # joint_state's, as globals

METHODS = ('euler', 'rk2', 'rk4')
MIN_INTERNAL_RATE = 1000.0  # [Hz]: one substep per command of the 1 kHz chain
SPAN_TOLERANCE = 1e-3  # substeps up to 0.1 % longer than 1 / internal_rate
STIFF_BAND = 3.0  # rates within this many friction smoothing speeds of zero: friction stiff
STEP_STIFFNESS = 1.5  # largest substep [s] x damping [N m s/rad] / inertia [kg m^2], RK
# At most this many substeps per update for stiffness (a 1 ms command: 64 kHz): the friction
# parameters allow a tanh slope of 1e7 N m s/rad, which would ask for ~1e6 substeps (seconds
# of CPU in one callback). Beyond it the step may ring; a state that leaves the envelope
# latches the drive's safe stop.
MAX_STIFF_SUBSTEPS = 64


class CommandReference:
    """Servo reference from one command: position extrapolated from the command's stamp.

    A drive interpolates between command updates; extrapolating with the commanded rate (and
    the acceleration estimated from the previous command, when given) from the command's own
    stamp keeps the reference on time whatever the transport delay.
    """

    def __init__(self, stamp: float, q: Pair, qd: Pair, tau: Pair,
                 qdd: Pair = (0.0, 0.0)) -> None:
        """Hold the command of time `stamp` [s].

        Positions [rad], rates [rad/s], torques [N m], accelerations [rad/s^2].
        """
        self.stamp = stamp
        self.q, self.qd, self.tau, self.qdd = q, qd, tau, qdd

    def motion(self, t: float) -> Tuple[float, float, float, float, float, float]:
        """(q1, q2, qd1, qd2, qdd1, qdd2) of the reference at time t [s]."""
        dt = t - self.stamp
        a1, a2 = self.qdd
        return (self.q[0] + (self.qd[0] + 0.5 * a1 * dt) * dt,
                self.q[1] + (self.qd[1] + 0.5 * a2 * dt) * dt,
                self.qd[0] + a1 * dt, self.qd[1] + a2 * dt, a1, a2)

    def at(self, t: float) -> Tuple[float, float, float, float, float, float]:
        """(q1, q2, qd1, qd2, tau1, tau2) of the reference at time t [s]."""
        dt = t - self.stamp
        a1, a2 = self.qdd
        return (self.q[0] + (self.qd[0] + 0.5 * a1 * dt) * dt,
                self.q[1] + (self.qd[1] + 0.5 * a2 * dt) * dt,
                self.qd[0] + a1 * dt, self.qd[1] + a2 * dt, self.tau[0], self.tau[1])


class StopReference:
    """Servo reference of a controlled stop: jerk-limited profile, model feed-forward.

    The feed-forward is the inverse dynamics of the profile itself, so the drives hold the
    wrist against gravity during and after the stop.
    """

    def __init__(self, start: float, profile: VelocityProfile, point: PointDynamics) -> None:
        """Profile starting at time `start` [s]."""
        self.start = start
        self.profile = profile
        self.point = point

    @property
    def end(self) -> float:
        """Time [s] the stop is complete."""
        return self.start + self.profile.duration

    def motion(self, t: float) -> Tuple[float, float, float, float, float, float]:
        """(q1, q2, qd1, qd2, qdd1, qdd2) of the reference at time t [s]."""
        (p1, p2), (v1, v2), (a1, a2) = self.profile.at_time(t - self.start)
        return p1, p2, v1, v2, a1, a2

    def at(self, t: float) -> Tuple[float, float, float, float, float, float]:
        """(q1, q2, qd1, qd2, tau1, tau2) of the reference at time t [s]."""
        (p1, p2), (v1, v2), (a1, a2) = self.profile.at_time(t - self.start)
        tau1, tau2 = self.point.inverse(p1, p2, v1, v2, a1, a2)
        return p1, p2, v1, v2, tau1, tau2


class StepReport(NamedTuple):
    """What happened during one advance: substeps and how many saturated, per actuator."""

    substeps: int = 0
    torque_saturated: Tuple[int, int] = (0, 0)
    speed_limited: Tuple[int, int] = (0, 0)


_NO_STEP = StepReport()
_ONE_STEP = StepReport(1)  # the 1 kHz chain's common report, not built per command


class WristSimulator:
    """State of the simulated wrist and its drives, advanced to explicit times [s]."""

    def __init__(self, model: WristModel, drive: DriveModel, internal_rate: float = 5000.0,
                 q: Pair = (0.0, 0.0), qd: Pair = (0.0, 0.0), t: float = 0.0,
                 method: str = 'euler', plant: Optional[WristModel] = None) -> None:
        """Start at time t with actuator angles q [rad] and rates qd [rad/s].

        method: 'euler' (semi-implicit, one model evaluation per substep), 'rk2' (Heun, two)
        or 'rk4' (classical Runge-Kutta, four). plant: the mechanism's own model when it is
        not `model` (model/plant.py); `model` stays what the drives believe (`point`: the
        feed-forward of holds, stops and rejoins).
        """
        if method not in METHODS:
            raise InputError(f'integration method must be one of {METHODS}, got {method!r}')
        self.method = method
        if not (math.isfinite(internal_rate) and internal_rate >= MIN_INTERNAL_RATE):
            raise InputError(f'internal rate must be >= {MIN_INTERNAL_RATE:g} Hz, got '
                             f'{internal_rate}')
        self.point = PointDynamics(model)
        # The mechanism's dynamics: the model's (`point`, looked up at each step) unless a
        # plant differs from it.
        self._plant = None if plant is None else PointDynamics(plant)
        self._drive = drive
        self._servo = drive.servo_function()
        friction, limits = drive.friction, drive.limits
        self._friction = (friction.viscous, friction.coulomb, friction.smoothing_speed)
        # _damping's constants: the drive is frozen, so they hold for the simulator's life.
        self._base_damping = drive.gains.kd + friction.viscous
        self._stiff_speed = STIFF_BAND * friction.smoothing_speed
        self._coulomb_damping = friction.coulomb / friction.smoothing_speed
        self._limit_gain = drive.speed_limit_gain
        self._limit_speed = (limits.max_speed - limits.max_torque / drive.speed_limit_gain
                             if drive.speed_limit_gain > 0.0 else math.inf)
        self.internal_rate = float(internal_rate)
        self._min_inertia = _least_inertia(self.plant)
        self.reset(t, q, qd)

    def reset(self, t: float, q: Pair, qd: Pair = (0.0, 0.0)) -> None:
        """Put the wrist at rest (or at rates qd) at q [rad] at time t [s]."""
        self.t = float(t)
        self.q1, self.q2 = float(q[0]), float(q[1])
        self.qd1, self.qd2 = float(qd[0]), float(qd[1])
        self.qdd1 = self.qdd2 = 0.0
        self.tau1 = self.tau2 = 0.0  # delivered drive torques [N m]

    @property
    def plant(self) -> PointDynamics:
        """The mechanism's dynamics: `point` (the model's) unless a plant was given."""
        return self.point if self._plant is None else self._plant

    @property
    def drive(self) -> DriveModel:
        """The drives' model (fixed for the simulator's life: its constants are cached)."""
        return self._drive

    def _damping(self, start: float, end: float) -> float:
        # The velocity stiffness [N m s/rad] an actuator meets while its rate goes from start
        # to end (the last acceleration held): the servo's kd and the gear's viscous friction;
        # near or through rest the Coulomb tanh's slope; near max speed the speed limiter's
        # gain (it acts within max_torque / gain of the limit).
        d = self._base_damping
        a, b = abs(start), abs(end)
        if (b if b < a else a) < self._stiff_speed or start * end < 0.0:
            d += self._coulomb_damping
        if (b if b > a else a) > self._limit_speed:
            d += self._limit_gain
        return d

    @property
    def position(self) -> Pair:
        """Actuator angles [rad]."""
        return self.q1, self.q2

    @property
    def velocity(self) -> Pair:
        """Actuator rates [rad/s]."""
        return self.qd1, self.qd2

    @property
    def true_position(self) -> Pair:
        """Actuator angles [rad] of the mechanism (position: what the drives report)."""
        return self.q1, self.q2

    @property
    def true_velocity(self) -> Pair:
        """Actuator rates [rad/s] of the mechanism (velocity: what the drives report)."""
        return self.qd1, self.qd2

    @property
    def acceleration(self) -> Pair:
        """Actuator accelerations of the last substep [rad/s^2]."""
        return self.qdd1, self.qdd2

    @property
    def torque(self) -> Pair:
        """Delivered drive torques at the current time [N m]."""
        return self.tau1, self.tau2

    def advance(self, t_end: float, reference, ext: Optional[Sequence[float]] = None
                ) -> StepReport:
        """Integrate from the current time to t_end [s] following `reference`.

        reference.at(t) -> (q1, q2, qd1, qd2, tau1, tau2) is evaluated at every substep and
        stage time (a function of t alone: a sample at t_end is reused for the torque there).
        ext: external moment about O on the terminal [N m], held over the interval.
        Nothing happens when t_end is not after the current time.
        """
        span = t_end - self.t
        if not span > 0.0:
            return _NO_STEP
        # Stamps as float seconds since the epoch resolve ~0.24 us: a 1 ms span may read as
        # 1.00024 ms, which must not cost a second substep.
        method = self.method
        if method != 'euler':
            # Explicit RK steps ring (or diverge) where the damping is stiff: keep h * D / m
            # within STEP_STIFFNESS (module doc).
            damping = max(self._damping(self.qd1, self.qd1 + self.qdd1 * span),
                          self._damping(self.qd2, self.qd2 + self.qdd2 * span))
            n = substep_count(span, self.internal_rate, damping, self._min_inertia, method)
        else:
            n = max(1, int(math.ceil(span * self.internal_rate - SPAN_TOLERANCE)))
        dt = span / n
        # The gear friction (Friction.torque) inline, its constants in locals.
        servo, (fv, fc, fs), tanh = self._servo, self._friction, math.tanh
        forward = (self.point if self._plant is None else self._plant).forward
        at = reference.at
        q1, q2, qd1, qd2 = self.q1, self.q2, self.qd1, self.qd2
        sat1 = sat2 = lim1 = lim2 = 0
        t = self.t
        qdd1 = qdd2 = 0.0
        sample = None  # the reference at the last stage's time t + dt
        rk4, rk2 = method == 'rk4', method == 'rk2'

        if rk4:
            def acceleration(t, q1, q2, qd1, qd2):
                # The wrist's accelerations under the servo's torques at (q, qd), time t.
                r1, r2, rd1, rd2, ff1, ff2 = at(t)
                u1 = servo(r1, rd1, ff1, q1, qd1)[0] - (fv * qd1 + fc * tanh(qd1 / fs))
                u2 = servo(r2, rd2, ff2, q2, qd2)[0] - (fv * qd2 + fc * tanh(qd2 / fs))
                return forward(q1, q2, qd1, qd2, u1, u2, ext)
        for _ in range(n):
            r1, r2, rd1, rd2, ff1, ff2 = at(t)
            tau1, s1, l1 = servo(r1, rd1, ff1, q1, qd1)
            tau2, s2, l2 = servo(r2, rd2, ff2, q2, qd2)
            sat1 += s1
            sat2 += s2
            lim1 += l1
            lim2 += l2
            qdd1, qdd2 = forward(q1, q2, qd1, qd2, tau1 - (fv * qd1 + fc * tanh(qd1 / fs)),
                                 tau2 - (fv * qd2 + fc * tanh(qd2 / fs)), ext)
            if rk2:
                # Heun: an Euler predictor to the substep's end, then the mean slope.
                e1, e2 = qd1 + dt * qdd1, qd2 + dt * qdd2
                p1, p2 = q1 + dt * qd1, q2 + dt * qd2
                sample = at(t + dt)
                r1, r2, rd1, rd2, ff1, ff2 = sample
                u1 = servo(r1, rd1, ff1, p1, e1)[0] - (fv * e1 + fc * tanh(e1 / fs))
                u2 = servo(r2, rd2, ff2, p2, e2)[0] - (fv * e2 + fc * tanh(e2 / fs))
                b1, b2 = forward(p1, p2, e1, e2, u1, u2, ext)
                q1 += 0.5 * dt * (qd1 + e1)
                q2 += 0.5 * dt * (qd2 + e2)
                qd1 += 0.5 * dt * (qdd1 + b1)
                qd2 += 0.5 * dt * (qdd2 + b2)
            elif rk4:
                # Classical Runge-Kutta on (q, qd); the servo sees each stage's state.
                h = 0.5 * dt
                b1, b2 = acceleration(t + h, q1 + h * qd1, q2 + h * qd2, qd1 + h * qdd1,
                                      qd2 + h * qdd2)
                w1, w2 = qd1 + h * qdd1, qd2 + h * qdd2
                c1, c2 = acceleration(t + h, q1 + h * w1, q2 + h * w2, qd1 + h * b1,
                                      qd2 + h * b2)
                x1, x2 = qd1 + h * b1, qd2 + h * b2
                y1, y2 = qd1 + dt * c1, qd2 + dt * c2
                d1, d2 = acceleration(t + dt, q1 + dt * x1, q2 + dt * x2, y1, y2)
                q1 += dt / 6.0 * (qd1 + 2.0 * w1 + 2.0 * x1 + y1)
                q2 += dt / 6.0 * (qd2 + 2.0 * w2 + 2.0 * x2 + y2)
                qd1 += dt / 6.0 * (qdd1 + 2.0 * b1 + 2.0 * c1 + d1)
                qd2 += dt / 6.0 * (qdd2 + 2.0 * b2 + 2.0 * c2 + d2)
            else:
                # Semi-implicit Euler: rates first, positions with the new rates.
                qd1 += qdd1 * dt
                qd2 += qdd2 * dt
                q1 += qd1 * dt
                q2 += qd2 * dt
            t += dt
        # The torque the drives deliver at t_end, in the state reached (not that of the last
        # substep's start, a substep earlier: a whole command period with one substep).
        if sample is None or t != t_end:
            sample = at(t_end)
        r1, r2, rd1, rd2, ff1, ff2 = sample
        self.tau1 = servo(r1, rd1, ff1, q1, qd1)[0]
        self.tau2 = servo(r2, rd2, ff2, q2, qd2)[0]
        self.q1, self.q2, self.qd1, self.qd2 = q1, q2, qd1, qd2
        self.qdd1, self.qdd2 = qdd1, qdd2
        self.t = t_end
        if n == 1 and not (sat1 or sat2 or lim1 or lim2):
            return _ONE_STEP
        return StepReport(n, (sat1, sat2), (lim1, lim2))


def substep_count(span: float, internal_rate: float, damping: float, inertia: float,
                  method: str) -> int:
    """Substeps of an update of `span` [s]: at most 1 / internal_rate each, fewer if stiff.

    For the explicit RK schemes ('rk2', 'rk4') the count is raised until substep x damping
    [N m s/rad] / inertia [kg m^2] <= STEP_STIFFNESS, by at most MAX_STIFF_SUBSTEPS; 'euler'
    takes the plain count.
    """
    n = max(1, int(math.ceil(span * internal_rate - SPAN_TOLERANCE)))
    if method == 'euler':
        return n
    stiff = int(min(math.ceil(span * damping / inertia / STEP_STIFFNESS - SPAN_TOLERANCE),
                    MAX_STIFF_SUBSTEPS))
    return max(n, stiff)


def least_inertia(point: PointDynamics) -> float:
    """Smallest eigenvalue of M [kg m^2] on the simulator's grid (substeps are sized on it)."""
    return _least_inertia(point)


def _least_inertia(point: PointDynamics) -> float:
    # The smallest eigenvalue of M [kg m^2] over the actuators' range (a 9 x 9 grid of
    # +-1.2 rad): the inertia the stiffest damping acts on.
    least = math.inf
    for i in range(9):
        for j in range(9):
            qa = (-1.2 + 0.3 * i, -1.2 + 0.3 * j)
            q = actuator_motion_point(qa, (0.0, 0.0), (0.0, 0.0))[0]
            m11, m12, m22 = point.mass_matrix(q)
            mean, half = 0.5 * (m11 + m22), math.hypot(0.5 * (m11 - m22), m12)
            least = min(least, mean - half)
    return least


def joint_state(q1: float, q2: float, w1: float, w2: float) -> Tuple[Tuple[float, ...],
                                                                     Tuple[float, ...]]:
    """All four joint positions [rad] and rates [rad/s] from the actuator state (floats).

    The passive joints in closed form, kinematics.passive_motion_point's arithmetic (the same
    bits) without its accelerations; |q1|, |q2| < pi / 2.
    """
    s1, c1, s2, c2 = _sin(q1), _cos(q1), _sin(q2), _cos(q2)
    s12 = s1 * s2
    rr = 1.0 - s12 * s12
    return ((q1, q2, _atan2(c1 * s2, c2), _atan2(s1 * c2, c1)),
            (w1, w2, (c1 * w2 - s12 * c2 * w1) / rr, (c2 * w1 - s12 * c1 * w2) / rr))
