"""What motor_node reports of its drives: saturation counts, peaks, RMS torque, per period.

Counts since configure (`torque_saturated`, `speed_limited`, substeps) and, between two
diagnostics reports, the peak delivered torque [N m] and speed [rad/s] and the substeps
saturated; the RMS of the delivered torque over a sliding window of set-point time [s].
"""

from typing import List


from ..model.actuators import DriveLimits
from ..model.rms_window import RmsPair
from ..model.kinematics import ACTUATOR_NAMES
from ..interface import ERROR, OK, WARN
from .diagnostics import status, Status


class DriveStatistics:
    """Per-actuator saturation counts, period peaks and the RMS torque of the two drives."""

    def __init__(self, rms_window: float) -> None:
        """Start empty, with an RMS window of `rms_window` s."""
        self.torque_saturated = [0, 0]  # substeps since configure
        self.speed_limited = [0, 0]
        self.rms = RmsPair(rms_window)
        self._peak = [0.0, 0.0]
        self._speed = [0.0, 0.0]
        self._sat = [0, 0]
        self._lim = [0, 0]
        # What each kind of count adds to: this period's and the total (lists kept, not rebound).
        self._counts = ((self._sat, self.torque_saturated), (self._lim, self.speed_limited))

    def add_step(self, torque_saturated, speed_limited) -> None:
        """Count one simulator advance's saturated and speed-limited substeps per actuator."""
        s1, s2 = torque_saturated
        l1, l2 = speed_limited
        if s1 or s2 or l1 or l2:  # else nothing to count: the usual advance stops here
            for counts, (a1, a2) in zip(self._counts, (torque_saturated, speed_limited)):
                for count in counts:
                    count[0] += a1
                    count[1] += a2

    def add_state(self, t: float, torques, speeds) -> None:
        """Take a published state at time t [s]: delivered torques [N m], rates [rad/s]."""
        tau1, tau2 = torques
        w1, w2 = speeds
        self.rms.add(t, tau1, tau2)
        peak, speed = self._peak, self._speed
        # Unrolled over the two actuators (once per published state).
        if abs(tau1) > peak[0]:
            peak[0] = abs(tau1)
        if abs(tau2) > peak[1]:
            peak[1] = abs(tau2)
        if abs(w1) > speed[0]:
            speed[0] = abs(w1)
        if abs(w2) > speed[1]:
            speed[1] = abs(w2)

    def statuses(self, name: str, limits: DriveLimits) -> List[Status]:
        """Return the torque, torque_rms and speed statuses per actuator; start a new period."""
        out = []
        rms_values = self.rms.values
        for i, act in enumerate(ACTUATOR_NAMES):
            peak, sat = self._peak[i], self._sat[i]
            out.append(status(
                f'{name}: {act} torque', ERROR if sat else OK,
                f'torque saturated at {limits.max_torque:.4g} N m' if sat
                else 'torque within limits',
                {'value': peak, 'limit': limits.max_torque,
                 'margin': limits.max_torque - peak, 'saturated_substeps': sat,
                 'saturated_substeps_total': self.torque_saturated[i], 'unit': 'N m'}))
            rms = rms_values[i]
            over = rms > limits.continuous_torque
            out.append(status(
                f'{name}: {act} torque_rms', WARN if over else OK,
                'RMS torque above the continuous rating' if over
                else 'RMS torque within the continuous rating',
                {'value': rms, 'limit': limits.continuous_torque,
                 'margin': limits.continuous_torque - rms, 'unit': 'N m'}))
            speed, lim = self._speed[i], self._lim[i]
            level = (ERROR if lim or speed > limits.max_speed
                     else WARN if speed > limits.nominal_speed else OK)
            out.append(status(
                f'{name}: {act} speed', level,
                'speed limited at max speed' if level == ERROR
                else 'speed above nominal' if level == WARN else 'speed within limits',
                {'value': speed, 'limit': limits.max_speed,
                 'margin': limits.max_speed - speed, 'warn_limit': limits.nominal_speed,
                 'speed_limited_substeps': lim,
                 'speed_limited_substeps_total': self.speed_limited[i], 'unit': 'rad/s'}))
            self._peak[i] = self._speed[i] = 0.0
            self._sat[i] = self._lim[i] = 0
        return out
