"""trajectory_node: set-points of the plans, pre-flight refusal, services, direction goals."""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from orthowrist_ros.nodes.diagnostics import ERROR, level_of
from builders import stamp_seconds
from orthowrist_ros.nodes.codec import read_setpoint
from orthowrist_ros.nodes.runtime import COMMAND_QOS, make_executor
from orthowrist_ros.nodes.trajectory_node import HOLDING, MOVING, PAUSED, TrajectoryNode

pytestmark = pytest.mark.ros


class _Harness:
    def __init__(self, ros_context, **overrides):
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        self.node = TrajectoryNode(context=ros_context, parameter_overrides=params)
        self.peer = Node('peer', context=ros_context)
        self.setpoints, self.diagnostics = [], []
        self.peer.create_subscription(MultiDOFJointTrajectory, 'tool_setpoint',
                                      self.setpoints.append, COMMAND_QOS)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics',
                                      self.diagnostics.append, 10)
        self.goal = self.peer.create_publisher(Vector3Stamped, 'tool_direction_goal',
                                               COMMAND_QOS)
        self.executor = make_executor(ros_context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)

    def call(self, spin, srv_type, name, request):
        client = self.peer.create_client(srv_type, f'/trajectory_node/{name}')
        assert spin(self.executor, client.service_is_ready, 5.0)
        future = client.call_async(request)
        assert spin(self.executor, future.done, 5.0)
        return future.result()

    def directions(self):
        return np.array([read_setpoint(m)[1] for m in self.setpoints])


def test_traj_two_streams_from_home_and_follows_the_circle(ros_context, spin):
    h = _Harness(ros_context, trajectory='two', revolutions=0.5)
    assert h.setpoints == []  # nothing before a start
    reply = h.call(spin, Trigger, 'start', Trigger.Request())
    assert reply.success, reply.message
    plan = h.node.plan
    assert spin(h.executor, lambda: h.node.state == HOLDING, 15.0)
    spin(h.executor, lambda: False, 0.05)
    v = h.directions()
    stamps = np.array([stamp_seconds(m.header.stamp) for m in h.setpoints])
    assert np.all(np.diff(stamps) > 0.0)
    assert np.allclose(v[0], [0.0, 0.0, -1.0], atol=1e-3)  # approach starts at home
    # Every set-point lies on the plan: the circle at 45 deg or the approach to it.
    tilt = np.degrees(np.arccos(-v[:, 2]))
    assert tilt.max() == pytest.approx(45.0, abs=1e-3)
    assert np.allclose(v[-1], plan.sample_point(plan.duration)[0], atol=1e-9)
    # The held direction keeps coming after the end, with zero motion.
    n = len(h.setpoints)
    assert spin(h.executor, lambda: len(h.setpoints) > n + 5, 5.0)
    _, v_end, vd_end, _ = read_setpoint(h.setpoints[-1])
    assert np.allclose(vd_end, 0.0)
    # Each message: one point, joint 'tool', tool tip L v.
    m = h.setpoints[len(h.setpoints) // 2]
    assert list(m.joint_names) == ['tool'] and m.header.frame_id == 'wrist_base'
    tip = m.points[0].transforms[0].translation
    assert np.allclose([tip.x, tip.y, tip.z], 0.15 * np.array(read_setpoint(m)[1]))


@pytest.mark.parametrize('overrides, words', [
    ({'trajectory': 'one', 'form': 'literal'}, 'singular'),
    ({'trajectory': 'two', 'gamma': math.radians(80.0)}, 'leaves the workspace'),
    # 9.4e8 set-points: checking them all took minutes and 7.5 GB in the service callback.
    ({'trajectory': 'two', 'speed': 0.001, 'revolutions': 1000.0}, 'a pre-flight checks'),
])
def test_preflight_refuses_before_any_setpoint(ros_context, spin, overrides, words):
    h = _Harness(ros_context, diagnostics_rate=0.1, **overrides)
    reply = h.call(spin, Trigger, 'start', Trigger.Request())
    assert not reply.success and words in reply.message
    assert spin(h.executor, lambda: any(
        s.name == 'trajectory_node: preflight' and level_of(s) == ERROR
        for a in h.diagnostics for s in a.status), 5.0)
    spin(h.executor, lambda: False, 0.1)
    assert h.setpoints == [] and h.node.published == 0


def test_pause_resume_and_stop_on_the_path(ros_context, spin):
    h = _Harness(ros_context, trajectory='two', revolutions=3.0)
    assert h.call(spin, Trigger, 'start', Trigger.Request()).success
    assert spin(h.executor, lambda: h.node.plan_time > 1.2, 10.0)  # past the approach, at speed
    assert h.call(spin, SetBool, 'pause', SetBool.Request(data=True)).success
    assert spin(h.executor, lambda: h.node.state == PAUSED, 5.0)
    n = len(h.setpoints)
    assert spin(h.executor, lambda: len(h.setpoints) > n + 10, 5.0)
    v = h.directions()[n:]
    assert len(v) > 10 and np.allclose(v, v[0], atol=1e-12)  # at rest on the path
    # The slow-down was smooth: direction rates fall without a jump.
    rates = [np.linalg.norm(read_setpoint(m)[2]) for m in h.setpoints]
    assert np.abs(np.diff(rates)).max() < 0.05 * max(rates)
    assert h.call(spin, SetBool, 'pause', SetBool.Request(data=False)).success
    assert spin(h.executor, lambda: h.node.state == MOVING and h.node.time_scale > 0.99, 5.0)
    assert h.call(spin, Trigger, 'stop', Trigger.Request()).success
    assert spin(h.executor, lambda: h.node.state == HOLDING, 5.0)
    assert h.node.plan_time < h.node.plan.duration  # stopped early, on the path


def test_direction_goal_moves_there(ros_context, spin):
    h = _Harness(ros_context, trajectory='none')
    assert spin(h.executor, lambda: h.goal.get_subscription_count() > 0, 5.0)
    goal = Vector3Stamped()
    goal.header.frame_id = 'wrist_base'
    goal.vector.x, goal.vector.y, goal.vector.z = 0.3, -0.2, -0.9  # not normalised
    h.goal.publish(goal)
    assert spin(h.executor, lambda: h.node.state == MOVING, 5.0)
    assert spin(h.executor, lambda: h.node.state == HOLDING, 10.0)
    target = np.array([0.3, -0.2, -0.9]) / np.linalg.norm([0.3, -0.2, -0.9])
    # The last set-points may still be in flight when the node reports HOLDING.
    assert spin(h.executor, lambda: np.allclose(h.directions()[-1], target, atol=1e-9), 2.0)
    # A goal outside the cone is refused and nothing moves.
    goal.vector.x, goal.vector.y, goal.vector.z = 1.0, 0.0, -0.05
    n = h.node.published
    h.goal.publish(goal)
    assert spin(h.executor, lambda: h.node.preflight_error is not None, 5.0)
    assert 'outside the workspace' in h.node.preflight_error
    assert h.node.state == HOLDING
    assert np.allclose(h.directions()[n:], target, atol=1e-9)
