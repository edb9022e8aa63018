"""Truncated and corrupted bags, unwritable paths, full disks, and recovery."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from helpers import ROOT
from orthowrist_ros.bag.reader import BagFormatError, BagReader, bag_info
from orthowrist_ros.bag.recover import recover
from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter

N = 400


def _cdr(i: int) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    msg = JointState(name=['actuator_1', 'actuator_2'], position=[0.001 * i, -0.5],
                     velocity=[float(i), 1.0], effort=[0.0, 0.25])
    msg.header.stamp.sec = i
    return serialize_message(msg)


@pytest.fixture
def bag(tmp_path: Path):
    """A closed bag of N JointState messages in many chunks; returns (path, chunk indexes)."""
    path = tmp_path / 'good.mcap'
    with Rosbag2McapWriter(path, chunk_size=4096, flush_interval=60.0) as writer:
        ch = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for i in range(N):
            writer.write(ch, _cdr(i), 10 ** 9 + i, i * 10 ** 9)
    with open(path, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) >= 4
    return path, chunks


def _per_chunk_counts(path: Path, chunks) -> list:
    counts = [0] * len(chunks)
    with open(path, 'rb') as stream:
        for _, _, message in make_reader(stream).iter_messages(log_time_order=False):
            for k, ci in enumerate(chunks):
                if ci.message_start_time <= message.log_time <= ci.message_end_time:
                    counts[k] += 1
                    break
    return counts


def test_truncated_bag_reads_up_to_last_complete_chunk(bag, tmp_path):
    path, chunks = bag
    counts = _per_chunk_counts(path, chunks)
    cut = tmp_path / 'cut.mcap'
    k = len(chunks) // 2
    cut.write_bytes(path.read_bytes()[:chunks[k].chunk_start_offset + 100])
    reader = BagReader(cut)
    got = list(reader.messages())
    assert len(got) == sum(counts[:k])
    assert [m.publish_time_ns for m in got] == [i * 10 ** 9 for i in range(len(got))]
    (damage,) = reader.damage
    assert damage.offset == chunks[k].chunk_start_offset
    assert str(cut) in str(damage) and f'byte {damage.offset}' in str(damage)
    assert 'truncated' in damage.reason and not reader.complete
    with pytest.raises(BagFormatError, match=rf'cut\.mcap: truncated .* at byte '
                                             rf'{chunks[k].chunk_start_offset}'):
        list(BagReader(cut, strict=True).messages())


def test_corrupted_chunk_is_named_and_the_rest_still_reads(bag, tmp_path):
    path, chunks = bag
    counts = _per_chunk_counts(path, chunks)
    data = bytearray(path.read_bytes())
    k = 1
    middle = chunks[k].chunk_start_offset + chunks[k].chunk_length // 2
    data[middle] ^= 0xFF
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    reader = BagReader(bad)
    got = list(reader.messages())
    assert len(got) == N - counts[k]
    (damage,) = reader.damage
    assert damage.offset == chunks[k].chunk_start_offset
    assert reader.complete
    info = bag_info(bad)
    assert info['damage'][0]['offset'] == chunks[k].chunk_start_offset
    assert info['topics'][0]['count'] == N - counts[k]


def test_broken_record_framing_stops_with_offset(bag, tmp_path):
    path, chunks = bag
    data = bytearray(path.read_bytes())
    k = 2
    data[chunks[k].chunk_start_offset] = 0x00
    bad = tmp_path / 'opcode.mcap'
    bad.write_bytes(bytes(data))
    reader = BagReader(bad)
    got = list(reader.messages())
    assert len(got) == sum(_per_chunk_counts(path, chunks)[:k])
    assert reader.damage[0].offset == chunks[k].chunk_start_offset
    assert 'opcode 0x00' in reader.damage[0].reason


def test_not_an_mcap_file(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'hello world, not a bag')
    with pytest.raises(BagFormatError, match=r'junk\.mcap: no MCAP magic at byte 0'):
        BagReader(junk)


def test_recover_truncated_bag_in_place(bag, tmp_path):
    path, chunks = bag
    counts = _per_chunk_counts(path, chunks)
    cut = tmp_path / 'killed.mcap'
    k = len(chunks) - 1
    cut.write_bytes(path.read_bytes()[:chunks[k].chunk_start_offset + 5])
    report = recover(cut)
    assert report['messages'] == sum(counts[:k])
    assert Path(report['kept_original']).exists()
    with open(cut, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages())
        meta = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert len(decoded) == sum(counts[:k]) and len(meta) == 1
    assert [d[3].velocity[0] for d in decoded] == [float(i) for i in range(len(decoded))]
    again = BagReader(cut)
    assert len(list(again.messages())) == sum(counts[:k])
    assert again.complete and not again.damage


def test_unwritable_path_is_named(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('x')
    target = blocker / 'sub' / 'x.mcap'
    with pytest.raises(BagWriteError, match=str(target)):
        Rosbag2McapWriter(target)


@pytest.mark.skipif(not Path('/dev/full').exists(), reason='needs /dev/full')
def test_full_device_fails_at_start():
    with pytest.raises(BagWriteError, match='/dev/full'):
        Rosbag2McapWriter('/dev/full')


def test_disk_full_mid_recording_names_file_and_keeps_data(tmp_path):
    """A file size limit (EFBIG, as a full disk gives ENOSPC) hits during recording."""
    path = tmp_path / 'full.mcap'
    script = textwrap.dedent(f'''
        import resource, signal, sys
        sys.path[:0] = [{str(ROOT)!r}, {str(ROOT / 'test')!r}]
        from test_bag_damage import _cdr
        from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
        w = Rosbag2McapWriter({str(path)!r}, chunk_size=2048, flush_interval=60.0)
        ch = w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        n = 0
        try:
            for i in range(100000):
                w.write(ch, _cdr(i), 10 ** 9 + i)
                n += 1
        except BagWriteError as exc:
            print('ERROR', n, exc)
        w.close()
    ''')
    env = {'PYTHONPATH': str(Path(__file__).parent)}
    proc = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=60, env={**os.environ, **env})
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip()
    assert line.startswith('ERROR') and str(path) in line
    written = int(line.split()[1])
    reader = BagReader(path)
    got = list(reader.messages())
    assert 0 < len(got) <= written
    assert reader.damage and not reader.complete
