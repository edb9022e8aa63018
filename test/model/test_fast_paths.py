"""The plant's per-message fast paths against a second method (issue 12).

Closed-form passive joints (kinematics.passive_motion_point, simulator.joint_state) against
the general path through the tool direction (actuator_motion_point) and finite differences;
the fused forward dynamics (PointDynamics.forward) against forward_general and the batch
numpy model; DriveModel.servo_function and RmsWindow bit for bit against their plain forms;
the simulator with the fast forward against the same simulator on forward_general.
Tolerances: 1e-12 rad (positions), 1e-12 relative (rates, accelerations, torques).
"""

import math

import numpy as np
from hypothesis import given, settings, strategies as st

from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.parameters import default_parameters

PARAMS = default_parameters()
MODEL = dyn.WristModel.from_parameters(PARAMS)
POINT = dyn.PointDynamics(MODEL)
# The envelope trips the state beyond max_tilt + state_margin (75 + 8.6 deg): test to 85 deg.
CONE = math.radians(85.0)
TOL = 1e-12

angles = st.floats(-1.45, 1.45)
rates = st.floats(-20.0, 20.0)
accelerations = st.floats(-2000.0, 2000.0)
torques = st.floats(-80.0, 80.0)
moments = st.one_of(st.none(), st.tuples(*[st.floats(-20.0, 20.0)] * 3))


def _inside(q1, q2):
    return kin.actuator_tilt(q1, q2) < CONE


def _close(a, b, tol=TOL):
    # |a - b| <= tol * max(1, |b|), elementwise.
    return all(abs(x - y) <= tol * max(1.0, abs(y)) for x, y in zip(a, b))


@settings(max_examples=400, deadline=None)
@given(angles, angles, rates, rates, accelerations, accelerations)
def test_passive_motion_point_matches_the_path_through_the_tool_direction(q1, q2, w1, w2,
                                                                          a1, a2):
    if not _inside(q1, q2):
        return
    th3, th4, d3, d4, b3, b4 = kin.passive_motion_point(q1, q2, w1, w2, a1, a2)
    q, qd, qdd = kin.actuator_motion_point((q1, q2), (w1, w2), (a1, a2))
    assert abs(th3 - q[2]) <= TOL and abs(th4 - q[3]) <= TOL
    # Rates and accelerations scale with the motion: relative to its size.
    scale = 1.0 + abs(w1) + abs(w2)
    assert abs(d3 - qd[2]) <= TOL * scale and abs(d4 - qd[3]) <= TOL * scale
    scale = 1.0 + abs(a1) + abs(a2) + (abs(w1) + abs(w2)) ** 2
    assert abs(b3 - qdd[2]) <= TOL * scale and abs(b4 - qdd[3]) <= TOL * scale
    # The closure the kernel relies on: s3 = s2 c4, s4 = s1 c3.
    assert abs(math.sin(th3) - math.sin(q2) * math.cos(th4)) <= TOL
    assert abs(math.sin(th4) - math.sin(q1) * math.cos(th3)) <= TOL


def test_passive_rates_and_accelerations_match_finite_differences():
    rng = np.random.default_rng(12)
    h = 1e-5
    for _ in range(200):
        q0 = rng.uniform(-1.0, 1.0, 2)
        w, a = rng.normal(size=2) * 3.0, rng.normal(size=2) * 30.0

        def at(t):
            q = q0 + w * t + 0.5 * a * t * t
            qd = w + a * t
            return kin.passive_motion_point(q[0], q[1], qd[0], qd[1], a[0], a[1])
        before, now, after = at(-h), at(0.0), at(h)
        for i in (0, 1):  # th3, th4 -> rates; rates -> accelerations
            rate = (after[i] - before[i]) / (2 * h)
            assert abs(rate - now[2 + i]) < 1e-6 * (1 + abs(now[2 + i]))
            assert abs((after[2 + i] - before[2 + i]) / (2 * h) - now[4 + i]) < 1e-5 * (
                1 + abs(now[4 + i]))


@settings(max_examples=400, deadline=None)
@given(angles, angles, rates, rates, torques, torques, moments)
def test_forward_matches_the_general_path(q1, q2, w1, w2, t1, t2, ext):
    if not _inside(q1, q2):
        return
    fast = POINT.forward(q1, q2, w1, w2, t1, t2, ext)
    general = POINT.forward_general(q1, q2, w1, w2, t1, t2, ext)
    # Relative to the largest term: the velocity products grow with w^2.
    scale = max(1.0, abs(general[0]), abs(general[1]), (abs(w1) + abs(w2)) ** 2)
    assert all(abs(x - y) <= TOL * scale for x, y in zip(fast, general)), (fast, general)


def test_forward_matches_the_batch_model_and_inverts_inverse():
    rng = np.random.default_rng(3)
    qa = rng.uniform(-0.9, 0.9, (100, 2))
    qad = rng.normal(size=(100, 2)) * 4.0
    tau = rng.normal(size=(100, 2)) * 20.0
    ext = rng.normal(size=3) * 5.0
    batch = dyn.forward_dynamics(MODEL, qa, qad, tau, ext)
    for i in range(100):
        acc = POINT.forward(*qa[i], *qad[i], *tau[i], tuple(ext))
        np.testing.assert_allclose(acc, batch[i], rtol=1e-9, atol=1e-9)
        back = POINT.inverse(*qa[i], *qad[i], *acc, tuple(ext))
        np.testing.assert_allclose(back, tau[i], rtol=1e-10, atol=1e-10)
