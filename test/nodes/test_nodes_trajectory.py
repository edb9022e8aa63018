"""trajectory_node: set-points of the plans, pre-flight refusal, services, direction goals."""

import math

import numpy as np
import pytest
from hypothesis import example, given, HealthCheck, settings, strategies as st
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from helpers import latest_status
from orthowrist_ros.interface import ERROR
from orthowrist_ros.runtime.diagnostics import level_of
from builders import stamp_seconds
from orthowrist_ros.wire.codec import read_setpoint
from orthowrist_ros.model.limits import JointLimits
from orthowrist_ros.model.moves import point_to_point
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.setpoint_stream import HOLDING, MOVING, PAUSED
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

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


def _goal_message(v, frame='wrist_base'):
    msg = Vector3Stamped()
    msg.header.frame_id = frame
    msg.vector.x, msg.vector.y, msg.vector.z = v
    return msg


def _burst(n):
    # n distinct directions in the cone (tilt 0.1 - 0.6 rad, all azimuths).
    return [(math.sin(0.1 + 0.5 * i / n) * math.cos(2.4 * i),
             math.sin(0.1 + 0.5 * i / n) * math.sin(2.4 * i), -math.cos(0.1 + 0.5 * i / n))
            for i in range(n)]


def _near(got, want):
    # The goal as the node keeps it: normalised again (an ulp from the message's numbers).
    return len(got) == len(want) and np.allclose(got, want, rtol=0.0, atol=1e-15)


def _count_plans(node):
    # goal_move builds a goal's move (go_to's, and the first step of a goal's planning).
    planned = []
    goal_move = node.stream.goal_move

    def counted(v):
        planned.append(v)
        return goal_move(v)
    node.stream.goal_move = counted
    return planned


def _plan_through(node) -> int:
    # The steps the ticks would run, here without a timer; how many it took.
    steps = 0
    while node.plan_step():
        steps += 1
        assert steps < 10_000
    return steps + 1


@pytest.mark.parametrize('start', [False, True], ids=['from idle', 'while moving'])
def test_a_burst_of_goals_plans_once_and_ends_at_the_last_goal(ros_context, spin, start):
    # Each goal was planned in its callback (1 - 2.5 ms): a flood stalled the 1 kHz stream.
    # Now the callback keeps the newest goal; a tick takes it once its set-points are out.
    h = _Harness(ros_context, trajectory='two' if start else 'none')
    if start:
        assert h.call(spin, Trigger, 'start', Trigger.Request()).success
        assert spin(h.executor, lambda: h.node.plan_time > 0.3, 10.0)
    planned = _count_plans(h.node)
    state = h.node.state
    goals = _burst(1000)
    for v in goals:  # between two spins: as the executor hands over a burst
        h.node.tool_direction_goal_callback(_goal_message(v))
    assert h.node.state == state and planned == [] and h.node.goals.goals_taken == 0
    assert h.node.goals.superseded_goals == len(goals) - 1
    # While moving the plan stops on the path first; then the one move to the last goal.
    assert spin(h.executor, lambda: len(planned) == 1 and h.node.state == HOLDING, 15.0)
    assert h.node.goals.goals_taken == 1 and h.node.rejected_goals == {}
    assert np.allclose(planned[0], goals[-1], atol=1e-12)
    # (the move's set-points on a loaded host: a bounded wait, not a timing)
    assert spin(h.executor, lambda: np.allclose(h.directions()[-1], goals[-1], atol=1e-9),
                15.0)
    spin(h.executor, lambda: False, 0.05)
    assert len(planned) == 1 and h.node.goals.goals_taken == 1


def test_goals_over_the_topic_end_at_the_last_one(ros_context, spin):
    h = _Harness(ros_context, trajectory='none')
    assert spin(h.executor, lambda: h.goal.get_subscription_count() > 0, 5.0)
    planned = _count_plans(h.node)
    goals = _burst(50)
    for v in goals:
        h.goal.publish(_goal_message(v))
    last = np.array(goals[-1])
    assert spin(h.executor, lambda: h.node.state == HOLDING and len(h.setpoints) > 0
                and np.allclose(h.directions()[-1], last, atol=1e-9), 15.0)
    # Every goal received was taken or superseded; only taken ones were planned.
    assert len(planned) <= h.node.goals.goals_taken <= len(goals)
    assert h.node.goals.goals_taken + h.node.goals.superseded_goals <= len(goals)
    assert np.allclose(planned[-1], last, atol=1e-12)


def test_goals_are_taken_at_most_once_per_goal_interval(ros_context):
    node = _idle_node(ros_context, goal_interval=0.02)
    try:
        planned = _count_plans(node)
        a, b, c, d = _burst(4)
        t0 = 10 ** 12  # node clock [ns], passed in: no wall-clock in the way
        assert not node.plan_pending_goal(t0)  # nothing kept
        node.tool_direction_goal_callback(_goal_message(a))
        assert node.plan_pending_goal(t0) and node.planning and planned == []
        assert _plan_through(node) >= 2  # built, then checked: steps, not one call
        assert _near(planned, [a]) and node.state == MOVING and not node.planning
        node.tool_direction_goal_callback(_goal_message(b))
        assert not node.plan_pending_goal(t0 + 19_999_999)  # inside the interval: kept
        assert node.plan_pending_goal(t0 + 20_000_000)  # moving: queued behind a stop
        assert _near([node.goals.queued], [b]) and len(planned) == 1
        node.tool_direction_goal_callback(_goal_message(c))
        # The node clock jumped back (beyond the interval): the goal is not held for the jump.
        assert node.plan_pending_goal(t0 - 10 ** 9)
        # b, never planned:
        assert _near([node.goals.queued], [c]) and node.goals.superseded_goals == 1
        # ~/stop drops what is not yet planned: a kept and a queued goal.
        node.tool_direction_goal_callback(_goal_message(d))
        node.stop_callback(Trigger.Request(), Trigger.Response())
        assert node.goals.pending is None and node.goals.queued is None
        assert node.goals.superseded_goals == 3 and node.goals.goals_taken == 3
    finally:
        node.destroy_node()


def _at_tilt(tilt: float, azimuth: float):
    return (math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
            -math.cos(tilt))


def test_the_preflight_limits_follow_a_changed_wrist_parameter(ros_context):
    node = _idle_node(ros_context)
    try:
        first = node.stream.motion_limits()
        assert node.stream.motion_limits() is first and node.params.wrist() is node.params.wrist()
        torque = first.max_torque
        assert node.set_parameters([Parameter('actuators.max_torque', value=torque / 2)])[0] \
            .successful
        second = node.stream.motion_limits()
        assert second is not first and second.max_torque == pytest.approx(torque / 2)
        assert node.params.wrist().actuators.max_torque == pytest.approx(torque / 2)
        assert node.set_parameters([Parameter('max_joint_acceleration',
                                              value=first.max_acceleration / 2)])[0].successful
        assert node.stream.motion_limits().max_acceleration == pytest.approx(
            first.max_acceleration / 2)
    finally:
        node.destroy_node()


def _idle_node(ros_context, **values):
    # A trajectory_node with no trajectory of its own (it moves to goals only), and `values`.
    overrides = [Parameter('trajectory', value='none')]
    return TrajectoryNode(context=ros_context, parameter_overrides=overrides + [
        Parameter(k, value=v) for k, v in values.items()])


def _holding_at(node, v):
    # Holding at direction v, as after a plan that ended there.
    node.stream.hold(v)


def test_a_goal_is_planned_a_step_per_tick_while_the_node_holds(ros_context, spin):
    h = _Harness(ros_context, trajectory='none')
    try:
        start, goal = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5)
        _holding_at(h.node, start)
        steps, callbacks = [], []
        real_step = h.node.plan_step

        def counted():
            steps.append((len(callbacks), h.node.published))
            return real_step()
        h.node.plan_step = counted
        # The timer callback's last call (the chain's slack hook, unused here): counts them.
        h.node.after_tick = lambda: callbacks.append(h.node.published)
        h.node.tool_direction_goal_callback(_goal_message(goal))
        assert spin(h.executor, lambda: h.node.state == MOVING, 5.0)
        # Several timer callbacks planned it, one step each, after that callback's set-points.
        order = [k for k, _ in steps]
        assert len(steps) >= 3 and order == sorted(set(order))
        assert all(callbacks[k] == published for k, published in steps)
        held = [read_setpoint(m)[1] for m in h.setpoints[:steps[-1][1]]]
        assert held and np.allclose(held, [start] * len(held), rtol=0.0, atol=1e-15)
        assert h.node.preflight_error is None and not h.node.planning
        assert spin(h.executor, lambda: h.node.state == HOLDING, 10.0)
        assert spin(h.executor, lambda: np.allclose(h.directions()[-1], goal, atol=1e-9), 2.0)
    finally:
        h.executor.shutdown()


def test_a_newer_goal_or_a_stop_ends_a_planning_not_yet_done(ros_context):
    node = _idle_node(ros_context, goal_interval=0.02)
    try:
        planned = _count_plans(node)
        start, a, b = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5), _at_tilt(0.5, -1.0)
        _holding_at(node, start)
        t0 = 10 ** 12
        node.tool_direction_goal_callback(_goal_message(a))
        assert node.plan_pending_goal(t0) and node.plan_step()  # built, not yet checked
        node.tool_direction_goal_callback(_goal_message(b))
        assert node.plan_pending_goal(t0 + 20_000_000)  # a's planning yields to b
        assert node.goals.superseded_plans == 1 and node.planning and node.state == HOLDING
        _plan_through(node)
        assert _near(planned, [a, b]) and node.state == MOVING
        assert node.goals.goals_taken == 2 and node.goals.superseded_goals == 0
        # A stop while a goal is being planned: the planning ends, nothing moves.
        node.stream.hold(node.stream.current_direction())
        node.tool_direction_goal_callback(_goal_message(a))
        assert node.plan_pending_goal(t0 + 40_000_000) and node.plan_step()
        node.stop_callback(Trigger.Request(), Trigger.Response())
        assert not node.planning and node.goals.superseded_plans == 2 and node.state == HOLDING
        assert not node.plan_step()
    finally:
        node.destroy_node()


CONE = math.radians(50.0)  # the cone of the bulging move's tests
BULGING_START = _at_tilt(CONE - 2e-4, 3.665)  # and its ends: its move leaves the cone


def _cone_node(ros_context):
    return TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('trajectory', value='none'), Parameter('workspace.max_tilt', value=CONE)])


def _refuse_the_bulging_goal(node) -> None:
    # Holding at one end, the goal at the other taken and planned up to its refusal.
    _holding_at(node, BULGING_START)
    node.tool_direction_goal_callback(_goal_message(_at_tilt(CONE - 2e-4, 3.403)))
    refused, started = node.goals.goals_refused, node.goals.goals_started
    assert node.plan_pending_goal(10 ** 12 + node.goals.goals_taken * 10 ** 9)
    assert node.plan_step() and node.planning  # the build: its ends are inside
    while node.plan_step():
        pass
    assert 'leaves the workspace' in node.preflight_error and not node.planning
    assert (node.goals.goals_refused, node.goals.goals_started) == (refused + 1, started)
    state = {kv.key: kv.value for kv in node._statuses(0.0)[1].values}
    assert int(state['goals_refused']) == refused + 1


def test_a_goal_leaving_the_cone_is_refused_by_a_later_step_and_nothing_moves(ros_context):
    node = _cone_node(ros_context)
    try:
        _refuse_the_bulging_goal(node)
        assert node.state == HOLDING and node.stream.current_direction() == BULGING_START
        assert level_of(node._statuses(0.0)[0]) == ERROR
    finally:
        node.destroy_node()


@pytest.mark.parametrize('rate', [1.0, 10.0, 1000.0])
def test_a_move_leaving_the_cone_is_refused_at_a_slow_rate_too(ros_context, rate):
    # Two ends just inside a 50 deg cone: the actuator-space move between them bulges out by
    # ~0.1 deg. At 1 kHz the pre-flight finds it (point_to_point no longer samples the path
    # for the node). It samples at the node's rate, though: at 10 Hz the 0.18 s move gets
    # three samples, all inside, and set-points on the tick grid may still be out, so
    # point_to_point's own 1 kHz check stays below 1 kHz: for a goal and a start's approach.
    max_tilt = math.radians(50.0)
    start, goal = _at_tilt(max_tilt - 2e-4, 3.665), _at_tilt(max_tilt - 2e-4, 3.403)
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('trajectory', value='waypoints'), Parameter('rate', value=rate),
        Parameter('workspace.max_tilt', value=max_tilt),
        Parameter('waypoints', value=list(goal) + [0.0, 0.0, -1.0])])
    try:
        _holding_at(node, start)
        ok, message = node.go_to(goal)
        assert not ok and 'direction' in message and 'refused before any motion' in message
        assert node.state == HOLDING
        ok, message = node.start()  # its approach: the same move
        assert not ok and 'direction' in message and 'refused before any motion' in message
        assert node.state == HOLDING
        inside = _at_tilt(max_tilt - 0.01, 3.665)
        _holding_at(node, inside)
        ok, message = node.go_to(_at_tilt(max_tilt - 0.01, 3.403))
        assert ok, message
    finally:
        node.destroy_node()


def test_the_cached_wrist_follows_every_accepted_change_and_no_refused_one(ros_context):
    # params.wrist() and the pre-flight's limits are built again only when a shared value
    # changed: arrays, several at once, atomically or one by one, a refusal in between.
    from orthowrist_ros.model.parameters import WristParameters
    from orthowrist_ros.runtime.parameters import SHARED_NAMES

    node = _idle_node(ros_context)

    def current() -> dict:
        # What the node's parameters hold, rebuilt from scratch.
        values = {name: node.get_parameter(name).value for name in SHARED_NAMES}
        return WristParameters.from_flat({k: list(v) if not isinstance(v, (int, float)) else v
                                          for k, v in values.items()}).to_flat()

    def held(before=None) -> object:
        wrist = node.params.wrist()
        assert wrist.to_flat() == current()
        limits = node.stream.motion_limits()
        assert limits.max_torque == wrist.actuators.max_torque
        assert limits.max_rate == wrist.actuators.max_joint_speed
        if before is not None:
            assert wrist is before  # nothing changed: the cached one
        return wrist

    try:
        wrist = held()
        assert node.params.wrist() is wrist  # cached while nothing changed
        ok = node.set_parameters([Parameter('gravity', value=[0.0, 1.0, -5.0])])
        assert ok[0].successful
        wrist = held()
        assert wrist.gravity.tolist() == [0.0, 1.0, -5.0]
        assert not node.set_parameters([Parameter('proximal_1.inertia', value=[
            1e-3, 1e-3, 1e-3, 5e-3, 0.0, 0.0])])[0].successful  # not positive definite
        wrist = held(wrist)
        assert node.set_parameters_atomically([
            Parameter('actuators.max_torque', value=30.0),
            Parameter('actuators.gear_ratio', value=100.0),
            Parameter('proximal_1.com', value=[0.01, 0.02, 0.03])]).successful
        wrist = held()
        assert wrist.actuators.max_torque == 30.0 and wrist.bodies[0].com.tolist() == [
            0.01, 0.02, 0.03]
        assert not node.set_parameters_atomically([
            Parameter('actuators.max_torque', value=20.0),
            Parameter('terminal.mass', value=-1.0)]).successful
        wrist = held(wrist)
        assert wrist.actuators.max_torque == 30.0
        results = node.set_parameters([Parameter('tool.length', value=0.2),
                                       Parameter('terminal.mass', value=-1.0)])
        assert [r.successful for r in results] == [True, False]
        wrist = held()
        assert wrist.tool_length == 0.2
        # Back to the first gravity: a change again, not the stale object.
        assert node.set_parameters([Parameter('gravity', value=[0.0, 0.0, -9.81])])[0] \
            .successful
        held()
    finally:
        node.destroy_node()


class _Ticks:
    """The node's timer callbacks on a fake node clock, one period apart: no wall clock."""

    def __init__(self, node):
        self.node, self.now = node, 10 ** 12
        node.clock_ns = lambda: self.now
        node.stream.grid.start(self.now)
        self.sent = []  # (stamp [ns], direction) of every set-point
        node.downstream = self._sent

    def _sent(self, setpoint, data, now):
        from orthowrist_ros.wire.codec import read_setpoint_data
        reason, stamp, v, _, _ = read_setpoint_data(data)
        # The bytes carry v through the orientation quaternion: equal to the value to ~1 ulp.
        assert reason is None and stamp == setpoint.stamp
        assert max(abs(a - b) for a, b in zip(v, setpoint.v)) < 1e-12
        self.sent.append((stamp[0] * 10 ** 9 + stamp[1], v))

    def run(self, count=1, until=None):
        for _ in range(count):
            if until is not None and until():
                return True
            self.now += self.node.tick_period_ns
            self.node.timer_callback()
        return until is None or until()

    def moving_to(self, v):
        # Holding at the zero pose, then a goal to v taken, planned and its move running.
        _holding_at(self.node, _at_tilt(0.0, 0.0))
        self.node.tool_direction_goal_callback(_goal_message(v))
        assert self.run(1000, lambda: self.node.state == MOVING)


def _accounted(node, started):
    # Every goal taken is started (or refused), superseded while queued or being planned, or
    # still queued or being planned; here none waits and none was refused or superseded.
    goals = node.goals
    assert goals.pending is None and goals.queued is None and not node.planning
    assert goals.goals_taken == started and node.faults == 0
    assert goals.goals_started == started and goals.goals_refused == 0


def test_a_goal_near_the_end_of_a_plan_is_planned_where_the_plan_ends(ros_context):
    # The goal stops the plan on the path; a stop that the plan's end comes before ended in
    # HOLDING with the goal still queued: never planned, never counted, the node held at the
    # old end whatever goals came before the next.
    node = _idle_node(ros_context, goal_interval=0.0)
    try:
        ticks = _Ticks(node)
        a, b = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5)
        ticks.moving_to(a)
        end = node.plan.duration
        assert ticks.run(10_000, lambda: node.plan_time >= end - 0.02)
        node.tool_direction_goal_callback(_goal_message(b))
        ticks.run(1)
        assert node.goals.queued is not None  # stopping on the path for b
        assert ticks.run(10_000, lambda: node.state == HOLDING and not node.planning
                         and node.goals.queued is None and np.allclose(
                             ticks.sent[-1][1], b, rtol=0.0, atol=1e-9))
        _accounted(node, 2)
        stamps = [s for s, _ in ticks.sent]
        assert np.all(np.diff(stamps) == node.tick_period_ns)  # no gap, on the grid
    finally:
        node.destroy_node()


@pytest.mark.parametrize('resume', [False, True], ids=['paused', 'resumed'])
def test_a_pause_during_a_goals_stop_supersedes_the_goal(ros_context, resume):
    # A pause (or a resume) while the plan stops for a queued goal replaced the goal's stop:
    # the goal stayed queued, never planned nor counted, and the plan ran on to its end or
    # stayed paused.
    node = _idle_node(ros_context, goal_interval=0.0)
    try:
        ticks = _Ticks(node)
        a, b = _at_tilt(0.6, 2.5), _at_tilt(0.3, 0.2)
        ticks.moving_to(a)
        ticks.run(20)
        node.tool_direction_goal_callback(_goal_message(b))
        ticks.run(1)
        assert node.goals.queued is not None
        reply = node.pause_callback(SetBool.Request(data=True), SetBool.Response())
        assert reply.success
        if resume:
            assert node.pause_callback(SetBool.Request(data=False), SetBool.Response()).success
        assert node.goals.queued is None and node.goals.superseded_goals == 1
        want = (PAUSED, ) if not resume else (HOLDING, )
        assert ticks.run(10_000, lambda: node.state in want)
        ticks.run(50)
        assert node.state in want and not node.planning and node.goals.queued is None
        assert node.goals.goals_taken == 2 and node.faults == 0
        if resume:  # the plan went on to its own end: a
            assert np.allclose(ticks.sent[-1][1], a, rtol=0.0, atol=1e-9)
    finally:
        node.destroy_node()


def _planned_with_the_values_in_force(node, start, goal) -> None:
    # The running move is the one the node's present move limits make from start to goal.
    p = node.params
    want = point_to_point(start, goal, JointLimits(
        p['move_velocity'], p['move_acceleration'], p['move_jerk']), p['workspace.max_tilt'])
    assert node.plan.duration == want.duration


@pytest.mark.parametrize('values, refused', [
    ({'workspace.max_tilt': 0.5}, 'workspace'),
    ({'max_joint_acceleration': 1.0}, 'acceleration'),
    ({'actuators.continuous_torque': 1e-3, 'actuators.max_torque': 1e-3}, 'torque'),
    ({'move_velocity': 0.5}, None)], ids=['max_tilt', 'acceleration', 'torque', 'velocity'])
def test_a_parameter_changed_while_a_goal_is_planned_plans_it_again(ros_context, values,
                                                                    refused):
    # The planning pre-flighted with the values its first step found: a workspace cone
    # narrowed (or a drive's limit lowered) during it still started a move to a goal outside
    # it (to 0.6 rad with max_tilt 0.5), and a move planned for the old move limits.
    node = _idle_node(ros_context)
    try:
        ticks = _Ticks(node)
        start, goal = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5)
        _holding_at(node, start)
        node.tool_direction_goal_callback(_goal_message(goal))
        ticks.run(1)
        assert node.planning and node.state == HOLDING
        assert node.set_parameters_atomically([
            Parameter(k, value=v) for k, v in values.items()]).successful
        assert ticks.run(1000, lambda: not node.planning)
        assert node.goals.goals_taken == 1 and node.goals.superseded_plans == 0
        assert node.faults == 0
        if refused:
            assert node.state == HOLDING and refused in node.preflight_error
            assert node.stream.current_direction() == start
            return
        assert node.state == MOVING and node.preflight_error is None
        _planned_with_the_values_in_force(node, start, goal)
        p = node.params
        node.plan.check(p['workspace.max_tilt'], p['rate'], node.stream.motion_limits())
    finally:
        node.destroy_node()


def test_a_stream_of_parameter_changes_cannot_keep_a_goal_from_ending(ros_context):
    # Each change of a plan parameter restarts the goal's planning; changes faster than a
    # planning (here one per tick) kept it from ever starting. After MAX_REPLANS restarts the
    # next change plans it whole at once; a new goal may restart again.
    from orthowrist_ros.model.setpoint_stream import MAX_REPLANS
    node = _idle_node(ros_context)
    try:
        ticks = _Ticks(node)
        start, goal = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5)
        for k, target in enumerate((goal, start)):
            if k:
                assert ticks.run(5000, lambda: node.state == HOLDING)
            else:
                _holding_at(node, start)
            origin = node.stream.current_direction()
            node.tool_direction_goal_callback(_goal_message(target))
            ticks.run(1)
            for change in range(MAX_REPLANS + 1):
                assert node.planning and node.state == HOLDING, change
                velocity = 0.4 + 0.01 * (change + 4 * k)
                assert node.set_parameters([Parameter('move_velocity', value=velocity)])[0] \
                    .successful
                ticks.run(1)
            # The last change planned it whole: moving now, with the values in force.
            assert not node.planning and node.state == MOVING and node.preflight_error is None
            _planned_with_the_values_in_force(node, origin, target)
            assert node.goals.goals_started == k + 1 and node.goals.superseded_plans == 0
        assert node.goals.goals_refused == 0 and node.faults == 0
    finally:
        node.destroy_node()


def test_go_to_during_a_goals_planning_ends_that_planning(ros_context):
    # go_to started its move and left the goal's planning on: when that planning passed, its
    # move (from where the node held) started over go_to's, mid-motion, and the node ended at
    # the goal, not where go_to sent it.
    node = _idle_node(ros_context)
    try:
        ticks = _Ticks(node)
        start, goal, there = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5), _at_tilt(0.5, -1.0)
        _holding_at(node, start)
        node.tool_direction_goal_callback(_goal_message(goal))
        ticks.run(1)
        assert node.planning
        ok, message = node.go_to(there)
        assert ok, message
        plan = node.plan
        assert not node.planning and node.goals.superseded_plans == 1
        assert ticks.run(10_000, lambda: node.state == HOLDING)
        assert node.plan is plan and np.allclose(ticks.sent[-1][1], there, rtol=0.0, atol=1e-9)
        assert node.faults == 0
    finally:
        node.destroy_node()


_OPS = st.lists(st.tuples(st.sampled_from(['goal', 'ticks', 'start', 'stop', 'pause',
                                           'resume', 'max_tilt']),
                          st.integers(0, 400), st.floats(0.05, 0.9)), min_size=1, max_size=14)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=_OPS)
def test_any_interleaving_of_goals_and_services_keeps_the_stream_and_goals(ros_context, ops):
    # Goals, ~/start, ~/stop, ~/pause and a cone change between ticks on a fake node clock:
    # no callback raises; the set-points lie on the tick grid without a gap; while a goal is
    # planned the node publishes where it holds; no goal waits behind a stop that is over.
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('trajectory', value='two'), Parameter('revolutions', value=0.05),
        Parameter('goal_interval', value=0.005)])
    try:
        ticks = _Ticks(node)
        _holding_at(node, _at_tilt(0.2, 0.0))
        for op, count, x in ops:
            if op == 'goal':
                node.tool_direction_goal_callback(_goal_message(_at_tilt(x, 7.0 * x)))
            elif op == 'start':
                node.start_callback(Trigger.Request(), Trigger.Response())
            elif op == 'stop':
                node.stop_callback(Trigger.Request(), Trigger.Response())
            elif op in ('pause', 'resume'):
                node.pause_callback(SetBool.Request(data=op == 'pause'), SetBool.Response())
            elif op == 'max_tilt':
                node.set_parameters([Parameter('workspace.max_tilt', value=0.5 + x)])
            for _ in range(count if op == 'ticks' else 1):
                ticks.run(1)
                if node.planning:
                    assert node.state == HOLDING
                    assert np.allclose(ticks.sent[-1][1], node.stream.hold_point[0], rtol=0.0,
                                       atol=1e-12)  # (as the codec reads it back)
                if node.state == HOLDING and not node.planning:
                    assert node.goals.queued is None  # nothing left behind a stop
        if node.state in (MOVING, PAUSED):  # a pause under way would hold for ever
            node.pause_callback(SetBool.Request(data=False), SetBool.Response())
        assert ticks.run(20_000, lambda: node.state == HOLDING and not node.planning
                         and node.goals.pending is None)
        assert node.goals.queued is None and node.faults == 0
        stamps = np.array([s for s, _ in ticks.sent])
        assert np.all(np.diff(stamps) == node.tick_period_ns)
        values = node._statuses(0.0)[1].values
        state = {kv.key: kv.value for kv in values}
        assert state['planning'] == 'False'
        goals = node.goals
        for key in ('goals_taken', 'goals_started', 'goals_refused', 'superseded_plans'):
            assert int(state[key]) == getattr(goals, key)
        # Nothing waits now: each goal taken was started, refused, or superseded while being
        # planned or queued (superseded_goals also counts the pending ones never taken).
        ended = goals.goals_started + goals.goals_refused + goals.superseded_plans
        assert ended <= goals.goals_taken <= ended + goals.superseded_goals
    finally:
        node.destroy_node()


def test_a_goal_refused_in_a_tick_reports_in_the_slack_and_never_raises(ros_context):
    # The refusal's immediate report: in the direct chain's slot (not in the tick), and a
    # publication that raises goes to the node's faults, not out of the planning step.
    node = _cone_node(ros_context)

    class _Slack:
        def __init__(self):
            self.jobs = []

        def submit(self, job, on_fault):
            self.jobs.append(job)

    try:
        published = []
        real = node.diagnostics.publish
        node.diagnostics.publish = lambda: (published.append(1), real())
        node.cycle_slack = slack = _Slack()
        _refuse_the_bulging_goal(node)
        assert published == [] and slack.jobs == [node.diagnostics._start_publication]
        node.cycle_slack = None

        def broken():
            published.append(1)
            raise RuntimeError('publication failed')
        node.diagnostics.publish = broken
        _refuse_the_bulging_goal(node)  # raises nothing
        assert published == [1] and node.faults == 1
    finally:
        node.destroy_node()


_PARAM_OPS = st.lists(st.tuples(st.sampled_from(['goal', 'goal', 'ticks', 'start', 'stop',
                                                 'pause', 'resume', 'go_to', 'max_tilt',
                                                 'velocity', 'rate', 'acceleration',
                                                 'interval']),
                                st.integers(0, 400), st.floats(0.05, 0.9)),
                      min_size=1, max_size=24)
# A change of a plan parameter (the value from x, 0.05 - 0.95), made 1 - 6 times a tick apart.
_CHANGES = {'max_tilt': lambda x: ('workspace.max_tilt', 0.3 + x),
            'acceleration': lambda x: ('max_joint_acceleration', 10.0 ** (1.0 + 4.0 * x)),
            'velocity': lambda x: ('move_velocity', 0.3 + 3.0 * x),
            'rate': lambda x: ('rate', 500.0 + 1000.0 * round(x)),
            'interval': lambda x: ('goal_interval', 0.01 * round(x))}


def _offered_are_accounted(node, offered):
    # Each goal offered is pending, queued, being planned, started, refused or superseded:
    # once, never twice, never lost.
    g = node.goals
    where = (g.pending is not None) + (g.queued is not None) + (g.planning is not None)
    assert offered == where + g.goals_started + g.goals_refused + g.superseded_goals \
        + g.superseded_plans, vars(g)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=_PARAM_OPS, idle=st.booleans())
@example(ops=[('interval', 0, 0.75), ('goal', 0, 0.5), ('goal', 0, 0.5), ('max_tilt', 39, 0.5)],
         idle=False)  # four restarts of a goal while a newer one waits
def test_any_interleaving_with_plan_parameter_changes_counts_each_goal_once(ros_context, ops,
                                                                            idle):
    # Goals, services, go_to and changes of plan parameters (move_velocity, the cone, rate)
    # between ticks: every goal offered is accounted for once after every step; a change
    # never raises, starts a move only for a goal being planned (from rest, past MAX_REPLANS
    # restarts, checked with the values in force); a goal's planning begins with no restarts.
    from orthowrist_ros.model.setpoint_stream import IDLE, MAX_REPLANS
    node = TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('trajectory', value='two'), Parameter('revolutions', value=0.05),
        Parameter('goal_interval', value=0.0)])
    try:
        ticks = _Ticks(node)
        if not idle:  # else from idle: nothing streams before the first plan
            _holding_at(node, _at_tilt(0.2, 0.0))
        offered = 0
        for op, count, x in ops:
            if op == 'goal':
                rejected = sum(node.rejected_goals.values())
                node.tool_direction_goal_callback(_goal_message(_at_tilt(x, 7.0 * x)))
                offered += sum(node.rejected_goals.values()) == rejected  # (outside the cone)
            elif op == 'start':
                node.start_callback(Trigger.Request(), Trigger.Response())
            elif op == 'stop':
                node.stop_callback(Trigger.Request(), Trigger.Response())
            elif op in ('pause', 'resume'):
                node.pause_callback(SetBool.Request(data=op == 'pause'), SetBool.Response())
            elif op == 'go_to':
                node.go_to(_at_tilt(x, -3.0 * x))
            for change in range(count % 6 + 1 if op in _CHANGES else 0):
                name, value = _CHANGES[op](x + 0.01 * change)
                before = (node.state, node.plan, node.planning, node.goals.replans)
                result = node.set_parameters([Parameter(name, value=value)])[0]
                assert result.successful, result.reason
                if op == 'rate':
                    node.stream.grid.start(ticks.now)  # the new timer's grid on the fake clock
                if node.plan is not before[1]:  # a move started by the change: planned whole
                    assert before[0] in (IDLE, HOLDING) and before[2], before
                    assert before[3] == MAX_REPLANS and node.state == MOVING
                    p = node.params
                    node.plan.check(p['workspace.max_tilt'], p['rate'],
                                    node.stream.motion_limits())
                if node.planning:  # past MAX_REPLANS only while a newer goal waits to end it
                    assert node.goals.replans <= MAX_REPLANS or node.goals.pending is not None
                _offered_are_accounted(node, offered)
                if change < count % 6:
                    ticks.run(1)
            _offered_are_accounted(node, offered)
            for _ in range(count if op == 'ticks' else 1):
                taken = node.goals.goals_taken
                ticks.run(1)
                if node.goals.goals_taken > taken and node.planning:
                    assert node.goals.replans == 0  # a new goal's planning: no restarts yet
                if node.planning:
                    assert node.state in (IDLE, HOLDING)
                _offered_are_accounted(node, offered)
        assert node.faults == 0
    finally:
        node.destroy_node()


def test_a_change_past_max_replans_never_starts_a_goal_a_newer_one_replaces(ros_context):
    # The change after MAX_REPLANS restarts planned goal a whole and started it although a
    # newer goal b waited: the next tick took b, stopped a's move on the path, and the wrist
    # set off towards a, superseded, before going to b (a stepwise planning yields to b).
    from orthowrist_ros.model.setpoint_stream import MAX_REPLANS
    node = _idle_node(ros_context, goal_interval=0.0)
    try:
        ticks = _Ticks(node)
        start, a, b = _at_tilt(0.3, 0.2), _at_tilt(0.6, 2.5), _at_tilt(0.5, -1.0)
        _holding_at(node, start)
        node.tool_direction_goal_callback(_goal_message(a))
        ticks.run(1)
        for change in range(MAX_REPLANS):
            assert node.set_parameters([Parameter('move_velocity', value=0.4 + 0.01 * change)])[
                0].successful
        node.tool_direction_goal_callback(_goal_message(b))
        assert node.set_parameters([Parameter('move_velocity', value=0.5)])[0].successful
        assert node.state == HOLDING and node.planning  # a still planned, stepwise
        ticks.run(1)
        assert node.goals.superseded_plans == 1 and node.goals.goals_started == 0
        target = node.goals.planning_goal  # b, as the node keeps it (normalised again)
        assert _near(target, b)
        assert ticks.run(10_000, lambda: node.state == MOVING)
        _planned_with_the_values_in_force(node, start, target)
        assert all(np.allclose(v, start, rtol=0.0, atol=1e-12) for _, v in ticks.sent)
        assert node.goals.goals_started == 1 and node.faults == 0
    finally:
        node.destroy_node()


def _drive_mode(node):
    states = node.drive_states
    return next(iter(states.values()))[0] if states else None


def test_start_resume_and_goals_are_refused_while_the_drive_cannot_follow(ros_context, spin):
    # ~/start and goals answered success while the motor refused every command (inactive,
    # or its safe stop latched); now they are refused with the drive's state, and counted.
    from orthowrist_ros.nodes.motor_node import MotorNode
    h = _Harness(ros_context, trajectory='two', revolutions=3.0, diagnostics_rate=20.0)
    motor = MotorNode(context=ros_context)
    h.executor.add_node(motor)
    try:
        node = h.node
        assert spin(h.executor, lambda: _drive_mode(node) == 'unconfigured', 5.0)
        reply = h.call(spin, Trigger, 'start', Trigger.Request())
        assert not reply.success
        assert reply.message == 'the drive cannot follow: /motor_node is unconfigured'
        motor.trigger_configure()
        assert spin(h.executor, lambda: _drive_mode(node) == 'inactive', 5.0)
        assert not h.call(spin, Trigger, 'start', Trigger.Request()).success
        assert spin(h.executor, lambda: h.goal.get_subscription_count() > 0, 5.0)
        h.goal.publish(_goal_message(_at_tilt(0.3, 0.0)))
        assert spin(h.executor, lambda: node.rejected_goals.get('cannot_follow') == 1, 5.0)
        assert node.state == 'idle' and node.goals.pending is None and node.published == 0
        motor.trigger_activate()
        assert spin(h.executor, lambda: _drive_mode(node) == 'holding', 5.0)
        reply = h.call(spin, Trigger, 'start', Trigger.Request())
        assert reply.success, reply.message
        assert spin(h.executor, lambda: node.plan_time > 0.3, 10.0)
        # A safe stop latched mid-run: the path pauses (jerk-limited), and holds.
        motor.trip('a test fault')
        assert spin(h.executor, lambda: node.state == PAUSED, 5.0)
        reply = h.call(spin, SetBool, 'pause', SetBool.Request(data=False))
        assert not reply.success and reply.message == (
            'the drive cannot follow: /motor_node is safe_stop: a test fault')
        assert not h.call(spin, Trigger, 'start', Trigger.Request()).success
        h.goal.publish(_goal_message(_at_tilt(0.2, 1.0)))
        assert spin(h.executor, lambda: node.rejected_goals.get('cannot_follow') == 2, 5.0)
        n = len(h.setpoints)
        assert spin(h.executor, lambda: len(h.setpoints) > n + 10, 5.0)
        assert np.allclose(h.directions()[n:], h.directions()[-1], atol=1e-12)  # at rest
        # Counted as refusals in the preflight status: four requests, two goals.
        assert spin(h.executor, lambda: (lambda s: s is not None and {
            kv.key: kv.value for kv in s.values}.get('rejected.cannot_follow') == '6')(
            latest_status(h.diagnostics, 'trajectory_node: preflight')), 5.0)
        # Reset: the drive follows again, the resume is accepted.
        client = h.peer.create_client(Trigger, '/motor_node/reset_safe_stop')
        assert spin(h.executor, client.service_is_ready, 5.0)
        future = client.call_async(Trigger.Request())
        assert spin(h.executor, future.done, 5.0) and future.result().success
        assert spin(h.executor, lambda: node.drive_refusal is None, 5.0)
        assert h.call(spin, SetBool, 'pause', SetBool.Request(data=False)).success
        assert spin(h.executor, lambda: node.state == MOVING and node.time_scale > 0.99, 5.0)
        # Deactivated: refused again; activated: accepted.
        motor.trigger_deactivate()
        assert spin(h.executor, lambda: node.state == PAUSED, 5.0)
        assert not h.call(spin, SetBool, 'pause', SetBool.Request(data=False)).success
        motor.trigger_activate()
        assert spin(h.executor, lambda: node.drive_refusal is None, 5.0)
        assert h.call(spin, SetBool, 'pause', SetBool.Request(data=False)).success
    finally:
        motor.destroy_node()


def _tripped_motor(ros_context):
    # An active motor_node with its safe stop latched ('a test fault').
    from orthowrist_ros.nodes.motor_node import MotorNode
    motor = MotorNode(context=ros_context)
    motor.trigger_configure()
    motor.trigger_activate()
    motor.trip('a test fault')
    return motor


def test_a_trajectory_node_started_after_the_motor_knows_its_safe_stop(ros_context, spin):
    # drive_state is transient local: a trajectory_node that joins after the safe stop
    # latched refuses a start with the reason it never saw published.
    motor = _tripped_motor(ros_context)
    assert motor.drive_state == ('safe_stop', 'a test fault')
    h = _Harness(ros_context, trajectory='two', revolutions=1.0)
    h.executor.add_node(motor)
    try:
        node = h.node
        assert spin(h.executor, lambda: node.drive_refusal is not None, 5.0)
        assert node.drive_states == {'/motor_node': ('safe_stop', 'a test fault')}
        reply = h.call(spin, Trigger, 'start', Trigger.Request())
        assert not reply.success and reply.message == (
            'the drive cannot follow: /motor_node is safe_stop: a test fault')
        assert node.state == 'idle' and node.published == 0
        assert node.rejected_requests == {'cannot_follow': 1}
    finally:
        motor.destroy_node()


def test_an_autostart_before_the_latched_drive_state_arrives_pauses_on_it(ros_context, spin):
    # At construction nothing is known of the drive (no drive_state taken yet): the autostart
    # goes ahead; the latched safe stop, delivered after (transient local), pauses the plan
    # on its path, in the cone, and refuses the resume.
    motor = _tripped_motor(ros_context)
    h = _Harness(ros_context, trajectory='two', revolutions=1.0, autostart=True)
    h.executor.add_node(motor)
    try:
        node = h.node
        assert node.drive_states == {} and node.state == MOVING
        assert spin(h.executor, lambda: node.state == PAUSED, 10.0)
        assert node.drive_refusal == (
            'the drive cannot follow: /motor_node is safe_stop: a test fault')
        n = len(h.setpoints)
        assert spin(h.executor, lambda: len(h.setpoints) > n + 10, 5.0)
        v = h.directions()
        assert np.allclose(v[n:], v[-1], atol=1e-12)  # at rest on the path
        tilt = np.degrees(np.arccos(-v[:, 2]))
        assert tilt.max() <= 45.0 + 1e-6
        reply = h.call(spin, SetBool, 'pause', SetBool.Request(data=False))
        assert not reply.success and reply.message == node.drive_refusal
    finally:
        motor.destroy_node()


def test_start_answers_the_motor_state_through_its_lifecycle(ros_context, spin):
    # ~/start is refused with the drive's reason at each lifecycle state or safe stop in which
    # the motor cannot follow, and accepted again once it has recovered (a reset, or the
    # deactivate / activate cycle that clears the latch).
    from orthowrist_ros.nodes.motor_node import MotorNode
    h = _Harness(ros_context, trajectory='two', revolutions=1.0)
    motor = MotorNode(context=ros_context)
    h.executor.add_node(motor)
    node = h.node
    refused = 'the drive cannot follow: /motor_node is '

    def drive(state):
        return spin(h.executor, lambda: node.drive_states.get('/motor_node') == state, 5.0)

    def start():
        return h.call(spin, Trigger, 'start', Trigger.Request())

    def start_and_stop():
        reply = start()
        assert reply.success, reply.message
        assert spin(h.executor, lambda: node.plan_time > 0.1, 10.0)
        assert h.call(spin, Trigger, 'stop', Trigger.Request()).success
        assert spin(h.executor, lambda: node.state == HOLDING, 5.0)

    try:
        assert drive(('unconfigured', ''))
        assert start().message == refused + 'unconfigured'
        motor.trigger_configure()
        assert drive(('inactive', ''))
        assert start().message == refused + 'inactive'
        motor.trigger_activate()
        assert drive(('holding', ''))
        start_and_stop()
        # A safe stop latched while holding: refused with its reason; reset: accepted.
        motor.trip('a test fault')
        assert drive(('safe_stop', 'a test fault'))
        reply = start()
        assert not reply.success and reply.message == refused + 'safe_stop: a test fault'
        assert node.state == HOLDING
        client = h.peer.create_client(Trigger, '/motor_node/reset_safe_stop')
        assert spin(h.executor, client.service_is_ready, 5.0)
        future = client.call_async(Trigger.Request())
        assert spin(h.executor, future.done, 5.0) and future.result().success
        assert drive(('stopped', ''))  # held where braked, rejoining the next commands
        start_and_stop()
        # Latched again, then deactivated: the reason stays; activating clears it.
        motor.trip('another test fault')
        motor.trigger_deactivate()
        assert drive(('inactive', 'another test fault'))
        assert start().message == refused + 'inactive: another test fault'
        motor.trigger_activate()
        assert drive(('holding', ''))
        start_and_stop()
        # Cleaned up and shut down: refused.
        motor.trigger_deactivate()
        assert drive(('inactive', ''))
        motor.trigger_cleanup()
        assert drive(('unconfigured', ''))
        assert start().message == refused + 'unconfigured'
        motor.trigger_shutdown()
        assert drive(('finalized', ''))
        assert start().message == refused + 'finalized'
        assert node.rejected_requests == {'cannot_follow': 6}
    finally:
        motor.destroy_node()


def test_without_control_msgs_the_node_runs_and_says_the_action_is_off(ros_context,
                                                                       monkeypatch):
    # No wheel has control_msgs (make ros-tools, a ROS 2 install): without it trajectory_node
    # still streams, its ~/follow_joint_trajectory off, its status saying why.
    from rclpy.action import ActionServer

    from orthowrist_ros.runtime import follow_joint_trajectory as fjt
    from orthowrist_ros.runtime.diagnostics import WARN

    monkeypatch.setattr(fjt, 'FollowJT', None)
    node = TrajectoryNode(context=ros_context)
    try:
        assert isinstance(node.follow, fjt.FollowUnavailable)
        s = {s.name: s for s in node._statuses(0.0)}['trajectory_node: follow_joint_trajectory']
        assert level_of(s) == WARN and 'control_msgs' in s.message
        assert not any(isinstance(w, ActionServer) for w in node.waitables)
    finally:
        node.destroy_node()
