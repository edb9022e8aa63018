"""The whole process stalls (no callback runs, as when the VM or the scheduler takes the core):
the set-points a stall delays still go out, oldest first, with no gap in their stamps, the
simulated drives (which run on those stamps) track through it and take no controlled stop;
a stall beyond `max_backlog` skips ticks, counts them, and the drives stop and rejoin."""

import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory

from orthowrist_ros.bringup.wrist_bringup import Suite
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.drive_modes import FOLLOWING
from orthowrist_ros.model.setpoint_stream import MOVING

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _stalled_run(ros_context, spin, stall: float, max_backlog: float):
    overrides = {
        'trajectory_node': [Parameter('trajectory', value='two'),
                            Parameter('speed', value=0.5),
                            Parameter('revolutions', value=20.0),
                            Parameter('max_backlog', value=max_backlog),
                            Parameter('autostart', value=True)],
    }
    suite = Suite(context=ros_context, overrides=overrides, record=False)
    peer = Node('observer', context=ros_context)
    setpoints = []
    # What the counts held at the first set-point seen: a loaded host may stall the start
    # beyond the backlog too, before the observer matched, where its stamps cannot show it.
    first = {}

    def setpoint_callback(msg):
        if not setpoints:
            first.update(skipped=suite.trajectory.skipped_ticks, stops=suite.motor.stops,
                         resumes=suite.motor.resumes)
        setpoints.append(_ns(msg))
    peer.create_subscription(MultiDOFJointTrajectory, 'tool_setpoint', setpoint_callback,
                             COMMAND_QOS)
    executor = make_executor(ros_context)
    for node in suite.nodes + [peer]:
        executor.add_node(node)
    try:
        traj, motor = suite.trajectory, suite.motor
        assert spin(executor, lambda: traj.state == MOVING and traj.plan_time > 1.0
                    and motor.mode == FOLLOWING, 20.0), traj.preflight_error
        before = len(setpoints)
        time.sleep(stall)  # nothing spins: the process is stalled
        # The ticks of the stall and a little after, all of them through the pipeline.
        target = setpoints[-1] + int((stall + 0.2) * 1e9)
        assert spin(executor, lambda: setpoints and setpoints[-1] > target, 20.0)
        spin(executor, lambda: False, 0.02)
        status = {s.name: s for s in traj._statuses(0.0)}['trajectory_node: state']
        values = {v.key: v.value for v in status.values}
        # The stamp steps from the last set-point before the stall on (whole run: test 2).
        steps = np.diff(np.array(setpoints))
        return suite.summary(), steps[before - 1:], traj, motor, values, steps, first
    finally:
        executor.remove_node(peer)
        peer.destroy_node()
        suite.destroy()


@pytest.mark.fresh_domain  # a /motor_node of an earlier test must not answer for the drive
def test_stall_within_the_backlog_is_caught_up(ros_context, spin):
    # A backlog of 2 s: on a loaded machine the catch-up (4 ticks per period beyond real time)
    # can take longer than the default 0.5 s allows.
    summary, gaps, traj, motor, _, _, _ = _stalled_run(ros_context, spin, 0.15, 2.0)
    period = 1_000_000  # 1 kHz
    # Every tick of the stall went out: the stamps run on the 1 ms grid without a gap.
    assert traj.skipped_ticks == 0
    assert gaps.min() == period and gaps.max() == period, (gaps.min(), gaps.max())
    # The drives ran on the stamps: no controlled stop, tracking as without a stall.
    assert motor.stops == 0 and motor.mode == FOLLOWING
    assert summary['motor_saturated_substeps']['torque'] == {'actuator_1': 0, 'actuator_2': 0}
    assert max(summary['tracking_max_rad'].values()) < 5e-4, summary['tracking_max_rad']
    print('stall 0.15 s:', summary['tracking_max_rad'], summary['latency_setpoint_to_torque_ms'])


@pytest.mark.fresh_domain  # a /motor_node of an earlier test must not answer for the drive
def test_stall_beyond_the_backlog_skips_ticks_drives_stop_and_rejoin(ros_context, spin):
    summary, _, traj, motor, values, gaps, first = _stalled_run(ros_context, spin, 0.3, 0.1)
    # The stream went on from the last tick due: a gap of about the stall, its ticks counted
    # (and those of any other stall beyond the backlog a loaded machine adds).
    period = 1_000_000
    assert gaps.max() > 0.2e9 and gaps.min() == period
    assert traj.skipped_ticks - first['skipped'] == sum(int(g // period) - 1 for g in gaps)
    assert values['skipped_ticks'] == str(traj.skipped_ticks)
    # No command covered a gap: the drives stopped as after a timeout, then rejoined the
    # stream within their limits rather than stepping onto it; once per gap over the timeout.
    print('stall 0.3 s:', traj.skipped_ticks, 'skipped;', summary['tracking_max_rad'],
          summary['motor_saturated_substeps'])
    assert motor.stops - first['stops'] == motor.resumes - first['resumes'] \
        == sum(1 for g in gaps if g > 0.05e9) >= 1
    assert summary['motor_saturated_substeps']['torque'] == {'actuator_1': 0, 'actuator_2': 0}
    assert summary['motor_saturated_substeps']['speed'] == {'actuator_1': 0, 'actuator_2': 0}
