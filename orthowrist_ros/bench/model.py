"""Throughput of the model: vectorised IK + inverse dynamics, and the per-sample scalar path.

A benchmark, not a test: it measures wall-clock time on the current machine. The samples are
Traj II (R = 0.15 m, gamma = 45 deg, V = 1 m/s) tool directions with their analytic
derivatives; the vectorised path is kinematics.ik_motion + dynamics.inverse_dynamics_joints,
the scalar path kinematics.ik_point + dynamics_kernel.PointDynamics.torques, one sample at a time,
as the nodes call them per message.
"""

import math
import os
import platform
import statistics
import time
from typing import Any, Dict, List, Optional

import numpy as np

from ..model import dynamics as dyn
from ..model.dynamics_kernel import PointDynamics
from ..model import kinematics as kin
from ..model.parameters import default_parameters, WristParameters
from ..model.path_laws import traj_two

BATCH_TARGET = 1.0e6  # samples/s
SCALAR_TARGET_US = 30.0  # us per sample


def _samples(n: int):
    traj = traj_two(0.15, math.radians(45.0))
    d = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    v, v1, v2 = traj.path(d)
    return v, v1 * traj.rate, v2 * traj.rate ** 2


def bench_model(params: Optional[WristParameters] = None, batch: int = 100_000,
                scalar: int = 5_000, repeats: int = 7) -> Dict[str, Any]:
    """Measure both paths; medians over `repeats` runs.

    Returns {batch_samples, batch_samples_per_s, batch_ms, scalar_samples, scalar_us_per_sample,
    scalar_ik_us, scalar_dynamics_us, repeats, targets, meets_targets, max_abs_diff_n_m (scalar
    vs batch on the scalar samples), machine}.
    """
    model = dyn.WristModel.from_parameters(params or default_parameters())
    v, vd, vdd = _samples(batch)

    def run_batch():
        q, qd, qdd = kin.ik_motion(v, vd, vdd)
        return dyn.inverse_dynamics_joints(model, q, qd, qdd)

    run_batch()  # warm-up
    batch_times: List[float] = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run_batch()
        batch_times.append(time.perf_counter() - t0)

    point = PointDynamics(model)
    sv, svd, svdd = _samples(scalar)
    items = [(tuple(a), tuple(b), tuple(c)) for a, b, c in
             zip(sv.tolist(), svd.tolist(), svdd.tolist())]
    ik_point, torques = kin.ik_point, point.torques

    def run_scalar():
        out = []
        for a, b, c in items:
            q, qd, qdd = ik_point(a, b, c)
            out.append(torques(q, qd, qdd))
        return out

    def run_ik():
        for a, b, c in items:
            ik_point(a, b, c)

    joints = [ik_point(a, b, c) for a, b, c in items]

    def run_dyn():
        for q, qd, qdd in joints:
            torques(q, qd, qdd)

    def median_us(fn):
        fn()
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return statistics.median(times) / scalar * 1e6

    scalar_us = median_us(run_scalar)
    ik_us = median_us(run_ik)
    dyn_us = median_us(run_dyn)
    q, qd, qdd = kin.ik_motion(sv, svd, svdd)
    diff = float(np.abs(np.array(run_scalar())
                        - dyn.inverse_dynamics_joints(model, q, qd, qdd)).max())
    batch_s = statistics.median(batch_times)
    rate = batch / batch_s
    return {
        'batch_samples': batch, 'batch_ms': batch_s * 1e3, 'batch_samples_per_s': rate,
        'scalar_samples': scalar, 'scalar_us_per_sample': scalar_us, 'scalar_ik_us': ik_us,
        'scalar_dynamics_us': dyn_us, 'repeats': repeats,
        'targets': {'batch_samples_per_s': BATCH_TARGET,
                    'scalar_us_per_sample': SCALAR_TARGET_US},
        'meets_targets': {'batch': rate >= BATCH_TARGET,
                          'scalar': scalar_us <= SCALAR_TARGET_US},
        'max_abs_diff_n_m': diff,
        'machine': {'python': platform.python_version(), 'numpy': np.__version__,
                    'cpus': os.cpu_count(), 'platform': platform.platform()},
    }
