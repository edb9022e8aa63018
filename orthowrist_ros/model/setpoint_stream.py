"""The set-point stream of trajectory_node: its state, plan, path time, tick grid and goals.

Plain Python, no ROS; time passed in (node clock, integer [ns] where ticks are concerned).
`SetpointStream` is what trajectory_node runs (the node is its ROS glue: parameters, services,
topics, the drive_state gate, logs and diagnostics); what it is made of and the plans that
makes are stream_settings.StreamSettings:

- The states: IDLE (nothing streams before the first plan), MOVING (the plan at its scaled
  time), PAUSED (the plan at rest on its path), HOLDING (the held direction after a plan ended
  or stopped, so downstream stays commanded). Every change of state goes through one method
  and is one of TRANSITIONS.
- `tick(now_ns)` returns the set-points due (interface.Setpoint: the tool direction and its
  first two derivatives in wrist_base, stamped with the tick time) on the absolute tick grid
  (ticks.TickGrid: up to its catch-up of ticks a callback, oldest first; a clock jump
  re-anchors the grid and the plan's time goes on from where it was, path_time.PathTime).
- `start`, `go_to`, `stop`, `pause`, `resume` answer a request with None (done) or a
  interface.Refusal (why not); `offer_goal` keeps a checked tool_direction_goal, which the
  ticks take (`plan_pending_goal`, at most one per goal_interval) and plan a step per tick
  (`plan_step`, model/stepwise_plan.py) after their set-points are out.
- What the node logs and reports comes back as `Event`s (`take_events`): a plan started or
  refused by the pre-flight, a time scaling that fell back, a clock jump, the start wait
  given up.

Goals: a newer goal, a start, a stop or a pause supersedes one not yet planned (goal_intake.py
counts it). A goal that comes while a plan runs stops it on the path, and the move to the goal
is planned from where it rests (or where the plan ends, if sooner). A change of a setting the
move or its pre-flight is made of plans a goal being planned again (`replan_goal`), whole at
once after MAX_REPLANS restarts.

Pre-flight: before any set-point of a plan goes out, the whole plan is sampled at `rate` and
checked against `max_tilt` and the drives: actuator rates within the max joint speed
(actuators.max_motor_speed_rpm / gear_ratio), accelerations within `max_joint_acceleration`,
inverse-dynamics torques (no load) within actuators.max_torque; a bad plan (or one the planner
cannot make) is refused, naming the limit, sample, time and value. A pause or stop whose
jerk-limited time scaling ruckig cannot plan falls back to a constant-deceleration one. A
narrower cone taken while a plan runs (`configure`, a peer's change of workspace.max_tilt)
checks the rest of the plan's directions against it: one that leaves it is stopped on the
path at the next tick, reported as a refused plan.

The start wait: before the first set-point, the ticks wait for `start_subscribers`
subscribers (the node counts them), at most `start_wait` [s], then go on anyway.
"""

import math
from typing import Callable, Dict, FrozenSet, List, NamedTuple, Optional, Tuple

import numpy as np

from .limits import MotionLimits
from .moves import point_to_point
from .tool_trajectory import ToolTrajectory
from .dynamics import WristModel
from .goal_intake import GoalIntake, REFUSED, REPLANNED, STARTED
from .path_time import PathTime
from .stepwise_plan import StepwisePlan
from .stream_settings import StreamSettings
from .ticks import TickGrid
from .kinematics import check_directions, WorkspaceError
from ..errors import OrthowristError
from ..interface import Refusal, Setpoint, Vec3

HOME: Vec3 = (0.0, 0.0, -1.0)
REST: Vec3 = (0.0, 0.0, 0.0)

IDLE, MOVING, PAUSED, HOLDING = 'idle', 'moving', 'paused', 'holding'
# The changes of state there are (from: to). Nothing goes back to IDLE; HOLDING is entered at a
# plan's end or stop, or by `hold`.
TRANSITIONS: Dict[str, FrozenSet[str]] = {
    IDLE: frozenset({MOVING, HOLDING}),
    MOVING: frozenset({MOVING, PAUSED, HOLDING}),
    PAUSED: frozenset({MOVING, PAUSED, HOLDING}),
    HOLDING: frozenset({MOVING, HOLDING}),
}
RUNNING = (MOVING, PAUSED)  # a plan runs (at speed, slowing, or at rest on its path)

# A goal's planning restarted by setting changes at most this often; at the next change it is
# planned whole in that call (as go_to), so that it ends; not while a newer goal waits (the
# tick taking that one ends it).
MAX_REPLANS = 3
MAX_RECHECK = 1_000_000  # directions sampled at most when a narrower cone checks a plan

# Reason classes of a refused request of the stream itself (the node adds the drive's).
BUSY = 'busy'  # a start while a plan runs
NOT_RUNNING = 'not_running'  # a stop, pause or resume without a running plan
PREFLIGHT = 'preflight'  # the planner or the pre-flight refused the plan

# What an Event reports (Event.kind).
PLAN_STARTED = 'plan_started'  # text: 'started <plan>: <duration> s'
PLAN_REFUSED = 'plan_refused'  # text: why (the planner's, the pre-flight's, or a plan
# that raised while played: the stream holds at the last set-point)
SCALING_FALLBACK = 'scaling_fallback'  # a pause or stop at constant deceleration instead
CLOCK_JUMP = 'clock_jump'  # the tick grid re-anchored on a jump of the node clock
START_WAIT_OVER = 'start_wait_over'  # the start wait ended without all the subscribers


class Event(NamedTuple):
    """Something the node logs or reports: `kind` (the constants above) and a text."""

    kind: str
    text: str


class TransitionError(OrthowristError, RuntimeError):
    """A change of state that TRANSITIONS does not have (a bug of the stream)."""


def _ns(seconds: float) -> int:
    return int(seconds * 1e9)


class SetpointStream:
    """The set-point stream: state, plan, path time, tick grid, goals (see the module doc)."""

    def __init__(self, settings: StreamSettings, period_ns: int, start_ns: int,
                 max_catch_up: int) -> None:
        """Idle, with a tick grid of period_ns [ns] started at start_ns [ns] (node clock)."""
        self.settings = settings
        self._state = IDLE
        self.plan: Optional[ToolTrajectory] = None
        self.path = PathTime()  # the plan's time s [s] and its rate s'
        self.goals = GoalIntake(_ns(settings.goal_interval))
        self.hold_point: Tuple[Vec3, Vec3, Vec3] = (HOME, REST, REST)
        self.last_v: Optional[Vec3] = None  # of the last set-point due
        self.measured_v: Optional[Vec3] = None  # the wrist's measured direction (start point)
        self.emitted = 0  # set-points returned by tick
        self.scaling_fallbacks = 0  # time scalings ruckig could not plan (linear instead)
        self.start_wait_timeouts = 0
        self._wait_since: Optional[int] = None  # [ns] the start wait began
        self._anchor = False  # skip to the last tick due at the next tick (a fresh start)
        self._limits = None  # (wrist parameters, max_joint_acceleration, their MotionLimits)
        self._events: List[Event] = []
        self._max_catch_up = max_catch_up
        self._leaves: Optional[str] = None  # why the running plan leaves a narrower cone
        # The origin of the times the plan's time is advanced to: the clock's nanoseconds as
        # float seconds of an epoch (~1.8e9 s) are 2^-22 s apart, seconds since the start
        # are exact to far below a tick; the set-points do not depend on when the node started.
        self._origin_ns = int(start_ns)
        self.restart_grid(period_ns, start_ns)

    # ---------------------------------------------------------------------------------------
    # State and settings

    @property
    def state(self) -> str:
        """IDLE, MOVING, PAUSED or HOLDING."""
        return self._state

    @property
    def running(self) -> bool:
        """Whether a plan runs (MOVING or PAUSED)."""
        return self._state in RUNNING

    @property
    def planning(self) -> bool:
        """Whether a goal's move is being planned (a step per tick) and not yet started."""
        return self.goals.planning is not None

    @property
    def events(self) -> bool:
        """Whether events wait to be taken (take_events)."""
        return bool(self._events)

    def take_events(self) -> List[Event]:
        """Return the events since the last call, oldest first, and forget them."""
        events, self._events = self._events, []
        return events

    def _enter(self, state: str) -> None:
        # The one place the state changes.
        if state not in TRANSITIONS[self._state]:
            raise TransitionError(f'set-point stream: no transition {self._state} -> {state}')
        self._state = state

    def configure(self, settings: StreamSettings) -> None:
        """Take changed settings: the goal interval and backlog at once, plans from now on.

        A goal being planned keeps the values it began with: replan_goal plans it again. A
        running plan whose rest leaves a narrower cone is stopped on the path at the next tick
        (it was checked against the wider one).
        """
        narrower = settings.max_tilt < self.settings.max_tilt
        self.settings = settings
        self.goals.interval_ns = _ns(settings.goal_interval)
        self.grid.max_backlog_ns = _ns(settings.max_backlog)
        if self.running and (narrower or self._leaves is not None):
            self._leaves = self._rest_leaves_cone()  # a cone widened again before the tick

    def _rest_leaves_cone(self) -> Optional[str]:
        # Why the plan from its present time on leaves the cone in force, or None: its
        # directions sampled at `rate` (and its end) as the pre-flight samples them.
        plan, s = self.plan, self.settings
        begin = min(max(self.path.s, 0.0), plan.duration)
        n = min(max(2, int(math.ceil((plan.duration - begin) * s.rate)) + 1), MAX_RECHECK)
        try:
            check_directions(plan.sample(np.linspace(begin, plan.duration, n))[0], s.max_tilt,
                             name=f'{plan.name} direction')
        except WorkspaceError as exc:
            return f'{exc} (from plan time {begin:.4f} s)'
        except Exception as exc:  # a sampling that raises: the tick's own fallback ends it
            return f'{type(exc).__name__}: {exc}'
        return None

    def restart_grid(self, period_ns: int, start_ns: int) -> None:
        """Start a new tick grid of period_ns [ns] at start_ns [ns] (a timer created then)."""
        self.grid = TickGrid(period_ns, _ns(self.settings.max_backlog), self._max_catch_up)
        self.grid.start(start_ns)

    def current_direction(self) -> Vec3:
        """Where the wrist is: the last set-point, else the measured direction, else HOME."""
        if self.last_v is not None:
            return self.last_v
        if self.measured_v is not None:
            return self.measured_v
        return HOME

    def hold(self, v: Vec3) -> None:
        """Hold at direction v (unit, wrist_base), as after a plan that ended there."""
        self._finish(v)
        self.last_v = v

    # ---------------------------------------------------------------------------------------
    # Ticks

    def tick(self, now_ns: int, subscribers: Optional[Callable[[], int]] = None
             ) -> List[Setpoint]:
        """Return the set-points due at node time now_ns [ns], oldest first.

        The plan at its scaled time (MOVING, PAUSED), or the held direction (HOLDING); none
        while IDLE or during the start wait (subscribers(): how many take the set-points,
        asked only then).
        """
        if self._leaves is not None:
            self._stop_leaving(now_ns)
        if self._holding_start(now_ns, subscribers):
            return []  # the plan's anchor stays set: it starts at the last tick due
        # Nothing is owed when idle, or when a plan just started from idle: the last tick due.
        fresh = self._anchor or self._state == IDLE
        self._anchor = False
        grid = self.grid
        jumps = grid.jumps
        ticks = grid.due(now_ns, fresh)
        if grid.jumps != jumps:
            self._clock_jumped(ticks[0] if ticks else now_ns)
        out = []
        for tick in ticks:
            if self._state == IDLE:
                continue
            if self._state in RUNNING:
                v, vd, vdd = self._advance_or_hold(self._seconds(tick))
            else:
                v, vd, vdd = self.hold_point
            out.append(Setpoint(divmod(tick, 1_000_000_000), v, vd, vdd))
            self.last_v = v
            self.emitted += 1
        return out

    def _seconds(self, ns: int) -> float:
        # Node time ns [ns] as the plan's time line takes it: seconds since the origin.
        return (ns - self._origin_ns) * 1e-9

    def _stop_leaving(self, now_ns: int) -> None:
        # The running plan leaves the cone narrowed under it: stopped on the path (its set-points
        # so far were inside the cone of then), unless it ended or stops already.
        why, self._leaves = self._leaves, None
        if not self.running:
            return
        if self.path.changing != 'stop':
            self.stop(now_ns)
        self._events.append(Event(PLAN_REFUSED, (
            f'{self.plan.name} leaves the workspace narrowed while it ran: {why}; '
            'stopping on the path')))

    def _holding_start(self, now_ns: int, subscribers: Optional[Callable[[], int]]) -> bool:
        # Before the first set-point: wait for start_subscribers subscribers (a recorder
        # discovers topics periodically and would miss the first ticks), bounded.
        if self.emitted or self._state == IDLE or self.start_wait_timeouts:
            return False
        s = self.settings
        need = s.start_subscribers
        if need <= 0:
            return False
        have = subscribers() if subscribers is not None else 0
        if have >= need:
            return False
        if self._wait_since is None:
            self._wait_since = now_ns
        if now_ns - self._wait_since <= s.start_wait * 1e9:
            return True
        self.start_wait_timeouts += 1  # waited once: go on
        self._events.append(Event(START_WAIT_OVER, f'{have} of {need} subscribers after '
                                  f'{s.start_wait} s: starting anyway'))
        return False

    def _clock_jumped(self, tick: int) -> None:
        # The grid re-anchored at tick [ns] (the clock went back, or far on): the plan goes on
        # from its present time, one period later at this tick; the start wait starts over.
        # The origin moves with the grid (seconds since it stay small after a jump to the
        # wall clock); the plan's time line is rebased on it.
        self._origin_ns = tick - self.grid.period_ns
        self.path.rebase(self._seconds(self._origin_ns))
        self._wait_since = None
        jump = self.grid.last_jump_ns * 1e-9
        self._events.append(Event(CLOCK_JUMP, (
            f'the node clock jumped {"back" if jump < 0 else "forward"} by {abs(jump):.3f} s: '
            f'the set-points go on from the present one ({self._state}, plan time '
            f'{self.path.s:.3f} s) on a tick grid re-anchored at {tick * 1e-9:.3f} s')))

    def _advance_or_hold(self, now: float) -> Tuple[Vec3, Vec3, Vec3]:
        # The plan at time now [s]; a plan that raises there (a sampling the pre-flight did
        # not meet) ends: the stream holds at the last set-point (streamed, so inside the
        # cone), reported as a refused plan, instead of raising at every tick for ever.
        try:
            return self._advance(now)
        except Exception as exc:
            v = self.current_direction()
            self._finish(v)
            self._events.append(Event(PLAN_REFUSED, (
                f'{self.plan.name} raised at plan time {self.path.s:.4f} s '
                f'({type(exc).__name__}: {exc}): holding at the last set-point')))
            return self.hold_point

    def _advance(self, now: float) -> Tuple[Vec3, Vec3, Vec3]:
        _, _, sddot, rested = self.path.advance(now)
        if rested is not None:
            self._at_rest(rested)  # may finish the plan, or start the move to a queued goal
        plan, path = self.plan, self.path
        v, vd, vdd = plan.sample_point(min(path.s, plan.duration))
        if path.s >= plan.duration:
            self._finish(v)
            self._plan_queued(v)  # a goal's stop that the plan's end came before
            return v, REST, REST
        # The plan's motion at the scaled time s(t): v' = v_s s', v'' = v_ss s'^2 + v_s s''.
        sdot = path.rate
        return v, (vd[0] * sdot, vd[1] * sdot, vd[2] * sdot), (
            vdd[0] * sdot * sdot + vd[0] * sddot, vdd[1] * sdot * sdot + vd[1] * sddot,
            vdd[2] * sdot * sdot + vd[2] * sddot)

    def _at_rest(self, why: str) -> None:
        if why == 'pause':
            self._enter(PAUSED)
            return
        v = self.plan.sample_point(min(self.path.s, self.plan.duration))[0]
        self._finish(v)
        self._plan_queued(v)

    def _finish(self, v: Vec3) -> None:
        self._enter(HOLDING)
        self.hold_point = (v, REST, REST)
        self.path.cancel()

    # ---------------------------------------------------------------------------------------
    # Requests

    def start(self) -> Optional[Refusal]:
        """Plan, pre-flight and start the configured trajectory (from IDLE or HOLDING).

        From where the wrist is, a jerk-limited move to the trajectory's start first.
        """
        if self.running:
            return Refusal(f'already {self._state}; stop first', BUSY)
        refusal = self._preflight(lambda: self.settings.with_approach(
            self.settings.main_trajectory(), self.current_direction()))
        if refusal is None:
            self.goals.drop()  # the start came after them: it wins
        return refusal

    def go_to(self, v: Vec3) -> Optional[Refusal]:
        """Plan, pre-flight and start a jerk-limited move to tool direction v now."""
        refusal = self._preflight(lambda: self.goal_move(v))
        if refusal is None:
            self.goals.drop()  # as start(): a goal's planning would start over this move
        return refusal

    def play(self, plan: ToolTrajectory) -> None:
        """Start a plan its caller checked (a FollowJointTrajectory goal) at the next tick.

        From any state; goals not yet started are dropped (it came after them).
        """
        self.goals.drop()
        self._start_plan(plan)

    def stop(self, now_ns: int) -> Optional[Refusal]:
        """Stop on the path (jerk-limited time scaling to rest), then hold; drop goals.

        Asked for at node time now_ns [ns]. Refused (NOT_RUNNING) without a running plan.
        """
        self.goals.drop()
        if not self.running:
            return Refusal(f'nothing to stop ({self._state})', NOT_RUNNING)
        self._scale_to(now_ns, 0.0, 'stop')
        return None

    def pause(self, now_ns: int) -> Optional[Refusal]:
        """Slow the path's time to rest (jerk-limited), asked for at now_ns [ns]."""
        return self._change_pace(now_ns, 0.0, 'pause')

    def resume(self, now_ns: int) -> Optional[Refusal]:
        """Bring the path's time back to full speed (jerk-limited), asked for at now_ns [ns]."""
        return self._change_pace(now_ns, 1.0, 'resume')

    def _change_pace(self, now_ns: int, target: float, why: str) -> Optional[Refusal]:
        if not self.running:
            return Refusal(f'nothing to pause ({self._state})', NOT_RUNNING)
        # It came after them: a goal queued behind its stop would wait for a rest that the
        # pause holds or the resume ends.
        self.goals.drop()
        self._scale_to(now_ns, target, why)
        if target > 0.0:
            self._enter(MOVING)
        return None

    def pause_for_drive(self, now_ns: int) -> bool:
        """Drop goals and pause a plan at speed (the drive cannot follow); return if paused.

        A plan already pausing, stopping or stopping for a goal goes on with that.
        """
        self.goals.drop()
        if self._state == MOVING and self.path.changing not in ('pause', 'stop', 'goal'):
            self._scale_to(now_ns, 0.0, 'pause')
            return True
        return False

    def offer_goal(self, v: Vec3) -> None:
        """Keep a checked goal direction v (unit, inside the cone) for a tick to take."""
        self.goals.offer(v)

    def _scale_to(self, now_ns: int, target: float, why: str) -> None:
        s = self.settings
        if self.path.change_rate(self._seconds(now_ns), target, s.pause_acceleration,
                                 s.pause_jerk, why):
            self.scaling_fallbacks += 1
            self._events.append(Event(SCALING_FALLBACK, (
                f'{why}: ruckig could not plan the time scaling from '
                f"s' = {self.path.rate:.6g}; constant deceleration instead")))

    # ---------------------------------------------------------------------------------------
    # Goals

    def plan_pending_goal(self, now_ns: int) -> bool:
        """Take the kept goal if one is due at node time now_ns [ns]; return whether taken.

        IDLE or HOLDING: begin planning the move to it, a step per tick (refused by the
        pre-flight as any plan). Running: stop on the path; the move to the goal is planned at
        rest (a later goal replaces it, counted). At most one goal per goal_interval.
        """
        v = self.goals.take(now_ns)
        if v is None:
            return False
        if self.running:
            self.goals.queue(v)
            self._scale_to(now_ns, 0.0, 'goal')
            return True
        self._begin_goal(v)
        return True

    def plan_step(self) -> bool:
        """Run one step of the goal being planned; return whether one is still in progress.

        The move is built, then pre-flighted a stage of GOAL_CHECK_CHUNK samples a step, then
        started; a refusal is reported as the pre-flight's (PLAN_REFUSED).
        """
        planning = self.goals.planning
        if planning is None:
            return False
        try:
            done = planning.step()
        except Exception as exc:  # ruckig, an end outside the cone, a limit: refused
            self.goals.finish(REFUSED)
            self._refuse_plan(exc)
            return False
        if not done:
            return True
        self.goals.finish(STARTED)
        self._start_plan(planning.plan)
        return False

    def replan_goal(self) -> None:
        """Plan the goal being planned again with the settings in force (they changed).

        Whole at once after MAX_REPLANS restarts (unless a newer goal waits).
        """
        goal = self.goals.planning_goal
        if goal is None:
            return
        self.goals.finish(REPLANNED)  # the same goal again: not a superseded plan
        # A newer goal waiting supersedes this one when a tick takes it (within goal_interval,
        # so the restarts end): started whole now, the wrist would set off towards the old.
        if self.goals.replans <= MAX_REPLANS or self.goals.pending is not None:
            self._begin_goal(goal, replan=True)
        else:  # changes faster than a planning would restart it for ever: whole, now
            self.goals.ended_whole(self._preflight(lambda: self.goal_move(goal)) is None)

    def goal_move(self, v: Vec3) -> ToolTrajectory:
        """Plan the move to v from where the wrist is (its ends checked; its path below 1 kHz)."""
        s = self.settings
        return point_to_point(self.current_direction(), v, s.joint_limits(),
                              s.max_tilt, check_path=s.check_moves())

    def _begin_goal(self, v: Vec3, replan: bool = False) -> None:
        # Plan the move to v a step per tick (plan_step); a goal still being planned yields.
        s = self.settings
        try:
            plan = StepwisePlan(lambda: self.goal_move(v), s.max_tilt, s.rate,
                                self.motion_limits())
        except Exception as exc:  # the limits' model from the parameters
            self.goals.begin(None, replan=replan)
            self._refuse_plan(exc)
            return
        self.goals.begin(plan, v, replan)

    def _plan_queued(self, v: Vec3) -> None:
        # At rest at v, the plan done: begin planning the goal queued behind its stop, if any.
        goal = self.goals.pop_queued()
        if goal is not None:
            self.last_v = v
            self._begin_goal(goal)

    # ---------------------------------------------------------------------------------------
    # Plans and the pre-flight

    def motion_limits(self) -> MotionLimits:
        """Return the pre-flight's limits and model (built again only when their sources change).

        The same wrist parameters object and max_joint_acceleration: the same limits.
        """
        s = self.settings
        wrist, acceleration = s.wrist, s.max_joint_acceleration
        cached = self._limits
        if cached is not None and cached[0] is wrist and cached[1] == acceleration:
            return cached[2]
        limits = MotionLimits(wrist.actuators.max_joint_speed, acceleration,
                              wrist.actuators.max_torque, WristModel.from_parameters(wrist))
        self._limits = (wrist, acceleration, limits)
        return limits

    def _preflight(self, build: Callable[[], ToolTrajectory]) -> Optional[Refusal]:
        # Plan with build(), check the whole plan; on success start it.
        s = self.settings
        try:
            limits = self.motion_limits()
            plan = build()
            plan.check(s.max_tilt, s.rate, limits)
        except Exception as exc:  # planning must never take the node down (ruckig raises)
            return self._refuse_plan(exc)
        self._start_plan(plan)
        return None

    def _refuse_plan(self, exc: Exception) -> Refusal:
        self._events.append(Event(PLAN_REFUSED, str(exc)))
        return Refusal(str(exc), PREFLIGHT)

    def _start_plan(self, plan: ToolTrajectory) -> None:
        # From idle, nothing streams yet: the plan starts at the last tick due when the ticks
        # next run, not on ticks the planning or the start-up delayed (the drives, holding on
        # their own clock meanwhile, are past those).
        self._anchor = self._state == IDLE
        self.plan = plan
        self.path.reset()
        self._enter(MOVING)
        self._events.append(Event(PLAN_STARTED, f'started {plan.name}: {plan.duration:.3f} s'))
