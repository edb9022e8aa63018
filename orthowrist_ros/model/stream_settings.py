"""What trajectory_node's set-point stream is made of, and the plans that makes (no ROS).

`StreamSettings` holds trajectory_node's parameters as the stream (setpoint_stream.py) takes
them, and plans from them: the configured trajectory (Traj I, Traj II, waypoints, the
excitation), the approach to its start from where the wrist is, and the limits of a
point-to-point move. The pre-flight, the goals and the ticks are the stream's.
"""

import math
from dataclasses import dataclass
from typing import Mapping, Tuple

from .excitation import ExcitationTrajectory
from .limits import JointLimits, RampLimits
from .moves import point_to_point, Sequence_, waypoints
from .parameters import WristParameters
from .path_laws import traj_one, traj_two
from .tool_trajectory import ToolTrajectory
from ..interface import Vec3


@dataclass(frozen=True)
class StreamSettings:
    """What the stream's plans, checks and ticks are made of (trajectory_node's parameters).

    trajectory: 'two', 'one', 'waypoints', 'excitation' or 'none'; radius [m], gamma [rad],
    speed [m/s], revolutions, form: Traj I / II; waypoints: flat x, y, z triples (wrist_base);
    ramp_* [m/s^2, m/s^3]: path speed ramps; move_* [rad/s, rad/s^2, rad/s^3]: point-to-point
    limits; pause_* [1/s^2, 1/s^3]: the time scaling of a pause or stop; max_backlog [s];
    goal_interval [s]; max_joint_acceleration [rad/s^2]; start_subscribers, start_wait [s]: the
    start wait; rate [Hz]: the pre-flight's sampling; wrist: the wrist's parameters (the
    workspace cone max_tilt [rad], the pre-flight's drives and dynamics). The values and their
    ranges are trajectory_node's parameters (declared there, once).
    """

    wrist: WristParameters
    trajectory: str
    radius: float
    gamma: float
    speed: float
    revolutions: float
    form: str
    waypoints: Tuple[float, ...]
    ramp_acceleration: float
    ramp_jerk: float
    move_velocity: float
    move_acceleration: float
    move_jerk: float
    pause_acceleration: float
    pause_jerk: float
    max_backlog: float
    goal_interval: float
    max_joint_acceleration: float
    start_subscribers: int
    start_wait: float
    rate: float

    @property
    def max_tilt(self) -> float:
        """The workspace cone's half-angle [rad] (the wrist's workspace.max_tilt)."""
        return self.wrist.max_tilt

    @classmethod
    def from_values(cls, values: Mapping[str, object],
                    wrist: WristParameters) -> 'StreamSettings':
        """Take each field from parameter values of its name (KeyError naming a missing one)."""
        kwargs = {name: values[name] for name in cls.__dataclass_fields__ if name != 'wrist'}
        kwargs['waypoints'] = tuple(kwargs['waypoints'])
        return cls(wrist=wrist, **kwargs)

    def joint_limits(self) -> JointLimits:
        """Return the limits of a point-to-point move (move_velocity, _acceleration, _jerk)."""
        return JointLimits(self.move_velocity, self.move_acceleration, self.move_jerk)

    def main_trajectory(self) -> ToolTrajectory:
        """Plan the configured trajectory (ValueError for 'none' and for bad waypoints)."""
        ramp = RampLimits(self.ramp_acceleration, self.ramp_jerk)
        kind = self.trajectory
        if kind == 'two':
            return traj_two(self.radius, self.gamma, self.speed, self.revolutions, ramp)
        if kind == 'one':
            return traj_one(self.radius, self.speed, self.form, ramp, max_tilt=self.max_tilt)
        if kind == 'excitation':  # for identification (model/excitation.py)
            return ExcitationTrajectory()
        if kind == 'waypoints':
            flat = self.waypoints
            if len(flat) % 3 or len(flat) < 6:
                raise ValueError(f'waypoints needs x, y, z triples (at least two), got '
                                 f'{len(flat)} numbers')
            dirs = [tuple(flat[i:i + 3]) for i in range(0, len(flat), 3)]
            return waypoints(dirs, self.joint_limits(), self.max_tilt)
        raise ValueError("trajectory is 'none': send a tool_direction_goal instead")

    def with_approach(self, main: ToolTrajectory, here: Vec3) -> ToolTrajectory:
        """Return main, after a jerk-limited move to its start from here (unit, wrist_base)."""
        start = main.sample_point(0.0)[0]
        if math.dist(start, here) < 1e-9:
            return main
        # The ends checked here, the whole approach with the plan by the pre-flight.
        move = point_to_point(here, start, self.joint_limits(), self.max_tilt,
                              check_path=self.check_moves())
        return Sequence_([move, main], name=main.name)

    def check_moves(self) -> bool:
        """Whether point_to_point checks a move's path itself (below a 1 kHz pre-flight)."""
        # It samples it at 1 kHz (the default rate of ToolTrajectory.check), the pre-flight at
        # `rate`; below 1 kHz the pre-flight is the coarser, and a move leaving the cone
        # between its samples passed.
        return self.rate < 1000.0
