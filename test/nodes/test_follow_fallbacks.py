"""FollowJointTrajectory's own fallbacks, without an executor: every goal ends, truthfully.

The follower is built around stand-ins (a node with a clock, logs and on_fault; StreamHooks
whose stop may raise), so that what a failed stop, a stop that does not come to rest within
stop_timeout, or a plan played to its end without a measurement compared after it do to a goal
is checked deterministically: the goal gets a result each time, and the result says what
happened.
"""

import types

import pytest

from orthowrist_ros.interface import MeasuredState
from orthowrist_ros.model import joint_trajectory as jt
from orthowrist_ros.model import trajectory_tolerances as tt
from orthowrist_ros.runtime import follow_joint_trajectory as fjt
from orthowrist_ros.model.stepwise_plan import StepwisePlan
from orthowrist_ros.runtime.followed_goal import FollowedGoal
from orthowrist_ros.runtime.goal_checks import GoalChecks
from orthowrist_ros.runtime.diagnostics import level_of, OK, WARN

pytestmark = pytest.mark.ros  # control_msgs, rclpy.task

PARAMS = {'state_timeout': 0.5, 'stop_timeout': 3.0, 'settle_timeout': 5.0, 'rate': 1000.0}


class _Log:
    def __init__(self) -> None:
        self.lines = []

    def info(self, text: str) -> None:
        self.lines.append(text)

    warning = error = info


class _Node:
    def __init__(self) -> None:
        self.now = 0
        self.faults = []
        self.log = _Log()
        self.log_throttle = types.SimpleNamespace(error=lambda key, text: self.log.error(text))

    def clock_ns(self) -> int:
        return self.now

    def on_fault(self, reason: str) -> None:
        self.faults.append(reason)


class _Plan:
    def __init__(self, duration: float) -> None:
        self.duration = duration
        self.last_time = None


def _follower(hooks_stop, plan, state='moving'):
    follow = object.__new__(fjt.FollowJointTrajectory)
    node = _Node()
    stream = types.SimpleNamespace(plan=plan, state=state, last_ns=None,
                                   setpoint=(fjt.ZERO,) * 3, refusal=None, started=[])

    def start(p):
        stream.started.append(p)
        return True, ''
    follow.node, follow.params = node, dict(PARAMS)
    follow.hooks = fjt.StreamHooks(
        start=start, stop=hooks_stop, setpoint=lambda: stream.setpoint,
        status=lambda: (stream.plan, stream.state, None), refusal=lambda: stream.refusal,
        last_stamp_ns=lambda: stream.last_ns, time_scale=lambda: 1.0)
    follow.active, follow.results, follow.last_result = None, {}, ('', '')
    follow.checking, follow.checks = None, GoalChecks(follow.params)
    follow.stop_started, follow._measured, follow.rejected_topic = None, None, 0
    return follow, node, stream


def _run(follow, plan, goal_time=0.0):
    tol = tt.default_tolerances((0.05, 0.05), (0.01, 0.01), 0.01, goal_time)
    run = FollowedGoal(plan, tol, None, follow.node.clock_ns())
    follow.active = run
    return run


def test_an_abort_whose_stop_raises_still_gives_the_goal_its_result():
    def stop():
        raise RuntimeError('stop failed')

    plan = _Plan(1.0)
    follow, node, _ = _follower(stop, plan)
    run = _run(follow, plan)
    follow._end(run, jt.PATH_TOLERANCE_VIOLATED, 'path', stop=True)
    assert run.future.done(), 'the goal would wait for ever on its result'
    assert run.future.result()[0] == jt.PATH_TOLERANCE_VIOLATED
    assert follow.active is None
    assert node.faults and 'stop failed' in node.faults[0]


def _cancelling():
    # A goal 1 s into a 10 s plan whose cancel's stop began now.
    plan = _Plan(10.0)
    plan.last_time = 1.0
    follow, node, stream = _follower(lambda: None, plan)
    run = _run(follow, plan)
    run.stopping = node.now
    return follow, node, stream, run


def test_a_cancel_whose_stop_does_not_come_to_rest_says_so():
    follow, node, stream, run = _cancelling()
    node.now = int(1e9)
    follow.monitor()  # still moving within stop_timeout: the cancel waits
    assert not run.future.done()
    node.now = int((PARAMS['stop_timeout'] + 0.1) * 1e9)
    follow.monitor()  # still moving past stop_timeout: the result comes, saying so
    code, message, canceled = run.future.result()
    assert canceled and 'holding' not in message and 'stop_timeout' in message
    assert follow.last_result[0] == 'CANCEL_TIMEOUT'
    assert level_of(follow.status('trajectory_node')) == WARN


def test_a_cancel_that_comes_to_rest_is_a_clean_cancel():
    follow, node, stream, run = _cancelling()
    stream.state = 'holding'
    node.now = int(0.5e9)
    follow.monitor()
    _, message, canceled = run.future.result()
    assert canceled and message == 'canceled: stopped on the path and holding'
    assert follow.last_result[0] == 'CANCELED'
    assert level_of(follow.status('trajectory_node')) == OK


def test_a_plan_played_to_its_end_without_a_comparison_after_it_ends_the_goal():
    # The measurements never come past the plan's end on the plan's time line (a clock that
    # jumped back puts their stamps before its origin): the goal ends, bounded, not waiting.
    plan = _Plan(1.0)
    plan.last_time = 1.0
    follow, node, stream = _follower(lambda: None, plan, state='holding')
    follow._measured = (0, (0.0, 0.0), (0.0, 0.0), 0)
    stream.last_ns = 0
    run = _run(follow, plan, goal_time=0.5)
    limit = 0.5 + PARAMS['state_timeout']
    for t in (0.1, limit - 0.1):
        node.now = int(t * 1e9)
        follow._measured = (node.now, (0.0, 0.0), (0.0, 0.0), 0)
        follow.monitor()
        assert not run.future.done()
    node.now = int((limit + 0.2) * 1e9)
    follow._measured = (node.now, (0.0, 0.0), (0.0, 0.0), 0)
    follow.monitor()
    code, message, _ = run.future.result()
    assert code == jt.GOAL_TOLERANCE_VIOLATED and 'compared' in message


def test_a_topic_trajectory_whose_check_raises_is_counted_refused():
    follow, node, _ = _follower(lambda: None, None)

    def broken(*_):
        raise FloatingPointError('numerics')

    follow._prepare = broken
    follow.joint_trajectory_callback(object())
    assert follow.rejected_topic == 1
    assert follow.last_result[0] == 'INVALID_GOAL' and 'numerics' in follow.last_result[1]
    assert node.faults


class _Line:
    """An actuators' trajectory stand-in: q1 = 0.1 t [rad], at rest otherwise."""

    @staticmethod
    def sample_point(t: float):
        return (0.1 * t, 0.0), (0.1, 0.0), (0.0, 0.0)


def _measured(stamp_ns: int, t: float) -> MeasuredState:
    # The wrist exactly on the plan at its time t, answering the set-point stamped stamp_ns.
    return MeasuredState(divmod(stamp_ns, 1_000_000_000), (0.1 * t, 0.0, 0.0, 0.0),
                         (0.1, 0.0, 0.0, 0.0), (0.0,) * 4)


@pytest.mark.parametrize('jump_s', [20.0, -20.0])
def test_a_clock_jump_under_a_goal_compares_the_measurements_on_the_new_stamps(jump_s):
    # The tick grid re-anchors at a clock jump and the plan goes on from its time, on stamps
    # moved by the jump: the follower compares on those (it compared with the plan's end, or
    # with nothing, and ended a goal followed exactly as violating its goal tolerance).
    plan = _Plan(10.0)
    plan.trajectory = _Line()
    follow, node, stream = _follower(lambda: None, plan)
    run = _run(follow, plan)
    start = 10 ** 12
    jump = int(jump_s * 1e9)
    for k in range(1, 3001):  # 3 s at 1 kHz, the jump after 1 s
        played = k * 1e-3
        stamp = start + k * 1_000_000 + (jump if k > 1000 else 0)
        plan.last_time, stream.last_ns, node.now = played, stamp, stamp
        follow.take_measured(_measured(stamp, played), node.now)
        if k == 1010:  # a state of the old stamps still in flight: not compared on the new
            last = run.last
            follow.take_measured(_measured(start + 995 * 1_000_000, 0.995), node.now)
            assert run.last == last
    assert run.end_ns is None and not run.future.done()
    desired_q, _, actual_q, _ = run.last
    assert desired_q == pytest.approx(actual_q, abs=1e-9) == (0.3, 0.0)


def _stages(result=None, stages=3, error=None):
    # A check of `stages` stages that returns `result` (or raises `error` at its last).
    for _ in range(stages - 1):
        yield 'stage'
    if error is not None:
        raise error
    return result


def _checked_run(follow, goal_handle=None, **check):
    # A goal being checked a stage per tick (check_step), from the set-point at rest.
    trajectory = jt.JointTrajectory([jt.TrajectoryPoint(1.0, (0.1, 0.0), (0.0, 0.0))],
                                    jt.ActuatorState((0.0, 0.0)))
    tol = tt.default_tolerances((0.05, 0.05), (0.01, 0.01), 0.01, 0.5)
    run = FollowedGoal(None, tol, goal_handle, follow.node.clock_ns())
    run.setpoint = follow.hooks.setpoint()
    run.check = StepwisePlan.checked_by(lambda: trajectory, lambda _: _stages(**check))
    follow.checking = run
    follow._measured = (follow.node.now, (0.0, 0.0), (0.0, 0.0), 0)
    return run


def _tick(follow, ticks=10):
    for _ in range(ticks):
        follow.check_step()
        if follow.checking is None:
            return


def test_a_checked_goal_starts_after_its_last_stage_a_stage_a_tick():
    follow, _, stream = _follower(lambda: None, None, state='holding')
    run = _checked_run(follow)
    for steps in (1, 2, 3):  # the build, then the stages
        follow.check_step()
        assert run.check.steps == steps and follow.checking is run and not stream.started
    follow.check_step()
    assert follow.checking is None and follow.active is run
    assert stream.started == [run.plan] and run.plan.duration == 1.0


def test_a_goal_waits_for_the_set_points_to_rest_within_stop_timeout():
    follow, node, stream = _follower(lambda: None, None, state='moving')
    run = _checked_run(follow)
    _tick(follow)
    assert run.check.steps == 0 and follow.checking is run  # waiting for rest
    node.now = int((PARAMS['stop_timeout'] + 0.1) * 1e9)
    follow.check_step()
    code, message, _ = run.future.result()
    assert code == jt.INVALID_GOAL and 'did not come to rest within stop_timeout' in message
    assert follow.checking is None and not stream.started


def test_a_goal_whose_set_points_moved_while_it_was_checked_is_refused():
    follow, _, stream = _follower(lambda: None, None, state='holding')
    stream.last_ns = 1
    run = _checked_run(follow)
    follow.check_step()  # built from the set-point at rest
    stream.setpoint = ((0.0, 0.1, -0.99), fjt.ZERO, fjt.ZERO)  # a ~/start played meanwhile
    _tick(follow)
    code, message, _ = run.future.result()
    assert code == jt.INVALID_GOAL and 'the set-points moved while the trajectory' in message
    assert not stream.started and follow.results == {'INVALID_GOAL': 1}


def test_a_check_that_refuses_or_raises_ends_the_goal_with_its_words():
    follow, node, stream = _follower(lambda: None, None, state='idle')
    run = _checked_run(follow, result=jt.GoalRefusal(jt.INVALID_GOAL, 'between points 0'))
    _tick(follow)
    assert run.future.result() == (jt.INVALID_GOAL, 'between points 0', False)
    run = _checked_run(follow, error=FloatingPointError('numerics'))
    _tick(follow)
    code, message, _ = run.future.result()
    assert code == jt.INVALID_GOAL and message == 'trajectory not checked: numerics'
    assert node.faults and 'FloatingPointError' in node.faults[0]
    assert not stream.started and follow.checking is None
    # A topic trajectory (no goal handle) refused after its check is counted as one.
    assert follow.rejected_topic == 2


def test_a_goal_the_drive_cannot_follow_when_its_check_ends_is_refused():
    follow, _, stream = _follower(lambda: None, None, state='idle')
    run = _checked_run(follow)
    follow.check_step()
    stream.refusal = 'the drive cannot follow: motor_node is safe_stop'
    _tick(follow)
    assert run.future.result() == (jt.INVALID_GOAL, stream.refusal, False)
    assert not stream.started


def test_a_goal_canceled_while_checked_ends_canceled_at_the_next_tick():
    follow, node, stream = _follower(lambda: None, None, state='idle')
    run = _checked_run(follow)
    follow.check_step()
    run.stopping = node.now  # what cancel_callback sets
    follow.check_step()
    code, message, canceled = run.future.result()
    assert code == jt.SUCCESSFUL and canceled and 'nothing of it moved' in message
    assert follow.results == {'CANCELED': 1} and not stream.started
