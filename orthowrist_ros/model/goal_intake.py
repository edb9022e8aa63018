"""The tool_direction_goals trajectory_node has received and not yet started, and their counts.

A goal passes through at most three places: `pending` (received, the newest wins), then taken
by a tick at most once per `interval_ns` of node time, then either `queued` behind the stop of
a running plan or `planning` (its move built and pre-flighted a step per tick,
stepwise_plan.py), and the plan starts. What a newer goal, a ~/start, ~/stop or ~/pause replaces
before it started is counted: `superseded_goals` (dropped pending or queued, never planned),
`superseded_plans` (dropped while being planned). `goals_taken` counts the goals the ticks
took, `goals_started` those whose plan started and `goals_refused` those whose planning
refused them (the pre-flight, ruckig, the limits). Plain Python, no ROS; time is passed in [ns].
"""

from typing import Optional, Tuple

from .stepwise_plan import StepwisePlan

Vec = Tuple[float, float, float]
# How a planning ended (GoalIntake.finish): its plan started, it was refused, or it is planned
# again with changed parameters (not an end of the goal: counted nowhere).
STARTED, REFUSED, REPLANNED = 'started', 'refused', 'replanned'


class GoalIntake:
    """Pending, queued and planning goals of one node; see the module doc for the flow."""

    def __init__(self, interval_ns: int) -> None:
        """Take at most one goal per interval_ns [ns] of node time (>= 0)."""
        self.interval_ns = int(interval_ns)
        self.pending: Optional[Vec] = None
        self.queued: Optional[Vec] = None
        self.planning: Optional[StepwisePlan] = None
        self.planning_goal: Optional[Vec] = None  # the goal `planning` moves to
        self._next_ns: Optional[int] = None  # node time the next goal may be taken [ns]
        self.goals_taken = 0
        self.superseded_goals = 0
        self.superseded_plans = 0
        self.goals_started = 0
        self.goals_refused = 0
        self.replans = 0  # restarts of the planning in progress (REPLANNED ends)

    def offer(self, v: Vec) -> None:
        """Keep a checked goal for a tick to take; it replaces one not yet taken."""
        if self.pending is not None:
            self.superseded_goals += 1
        self.pending = v

    def take(self, now_ns: int) -> Optional[Vec]:
        """Return the pending goal if one may be taken at node time now_ns [ns], else None."""
        v = self.pending
        if v is None:
            return None
        # A clock jumping back (sim time restarted) must not hold goals for the jump's length.
        due = self._next_ns
        if due is not None and now_ns < due and due - now_ns <= self.interval_ns:
            return None
        self.pending = None
        self._next_ns = now_ns + self.interval_ns
        self.goals_taken += 1
        return v

    def queue(self, v: Vec) -> None:
        """Hold a taken goal until the running plan rests; it replaces a queued one."""
        if self.queued is not None:
            self.superseded_goals += 1
        self.queued = v

    def pop_queued(self) -> Optional[Vec]:
        """Return and forget the queued goal (None without one)."""
        v, self.queued = self.queued, None
        return v

    def begin(self, plan: Optional[StepwisePlan], goal: Optional[Vec] = None,
              replan: bool = False) -> None:
        """Plan a taken goal stepwise (None: its planning could not begin, a refusal).

        It ends a planning in progress (a superseded plan). replan: the same goal again after
        a REPLANNED end (its `replans` kept; a new goal starts them at 0).
        """
        if self.planning is not None:
            self.superseded_plans += 1
        if not replan:
            self.replans = 0
        if plan is None:
            self._count(REFUSED)
        self.planning = plan
        self.planning_goal = goal if plan is not None else None

    def finish(self, result: str) -> Optional[StepwisePlan]:
        """Return and forget the plan in progress, which ended as `result`.

        result: STARTED or REFUSED (counted), REPLANNED (a restart: `replans` + 1; any other
        value counts nothing). Without a planning nothing is counted.
        """
        plan, self.planning = self.planning, None
        self.planning_goal = None
        if plan is not None:
            if result == REPLANNED:
                self.replans += 1
            else:
                self._count(result)
        return plan

    def ended_whole(self, started: bool) -> None:
        """Count a goal planned whole at once after its planning ended (REPLANNED)."""
        self._count(STARTED if started else REFUSED)

    def _count(self, result: str) -> None:
        if result == STARTED:
            self.goals_started += 1
        elif result == REFUSED:
            self.goals_refused += 1

    def drop(self) -> None:
        """Forget every goal not yet started (a ~/start, ~/stop, ~/pause came after them)."""
        for goal in (self.pending, self.queued):
            if goal is not None:
                self.superseded_goals += 1
        self.pending = self.queued = None
        if self.planning is not None:
            self.superseded_plans += 1
            self.planning = self.planning_goal = None
