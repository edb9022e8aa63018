"""The drive envelope's checks against a plain second method (acos of the FK tilt, isfinite)."""

import math

from hypothesis import HealthCheck, assume, given, settings, strategies as st

from orthowrist_ros.interface import BEYOND_BOUND, NON_FINITE, OUTSIDE_WORKSPACE, Refusal
from orthowrist_ros.model.drive_envelope import _within, DriveEnvelope
from orthowrist_ros.model.kinematics import actuator_tilt

ENVELOPE = DriveEnvelope(math.radians(75.0), 0.05, 0.15, 21.3, 2000.0, 34.0, 74.0)
ANY = st.one_of(st.floats(-4.0, 4.0), st.floats(allow_nan=True, allow_infinity=True),
                st.sampled_from([0.0, -0.0, 1e-300, 1e308, -1e308, 21.3, -21.3, 2000.0]))


def _reference_command_kind(e, q, qd, tau, qdd, step):
    # The checks written plainly, in the same order (the kinds only).
    if not all(math.isfinite(x) for x in (*q, *qd, *tau)):
        return NON_FINITE
    if (actuator_tilt(*q) > e.max_tilt + e.command_margin
            or not all(abs(x) < math.pi / 2 for x in q)):
        return OUTSIDE_WORKSPACE
    if any(abs(w) > e.max_rate for w in qd):
        return BEYOND_BOUND
    if step is not None and any(not abs(w) <= e.max_rate for w in step):
        return BEYOND_BOUND
    if qdd is not None and any(not abs(a) <= e.max_acceleration for a in qdd):
        return BEYOND_BOUND
    return None


def _near_cone(q, bound):
    return abs(actuator_tilt(*q) - bound) < 1e-9 if all(map(math.isfinite, q)) else False


@settings(max_examples=3000, deadline=None)
@given(st.floats(-3.2, 3.2), st.floats(-3.2, 3.2), st.floats(0.05, 3.1))
def test_cone_test_on_cosines_agrees_with_the_fk_tilt(q1, q2, bound):
    # A cone below 90 deg holds only the branch |q| < pi/2 ((pi, pi) also points down).
    assume(abs(actuator_tilt(q1, q2) - bound) > 1e-9)
    branch = bound >= math.pi / 2 or (abs(q1) < math.pi / 2 and abs(q2) < math.pi / 2)
    assert _within(q1, q2, math.cos(bound)) == (actuator_tilt(q1, q2) <= bound and branch)


# Most random pairs fall outside the cone and are assumed away: that filtering is the test's.
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.floats(-1.6, 1.6), st.floats(-1.6, 1.6), st.floats(-1.6, 1.6), st.floats(-1.6, 1.6),
       st.floats(0.0, 1.0), st.floats(0.05, 1.55))
def test_the_cone_is_convex_in_actuator_space(a1, a2, b1, b2, s, bound):
    # What the rejoin's blend relies on: a point between two points inside is inside.
    cos_bound = math.cos(bound)
    assume(_within(a1, a2, cos_bound) and _within(b1, b2, cos_bound))
    q1, q2 = (1.0 - s) * a1 + s * b1, (1.0 - s) * a2 + s * b2
    assert _within(q1, q2, cos_bound) or actuator_tilt(q1, q2) <= bound + 1e-12


@settings(max_examples=3000, deadline=None)
@given(st.lists(ANY, min_size=6, max_size=6), st.none() | st.lists(ANY, min_size=2, max_size=2),
       st.none() | st.lists(ANY, min_size=2, max_size=2))
def test_command_reason_gives_the_kind_of_the_plain_checks(values, qdd, step):
    q, qd, tau = values[0:2], values[2:4], values[4:6]
    assume(not _near_cone(q, ENVELOPE.max_tilt + ENVELOPE.command_margin))
    found = ENVELOPE.command_reason(q, qd, tau, qdd, step)
    expected = _reference_command_kind(ENVELOPE, q, qd, tau, qdd, step)
    assert (found and found.kind) == expected, found
    if found is not None:
        assert isinstance(found, Refusal) and found  # a text naming the value


@settings(max_examples=3000, deadline=None)
@given(st.lists(ANY, min_size=4, max_size=4))
def test_state_reason_agrees_with_the_plain_checks(values):
    q, qd = values[0:2], values[2:4]
    assume(not _near_cone(q, ENVELOPE.max_tilt + ENVELOPE.state_margin))
    plain = (not all(map(math.isfinite, values))
             or actuator_tilt(*q) > ENVELOPE.max_tilt + ENVELOPE.state_margin
             or not all(abs(x) < math.pi / 2 for x in q)
             or any(abs(w) > ENVELOPE.max_state_rate for w in qd))
    assert (ENVELOPE.state_reason(q, qd) is not None) == plain


def test_the_singularity_and_the_cone_edge():
    # |s1 s2| = 1: the parallel singularity, outside any cone; the edge itself is inside.
    assert ENVELOPE.state_reason((math.pi / 2, math.pi / 2), (0.0, 0.0)) is not None
    edge = ENVELOPE.max_tilt + ENVELOPE.command_margin
    assert ENVELOPE.command_reason((edge - 1e-9, 0.0), (0.0, 0.0), (0.0, 0.0)) is None
    assert ENVELOPE.command_reason((edge + 1e-9, 0.0), (0.0, 0.0), (0.0, 0.0)).kind == \
        OUTSIDE_WORKSPACE
    assert ENVELOPE == DriveEnvelope(math.radians(75.0), 0.05, 0.15, 21.3, 2000.0, 34.0, 74.0)
