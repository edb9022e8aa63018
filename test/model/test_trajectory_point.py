"""The per-set-point (float) trajectory path returns exactly what the batch path returns."""

import math

import numpy as np
import pytest

from orthowrist_ros.model import trajectories as tr


def _plans():
    ramp = tr.RampLimits(5.0, 250.0)
    two = tr.traj_two(0.15, math.radians(45.0), 1.0, 1.0, ramp)
    yield two
    yield tr.traj_two(0.1, math.radians(20.0), 0.5, 0.3)
    yield tr.traj_one(0.15, 1.0, 'intended', ramp)
    yield tr.traj_one(0.15, 1.0, 'literal')
    move = tr.point_to_point((0.0, 0.0, -1.0), two.sample_point(0.0)[0])
    yield tr.Sequence_([move, two], name='approach + Traj II')
    yield tr.waypoints([(0.0, 0.0, -1.0), (0.5, 0.0, -math.sqrt(0.75)),
                        (0.0, 0.5, -math.sqrt(0.75))])


@pytest.mark.parametrize('plan', list(_plans()), ids=lambda p: p.name)
def test_sample_point_equals_the_batch_sample_bit_for_bit(plan):
    t = np.concatenate([np.linspace(-0.1, plan.duration + 0.1, 1201), [0.0, plan.duration]])
    v, vd, vdd = plan.sample(t)
    for i, ti in enumerate(t):
        pv, pvd, pvdd = plan.sample_point(float(ti))
        assert pv == tuple(v[i].tolist())
        assert pvd == tuple(vd[i].tolist())
        assert pvdd == tuple(vdd[i].tolist())


def test_terminal_point_of_direction_is_the_ik_and_terminal_point_bit_for_bit():
    # What trajectory_node encodes per tick: the same bits as the full IK's terminal point,
    # over random directions in the cone with random rates and accelerations, and over plans.
    from orthowrist_ros.model import kinematics as kin

    rng = np.random.default_rng(5)
    samples = []
    for _ in range(3000):
        tilt, azimuth = rng.uniform(0.0, 1.4), rng.uniform(-math.pi, math.pi)
        v = (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
             -math.cos(tilt))
        samples.append((v, tuple(rng.normal(0.0, 3.0, 3).tolist()),
                        tuple(rng.normal(0.0, 50.0, 3).tolist())))
    plan = tr.traj_two(0.15, math.radians(45.0), ramp=tr.RampLimits(5.0, 250.0))
    samples += [plan.sample_point(t) for t in np.linspace(0.0, plan.duration, 500)]
    for v, vd, vdd in samples:
        # repr: float for float, exact (-0.0 apart from 0.0).
        assert repr(tr.terminal_point_of_direction(v, vd, vdd)) == repr(kin.terminal_point(
            *kin.ik_point(v, vd, vdd)))
