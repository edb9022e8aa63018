"""ik_node: set-point in, joint command out; bad set-points refused with diagnostics."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.terminal_orientation import (
    direction_from_quaternion, matrix_to_quaternion, terminal_motion, terminal_point)
from orthowrist_ros.interface import ERROR, STALE
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.nodes.ik_node import IkNode
from builders import fill_setpoint, new_setpoint_message
from orthowrist_ros.wire.codec import read_setpoint
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor

pytestmark = pytest.mark.ros


def _setpoint(v, vd, vdd, stamp_ns=1_000_000_123):
    msg = new_setpoint_message()
    q, qd, qdd = kin.ik_point(v, vd, vdd)
    quat, w, dw = terminal_point(q, qd, qdd)
    fill_setpoint(msg, quat, w, dw, v, 0.15)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def _traj2_sample(d=0.7, g=math.radians(45.0), rate=6.0, acc=3.0):
    s, c = math.sin(g), math.cos(g)
    v = np.array([s * math.cos(d), s * math.sin(d), -c])
    vd = rate * np.array([-s * math.sin(d), s * math.cos(d), 0.0])
    vdd = (rate * rate * np.array([-s * math.cos(d), -s * math.sin(d), 0.0])
           + acc * np.array([-s * math.sin(d), s * math.cos(d), 0.0]))
    return tuple(v), tuple(vd), tuple(vdd)


def test_terminal_point_matches_kinematics():
    v, vd, vdd = _traj2_sample()
    rot, w, a = terminal_motion(np.array([v]), np.array([vd]), np.array([vdd]))
    quat, w1, a1 = terminal_point(*kin.ik_point(v, vd, vdd))
    assert np.allclose(quat, matrix_to_quaternion(rot)[0])
    assert np.allclose(w1, w[0]) and np.allclose(a1, a[0])
    assert np.allclose(direction_from_quaternion(*quat), v)
    # And the message round trip returns the direction motion.
    reason, v2, vd2, vdd2 = read_setpoint(_setpoint(v, vd, vdd))
    assert reason is None
    assert np.allclose(v2, v) and np.allclose(vd2, vd) and np.allclose(vdd2, vdd)


class _Harness:
    def __init__(self, ros_context, **overrides):
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.ik = IkNode(context=ros_context, parameter_overrides=params)
        self.peer = Node('peer', context=ros_context)
        self.pub = self.peer.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint',
                                              COMMAND_QOS)
        self.commands = []
        self.diagnostics = []
        self.peer.create_subscription(JointTrajectory, 'joint_commands',
                                      self.commands.append, COMMAND_QOS)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics',
                                      self.diagnostics.append, 10)
        self.executor = make_executor(ros_context)
        self.executor.add_node(self.ik)
        self.executor.add_node(self.peer)

    def statuses(self, name_part):
        return [s for arr in self.diagnostics for s in arr.status if name_part in s.name]


def test_setpoint_becomes_joint_command_with_same_stamp(ros_context, spin):
    h = _Harness(ros_context)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    v, vd, vdd = _traj2_sample()
    h.pub.publish(_setpoint(v, vd, vdd, stamp_ns=42_000_000_777))
    assert spin(h.executor, lambda: len(h.commands) == 1, 5.0)
    cmd = h.commands[0]
    assert list(cmd.joint_names) == list(kin.JOINT_NAMES)
    assert (cmd.header.stamp.sec, cmd.header.stamp.nanosec) == (42, 777)
    q, qd, qdd = kin.ik_motion(np.array([v]), np.array([vd]), np.array([vdd]))
    p = cmd.points[0]
    assert np.allclose(p.positions, q[0]) and np.allclose(p.velocities, qd[0])
    assert np.allclose(p.accelerations, qdd[0])


@pytest.mark.parametrize('spoil', ['nan', 'non-unit', 'outside', 'no-points'])
def test_bad_setpoint_refused_and_reported(ros_context, spin, spoil):
    h = _Harness(ros_context, diagnostics_rate=50.0)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    good = _setpoint(*_traj2_sample())
    h.pub.publish(good)
    assert spin(h.executor, lambda: len(h.commands) == 1, 5.0)
    if spoil == 'outside':
        # 80 deg tilt: a unit, finite direction beyond the 75 deg workspace cone.
        g = math.radians(80.0)
        bad = _setpoint((math.sin(g), 0.0, -math.cos(g)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    else:
        bad = _setpoint(*_traj2_sample())
        r = bad.points[0].transforms[0].rotation
        if spoil == 'nan':
            bad.points[0].velocities[0].angular.x = float('nan')
        elif spoil == 'non-unit':
            r.x, r.y, r.z, r.w = 1.01 * r.x, 1.01 * r.y, 1.01 * r.z, 1.01 * r.w
        else:
            bad.points = []
    h.pub.publish(bad)
    assert spin(h.executor, lambda: h.ik.input.rejected == 1, 5.0)
    assert spin(h.executor, lambda: any(level_of(s) == ERROR
                                        for s in h.statuses('ik_node: tool_setpoint')), 5.0)
    # Nothing went out for the refused set-point: the last valid command stands.
    spin(h.executor, lambda: False, 0.1)
    assert len(h.commands) == 1
    assert h.ik.published == 1
    expected = {'nan': 'non-finite', 'non-unit': 'not unit', 'outside': 'outside the workspace',
                'no-points': 'one point'}[spoil]
    assert expected in h.ik.last_rejection


def test_stale_when_setpoints_stop(ros_context, spin):
    h = _Harness(ros_context, diagnostics_rate=50.0, input_timeout=0.05)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    assert spin(h.executor, lambda: any(level_of(s) == STALE
                                        for s in h.statuses('tool_setpoint input')), 5.0)


def test_runtime_parameter_change_validated(ros_context):
    h = _Harness(ros_context)
    result = h.ik.set_parameters([Parameter('workspace.max_tilt', value=2.0)])[0]
    assert not result.successful and 'out of range' in result.reason
    assert h.ik.get_parameter('workspace.max_tilt').value == pytest.approx(math.radians(75.0))
    result = h.ik.set_parameters([Parameter('workspace.max_tilt', value=0.5)])[0]
    assert result.successful and h.ik._max_tilt == 0.5
    result = h.ik.set_parameters([Parameter('terminal.inertia',
                                            value=[1.0, 0.001, 0.001, 0.0, 0.0, 0.0])])[0]
    assert not result.successful and 'triangle' in result.reason
    # A cross-parameter rule: the continuous rating cannot exceed the peak one.
    result = h.ik.set_parameters([Parameter('actuators.continuous_torque', value=80.0)])[0]
    assert not result.successful and 'exceeds actuators.max_torque' in result.reason
    assert h.ik.get_parameter('actuators.continuous_torque').value == 23.0


def test_bad_start_parameter_refused(ros_context):
    with pytest.raises(InvalidParameterValueException, match='triangle'):
        IkNode(context=ros_context, parameter_overrides=[
            Parameter('distal.inertia', value=[1.0, 0.001, 0.001, 0.0, 0.0, 0.0])])
    with pytest.raises(InvalidParameterValueException, match='exceeds'):
        IkNode(context=ros_context, node_name='ik2', parameter_overrides=[
            Parameter('actuators.continuous_torque', value=80.0)])
