"""Floods of bad input: refused at the first node that sees them, counted per reason, never
obeyed by the drives, and no node crashes (a callback exception would end spin_once here)."""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from helpers import latest_status
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.terminal_orientation import terminal_point
from orthowrist_ros.interface import OK
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from orthowrist_ros.nodes.ik_node import IkNode
from builders import fill_setpoint, new_joint_command, new_setpoint_message, stamp_nanoseconds
from orthowrist_ros.wire.codec import (
    read_direction_goal, read_setpoint, read_torque_command, wrench_reason)
from orthowrist_ros.interface import stamp_order_reason, StampOrder
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.drive_modes import FOLLOWING
from orthowrist_ros.nodes.motor_node import MotorNode
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

pytestmark = pytest.mark.ros
NAN, INF = float('nan'), float('inf')
HOME = (0.0, 0.0, -1.0)
ROUNDS = 12  # flood rounds; each sends every kind of bad message once per topic


def _stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def _setpoint(ns, v=HOME):
    msg = new_setpoint_message()
    zero = (0.0, 0.0, 0.0)
    quat = terminal_point(*kin.ik_point(v, zero, zero))[0]
    fill_setpoint(msg, quat, zero, zero, v, 0.15)
    return _stamp(msg, ns)


def _bad_setpoints(ns, last_good_ns):
    """(kind, message) of every refused set-point kind; `ns` is newer than the last good."""
    out = []
    m = _setpoint(ns)
    m.points[0].velocities[0].angular.y = NAN
    out.append(('non_finite', m))
    m = _setpoint(ns)
    m.joint_names = ['wrist']
    out.append(('joint_names', m))
    m = _setpoint(ns)
    m.points = []
    out.append(('malformed', m))
    m = _setpoint(ns)
    r = m.points[0].transforms[0].rotation
    r.w = 2.0
    out.append(('not_unit', m))
    g = math.radians(80.0)  # beyond the 75 deg cone
    out.append(('outside_workspace', _setpoint(ns, (math.sin(g), 0.0, -math.cos(g)))))
    out.append(('out_of_order', _setpoint(last_good_ns - 3_000_000)))
    out.append(('out_of_order', _setpoint(last_good_ns)))  # a duplicate
    m = _setpoint(ns)
    m.header.frame_id = 'tool0'
    out.append(('frame', m))
    m = _setpoint(ns)  # a field the IK ignores
    m.points[0].transforms[0].translation.y = NAN
    out.append(('non_finite', m))
    m = _setpoint(ns)
    m.header.stamp.nanosec = 4_000_000_000  # was read as +4 s
    out.append(('stamp', m))
    return out


def _joint_command(ns, q=(0.0, 0.0, 0.0, 0.0)):
    msg = new_joint_command()
    p = msg.points[0]
    p.positions, p.velocities, p.accelerations = list(q), [0.0] * 4, [0.0] * 4
    return _stamp(msg, ns)


def _bad_joint_commands(ns, last_good_ns):
    out = []
    m = _joint_command(ns)
    m.points[0].accelerations[1] = INF
    out.append(('non_finite', m))
    m = _joint_command(ns)
    m.joint_names = ['actuator_1', 'actuator_2', 'passive_4', 'passive_3']
    out.append(('joint_names', m))
    m = _joint_command(ns)
    m.points[0].positions = [0.0, 0.0, 0.0]
    out.append(('malformed', m))
    # Valid in content, 2 ms late: a command from the past must not be obeyed.
    q = kin.actuator_motion_point((0.3, 0.3), (0.0, 0.0), (0.0, 0.0))[0]
    out.append(('out_of_order', _joint_command(last_good_ns - 2_000_000, q)))
    # q2 = 3 rad (172 deg tilt): once neither counted nor refused.
    out.append(('outside_workspace', _joint_command(ns, (0.0, 3.0, 0.0, 0.0))))
    # passive_4 must be 0.3 rad with q1 = 0.3, q2 = 0.
    out.append(('inconsistent', _joint_command(ns, (0.3, 0.0, 0.0, 0.0))))
    m = _joint_command(ns)
    m.points[0].velocities = [1e3, 0.0, 0.0, 0.0]
    out.append(('beyond_bound', m))
    m = _joint_command(ns)
    m.points[0].effort = [NAN, 0.0, 0.0, 0.0]  # a field dynamics_node ignores
    out.append(('non_finite', m))
    m = _joint_command(ns)
    m.header.stamp.nanosec = 4_000_000_000
    out.append(('stamp', m))
    return out


def _torque_command(ns, values=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)):
    msg = JointState()
    msg.name = ['actuator_1', 'actuator_2']
    msg.position, msg.velocity, msg.effort = values[0:2], values[2:4], values[4:6]
    return _stamp(msg, ns)


def _bad_torque_commands(ns, last_good_ns):
    out = []
    out.append(('non_finite', _torque_command(ns, (0.0, NAN, 0.0, 0.0, 0.0, 0.0))))
    out.append(('non_finite', _torque_command(ns, (0.0, 0.0, 0.0, 0.0, -INF, 0.0))))
    m = _torque_command(ns)
    m.name = ['actuator_2', 'actuator_1']
    out.append(('joint_names', m))
    m = _torque_command(ns)
    m.effort = [0.0]
    out.append(('malformed', m))
    out.append(('out_of_order', _torque_command(last_good_ns - 1_000_000,
                                                (0.5, 0.5, 3.0, 3.0, 70.0, 70.0))))
    return out


def _wrench(force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0), frame='wrist_base'):
    w = WrenchStamped()
    w.header.frame_id = frame
    (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) = force
    (w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) = torque
    return w


def _bad_wrenches():
    return [('non_finite', _wrench((NAN, 0.0, 0.0))),
            ('non_finite', _wrench(torque=(0.0, INF, 0.0))),
            ('beyond_bound', _wrench((0.0, 0.0, 1.0e5))),
            ('beyond_bound', _wrench(torque=(1.0e4, 0.0, 0.0))),
            ('frame', _wrench((10.0, 0.0, 0.0), frame='tool0'))]


def _goal(v, frame='wrist_base'):
    msg = Vector3Stamped()
    msg.header.frame_id = frame
    msg.vector.x, msg.vector.y, msg.vector.z = v
    return msg


def _bad_goals():
    g = math.radians(80.0)
    return [('non_finite', _goal((NAN, 0.0, -1.0))), ('not_unit', _goal((0.0, 0.0, 0.0))),
            ('outside_workspace', _goal((math.sin(g), 0.0, -math.cos(g)))),
            ('outside_workspace', _goal((0.0, 0.0, 1.0))), ('frame', _goal(HOME, 'tool0'))]


def _count(pairs):
    out = {}
    for kind, _ in pairs:
        out[kind] = out.get(kind, 0) + 1
    return out


def test_validators_classify_each_reason():
    """The pure validators name the reason class the nodes count (no ROS graph needed)."""
    for kind, msg in _bad_setpoints(2_000_000_000, 1_000_000_000):
        reason = read_setpoint(msg)[0]
        if kind in ('outside_workspace', 'out_of_order'):
            assert reason is None  # the node's own checks (cone, stamp order) refuse these
        else:
            assert reason.kind == kind, (kind, reason)
    for kind, msg in _bad_torque_commands(2_000_000_000, 1_000_000_000)[:4]:
        assert read_torque_command(msg, kin.ACTUATOR_NAMES)[0].kind == kind
    assert read_torque_command(_torque_command(1), kin.ACTUATOR_NAMES) == (None, (0.0,) * 6)
    for kind, msg in _bad_wrenches():
        assert wrench_reason(msg, 2000.0, 200.0).kind == kind
    assert wrench_reason(_wrench((1999.0, 0.0, 0.0), (0.0, 0.0, 199.0)), 2000.0, 200.0) is None
    for kind, msg in _bad_goals():
        assert read_direction_goal(msg, math.radians(75.0))[0].kind == kind
    reason, v = read_direction_goal(_goal((0.0, 0.0, -3.0)), math.radians(75.0))
    assert reason is None and v == (0.0, 0.0, -1.0)
    assert stamp_order_reason(5, 4) is None and stamp_order_reason(4, 4).kind == 'out_of_order'
    order = StampOrder(0.1)
    assert order.check((3, 1000), 10.0) is None
    order.take(10.0)
    assert order.last_ns == 3_000_001_000
    assert order.check((3, 999), 10.05).kind == 'out_of_order'
    assert order.check((3, 999), 10.2) is None  # the input paused: a new sequence may start
    assert order.check((3, 999), 9.0) is None  # the clock went back: a replay started over
    assert order.check((3, 1000), 10.05).kind == 'out_of_order'  # a duplicate
    # take accepts the stamp check saw last, not one it refused before.
    assert order.check((3, 1001), 10.06) is None
    order.take(10.06)
    assert order.last_ns == 3_000_001_001 and order.check((3, 1001), 10.07).kind == (
        'out_of_order')


class _Pipeline:
    """ik, dynamics, motor and trajectory nodes on one executor, a peer flooding them."""

    def __init__(self, ros_context):
        # Long input timeouts: the order check must see the stream live while it is flooded,
        # however slowly a loaded machine runs this test.
        def params(**kw):
            return [Parameter(k, value=v) for k, v in kw.items()]
        self.ik = IkNode(context=ros_context, parameter_overrides=params(input_timeout=30.0))
        self.dyn = DynamicsNode(context=ros_context,
                                parameter_overrides=params(input_timeout=30.0))
        self.motor = MotorNode(context=ros_context,
                               parameter_overrides=params(command_timeout=30.0))
        self.traj = TrajectoryNode(context=ros_context,
                                   parameter_overrides=params(trajectory='none'))
        self.motor.trigger_configure()
        self.motor.trigger_activate()
        peer = self.peer = Node('flooder', context=ros_context)
        self.pubs = {
            'tool_setpoint': peer.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint',
                                                   COMMAND_QOS),
            'joint_commands': peer.create_publisher(JointTrajectory, 'joint_commands',
                                                    COMMAND_QOS),
            'torque_commands': peer.create_publisher(JointState, 'torque_commands',
                                                     COMMAND_QOS),
            'tool_wrench': peer.create_publisher(WrenchStamped, 'tool_wrench', COMMAND_QOS),
            'tool_direction_goal': peer.create_publisher(Vector3Stamped, 'tool_direction_goal',
                                                         COMMAND_QOS),
        }
        self.torques, self.states, self.diagnostics = [], [], []
        peer.create_subscription(JointState, 'torque_commands', self.torques.append,
                                 COMMAND_QOS)
        peer.create_subscription(JointState, 'joint_states', self.states.append, COMMAND_QOS)
        peer.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 50)
        self.executor = make_executor(ros_context)
        for node in (self.ik, self.dyn, self.motor, self.traj, peer):
            self.executor.add_node(node)

    def destroy(self):
        for node in (self.ik, self.dyn, self.motor, self.traj, self.peer):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown(timeout_sec=0.5)

    def values(self, name):
        s = latest_status(self.diagnostics, name)
        return (s, {kv.key: kv.value for kv in s.values}) if s else (None, {})


def test_flood_of_bad_input_never_reaches_the_drives(ros_context, spin):
    p = _Pipeline(ros_context)
    try:
        assert spin(p.executor, lambda: all(
            pub.get_subscription_count() > 0 for pub in p.pubs.values()), 10.0)
        t0 = p.peer.get_clock().now().nanoseconds
        good = set()  # stamps of the good set-points: the only ones the drives may obey
        bad_stamps = set()  # stamps of the refused torque commands
        expect = {'ik': {}, 'dyn': {}, 'motor': {}, 'wrench': {}, 'goal': {}}

        def add(where, pairs):
            for kind, n in _count(pairs).items():
                expect[where][kind] = expect[where].get(kind, 0) + n

        def rejected(node_monitor):
            return sum(node_monitor.rejected_by.values())

        ns = t0 - 1_000_000
        for k in range(ROUNDS):
            # On the clock (the drive refuses commands stamped over max_command_age in the
            # past), after the previous round's bad stamps.
            ns = max(ns + 2_000_000, p.peer.get_clock().now().nanoseconds)
            p.pubs['tool_setpoint'].publish(_setpoint(ns))
            good.add(ns)
            # The good set-point went all the way through before the flood of this round.
            assert spin(p.executor, lambda: p.motor.received == len(good), 10.0)
            bad_ns = ns + 1_000_000  # newer than the good one, still older than the next
            floods = [('ik', 'tool_setpoint', _bad_setpoints(bad_ns, ns)),
                      ('dyn', 'joint_commands', _bad_joint_commands(bad_ns, ns)),
                      ('motor', 'torque_commands', _bad_torque_commands(bad_ns, ns)),
                      ('wrench', 'tool_wrench', _bad_wrenches()),
                      ('goal', 'tool_direction_goal', _bad_goals())]
            bad_stamps |= {stamp_nanoseconds(m.header.stamp) for _, m in floods[2][2]}
            for where, topic, pairs in floods:
                # Below the keep-last depth of 10, so none is dropped and the counts are exact.
                for _, msg in pairs:
                    p.pubs[topic].publish(msg)
                add(where, pairs)
            totals = {w: sum(e.values()) for w, e in expect.items()}
            assert spin(p.executor, lambda: (
                rejected(p.ik.input) == totals['ik']
                and rejected(p.dyn.commands) == totals['dyn']
                and rejected(p.motor.input) == totals['motor']
                and rejected(p.dyn.wrench.monitor) == totals['wrench']
                and sum(p.traj.rejected_goals.values()) == totals['goal']), 10.0), (
                    expect, p.ik.input.rejected_by, p.dyn.commands.rejected_by,
                    p.motor.input.rejected_by, p.dyn.wrench.monitor.rejected_by,
                    p.traj.rejected_goals)
        # After the flood a good set-point still goes through: nothing crashed or wedged.
        last = max(ns + 2_000_000, p.peer.get_clock().now().nanoseconds)
        p.pubs['tool_setpoint'].publish(_setpoint(last))
        good.add(last)
        assert spin(p.executor, lambda: p.motor.received == len(good)
                    and any(s.header.stamp.sec * 10 ** 9 + s.header.stamp.nanosec == last
                            for s in p.states), 10.0)
        spin(p.executor, lambda: False, 0.05)

        assert p.ik.input.rejected_by == expect['ik']
        assert p.dyn.commands.rejected_by == expect['dyn']
        assert p.motor.input.rejected_by == expect['motor']
        assert p.dyn.wrench.monitor.rejected_by == expect['wrench']
        assert p.traj.rejected_goals == expect['goal']
        print('rejected per node and reason:', expect)
        # Only commands derived from good set-points reached the drives, all finite, at home.
        # (The flooder hears its own torque_commands too: those carry the bad stamps.)

        def stamp(m):
            return m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
        derived = [m for m in p.torques if stamp(m) in good]
        assert len(derived) == len(good)
        assert all(max(abs(x) for x in m.effort) < 74.0 for m in derived)
        obeyed = {stamp(s) for s in p.states} & (good | bad_stamps)
        assert obeyed == good  # one state per obeyed command, none for a refused one
        assert p.ik.published == p.dyn.published == p.motor.received == len(good)
        assert p.motor.mode == FOLLOWING
        for s in p.states:
            assert all(math.isfinite(x) for x in list(s.position) + list(s.velocity)
                       + list(s.effort))
            assert max(abs(x) for x in s.position[:2]) < 1e-3
        assert p.motor.torque_saturated == [0, 0]
        assert p.dyn.wrench.value is None  # no absurd load entered the feed-forward
        assert p.traj.state == 'idle'  # no refused goal started a move

        # The counts per reason are on /diagnostics, as key-values of each input's status.
        for node in (p.ik, p.dyn, p.motor, p.traj):
            node.diagnostics.publish()
        checks = [('ik_node: tool_setpoint input', expect['ik']),
                  ('dynamics_node: joint_commands input', expect['dyn']),
                  ('dynamics_node: tool_wrench input', expect['wrench']),
                  ('motor_node: torque_commands input', expect['motor']),
                  ('trajectory_node: preflight', expect['goal'])]

        def published():
            return all(p.values(name)[1].get(f'rejected.{k}') == str(n)
                       for name, e in checks for k, n in e.items())
        assert spin(p.executor, published, 5.0), [p.values(name) for name, _ in checks]
        for name, e in checks[:4]:
            assert p.values(name)[1]['rejected'] == str(sum(e.values()))
        # The next report, without new refusals, is back to OK: the inputs are live.
        for node in (p.ik, p.dyn, p.motor):
            node.diagnostics.publish()
        assert spin(p.executor, lambda: level_of(p.values(checks[0][0])[0]) == OK
                    and level_of(p.values(checks[3][0])[0]) == OK, 5.0)
    finally:
        p.destroy()
