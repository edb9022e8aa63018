"""Rosbag2McapWriter with `background`: the writer thread, its errors, its bounds, kill -9."""

import contextlib
import errno
import io
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from helpers import ROOT, stop_process
from orthowrist_ros.bag import mcap_fast
from orthowrist_ros.bag import writer as writer_module
from orthowrist_ros.bag.reader import BagReader
from orthowrist_ros.bag.recover import recover
from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter

from test_bag_damage import _cdr


def _wait(condition, timeout: float = 20.0) -> bool:
    """Poll `condition` until true or `timeout` s (a failure bound, not a timing check)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


# once: rclpy's CDR leaves the alignment padding as it finds it
_PAYLOADS = [_cdr(i) for i in range(10)]


def _mcap_bytes(fast: bool) -> bytes:
    stream = io.BytesIO()
    writer = Writer(stream, chunk_size=3000, compression=CompressionType.NONE)
    if fast:
        mcap_fast.speed_up(writer, tempfile.gettempdir())
    writer.start('ros2', 'x')
    schema = writer.register_schema('sensor_msgs/msg/JointState', 'ros2msg', b'x')
    channels = [writer.register_channel(f'/t{i}', 'cdr', schema, {'k': 'v'}) for i in range(3)]
    for i in range(700):
        # log times out of order within a chunk, sequence numbers, empty and large payloads
        data = b'' if i % 97 == 0 else _PAYLOADS[i % 10] * (1 + i % 5)
        writer.add_message(channels[i % 3], 10 ** 9 + (i * 7919) % 1000, data, i, i // 3)
        if i % 250 == 0:
            writer.flush()
    writer.finish()
    return stream.getvalue()


def test_fast_chunk_builder_writes_the_same_bytes_as_mcap(tmp_path):
    assert type(Writer(io.BytesIO())._Writer__chunk_builder) is not mcap_fast.ChunkBuilderFast
    assert _mcap_bytes(fast=True) == _mcap_bytes(fast=False)
    # The fast builder is the one in use (an mcap without the private hook would compare
    # mcap's builder with itself above): the pinned mcap has it, and the bag writer takes it.
    sped = Writer(io.BytesIO())
    mcap_fast.speed_up(sped, str(tmp_path))
    assert type(sped._Writer__chunk_builder) is mcap_fast.ChunkBuilderFast
    # and the chunk indexes spilled (the summary's bytes the same as mcap's, above)
    assert type(sped._Writer__chunk_indices) is mcap_fast.ChunkIndexRecords
    bag = Rosbag2McapWriter(tmp_path / 'b.mcap')
    assert type(bag._writer._Writer__chunk_builder) is mcap_fast.ChunkBuilderFast
    bag.close()


def test_thread_writes_everything_and_ends_on_close(tmp_path):
    path = tmp_path / 'bg.mcap'
    writer = Rosbag2McapWriter(path, chunk_size=4096, flush_interval=0.05, background=True)
    ch = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    n = 3000
    for i in range(n):
        assert writer.write(ch, _cdr(i), 10 ** 9 + i, i * 10 ** 9)
    assert writer.running
    late = writer.add_topic('/late', 'std_msgs/msg/String')  # registered in order, by the thread
    writer.write(late, b'\x00\x01\x00\x00\x01\x00\x00\x00\x00', 2 * 10 ** 9)
    writer.close()
    assert writer.closed and not writer.running and writer.pending == 0
    assert not writer._thread.is_alive()
    assert writer.counts() == {'/joint_states': n, '/late': 1}
    assert writer.accepted == writer.message_count == n + 1 and writer.dropped == 0
    reader = BagReader(path, strict=True)
    got = [m for m in reader.messages() if m.channel.topic == '/joint_states']
    assert [m.publish_time_ns for m in got] == [i * 10 ** 9 for i in range(n)]
    assert reader.complete and not reader.damage
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count == n + 1 and len(summary.chunk_indexes) > 1
    with pytest.raises(BagWriteError, match='closed'):
        writer.write(ch, _cdr(0), 0)
    writer.close()  # idempotent


def test_write_error_in_the_thread_stops_and_is_reported(tmp_path, monkeypatch):
    path = tmp_path / 'enospc.mcap'
    writer = Rosbag2McapWriter(path, chunk_size=4096, flush_interval=0.0, background=True)
    ch = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    for i in range(50):
        writer.write(ch, _cdr(i), 10 ** 9 + i)
    assert _wait(lambda: writer.message_count == 50)

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(writer_module.os, 'fsync', full)
    writer.write(ch, _cdr(50), 10 ** 9 + 50)
    assert _wait(lambda: writer.failed is not None)
    monkeypatch.undo()
    assert isinstance(writer.failed, OSError) and writer.failed.errno == errno.ENOSPC
    assert str(path) in str(writer.error)
    assert _wait(lambda: not writer.running)
    with pytest.raises(BagWriteError, match=rf'{path}.*No space left'):
        writer.write(ch, _cdr(51), 10 ** 9 + 51)
    with pytest.raises(BagWriteError, match=str(path)):
        writer.tick()
    writer.close()  # the failure is known already: close only closes
    assert writer.closed
    # what was flushed before the failure stays readable
    got = list(BagReader(path).messages())
    assert len(got) >= 50
    assert [m.log_time_ns for m in got[:50]] == [10 ** 9 + i for i in range(50)]


def test_disk_full_in_the_thread_names_file_and_keeps_data(tmp_path):
    """A file size limit (EFBIG, as a full disk gives ENOSPC) hits the writer thread."""
    path = tmp_path / 'full.mcap'
    script = textwrap.dedent(f'''
        import resource, signal, sys, time
        sys.path[:0] = [{str(ROOT)!r}, {str(ROOT / 'test')!r}]
        from test_bag_damage import _cdr
        from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
        w = Rosbag2McapWriter({str(path)!r}, chunk_size=2048, flush_interval=0.01,
                              background=True)
        ch = w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        error = None
        try:
            for i in range(1000000):
                w.write(ch, _cdr(i), 10 ** 9 + i)
                if i % 100 == 0:
                    time.sleep(0.001)
        except BagWriteError as exc:
            error = exc
        w.close()  # joins the thread (it reports the error before it closes the file)
        print('ERROR', w.message_count, w.running, error)
    ''')
    env = {'PYTHONPATH': str(Path(__file__).parent)}
    proc = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=120, env={**os.environ, **env})
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip()
    assert line.startswith('ERROR') and str(path) in line and 'File too large' in line
    _, written, running = line.split()[:3]
    assert running == 'False'
    reader = BagReader(path)
    got = list(reader.messages())
    assert 0 < len(got) <= int(written)
    assert reader.damage and not reader.complete


@contextlib.contextmanager
def _fsync_held(monkeypatch):
    """Make the writer's fsync wait until released; yield the event set once it is waiting."""
    entered, release = threading.Event(), threading.Event()
    real_fsync = os.fsync

    def held_fsync(fd):
        entered.set()
        release.wait(60.0)
        real_fsync(fd)
    monkeypatch.setattr(writer_module.os, 'fsync', held_fsync)
    try:
        yield entered
    finally:
        release.set()


def test_full_queue_drops_counts_and_never_blocks(tmp_path, monkeypatch):
    path = tmp_path / 'q.mcap'
    writer = Rosbag2McapWriter(path, flush_interval=0.0, background=True, queue_size=10)
    ch = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    with _fsync_held(monkeypatch) as entered:
        writer.write(ch, _cdr(0), 10 ** 9)
        assert entered.wait(20.0)  # the thread is stuck in the fsync after message 0
        accepted = [writer.write(ch, _cdr(i), 10 ** 9 + i) for i in range(1, 16)]
        assert accepted == [True] * 10 + [False] * 5
        assert writer.dropped == 5 and writer.accepted == 11 and writer.pending == 10
    writer.close()
    monkeypatch.undo()
    assert writer.message_count == 11 and writer.pending == 0
    assert [m.log_time_ns for m in BagReader(path, strict=True).messages()] == [
        10 ** 9 + i for i in range(11)]


def test_stuck_thread_does_not_block_close_forever(tmp_path, monkeypatch):
    path = tmp_path / 'stuck.mcap'
    writer = Rosbag2McapWriter(path, flush_interval=0.0, background=True, close_timeout=0.2)
    ch = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    with _fsync_held(monkeypatch) as entered:
        for i in range(5):
            writer.write(ch, _cdr(i), 10 ** 9 + i)
        assert entered.wait(20.0)
        with pytest.raises(BagWriteError, match=rf'{path}.*did not finish within 0.2 s'):
            writer.close()
        assert writer.closed and writer.error is not None
    assert _wait(lambda: not writer.running)


_KILLED = textwrap.dedent('''
    import sys, time
    sys.path[:0] = [{root!r}, {test!r}, {here!r}]
    from test_bag_damage import _cdr
    from orthowrist_ros.bag.writer import Rosbag2McapWriter
    w = Rosbag2McapWriter({path!r}, flush_interval=0.2, background=True)
    ch = w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    for i in range(500):
        w.write(ch, _cdr(i), 10 ** 9 + i, i)
    print('first', flush=True)
    sys.stdin.readline()
    for i in range(500, 800):
        w.write(ch, _cdr(i), 10 ** 9 + i, i)
    print('second', flush=True)
    time.sleep(60)
''')


def test_kill_between_flushes_loses_at_most_what_came_after_the_last_flush(tmp_path):
    path = tmp_path / 'killed.mcap'
    script = _KILLED.format(root=str(ROOT), test=str(ROOT / 'test'),
                            here=str(Path(__file__).parent), path=str(path))
    proc = subprocess.Popen([sys.executable, '-c', script], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def on_disk() -> int:
        try:
            return sum(1 for _ in BagReader(path).messages())
        except (OSError, ValueError):
            return 0
    try:
        assert proc.stdout.readline().strip() == 'first'
        # the time-based flush of the thread alone brings the first 500 to the disk
        assert _wait(lambda: on_disk() == 500)
        proc.stdin.write('go\n')
        proc.stdin.flush()
        assert proc.stdout.readline().strip() == 'second'
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=20)
    finally:
        stop_process(proc, 20.0)
    report = recover(path)
    assert 500 <= report['messages'] <= 800
    got = [m.publish_time_ns for m in BagReader(path, strict=True).messages()]
    assert got == list(range(len(got)))
