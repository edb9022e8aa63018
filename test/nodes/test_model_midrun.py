"""A model change while trajectory_node plays a plan: the running chain stays in the cone.

trajectory_node and ik_node on a private context; a plan to a direction inside the 75 deg
cone runs when ik_node's workspace.max_tilt is narrowed below it: trajectory_node follows the
change (runtime/model_sync.py), checks the rest of the plan against the narrower cone and
stops it on the path, so no set-point it sends lies outside that cone.
"""

import math

import pytest
from rclpy.parameter import Parameter

from orthowrist_ros.model.setpoint_stream import HOLDING, MOVING
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode
from orthowrist_ros.runtime.spin import make_executor

pytestmark = pytest.mark.ros
NARROW = 0.6  # [rad]: the cone set on ik_node while the plan runs


def _tilt(v) -> float:
    return math.acos(max(-1.0, min(1.0, -v[2])))


def test_a_cone_narrowed_on_a_peer_during_a_plan_stops_it_inside_the_narrow_cone(
        ros_context, spin):
    trajectory, ik = TrajectoryNode(context=ros_context), IkNode(context=ros_context)
    executor = make_executor(ros_context)
    for node in (trajectory, ik):
        executor.add_node(node)
    sent = []
    trajectory.downstream = lambda setpoint, data, now: sent.append(setpoint.v)
    try:
        assert spin(executor, lambda: len(ik.model_sync.peers) == 1, 10.0)
        target = (math.sin(1.0), 0.0, -math.cos(1.0))  # 57 deg: inside 75, outside NARROW
        ok, message = trajectory.go_to(target)
        assert ok, message
        assert spin(executor, lambda: len(sent) >= 20, 10.0)
        assert trajectory.state == MOVING and max(_tilt(v) for v in sent) < 0.1
        assert ik.set_parameters([Parameter('workspace.max_tilt', value=NARROW)])[0].successful
        assert spin(executor, lambda: trajectory.params.workspace.max_tilt == NARROW, 10.0)
        assert spin(executor, lambda: trajectory.state == HOLDING, 20.0)
        assert max(_tilt(v) for v in sent) < NARROW
        assert 'narrowed while it ran' in (trajectory.preflight_error or '')
    finally:
        for node in (trajectory, ik):
            node.destroy_node()
