"""One trajectory followed by trajectory_node's FollowJointTrajectory, and its comparisons.

`FollowedGoal` is a goal (or a ~/joint_trajectory message) being played: its plan, tolerances,
goal handle and end, and where the plan's time 0 lies on the stamps. `compare` sets a
measured state against the desired state at its stamp (that of the set-point it follows) and
returns the verdict (model/trajectory_tolerances.py: PATH_TOLERANCE_VIOLATED, SUCCESSFUL,
GOAL_TOLERANCE_VIOLATED, or go on); follow_joint_trajectory.py ends the goal on it.
"""

from typing import Optional, Sequence, Tuple

from rclpy.task import Future

from ..model import joint_trajectory as jt
from ..model import trajectory_tolerances as tt

Pair = Tuple[float, float]

# [ns] the plan's origin on the stamps may move before the measurements are compared on the
# new one: at full rate it stays put (the plan's time is the ticks'); a clock jump moves it by
# the jump.
REBASE_NS = 1_000_000


class FollowedGoal:
    """One trajectory being followed: its plan, tolerances, goal handle and end.

    Before it plays (plan None) it may be checked a stage per tick: `check` (a StepwisePlan),
    its points and header stamp [s], and the set-point motion and the start places (name, q)
    it was checked from.
    """

    def __init__(self, plan: Optional[jt.JointTrajectoryPlan], tolerances: tt.Tolerances,
                 goal_handle, started_ns: int) -> None:
        self.plan = plan
        self.tolerances = tolerances
        self.goal_handle = goal_handle  # None: from ~/joint_trajectory
        self.started_ns = started_ns
        self.future = Future()
        self.checked = False  # the first comparison done (the path tolerance at it, as JTC)
        self.end_ns: Optional[int] = None  # node clock when the last point was played
        self.stopping: Optional[int] = None  # node clock a cancel's stop began
        self.done = False
        self.last = None  # (desired q, qd, actual q, qd) of the last comparison
        self.origin_ns: Optional[int] = None  # stamp of the plan's time 0 [ns]
        # After the stamps' time line moved under the plan (a clock jump): the plan time [s]
        # the new line was taken at; measurements stamped before it are not compared.
        self.rebased: Optional[float] = None
        self.held_ns: Optional[int] = None  # node clock it was first seen held at its end
        self.check = None  # the StepwisePlan checking it, while checked a stage per tick
        self.points: Sequence[jt.TrajectoryPoint] = ()
        self.stamp = 0.0  # the trajectory's header stamp [s] (0: start now)
        self.setpoint = None  # the set-point motion (v, vd, vdd) its trajectory starts from
        self.where: Sequence[Tuple[str, Pair]] = ()  # the start it was checked against

    def compare(self, q: Pair, qd: Pair, stamp_ns: int, now: int, last_ns: Optional[int],
                settle_timeout: float) -> Optional[tt.Verdict]:
        """Compare the measured actuators with the desired state at their stamp.

        q [rad], qd [rad/s]: the measured actuators, stamped stamp_ns [ns]; now [ns]: the node
        clock; last_ns: the stamp of the last set-point [ns] or None; settle_timeout [s].
        Returns the verdict, or None when the measurement is not on the plan's time line.
        """
        plan = self.plan
        played = plan.last_time
        if played is None or last_ns is None:
            if self.origin_ns is None:
                return None
        else:
            # The stamp of the plan's time 0: played at full rate, the last set-point's stamp
            # less the plan's time at it; the same for the whole run unless a clock jump
            # re-anchored the tick grid (the plan going on from its time on new stamps).
            origin = last_ns - int(round(played * 1e9))
            if self.origin_ns is None:
                self.origin_ns = origin
            elif played < plan.duration and abs(origin - self.origin_ns) > REBASE_NS:
                self.origin_ns, self.rebased = origin, played
        # The desired state at the measurement's stamp (that of the set-point it follows).
        t = (stamp_ns - self.origin_ns) * 1e-9
        if t < 0.0:
            return None  # measured before the plan's first set-point
        if self.rebased is not None and (t < self.rebased or stamp_ns > last_ns):
            return None  # stamped on the line before the jump (in flight), not on this one
        desired_q, desired_qd, _ = plan.trajectory.sample_point(t)
        past_end = None
        if t >= plan.duration:
            if self.end_ns is None:
                self.end_ns = now
            past_end = (now - self.end_ns) * 1e-9
        self.last = (desired_q, desired_qd, q, qd)
        verdict = tt.tolerance_verdict(desired_q, desired_qd, q, qd, past_end, self.tolerances,
                                       settle_timeout, first_sample=not self.checked)
        self.checked = True
        return verdict
