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
trajectories.py plans them. A start first moves, jerk-limited, from where the wrist is (the
last set-point, else the measured `joint_states`, else the zero pose) to the trajectory's
start; path trajectories ramp their speed up and down jerk-limited.

Goals and the pre-flight: trajectory_planning.py (TrajectoryPlanning, the planning half of
this node: what is planned, checked and started, and when).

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
from typing import Callable, Dict, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ..model import trajectories as traj
from ..model.goal_intake import GoalIntake
from ..model.path_time import PathTime
from ..model.kinematics import tool_direction_point
from ..model.ticks import TickGrid
from ..runtime.diagnostics import (
    diagnostic_prefix, DiagnosticsPublisher, ERROR, OK, status, Status, WARN)
from ..wire.codec import read_direction_goal, setpoint_data
from ..interface import CANNOT_FOLLOW, CANNOT_FOLLOW_MODES, DRIVE_STATE, JOINT_STATES, NO_CLOCK
from ..interface import Refusal, Setpoint
from ..interface import TOOL_DIRECTION_GOAL, TOOL_SETPOINT
from ..runtime.spin import COMMAND_QOS, DRIVE_STATE_QOS, run_main
from ..runtime.launch_args import NodeSpecs
from ..runtime.node_base import NodeBase
from ..runtime.cycle_timing import TIMING_SPECS
from ..runtime.parameters import DIAGNOSTICS_RATE, NodeParameters, Spec
# The states and what the planning half defines, importable from here as before.
from .trajectory_planning import (  # noqa: F401
    HOLDING, HOME, IDLE, MAX_REPLANS, MOVING, PAUSED, PLAN_NAMES, TrajectoryPlanning, Vec)

SPECS = (
    # 2500 Hz: the highest rate measured with exact stamps and nothing lost on this 2-CPU VM
    # (docs/performance.md; 37 % late there), so the chain's work stays within a core.
    Spec('rate', 1000.0, 'Set-point rate [Hz]', 1.0, 2500.0),
    Spec('trajectory', 'two', 'Trajectory started by ~/start (none: goals only)',
         choices=('two', 'one', 'waypoints', 'none')),
    Spec('radius', 0.15, 'Path radius R of Traj I / II at the tool tip [m]', 0.001, 10.0),
    Spec('gamma', math.radians(45.0), 'Traj II cone half-angle [rad]', 0.0, 1.5),
    Spec('speed', 1.0, 'Tool-tip path speed V [m/s]', 0.001, 10.0),
    Spec('revolutions', 1.0, 'Traj II revolutions at constant speed', 0.01, 1000.0),
    Spec('form', 'intended', "Traj I form ('literal' is the paper's singular print)",
         choices=('intended', 'literal')),
    Spec('waypoints', [0.0, 0.0, -1.0, 0.5, 0.0, -0.8660254037844386,
                       0.0, 0.5, -0.8660254037844386, 0.0, 0.0, -1.0],
         'Tool directions x, y, z, x, y, z, ... (unit, wrist_base) of the waypoint trajectory',
         -1.0, 1.0),
    Spec('ramp_acceleration', 5.0, 'Path speed ramp: tool-tip acceleration [m/s^2]',
         0.001, 1.0e4),
    Spec('ramp_jerk', 250.0, 'Path speed ramp: tool-tip jerk [m/s^3]', 0.001, 1.0e6),
    Spec('move_velocity', 3.0, 'Point-to-point moves: actuator rate limit [rad/s]',
         0.001, 100.0),
    Spec('move_acceleration', 40.0, 'Point-to-point moves: acceleration limit [rad/s^2]',
         0.001, 1.0e5),
    Spec('move_jerk', 1500.0, 'Point-to-point moves: jerk limit [rad/s^3]', 0.001, 1.0e7),
    Spec('pause_acceleration', 4.0, 'Pause/stop: limit of the time-scaling rate change '
         '[1/s^2]', 0.001, 1.0e4),
    Spec('pause_jerk', 40.0, 'Pause/stop: jerk of the time scaling [1/s^3]', 0.001, 1.0e6),
    Spec('max_backlog', 0.5, 'Oldest tick a stall may leave to catch up on [s]; beyond it the '
         'stream skips to the last tick due', 0.0, 10.0),
    Spec('goal_interval', 0.02, 'Shortest time between two tool_direction_goal plans [s]; '
         'goals coming faster are replaced by the newest (0: one plan per tick at most)',
         0.0, 10.0),
    Spec('max_joint_acceleration', 1.0e4, 'Pre-flight: actuator acceleration bound [rad/s^2] '
         '(as dynamics_node refuses beyond it)', 1.0, 1.0e5),
    Spec('autostart', False, 'Start the trajectory as soon as the node is up'),
    Spec('start_subscribers', 0, 'Hold the first set-point until tool_setpoint has this many '
         'matched subscriptions (e.g. ik_node, a recorder), at most start_wait (0: no wait)',
         0, 100),
    Spec('start_wait', 2.0, 'Longest hold for start_subscribers [s]; then the stream starts '
         'anyway, with a warning and the count in the state status', 0.0, 60.0),
    DIAGNOSTICS_RATE,
    *TIMING_SPECS,
)
# What `trajectory_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('trajectory_node', SPECS, shared=True)

# Ticks a late callback sends at most: a burst well inside the command queues (COMMAND_QOS)
# that still catches up 4 ticks per period.
MAX_CATCH_UP = 5


class TrajectoryNode(TrajectoryPlanning, NodeBase, Node):
    """Plans trajectories, checks them before motion, and streams their set-points."""

    def __init__(self, node_name: str = 'trajectory_node', **kwargs) -> None:
        """Declare parameters; create the publisher, services, subscriptions, timer."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS, on_change=self._parameters_changed)
        self.state = IDLE
        self.plan: Optional[traj.ToolTrajectory] = None
        self._limits = None  # (wrist parameters, max_joint_acceleration, their MotionLimits)
        self.preflight_error: Optional[str] = None
        self.published = 0
        self._path = PathTime()  # the plan's time s [s] and its rate s'
        self.scaling_fallbacks = 0  # time scalings ruckig could not plan (linear instead)
        self._anchor = False  # skip to the last tick due at the next callback (a fresh start)
        self._max_backlog_ns = int(self.params['max_backlog'] * 1e9)  # (kept by on-change)
        self._last_v: Optional[Vec] = None
        self.last_stamp_ns: Optional[int] = None  # of the last set-point sent [ns]
        self.first_stamp_ns: Optional[int] = None  # of the first set-point sent [ns]
        self._wait_since: Optional[int] = None  # node clock [ns] the start hold began
        self.start_wait_timeouts = 0
        self._measured_v: Optional[Vec] = None
        # Goals received and not yet started: pending, queued behind a stop, being planned.
        self.goals = GoalIntake(int(self.params['goal_interval'] * 1e9))
        self.rejected_goals: Dict[str, int] = {}  # refused tool_direction_goal per kind
        self._hold = (HOME, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        # The next step in this process (runtime/direct_link.py), handed each set-point and its
        # bytes; None: none.
        self.downstream: Optional[Callable[[Setpoint, bytes], None]] = None
        self.after_tick: Optional[Callable[[], None]] = None  # CycleSlack.after_cycle
        self._pub = self.create_publisher(MultiDOFJointTrajectory, TOOL_SETPOINT, COMMAND_QOS)
        self.create_subscription(Vector3Stamped, TOOL_DIRECTION_GOAL,
                                 self.guarded(self.tool_direction_goal_callback), COMMAND_QOS)
        # Only the first plan needs the measured direction (later ones start from the last
        # set-point): the subscription goes once a set-point is out, sparing a JointState
        # conversion per cycle.
        self._js_sub = self.create_subscription(JointState, JOINT_STATES,
                                                self.guarded(self.joint_states_callback),
                                                COMMAND_QOS)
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
        self._start_timer()
        self.diagnostics = DiagnosticsPublisher(self, self.params['diagnostics_rate'],
                                                self._statuses, (TOOL_DIRECTION_GOAL,))
        self._autostart_due = bool(self.params['autostart'])
        self._autostart()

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

    def _parameters_changed(self, names) -> None:
        self._max_backlog_ns = int(self.params['max_backlog'] * 1e9)
        self.goals.interval_ns = int(self.params['goal_interval'] * 1e9)
        if getattr(self, '_grid', None) is not None:
            self._grid.max_backlog_ns = self._max_backlog_ns
        if 'rate' in names:
            self.destroy_timer(self._timer)
            self._start_timer()
        if 'diagnostics_rate' in names:
            self.diagnostics.set_rate(self.params['diagnostics_rate'])
        self._replan_goal(names)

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
        self.goals.drop()
        if self.state not in (MOVING, PAUSED):
            response.success, response.message = True, f'nothing to stop ({self.state})'
            return response
        self._scale_to(0.0, 'stop')
        response.success, response.message = True, 'stopping'
        return response

    def pause_callback(self, request: SetBool.Request, response: SetBool.Response
                       ) -> SetBool.Response:
        """~/pause: true slows the path to rest, false resumes it (drops goals not planned)."""
        if self.state not in (MOVING, PAUSED):
            response.success, response.message = False, f'nothing to pause ({self.state})'
            return response
        refusal = None if request.data else self.request_refusal()
        if refusal is not None:
            response.success, response.message = False, self._refuse_request('resume', refusal)
            return response
        # It came after them: a goal queued behind its stop would wait for a rest that the
        # pause holds or the resume ends.
        self.goals.drop()
        if request.data:
            self._scale_to(0.0, 'pause')
            response.message = 'pausing'
        else:
            self._scale_to(1.0, 'resume')
            self.state = MOVING
            response.message = 'resuming'
        response.success = True
        return response

    def tool_direction_goal_callback(self, msg: Vector3Stamped) -> None:
        """Check a user's direction and keep it for the next tick (the newest goal wins).

        Planning (1 - 2.5 ms in all) waits for the ticks (plan_pending_goal, plan_step): a
        flood of goals costs this callback a few us each, not a plan each.
        """
        reason, v = read_direction_goal(msg, self.params['workspace.max_tilt'])
        if reason:
            self._refuse_goal(reason)
            return
        refusal = self.request_refusal()
        if refusal is not None:
            self._refuse_goal(refusal)
            return
        self.goals.offer(v)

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
        self.goals.drop()
        if self.state == MOVING and self._path.changing not in ('pause', 'stop', 'goal'):
            self._scale_to(0.0, 'pause')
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

    def joint_states_callback(self, msg: JointState) -> None:
        """Remember the measured direction (start point of the first move)."""
        if self._last_v is not None or len(msg.position) < 4:
            return
        q1, th3 = msg.position[0], msg.position[2]
        if not (math.isfinite(q1) and math.isfinite(th3)):
            return  # a measurement to start from must be a number (the pre-flight checks it)
        self._measured_v = tool_direction_point(msg.position)

    def _start_timer(self) -> None:
        # rcl schedules the timer at its creation time + k periods; the clock is read just
        # before, so the grid's ticks fall due no later than the timer's callbacks.
        start = self.get_clock().now().nanoseconds
        self._timer = self.create_timer(1.0 / self.params['rate'],
                                        self.guarded(self.timer_callback))
        # The period [ns], a plain value: the chain's slack reads it after every tick.
        self.tick_period_ns = self._timer.timer_period_ns
        self._grid = TickGrid(self.tick_period_ns, self._max_backlog_ns, MAX_CATCH_UP)
        self._grid.start(start)

    def _holding_start(self, now: int) -> bool:
        # Before the first set-point: wait for start_subscribers matched subscriptions (a
        # recorder discovers topics periodically and would miss the first ticks), bounded.
        if self.published or self.state == IDLE or self.start_wait_timeouts:
            return False
        need = self.params['start_subscribers']
        if need <= 0:
            return False
        # A step chained in this process (bringup's direct chain) takes the set-points without
        # subscribing: it counts as one.
        have = self._pub.get_subscription_count() + (self.downstream is not None)
        if have >= need:
            return False
        if self._wait_since is None:
            self._wait_since = now
        if now - self._wait_since <= self.params['start_wait'] * 1e9:
            return True
        self.start_wait_timeouts += 1  # waited once: go on
        self.log.warning(
            f'{have} of {need} tool_setpoint subscriptions (a chained step counting as one) '
            f'after {self.params["start_wait"]} s: starting anyway')
        return False

    @property
    def plan_time(self) -> float:
        """The plan's own time s [s] (slows and stops while pausing or stopping)."""
        return self._path.s

    @property
    def time_scale(self) -> float:
        """The rate s' of the plan's time [-]: 1 moving, 0 paused."""
        return self._path.rate

    @property
    def skipped_ticks(self) -> int:
        """Ticks skipped after stalls beyond max_backlog since the timer started."""
        grid = getattr(self, '_grid', None)
        return 0 if grid is None else grid.skipped

    def timer_callback(self) -> None:
        """Publish the set-points of the ticks due: the plan at its scaled time, or the hold.

        Then, with the set-points out, the kept tool_direction_goal if one is due; then, in
        bringup's direct chain (the cycle ran inside this callback), the after_tick hook: work
        deferred to the slack after a cycle (chain.CycleSlack).
        """
        now = self.clock_ns()
        self._autostart()
        self._ticks(now)
        goals = self.goals
        if goals.pending is not None:
            self.plan_pending_goal(now)
        if goals.planning is not None:
            self.plan_step()
        if self.after_tick is not None:
            self.after_tick()

    def _ticks(self, now: int) -> None:
        if self._holding_start(now):
            return  # the plan's anchor stays set: it starts at the last tick due
        # Nothing is owed when idle, or when a plan just started from idle: the last tick due.
        fresh = self._anchor or self.state == IDLE
        self._anchor = False
        grid = self._grid
        jumps = grid.jumps
        ticks = grid.due(now, fresh)
        if grid.jumps != jumps:
            self._clock_jumped(ticks[0] if ticks else now)
        for tick in ticks:
            if self.state != IDLE:
                t = tick * 1e-9
                if self.state in (MOVING, PAUSED):
                    v, vd, vdd = self._advance(t)
                else:
                    v, vd, vdd = self._hold
                self._publish(tick, v, vd, vdd)

    def _clock_jumped(self, tick: int) -> None:
        # The grid re-anchored at tick [ns] (the clock went back, or far on): the plan goes on
        # from its present time, one period later at this tick; the start hold starts over.
        period = self.tick_period_ns
        self._path.rebase((tick - period) * 1e-9)
        self._wait_since = None
        jump = self._grid.last_jump_ns * 1e-9
        self.log.warning(
            f'the node clock jumped {"back" if jump < 0 else "forward"} by {abs(jump):.3f} s: '
            f'the set-points go on from the present one ({self.state}, plan time '
            f'{self._path.s:.3f} s) on a tick grid re-anchored at {tick * 1e-9:.3f} s')
        self.diagnostics.publish_soon()

    def _advance(self, now: float):
        _, _, sddot, rested = self._path.advance(now)
        if rested is not None:
            self._at_rest(rested)  # may finish the plan, or start the move to a queued goal
        plan, path = self.plan, self._path
        v, vd, vdd = plan.sample_point(min(path.s, plan.duration))
        if path.s >= plan.duration:
            self._finish(v)
            self._plan_queued(v)  # a goal's stop that the plan's end came before
            return v, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        # The plan's motion at the scaled time s(t): v' = v_s s', v'' = v_ss s'^2 + v_s s''.
        sdot = path.rate
        return v, (vd[0] * sdot, vd[1] * sdot, vd[2] * sdot), (
            vdd[0] * sdot * sdot + vd[0] * sddot, vdd[1] * sdot * sdot + vd[1] * sddot,
            vdd[2] * sdot * sdot + vd[2] * sddot)

    def _at_rest(self, why: str) -> None:
        v = self.plan.sample_point(min(self._path.s, self.plan.duration))[0]
        if why == 'pause':
            self.state = PAUSED
            return
        self._finish(v)
        self._plan_queued(v)

    def _finish(self, v: Vec) -> None:
        self.state = HOLDING
        self._hold = (v, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._path.cancel()

    def _publish(self, stamp_ns: int, v: Vec, vd: Vec, vdd: Vec) -> None:
        setpoint = Setpoint(divmod(stamp_ns, 1_000_000_000), v, vd, vdd)
        data = setpoint_data(setpoint, self.params['tool.length'])
        self._pub.publish(data)
        self._last_v = v
        self.last_stamp_ns = stamp_ns
        if self.first_stamp_ns is None:
            self.first_stamp_ns = stamp_ns
        self.published += 1
        if self._js_sub is not None:
            self.destroy_subscription(self._js_sub)
            self._js_sub = None
        if self.downstream is not None:
            self.downstream(setpoint, data)

    # ---------------------------------------------------------------------------------------
    # Diagnostics

    def _statuses(self, now: float) -> Sequence[Status]:
        name = diagnostic_prefix(self)
        pre_values = {'max_tilt_deg': math.degrees(self.params['workspace.max_tilt']),
                      'rejected_goals': sum(self.rejected_goals.values()),
                      'rejected_requests': sum(self.rejected_requests.values())}
        for kind in sorted(set(self.rejected_goals) | set(self.rejected_requests)):
            pre_values[f'rejected.{kind}'] = (self.rejected_goals.get(kind, 0)
                                              + self.rejected_requests.get(kind, 0))
        if self.preflight_error:
            pre = status(f'{name}: preflight', ERROR, self.preflight_error, pre_values)
        else:
            pre = status(f'{name}: preflight', OK, 'last plan inside the workspace', pre_values)
        plan = self.plan
        values = {'state': self.state, 'published': self.published,
                  'plan': plan.name if plan else '', 'plan_time': self._path.s,
                  'duration': plan.duration if plan else 0.0, 'time_scale': self._path.rate,
                  'skipped_ticks': self.skipped_ticks,
                  'scaling_fallbacks': self.scaling_fallbacks,
                  'goals_taken': self.goals.goals_taken,
                  'goals_started': self.goals.goals_started,
                  'goals_refused': self.goals.goals_refused,
                  'superseded_goals': self.goals.superseded_goals,
                  'superseded_plans': self.goals.superseded_plans, 'planning': self.planning,
                  'first_stamp_ns': self.first_stamp_ns or 0,
                  'start_wait_timeouts': self.start_wait_timeouts,
                  'drive': self.drive_refusal or ''}
        return [pre, status(f'{name}: state', OK, self.state, values), self._clock_status(name),
                self.fault_report()]

    def _clock_status(self, name: str) -> Status:
        # `<node>: clock`: WARN once after the clock jumped, and while it is too coarse.
        grid = self._grid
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
