"""A trajectory sampled at a fixed rate as `tool_setpoint` carries it, vectorised (wrist_base).

For the analyses, the bags made from the model and the tests: the terminal orientation and its
rates come from terminal_orientation.terminal_motion, as the nodes' per-sample path computes them.
"""

import math
from typing import NamedTuple

import numpy as np

from .terminal_orientation import matrix_to_quaternion, terminal_motion
from .tool_trajectory import ToolTrajectory
from ..errors import InputError


class SetpointTable(NamedTuple):
    """A trajectory sampled at a fixed rate, as `tool_setpoint` carries it (wrist_base)."""

    time: np.ndarray  # (N,) [s] from the trajectory start
    quaternion: np.ndarray  # (N, 4) terminal orientation (x, y, z, w)
    angular_velocity: np.ndarray  # (N, 3) [rad/s]
    angular_acceleration: np.ndarray  # (N, 3) [rad/s^2]
    tool_tip: np.ndarray  # (N, 3) [m], L v
    direction: np.ndarray  # (N, 3) v


def setpoint_table(trajectory: ToolTrajectory, rate: float,
                   tool_length: float) -> SetpointTable:
    """Sample `trajectory` at `rate` [Hz] from 0 to its end (inclusive), vectorised."""
    if not (math.isfinite(rate) and rate > 0.0):
        raise InputError(f'set-point rate must be positive, got {rate} Hz')
    n = int(math.floor(trajectory.duration * rate + 1e-9)) + 1
    t = np.arange(n) / rate
    if t[-1] < trajectory.duration:
        t = np.append(t, trajectory.duration)
    v, vd, vdd = trajectory.sample(t)
    rot, w, a = terminal_motion(v, vd, vdd)
    return SetpointTable(t, matrix_to_quaternion(rot), w, a, tool_length * v, v)
