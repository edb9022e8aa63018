"""Issue 10, upstream of the drive: each numbered break, refused before it reaches the motor.

3: a plan beyond the drives is refused by the pre-flight; 4: a 200 N m wrench and bodies of
1e-6 kg are refused; 5: joint_commands q = (0, 3, 0, 0) is refused and counted; 6: torques
beyond the peak are clamped with an ERROR; 7: an oversize message is refused unread; 8: rates
that overload the host are refused; 10: the fields the nodes ignore are checked, and a flood of
bad messages does not hide a stale input.
"""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from helpers import latest_status
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.limits import LimitError, MotionLimits, RampLimits
from orthowrist_ros.model.moves import time_scaling
from orthowrist_ros.model.path_laws import traj_two
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model.command_envelope import cone_grid, resistible_moment
from orthowrist_ros.model.parameters import BODY_NAMES, default_parameters, reasons
import builders
from orthowrist_ros.wire import codec
from orthowrist_ros import interface
from orthowrist_ros.runtime import spin as runtime
from orthowrist_ros.interface import ERROR, STALE
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

NAN = float('nan')
WRIST = default_parameters()
POINT = PointDynamics(WristModel.from_parameters(WRIST))


def _command(qa, qad=(0.0, 0.0), qadd=(0.0, 0.0), ns=1_000_000_000):
    q, qd, qdd = kin.actuator_motion_point(tuple(qa), tuple(qad), tuple(qadd))
    msg = builders.new_joint_command()
    p = msg.points[0]
    p.positions, p.velocities, p.accelerations = list(q), list(qd), list(qdd)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def _raw_joint_command(q, ns=1_000_000_000):
    msg = builders.new_joint_command()
    p = msg.points[0]
    p.positions, p.velocities, p.accelerations = list(q), [0.0] * 4, [0.0] * 4
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


# ------------------------------------------------------------------------------------------
# 3: the pre-flight bounds rates, accelerations and torques

@pytest.mark.ros
def test_preflight_refuses_a_plan_beyond_the_drives(ros_context, spin):
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('radius', value=0.01), Parameter('speed', value=10.0)])
    try:
        ok, message = node.start()
        assert not ok and node.published == 0
        # 10 m/s on 1 cm: d' = 1000 rad/s; the first limit met is the actuator rate.
        assert 'rate' in message and 'beyond the limit 8.50' in message, message
        assert 'sample' in message and 't = ' in message, message
        status = {s.name: s for s in node._statuses(0.0)}['trajectory_node: preflight']
        assert level_of(status) == ERROR and 'rate' in status.message
    finally:
        node.destroy_node()


def test_preflight_torque_and_acceleration_against_inverse_dynamics():
    plan = traj_two(0.15, math.radians(45.0), 1.0, 1.0, RampLimits())
    model = WristModel.from_parameters(WRIST)
    act = WRIST.actuators
    limits = MotionLimits(act.max_joint_speed, 1e4, act.max_torque, model)
    plan.check(WRIST.max_tilt, 1000.0, limits)
    # The demo's peak torque is a few N m: a 1 N m limit must be met, by the inverse
    # dynamics (the same sample's torque computed here by PointDynamics).
    with pytest.raises(LimitError, match='torque') as err:
        plan.check(WRIST.max_tilt, 1000.0, MotionLimits(100.0, 1e4, 1.0, model))
    i = int(str(err.value).split('at sample ')[1].split()[0])
    n = max(2, int(math.ceil(plan.duration * 1000.0)) + 1)
    t = np.linspace(0.0, plan.duration, n)[i]
    q, qd, qdd = kin.ik_point(*plan.sample_point(t))
    assert max(abs(x) for x in POINT.torques(q, qd, qdd)) > 1.0
    with pytest.raises(LimitError, match='acceleration'):
        plan.check(WRIST.max_tilt, 1000.0, MotionLimits(100.0, 1.0, 1e4, model))


def test_time_scaling_is_bounded_when_ruckig_cannot_plan():
    # An acceleration of 1e300 made ruckig raise RuckigError: the planner cleans it (a
    # rate change from zero acceleration), and a state it cannot plan from falls back.
    for acc in (1e300, 0.0):
        prof, fell_back = time_scaling(0.3, 1.0, acc, 0.0, 4.0, 40.0)
        assert not fell_back and math.isfinite(prof.duration)
        (s,), (sdot,), (sddot,) = prof.at_time(prof.duration)
        assert sdot == pytest.approx(0.0, abs=1e-9) and abs(sddot) < 1e-6 and s > 0.3
    prof, fell_back = time_scaling(0.3, float('nan'), 0.0, 0.0, 4.0, 40.0)
    assert fell_back and prof.at_time(prof.duration)[1][0] == 0.0


def test_direction_goal_huge_zero_and_nan():
    msg = Vector3Stamped()
    msg.vector.x, msg.vector.z = 1e308, -1e308  # 45 deg, finite: the direction counts
    reason, v = codec.read_direction_goal(msg, WRIST.max_tilt)
    assert reason is None and v == pytest.approx((math.sqrt(0.5), 0.0, -math.sqrt(0.5)))
    msg.vector.x, msg.vector.z = 1e-300, 0.0
    assert codec.read_direction_goal(msg, WRIST.max_tilt)[0].kind == interface.NOT_UNIT
    msg.vector.x = NAN
    assert codec.read_direction_goal(msg, WRIST.max_tilt)[0].kind == interface.NON_FINITE
    msg.vector.x, msg.vector.z = 0.0, -1.0
    msg.header.stamp.nanosec = 4_000_000_000
    assert codec.read_direction_goal(msg, WRIST.max_tilt)[0].kind == interface.BAD_STAMP


# ------------------------------------------------------------------------------------------
# 4: wrenches the drives cannot resist; bodies that make M(q) vanish

def _wrench(force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0)):
    msg = WrenchStamped()
    msg.header.frame_id = 'wrist_base'
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = force
    t.x, t.y, t.z = torque
    return msg


def test_resistible_moment_holds_and_is_tight():
    bound = resistible_moment(POINT, WRIST.actuators.max_torque, WRIST.max_tilt)
    assert 20.0 < bound < WRIST.actuators.max_torque
    zero = (0.0, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(7)
    worst = 0.0
    for q in cone_grid(WRIST.max_tilt):
        for _ in range(4):
            d = rng.normal(size=3)
            d *= bound / np.linalg.norm(d)
            worst = max(worst, *map(abs, POINT.torques(q, zero, zero, tuple(d))))
    assert worst <= WRIST.actuators.max_torque + 1e-9
    # Somewhere in the cone a moment 5 % above the bound, in the worst direction, is not held.
    exceeded = False
    for q in cone_grid(WRIST.max_tilt):
        g = POINT.torques(q, zero, zero, None)
        for i in range(2):
            grad = np.array([POINT.torques(q, zero, zero, e)[i] - g[i] for e in np.eye(3)])
            d = 1.05 * bound * grad / np.linalg.norm(grad) * np.sign(g[i] or 1.0)
            if abs(POINT.torques(q, zero, zero, tuple(d))[i]) > WRIST.actuators.max_torque:
                exceeded = True
    assert exceeded


@pytest.mark.ros
def test_wrenches_beyond_the_drives_are_refused(ros_context):
    node = DynamicsNode(context=ros_context)
    try:
        w = node.wrench
        assert w.resistible == pytest.approx(
            resistible_moment(POINT, WRIST.actuators.max_torque, WRIST.max_tilt))
        for bad in (_wrench(torque=(0.0, 0.0, 200.0)), _wrench(torque=(80.0, 0.0, 0.0)),
                    _wrench(force=(2000.0, 0.0, 0.0)), _wrench(force=(0.0, 300.0, 0.0))):
            assert w.update(bad, 1.0).kind == interface.BEYOND_BOUND
        spoilt = _wrench(force=(10.0, 0.0, 0.0))
        spoilt.header.stamp.nanosec = 4_000_000_000
        assert w.update(spoilt, 1.0).kind == interface.BAD_STAMP
        assert w.value is None and w.monitor.count == 0
        # The README's machining load ("What the model finds": 150 N, L = 0.15 m) is taken.
        assert w.update(_wrench(force=(150.0, 0.0, 0.0)), 1.0) is None
        assert w.monitor.rejected_by == {'beyond_bound': 4, 'stamp': 1}
    finally:
        node.destroy_node()


@pytest.mark.parametrize('mass, inertia', [(1e-6, 1e-9), (1e-300, 1e-300)])
def test_bodies_that_make_the_mass_matrix_vanish_are_refused(mass, inertia):
    flat = {'actuators.inertia_at_joint': 0.0}
    for body in BODY_NAMES:
        flat[f'{body}.mass'] = mass
        flat[f'{body}.inertia'] = [inertia, inertia, inertia, 0.0, 0.0, 0.0]
    (reason,) = reasons(flat)
    assert reason.startswith('actuators.inertia_at_joint') and 'smallest eigenvalue' in reason
    # The same bodies on the default actuator inertia are fine, as are the defaults' bodies
    # without it.
    assert reasons(dict(flat, **{'actuators.inertia_at_joint': 0.00262})) == []
    assert reasons({'actuators.inertia_at_joint': 0.0}) == []


# ------------------------------------------------------------------------------------------
# 5, 6, 10: dynamics_node through ROS

class _Dynamics:
    def __init__(self, ros_context, **overrides):
        self.node = DynamicsNode(context=ros_context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])
        self.peer = Node('peer', context=ros_context)
        self.pub = self.peer.create_publisher(JointTrajectory, 'joint_commands',
                                              runtime.COMMAND_QOS)
        self.torques, self.diagnostics = [], []
        self.peer.create_subscription(JointState, 'torque_commands', self.torques.append,
                                      runtime.COMMAND_QOS)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      10)
        self.executor = runtime.make_executor(ros_context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)

    def report(self, spin, name):
        self.diagnostics.clear()
        self.node.diagnostics.publish()
        assert spin(self.executor, lambda: latest_status(self.diagnostics, name) is not None,
                    5.0)
        return latest_status(self.diagnostics, name)


@pytest.mark.ros
def test_passive_joints_far_from_the_actuators_are_refused(ros_context, spin):
    h = _Dynamics(ros_context, diagnostics_rate=0.1)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    h.pub.publish(_raw_joint_command((0.0, 3.0, 0.0, 0.0), 1_000_000_000))
    h.pub.publish(_raw_joint_command((0.3, 0.0, 0.0, 0.0), 1_001_000_000))
    h.pub.publish(_command((0.3, 0.0), ns=1_002_000_000))  # the same actuators, consistent
    assert spin(h.executor, lambda: len(h.torques) == 1, 5.0)
    spin(h.executor, lambda: False, 0.05)
    assert h.node.commands.rejected_by == {'outside_workspace': 1, 'inconsistent': 1}
    assert h.node.outside == 1 and len(h.torques) == 1
    assert h.torques[0].header.stamp.nanosec == 2_000_000
    assert level_of(h.report(spin, 'dynamics_node: workspace')) == ERROR


@pytest.mark.ros
def test_torques_beyond_the_peak_are_clamped_with_an_error(ros_context, spin):
    h = _Dynamics(ros_context, diagnostics_rate=0.1)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    h.pub.publish(_command((0.1, 0.1), (0.0, 0.0), (8000.0, 0.0)))  # ~120 N m asked
    assert spin(h.executor, lambda: len(h.torques) == 1, 5.0)
    q, qd, qdd = kin.actuator_motion_point((0.1, 0.1), (0.0, 0.0), (8000.0, 0.0))
    asked = POINT.torques(q, qd, qdd)
    assert abs(asked[0]) > 74.0
    sent = h.torques[0].effort
    assert sent[0] == math.copysign(74.0, asked[0])
    assert abs(sent[1]) <= 74.0
    status = h.report(spin, 'dynamics_node: torque_commands clamp')
    assert level_of(status) == ERROR and 'actuators.max_torque' in status.message
    assert h.node.clamped == 1
    # The torque status still says what was asked.
    torque = latest_status(h.diagnostics, 'dynamics_node: actuator_1 torque')
    assert level_of(torque) == ERROR


@pytest.mark.ros
def test_a_flood_of_bad_commands_does_not_hide_stale(ros_context, spin):
    h = _Dynamics(ros_context, diagnostics_rate=0.1, input_timeout=0.05)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    h.pub.publish(_command((0.1, 0.1)))
    assert spin(h.executor, lambda: len(h.torques) == 1, 5.0)
    bad = _command((0.1, 0.1), ns=2_000_000_000)
    bad.points[0].effort = [NAN] * 4
    for _ in range(20):  # 0.1 s of refused commands, none valid
        h.pub.publish(bad)
        spin(h.executor, lambda: False, 0.005)
    assert spin(h.executor, lambda: h.node.commands.rejected_by.get('non_finite') == 20, 5.0)
    name = 'dynamics_node: joint_commands input'
    assert level_of(h.report(spin, name)) == ERROR  # the refusals, latched until reported
    assert level_of(h.report(spin, name)) == STALE  # then: no valid command for 0.1 s


# ------------------------------------------------------------------------------------------
# 7: oversize messages are refused before deserialization

@pytest.mark.ros
def test_oversize_setpoint_is_refused_unread(ros_context, spin):
    msg = builders.new_setpoint_message()
    msg.points = [msg.points[0]] * 100_000  # the case: 18.4 MB, 7.4 s to deserialize
    data = serialize_message(msg)
    assert len(data) > 18_000_000
    reason = codec.read_setpoint_data(data)[0]
    assert reason.kind == interface.OVERSIZE and f'{len(data)} bytes' in reason
    for reader in (codec.read_joint_command_data, codec.read_torque_command_data,
                   codec.read_joint_state_data):
        assert reader(data)[0].kind == interface.OVERSIZE
    ik = IkNode(context=ros_context)
    peer = Node('peer', context=ros_context)
    pub = peer.create_publisher(type(msg), 'tool_setpoint', runtime.COMMAND_QOS)
    executor = runtime.make_executor(ros_context)
    executor.add_node(ik)
    executor.add_node(peer)
    assert spin(executor, lambda: pub.get_subscription_count() > 0, 5.0)
    pub.publish(data)  # the serialized bytes as they would arrive
    assert spin(executor, lambda: ik.input.rejected_by == {'oversize': 1}, 5.0)
    assert ik.published == 0 and ik.input.count == 0


# ------------------------------------------------------------------------------------------
# 8: rates that would overload the host

@pytest.mark.ros
@pytest.mark.parametrize('rate, ok', [(10000.0, False), (2500.0, True)])
def test_trajectory_rate_range(ros_context, rate, ok):
    if not ok:
        with pytest.raises(InvalidParameterValueException, match='rate'):
            TrajectoryNode(context=ros_context,
                           parameter_overrides=[Parameter('rate', value=rate)])
        return
    node = TrajectoryNode(context=ros_context, parameter_overrides=[Parameter('rate',
                                                                              value=rate)])
    try:
        result = node.set_parameters([Parameter('rate', value=10000.0)])[0]
        assert not result.successful and 'rate' in result.reason
        assert node.params.rate == rate
    finally:
        node.destroy_node()


# ------------------------------------------------------------------------------------------
# 10: the fields the nodes ignore, names, stamps

def test_ignored_fields_names_and_stamps_are_checked():
    sp = builders.new_setpoint_message()
    sp.points[0].transforms[0].rotation.w = 1.0
    assert codec.read_setpoint_data(serialize_message(sp))[0] is None
    sp.points[0].transforms[0].translation.x = NAN
    assert codec.read_setpoint_data(serialize_message(sp))[0].kind == interface.NON_FINITE
    sp.points[0].transforms[0].translation.x = 0.0
    sp.points[0].accelerations[0].linear.z = float('inf')
    assert codec.read_setpoint_data(serialize_message(sp))[0].kind == interface.NON_FINITE
    sp.points[0].accelerations[0].linear.z = 0.0
    sp.header.stamp.nanosec = 4_000_000_000
    assert codec.read_setpoint_data(serialize_message(sp))[0].kind == interface.BAD_STAMP

    jc = _command((0.1, 0.1))
    jc.points[0].effort = [0.0, NAN, 0.0, 0.0]
    assert codec.read_joint_command_data(serialize_message(jc))[0].kind == interface.NON_FINITE
    jc.points[0].effort = [0.0]
    assert codec.read_joint_command_data(serialize_message(jc))[0].kind == interface.MALFORMED
    jc = _command((0.1, 0.1))
    jc.header.stamp.nanosec = 1_000_000_000
    assert codec.read_joint_command_data(serialize_message(jc))[0].kind == interface.BAD_STAMP

    def torque(names, n=2, nanosec=0):
        msg = JointState()
        msg.header.frame_id = 'wrist_base'
        msg.header.stamp.nanosec = nanosec
        msg.name = names
        msg.position = msg.velocity = msg.effort = [0.0] * n
        return serialize_message(msg)

    assert codec.read_torque_command_data(torque(['actuator_1', 'actuator_2']))[0] is None
    for names, n in ((['actuator_1', 'actuator_2', 'actuator_3'], 3),
                     (['actuator_1', 'actuator_2', 'actuator_2'], 3),
                     (['actuator_1', 'actuator_1'], 2)):
        assert codec.read_torque_command_data(torque(names, n))[0].kind == interface.WRONG_JOINTS
    assert codec.read_torque_command_data(
        torque(['actuator_1', 'actuator_2'], nanosec=4_000_000_000))[0].kind == interface.BAD_STAMP
    # The fixed layout path (what the suite sends) checks the stamp too.
    data = codec.torque_command_bytes((1, 4_000_000_000), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    assert codec.read_torque_command_data(data)[0].kind == interface.BAD_STAMP


# ------------------------------------------------------------------------------------------
# 10: the recorder misses no set-point of the start

@pytest.mark.ros
def test_trajectory_waits_for_the_recorder_before_its_first_setpoint(
        ros_context, tmp_path, spin):
    from orthowrist_ros.nodes.recorder_node import RecorderNode

    traj_node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=True), Parameter('start_subscribers', value=2)])
    ik = IkNode(context=ros_context)
    executor = runtime.make_executor(ros_context)
    executor.add_node(traj_node)
    executor.add_node(ik)
    recorder = None
    try:
        # ik alone is one subscription of the two: the stream holds (bounded by start_wait).
        assert spin(executor, lambda: traj_node._pub.get_subscription_count() == 1, 5.0)
        spin(executor, lambda: traj_node.published > 0, 0.3)
        assert traj_node.published == 0 and traj_node.state == 'moving'
        # The default recorder (discovery every 0.25 s): it sees the very first set-point.
        recorder = RecorderNode(context=ros_context, parameter_overrides=[
            Parameter('output_dir', value=str(tmp_path)), Parameter('output', value='r.mcap'),
            Parameter('topics', value=['tool_setpoint'])])
        executor.add_node(recorder)
        assert spin(executor, lambda: recorder.received.get('/tool_setpoint', 0) >= 20, 10.0)
        assert recorder.summary()['first_stamp_ns']['/tool_setpoint'] == traj_node.first_stamp_ns
        assert traj_node.start_wait_timeouts == 0
    finally:
        if recorder is not None:
            executor.remove_node(recorder)
            recorder.close()
            recorder.destroy_node()
        traj_node.destroy_node()
        ik.destroy_node()


@pytest.mark.ros
def test_start_wait_is_bounded(ros_context, spin):
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=True), Parameter('start_subscribers', value=5),
        Parameter('start_wait', value=0.1)])
    executor = runtime.make_executor(ros_context)
    executor.add_node(node)
    try:
        assert spin(executor, lambda: node.published > 0, 10.0)
        assert node.start_wait_timeouts == 1 and node._pub.get_subscription_count() < 5
        values = {kv.key: kv.value for kv in
                  {s.name: s for s in node._statuses(0.0)}['trajectory_node: state'].values}
        assert values['start_wait_timeouts'] == '1'
        assert int(values['first_stamp_ns']) == node.first_stamp_ns
    finally:
        executor.remove_node(node)
        node.destroy_node()


@pytest.mark.ros
def test_a_chained_step_counts_as_a_subscriber_of_the_start_wait(ros_context, spin):
    # In wrist_bringup's direct chain ik_node takes the set-points without subscribing: the
    # wait for ik, the summary and the recorder (demo.yaml: 3) must not miss it and time out.
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=True), Parameter('start_subscribers', value=1),
        Parameter('start_wait', value=30.0)])
    handed = []
    node.downstream = lambda setpoint, data, now: handed.append(setpoint)
    node.chained_readers = 1  # as a DirectLink sets it (direct_link._count_readers)
    executor = runtime.make_executor(ros_context)
    executor.add_node(node)
    try:
        assert spin(executor, lambda: len(handed) > 10, 10.0)
        assert node.start_wait_timeouts == 0 and node._pub.get_subscription_count() == 0
    finally:
        executor.remove_node(node)
        node.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('name, value', [('rate', 1000.0), ('clock_frequency', 10000.0),
                                         ('tick_period', 0.0001)])
def test_player_rates_that_would_overload_the_host_are_refused(ros_context, name, value):
    from orthowrist_ros.nodes.player_node import PlayerNode

    with pytest.raises(InvalidParameterValueException, match=name):
        PlayerNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
