"""trajectory_node: tool set-points at a fixed rate for the chosen trajectory.

Publishes `tool_setpoint` (trajectory_msgs/MultiDOFJointTrajectory, frame wrist_base, see
wire/codec.py) at `rate` [Hz] on the node clock, stamped with the tick time. Ticks lie on an
absolute grid (the timer's start + k / rate), not at the callbacks' times, so the stamps neither
drift nor jitter. Ticks a late callback missed are not dropped: each callback publishes up to
MAX_CATCH_UP of the ticks due, oldest first, until the stream has caught up, so a stall of the
process delays set-points but leaves no gap in their stamps (the simulated drives run on those
stamps). Only a backlog older than `max_backlog` [s] or a clock jump makes the stream go on
from the last tick due, the ticks in between counted as skipped. The trajectory is
Traj I, Traj II (`radius`, `gamma`), a list of `waypoints`, or a `tool_direction_goal`
(geometry_msgs/Vector3Stamped, a unit direction in wrist_base) sent by a user; model/
path_laws.py and model/moves.py plan them. A start first moves, jerk-limited, from where the
wrist is (the last set-point, else the measured `joint_states`, else the zero pose) to the
trajectory's start; path trajectories ramp their speed up and down jerk-limited.

The stream itself (its states, plans, pre-flight, goals, tick grid and hold) is
model/setpoint_stream.py (SetpointStream); this node is its ROS glue: the parameters, the
services and topics, the drive_state gate, the logs and diagnostics.

Services: `~/start` (std_srvs/Trigger) plans and starts, `~/stop` (Trigger) stops on the path
(jerk-limited time scaling to rest) and holds there, `~/pause` (std_srvs/SetBool) slows the
path's time to rest (true) or back to full speed (false), jerk-limited both ways
(`pause_acceleration` [1/s^2], `pause_jerk` [1/s^3] on the time-scaling rate). After a plan
ends (or stops) the node keeps publishing the held direction so downstream stays commanded.

The drive: `drive_state` (motor_node's, transient local) says whether the drive can follow.
While it cannot (unconfigured, inactive, a safe stop latched) a start, a resume and a goal are
refused with its reason and a running plan pauses on the path. Under sim time before the
first /clock they are refused too (the clock stands at 0), and an autostart waits for it. A
clock jump re-anchors the tick grid and the plan's time goes on from where it was
(`<node>: clock` status).
"""

import math
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ..model.goal_intake import GoalIntake
from ..model.kinematics import tool_direction_point
from ..model.setpoint_stream import (
    CLOCK_JUMP, PLAN_REFUSED, PLAN_STARTED, SetpointStream, START_WAIT_OVER)
from ..model.stream_settings import StreamSettings
from ..model.tool_trajectory import ToolTrajectory
from ..runtime import follow_joint_trajectory as fjt
from ..runtime.diagnostics import (
    diagnostic_prefix, DiagnosticsPublisher, ERROR, OK, status, Status, WARN)
from ..wire.codec import measured_state_value, read_direction_goal, setpoint_data
from ..interface import CANNOT_FOLLOW, CANNOT_FOLLOW_MODES, DRIVE_STATE, JOINT_STATES, NO_CLOCK
from ..interface import MeasuredState, Refusal, Setpoint, stamp_pair_nanoseconds, Vec3
from ..interface import TOOL_DIRECTION_GOAL, TOOL_SETPOINT
from ..runtime.spin import COMMAND_QOS, DRIVE_STATE_QOS, run_main
from ..runtime.launch_args import NodeSpecs
from ..runtime.node_base import NodeBase
from ..runtime.raw_publish import raw_sender
from ..runtime.cycle_timing import TIMING_SPECS
from ..model.parameters import WRIST
from ..runtime.parameters import DIAGNOSTICS, DIAGNOSTICS_RATE, MOTION_BOUNDS, NodeParameters
from ..runtime.model_sync import ModelSync
from ..runtime.stream_parameters import PLAN, STREAM, STREAM_SPECS, TIMER

# The stream's, then ~/follow_joint_trajectory's (runtime/follow_joint_trajectory.py).
SPECS = STREAM_SPECS + (DIAGNOSTICS_RATE, *TIMING_SPECS) + fjt.SPECS
# What `trajectory_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('trajectory_node', SPECS, shared=True)


# Ticks a late callback sends at most: a burst well inside the command queues (COMMAND_QOS)
# that still catches up 4 ticks per period.
MAX_CATCH_UP = 5


class TrajectoryNode(NodeBase, Node):
    """Streams the set-points of model/setpoint_stream.py: its ROS glue (see the module doc)."""

    def __init__(self, node_name: str = 'trajectory_node', **kwargs) -> None:
        """Declare parameters; create the publisher, services, subscriptions, timer."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS, handlers={
            WRIST: self._bounds_changed, STREAM: self._stream_changed,
            MOTION_BOUNDS: self._bounds_changed, TIMER: self._timer_changed,
            PLAN: self._plan_changed, DIAGNOSTICS: self._diagnostics_rate_changed,
            fjt.RATES: self._follow_rates_changed})
        self.model_sync = ModelSync(self, self.params)  # the model set alike on its peers
        self.preflight_error: Optional[str] = None
        self.published = 0
        self.last_stamp_ns: Optional[int] = None  # of the last set-point sent [ns]
        self.first_stamp_ns: Optional[int] = None  # of the first set-point sent [ns]
        self.rejected_goals: Dict[str, int] = {}  # refused tool_direction_goal per kind
        # The next step in this process (runtime/direct_link.py), handed each set-point and its
        # bytes; None: none.
        self.downstream: Optional[Callable[[Setpoint, bytes, float], None]] = None
        self.chained_readers = 0  # of the set-points, in this process (DirectLink sets it)
        self.after_tick: Optional[Callable[[], None]] = None  # CycleSlack.after_cycle
        self._pub = self.create_publisher(MultiDOFJointTrajectory, TOOL_SETPOINT, COMMAND_QOS)
        self._send = raw_sender(self._pub)
        self.create_subscription(Vector3Stamped, TOOL_DIRECTION_GOAL,
                                 self.guarded(self.tool_direction_goal_callback), COMMAND_QOS)
        # The measured wrist: where the first plan starts, and what a FollowJointTrajectory
        # goal is checked against. In bringup's direct chain motor_node hands its states on
        # (runtime/direct_link.py) and this subscription exists only while another publisher
        # is on the topic.
        self.create_subscription(JointState, JOINT_STATES,
                                 self.guarded(self.joint_states_callback), COMMAND_QOS, raw=True)
        self._in_tick = False
        self._measured_in_tick: List[Tuple[MeasuredState, float]] = []
        # The drives' states (motor_node's drive_state, per status name): a start, a resume or
        # a goal is refused while one cannot follow (drive_refusal); none received: accepted.
        self.drive_states: Dict[str, Tuple[str, str]] = {}
        self.drive_refusal: Optional[str] = None
        self.rejected_requests: Dict[str, int] = {}  # refused ~/start, ~/pause resume per kind
        self.create_subscription(DiagnosticStatus, DRIVE_STATE,
                                 self.guarded(self.drive_state_callback), DRIVE_STATE_QOS)
        self._jumps_reported = 0  # clock jumps (TickGrid.jumps) in a report already
        self.create_service(Trigger, '~/start', self.guarded_service(self.start_callback))
        self.create_service(Trigger, '~/stop', self.guarded_service(self.stop_callback))
        self.create_service(SetBool, '~/pause', self.guarded_service(self.pause_callback))
        self.stream: Optional[SetpointStream] = None
        self._start_timer()
        self.diagnostics = DiagnosticsPublisher(self, self.params.diagnostics_rate,
                                                self._statuses, (TOOL_DIRECTION_GOAL,))
        self._last_motion: Optional[Tuple[Vec3, Vec3, Vec3]] = None  # of the last set-point
        # FollowJointTrajectory (JTC's action, topic and state) on this node's stream.
        self.follow = fjt.make_follower(self, fjt.StreamHooks(
            start=self._play,
            stop=lambda: self.stop_callback(Trigger.Request(), Trigger.Response()),
            setpoint=lambda: self._last_motion or (self.stream.current_direction(), fjt.ZERO,
                                                   fjt.ZERO),
            status=lambda: (self.stream.plan, self.stream.state, self.stream.path.changing),
            refusal=self.request_refusal, last_stamp_ns=lambda: self.last_stamp_ns,
            time_scale=lambda: self.time_scale))
        self._autostart_due = self.params.autostart
        self._autostart()

    def _play(self, plan: ToolTrajectory) -> Tuple[bool, str]:
        # A FollowJointTrajectory goal's plan (checked by the action), from the next tick.
        self.stream.play(plan)
        self._report()
        return True, ''

    def destroy_node(self) -> None:
        """Destroy the action server (rclpy's destroy_node leaves it), then the node."""
        self.follow.destroy()
        super().destroy_node()

    def _settings(self) -> StreamSettings:
        return StreamSettings.from_values(self.params.values, self.params.wrist())

    # The stream's state, as the bring-up, the benchmarks and the tests read it.
    @property
    def state(self) -> str:
        """IDLE, MOVING, PAUSED or HOLDING (model/setpoint_stream.py)."""
        return self.stream.state

    @property
    def plan(self) -> Optional[ToolTrajectory]:
        """The plan started last (None before the first)."""
        return self.stream.plan

    @property
    def goals(self) -> GoalIntake:
        """The tool_direction_goals received and not yet started, and their counts."""
        return self.stream.goals

    @property
    def planning(self) -> bool:
        """Whether a goal's move is being planned (a step per tick) and not yet started."""
        return self.stream.planning

    @property
    def plan_time(self) -> float:
        """The plan's own time s [s] (slows and stops while pausing or stopping)."""
        return self.stream.path.s

    @property
    def time_scale(self) -> float:
        """The rate s' of the plan's time [-]: 1 moving, 0 paused."""
        return self.stream.path.rate

    @property
    def skipped_ticks(self) -> int:
        """Ticks skipped after stalls beyond max_backlog since the timer started."""
        return self.stream.grid.skipped

    @property
    def start_wait_timeouts(self) -> int:
        """Start waits given up (start_subscribers not matched within start_wait)."""
        return self.stream.start_wait_timeouts

    def _autostart(self) -> None:
        # The autostart, once: at construction, or under sim time before the first /clock at
        # the first tick once the clock runs (a start would be refused: no_clock).
        if not self._autostart_due:
            return
        refusal = self.request_refusal()
        if refusal is not None and refusal.kind == NO_CLOCK:
            return
        self._autostart_due = False
        ok, message = self.start()
        if not ok:
            self.log.error(f'autostart refused: {message}')

    # What a parameter change rebuilds (Spec.rebuilds), one handler a group, in this order.

    def _bounds_changed(self) -> None:
        # The wrist or the motion bounds: the stream's settings and a goal being planned.
        self._stream_changed()
        self._plan_changed()

    def _stream_changed(self) -> None:
        self.stream.configure(self._settings())

    def _timer_changed(self) -> None:
        self.destroy_timer(self._timer)
        self._start_timer()

    def _plan_changed(self) -> None:
        # A goal being planned: again with the values in force.
        self.stream.replan_goal()
        self._report()

    def _diagnostics_rate_changed(self) -> None:
        self.diagnostics.set_rate(self.params.diagnostics_rate)

    def _follow_rates_changed(self) -> None:
        self.follow.rates_changed()

    # ---------------------------------------------------------------------------------------
    # Requests

    def start(self) -> Tuple[bool, str]:
        """Plan and start the configured trajectory (from idle or holding): (ok, message).

        Refused while the drive cannot follow (drive_state: inactive, safe stop latched, ...)
        and under sim time before the first /clock (request_refusal).
        """
        refusal = self.request_refusal()
        if refusal is not None:
            return False, self._refuse_request('start', refusal)
        return self._started(self.stream.start())

    def go_to(self, v: Vec3) -> Tuple[bool, str]:
        """Plan and start a jerk-limited move to tool direction v (unit, wrist_base), now.

        Refused, as a goal, while the drive cannot follow.
        """
        refusal = self.request_refusal()
        if refusal is not None:
            return False, self._refuse_request('go_to', refusal)
        return self._started(self.stream.go_to(v))

    def _started(self, refusal: Optional[Refusal]) -> Tuple[bool, str]:
        self._report()
        if refusal is not None:
            return False, str(refusal)
        plan = self.stream.plan
        return True, f'started {plan.name} ({plan.duration:.3f} s)'

    def plan_pending_goal(self, now_ns: int) -> bool:
        """Take the kept goal if one is due at node time now_ns [ns]; return whether taken."""
        taken = self.stream.plan_pending_goal(now_ns)
        if self.stream.events:
            self._report()
        return taken

    def plan_step(self) -> bool:
        """Run one step of the goal being planned; return whether one is still in progress."""
        busy = self.stream.plan_step()
        if self.stream.events:
            self._report()
        return busy

    def _report(self) -> None:
        # The stream's events as log lines, the pre-flight's status and immediate reports.
        for kind, text in self.stream.take_events():
            if kind == PLAN_STARTED:
                self.preflight_error = None
                self.log.info(text)
            elif kind == PLAN_REFUSED:
                self.preflight_error = text
                # Throttled: each tool_direction_goal of a flood may be refused here.
                self.log_throttle.error('preflight', f'pre-flight refused the trajectory: {text}')
                # A goal is refused in a tick (plan_step): its report in the chain's slack,
                # never raising into the planning's own fallback.
                self.diagnostics.publish_soon()
            elif kind == CLOCK_JUMP:
                self.log.warning(text)
                self.diagnostics.publish_soon()
            elif kind == START_WAIT_OVER:
                self.log.warning(f'tool_setpoint (chained readers counting as subscriptions): '
                                 f'{text}')
            else:
                self.log.warning(text)

    # ---------------------------------------------------------------------------------------
    # Callbacks

    def start_callback(self, request: Trigger.Request, response: Trigger.Response
                       ) -> Trigger.Response:
        """~/start: plan, pre-flight, start."""
        response.success, response.message = self.start()
        return response

    def stop_callback(self, request: Trigger.Request, response: Trigger.Response
                      ) -> Trigger.Response:
        """~/stop: jerk-limited stop on the path, then hold (goals not yet planned dropped)."""
        refusal = self.stream.stop(self.clock_ns())
        self._report()
        response.success = True
        response.message = 'stopping' if refusal is None else str(refusal)
        return response

    def pause_callback(self, request: SetBool.Request, response: SetBool.Response
                       ) -> SetBool.Response:
        """~/pause: true slows the path to rest, false resumes it (drops goals not planned)."""
        stream = self.stream
        refusal = None if request.data or not stream.running else self.request_refusal()
        if refusal is not None:
            response.success, response.message = False, self._refuse_request('resume', refusal)
            return response
        now = self.clock_ns()
        refusal = stream.pause(now) if request.data else stream.resume(now)
        self._report()
        response.success = refusal is None
        response.message = str(refusal or ('pausing' if request.data else 'resuming'))
        return response

    def tool_direction_goal_callback(self, msg: Vector3Stamped) -> None:
        """Check a user's direction and keep it for the next tick (the newest goal wins).

        Planning (a few ms in all) waits for the ticks (plan_pending_goal, plan_step): a
        flood of goals costs this callback a few us each, not a plan each.
        """
        reason, v = read_direction_goal(msg, self.params.workspace.max_tilt)
        if reason:
            self._refuse_goal(reason)
            return
        refusal = self.request_refusal()
        if refusal is not None:
            self._refuse_goal(refusal)
            return
        self.stream.offer_goal(v)

    def _refuse_goal(self, reason: str) -> None:
        kind = getattr(reason, 'kind', 'invalid')
        self.rejected_goals[kind] = self.rejected_goals.get(kind, 0) + 1
        self.preflight_error = f'tool_direction_goal refused: {reason}'
        self.log_throttle.error(TOOL_DIRECTION_GOAL, self.preflight_error)

    def drive_state_callback(self, msg: DiagnosticStatus) -> None:
        """Keep a drive's state (motor_node's drive_state); pause the path when it cannot follow.

        While the last state of a drive is one that cannot follow (CANNOT_FOLLOW_MODES:
        inactive, unconfigured, finalized, safe_stop) a start, a resume and a goal are refused
        with that reason. A running plan is paused on the path (jerk-limited) and goals not yet
        started are dropped, so that the drive, reset or activated again, rejoins a stream that
        holds near where it braked; ~/pause false then resumes the plan.
        """
        values = {kv.key: kv.value for kv in msg.values}
        drive = msg.name[:-len(': state')] if msg.name.endswith(': state') else msg.name
        self.drive_states[drive] = (values.get('mode', ''), values.get('reason', ''))
        refusal = None
        for name in sorted(self.drive_states):
            mode, why = self.drive_states[name]
            if mode in CANNOT_FOLLOW_MODES:
                refusal = f'the drive cannot follow: {name} is {mode}' + (f': {why}' if why
                                                                          else '')
                break
        was, self.drive_refusal = self.drive_refusal, refusal
        if refusal is None or was is not None:
            if refusal is None and was is not None:
                self.log.info(f'the drive follows again ({drive}: {values.get("mode", "")})')
            return
        paused = self.stream.pause_for_drive(self.clock_ns())
        self._report()
        if paused:
            self.log.warning(f'{refusal}: pausing the path (~/pause false resumes it once the '
                             'drive follows again)')
        else:
            self.log.warning(f'{refusal}: starts, resumes and goals are refused')

    def request_refusal(self) -> Optional[Refusal]:
        """Give why a start, a resume or a goal is refused now, or None.

        While the drive cannot follow (drive_state, `cannot_follow`), and under sim time before
        the first /clock (`no_clock`: the node clock stands at 0, no set-point would go out).
        """
        if self.drive_refusal is not None:
            return Refusal(self.drive_refusal, CANNOT_FOLLOW)
        clock = self.get_clock()
        if getattr(clock, 'ros_time_is_active', False) and clock.now().nanoseconds == 0:
            return Refusal('sim time is on and no /clock has come yet: the node clock stands at '
                           '0', NO_CLOCK)
        return None

    def _refuse_request(self, what: str, refusal: Refusal) -> str:
        # A ~/start, ~/go_to or ~/pause resume refused (request_refusal): counted, logged.
        kind = refusal.kind
        self.rejected_requests[kind] = self.rejected_requests.get(kind, 0) + 1
        self.preflight_error = f'{what} refused: {refusal}'
        self.log_throttle.error('request', self.preflight_error)
        self.diagnostics.publish_soon()
        return str(refusal)

    def joint_states_callback(self, data: bytes) -> None:
        """Take the serialized joint_states (a message that does not deserialize is ignored)."""
        now = self.clock_seconds()
        state = measured_state_value(data)
        if type(state) is not Refusal:
            self.take_measured(state, now)

    def take_measured(self, state: MeasuredState, now: float) -> None:
        """Hand the measured state to the action; keep the direction until the first plan.

        now [s]: the node clock (the direct chain hands on motor_node's). A state handed on
        inside this node's tick (the direct chain) waits for the tick's end: the action's
        verdict may stop the path, which must not happen between two set-points of a tick.
        """
        if self._in_tick:
            self._measured_in_tick.append((state, now))
            return
        self.follow.take_measured(state, int(now * 1e9))
        position = state.q
        if self.stream.last_v is not None or len(position) < 4:
            return  # later plans start from the last set-point
        if not (math.isfinite(position[0]) and math.isfinite(position[2])):
            return  # a measurement to start from must be a number (the pre-flight checks it)
        self.stream.measured_v = tool_direction_point(position)

    # ---------------------------------------------------------------------------------------
    # Ticks

    def _start_timer(self) -> None:
        # rcl schedules the timer at its creation time + k periods; the clock is read just
        # before, so the grid's ticks fall due no later than the timer's callbacks.
        start = self.get_clock().now().nanoseconds
        self._timer = self.create_timer(1.0 / self.params.rate,
                                        self.guarded(self.timer_callback))
        # The period [ns], a plain value: the chain's slack reads it after every tick.
        self.tick_period_ns = self._timer.timer_period_ns
        if self.stream is None:
            self.stream = SetpointStream(self._settings(), self.tick_period_ns, start,
                                         MAX_CATCH_UP)
        else:
            self.stream.restart_grid(self.tick_period_ns, start)

    def _setpoint_takers(self) -> int:
        # Who takes the set-points (the start wait): the matched subscriptions, and the readers
        # bringup's direct chain hands them to without a subscription (the step, observers).
        return self._pub.get_subscription_count() + self.chained_readers

    def timer_callback(self) -> None:
        """Publish the set-points of the ticks due: the plan at its scaled time, or the hold.

        Then, with the set-points out, the kept tool_direction_goal if one is due; then, in
        bringup's direct chain (the cycle ran inside this callback), the after_tick hook: work
        deferred to the slack after a cycle (chain.CycleSlack).
        """
        now = self.clock_ns()
        self._autostart()
        stream = self.stream
        self._in_tick = True
        try:
            for setpoint in stream.tick(now, self._setpoint_takers):
                self._publish(setpoint, now)
        finally:
            self._in_tick = False
        measured = self._measured_in_tick
        if measured:
            for state, at in measured:
                self.take_measured(state, at)
            measured.clear()
        if stream.events:
            self._report()
        goals = stream.goals
        if goals.pending is not None:
            self.plan_pending_goal(now)
        if goals.planning is not None:
            self.plan_step()
        self.follow.check_step()  # a FollowJointTrajectory goal's check, a stage per tick
        if self.after_tick is not None:
            self.after_tick()

    def _publish(self, setpoint: Setpoint, now_ns: int) -> None:
        # now_ns: the tick's node clock, the chain's one time for the cycle (DirectLink.send).
        stamp_ns = stamp_pair_nanoseconds(setpoint.stamp)
        data = setpoint_data(setpoint, self.params.tool.length)
        self._send(data)
        self.last_stamp_ns = stamp_ns
        self._last_motion = (setpoint.v, setpoint.vd, setpoint.vdd)
        if self.first_stamp_ns is None:
            self.first_stamp_ns = stamp_ns
        self.published += 1
        if self.downstream is not None:
            self.downstream(setpoint, data, now_ns * 1e-9)

    # ---------------------------------------------------------------------------------------
    # Diagnostics

    def _statuses(self, now: float) -> Sequence[Status]:
        name = diagnostic_prefix(self)
        pre_values = {'max_tilt_deg': math.degrees(self.params.workspace.max_tilt),
                      'rejected_goals': sum(self.rejected_goals.values()),
                      'rejected_requests': sum(self.rejected_requests.values())}
        for kind in sorted(set(self.rejected_goals) | set(self.rejected_requests)):
            pre_values[f'rejected.{kind}'] = (self.rejected_goals.get(kind, 0)
                                              + self.rejected_requests.get(kind, 0))
        if self.preflight_error:
            pre = status(f'{name}: preflight', ERROR, self.preflight_error, pre_values)
        else:
            pre = status(f'{name}: preflight', OK, 'last plan inside the workspace', pre_values)
        stream = self.stream
        plan = stream.plan
        values = {'state': stream.state, 'published': self.published,
                  'plan': plan.name if plan else '', 'plan_time': stream.path.s,
                  'duration': plan.duration if plan else 0.0, 'time_scale': stream.path.rate,
                  'skipped_ticks': self.skipped_ticks,
                  'scaling_fallbacks': stream.scaling_fallbacks,
                  'goals_taken': self.goals.goals_taken,
                  'goals_started': self.goals.goals_started,
                  'goals_refused': self.goals.goals_refused,
                  'superseded_goals': self.goals.superseded_goals,
                  'superseded_plans': self.goals.superseded_plans, 'planning': self.planning,
                  'first_stamp_ns': self.first_stamp_ns or 0,
                  'start_wait_timeouts': self.start_wait_timeouts,
                  'drive': self.drive_refusal or ''}
        return [pre, status(f'{name}: state', OK, self.state, values), self._clock_status(name),
                self.fault_report(), self.follow.status(name)]

    def _clock_status(self, name: str) -> Status:
        # `<node>: clock`: WARN once after the clock jumped, and while it is too coarse.
        grid = self.stream.grid
        values = {'jumps': grid.jumps, 'last_jump': grid.last_jump_ns * 1e-9,
                  'step': grid.step_ns * 1e-9, 'coarse': grid.coarse}
        # (a new grid, after a change of rate, counts from 0 again)
        new = grid.jumps - min(self._jumps_reported, grid.jumps)
        self._jumps_reported = grid.jumps
        if new:
            jump = grid.last_jump_ns * 1e-9
            return status(f'{name}: clock', WARN,
                          f'the clock jumped {"back" if jump < 0 else "forward"} by '
                          f'{abs(jump):.3f} s: the set-points went on from the present one '
                          'on a re-anchored tick grid', values)
        if grid.coarse:
            return status(f'{name}: clock', WARN,
                          f'the clock steps by {grid.step_ns * 1e-9:.3f} s, over '
                          f'{grid.max_step_ticks} set-point periods: the stream skips to the '
                          'last tick due at each step', values)
        return status(f'{name}: clock', OK, 'steady', values)


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run trajectory_node as its own process."""
    return run_main(lambda: [TrajectoryNode()], args, [NODE_SPECS], __doc__.split('\n\n')[0])


if __name__ == '__main__':
    raise SystemExit(main())
