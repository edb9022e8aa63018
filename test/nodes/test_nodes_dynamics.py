"""dynamics_node: feed-forward torques, tool wrench, forward command, saturation diagnostics."""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from helpers import latest_status
from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.interface import ERROR, OK, STALE, WARN
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from builders import new_joint_command
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor

pytestmark = pytest.mark.ros
MODEL = dyn.WristModel.from_parameters()


def _command(qa, qad, qadd, stamp_ns=5_000_000_321):
    q, qd, qdd = kin.actuator_motion(np.array([qa]), np.array([qad]), np.array([qadd]))
    msg = new_joint_command()
    p = msg.points[0]
    p.positions, p.velocities, p.accelerations = q[0].tolist(), qd[0].tolist(), qdd[0].tolist()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg, (q, qd, qdd)


class _Harness:
    def __init__(self, ros_context, **overrides):
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.node = DynamicsNode(context=ros_context, parameter_overrides=params)
        self.peer = Node('peer', context=ros_context)
        self.pub = self.peer.create_publisher(JointTrajectory, 'joint_commands', COMMAND_QOS)
        self.wrench = self.peer.create_publisher(WrenchStamped, 'tool_wrench', COMMAND_QOS)
        self.torques, self.diagnostics, self.forward = [], [], []
        self.peer.create_subscription(JointState, 'torque_commands', self.torques.append,
                                      COMMAND_QOS)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics',
                                      self.diagnostics.append, 10)
        self.peer.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                      self.forward.append, COMMAND_QOS)
        self.executor = make_executor(ros_context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)

    def latest(self, name):
        return latest_status(self.diagnostics, name)

    def values(self, name):
        return {kv.key: kv.value for kv in self.latest(name).values}


def test_torque_command_is_inverse_dynamics_with_stamp(ros_context, spin):
    h = _Harness(ros_context, forward_command_topic='effort_controller/commands')
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0
                and h.forward == [] and h.peer.count_publishers('effort_controller/commands'),
                5.0)
    msg, (q, qd, qdd) = _command([0.4, -0.2], [3.0, -1.0], [20.0, 15.0])
    h.pub.publish(msg)
    assert spin(h.executor, lambda: len(h.torques) == 1 and len(h.forward) == 1, 5.0)
    out = h.torques[0]
    expected = dyn.inverse_dynamics_joints(MODEL, q, qd, qdd)[0]
    assert list(out.name) == ['actuator_1', 'actuator_2']
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (5, 321)
    assert np.allclose(out.effort, expected, rtol=1e-9)
    assert np.allclose(out.position, q[0, :2]) and np.allclose(out.velocity, qd[0, :2])
    assert np.allclose(h.forward[0].data, expected)


def test_tool_wrench_adds_the_tool_tip_moment(ros_context, spin):
    h = _Harness(ros_context)
    assert spin(h.executor, lambda: h.wrench.get_subscription_count() > 0, 5.0)
    w = WrenchStamped()
    w.header.frame_id = 'wrist_base'
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = 40.0, -25.0, 10.0
    w.wrench.torque.z = 0.5
    h.wrench.publish(w)
    assert spin(h.executor, lambda: h.node.wrench.monitor.count == 1, 5.0)
    msg, (q, qd, qdd) = _command([0.3, 0.5], [1.0, 2.0], [0.0, 0.0])
    h.pub.publish(msg)
    assert spin(h.executor, lambda: len(h.torques) == 1, 5.0)
    v = kin.forward_kinematics(q[:, :2])
    ext = dyn.tool_tip_moment(v, np.array([[40.0, -25.0, 10.0]]), 0.15,
                              np.array([[0.0, 0.0, 0.5]]))
    expected = dyn.inverse_dynamics_joints(MODEL, q, qd, qdd, ext)[0]
    plain = dyn.inverse_dynamics_joints(MODEL, q, qd, qdd)[0]
    assert np.abs(expected - plain).max() > 1.0  # the load matters here
    assert np.allclose(h.torques[0].effort, expected, rtol=1e-9)


def _run_and_report(h, spin, qa, qad, qadd, n=5):
    target = len(h.torques) + n
    for k in range(n):
        # Stamps go on increasing across calls: a repeated stamp is refused as out of order.
        stamp = 1_000_000_000 + (len(h.torques) + k) * 1_000_000
        h.pub.publish(_command(qa, qad, qadd, stamp_ns=stamp)[0])
    assert spin(h.executor, lambda: len(h.torques) == target, 5.0)
    h.diagnostics.clear()
    h.node.diagnostics.publish()
    assert spin(h.executor, lambda: h.latest('dynamics_node: actuator_1 speed') is not None,
                5.0)


def test_speed_levels_nominal_and_max(ros_context, spin):
    h = _Harness(ros_context, diagnostics_rate=0.1)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    _run_and_report(h, spin, [0.2, 0.1], [5.0, 1.0], [0.0, 0.0])
    s1 = h.latest('dynamics_node: actuator_1 speed')
    assert level_of(s1) == WARN  # 5 rad/s: above nominal 3.27, below max 8.51
    vals = h.values('dynamics_node: actuator_1 speed')
    assert float(vals['value']) == pytest.approx(5.0, rel=1e-3)
    assert float(vals['limit']) == pytest.approx(8.508, rel=1e-3)
    assert float(vals['margin']) == pytest.approx(3.508, rel=1e-3)
    assert float(vals['warn_limit']) == pytest.approx(3.272, rel=1e-3)
    assert level_of(h.latest('dynamics_node: actuator_2 speed')) == OK
    _run_and_report(h, spin, [0.2, 0.1], [1.0, -9.5], [0.0, 0.0])
    assert level_of(h.latest('dynamics_node: actuator_2 speed')) == ERROR
    assert int(h.values('dynamics_node: actuator_2 speed')['count_above_limit']) == 5


def test_torque_peak_error_and_rms_warning(ros_context, spin):
    h = _Harness(ros_context, diagnostics_rate=0.1)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    # 2500 rad/s^2 on ~0.015 kg m^2: ~37 N m, above the 23 N m continuous rating.
    _run_and_report(h, spin, [0.1, 0.1], [0.0, 0.0], [2500.0, 0.0])
    assert level_of(h.latest('dynamics_node: actuator_1 torque')) == OK
    assert level_of(h.latest('dynamics_node: actuator_1 torque_rms')) == WARN
    # 8000 rad/s^2: ~120 N m, beyond the 74 N m peak.
    _run_and_report(h, spin, [0.1, 0.1], [0.0, 0.0], [8000.0, 0.0])
    s = h.latest('dynamics_node: actuator_1 torque')
    assert level_of(s) == ERROR
    assert float(h.values('dynamics_node: actuator_1 torque')['margin']) < 0.0


def test_outside_workspace_is_refused_and_stale(ros_context, spin):
    h = _Harness(ros_context, diagnostics_rate=0.1, input_timeout=0.05)
    assert spin(h.executor, lambda: h.pub.get_subscription_count() > 0, 5.0)
    h.pub.publish(_command([1.45, 0.0], [0.0, 0.0], [0.0, 0.0])[0])
    assert spin(h.executor, lambda: h.node.commands.rejected_by.get('outside_workspace'), 5.0)
    assert h.torques == [] and h.node.outside == 1  # refused, not just flagged
    h.node.diagnostics.publish()
    assert spin(h.executor, lambda: h.latest('dynamics_node: workspace') is not None, 5.0)
    assert level_of(h.latest('dynamics_node: workspace')) == ERROR
    spin(h.executor, lambda: False, 0.1)
    h.node.diagnostics.publish()
    assert spin(h.executor, lambda: level_of(
        h.latest('dynamics_node: joint_commands input')) == STALE, 5.0)
    assert level_of(h.latest('dynamics_node: workspace')) == OK
