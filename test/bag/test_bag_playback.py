"""Replay timing without ROS: rate, start offset, loop, topic selection, damaged bags."""

from pathlib import Path

import pytest

from orthowrist_ros.bag.playback import parameter_topic, parse_remaps, Playback
from orthowrist_ros.bag.writer import Rosbag2McapWriter

T0 = 1_700_000_000 * 10 ** 9
STEP = 100_000_000  # 0.1 s between messages of a topic


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    """Topic /a at 0.0, 0.1, ... 0.9 s; topic /b at 0.05, 0.15, ... 0.95 s."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    path = tmp_path / 'timing.mcap'
    with Rosbag2McapWriter(path, chunk_size=1024) as writer:
        a = writer.add_topic('/a', 'std_msgs/msg/String')
        b = writer.add_topic('/b', 'std_msgs/msg/String')
        for i in range(10):
            writer.write(a, serialize_message(String(data=f'a{i}')), T0 + i * STEP)
            writer.write(b, serialize_message(String(data=f'b{i}')), T0 + i * STEP + STEP // 2)
    return path


def _times(play: Playback, step: float, until: float):
    """Drive `play` with a fake clock; return [(now, topic, log_offset_s)]."""
    out, k = [], 0
    play.start(0.0)
    while k * step <= until and not play.finished:
        now = k * step
        for msg in play.due(now):
            out.append((now, msg.channel.topic, (msg.log_time_ns - T0) / 1e9))
        k += 1
    return out


def test_original_timing(bag):
    got = _times(Playback(bag), 0.01, 2.0)
    assert len(got) == 20
    for now, _, offset in got:
        assert offset - 1e-6 <= now < offset + 0.01 - 1e-6


def test_rate_scales_time(bag):
    got = _times(Playback(bag, rate=2.0), 0.005, 2.0)
    assert len(got) == 20
    for now, _, offset in got:
        assert offset / 2.0 - 1e-6 <= now < offset / 2.0 + 0.005 - 1e-6


def test_start_offset_and_topic_selection(bag):
    got = _times(Playback(bag, topics=['/a'], start_offset=0.45), 0.01, 2.0)
    assert [t for _, t, _ in got] == ['/a'] * 5
    assert [round(o, 3) for _, _, o in got] == [0.5, 0.6, 0.7, 0.8, 0.9]
    assert got[0][0] == pytest.approx(0.05, abs=0.011)


def test_loop_starts_again(bag):
    play = Playback(bag, topics=['/b'], loop=True)
    got = _times(play, 0.01, 2.5)
    assert play.loops >= 2 and not play.finished
    # after the tenth message the bag starts over
    assert [round(o, 3) for _, _, o in got[:12]] == \
        [round(0.05 + 0.1 * i, 3) for i in range(10)] + [0.05, 0.15]


def test_next_delay_and_clock(bag):
    play = Playback(bag)
    play.start(10.0)
    assert play.next_delay(10.0) == 0.0
    assert len(play.due(10.0)) == 1
    assert play.next_delay(10.0) == pytest.approx(0.05)
    assert play.bag_time_ns(10.02) == pytest.approx(T0 + 20_000_000, abs=10)
    # The clock does not run past a message not yet published (a stalled caller) ...
    assert play.bag_time_ns(10.5) == T0 + STEP // 2
    assert len(play.due(10.5)) == 10  # /a 0.1 .. 0.5, /b 0.05 .. 0.45
    assert play.bag_time_ns(10.5) == pytest.approx(T0 + 500_000_000, abs=10)
    # ... nor past the last message before it is out (then the bag is finished).
    play.due(10.9)
    assert play.bag_time_ns(20.0) == T0 + 9 * STEP + STEP // 2
    assert len(play.due(20.0)) == 1 and play.finished


def test_truncated_bag_plays_readable_part_and_reports(bag, tmp_path):
    cut = tmp_path / 'cut.mcap'
    data = bag.read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    play = Playback(cut)
    got = _times(play, 0.05, 5.0)
    assert play.finished and 0 < len(got) < 20
    assert play.damage and str(cut) in str(play.damage[0])
    assert f'byte {play.damage[0].offset}' in str(play.damage[0])


def test_remaps():
    assert parse_remaps(['/a:=/x', '', 'b:=c']) == {'/a': '/x', 'b': 'c'}
    with pytest.raises(ValueError, match='from:=to'):
        parse_remaps(['/a=/x'])
    with pytest.raises(ValueError):
        Playback('unused', rate=0.0)


def test_parameter_topics_are_played_only_when_named(tmp_path):
    # A replayed /parameter_events or model_parameters would be taken by the running model
    # nodes for a live change of the model: played only when `topics` names it.
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    path = tmp_path / 'params.mcap'
    names = ('/a', '/parameter_events', '/model_parameters', '/left/model_parameters',
             '/left/model_parameters_log')
    with Rosbag2McapWriter(path, chunk_size=1024) as writer:
        ids = [writer.add_topic(n, 'std_msgs/msg/String') for n in names]
        for k, channel in enumerate(ids):
            writer.write(channel, serialize_message(String(data=str(k))), T0 + k * STEP)
    assert [parameter_topic(n) for n in names] == [False, True, True, True, False]
    assert [t for _, t, _ in _times(Playback(path), 0.01, 1.0)] == [
        '/a', '/left/model_parameters_log']
    named = ['/a', '/parameter_events', '/left/model_parameters']
    assert [t for _, t, _ in _times(Playback(path, topics=named), 0.01, 1.0)] == named
