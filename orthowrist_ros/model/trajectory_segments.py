"""JTC's interpolation between two trajectory points: linear, cubic or quintic segments.

As joint_trajectory_controller's Trajectory::interpolate_between_points: linear when either
point has no velocities, cubic with velocities, quintic with velocities and accelerations at
both ends (model/joint_trajectory.py plays and checks them). Plain numpy, no ROS.
"""

from typing import Sequence

import numpy as np


def segment_coefficients(a, b, duration: float) -> np.ndarray:
    """Polynomial coefficients (6, 2) of the segment from a to b over duration [s], as JTC.

    a, b: joint_trajectory.TrajectoryPoint (positions, velocities, accelerations of the two
    actuators, each a pair or empty).

    Linear when either point has no velocities, cubic with velocities, quintic with velocities
    and accelerations at both ends; position p(tau) = sum_k c[k] tau^k from a's time.
    """
    return segments_coefficients([a], [b], [duration])[0]


def segments_coefficients(starts: Sequence, ends: Sequence, durations: Sequence[float]
                          ) -> np.ndarray:
    """segment_coefficients of many segments at once: (S, 6, 2), from starts[s] to ends[s].

    durations [s], one a segment. A huge or tiny duration overflows to inf or NaN (numpy,
    no exception; JointTrajectory.check refuses such a segment by name).
    """
    n = len(durations)

    def rows(points, field):
        return np.array([getattr(p, field) or (0.0, 0.0) for p in points], float).reshape(n, 2)

    def both(field):
        return np.array([bool(getattr(a, field)) and bool(getattr(b, field))
                         for a, b in zip(starts, ends)], bool).reshape(n)

    pa, pb = rows(starts, 'positions'), rows(ends, 'positions')
    va, vb = rows(starts, 'velocities'), rows(ends, 'velocities')
    aa, ab = rows(starts, 'accelerations'), rows(ends, 'accelerations')
    has_velocity = both('velocities')
    has_acceleration = has_velocity & both('accelerations')
    T = np.asarray(durations, float).reshape(n, 1)
    moving = T[:, 0] != 0.0
    c = np.zeros((n, 6, 2))
    c[:, 0] = pa
    lin = ~has_velocity & moving
    c[lin, 1] = ((pb - pa) / T)[lin]
    c[has_velocity, 1] = va[has_velocity]
    cub = has_velocity & ~has_acceleration & moving
    c[cub, 2] = ((-3.0 * pa + 3.0 * pb - 2.0 * va * T - vb * T) / T ** 2)[cub]
    c[cub, 3] = ((2.0 * pa - 2.0 * pb + va * T + vb * T) / T ** 3)[cub]
    c[has_acceleration, 2] = 0.5 * aa[has_acceleration]
    qui = has_acceleration & moving
    T2 = T * T
    c[qui, 3] = ((-20.0 * pa + 20.0 * pb - 3.0 * aa * T2 + ab * T2 - 12.0 * va * T
                  - 8.0 * vb * T) / (2.0 * T ** 3))[qui]
    c[qui, 4] = ((30.0 * pa - 30.0 * pb + 3.0 * aa * T2 - 2.0 * ab * T2 + 16.0 * va * T
                  + 14.0 * vb * T) / (2.0 * T ** 4))[qui]
    c[qui, 5] = ((-12.0 * pa + 12.0 * pb - aa * T2 + ab * T2 - 6.0 * va * T
                  - 6.0 * vb * T) / (2.0 * T ** 5))[qui]
    return c
