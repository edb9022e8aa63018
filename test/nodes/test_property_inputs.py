"""Property-based: random messages through the real ik_node and dynamics_node, random parameters.

Every input of the two nodes (tool_setpoint, joint_commands, tool_wrench) gets random typed
messages (values from NaN to 1e308, 0 - 1000 points, names, frames, stamps up to nanosec
2^32 - 1) and random bytes (0 - 10^5), published in one private Context and spun with spin_once
until counted (bounded). Checked after each example: no exception escaped a callback (it would
end spin_once here), every published joint_commands / torque_commands is finite and inside the
envelope, and per node accepted + refused per reason == received. The examples are few and
derandomized (CI determinism); each test takes a few seconds.
"""

import functools
import math
import os
from typing import List

import pytest
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from hypothesis import given, HealthCheck, settings, strategies as st
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import (
    JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory,
    MultiDOFJointTrajectoryPoint)

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.terminal_orientation import terminal_point
from orthowrist_ros.model.command_envelope import CONSISTENCY_TOLERANCE
from orthowrist_ros.model.parameters import (
    BODY_NAMES, reasons, SPECS, WristParameters)
import builders
from orthowrist_ros.wire import codec
from orthowrist_ros.runtime import spin as runtime
from orthowrist_ros.nodes.dynamics_node import DynamicsNode, SPECS as DYNAMICS_SPECS
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.runtime.parameters import spec_reason
from orthowrist_ros.nodes.trajectory_node import SPECS as TRAJECTORY_SPECS
from orthowrist_ros.runtime.wrench_input import WRENCH_SPECS

pytestmark = pytest.mark.ros
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow, HealthCheck.data_too_large])

FLOATS = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e308, -1e308, math.pi,
                     float('nan'), float('inf'), float('-inf')]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-2.0, 2.0))
NAMES = st.one_of(st.sampled_from(['tool', 'actuator_1', 'actuator_2', 'passive_3',
                                   'passive_4', '', 'wrist']), st.text(max_size=8))
FRAMES = st.sampled_from(['wrist_base', '', 'tool0', 'x' * 300])
SEC = st.integers(-2**31, 2**31 - 1)
BAD_NANOSEC = st.one_of(st.integers(1_000_000_000, 2**32 - 1),
                        st.sampled_from([1_000_000_000, 4_000_000_000, 2**32 - 1]))
COUNTS = st.sampled_from([0, 1, 1, 1, 2, 1000])  # 1000 points: ~180 kB, oversize


@functools.lru_cache(maxsize=None)
def _huge_setpoint() -> bytes:
    # 10^5 points of the suite's shape: 18.4 MB (1.2 s to build once, 7.4 s to deserialize).
    msg = builders.new_setpoint_message()
    msg.points = [msg.points[0]] * 100_000
    return serialize_message(msg)


RAW = st.one_of(st.binary(max_size=64), st.integers(0, 100_000).map(lambda n: bytes(n)),
                st.just(None).map(lambda _: _huge_setpoint()))


SPOILS = st.lists(st.sampled_from(['frame', 'names', 'stamp', 'count', 'values', 'shape']),
                  max_size=2, unique=True)


def _stamp(msg, draw, spoils, sec=None, ns=None):
    msg.header.frame_id = draw(FRAMES) if 'frame' in spoils else 'wrist_base'
    if 'stamp' in spoils:
        # nanosec >= 1e9 at any sec, or a valid stamp in the past (out of order). A valid
        # future stamp would bind the order for the rest of the test (the drive's window
        # against the node clock is the motor's).
        if draw(st.booleans()):
            msg.header.stamp.sec, msg.header.stamp.nanosec = draw(SEC), draw(BAD_NANOSEC)
        else:
            msg.header.stamp.sec, msg.header.stamp.nanosec = draw(st.integers(-2**31, 0)), 0
    else:  # increasing, so that the stamp order lets the valid ones through
        _stamp.ns = getattr(_stamp, 'ns', 1_000_000_000) + draw(st.integers(1, 3_000_000))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(_stamp.ns, 1_000_000_000)


@st.composite
def setpoints(draw):
    """A tool_setpoint of the suite's shape, valid or spoilt in up to two ways."""
    spoils = draw(SPOILS)
    msg = MultiDOFJointTrajectory()
    _stamp(msg, draw, spoils)
    msg.joint_names = draw(st.lists(NAMES, max_size=3)) if 'names' in spoils else ['tool']
    n = draw(COUNTS) if 'count' in spoils else 1
    vals = FLOATS if 'values' in spoils else st.floats(-3.0, 3.0)
    points = []
    for _ in range(min(n, 2)):
        p = MultiDOFJointTrajectoryPoint()
        tf, vel, acc = Transform(), Twist(), Twist()
        # A unit quaternion of a direction near or beyond the cone's edge.
        a, b = draw(st.floats(-1.5, 1.5)), draw(st.floats(-1.5, 1.5))
        v = tuple(kin.forward_kinematics([[a, b]])[0])
        quat = terminal_point(*kin.ik_point(v, (0.0,) * 3, (0.0,) * 3))[0]
        tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = quat
        if 'values' in spoils and draw(st.booleans()):
            r = tf.rotation
            r.x, r.y, r.z, r.w = (draw(vals) for _ in range(4))
        tf.translation.x, tf.translation.y, tf.translation.z = (0.15 * c for c in v)
        for vec in (vel.angular, acc.angular) + (
                (tf.translation, vel.linear, acc.linear) if 'values' in spoils else ()):
            vec.x, vec.y, vec.z = (draw(vals) for _ in range(3))
        p.transforms = [tf] * (draw(st.sampled_from([0, 2])) if 'shape' in spoils else 1)
        p.velocities, p.accelerations = [vel], [acc]
        points.append(p)
    points += [MultiDOFJointTrajectoryPoint() for _ in range(n - len(points))]
    msg.points = points
    return serialize_message(msg)


@st.composite
def joint_commands(draw):
    """A joint_commands of consistent joints from random actuator motion, or spoilt."""
    spoils = draw(SPOILS)
    msg = JointTrajectory()
    _stamp(msg, draw, spoils)
    msg.joint_names = (draw(st.lists(NAMES, max_size=5)) if 'names' in spoils
                       else list(kin.JOINT_NAMES))
    n = draw(COUNTS) if 'count' in spoils else 1
    points = []
    for _ in range(min(n, 2)):
        p = JointTrajectoryPoint()
        # Around the bounds (75 deg cone, 12.8 rad/s, 1e4 rad/s^2): both sides of each.
        qa = (draw(st.floats(-1.4, 1.4)), draw(st.floats(-1.4, 1.4)))
        qad = (draw(st.floats(-14.0, 14.0)), draw(st.floats(-14.0, 14.0)))
        qadd = (draw(st.floats(-1.1e4, 1.1e4)), draw(st.floats(-1.1e4, 1.1e4)))
        p.positions, p.velocities, p.accelerations = (
            list(x) for x in kin.actuator_motion_point(qa, qad, qadd))
        if 'values' in spoils:
            seq = draw(st.sampled_from([p.positions, p.velocities, p.accelerations]))
            seq[draw(st.integers(0, 3))] = draw(FLOATS)
            p.effort = [draw(FLOATS) for _ in range(draw(st.sampled_from([0, 4, 1])))]
        if 'shape' in spoils:
            p.positions = p.positions[:draw(st.integers(0, 3))]
        points.append(p)
    points += [JointTrajectoryPoint() for _ in range(n - len(points))]
    msg.points = points
    return serialize_message(msg)


@st.composite
def wrenches(draw):
    """A tool_wrench with random force, torque, frame and stamp."""
    msg = WrenchStamped()
    _stamp(msg, draw, draw(st.lists(st.sampled_from(['frame', 'stamp']), max_size=1)))
    vals = st.one_of(FLOATS, st.floats(-300.0, 300.0))
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (draw(vals) for _ in range(6))
    return msg


class _Rig:
    """ik_node and dynamics_node in one Context, a peer publishing and watching raw."""

    def __init__(self, ros_context, spin) -> None:
        self.spin = spin
        # A long input timeout: the stamp order binds across examples, however slow the host.
        slow = [Parameter('input_timeout', value=30.0)]
        self.ik = IkNode(context=ros_context, parameter_overrides=slow)
        self.dyn = DynamicsNode(context=ros_context, parameter_overrides=slow)
        self.peer = Node('chaos', context=ros_context)
        qos = runtime.COMMAND_QOS
        self.pubs = {
            'tool_setpoint': self.peer.create_publisher(MultiDOFJointTrajectory,
                                                        'tool_setpoint', qos),
            'joint_commands': self.peer.create_publisher(JointTrajectory, 'joint_commands',
                                                         qos),
            'tool_wrench': self.peer.create_publisher(WrenchStamped, 'tool_wrench', qos)}
        self.joint_out: List[bytes] = []
        self.torque_out: List[bytes] = []
        self.peer.create_subscription(JointTrajectory, 'joint_commands', self.joint_out.append,
                                      qos, raw=True)
        self.peer.create_subscription(JointState, 'torque_commands', self.torque_out.append,
                                      qos, raw=True)
        self.sent = {'tool_setpoint': 0, 'joint_commands': 0, 'tool_wrench': 0}
        self.executor = runtime.make_executor(ros_context)
        for node in (self.ik, self.dyn, self.peer):
            self.executor.add_node(node)
        assert spin(self.executor, lambda: all(p.get_subscription_count() >= 1
                                               for p in self.pubs.values()), 10.0)
        assert spin(self.executor, lambda: self.ik._pub.get_subscription_count() >= 2
                    and self.dyn._pub.get_subscription_count() >= 1, 10.0)

    def close(self) -> None:
        for node in (self.ik, self.dyn, self.peer):
            self.executor.remove_node(node)
            node.destroy_node()

    def send(self, topic: str, msg) -> None:
        self.pubs[topic].publish(msg)
        self.sent[topic] += 1
        # One at a time, spun until counted: the queues (100 deep) never overflow.
        assert self.spin(self.executor, self.counted, 10.0), self.counts()

    def counts(self):
        ik, dyn = self.ik, self.dyn
        return {'ik': (ik.published, dict(ik.input.rejected_by), ik.input.count),
                'dyn': (dyn.published, dict(dyn.commands.rejected_by), dyn.commands.count),
                'wrench': (dyn.wrench.monitor.count, dict(dyn.wrench.monitor.rejected_by)),
                'sent': dict(self.sent), 'out': (len(self.joint_out), len(self.torque_out))}

    def counted(self) -> bool:
        ik, dyn = self.ik, self.dyn
        ik_in = ik.input.count + sum(ik.input.rejected_by.values())
        dyn_in = dyn.commands.count + sum(dyn.commands.rejected_by.values())
        w = dyn.wrench.monitor
        return (ik_in == self.sent['tool_setpoint']
                and ik.published == ik.input.count  # accepted == published
                and dyn_in == self.sent['joint_commands'] + ik.published
                and dyn.published == dyn.commands.count
                and w.count + sum(w.rejected_by.values()) == self.sent['tool_wrench']
                and len(self.joint_out) == self.sent['joint_commands'] + ik.published
                and len(self.torque_out) == dyn.published)

    def check_outputs(self) -> None:
        bounds = self.dyn.bounds
        peak = self.dyn.limits.max_torque
        for data in self.joint_out[self._checked_joint:]:
            reason, _, q, qd, qdd = codec.read_joint_command_data(data)
            if data in self._direct:
                continue  # the peer's own messages, looped back
            assert reason is None, reason
            assert all(math.isfinite(x) for x in (*q, *qd, *qdd))
            assert kin.tilt_angle([kin.forward_kinematics([q[:2]])[0]])[0] < bounds.max_tilt
        self._checked_joint = len(self.joint_out)
        for data in self.torque_out[self._checked_torque:]:
            reason, _, values = codec.read_torque_command_data(data)
            assert reason is None, reason
            q1, q2, w1, w2, t1, t2 = values
            v = kin.forward_kinematics([[q1, q2]])[0]
            assert kin.tilt_angle([v])[0] < bounds.max_tilt
            assert abs(w1) <= bounds.max_rate and abs(w2) <= bounds.max_rate
            assert abs(t1) <= peak and abs(t2) <= peak
        self._checked_torque = len(self.torque_out)

    _checked_joint = 0
    _checked_torque = 0
    _direct: set = set()


@pytest.fixture
def rig(ros_context, spin):
    r = _Rig(ros_context, spin)
    r._direct = set()
    yield r
    if os.environ.get('ORTHOWRIST_PROPERTY_COUNTS'):
        print(r.counts(), _huge_setpoint.cache_info())
    r.close()


@SETTINGS
@given(data=st.data())
def test_random_setpoints_and_bytes_through_ik_and_dynamics(rig, data):
    for _ in range(data.draw(st.integers(1, 4))):
        msg = data.draw(setpoints()) if data.draw(st.integers(0, 5)) else data.draw(RAW)
        rig.send('tool_setpoint', msg)
    rig.check_outputs()


@SETTINGS
@given(data=st.data())
def test_random_joint_commands_and_wrenches_through_dynamics(rig, data):
    for _ in range(data.draw(st.integers(1, 4))):
        if data.draw(st.booleans()):
            rig.send('tool_wrench', data.draw(wrenches()))
        else:
            msg = (data.draw(joint_commands()) if data.draw(st.integers(0, 5))
                   else data.draw(RAW))
            rig._direct.add(msg)
            rig.send('joint_commands', msg)
    rig.check_outputs()


def test_counts_cover_every_reason_the_random_inputs_reach(rig):
    # Not random: one message of each refusal class the dynamics node counts, so the
    # properties above are known to exercise refusals and acceptance alike.
    def cmd(q, qd=(0.0,) * 4, qdd=(0.0,) * 4, ns=1_000_000_000):
        return codec.joint_command_bytes(divmod(ns, 1_000_000_000), q, qd, qdd)

    good = kin.actuator_motion_point((0.2, 0.1), (1.0, 0.0), (0.0, 0.0))
    rig.send('joint_commands', cmd(*good))
    bad = kin.actuator_motion_point((0.2, 0.1), (30.0, 0.0), (0.0, 0.0))
    sent = [cmd(*good, ns=1_000_000_000), cmd(*bad, ns=1_001_000_000),
            cmd((0.0, 3.0, 0.0, 0.0), ns=1_002_000_000),
            cmd((0.3, 0.0, 0.0, 0.0), ns=1_003_000_000),
            cmd((float('nan'),) * 4), bytes(20000), b'\x00']
    for data in sent:
        rig.send('joint_commands', data)
    assert rig.dyn.published == 1
    assert rig.dyn.commands.rejected_by == {
        'beyond_bound': 1, 'outside_workspace': 1, 'inconsistent': 1, 'out_of_order': 1,
        'non_finite': 1, 'oversize': 1, 'malformed': 1}
    assert CONSISTENCY_TOLERANCE < 1e-3


# ------------------------------------------------------------------------------------------
# Random parameter sets through the pure validators

PARAM_VALUES = st.one_of(FLOATS, st.floats(-1e-3, 1e-2), st.floats(0.0, 200.0),
                         st.integers(-5, 5), st.text(max_size=3), st.booleans())


@st.composite
def parameter_sets(draw):
    """Random values for a random subset of the shared wrist parameters."""
    flat = {}
    for name in draw(st.lists(st.sampled_from(sorted(SPECS)), max_size=8, unique=True)):
        spec = SPECS[name]
        if spec.is_array:
            n = draw(st.sampled_from([spec.length, spec.length, spec.length - 1]))
            flat[spec.name] = [draw(st.one_of(FLOATS, st.floats(-1e-3, 1e-2)))
                               for _ in range(n)]
        else:
            flat[spec.name] = draw(PARAM_VALUES)
    if draw(st.booleans()):  # the case of issue 10: light bodies, little actuator inertia
        flat['actuators.inertia_at_joint'] = draw(st.floats(0.0, 1e-3))
        for body in BODY_NAMES:
            flat[f'{body}.mass'] = draw(st.floats(1e-300, 2.0))
            i = draw(st.floats(1e-300, 1e-2))
            flat[f'{body}.inertia'] = [i, i, i, 0.0, 0.0, 0.0]
    return flat


@settings(max_examples=150, deadline=None, derandomize=True)
@given(flat=parameter_sets())
def test_random_parameter_sets_are_refused_or_simulable(flat):
    found = reasons(flat)  # never raises
    assert all(isinstance(r, str) and r for r in found)
    if found:
        return
    from orthowrist_ros.model.dynamics import WristModel
    from orthowrist_ros.model.dynamics_kernel import PointDynamics
    from orthowrist_ros.model.command_envelope import cone_grid, smallest_inertia
    from orthowrist_ros.model.parameters import MIN_JOINT_INERTIA
    params = WristParameters.from_flat(flat, source='random')
    point = PointDynamics(WristModel.from_parameters(params))
    low, _ = smallest_inertia(point, params.max_tilt)
    assert low >= MIN_JOINT_INERTIA * (1.0 - 1e-9)
    for q in cone_grid(params.max_tilt, 4, 6):
        acc = point.forward(q[0], q[1], 0.0, 0.0, params.actuators.max_torque, 0.0)
        assert all(math.isfinite(a) for a in acc)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(spec=st.sampled_from(TRAJECTORY_SPECS + DYNAMICS_SPECS + WRENCH_SPECS),
       value=PARAM_VALUES)
def test_random_node_parameter_values_get_a_reason_or_pass(spec, value):
    if isinstance(spec.default, (bool, str)) != isinstance(value, (bool, str)):
        return  # rclpy refuses the type before the validator sees it
    if isinstance(spec.default, list):
        value = [value] * 3 if not isinstance(value, str) else value
    try:
        reason = spec_reason(spec, value)
    except (TypeError, ValueError):
        pytest.fail(f'{spec.name}: validator raised on {value!r}')
    if reason is None and isinstance(value, float):
        assert math.isfinite(value)
        assert spec.lower is None or value >= spec.lower
        assert spec.upper is None or value <= spec.upper
