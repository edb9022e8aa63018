"""The FollowJointTrajectory action of trajectory_node, as joint_trajectory_controller has it.

`FollowJointTrajectory` is the ROS glue of model/joint_trajectory.py, attached to the node
that streams the set-points: the action server `~/follow_joint_trajectory`
(control_msgs/action/FollowJointTrajectory), the topic `~/joint_trajectory`
(trajectory_msgs/JointTrajectory) and `~/controller_state`
(control_msgs/msg/JointTrajectoryControllerState, at `controller_state_rate`), on the
actuated joints actuator_1, actuator_2. The node hands it `StreamHooks`: how to play a plan,
stop on the path, where the set-points are, what it plays.

A goal is taken (every goal is accepted by the server, so that its refusal reaches the client
as a result: JTC rejects a bad goal with a log line only), checked before anything moves
(model/joint_trajectory.py: names, points, the stamp, the drive, the start against the measured
wrist and the streamed set-point, the interpolated trajectory sampled at `rate` against the
cone and the rate, acceleration and torque limits) and refused with its code and error_string,
or played. A trajectory of more than AT_ONCE_SAMPLES samples is checked after its acceptance, a
stage per tick (check_step, which trajectory_node calls after each tick's set-points;
goal_checks.GoalChecks.stage), from where the set-points rest (a moving stream is stopped on
the path first, the active goal preempted), so that no piece of the check delays a cycle of the
chain; a cancel or a new goal ends it before anything of it moves. Played: the node samples the
plan (the actuators' trajectory as tool directions, FK) at its ticks through the chain (IK
rates, feed-forward, envelope). Each measured state (the node's joint_states reader hands it
on: take_measured) is compared with the desired state at its stamp
(followed_goal.FollowedGoal.compare, tolerance_verdict): PATH_TOLERANCE_VIOLATED, SUCCESSFUL,
GOAL_TOLERANCE_VIOLATED (after goal_time, or settle_timeout when goal_time is 0). The monitor
(`action_monitor_rate`) sends the feedback and ends a goal whose plant went silent (no
joint_states for `state_timeout`), whose plan something else replaced, paused or stopped, or
that was never played. An abort, a cancel and a preemption by a topic trajectory stop on the
path (jerk-limited time scaling, the node's ~/stop) and hold there, inside the checked
trajectory; a cancel's result comes once at rest (bounded by `stop_timeout`). A new goal
preempts the active one (INVALID_GOAL, as JTC) and starts from the set-point's state without a
jump.
"""

import math
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Tuple

try:
    from control_msgs.action import FollowJointTrajectory as FollowJT
    from control_msgs.msg import JointTrajectoryControllerState
except ImportError:  # no action then: make_follower says so in one line
    FollowJT = JointTrajectoryControllerState = None
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from ..interface import (
    CONTROLLER_STATE, FOLLOW_JOINT_TRAJECTORY, JOINT_TRAJECTORY, MeasuredState)
from ..model import joint_trajectory as jt
from ..model import trajectory_tolerances as tt
from ..model import kinematics as kin
from ..model.stepwise_plan import GOAL_CHECK_CHUNK, StepwisePlan
from .diagnostics import OK, status, Status, WARN
from .followed_goal import FollowedGoal
from .goal_checks import CANCEL, GoalChecks, START
from .parameters import Spec
from .raw_publish import raw_sender
from ..wire.controller_state import ControllerStateBytes
from .trajectory_messages import joint_tolerances, new_point, seconds, trajectory_points

Vec = Tuple[float, float, float]
Pair = Tuple[float, float]
ZERO: Vec = (0.0, 0.0, 0.0)

RATES = 'follow_rates'  # what a change of the two rates rebuilds: the timers
# The goals' ends counted besides the result codes: a cancel at rest, a cancel whose stop was
# still moving at stop_timeout (WARN: the result came before the rest).
CANCELED, CANCEL_TIMEOUT = 'CANCELED', 'CANCEL_TIMEOUT'
PREEMPTED = 'Current goal preempted by new incoming action.'  # JTC's error_string
# A trajectory of at most this many samples at `rate` is checked at once, when it comes (one
# chunk's cost); a longer one a stage of GOAL_CHECK_CHUNK samples per tick (check_step).
AT_ONCE_SAMPLES = GOAL_CHECK_CHUNK

SPECS = (
    Spec('action_monitor_rate', 20.0, 'FollowJointTrajectory: feedback and watch rate [Hz]',
         0.1, 1000.0, rebuilds=RATES),
    Spec('controller_state_rate', 50.0, 'Rate of ~/controller_state [Hz]', 0.1, 1000.0,
         rebuilds=RATES),
    Spec('constraints.goal_time', 0.5, 'Goal time tolerance [s]: how long after the last '
         'point the goal tolerance may take (0: up to settle_timeout)', 0.0, 60.0),
    Spec('constraints.stopped_velocity_tolerance', 0.01, 'Goal velocity tolerance [rad/s] '
         '(0: not enforced)', 0.0, 10.0),
    Spec('constraints.actuator_1.trajectory', 0.05, 'Path position tolerance of actuator_1 '
         '[rad] (0: not enforced)', 0.0, math.pi),
    Spec('constraints.actuator_1.goal', 0.01, 'Goal position tolerance of actuator_1 [rad] '
         '(0: not enforced)', 0.0, math.pi),
    Spec('constraints.actuator_2.trajectory', 0.05, 'Path position tolerance of actuator_2 '
         '[rad] (0: not enforced)', 0.0, math.pi),
    Spec('constraints.actuator_2.goal', 0.01, 'Goal position tolerance of actuator_2 [rad] '
         '(0: not enforced)', 0.0, math.pi),
    Spec('settle_timeout', 5.0, 'Longest wait for the goal tolerance after the last point '
         'when the goal time tolerance is 0 [s]', 0.01, 600.0),
    Spec('start_tolerance', 0.01, 'Largest distance of a trajectory\'s start from where the '
         'wrist is (measured, and the set-point) [rad]', 0.0, math.pi),
    Spec('passive_tolerance', 1.0e-3, 'Passive joints in a trajectory: largest distance of '
         'their positions from the actuators\' closure [rad]', 0.0, math.pi),
    Spec('state_timeout', 0.5, 'A goal aborts when the newest joint_states lag the '
         'set-points by more [s] (stamps); a goal is refused without joint_states this recent',
         0.01, 10.0),
    Spec('stop_timeout', 3.0, 'Longest wait for the stop of a cancel before its result [s]',
         0.1, 60.0),
    Spec('allow_nonzero_velocity_at_trajectory_end', False, 'Accept a last point that still '
         'moves (as JTC\'s parameter)'),
)
FJT_NAMES = frozenset(spec.name for spec in SPECS)


@dataclass
class StreamHooks:
    """What the set-point stream's owner gives the action (trajectory_node's few lines).

    start(plan) plays a checked plan from the next tick, (ok, message); stop() stops on the
    path, jerk-limited, and holds; setpoint() the motion (v, dv/dt, d2v/dt2) of the last
    set-point (or where the stream would start, at rest); status() (plan played, state
    'idle' / 'moving' / 'paused' / 'holding', why its rate changes or None); refusal() why
    a goal cannot start now (the drive, the clock) or None; last_stamp_ns() the stamp of the
    last set-point [ns] or None; time_scale() the plan's time rate [-].
    """

    start: Callable[[object], Tuple[bool, str]]
    stop: Callable[[], None]
    setpoint: Callable[[], Tuple[Vec, Vec, Vec]]
    status: Callable[[], Tuple[object, str, Optional[str]]]
    refusal: Callable[[], Optional[object]]
    last_stamp_ns: Callable[[], Optional[int]]
    time_scale: Callable[[], float]


ACTION_MISSING = ('the control_msgs package is not installed, so ~/follow_joint_trajectory, '
                  '~/joint_trajectory and ~/controller_state are off (a ROS 2 install has it; '
                  'here: make ros-tools)')


def make_follower(node, hooks: 'StreamHooks'):
    """Return the node's FollowJointTrajectory, or without control_msgs a FollowUnavailable."""
    if FollowJT is None:
        node.log.warning(ACTION_MISSING)
        return FollowUnavailable()
    return FollowJointTrajectory(node, hooks)


class FollowUnavailable:
    """What trajectory_node holds without control_msgs: no action; its status says why."""

    def take_measured(self, state: MeasuredState, now: int) -> None:
        """Take nothing: there is no goal to compare the measured state with."""

    def check_step(self) -> None:
        """Check nothing: no goal comes."""

    def rates_changed(self) -> None:
        """Have no timers to make again."""

    def destroy(self) -> None:
        """Have nothing to destroy."""

    def status(self, prefix: str) -> Status:
        """`<node>: follow_joint_trajectory` WARN: off, and why."""
        return status(f'{prefix}: follow_joint_trajectory', WARN, ACTION_MISSING, {})


class FollowJointTrajectory:
    """The action server, the trajectory topic and the controller state of one node."""

    def __init__(self, node, hooks: StreamHooks) -> None:
        """Create the action server, subscriptions, publisher and timers on `node`.

        node: a NodeBase node whose `params` hold SPECS (and the wrist's, `rate`,
        `max_joint_acceleration`).
        """
        self.node = node
        self.hooks = hooks
        self.params = node.params
        self.active: Optional[FollowedGoal] = None
        self.checking: Optional[FollowedGoal] = None  # a goal checked a stage per tick
        self._refused: Dict[bytes, jt.GoalRefusal] = {}
        self._runs: Dict[bytes, FollowedGoal] = {}
        self.checks = GoalChecks(node.params)  # what the goals are checked against
        # The newest joint_states: (node clock at receipt [ns], q, qd, stamp [ns]).
        self._measured: Optional[Tuple[int, Pair, Pair, int]] = None
        self.results: Dict[str, int] = {}  # goals ended per code name
        self.last_result: Tuple[str, str] = ('', '')  # (code name, error_string)
        # (plan time [s], last set-point stamp [ns]) when the last stop on the path began
        self.stop_started: Optional[Tuple[Optional[float], Optional[int]]] = None
        self.rejected_topic = 0
        self._server = ActionServer(
            node, FollowJT, FOLLOW_JOINT_TRAJECTORY, self.execute_callback,
            goal_callback=self.goal_callback, handle_accepted_callback=self.accepted_callback,
            cancel_callback=self.cancel_callback)
        node.create_subscription(JointTrajectoryMsg, JOINT_TRAJECTORY,
                                 node.guarded(self.joint_trajectory_callback), 10)
        self._state_pub = node.create_publisher(JointTrajectoryControllerState,
                                                CONTROLLER_STATE, 10)
        self._send_state = raw_sender(self._state_pub)
        self._state_bytes = ControllerStateBytes(jt.ACTUATORS)
        self._timers = []
        self._start_timers()

    def _start_timers(self) -> None:
        for timer in self._timers:
            self.node.destroy_timer(timer)
        self._timers = [
            self.node.create_timer(1.0 / self.params['action_monitor_rate'],
                                   self.node.guarded(self.monitor_callback)),
            self.node.create_timer(1.0 / self.params['controller_state_rate'],
                                   self.node.guarded(self.controller_state_callback))]

    def rates_changed(self) -> None:
        """Follow a change of the rates (the tolerances are read at each goal)."""
        self._start_timers()

    def destroy(self) -> None:
        """Destroy the action server (the node destroys the rest)."""
        self._server.destroy()

    # ---------------------------------------------------------------------------------------
    # Goals

    def goal_callback(self, goal) -> GoalResponse:
        """Accept every goal: its checks come next, their refusal as the goal's result."""
        return GoalResponse.ACCEPT

    def accepted_callback(self, goal_handle) -> None:
        """Check the goal and play it (preempting the active goal), or refuse it as a result."""
        goal = goal_handle.request
        key = bytes(goal_handle.goal_id.uuid)
        refusal, run = self._checked(goal.trajectory, goal.path_tolerance,
                                     goal.goal_tolerance, seconds(goal.goal_time_tolerance),
                                     goal_handle)
        if refusal is not None:
            self._refused[key] = refusal
        else:
            self._runs[key] = run
        goal_handle.execute()

    async def execute_callback(self, goal_handle):
        """Wait (without blocking the executor) for the goal's end; give its result."""
        key = bytes(goal_handle.goal_id.uuid)
        refusal = self._refused.pop(key, None)
        result = FollowJT.Result()
        if refusal is not None:
            result.error_code, result.error_string = refusal.code, refusal.message
            self._count(refusal.code, refusal.message)
            self.node.log_throttle.error('follow_joint_trajectory', (
                f'follow_joint_trajectory goal refused ({jt.CODE_NAMES[refusal.code]}): '
                f'{refusal.message}'))
            goal_handle.abort()
            return result
        run = self._runs.pop(key, None)
        if run is None:  # never prepared (cannot happen: accepted_callback fills one)
            result.error_code, result.error_string = jt.INVALID_GOAL, 'goal not checked'
            goal_handle.abort()
            return result
        code, message, canceled = await run.future
        result.error_code, result.error_string = code, message
        if canceled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif code == jt.SUCCESSFUL:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def cancel_callback(self, goal_handle) -> CancelResponse:
        """Accept the cancel of the active goal, or of the goal being checked.

        The active goal stops on the path, its result once at rest; the goal being checked
        ends at the next tick (nothing of it moved).
        """
        key = bytes(goal_handle.goal_id.uuid)
        for run in (self.active, self.checking):
            if run is not None and run.goal_handle is not None and not run.done \
                    and bytes(run.goal_handle.goal_id.uuid) == key:
                break
        else:
            return CancelResponse.REJECT
        if run.stopping is None:
            run.stopping = self.node.clock_ns()
            if run.plan is not None:  # never raises: the monitor ends the cancel
                self._stop_if_playing(run)
        return CancelResponse.ACCEPT

    def joint_trajectory_callback(self, msg: JointTrajectoryMsg) -> None:
        """~/joint_trajectory: check and play it as a goal without a client (JTC's topic)."""
        refusal, _ = self._checked(msg, (), (), 0.0, None)
        if refusal is not None:
            self.rejected_topic += 1
            self.last_result = (jt.CODE_NAMES[refusal.code], refusal.message)
            self.node.log_throttle.error('joint_trajectory', (
                f'~/joint_trajectory refused ({jt.CODE_NAMES[refusal.code]}): '
                f'{refusal.message}'))

    def _checked(self, msg, path_tolerance, goal_tolerance, goal_time: float, goal_handle):
        # _prepare, whatever it raises: a trajectory the checks did not foresee is refused
        # (a goal never left hanging, a topic trajectory counted), the exception a fault.
        try:
            return self._prepare(msg, path_tolerance, goal_tolerance, goal_time, goal_handle)
        except Exception as exc:
            self.node.on_fault(f'follow_joint_trajectory check raised {type(exc).__name__}: {exc}')
            return jt.GoalRefusal(jt.INVALID_GOAL, f'trajectory not checked: {exc}'), None

    def _prepare(self, msg: JointTrajectoryMsg, path_tolerance, goal_tolerance,
                 goal_time: float, goal_handle):
        # Check a trajectory and start it, or begin its check a stage per tick: (refusal,
        # None) or (None, the run playing it or being checked).
        p = self.params
        refusal, points = jt.actuator_points(
            msg.joint_names, trajectory_points(msg), p['passive_tolerance'],
            p['allow_nonzero_velocity_at_trajectory_end'])
        if refusal is not None:
            return refusal, None
        now_ns = self.node.clock_ns()
        stamp = seconds(msg.header.stamp)
        refusal = jt.header_refusal(stamp, points[-1].time_from_start, now_ns * 1e-9) \
            or self._state_refusal(now_ns)
        if refusal is not None:
            return refusal, None
        tolerances, fallback = tt.goal_tolerances(self.checks.default_tolerances(),
                                                  joint_tolerances(path_tolerance),
                                                  joint_tolerances(goal_tolerance), goal_time)
        if fallback is not None:
            self.node.log.warning(f'follow_joint_trajectory: {fallback}')
        run = FollowedGoal(None, tolerances, goal_handle, now_ns)
        run.points, run.stamp = points, stamp
        if self.checking is not None:  # nothing of it moved yet
            self._end(self.checking, jt.INVALID_GOAL, PREEMPTED, stop=False)
        # At once: a short one, and one of more samples than a check takes (refused unsampled).
        n = jt.check_samples(max(0.0, self.checks.offset(stamp, now_ns)
                                 + points[-1].time_from_start), p['rate'])
        if n <= AT_ONCE_SAMPLES or n > jt.MAX_CHECK_SAMPLES:
            trajectory = self._trajectory(run)
            refusal = trajectory.check(**self.checks.limits(run.where))
            if refusal is not None:
                return refusal, None
            return self._start(run, trajectory)
        # A stage per tick (check_step), from where the set-points rest: a trajectory that
        # plays is stopped on the path (the active goal preempted, as JTC at a new goal).
        self._preempt_active()
        if self.hooks.status()[1] == 'moving':
            self.hooks.stop()
        run.check = StepwisePlan.checked_by(lambda: self._trajectory(run), lambda built: (
            built.check_steps(chunk=GOAL_CHECK_CHUNK, **self.checks.limits(run.where))))
        self.checking = run
        return None, run

    def _state_refusal(self, now_ns: int) -> Optional[jt.GoalRefusal]:
        return self.checks.state_refusal(self.hooks.refusal(), self._measured, now_ns)

    def _trajectory(self, run: FollowedGoal) -> jt.JointTrajectory:
        return self.checks.trajectory(run, self.hooks.setpoint(), self._measured[1],
                                      self.node.clock_ns())

    def _start(self, run: FollowedGoal, trajectory: jt.JointTrajectory):
        # Play a checked trajectory from the next tick; the goal it replaces is preempted.
        plan = jt.JointTrajectoryPlan(trajectory)
        ok, message = self.hooks.start(plan)
        if not ok:
            return jt.GoalRefusal(jt.INVALID_GOAL, message), None
        run.plan, run.started_ns = plan, self.node.clock_ns()
        self._preempt_active()
        self.active = run
        self.node.log.info(f'following a trajectory of {len(trajectory.points)} points, '
                           f'{trajectory.duration:.3f} s')
        return None, run

    def _preempt_active(self) -> None:
        previous, self.active = self.active, None
        if previous is not None and not previous.done:
            self._end(previous, jt.INVALID_GOAL, PREEMPTED, stop=False)

    def check_step(self) -> None:
        """Run a stage of the check of the goal being checked; start or end it when done.

        trajectory_node calls it each tick after the tick's set-points (GoalChecks.stage).
        """
        run = self.checking
        if run is None:
            return
        try:
            what, refusal = self.checks.stage(
                run, self.node.clock_ns(), self.hooks.status()[1] == 'moving',
                self.hooks.refusal(), self._measured, self.hooks.setpoint(),
                self.hooks.last_stamp_ns() is not None)
            if what == START:
                self.checking = None
                refusal = self._start(run, run.check.plan)[0]
            elif what == CANCEL:
                self._end(run, jt.SUCCESSFUL, 'canceled while its trajectory was checked: '
                          'nothing of it moved', stop=False, canceled=True)
        except Exception as exc:  # a check the stages did not foresee: refused, a fault
            self.node.on_fault(f'follow_joint_trajectory check raised {type(exc).__name__}: '
                               f'{exc}')
            refusal = jt.GoalRefusal(jt.INVALID_GOAL, f'trajectory not checked: {exc}')
        if refusal is not None:
            if run.goal_handle is None:
                self.rejected_topic += 1
            self._end(run, refusal.code, refusal.message, stop=False)

    # ---------------------------------------------------------------------------------------
    # Following

    def take_measured(self, state: MeasuredState, now: int) -> None:
        """Keep the measured actuators; compare them with the desired state at their stamp.

        state: the node's joint_states (its one reader: trajectory_node.take_measured);
        now [ns]: the node clock.
        """
        q, qd, stamp = state.q, state.qd, state.stamp
        if len(q) < 2 or len(qd) < 2:
            return
        stamp_ns = stamp[0] * 1_000_000_000 + stamp[1]
        self._measured = (now, (q[0], q[1]), (qd[0], qd[1]), stamp_ns)
        run = self.active
        if run is None or run.done or run.stopping is not None:
            return
        verdict = run.compare((q[0], q[1]), (qd[0], qd[1]), stamp_ns, now,
                              self.hooks.last_stamp_ns(), self.params['settle_timeout'])
        if verdict is not None and verdict.code is not None:
            self._end(run, verdict.code, verdict.message, stop=verdict.code != jt.SUCCESSFUL)

    def _soon(self, job) -> None:
        # Now, or in the direct chain's next slot when trajectory_node is a step of it: a
        # timer of its own fires at any phase of the tick grid and would delay a tick.
        slack = getattr(self.node, 'cycle_slack', None)
        if slack is None:
            job()
        else:
            slack.submit(job, self._slack_fault)

    def _slack_fault(self, exc: Exception) -> None:
        self.node.on_fault(f'follow_joint_trajectory raised {type(exc).__name__}: {exc}')

    def monitor_callback(self) -> None:
        """Send the feedback and end a finished goal now, or in the chain's next slot."""
        run = self.active
        if run is not None and not run.done:  # else nothing to watch (no slot taken)
            self._soon(self.monitor)

    def controller_state_callback(self) -> None:
        """Publish ~/controller_state now, or in the chain's next slot."""
        self._soon(self.publish_controller_state)

    def monitor(self) -> None:
        """Send the feedback; end a goal the plant, the stream or a cancel has ended."""
        run = self.active
        if run is None or run.done:
            return
        now = self.node.clock_ns()
        plan, state, changing = self.hooks.status()
        p = self.params
        if run.stopping is not None:
            if plan is not run.plan or state != 'moving':
                self._end(run, jt.SUCCESSFUL, 'canceled: stopped on the path and holding',
                          stop=False, canceled=True)
            elif now - run.stopping > p['stop_timeout'] * 1e9:
                self._end(run, jt.SUCCESSFUL, (
                    f'canceled: still moving after stop_timeout ({p["stop_timeout"]:g} s); '
                    'the stop on the path goes on'), stop=False, canceled=True,
                    count_as=CANCEL_TIMEOUT)
            return
        age = self._plant_lag(now)
        if age > p['state_timeout']:
            code = jt.PATH_TOLERANCE_VIOLATED if run.end_ns is None \
                else jt.GOAL_TOLERANCE_VIOLATED
            self._end(run, code, f'no joint_states for {age:.3f} s of set-points '
                      f'(state_timeout {p["state_timeout"]:g} s): the plant is not following',
                      stop=True)
            return
        if plan is not run.plan:
            self._end(run, jt.INVALID_GOAL, 'another plan of the node replaced the trajectory',
                      stop=False)
            return
        if state == 'paused' or changing is not None:
            what = 'pauses' if state == 'paused' or changing == 'pause' else 'stops'
            self._end(run, jt.INVALID_GOAL, f'the node {what} the trajectory (~/pause, ~/stop, '
                      'a tool_direction_goal or the drive)', stop=False)
            return
        if state == 'holding' and (plan.last_time or 0.0) < plan.duration:
            self._end(run, jt.INVALID_GOAL, 'the node stopped the trajectory', stop=False)
            return
        if state == 'holding' and run.end_ns is None and self._unmeasured_end(run, now):
            return
        if plan.last_time is None and now - run.started_ns > max(
                1.0, 10.0 / p['rate']) * 1e9:
            self._end(run, jt.INVALID_GOAL, 'the node did not play the trajectory', stop=True)
            return
        self._feedback(run, now)

    def _unmeasured_end(self, run: FollowedGoal, now: int) -> bool:
        # Played to its end (the stream holds there) and no joint_states compared after it
        # yet (their stamps before the plan's origin, after a clock that jumped back): the
        # wait is bounded as the goal tolerance's, plus state_timeout for the measurement.
        p = self.params
        if run.held_ns is None:
            run.held_ns = now
        limit = (run.tolerances.goal_time or p['settle_timeout']) + p['state_timeout']
        if now - run.held_ns <= limit * 1e9:
            return False
        self._end(run, jt.GOAL_TOLERANCE_VIOLATED, (
            f'the trajectory was played to its end {limit:g} s ago and no joint_states were '
            'compared with it after its end (their stamps are not on its time line)'),
            stop=False)
        return True

    def _plant_lag(self, now: int) -> float:
        # How far [s] the newest joint_states lag the set-points streamed (their stamps): a
        # stall of this process delays both alike and is no lag; without a set-point yet,
        # how long ago the newest joint_states came.
        measured = self._measured
        if measured is None:
            return math.inf
        last = self.hooks.last_stamp_ns()
        if last is None:
            return (now - measured[0]) * 1e-9
        return max(0.0, (last - measured[3]) * 1e-9)

    def _feedback(self, run: FollowedGoal, now: int) -> None:
        if run.goal_handle is None or run.last is None:
            return
        desired_q, desired_qd, actual_q, actual_qd = run.last
        fb = FollowJT.Feedback()
        fb.header.stamp.sec, fb.header.stamp.nanosec = divmod(now, 1_000_000_000)
        fb.header.frame_id = ''
        fb.joint_names = list(jt.ACTUATORS)
        t = run.plan.last_time or 0.0
        fb.desired = new_point(desired_q, desired_qd, t=t)
        fb.actual = new_point(actual_q, actual_qd, t=t)
        fb.error = new_point([d - a for d, a in zip(desired_q, actual_q)],
                             [d - a for d, a in zip(desired_qd, actual_qd)], t=t)
        run.goal_handle.publish_feedback(fb)

    def _stop_if_playing(self, run: FollowedGoal) -> None:
        # Stop on the path; a stop that raises is a fault, never the end of the caller: the
        # goal still gets its result (an abort's, or a cancel's from the monitor).
        try:
            plan, state, _ = self.hooks.status()
            if plan is run.plan and state == 'moving':
                self.stop_started = (plan.last_time, self.hooks.last_stamp_ns())
                self.hooks.stop()
        except Exception as exc:
            self.node.on_fault(f'follow_joint_trajectory stop: {exc!r}')

    def _end(self, run: FollowedGoal, code: int, message: str, stop: bool,
             canceled: bool = False, count_as: Optional[str] = None) -> None:
        # End a run once: stop on the path (an abort), give the goal its result. count_as:
        # the name the goals' ends count it under (default CANCELED or the code's name).
        if run.done:
            return
        run.done = True
        if stop:
            self._stop_if_playing(run)
        self._count(code, message, count_as or (CANCELED if canceled else None))
        clean = code == jt.SUCCESSFUL and count_as is None
        log = self.node.log.info if clean else self.node.log.warning
        log(f'follow_joint_trajectory: {"canceled" if canceled else jt.CODE_NAMES[code]}: '
            f'{message}')
        if not run.future.done():
            run.future.set_result((code, message, canceled))
        if self.active is run:
            self.active = None
        if self.checking is run:
            self.checking = None

    def _count(self, code: int, message: str = '', name: Optional[str] = None) -> None:
        name = name or jt.CODE_NAMES.get(code, str(code))
        self.results[name] = self.results.get(name, 0) + 1
        self.last_result = (name, message)

    def status(self, prefix: str) -> Status:
        """`<node>: follow_joint_trajectory`: the active goal, the goals' ends per code.

        WARN when the last goal did not succeed (its code and reason), else OK.
        """
        run = self.active
        values = {f'results.{name}': count for name, count in sorted(self.results.items())}
        values.update(active=run is not None, rejected_topic=self.rejected_topic,
                      last=self.last_result[0], checking=self.checking is not None)
        if run is not None:
            values['duration'] = run.plan.duration
            values['time'] = run.plan.last_time or 0.0
        code, message = self.last_result
        level = OK if code in ('', 'SUCCESSFUL', CANCELED) else WARN
        text = f'following a trajectory of {run.plan.duration:.3f} s' if run is not None \
            else 'checking a trajectory' if self.checking is not None \
            else 'no goal' if not code else f'last goal {code}: {message}'
        return status(f'{prefix}: follow_joint_trajectory', level, text, values)

    # ---------------------------------------------------------------------------------------
    # Controller state

    def publish_controller_state(self) -> None:
        """~/controller_state: the set-point's actuators (reference), measured, error."""
        v, vd, vdd = self.hooks.setpoint()
        q, qd, qdd = kin.ik_point(v, vd, vdd)
        measured = self._measured
        # Packed as bytes (wire/controller_state.py): rclpy's conversion of the message, nested
        # points and all, cost a good part of a slot at controller_state_rate.
        self._send_state(self._state_bytes.pack(
            self.node.clock_ns(), q, qd, qdd,
            None if measured is None else (measured[1], measured[2]),
            self.hooks.time_scale()))
