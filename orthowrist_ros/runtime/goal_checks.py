"""How trajectory_node's FollowJointTrajectory goals are checked (follow_joint_trajectory.py).

From the node's parameters and its state, handed in: why no trajectory can start now (the
drive, the clock, joint_states too old), a goal's trajectory from the set-point streamed (its
time 0) with the start it is checked against (the wrist measured, that set-point), the limits
of model/joint_trajectory.py's check from the parameters in force, the default tolerances;
and a tick of a long goal's check, a stage of model/stepwise_plan.py's a tick (`stage`).
"""

from typing import Optional, Tuple

from ..model import joint_trajectory as jt
from ..model import kinematics as kin
from ..model import trajectory_tolerances as tt
from ..model.dynamics import WristModel
from .followed_goal import FollowedGoal

Vec = Tuple[float, float, float]
Pair = Tuple[float, float]
# What a tick of a staged check says next (GoalChecks.stage).
WAIT, START, CANCEL, REFUSE = 'wait', 'start', 'cancel', 'refuse'


class GoalChecks:
    """The checks' inputs on one node's parameters (SPECS and the wrist's, `rate`)."""

    def __init__(self, params) -> None:
        """Read `params` at each call (the values in force); cache the wrist model they make."""
        self.params = params
        self._model = None  # (wrist parameters, WristModel)

    def state_refusal(self, why: Optional[object], measured: Optional[tuple], now_ns: int
                      ) -> Optional[jt.GoalRefusal]:
        """INVALID_GOAL when no trajectory can start now, or None.

        why: the stream's reason (the drive, the clock) or None; measured: the newest
        joint_states (node clock at receipt [ns], ...) or None; now_ns [ns]: the node clock.
        """
        if why is not None:
            return jt.GoalRefusal(jt.INVALID_GOAL, str(why))
        timeout = self.params['state_timeout']
        if measured is None or now_ns - measured[0] > timeout * 1e9:
            return jt.GoalRefusal(jt.INVALID_GOAL, (
                f'no joint_states for state_timeout ({timeout:g} s): where the wrist is is not '
                'known'))
        return None

    def trajectory(self, run: FollowedGoal, setpoint: Tuple[Vec, Vec, Vec], measured_q: Pair,
                   now_ns: int) -> jt.JointTrajectory:
        """Make the run's trajectory from `setpoint` (v, vd, vdd of the set-point streamed now).

        Keeps on the run the set-point it starts from and the start it is checked against:
        the wrist measured (measured_q [rad]) and that set-point's actuators.
        """
        run.setpoint = setpoint
        q, qd, qdd = kin.ik_point(*setpoint)
        before = jt.ActuatorState(q[:2], qd[:2], qdd[:2])
        run.where = [('measured', measured_q), ('streamed', before.q)]
        return jt.JointTrajectory(run.points, before, self.offset(run.stamp, now_ns))

    @staticmethod
    def offset(stamp: float, now_ns: int) -> float:
        """Give where time_from_start 0 of a trajectory stamped `stamp` [s] lies after now [s].

        0 for a trajectory stamped 0 (it starts now).
        """
        return stamp - now_ns * 1e-9 if stamp != 0.0 else 0.0

    def limits(self, where) -> dict:
        """Give JointTrajectory.check's keywords from the parameters in force, with `where`."""
        p = self.params
        wrist = p.wrist()
        return dict(max_tilt=p['workspace.max_tilt'], rate=p['rate'],
                    max_rate=wrist.actuators.max_joint_speed,
                    max_acceleration=p['max_joint_acceleration'],
                    max_torque=wrist.actuators.max_torque, model=self._wrist_model(wrist),
                    where=where, start_tolerance=p['start_tolerance'])

    def _wrist_model(self, wrist) -> WristModel:
        cached = self._model
        if cached is None or cached[0] is not wrist:
            cached = self._model = (wrist, WristModel.from_parameters(wrist))
        return cached[1]

    def default_tolerances(self) -> tt.Tolerances:
        """Give the tolerances of a goal that names none: the constraints.* parameters."""
        p = self.params
        return tt.default_tolerances(
            tuple(p[f'constraints.{a}.trajectory'] for a in jt.ACTUATORS),
            tuple(p[f'constraints.{a}.goal'] for a in jt.ACTUATORS),
            p['constraints.stopped_velocity_tolerance'], p['constraints.goal_time'])

    def stage(self, run: FollowedGoal, now_ns: int, moving: bool, why: Optional[object],
              measured: Optional[tuple], setpoint: Tuple[Vec, Vec, Vec], streaming: bool
              ) -> Tuple[str, Optional[jt.GoalRefusal]]:
        """Run one tick of `run`'s check, a stage of run.check; give (what next, refusal or None).

        The check begins once the set-points rest (moving: they do not yet), within
        stop_timeout of the goal; run.stopping set (a cancel): CANCEL, nothing of it moved.
        After the last stage: START if the check passed, the set-points (streaming: some
        went out) are still `setpoint`, those it was checked from, and nothing refuses a start
        (why, measured: as state_refusal); else REFUSE. WAIT otherwise.
        """
        if run.stopping is not None:
            return CANCEL, None
        check = run.check
        if check.plan is None:
            if moving:
                timeout = self.params['stop_timeout']
                if now_ns - run.started_ns <= timeout * 1e9:
                    return WAIT, None
                return REFUSE, jt.GoalRefusal(jt.INVALID_GOAL, (
                    f'the set-points did not come to rest within stop_timeout ({timeout:g} s) '
                    'for the trajectory\'s check'))
            refusal = self.state_refusal(why, measured, now_ns)
            if refusal is not None:
                return REFUSE, refusal
        if not check.step():
            return WAIT, None
        refusal = check.result
        if refusal is None and streaming and setpoint != run.setpoint:
            refusal = jt.GoalRefusal(jt.INVALID_GOAL, (
                'the set-points moved while the trajectory was checked (~/start, a '
                'tool_direction_goal): it was checked from where they were'))
        refusal = refusal or self.state_refusal(why, measured, now_ns)
        return (START, None) if refusal is None else (REFUSE, refusal)
