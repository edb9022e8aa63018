"""Online identification of the wrist from its measured states and efforts (no ROS).

Fed one joint_states sample at a time (time [s], actuator positions [rad], rates [rad/s],
efforts [N m], and the actuator torques of a known external load), `OnlineIdentifier`

1. estimates the actuator motion causally from the encoder positions (not the drive's rate
   estimate, which lags): central differences of the last three samples give the rate and
   acceleration of the middle one, whose base-parameter regressor it builds in closed form
   (model/identification.py, the passive joints from the closure). The effort paired with
   that motion is the one `effort_alignment` sample periods later, interpolated: the drives
   hold each command over a period and report the effort at its end, under that period's
   command, while the central differences average the periods on both sides of the sample;
   so the effort consistent with them is the mean of the sample's and the next one's (0.5).
   Paired with the sample's own effort, the feed-forward's step at every command reads as
   half a period of lag, which least squares takes for inertia and viscous friction;
2. low-passes the regressor rows and the efforts by one Gaussian over the last
   2 `half_window` + 1 samples (standard deviation half_window / 4 samples), every
   `decimation`-th sample: the regressor is linear in the parameters, so the filtered
   efforts are the filtered rows times them, whatever the drive's fast torque ripple (a
   delay of `half_window` samples, no look-ahead). An actuator's row is left out (NaN) when
   its rate changes sign or comes within `reversal_band` of zero in the window: there the
   Coulomb friction's tanh (model/identification.COULOMB_SPEED) turns within a fraction of a
   sample period, which no row built from 1 kHz samples resolves;
3. sends the sample either to the recursive estimator (model/estimator.py) or, in every
   `holdout_every`-th block of `holdout_block` s, to the held-out set of the last
   `holdout_span` s, which is not fitted while it is held out; a held-out sample older than
   that is fitted then, at the weight the forgetting would have left it had it been fitted
   in its time (so the estimate uses the whole stream, and never the data it is judged on).
   The estimator's uncertainty counts the rows' shared noise: the effort noise through the
   kernel, every `decimation`-th sample, is correlated over neighbouring rows;
4. every `update_period` s asks the estimator for an estimate and the gate (model/gate.py)
   for a decision against the parameters in force (and the precision of the estimate they
   were made of, for the gate's refinement rule: None for the configured set, a set taken
   from another and after a plant change).

A sample that is not finite, not later than the one before by at most `max_gap` s (late,
repeated), with an effort beyond EFFORT_FACTOR peak torques or a move from the last sample
faster than EFFORT_FACTOR top speeds (glitches), is dropped; a gap
of more than `max_gap` s restarts the acceleration window, and a step back of more than that
starts a new sequence (the stream started over, or a sample of another time base came
before: the held-out set and the schedule start again). When the
parameters in force predict the latest `change_window` s of held-out data `change_ratio`
times worse than the older held-out data, the plant changed (a payload step): the
estimator's memory is discounted by `change_discount` and the older held-out rows are
dropped, so the new plant is learned from its own data and judged on it. The caller applies
an accepted decision and then calls `adopt` (the identifier does not assume an application
succeeded). `rollback` puts the configured parameters back in force.
"""

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Deque, Optional, Sequence, Tuple

import numpy as np

from . import identification as idf
from .actuators import DriveLimits
from .dynamics import WristModel
from .dynamics_kernel import PointDynamics
from .estimator import BaseParameters, Estimate, full_theta, N_FULL, RecursiveLeastSquares
from .gate import Decision, GateLimits, judge
from .kinematics import actuator_motion_point
from .limits import check_bounds
from .parameters import WristParameters
from ..errors import InputError


# An effort beyond this many peak torques, or a move between two samples faster than this
# many top speeds, is a glitch: dropped.
EFFORT_FACTOR = 2.0


@dataclass(frozen=True)
class IdentifierSettings:
    """How the identifier samples, remembers and decides (module doc); times in seconds."""

    half_window: int = 12
    decimation: int = 4
    memory: float = 30.0
    holdout_every: int = 3
    holdout_block: float = 0.1
    holdout_span: float = 4.0
    update_period: float = 1.0
    max_gap: float = 0.02
    change_window: float = 1.0
    change_ratio: float = 1.3
    change_discount: float = 0.02
    effort_alignment: float = 0.5  # [sample periods]
    reversal_band: float = 0.05  # [rad/s]
    gate: GateLimits = field(default_factory=GateLimits)

    def __post_init__(self) -> None:
        """Refuse settings no identifier can run with, naming the field."""
        for name in ('half_window', 'decimation', 'holdout_every'):
            if getattr(self, name) < 1 or (name == 'holdout_every' and self.holdout_every < 2):
                raise InputError(f'identifier {name}: {getattr(self, name)} is too small')
        check_bounds(self, ('memory', 'holdout_block', 'holdout_span', 'update_period',
                            'max_gap'), 'identifier {name}: {value!r} must be positive')
        if not (math.isfinite(self.effort_alignment) and 0.0 <= self.effort_alignment <= 1.0):
            raise InputError(f'identifier effort_alignment: {self.effort_alignment!r} must lie '
                             'in [0, 1] sample periods')
        if not (math.isfinite(self.reversal_band) and self.reversal_band >= 0.0):
            raise InputError(f'identifier reversal_band: {self.reversal_band!r} must be >= 0')


def external_torques(q: Sequence[float],
                     moment: Optional[Sequence[float]]) -> Tuple[float, float]:
    """Return the actuator torques [N m] an external moment about O (wrist_base) asks for.

    q: the four joint angles [rad]; the kernel of a massless wrist, so only the load enters.
    """
    if moment is None:
        return 0.0, 0.0
    return _MASSLESS.torques(q, (0.0,) * 4, (0.0,) * 4, moment)


def _massless() -> PointDynamics:
    z = np.zeros((4, 3))
    return PointDynamics(WristModel(None, np.zeros((4, 3, 3)), z, np.zeros(4), np.zeros(3),
                                    0.0, 0.0))


_MASSLESS = _massless()


def _finite_rows(entries) -> Tuple[np.ndarray, np.ndarray]:
    # The (time, rows (2, n), efforts (2,)) entries' torque rows, stacked, the left-out
    # (NaN) ones dropped: y (M, n), tau (M,).
    if not entries:
        return np.zeros((0, 0)), np.zeros(0)
    y = np.concatenate([h[1] for h in entries])
    tau = np.concatenate([h[2] for h in entries])
    keep = np.isfinite(tau)
    return y[keep], tau[keep]


class OnlineIdentifier:
    """The online identification's state: the window, the estimator, the held-out set."""

    def __init__(self, configured: WristParameters, friction: Sequence[float],
                 settings: IdentifierSettings = IdentifierSettings(),
                 base: Optional[BaseParameters] = None) -> None:
        """Start from the configured parameters and gear friction (FRICTION_NAMES order)."""
        self.settings = settings
        self.configured = configured
        self.configured_theta = full_theta(configured, friction)
        self.base = base or BaseParameters.structural(configured)
        self.gravity = tuple(float(x) for x in configured.gravity)
        self.in_force = self.configured_theta.copy()
        self.params = configured  # the parameters in force
        # The precision of the estimate in force (None: not an estimate, or of an old plant)
        self.in_force_precision: Optional[np.ndarray] = None
        # [N m] efforts beyond this are no drive's (it saturates at its peak torque)
        self._max_effort = EFFORT_FACTOR * configured.actuators.max_torque
        # [rad/s] a move between two samples faster than this is no drive's
        self._max_step_speed = EFFORT_FACTOR * DriveLimits.from_parameters(
            configured.actuators).max_speed
        self._rate: Optional[float] = None  # samples per second, learned from the stream
        self.estimator = RecursiveLeastSquares(self.base.size, 1.0)
        # (time [s], rows, efforts, estimator.added when held): folded in when it ages out
        self.holdout: Deque[Tuple[float, np.ndarray, np.ndarray, int]] = deque()
        self._raw: Deque[Tuple[float, float, float, float, float]] = deque(maxlen=3)
        # The window of the last 2 half_window + 1 rows, a ring: row k of the window in
        # time order is at (_next + k) % size once full. Per row: its time [s], the base
        # rows of both actuators, the two efforts [N m] and the two rates [rad/s].
        size = 2 * settings.half_window + 1
        n = self.base.size
        self._times = np.zeros(size)
        self._rows = np.zeros((size, 2 * n))
        self._values = np.zeros((size, 4))  # efforts, rates
        self._next = 0  # where the next row goes
        self._filled = 0  # rows in the window
        self._base_index = np.array(self.base.base)
        k = np.arange(-settings.half_window, settings.half_window + 1)
        kernel = np.exp(-0.5 * (k / (settings.half_window / 4.0)) ** 2)
        self._kernel = kernel / kernel.sum()
        # The kernel for each position of the oldest row in the ring: the filter is one
        # product, whatever the ring's rotation.
        self._kernels = np.stack([np.roll(self._kernel, i) for i in range(size)])
        # The effort noise (white per sample) through the kernel, every decimation-th row:
        # its autocorrelation at the rows' lags tells how many rows one independent one spans.
        h = self._kernel
        lags = range(settings.decimation, size, settings.decimation)
        self.estimator.correlation = 1.0 + 2.0 * sum(
            float(h[lag:] @ h[:-lag]) for lag in lags) / float(h @ h)
        self.samples = 0  # taken
        self.dropped = 0  # not finite, or late or repeated (back by max_gap at most)
        self.restarts = 0  # samples back by more than max_gap: the stream started over
        self.fitted = 0
        self.held = 0
        self._count = 0
        self._last_t: Optional[float] = None
        self._next_update: Optional[float] = None
        self.last_estimate: Optional[Estimate] = None
        self.last_decision: Optional[Decision] = None
        self.applied = 0
        self.refused = 0
        self.changes = 0  # plant changes detected

    # ---------------------------------------------------------------------------------------

    def add(self, t: float, q: Sequence[float], qd: Sequence[float], tau: Sequence[float],
            ext: Sequence[float] = (0.0, 0.0)) -> Optional[Decision]:
        """Take one sample; return a decision when one is due, else None.

        t [s]; q, qd: the actuator angles [rad] and rates [rad/s] (the rates are not used:
        the drive's estimate lags); tau: the delivered efforts [N m]; ext: the actuator
        torques of the known external load [N m].
        """
        values = (t, q[0], q[1], tau[0] - ext[0], tau[1] - ext[1])
        last = self._last_t
        if not all(math.isfinite(x) for x in values) or (
                last is not None and not t > last and last - t <= self.settings.max_gap) or (
                not max(abs(tau[0]), abs(tau[1])) <= self._max_effort):
            # Not finite, a late or repeated sample of the stream, or an effort no drive
            # delivers (a glitch: fitted, it would hold the estimator off for its memory).
            self.dropped += 1
            return None
        if last is not None and 0.0 < t - last <= self.settings.max_gap and self._raw:
            _, a0, b0, _, _ = self._raw[-1]
            if not max(abs(q[0] - a0), abs(q[1] - b0)) <= self._max_step_speed * (t - last):
                # Farther from the last sample than the drives move in the time: a glitch
                # (its accelerations would hold the estimator off). A lasting offset is
                # taken up max_gap later, as a gap.
                self.dropped += 1
                return None
        if last is not None and not t > last:
            # Back by more than max_gap: the stream started over (a replay restarted, another
            # time base); dropping it for ever would blind the identifier after one sample
            # stamped far ahead. The held-out set and the schedule are of the old times.
            self.restarts += 1
            self.holdout.clear()
            self._next_update = None
        if last is not None and not 0.0 < t - last <= self.settings.max_gap:
            self._raw.clear()
            self._filled = 0
        self._last_t = t
        self.samples += 1
        self._raw.append(values)
        s = self.settings
        if len(self._raw) == 3:
            self._row()
            if self._filled == len(self._times):
                self._count += 1
                if self._count % s.decimation == 0:
                    self._take_middle()
        if self._next_update is None:
            self._next_update = t + s.update_period
        if t >= self._next_update:
            self._next_update = t + s.update_period
            return self.decide()
        return None

    def _row(self) -> None:
        # The regressor of the middle of the last three samples: its position, the central
        # difference rate and the second difference acceleration (uneven times allowed).
        (t0, a0, b0, _, _), (t1, a1, b1, u1, v1), (t2, a2, b2, u2, v2) = self._raw
        h0, h1 = t1 - t0, t2 - t1
        w1, w2 = (a2 - a0) / (h0 + h1), (b2 - b0) / (h0 + h1)
        c = 2.0 / (h0 + h1)
        acc = (c * ((a2 - a1) / h1 - (a1 - a0) / h0), c * ((b2 - b1) / h1 - (b1 - b0) / h0))
        q, qd, qdd = actuator_motion_point((a1, b1), (w1, w2), acc)
        r1, r2 = idf.regressor_rows(q, qd, qdd, self.gravity)
        tanh, vs = math.tanh, idf.COULOMB_SPEED
        f1, f2 = tanh(w1 / vs), tanh(w2 / vs)
        r1 += [w1, 0.0, f1, 0.0]
        r2 += [0.0, w2, 0.0, f2]
        c = self.settings.effort_alignment
        i = self._next
        n = len(self._base_index)
        row = self._rows[i]
        both = np.array((r1, r2))[:, self._base_index]
        row[:n], row[n:] = both[0], both[1]
        self._times[i] = t1
        self._values[i] = (u1 + c * (u2 - u1), v1 + c * (v2 - v1), w1, w2)
        self._next = (i + 1) % len(self._times)
        self._filled = min(self._filled + 1, len(self._times))

    def _take_middle(self) -> None:
        # The window's rows and efforts low-passed by one Gaussian: the regressor is linear
        # in the parameters, so the filtered torque is the filtered regressor times them
        # (filtering the motion first and then building the regressor is not: the Coulomb
        # tanh and the rate products are not linear in the motion).
        oldest = self._next  # the window is full: the oldest row is the next overwritten
        h = self._kernels[oldest]
        rows = (h @ self._rows).reshape(2, -1)
        tau = h @ self._values[:, :2]
        band = self.settings.reversal_band
        low, high = self._values[:, 2:].min(axis=0), self._values[:, 2:].max(axis=0)
        for a in range(2):
            if low[a] < band and high[a] > -band:  # a reversal or near rest
                rows[a, :] = math.nan
                tau[a] = math.nan
        size = len(self._times)
        self._use(float(self._times[(oldest + size // 2) % size]), rows, tau)

    def _use(self, t: float, rows: np.ndarray, tau: np.ndarray) -> None:
        # A filtered sample (time [s], base rows (2, n), efforts [N m]): held out or fitted.
        s = self.settings
        block = int(math.floor(t / s.holdout_block))
        if block % s.holdout_every == s.holdout_every - 1:
            self.holdout.append((t, rows, tau, self.estimator.added))
            self.held += 1
            while self.holdout and self.holdout[0][0] < t - s.holdout_span:
                # No longer held out: fitted now, at the weight it would have had (what the
                # gate judges is never fitted on the data it is judged on).
                _, old_rows, old_tau, then = self.holdout.popleft()
                self._fit(old_rows, old_tau, self.estimator.added - then)
            return
        size = len(self._times)
        first, last = self._times[self._next], self._times[(self._next - 1) % size]
        if self._rate is None and last > first:
            # Forgetting per fitted sample from the memory [s] and the fitted rate.
            rate = (size - 1) / (last - first) / s.decimation
            self._rate = rate
            self.estimator.forgetting = math.exp(-1.0 / (s.memory * rate))
        self._fit(rows, tau)

    def _fit(self, rows: np.ndarray, tau: np.ndarray, age: Optional[int] = None) -> None:
        # One filtered sample to the estimator: now, or late (a held-out one, `age` samples
        # fitted since) at the weight the forgetting would have left it.
        keep = np.isfinite(tau)
        if not keep.any():
            return
        if age is None:
            taken = self.estimator.add(rows[keep], tau[keep])
        else:
            taken = self.estimator.add_aged(rows[keep], tau[keep],
                                            self.estimator.forgetting ** age)
        if taken:
            self.fitted += 1

    def _detect_change(self) -> bool:
        # The plant changed (a payload step) when the parameters in force predict the latest
        # change_window s of held-out data change_ratio times worse than the older ones:
        # what the estimator and the held-out set remember of the old plant is discounted,
        # the held-out rows before the change dropped.
        s = self.settings
        if len(self.holdout) < 4:
            return False
        t_end = self.holdout[-1][0]
        beta = self.base.beta(self.in_force)
        recent = [h for h in self.holdout if h[0] > t_end - s.change_window]
        older = [h for h in self.holdout if h[0] <= t_end - s.change_window]
        if len(recent) < 25 or len(older) < 25:
            return False

        def rms(rows):
            y, tau = _finite_rows(rows)
            return math.sqrt(float(np.mean((tau - y @ beta) ** 2))) if tau.size else 0.0

        if not rms(recent) > s.change_ratio * rms(older):
            return False
        self.changes += 1
        self.in_force_precision = None  # its certainty was of the old plant
        self.estimator.info *= s.change_discount
        self.estimator.rhs *= s.change_discount
        self.estimator.energy *= s.change_discount
        self.estimator.weight *= s.change_discount
        while self.holdout and self.holdout[0][0] <= t_end - s.change_window:
            self.holdout.popleft()
        return True

    def decide(self) -> Decision:
        """Estimate now and judge the estimate against the parameters in force."""
        self._detect_change()
        est = self.estimator.estimate()
        self.last_estimate = est
        if self.holdout:
            y_hold = np.stack([h[1] for h in self.holdout])
            tau_hold = np.stack([h[2] for h in self.holdout])
        else:
            y_hold = np.zeros((0, 2, self.base.size))
            tau_hold = np.zeros((0, 2))
        decision = judge(est, self.base, self.in_force, self.params, y_hold, tau_hold,
                         self.settings.gate, self.in_force_precision)
        self.last_decision = decision
        if decision.accepted:
            self.applied += 1
        else:
            self.refused += 1
        return decision

    def adopt(self, decision: Decision) -> None:
        """Put an accepted decision's parameters in force (after they were applied)."""
        if not decision.accepted or decision.theta is None or decision.params is None:
            raise InputError('only an accepted decision can be adopted')
        self.in_force = np.array(decision.theta, dtype=float)
        self.params = decision.params
        self.in_force_precision = decision.precision

    def take_in_force(self, params: WristParameters) -> None:
        """Take `params` as the set in force (the feed-forward set by another; friction kept)."""
        self.in_force = full_theta(params, self.friction)
        self.params = params
        self.in_force_precision = None

    def rollback(self) -> None:
        """Put the configured parameters back in force (the estimator keeps its data)."""
        self.in_force = self.configured_theta.copy()
        self.params = self.configured
        self.in_force_precision = None

    def prediction(self, theta: Optional[np.ndarray] = None) -> float:
        """Return the held-out relative RMS torque error of theta (default: in force) [-]."""
        y, tau = _finite_rows(self.holdout)
        if not tau.size:
            return math.nan
        beta = self.base.beta(self.in_force if theta is None else theta)
        return math.sqrt(float(np.mean((tau - y @ beta) ** 2)) / float(np.mean(tau ** 2)))

    @property
    def friction(self) -> Tuple[float, ...]:
        """The gear friction in force (FRICTION_NAMES order)."""
        return tuple(float(x) for x in self.in_force[idf.N_PARAMS:N_FULL])
