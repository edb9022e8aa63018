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
