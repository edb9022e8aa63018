"""The per-set-point (float) trajectory path returns exactly what the batch path returns."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.terminal_orientation import terminal_point_of_direction
from orthowrist_ros.model.limits import JointLimits, RampLimits
from orthowrist_ros.model.moves import point_to_point, Sequence_, waypoints
from orthowrist_ros.model.path_laws import traj_one, traj_two
from orthowrist_ros.model.setpoint_tables import setpoint_table


def _plans():
    ramp = RampLimits(5.0, 250.0)
    two = traj_two(0.15, math.radians(45.0), 1.0, 1.0, ramp)
    yield two
    yield traj_two(0.1, math.radians(20.0), 0.5, 0.3)
    yield traj_one(0.15, 1.0, 'intended', ramp)
    yield traj_one(0.15, 1.0, 'literal')
    move = point_to_point((0.0, 0.0, -1.0), two.sample_point(0.0)[0])
    yield Sequence_([move, two], name='approach + Traj II')
    yield waypoints([(0.0, 0.0, -1.0), (0.5, 0.0, -math.sqrt(0.75)),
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


# Point-to-point moves: JointMove.sample_point is forward_motion's arithmetic on floats
# (kinematics.forward_motion_values), not a numpy evaluation of one sample (60 - 100 us a
# tick). Bit for bit it rests on numpy's sin and cos being the C library's, checked here.

def _direction(tilt, azimuth):
    return (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
            -math.cos(tilt))


TILT, AZIMUTH = st.floats(0.0, 1.2), st.floats(-math.pi, math.pi)


def test_numpys_sin_and_cos_are_the_c_librarys_over_the_actuator_range():
    # The premise of the float moves' bit equality: should a numpy build (e.g. SIMD kernels)
    # round sin or cos otherwise, this names the cause of the bit tests' failures.
    q = np.random.default_rng(3).uniform(-1.6, 1.6, 200_000)
    assert np.sin(q).tolist() == [math.sin(x) for x in q.tolist()]
    assert np.cos(q).tolist() == [math.cos(x) for x in q.tolist()]


@settings(max_examples=200, deadline=None)
@given(TILT, AZIMUTH, TILT, AZIMUTH, st.floats(0.5, 10.0), st.floats(5.0, 200.0),
       st.floats(100.0, 5000.0), st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8))
def test_a_random_move_samples_bit_for_bit_as_the_batch(
        tilt0, az0, tilt1, az1, velocity, acceleration, jerk, fractions):
    start, goal = _direction(tilt0, az0), _direction(tilt1, az1)
    move = point_to_point(start, goal, JointLimits(velocity, acceleration, jerk))
    t = np.array([f * move.duration for f in fractions] + [0.0, move.duration, -1.0,
                                                           move.duration + 1.0])
    v, vd, vdd = move.sample(t)
    for i, ti in enumerate(t.tolist()):
        # repr: float for float, exact (-0.0 apart from 0.0).
        assert repr(move.sample_point(ti)) == repr(
            (tuple(v[i].tolist()), tuple(vd[i].tolist()), tuple(vdd[i].tolist())))
    # FK of the IK of the ends: the float FK returns the directions the move was planned from
    # (a few ulps); the move starts and ends there, at rest, to ruckig's end precision (its
    # tiny moves, 1e-7 rad, end up to ~1e-8 rad off their target; larger ones ~1e-14).
    for ti, want in ((0.0, start), (move.duration, goal)):
        q = kin.inverse_kinematics(np.array([want]))[0]
        fk = kin.forward_motion_values(q[0], q[1], 0.0, 0.0, 0.0, 0.0)
        assert np.allclose(fk[0], want, rtol=0.0, atol=1e-15) and fk[1:] == ((0.0,) * 3,) * 2
        pv, pvd, pvdd = move.sample_point(ti)
        assert np.allclose(pv, want, rtol=0.0, atol=1e-7)
        assert np.allclose(pvd, 0.0, rtol=0.0, atol=1e-12)
        assert np.allclose(pvdd, 0.0, rtol=0.0, atol=1e-9)


def test_a_moves_setpoint_table_is_what_the_node_publishes():
    # setpoint_table (batch, the recorded reference) against the node's per-tick path:
    # sample_point, then terminal_point_of_direction (the encoded orientation and motion).
    move = point_to_point((0.0, 0.0, -1.0), _direction(0.9, 2.0), JointLimits())
    table = setpoint_table(move, 1000.0, 0.15)
    for i, ti in enumerate(table.time.tolist()):
        v, vd, vdd = move.sample_point(ti)
        assert v == tuple(table.direction[i].tolist())
        quat, w, dw = terminal_point_of_direction(v, vd, vdd)
        assert np.allclose(quat, table.quaternion[i], rtol=0.0, atol=1e-14)
        assert np.allclose(w, table.angular_velocity[i], rtol=0.0, atol=1e-12)
        assert np.allclose(dw, table.angular_acceleration[i], rtol=0.0, atol=1e-9)
    assert np.allclose(kin.forward_kinematics(kin.inverse_kinematics(table.direction)[:, :2]),
                       table.direction, rtol=0.0, atol=1e-14)
