"""trajectory_msgs' values as the model's joint trajectories take them, and back.

What the FollowJointTrajectory action (follow_joint_trajectory.py) reads from a goal or a
~/joint_trajectory message (a Duration in seconds, the points as model/joint_trajectory.py's
TrajectoryPoint, the tolerances as trajectory_tolerances.JointTolerance) and the
JointTrajectoryPoints it fills for the feedback and ~/controller_state.
"""

import math
from typing import List, Sequence

from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from ..model import joint_trajectory as jt
from ..model import trajectory_tolerances as tt


def seconds(duration) -> float:
    """Return a builtin_interfaces Duration or Time in seconds [s]."""
    return duration.sec + duration.nanosec * 1e-9


def trajectory_points(msg: JointTrajectoryMsg) -> List[jt.TrajectoryPoint]:
    """Return the points of a JointTrajectory as given (joint_trajectory.py checks them)."""
    return [jt.TrajectoryPoint(seconds(p.time_from_start), tuple(p.positions),
                               tuple(p.velocities), tuple(p.accelerations), tuple(p.effort))
            for p in msg.points]


def joint_tolerances(items) -> Sequence[tt.JointTolerance]:
    """Return each control_msgs JointTolerance as (name, position, velocity, acceleration)."""
    return [(t.name, t.position, t.velocity, t.acceleration) for t in items]


def fill_point(p: JointTrajectoryPoint, q, qd, qdd=None) -> None:
    """Set a point's positions [rad], velocities [rad/s] and accelerations [rad/s^2]."""
    # In place: controller_state's message is reused.
    p.positions = [float(x) for x in q]
    p.velocities = [float(x) for x in qd]
    if qdd is not None:
        p.accelerations = [float(x) for x in qdd]


def new_point(q, qd, qdd=None, t: float = 0.0) -> JointTrajectoryPoint:
    """Return a new point of those values at time_from_start t [s]."""
    p = JointTrajectoryPoint()
    fill_point(p, q, qd, qdd)
    sec = math.floor(t)
    p.time_from_start.sec, p.time_from_start.nanosec = int(sec), int((t - sec) * 1e9)
    return p
