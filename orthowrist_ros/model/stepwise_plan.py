"""A plan made and pre-flighted a step at a time, so that no single call carries it whole.

Planning a tool_direction_goal (a ruckig move, then the pre-flight of every sample at the
node's rate: directions, actuator rates, accelerations and inverse-dynamics torques) costs
more than a period of the 1 kHz chain (tools/profile_goals.py); in its tick that made late
cycles per goal. trajectory_node runs one step per tick instead, after the tick's set-points
are out: the first builds the plan, each next runs a stage of its pre-flight on `chunk` samples
(ToolTrajectory.check_steps), and the plan starts once the last stage passed. Nothing streams
differently meanwhile (the node holds where it is). A FollowJointTrajectory goal is checked
the same way (`StepwisePlan.checked_by`: its JointTrajectory built, then check_steps a stage
a step, the refusal kept as `result`). Plain Python, no ROS; the caller decides what a step
costs by `chunk`.
"""

from typing import Any, Callable, Generator, Iterator, Optional

from .limits import MotionLimits
from .tool_trajectory import ToolTrajectory
from ..errors import InputError

# Samples per chunk of a goal's pre-flight. Each chunk takes three steps (the sampling, the IK
# and rate limits, the inverse dynamics); each batch function has a fixed numpy cost, so a
# smaller chunk costs more in all. 128: most steps fit the slack after a cycle at 1 kHz
# (tools/profile_goals.py measures the steps, docs/performance.md has the figures).
GOAL_CHECK_CHUNK = 128


class StepwisePlan:
    """build() then the pre-flight of its plan, one stage of a chunk of samples per step().

    build: makes the plan (it may raise: ruckig, an end outside the workspace); max_tilt
    [rad], rate [Hz] and limits: as ToolTrajectory.check. `plan` is the built plan (None
    before the first step), `steps` the steps run, `stage` the last stage done ('built',
    then check_steps' stage names), `result` what the check returned once done (None for a
    ToolTrajectory's, which raises a refusal instead).
    """

    def __init__(self, build: Callable[[], ToolTrajectory], max_tilt: float, rate: float,
                 limits: Optional[MotionLimits], chunk: int = GOAL_CHECK_CHUNK) -> None:
        """Hold what to build and check; nothing runs before the first step."""
        if not (isinstance(chunk, int) and chunk >= 1):
            raise InputError(f'stepwise plan chunk must be a positive number of samples, '
                             f'got {chunk!r}')
        self._begin(build, lambda plan: plan.check_steps(max_tilt, rate, limits, chunk))

    @classmethod
    def checked_by(cls, build: Callable[[], Any],
                   check_steps: Callable[[Any], Generator[str, None, Any]]) -> 'StepwisePlan':
        """Build with build(), then check by the stages of check_steps(plan), one a step.

        check_steps(plan): a generator yielding a stage name between its stages; what it
        returns is kept as `result` (e.g. JointTrajectory.check_steps' refusal or None).
        """
        stepwise = cls.__new__(cls)
        stepwise._begin(build, check_steps)
        return stepwise

    def _begin(self, build, check_steps) -> None:
        self._build = build
        self._check_steps = check_steps
        self.plan = None
        self._steps: Optional[Iterator[str]] = None
        self.steps = 0
        self.stage = ''
        self.result = None

    def step(self) -> bool:
        """Run the next step; return True once the plan is built and wholly checked.

        Raises what the planner or the pre-flight raises: the plan is then refused, and a
        further step raises RuntimeError.
        """
        if self._build is None:
            raise RuntimeError('stepwise plan already refused or done')
        self.steps += 1
        try:
            if self.plan is None:
                self.plan = self._build()
                self._steps = self._check_steps(self.plan)
                self.stage = 'built'
                return False
            try:
                self.stage = next(self._steps)
                return False
            except StopIteration as end:
                self.result = end.value
        except BaseException:
            self._build = None
            raise
        self._build = None
        return True
