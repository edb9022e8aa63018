"""What the writer says it wrote is what the file holds: full disks, vanished files, O_EXCL."""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
# requirements.txt pins rosbags: a missing one fails, never skips the second reader's count.
from rosbags.rosbag2 import storage_mcap

from helpers import ROOT
from orthowrist_ros.bag.reader import BagReader
from orthowrist_ros.bag.recover import recover
from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter

_LIMITED = textwrap.dedent('''
    import json, resource, signal, sys, time
    sys.path[:0] = [{root!r}, {test!r}, {here!r}]
    from test_bag_damage import _cdr
    from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # so that write() raises EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
    w = Rosbag2McapWriter({path!r}, chunk_size={chunk}, flush_interval={flush},
                          background={background})
    topics = [w.add_topic(name, 'sensor_msgs/msg/JointState') for name in ('/a', '/b')]
    error, accepted = None, 0
    try:
        for i in range(1000000):
            if w.write(topics[i % 3 == 0], _cdr(i), 10 ** 9 + i):
                accepted += 1
            if {background} and i % 100 == 0:
                time.sleep(0.001)
            if i % {flush_every} == {flush_every} - 1:
                w.flush()
    except BagWriteError as exc:
        error = exc
    try:
        w.close()
    except BagWriteError as exc:
        error = error or exc
    print(json.dumps({{'counts': w.counts(), 'total': w.message_count, 'accepted': accepted,
                      'error': str(error or w.error)}}))
''')


def _read_counts(path: Path) -> dict:
    counts: dict = {}
    for m in BagReader(path).messages():
        counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
    return counts


def _rosbags_counts(path: Path) -> dict:
    """Per-topic counts rosbags' own MCAP reader finds in `path` (a closed bag)."""
    storage = storage_mcap.McapReader(path)
    storage.open()
    try:
        counts: dict = {}
        for conn, _, _ in storage.messages(storage.connections):
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
        return counts
    finally:
        storage.close()


@pytest.mark.parametrize('background,flush,flush_every,limit', [
    (True, 0.01, 10 ** 9, 60000), (False, 0.05, 10 ** 9, 60000), (True, 60.0, 10 ** 9, 60000),
    (False, 60.0, 10 ** 9, 60000)] + [(False, 60.0, 30, limit) for limit in range(
        20000, 24000, 500)])
def test_a_file_size_limit_leaves_exact_counts(tmp_path, background, flush, flush_every,
                                               limit):
    """RLIMIT_FSIZE (EFBIG, as a full disk's ENOSPC): the counts are what the file holds.

    They used to count every message handed to the chunk, also those of the chunk whose
    write failed, and the chunks written by size since the last flush. flush_every: explicit
    flushes between the chunks closed by size (the first message after a flush is in no chunk
    of the file yet).
    """
    import json

    path = tmp_path / 'limited.mcap'
    script = _LIMITED.format(root=str(ROOT), test=str(ROOT / 'test'), path=str(path),
                             here=str(Path(__file__).parent),
                             limit=limit, chunk=2048, flush=flush, background=background,
                             flush_every=flush_every)
    proc = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert 'File too large' in result['error'] and str(path) in result['error']
    assert result['total'] < result['accepted']
    reader = BagReader(path)
    assert not reader.complete and os.path.getsize(path) <= limit
    got = _read_counts(path)
    assert got == {k: v for k, v in result['counts'].items() if v} and result['total'] > 0
    assert sum(got.values()) == result['total']
    # a second reader, on the bag `orthowrist bag recover` makes of it
    fixed = recover(path, tmp_path / 'fixed.mcap')
    assert fixed['topics'] == result['counts']
    assert _rosbags_counts(tmp_path / 'fixed.mcap') == got


@pytest.mark.parametrize('background', [True, False])
def test_a_removed_directory_is_a_write_error_with_nothing_written(tmp_path, background):
    """The directory removed mid-run: the open file still took writes, and nothing said so."""
    directory = tmp_path / 'bags'
    directory.mkdir()
    path = directory / 'gone.mcap'
    from test_bag_damage import _cdr

    writer = Rosbag2McapWriter(path, flush_interval=0.0, background=background,
                               close_timeout=20.0)
    ch = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    for i in range(10):
        writer.write(ch, _cdr(i), 10 ** 9 + i)
    writer.flush()
    shutil.rmtree(directory)
    error = None
    try:
        for i in range(10, 2000):
            writer.write(ch, _cdr(i), 10 ** 9 + i)
            writer.tick()
        writer.close()
    except BagWriteError as exc:
        error = exc
        writer.close()
    error = error or writer.error
    assert error is not None and str(path) in str(error) and 'gone' in str(error)
    assert writer.counts() == {'/joint_states': 0} and writer.message_count == 0
    assert not path.exists()


def test_a_replaced_file_is_a_write_error(tmp_path):
    path = tmp_path / 'moved.mcap'
    from test_bag_damage import _cdr

    writer = Rosbag2McapWriter(path, flush_interval=60.0)
    ch = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    writer.write(ch, _cdr(0), 10 ** 9)
    path.rename(tmp_path / 'elsewhere.mcap')
    path.write_bytes(b'another file')
    with pytest.raises(BagWriteError, match=rf'{path}.*gone'):
        writer.close()
    assert path.read_bytes() == b'another file'  # never cut back: it is not the bag


def test_exclusive_refuses_an_existing_path_and_leaves_it(tmp_path):
    path = tmp_path / 'taken.mcap'
    path.write_bytes(b'somebody else')
    with pytest.raises(BagWriteError, match=rf'{path}: it exists') as info:
        Rosbag2McapWriter(path, exclusive=True)
    assert info.value.errno == 17 and path.read_bytes() == b'somebody else'
    with Rosbag2McapWriter(tmp_path / 'new.mcap', exclusive=True) as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    reader = BagReader(tmp_path / 'new.mcap', strict=True)
    assert list(reader.messages()) == [] and reader.complete


def test_a_long_recording_holds_little_per_chunk_and_its_summary_indexes_every_chunk(
        tmp_path):
    # The writer needs each chunk's index for the summary: spilled as the record's bytes to
    # an unnamed file, not held as mcap's objects (750 bytes each: a chunk every
    # flush_interval grew a day's run by a hundred megabytes).
    import tracemalloc

    from mcap.reader import make_reader

    path = tmp_path / 'long.mcap'
    writer = Rosbag2McapWriter(path, background=False)
    channels = [writer.add_topic(f'/t{i}', 'std_msgs/msg/String')
                for i in range(5)]
    data = bytes(range(100))

    def chunks(n, start):
        for k in range(n * 50):
            t = start + k * 1000
            writer.write(channels[k % 5], data, t, t)
            if k % 50 == 49:
                writer.flush()  # one chunk, a message of each topic in it ten times
        return start + n * 50 * 1000

    t = chunks(20, 0)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    t = chunks(2000, t)
    held = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    writer.close()
    assert held < 2000 * 20, held  # (mcap's objects: ~1.5 MB)
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) == 2020
    assert summary.statistics.message_count == 2020 * 50
    assert sum(1 for _ in BagReader(path).messages()) == 2020 * 50
