"""trajectory_node's FollowJointTrajectory: an ActionClient as MoveIt uses it, and ros2 action.

The chain in one process (bringup.Suite: trajectory_node, ik_node, dynamics_node and the
simulated motor_node, chained directly) follows goals sent by an rclpy ActionClient: a
multi-point goal succeeds inside the goal tolerance; bad joints, a goal leaving the cone or
starting away from the wrist, a stale stamp are refused with their codes; a cancel stops on
the path within the stop's limits and holds; a new goal preempts the running one without a
jump of the set-points. Against a stalled plant (a stand-in publishing joint_states that never
move, or none) the goal aborts with PATH_TOLERANCE_VIOLATED and the node holds on the path.
`ros2 action send_goal` (the real tool) of a multi-point trajectory succeeds.
"""

import importlib.util
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance, JointTrajectoryControllerState
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory

from helpers import ros_env, stop_process
from orthowrist_ros.model import joint_trajectory as jt
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.moves import time_scaling
from orthowrist_ros.model.stepwise_plan import GOAL_CHECK_CHUNK
from orthowrist_ros.runtime.follow_joint_trajectory import AT_ONCE_SAMPLES, PREEMPTED
from orthowrist_ros.runtime.diagnostics import level_of, WARN
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.wire.codec import read_setpoint

pytestmark = pytest.mark.ros

ACTION = '/trajectory_node/follow_joint_trajectory'
NAMES = ['actuator_1', 'actuator_2']


def _duration(t: float) -> Duration:
    sec = math.floor(t)
    return Duration(sec=int(sec), nanosec=int(round((t - sec) * 1e9)))


def _goal(points, names=NAMES, velocities=True) -> FollowJointTrajectory.Goal:
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = list(names)
    for t, q in points:
        p = JointTrajectoryPoint(positions=[float(x) for x in q],
                                 time_from_start=_duration(t))
        if velocities:
            p.velocities = [0.0] * len(q)
        goal.trajectory.points.append(p)
    return goal


class _Client:
    """An ActionClient (as MoveIt's) and a set-point collector beside the node under test."""

    def __init__(self, ros_context, nodes) -> None:
        self.node = Node('moveit_like_client', context=ros_context)
        self.client = ActionClient(self.node, FollowJointTrajectory, ACTION)
        self.setpoints = []
        self.node.create_subscription(MultiDOFJointTrajectory, 'tool_setpoint',
                                      self.setpoints.append, COMMAND_QOS)
        self.states = []
        self.node.create_subscription(JointTrajectoryControllerState,
                                      '/trajectory_node/controller_state', self.states.append,
                                      10)
        self.executor = make_executor(ros_context)
        for node in list(nodes) + [self.node]:
            self.executor.add_node(node)

    def spin(self, spin, condition, timeout: float = 10.0) -> bool:
        return spin(self.executor, condition, timeout)

    def send(self, spin, goal, feedback=None):
        assert self.spin(spin, self.client.server_is_ready, 10.0)
        future = self.client.send_goal_async(goal, feedback_callback=feedback)
        assert self.spin(spin, future.done, 10.0)
        handle = future.result()
        assert handle.accepted  # every goal is; a refusal is its result
        return handle

    def result(self, spin, handle, timeout: float = 20.0):
        future = handle.get_result_async()
        assert self.spin(spin, future.done, timeout)
        return future.result()

    def directions(self, start: int = 0) -> np.ndarray:
        return np.array([read_setpoint(m)[1] for m in self.setpoints[start:]])

    def stamps(self, start: int = 0) -> np.ndarray:
        return np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                         for m in self.setpoints[start:]])

    def direction_rates(self) -> np.ndarray:
        # |dv| / dt between set-points received one after another [1/s] (a message the
        # subscription dropped under load makes a longer dt, not a jump).
        v, t = self.directions(), self.stamps() * 1e-9
        return np.linalg.norm(np.diff(v, axis=0), axis=1) / np.diff(t)


class _Wrist:
    """The chain in one process (bringup.Suite, direct) with trajectory 'none', and a client."""

    def __init__(self, ros_context, spin, **overrides) -> None:
        from orthowrist_ros.bringup.wrist_bringup import Suite
        # 500 Hz, and a stall of this shared machine caught up rather than skipped (a skip is
        # a gap the drives stop on: the goal would rightly abort).
        values = dict(trajectory='none', diagnostics_rate=0.2, rate=500.0, max_backlog=5.0,
                      **overrides)
        overrides = {'trajectory_node': [Parameter(k, value=v) for k, v in values.items()],
                     'motor_node': [Parameter('command_timeout', value=5.0),
                                    Parameter('max_command_age', value=10.0)]}
        self.suite = Suite(ros_context, overrides, record=False, chain='direct',
                           visualization=False)
        self.node = self.suite.trajectory
        self.c = _Client(ros_context, self.suite.nodes)
        assert self.c.spin(spin, lambda: self.node.follow._measured is not None, 10.0)

    def measured(self):
        return self.node.follow._measured[1]

    def destroy(self) -> None:
        self.c.executor.shutdown(timeout_sec=1.0)
        self.c.node.destroy_node()
        self.suite.destroy()


@pytest.fixture
def wrist(ros_context, spin):
    w = _Wrist(ros_context, spin)
    yield w
    w.destroy()


def test_a_multi_point_goal_succeeds_inside_the_goal_tolerance(wrist, spin):
    feedback = []
    points = [(0.8, (0.3, -0.2)), (1.6, (0.1, 0.25)), (2.4, (-0.2, 0.1)), (3.2, (0.05, 0.0))]
    handle = wrist.c.send(spin, _goal(points), feedback.append)
    reply = wrist.c.result(spin, handle)
    assert reply.status == GoalStatus.STATUS_SUCCEEDED
    assert reply.result.error_code == jt.SUCCESSFUL, reply.result.error_string
    # The wrist is where the last point is, inside the goal tolerance (0.01 rad, parameter).
    assert np.allclose(wrist.measured(), points[-1][1], atol=0.01)
    assert feedback and list(feedback[-1].feedback.joint_names) == NAMES
    errors = np.array([f.feedback.error.positions for f in feedback])
    assert np.abs(errors).max() < 0.05  # inside the path tolerance all the way
    # The set-points went through each point: the tool direction there (FK), and hold the last.
    v = wrist.c.directions()
    for _, q in points:
        target = kin.forward_kinematics(np.array([q]))[0]
        assert np.linalg.norm(v - target, axis=1).min() < 2e-3, q
    held = kin.forward_kinematics(np.array([points[-1][1]]))[0]
    assert wrist.c.spin(spin, lambda: np.allclose(wrist.c.directions()[-1], held, atol=1e-9))
    # ~/controller_state: the reference on the actuators, at rest at the last point.
    assert wrist.c.spin(spin, lambda: wrist.c.states and np.allclose(
        wrist.c.states[-1].reference.positions, points[-1][1], atol=1e-9))
    assert list(wrist.c.states[-1].joint_names) == NAMES
    report = wrist.node.follow.status('trajectory_node')
    assert report.name == 'trajectory_node: follow_joint_trajectory'
    values = {kv.key: kv.value for kv in report.values}
    assert values['results.SUCCESSFUL'] == '1' and values['active'] == 'False'


def test_a_goal_naming_the_passive_joints_at_the_actuators_closure_succeeds(wrist, spin):
    # A MoveIt group of all four joints: the passive positions those of the actuators'.
    names = ['passive_3', 'actuator_1', 'actuator_2', 'passive_4']
    points = []
    for t, (q1, q2) in ((1.0, (0.25, -0.15)), (2.0, (0.0, 0.1))):
        th3, th4 = kin.passive_motion_point(q1, q2, 0.0, 0.0)[:2]
        points.append((t, (th3, q1, q2, th4)))
    reply = wrist.c.result(spin, wrist.c.send(spin, _goal(points, names)))
    assert reply.result.error_code == jt.SUCCESSFUL, reply.result.error_string
    assert np.allclose(wrist.measured(), (0.0, 0.1), atol=0.01)
    # 0.01 rad off: refused, naming the point and the joint.
    bad = [(t, (q[0] + 0.01,) + q[1:]) for t, q in points]
    reply = wrist.c.result(spin, wrist.c.send(spin, _goal(bad, names)))
    assert reply.result.error_code == jt.INVALID_GOAL
    assert reply.result.error_string.startswith('point 0: passive_3 at ')
    report = wrist.node.follow.status('trajectory_node')
    assert level_of(report) == WARN
    assert report.message.startswith('last goal INVALID_GOAL: point 0')


@pytest.mark.parametrize('names, points, code, words', [
    (['actuator_1', 'elbow'], [(1.0, (0.1, 0.1))], jt.INVALID_JOINTS, "unknown joint 'elbow'"),
    (['actuator_2'], [(1.0, (0.1,))], jt.INVALID_JOINTS, 'misses actuator_1'),
    # 1.3 rad on both actuators: the tool tilted 79 deg, the cone is 75.
    (NAMES, [(1.0, (0.6, 0.6)), (2.0, (1.3, 1.3))], jt.INVALID_GOAL,
     'between points 0 and 1 (t = '),
    (NAMES, [(0.05, (0.5, 0.0))], jt.INVALID_GOAL, 'actuator_1 rate'),
    (NAMES, [(0.0, (0.2, 0.0)), (1.0, (0.3, 0.0))], jt.INVALID_GOAL,
     'starts 0.2 rad from where the wrist is'),
])
def test_bad_goals_are_refused_with_their_code_and_nothing_moves(wrist, spin, names, points,
                                                                 code, words):
    reply = wrist.c.result(spin, wrist.c.send(spin, _goal(points, names)))
    assert reply.status == GoalStatus.STATUS_ABORTED
    assert reply.result.error_code == code and words in reply.result.error_string, \
        reply.result.error_string
    if 'tilted' in reply.result.error_string:
        assert 'workspace.max_tilt 75.000 deg' in reply.result.error_string
    assert wrist.node.state == 'idle' and wrist.node.published == 0


def test_hostile_goals_are_refused_naming_the_point_and_nothing_raises(wrist, spin):
    # What a client can put in the messages: a velocity of 1e308 rad/s, the longest Duration
    # (2^31 - 1 s), a NaN, a point 1 ns after the one before. Refused by the checks, none by
    # an exception caught as a fault.
    huge = _goal([(0.5, (0.1, 0.0)), (1.0, (0.1, 0.0)), (1.5, (0.1, 0.0))])
    huge.trajectory.points[1].velocities = [1e308, 0.0]
    longest = _goal([(0.5, (0.1, 0.0)), (1.0, (0.1, 0.0))])
    longest.trajectory.points[1].time_from_start = Duration(sec=2**31 - 1, nanosec=0)
    nan = _goal([(0.5, (0.1, math.nan))])
    close = _goal([(0.5, (0.01, 0.0)), (1.0, (0.01, 0.0))], velocities=False)
    close.trajectory.points[1].time_from_start = Duration(sec=0, nanosec=500_000_001)
    close.trajectory.points[1].positions = [0.02, 0.0]
    for goal, words in ((huge, 'between points 0 and 1'), (longest, 'point 1'),
                        (nan, 'point 0: positions'), (close, 'at point 0')):
        reply = wrist.c.result(spin, wrist.c.send(spin, goal))
        assert reply.result.error_code == jt.INVALID_GOAL, reply.result.error_string
        assert words in reply.result.error_string, reply.result.error_string
    assert len(reply.result.error_string) < 400
    assert wrist.node.faults == 0 and wrist.node.state == 'idle'
    assert wrist.node.published == 0


def test_a_goal_leaving_the_cone_names_the_point_and_the_limit(wrist, spin):
    reply = wrist.c.result(spin, wrist.c.send(spin, _goal([(1.0, (1.3, 1.3))])))
    text = reply.result.error_string
    assert reply.result.error_code == jt.INVALID_GOAL
    assert text.startswith('between the start and point 0 (t = ')
    assert 'leaves the workspace cone' in text and 'workspace.max_tilt 75.000 deg' in text


def test_a_trajectory_stamped_to_end_in_the_past_is_old(wrist, spin):
    goal = _goal([(1.0, (0.1, 0.0))])
    now = wrist.node.get_clock().now().nanoseconds - 5_000_000_000
    goal.trajectory.header.stamp.sec, goal.trajectory.header.stamp.nanosec = divmod(
        now, 1_000_000_000)
    reply = wrist.c.result(spin, wrist.c.send(spin, goal))
    assert reply.result.error_code == jt.OLD_HEADER_TIMESTAMP, reply.result.error_string


def _stop_limits(node):
    # The stop of the path's time from s' = 1 (pause_acceleration, pause_jerk): its duration
    # and the plan time it covers.
    prof, _ = time_scaling(0.0, 1.0, 0.0, 0.0, node.params['pause_acceleration'],
                           node.params['pause_jerk'])
    return prof.duration, prof.at_time(prof.duration)[0][0]


def test_a_cancel_stops_on_the_path_within_the_stop_limits_and_holds(wrist, spin):
    node = wrist.node
    handle = wrist.c.send(spin, _goal([(1.5, (0.4, -0.3)), (3.0, (-0.3, 0.3))]))
    assert wrist.c.spin(spin, lambda: node.plan_time > 1.0)
    plan = node.plan
    n = len(wrist.c.setpoints)
    cancel = handle.cancel_goal_async()
    assert wrist.c.spin(spin, cancel.done)
    reply = wrist.c.result(spin, handle)
    assert reply.status == GoalStatus.STATUS_CANCELED
    # At rest when the result came, on the path, no farther than the stop covers, within its
    # duration (of set-point stamps) of the last set-point before it.
    assert node.state == 'holding' and node.plan is plan
    duration, distance = _stop_limits(node)
    stop_time, stop_stamp = node.follow.stop_started
    assert 0.0 <= node.plan_time - stop_time <= distance + 1e-6
    held = plan.sample_point(node.plan_time)[0]
    assert wrist.c.spin(spin, lambda: len(wrist.c.setpoints) > n + 20
                        and np.allclose(wrist.c.directions()[-1], held, atol=1e-9))
    v, stamps = wrist.c.directions(n), wrist.c.stamps(n)
    at_rest = np.flatnonzero(np.all(np.abs(v - held) <= 1e-12, axis=1))
    assert (stamps[at_rest[0]] - stop_stamp) * 1e-9 <= duration + 2.0 / node.params['rate']
    tilt = np.degrees(np.arccos(-v[:, 2]))
    assert tilt.max() < 75.0
    # The stop's actuator accelerations within the pre-flight's limit.
    qdd = np.array([kin.ik_point(*read_setpoint(m)[1:])[2][:2] for m in wrist.c.setpoints[n:]])
    assert np.abs(qdd).max() <= node.params['max_joint_acceleration']


def test_a_new_goal_preempts_the_running_one_without_a_jump(wrist, spin):
    node = wrist.node
    first = wrist.c.send(spin, _goal([(1.5, (0.4, -0.3)), (3.0, (-0.3, 0.3))]))
    assert wrist.c.spin(spin, lambda: node.plan_time > 1.0)
    second = wrist.c.send(spin, _goal([(1.0, (0.0, 0.2)), (2.0, (0.1, 0.1))]))
    old = wrist.c.result(spin, first)
    assert old.status == GoalStatus.STATUS_ABORTED
    assert old.result.error_code == jt.INVALID_GOAL and 'preempted' in old.result.error_string
    new = wrist.c.result(spin, second)
    assert new.result.error_code == jt.SUCCESSFUL, new.result.error_string
    assert np.allclose(wrist.measured(), (0.1, 0.1), atol=0.01)
    # No jump: the set-points' directions change no faster than the wrist's top speed allows
    # (|dv/dt| <= |qd| of both actuators at 8.5 rad/s).
    assert wrist.c.direction_rates().max() < 2.0 * 8.5


def test_the_joint_trajectory_topic_plays_a_good_trajectory_and_refuses_a_bad_one(
        wrist, spin):
    node = wrist.node
    pub = wrist.c.node.create_publisher(JointTrajectory, '/trajectory_node/joint_trajectory',
                                        10)
    assert wrist.c.spin(spin, lambda: pub.get_subscription_count() > 0)
    pub.publish(_goal([(0.5, (0.1, 0.1))], names=['actuator_1', 'elbow']).trajectory)
    assert wrist.c.spin(spin, lambda: node.follow.rejected_topic == 1)
    assert node.published == 0
    pub.publish(_goal([(0.5, (0.1, 0.1)), (1.0, (0.2, -0.1))]).trajectory)
    assert wrist.c.spin(spin, lambda: node.follow.results.get('SUCCESSFUL') == 1)
    assert np.allclose(wrist.measured(), (0.2, -0.1), atol=0.01)


class _StageWatch:
    """What each tick's check_step did: the stream before it, the stages it ran."""

    def __init__(self, node) -> None:
        # (set-points published, the last one's stamp [ns] and motion, the run, its stages)
        self.calls = []
        self.runs = []  # every run seen being checked, in order
        follow = node.follow
        step = follow.check_step

        def watched():
            run = follow.checking
            before = None if run is None else run.check.steps
            stream = (node.published, node.last_stamp_ns, node._last_motion)
            step()
            if run is not None:
                if run not in self.runs:
                    self.runs.append(run)
                self.calls.append(stream + (run, run.check.steps - before))
        follow.check_step = watched


def _stages(seconds: float, rate: float = 500.0) -> int:
    # A goal's stages: the build, then three per chunk (sampling and kinematic limits, the
    # passive joints, the inverse dynamics).
    return 1 + 3 * math.ceil(jt.check_samples(seconds, rate) / GOAL_CHECK_CHUNK)


def test_a_long_goal_is_checked_a_stage_per_tick_while_the_chain_streams(wrist, spin):
    node, follow = wrist.node, wrist.node.follow
    # First a short goal, so that the stream holds and streams a set-point every tick.
    first = wrist.c.result(spin, wrist.c.send(spin, _goal([(0.2, (0.05, 0.0))])))
    assert first.result.error_code == jt.SUCCESSFUL, first.result.error_string
    assert jt.check_samples(0.2, 500.0) <= AT_ONCE_SAMPLES  # that one at once
    assert wrist.c.spin(spin, lambda: node.state == 'holding')
    watch = _StageWatch(node)
    stops, skipped = wrist.suite.motor.stops, node.skipped_ticks
    seconds = 6.0  # 3001 samples at 500 Hz: 24 chunks
    handle = wrist.c.send(spin, _goal([(seconds, (0.2, -0.1))]))
    assert wrist.c.spin(spin, lambda: watch.runs and follow.checking is None)
    run = watch.runs[0]
    assert run.check.steps == _stages(seconds) and run.plan is not None
    # One stage a tick, after that tick's set-points: the stream went on meanwhile, a
    # set-point for every tick of the grid (none skipped), holding where it was (nothing
    # moved before the check was done); the drives never stopped.
    ran = [call for call in watch.calls if call[3] is run]
    assert [call[4] for call in ran] == [1] * _stages(seconds)
    (out0, stamp0, held), (out1, stamp1, _) = ran[0][:3], ran[-1][:3]
    assert out1 - out0 == (stamp1 - stamp0) // node.tick_period_ns > len(ran) // 2
    assert all(call[2] == held for call in ran)
    assert node.skipped_ticks == skipped and wrist.suite.motor.stops == stops
    reply = wrist.c.result(spin, handle, timeout=seconds + 15.0)
    assert reply.result.error_code == jt.SUCCESSFUL, reply.result.error_string
    assert np.allclose(wrist.measured(), (0.2, -0.1), atol=0.01)


def test_a_long_goal_failing_late_is_refused_with_the_whole_checks_words(wrist, spin):
    node, follow = wrist.node, wrist.node.follow
    watch = _StageWatch(node)
    # Out to 1.3 rad on both actuators after 4 s: the tool leaves the cone (75 deg) late.
    points = [(1.0, (0.3, 0.3)), (4.0, (0.3, 0.3)), (6.0, (1.3, 1.3))]
    reply = wrist.c.result(spin, wrist.c.send(spin, _goal(points)))
    assert reply.status == GoalStatus.STATUS_ABORTED
    text = reply.result.error_string
    assert reply.result.error_code == jt.INVALID_GOAL
    assert text.startswith('between points 1 and 2 (t = ') and 'leaves the workspace cone' in text
    # The same words as the model's check of the trajectory in one call; stages up to the
    # failing chunk's, nothing streamed.
    run = watch.runs[0]
    assert run.check.plan.check(**follow.checks.limits(run.where)) == text
    assert 1 + 3 < run.check.steps < _stages(6.0)
    assert node.state == 'idle' and node.published == 0 and follow.checking is None


def test_a_cancel_while_the_goal_is_checked_ends_it_canceled_before_anything_moves(wrist, spin):
    node, follow = wrist.node, wrist.node.follow
    watch = _StageWatch(node)
    handle = wrist.c.send(spin, _goal([(60.0, (0.2, -0.1))]))  # 706 stages at 500 Hz
    assert wrist.c.spin(spin, lambda: watch.runs and watch.runs[0].check.steps >= 2)
    cancel = handle.cancel_goal_async()
    assert wrist.c.spin(spin, cancel.done)
    assert len(cancel.result().goals_canceling) == 1
    reply = wrist.c.result(spin, handle)
    assert reply.status == GoalStatus.STATUS_CANCELED
    assert reply.result.error_code == jt.SUCCESSFUL
    assert 'canceled while its trajectory was checked' in reply.result.error_string
    assert watch.runs[0].check.steps < _stages(60.0)  # its check not done
    assert follow.checking is None and follow.active is None
    assert node.state == 'idle' and node.published == 0
    assert follow.results == {'CANCELED': 1}


def test_a_goal_checked_when_a_new_one_comes_is_preempted_before_anything_moves(wrist, spin):
    node, follow = wrist.node, wrist.node.follow
    watch = _StageWatch(node)
    first = wrist.c.send(spin, _goal([(60.0, (0.2, -0.1))]))
    assert wrist.c.spin(spin, lambda: watch.runs and watch.runs[0].check.steps >= 2)
    second = wrist.c.send(spin, _goal([(1.0, (0.1, 0.0))]))  # a stage a tick too
    old = wrist.c.result(spin, first)
    assert old.status == GoalStatus.STATUS_ABORTED
    assert old.result.error_code == jt.INVALID_GOAL and old.result.error_string == PREEMPTED
    new = wrist.c.result(spin, second)
    assert new.result.error_code == jt.SUCCESSFUL, new.result.error_string
    # The first never played: the one plan started is the second's.
    assert watch.runs[0].plan is None and node.plan is watch.runs[1].plan
    assert node.plan.duration == pytest.approx(1.0)
    assert np.allclose(wrist.measured(), (0.1, 0.0), atol=0.01)
    assert follow.results == {'INVALID_GOAL': 1, 'SUCCESSFUL': 1}


class _StalledPlant:
    """joint_states of a wrist that never moves (or of none, once silenced), at 500 Hz."""

    def __init__(self, ros_context) -> None:
        self.node = Node('stalled_plant', context=ros_context)
        self.pub = self.node.create_publisher(JointState, 'joint_states', COMMAND_QOS)
        self.silent = False
        self.node.create_timer(0.002, self.tick)

    def tick(self) -> None:
        if self.silent:
            return
        msg = JointState(name=list(kin.JOINT_NAMES), position=[0.0] * 4, velocity=[0.0] * 4,
                         effort=[0.0] * 4)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)


@pytest.fixture
def stalled(ros_context, spin):
    """Yield (trajectory_node without a trajectory, a _StalledPlant, a _Client of both)."""
    from orthowrist_ros.nodes.trajectory_node import TrajectoryNode
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('trajectory', value='none')])
    plant = _StalledPlant(ros_context)
    c = _Client(ros_context, [node, plant.node])
    try:
        assert c.spin(spin, lambda: node.follow._measured is not None)
        yield node, plant, c
    finally:
        c.node.destroy_node()
        plant.node.destroy_node()
        node.destroy_node()


@pytest.mark.parametrize('silent', [False, True])
def test_a_stalled_plant_aborts_the_goal_and_the_node_holds_on_the_path(stalled, spin, silent):
    node, plant, c = stalled
    goal = _goal([(1.0, (0.3, -0.2)), (2.0, (0.0, 0.0))])
    if silent:  # a path tolerance the stalled wrist keeps to: only the silence aborts
        goal.path_tolerance = [JointTolerance(name=n, position=1.0) for n in NAMES]
    handle = c.send(spin, goal)
    if silent:
        assert c.spin(spin, lambda: node.plan_time > 0.1)
        plant.silent = True
    reply = c.result(spin, handle)
    assert reply.status == GoalStatus.STATUS_ABORTED
    assert reply.result.error_code == jt.PATH_TOLERANCE_VIOLATED
    words = 'no joint_states for' if silent else 'actuator_1 position error'
    assert words in reply.result.error_string, reply.result.error_string
    # The node stops on the path and holds there, long before the trajectory's end.
    assert c.spin(spin, lambda: node.state == 'holding')
    assert node.plan_time < node.plan.duration


def test_a_goal_the_stalled_plant_never_reaches_violates_the_goal_tolerance(stalled, spin):
    # The path tolerance erased (-1, as JTC): the goal waits goal_time_tolerance after the
    # last point, then aborts GOAL_TOLERANCE_VIOLATED; the node holds at the end.
    node, _, c = stalled
    goal = _goal([(0.5, (0.1, 0.0))])
    goal.path_tolerance = [JointTolerance(name=n, position=-1.0) for n in NAMES]
    goal.goal_time_tolerance = _duration(0.3)
    reply = c.result(spin, c.send(spin, goal))
    assert reply.result.error_code == jt.GOAL_TOLERANCE_VIOLATED, reply.result.error_string
    text = reply.result.error_string
    assert text.startswith('Aborted due to goal_time_tolerance exceeding by ')
    assert 'actuator_1 position error 0.1 rad beyond 0.01 rad' in text
    assert node.state == 'holding' and node.plan_time == node.plan.duration


def _ros2() -> str:
    beside = Path(sys.executable).parent / 'ros2'
    if beside.is_file() and importlib.util.find_spec('ros2action'):
        return str(beside)
    found = shutil.which('ros2')
    if found:
        return found
    reason = 'no `ros2 action` (ros2action): `make ros-tools` or a ROS 2 Jazzy install'
    if os.environ.get('ORTHOWRIST_REQUIRE_ROS_TOOLS') == '1':  # .ci/run: it must run
        pytest.fail(reason)
    pytest.skip(reason)


def test_ros2_action_send_goal_of_a_multi_point_trajectory_succeeds(wrist, spin, domain_id):
    ros2 = _ros2()
    goal = ('{trajectory: {joint_names: [actuator_1, actuator_2], points: ['
            '{positions: [0.2, -0.1], velocities: [0.0, 0.0], time_from_start: {sec: 1}}, '
            '{positions: [-0.1, 0.2], velocities: [0.0, 0.0], time_from_start: {sec: 2}}, '
            '{positions: [0.0, 0.05], velocities: [0.0, 0.0], time_from_start: {sec: 3}}]}}')
    proc = subprocess.Popen([ros2, 'action', 'send_goal', ACTION,
                             'control_msgs/action/FollowJointTrajectory', goal],
                            env=ros_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        wrist.c.spin(spin, lambda: proc.poll() is not None, 60.0)
        out = proc.communicate(timeout=10.0)[0] if proc.poll() is not None else ''
    finally:
        stop_process(proc)
    assert proc.returncode == 0, out
    assert 'error_code: 0' in out and 'SUCCEEDED' in out, out
    assert np.allclose(wrist.measured(), (0.0, 0.05), atol=0.01)


def test_the_action_timers_work_in_the_chains_slack_when_it_has_one(ros_context):
    # In the direct chain a timer of trajectory_node's own, firing at any phase of the tick
    # grid, would delay a tick: its work goes to a slot of the chain's slack (CycleSlack).
    from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

    class Slack:
        def __init__(self):
            self.jobs = []

        def submit(self, job, on_fault):
            self.jobs.append(job)

    node = TrajectoryNode(context=ros_context)
    try:
        follow = node.follow
        follow.controller_state_callback()  # no slack: published now
        node.cycle_slack = slack = Slack()
        follow.controller_state_callback()
        follow.monitor_callback()  # no goal: nothing to watch, no slot taken
        assert slack.jobs == [follow.publish_controller_state]
        slack.jobs[0]()  # what the slot runs
    finally:
        node.destroy_node()
