"""Long-running nodes keep the same memory after ten times the messages (issue 20, finding 5).

Each node's per-message callback is fed N, then 10 N messages as a 1 kHz stream sends them;
the memory still held after each (tracemalloc) must be the same within a few kB, whatever the
stamps: advancing ones (the RMS windows hold one window of them) and one stamp repeated (a
stuck source: each sample used to add an entry to the visualization's RMS windows for ever).
The summary node's latencies: test_streaming_stats.py; its commands and states awaiting their
pair, here (one stream without the other: the commands used to pile up for ever); the RMS
window's own bound: test/model/test_model_actuators.py.
"""

import tracemalloc
from typing import Callable

import pytest

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.wire.codec import joint_command_bytes, joint_state_bytes, \
    torque_command_bytes

SLACK = 16_384  # bytes: allocator and interning noise; a per-message entry is ~150 B


def _held(feed: Callable[[int], None], start: int, n: int) -> int:
    # Bytes still held after feed(k) for k in start .. start + n - 1.
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for k in range(start, start + n):
            feed(k)
        return tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()


def _now_s(node) -> int:
    return node.get_clock().now().nanoseconds // 10 ** 9


def test_dynamics_node_holds_the_same_memory_after_ten_times_the_commands(ros_context):
    from orthowrist_ros.nodes.dynamics_node import DynamicsNode

    node = DynamicsNode(context=ros_context)
    try:
        base = (_now_s(node) - 100) * 10 ** 9
        # Seven consistent joint commands (the passive joints as the actuators' IK gives).
        points = [kin.actuator_motion_point((0.01 * j, 0.05), (0.0, 0.0), (0.0, 0.0))
                  for j in range(7)]

        def feed(k: int) -> None:
            stamp = divmod(base + k * 10 ** 6, 10 ** 9)
            node.joint_commands_callback(joint_command_bytes(stamp, *points[k % 7]))

        _held(feed, 0, 3000)  # past one rms_window (1 s): the windows are full
        small = _held(feed, 3000, 3000)
        large = _held(feed, 6000, 30000)
        assert node.commands.count == 36000 and not node.commands.rejected
        assert abs(large - small) < SLACK
        assert len(node.rms._samples) <= 1001
    finally:
        node.destroy_node()


@pytest.mark.parametrize('stuck', [False, True])
def test_visualization_node_holds_the_same_memory_after_ten_times_the_states(ros_context,
                                                                             stuck):
    from orthowrist_ros.nodes.visualization_node import VisualizationNode

    node = VisualizationNode(context=ros_context)
    try:
        base = (_now_s(node) - 100) * 10 ** 9

        def feed(k: int) -> None:
            stamp = divmod(base + (0 if stuck else k * 10 ** 6), 10 ** 9)
            node.joint_states_callback(joint_state_bytes(
                stamp, (0.01 * (k % 7), 0.0, 0.0, 0.0), (0.0,) * 4, (1.0, 2.0, 0.0, 0.0)))

        _held(feed, 0, 3000)
        small = _held(feed, 3000, 3000)
        large = _held(feed, 6000, 30000)
        assert node.rejected == 0
        assert abs(large - small) < SLACK  # stuck: 2 x 27000 more entries before, ~7 MB
        assert all(len(r._samples) <= (1 if stuck else 1001) for r in node.rms)
        assert node.rms[0].value == pytest.approx(1.0) and node.rms[1].value == \
            pytest.approx(2.0)
    finally:
        node.destroy_node()


@pytest.mark.parametrize('stream', ['torque_commands', 'joint_states'])
def test_the_summary_node_holds_at_most_max_unpaired_of_one_stream(ros_context, monkeypatch,
                                                                   stream):
    # Commands with no state of their stamp (no motor), or states with none (the motor's own
    # timer): each is held awaiting its pair, the oldest given up past MAX_UNPAIRED.
    from orthowrist_ros.bringup import wrist_bringup as bringup

    monkeypatch.setattr(bringup, 'MAX_UNPAIRED', 1000)
    node = bringup.SummaryNode(context=ros_context, subscribe=False)
    try:
        base = (_now_s(node) - 100) * 10 ** 9

        def command(k: int) -> None:
            node.torque_commands_callback(torque_command_bytes(
                divmod(base + k * 10 ** 6, 10 ** 9), (0.1, 0.2), (0.0, 0.0), (1.0, 2.0)))

        def state(k: int) -> None:
            node.joint_states_callback(joint_state_bytes(
                divmod(base + k * 10 ** 6, 10 ** 9), (0.1, 0.2, 0.0, 0.0), (0.0,) * 4,
                (1.0, 2.0, 0.0, 0.0)))

        feed, pair = (command, state) if stream == 'torque_commands' else (state, command)
        held = node._commanded if stream == 'torque_commands' else node._measured
        _held(feed, 0, 1000)  # the holder full
        small = _held(feed, 1000, 1000)
        large = _held(feed, 2000, 10000)
        assert abs(large - small) < SLACK  # held for ever: 9000 more entries, ~1.8 MB
        assert len(held) == 1000 and node.unpaired == 11000
        assert next(iter(held)) == base + 11000 * 10 ** 6  # the oldest went first
        pair(11999)  # the newest still finds its pair
        assert node.tracking.pairs == 1 and len(held) == 999
    finally:
        node.destroy_node()
