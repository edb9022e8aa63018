"""The upstream command envelope against the same checks written plainly (second method)."""

import math

from hypothesis import assume, given, settings, strategies as st

from orthowrist_ros.interface import (
    BEYOND_BOUND, INCONSISTENT, NON_FINITE, OUTSIDE_WORKSPACE, Refusal)
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.command_envelope import (
    CommandBounds, CONSISTENCY_TOLERANCE, joint_command_reason)

BOUNDS = CommandBounds(math.radians(75.0), 12.8, 1e4)
ANY = st.one_of(st.floats(-3.0, 3.0), st.floats(allow_nan=True, allow_infinity=True),
                st.sampled_from([0.0, 12.8, -12.8, 1e4, 1e308]))


def _plain_kind(q, qd, qdd, bounds):
    # The documented checks in their order, through the general IK (tool direction).
    if not all(math.isfinite(x) for x in (*q, *qd, *qdd)):
        return NON_FINITE
    if not (abs(q[0]) < math.pi / 2 and abs(q[1]) < math.pi / 2) \
            or kin.actuator_tilt(q[0], q[1]) >= bounds.max_tilt:
        return OUTSIDE_WORKSPACE
    for i in range(2):
        if abs(qd[i]) > bounds.max_rate or abs(qdd[i]) > bounds.max_acceleration:
            return BEYOND_BOUND
    full = kin.actuator_motion_point((q[0], q[1]), (qd[0], qd[1]), (qdd[0], qdd[1]))
    for got, want in zip((q, qd, qdd), full):
        for j in (2, 3):
            if abs(got[j] - want[j]) > CONSISTENCY_TOLERANCE * (1.0 + abs(want[j])):
                return INCONSISTENT
    return None


def _ik_command(q1, q2, w1, w2, a1, a2):
    return kin.actuator_motion_point((q1, q2), (w1, w2), (a1, a2))


@settings(max_examples=1500, deadline=None)
@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-15.0, 15.0),
       st.floats(-15.0, 15.0), st.floats(-2e4, 2e4), st.floats(-2e4, 2e4),
       st.sampled_from([None, 0, 1, 2]), st.sampled_from([2, 3]), st.floats(-1e-3, 1e-3))
def test_consistent_commands_and_perturbed_ones_agree_with_the_plain_checks(
        q1, q2, w1, w2, a1, a2, which, joint, error):
    q, qd, qdd = (list(x) for x in _ik_command(q1, q2, w1, w2, a1, a2))
    if which is not None:
        (q, qd, qdd)[which][joint] += error
    near = [abs(x[j] - y[j]) for x, y in zip((q, qd, qdd), _ik_command(q1, q2, w1, w2, a1, a2))
            for j in (2, 3)]
    # Away from the tolerance's edge and the cone's, where rounding may decide either way.
    assume(all(abs(d - CONSISTENCY_TOLERANCE * (1 + abs(v))) > 1e-9
               for d, v in zip(near, [x[j] for x in (q, qd, qdd) for j in (2, 3)])))
    assume(abs(kin.actuator_tilt(q1, q2) - BOUNDS.max_tilt) > 1e-9)
    found = joint_command_reason(q, qd, qdd, BOUNDS)
    assert (found and found.kind) == _plain_kind(q, qd, qdd, BOUNDS), found


@settings(max_examples=1500, deadline=None)
@given(st.lists(ANY, min_size=12, max_size=12))
def test_any_values_get_the_kind_of_the_plain_checks(values):
    q, qd, qdd = values[0:4], values[4:8], values[8:12]
    if all(math.isfinite(x) for x in q[:2]) and max(abs(q[0]), abs(q[1])) < math.pi / 2:
        assume(abs(kin.actuator_tilt(q[0], q[1]) - BOUNDS.max_tilt) > 1e-9)
    found = joint_command_reason(q, qd, qdd, BOUNDS)
    assert (found and found.kind) == _plain_kind(q, qd, qdd, BOUNDS), found
    if found is not None:
        assert isinstance(found, Refusal) and found
