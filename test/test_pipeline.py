"""The whole pipeline in one executor: Traj II tracked by the simulated drives; feed-forward."""

import math

import pytest
from rclpy.parameter import Parameter

from orthowrist_ros.nodes.bringup import format_summary, Suite
from orthowrist_ros.nodes.runtime import make_executor
from orthowrist_ros.nodes.trajectory_node import HOLDING

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _run(ros_context, spin, feed_forward):
    overrides = {
        'trajectory_node': [Parameter('trajectory', value='two'),
                            Parameter('radius', value=0.15),
                            Parameter('gamma', value=math.radians(45.0)),
                            Parameter('revolutions', value=1.0),
                            Parameter('autostart', value=True)],
        'motor_node': [Parameter('feed_forward', value=feed_forward)],
    }
    suite = Suite(context=ros_context, overrides=overrides, record=False)
    try:
        executor = make_executor(ros_context)
        for node in suite.nodes:
            executor.add_node(node)
        assert suite.trajectory.state != 'idle', suite.trajectory.preflight_error
        assert spin(executor, lambda: suite.trajectory.state == HOLDING, 30.0)
        # The source stops (its timer): then every set-point sent is answered, however loaded
        # the machine (the counts compare exactly).
        suite.trajectory._timer.cancel()
        counts = suite.summary_node.counts
        spin(executor, lambda: counts['tool_setpoint'] == counts['joint_commands']
             == counts['torque_commands'], 5.0)
        spin(executor, lambda: False, 0.05)
        summary = suite.summary()
        print(format_summary(summary))
        return summary
    finally:
        suite.destroy()


def test_traj_two_tracked_and_feed_forward_matters(ros_context, spin):
    s = _run(ros_context, spin, True)
    n = s['messages']
    # Every stage answered (set-points cover the approach, the ramps and one revolution).
    assert n['tool_setpoint'] > 1500
    assert n['tool_setpoint'] == n['joint_commands'] == n['torque_commands']
    assert s['tracking_pairs'] > 0.95 * n['torque_commands']
    # The commanded motion is Traj II's: peak actuator rate (V/R) tan(g) = 6.67 rad/s.
    assert s['peak_commanded_rate_rad_s']['actuator_1'] == pytest.approx(6.667, rel=2e-3)
    assert s['peak_measured_rate_rad_s']['actuator_1'] == pytest.approx(6.667, rel=2e-2)
    assert max(s['tracking_rms_rad'].values()) < 1e-4  # within 0.1 mrad
    assert s['motor_saturated_substeps']['torque'] == {'actuator_1': 0, 'actuator_2': 0}
    # The same run without the feed-forward torque, at the same (default) gains.
    off = _run(ros_context, spin, False)
    for joint in ('actuator_1', 'actuator_2'):
        e_off, e_on = off['tracking_rms_rad'][joint], s['tracking_rms_rad'][joint]
        print(f'{joint}: RMS tracking error {e_on * 1e3:.4f} mrad with feed-forward, '
              f'{e_off * 1e3:.4f} mrad without ({e_off / e_on:.1f}x)')
        assert e_off > 5.0 * e_on


def test_pipeline_as_separate_processes(domain_id):
    """The four executables of .venv/bin as four processes over DDS on loopback."""
    from orthowrist_ros.analysis.bench_pipeline import run_pipeline_bench
    result = run_pipeline_bench(1000.0, 1.5, multiprocess=True, executor='events',
                                domain_id=domain_id)
    print(result)
    msgs = result['messages']
    assert msgs['tool_setpoint'] > 500  # 1.5 s at 1 kHz, minus what a loaded machine drops
    # Keep-last 10 queues may drop a few when a process of a loaded machine falls behind.
    assert msgs['torque_commands'] >= 0.95 * msgs['tool_setpoint']
    assert msgs['joint_states'] >= 0.95 * msgs['torque_commands']
    # The motor process tracks the commands it receives over DDS (paired by stamp).
    assert max(result['tracking_rms_rad'].values()) < 1e-4
    assert result['latency_ms']['p50'] > 0.0


def test_pipeline_bench_real_time_set_up_and_recorder_process(domain_id):
    """One process pinned and busy-polling, the recorder as a process of its own."""
    import os

    from orthowrist_ros.analysis.bench_pipeline import run_pipeline_bench
    from orthowrist_ros.nodes.realtime import RealtimeOptions

    allowed = os.sched_getaffinity(0)
    cpu = sorted(allowed)[-1]
    result = run_pipeline_bench(1000.0, 1.0, domain_id=domain_id, record=True,
                                recorder_process=True,
                                realtime=RealtimeOptions((cpu,), busy_poll=True))
    rt = result['realtime']
    assert rt['cpus'] == [cpu] and rt['busy_poll'] and rt['threads_pinned'] > 0
    # The bench pinned this very process while it ran, and let it go after.
    assert os.sched_getaffinity(0) == allowed
    assert result['recorder_process'] and result['messages']['tool_setpoint'] > 500
    assert result['lost_total'] == 0
    rec = result['recorder']
    assert rec['received'] == rec['written'] > 0 and not rec['error']
    assert rec['pipeline_topics']['/joint_states']['received'] > 0
