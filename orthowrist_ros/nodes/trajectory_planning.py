"""The planning half of trajectory_node: what is planned, checked before motion and started.

`TrajectoryPlanning` is a base class of TrajectoryNode (trajectory_node.py), which holds the
state it works on (params, state, plan, goals, the path time) and streams the set-points; this
half builds the plans (model/trajectories.py), pre-flights them and starts them, and takes the
tool_direction_goals the node keeps (model/goal_intake.py).

Goals: the tool_direction_goal callback only checks the goal (a few us) and keeps the newest;
a newer goal, a ~/start, a ~/stop or a ~/pause supersedes one not yet planned (counted,
`superseded_goals`). The timer callback, after its set-points are out, takes the kept goal: at
most one per tick and one per `goal_interval` [s], and the latest goal wins. Its move is then
planned a step per tick, after that tick's set-points (model/stepwise_plan.py: the ruckig move,
then a stage of the pre-flight of GOAL_CHECK_CHUNK samples a step), and starts once wholly
checked; the node holds where it is meanwhile, and a newer goal, a start or a stop ends a
planning not yet done (counted, `superseded_plans`); a change of a parameter the move or its
pre-flight is made of (PLAN_NAMES) plans it again, whole at once after MAX_REPLANS restarts
(`goals_started`, `goals_refused` count the ends). A goal that comes while a plan runs
stops it on the path, and the move to the goal is planned from where it rests (or where the
plan ends, if sooner). `go_to` plans at once (a caller's own).

Pre-flight: before any set-point of a plan goes out, the whole plan is sampled at `rate` and
checked against `workspace.max_tilt` and the drives: actuator rates within the max joint speed
(actuators.max_motor_speed_rpm / gear_ratio), accelerations within `max_joint_acceleration`,
inverse-dynamics torques (no load) within actuators.max_torque; a bad plan (or one the planner
cannot make) is refused with an error log naming the limit, sample, time and value, an ERROR
status `trajectory_node: preflight` and a failed service response. A pause or stop whose
jerk-limited time scaling ruckig cannot plan falls back to a constant-deceleration one.
"""

import math
from typing import Tuple

from ..model import trajectories as traj
from ..model.dynamics import WristModel
from ..model.goal_intake import REFUSED, REPLANNED, STARTED
from ..model.stepwise_plan import StepwisePlan
from ..interface import TOOL_DIRECTION_GOAL
from ..runtime.parameters import SHARED_NAMES

Vec = Tuple[float, float, float]
HOME: Vec = (0.0, 0.0, -1.0)

IDLE, MOVING, PAUSED, HOLDING = 'idle', 'moving', 'paused', 'holding'

# What a goal's move and its pre-flight are made of: a change of one while the move is being
# planned plans it again (the plan starts wholly checked with the values in force).
PLAN_NAMES = SHARED_NAMES | {'rate', 'move_velocity', 'move_acceleration', 'move_jerk',
                             'max_joint_acceleration'}
# A goal's planning restarted by plan-parameter changes at most this often; at the next change
# it is planned whole in that callback (as ~/go_to: 1 - 2.5 ms), so that it ends; not while a
# newer goal waits (the tick taking that one ends it).
MAX_REPLANS = 3


class TrajectoryPlanning:
    """Plans, pre-flights and starts trajectory_node's plans and goals (see the module doc)."""

    def _joint_limits(self) -> traj.JointLimits:
        p = self.params
        return traj.JointLimits(p['move_velocity'], p['move_acceleration'], p['move_jerk'])

    def _current_direction(self) -> Vec:
        if self._last_v is not None:
            return self._last_v
        if self._measured_v is not None:
            return self._measured_v
        return HOME

    def _main_trajectory(self) -> traj.ToolTrajectory:
        p = self.params
        ramp = traj.RampLimits(p['ramp_acceleration'], p['ramp_jerk'])
        kind = p['trajectory']
        if kind == 'two':
            return traj.traj_two(p['radius'], p['gamma'], p['speed'], p['revolutions'], ramp)
        if kind == 'one':
            return traj.traj_one(p['radius'], p['speed'], p['form'], ramp,
                                 max_tilt=p['workspace.max_tilt'])
        if kind == 'waypoints':
            flat = p['waypoints']
            if len(flat) % 3 or len(flat) < 6:
                raise ValueError(f'waypoints needs x, y, z triples (at least two), got '
                                 f'{len(flat)} numbers')
            dirs = [tuple(flat[i:i + 3]) for i in range(0, len(flat), 3)]
            return traj.waypoints(dirs, self._joint_limits(), p['workspace.max_tilt'])
        raise ValueError("trajectory is 'none': send a tool_direction_goal instead")

    def _with_approach(self, main: traj.ToolTrajectory) -> traj.ToolTrajectory:
        start = main.sample_point(0.0)[0]
        here = self._current_direction()
        if math.dist(start, here) < 1e-9:
            return main
        # The ends checked here, the whole approach with the plan by the pre-flight.
        move = traj.point_to_point(here, start, self._joint_limits(),
                                   self.params['workspace.max_tilt'],
                                   check_path=self._check_moves())
        return traj.Sequence_([move, main], name=main.name)

    def _check_moves(self) -> bool:
        # Whether point_to_point checks a move's path itself: it samples it at 1 kHz (the
        # default rate of ToolTrajectory.check), the pre-flight at `rate`; below 1 kHz the
        # pre-flight is the coarser, and a move leaving the cone between its samples passed.
        return self.params['rate'] < 1000.0

    def _motion_limits(self) -> traj.MotionLimits:
        # The pre-flight's limits and model, built again only when a parameter they come
        # from changed (params.wrist() hands out the same object until then).
        wrist, acceleration = self.params.wrist(), self.params['max_joint_acceleration']
        cached = self._limits
        if cached is not None and cached[0] is wrist and cached[1] == acceleration:
            return cached[2]
        limits = traj.MotionLimits(wrist.actuators.max_joint_speed, acceleration,
                                   wrist.actuators.max_torque, WristModel.from_parameters(wrist))
        self._limits = (wrist, acceleration, limits)
        return limits

    def _preflight(self, build) -> Tuple[bool, str]:
        """Plan with build(), check the whole plan; on success start it."""
        max_tilt = self.params['workspace.max_tilt']
        try:
            limits = self._motion_limits()
            plan = build()
            plan.check(max_tilt, self.params['rate'], limits)
        except Exception as exc:  # planning must never take the node down (ruckig raises)
            return self._refuse_plan(exc)
        return self._start_plan(plan)

    def _refuse_plan(self, exc: Exception) -> Tuple[bool, str]:
        self.preflight_error = str(exc)
        # Throttled: each tool_direction_goal of a flood may be refused here.
        self.log_throttle.error('preflight', f'pre-flight refused the trajectory: {exc}')
        # A goal is refused in a tick (plan_step): its report in the chain's slack, never
        # raising into the planning's own fallback.
        self.diagnostics.publish_soon()
        return False, str(exc)

    def _start_plan(self, plan: traj.ToolTrajectory) -> Tuple[bool, str]:
        self.preflight_error = None
        # From idle, nothing streams yet: the plan starts at the last tick due when the timer
        # next runs, not on ticks the planning or the start-up delayed (the drives, holding on
        # their own clock meanwhile, are past those).
        self._anchor = self.state == IDLE
        self.plan = plan
        self._path.reset()
        self.state = MOVING
        self.log.info(f'started {plan.name}: {plan.duration:.3f} s')
        return True, f'started {plan.name} ({plan.duration:.3f} s)'

    def start(self) -> Tuple[bool, str]:
        """Plan and start the configured trajectory (from idle or holding).

        Refused while the drive cannot follow (drive_state: inactive, safe stop latched, ...)
        and under sim time before the first /clock (request_refusal).
        """
        refusal = self.request_refusal()
        if refusal is not None:
            return False, self._refuse_request('start', refusal)
        if self.state in (MOVING, PAUSED):
            return False, f'already {self.state}; stop first'
        ok, message = self._preflight(lambda: self._with_approach(self._main_trajectory()))
        if ok:
            self.goals.drop()  # the start came after them: it wins
        return ok, message

    def _goal_move(self, v: Vec) -> traj.ToolTrajectory:
        # The move to a goal from where the wrist is: its ends checked here, the whole move by
        # the pre-flight (at the node's rate, against the limits; below 1 kHz here too).
        return traj.point_to_point(self._current_direction(), v, self._joint_limits(),
                                   self.params['workspace.max_tilt'],
                                   check_path=self._check_moves())

    def go_to(self, v: Vec) -> Tuple[bool, str]:
        """Plan and start a jerk-limited move to tool direction v (unit, wrist_base), now.

        Refused, as a goal, while the drive cannot follow.
        """
        refusal = self.request_refusal()
        if refusal is not None:
            return False, self._refuse_request('go_to', refusal)
        ok, message = self._preflight(lambda: self._goal_move(v))
        if ok:
            self.goals.drop()  # as start(): a goal's planning would start over this move
        return ok, message

    def _begin_goal(self, v: Vec, replan: bool = False) -> None:
        # Plan the move to v a step per tick (plan_step); a goal still being planned yields.
        try:
            plan = StepwisePlan(lambda: self._goal_move(v), self.params['workspace.max_tilt'],
                                self.params['rate'], self._motion_limits())
        except Exception as exc:  # the limits' model from the parameters
            self.goals.begin(None, replan=replan)
            self._refuse_plan(exc)
            return
        self.goals.begin(plan, v, replan)

    @property
    def planning(self) -> bool:
        """Whether a goal's move is being planned (a step per tick) and not yet started."""
        return self.goals.planning is not None

    def plan_step(self) -> bool:
        """Run one step of the goal being planned; return whether one is still in progress.

        The timer runs it once per callback, after the set-points are out (stepwise_plan.py):
        the move is built, then pre-flighted a stage of GOAL_CHECK_CHUNK samples a step, then
        started;
        a refusal is reported as the pre-flight's.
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

    def _scale_to(self, target: float, why: str) -> None:
        p = self.params
        if self._path.change_rate(self.clock_seconds(), target, p.pause_acceleration,
                                  p.pause_jerk, why):
            self.scaling_fallbacks += 1
            self.log.warning(f'{why}: ruckig could not plan the time scaling from '
                             f"s' = {self._path.rate:.6g}; constant deceleration instead")

    def plan_pending_goal(self, now_ns: int) -> bool:
        """Take the kept goal if one is due at node time now_ns [ns]; return whether taken.

        Idle or holding: begin planning the move to it, a step per tick (refused by the
        pre-flight as any plan). Moving or paused: stop on the path; the move to the goal is
        planned at rest (a later goal replaces it, counted). At most one goal per
        goal_interval (model/goal_intake.py).
        """
        v = self.goals.take(now_ns)
        if v is None:
            return False
        if self.state in (MOVING, PAUSED):
            self.goals.queue(v)
            self._scale_to(0.0, 'goal')
            return True
        self._begin_goal(v)
        return True

    def _refuse_goal(self, reason: str) -> None:
        kind = getattr(reason, 'kind', 'invalid')
        self.rejected_goals[kind] = self.rejected_goals.get(kind, 0) + 1
        self.preflight_error = f'tool_direction_goal refused: {reason}'
        self.log_throttle.error(TOOL_DIRECTION_GOAL, self.preflight_error)

    def _plan_queued(self, v: Vec) -> None:
        # At rest at v, the plan done: begin planning the goal queued behind its stop, if any.
        goal = self.goals.pop_queued()
        if goal is not None:
            self._last_v = v
            self._begin_goal(goal)

    def _replan_goal(self, names) -> None:
        # A goal being planned, a parameter its move or pre-flight is made of changed: plan it
        # again with the values in force, whole at once after MAX_REPLANS restarts.
        goal = self.goals.planning_goal
        if goal is None or PLAN_NAMES.isdisjoint(names):
            return
        self.goals.finish(REPLANNED)  # the same goal again: not a superseded plan
        # A newer goal waiting supersedes this one when a tick takes it (within goal_interval,
        # so the restarts end): started whole now, the wrist would set off towards the old.
        if self.goals.replans <= MAX_REPLANS or self.goals.pending is not None:
            self._begin_goal(goal, replan=True)
        else:  # changes faster than a planning would restart it for ever: whole, now
            self.goals.ended_whole(self._preflight(lambda: self._goal_move(goal))[0])
