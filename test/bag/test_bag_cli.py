"""`orthowrist bag info|play|recover` through the argparse registration of cli/bag_cmds.py."""

import argparse
import json
from pathlib import Path

import pytest

from orthowrist_ros.bag.writer import Rosbag2McapWriter
from orthowrist_ros.cli import bag_cmds


def _run(argv):
    parser = argparse.ArgumentParser(prog='orthowrist')
    sub = parser.add_subparsers(dest='command')
    bag_cmds.register(sub)
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    path = tmp_path / 'cli.mcap'
    with Rosbag2McapWriter(path, chunk_size=512) as writer:
        a = writer.add_topic('/a', 'std_msgs/msg/String')
        b = writer.add_topic('/b', 'std_msgs/msg/String')
        for i in range(30):
            writer.write(a if i % 3 else b, serialize_message(String(data=f'm{i}' * 20)),
                         10 ** 18 + i * 1_000_000)
        writer.close(custom_data={'orthowrist.received': json.dumps({'/a': 20, '/b': 11})})
    return path


def test_info_json_and_text(bag, capsys):
    assert _run(['bag', 'info', str(bag), '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert {t['name']: (t['type'], t['count']) for t in report['topics']} == {
        '/a': ('std_msgs/msg/String', 20), '/b': ('std_msgs/msg/String', 10)}
    assert report['duration_s'] == pytest.approx(0.029)
    assert report['complete'] and report['damage'] == []
    assert _run(['bag', 'info', str(bag)]) == 0
    text = capsys.readouterr().out
    assert '/b' in text and 'received 11, lost 1' in text and '0.029000 s' in text


def test_info_of_a_damaged_bag_names_the_offset(bag, tmp_path, capsys):
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(bag.read_bytes()[:bag.stat().st_size // 2])
    assert _run(['bag', 'info', str(cut), '--json']) == 1
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert 0 < report['message_count'] < 30 and not report['complete']
    offset = report['damage'][0]['offset']
    assert f'{cut}: ' in captured.err and f'at byte {offset}' in captured.err


def test_recover_json(bag, tmp_path, capsys):
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(bag.read_bytes()[:bag.stat().st_size * 2 // 3])
    out = tmp_path / 'fixed.mcap'
    assert _run(['bag', 'recover', str(cut), '-o', str(out), '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['output'] == str(out) and report['messages'] > 0
    assert _run(['bag', 'info', str(out), '--json']) == 0
    fixed = json.loads(capsys.readouterr().out)
    assert fixed['complete'] and fixed['message_count'] == report['messages']


@pytest.mark.ros
def test_play_json(bag, capsys, monkeypatch, domain_id):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    assert _run(['bag', 'play', str(bag), '--rate', '10', '--topics', '/a', '--remap',
                 '/a:=/x', '--delay', '0', '--clock', '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['published'] == {'/a': 20} and report['finished']
