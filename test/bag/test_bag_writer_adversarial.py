"""Rosbag2McapWriter under attack: random call sequences, bad times, races, failing files.

Every file is read back with the project's reader, mcap's and rosbags' and compared message for
message (topic, log time, publish time, bytes) with what `write()` accepted; the writer thread
(`background=True`) and the direct writer must give the same messages.
"""

import errno
import os
import threading
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import example, given, HealthCheck, settings, strategies as st
from mcap.reader import make_reader

from orthowrist_ros.bag import writer as writer_module
from orthowrist_ros.bag.reader import BagReader
from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter

TYPES = ('std_msgs/msg/String', 'sensor_msgs/msg/JointState')
U64 = (1 << 64) - 1
SETTINGS = settings(max_examples=20, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])


def _add(writer: Rosbag2McapWriter, k: int) -> int:
    return writer.add_topic(f'/t{k}', TYPES[k % 2])


def _own(path: Path):
    reader = BagReader(path, strict=True)
    got = [(m.channel.topic, m.log_time_ns, m.publish_time_ns, bytes(m.data))
           for m in reader.messages()]
    assert reader.complete and not reader.damage
    return got


def _mcap(path: Path):
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        got = [(c.topic, m.log_time, m.publish_time, bytes(m.data))
               for _, c, m in reader.iter_messages(log_time_order=False)]
        stream.seek(0)
        stats = make_reader(stream).get_summary().statistics
        stream.seek(0)
        meta = [m for m in make_reader(stream).iter_metadata() if m.name == 'rosbag2']
    assert stats.message_count == len(got)
    info = yaml.safe_load(meta[0].metadata['serialized_metadata'])
    assert info['message_count'] == len(got)
    return got, info


def _rosbags(path: Path, info: dict, bagdir: Path):
    from rosbags.highlevel import AnyReader

    bagdir.mkdir()
    (bagdir / path.name).symlink_to(path)
    (bagdir / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}))
    with AnyReader([bagdir]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def _read_all(path: Path, tmp: Path):
    """The messages in file order, checked to be the same for all three readers."""
    own = _own(path)
    got, info = _mcap(path)
    assert sorted(got) == sorted(own)
    if own:  # rosbags wants a bag with a time range
        assert sorted(_rosbags(path, info, tmp / f'dir_{path.stem}')) == sorted(
            (t, lt, d) for t, lt, _, d in own)
    return own


# -- random call sequences ------------------------------------------------------------------
_TIME = st.one_of(st.integers(0, 3000), st.integers(0, U64), st.sampled_from([0, U64]))
_BAD_TIME = st.sampled_from([-1, -10 ** 9, U64 + 1, 1 << 70])
_DATA = st.one_of(st.binary(max_size=64), st.just(b''),
                  st.integers(10_000, 100_000).map(lambda n: bytes([n % 251]) * n))
_OP = st.one_of(
    st.tuples(st.just('topic'), st.integers(0, 5)),
    st.tuples(st.just('write'), st.integers(0, 5), _DATA, _TIME, st.none() | _TIME),
    st.tuples(st.just('bad'), st.integers(0, 5), _BAD_TIME, st.booleans()),
    st.tuples(st.just('flush')), st.tuples(st.just('tick')))


def _play(path: Path, ops, background: bool, chunk_size: int, flush_interval: float,
          compression: str):
    writer = Rosbag2McapWriter(path, chunk_size=chunk_size, flush_interval=flush_interval,
                               compression=compression, background=background)
    channels, expected = {}, []
    for op in ops:
        if op[0] == 'topic':
            channel = _add(writer, op[1])
            assert channels.setdefault(op[1], channel) == channel
        elif op[0] == 'write':
            _, k, data, log_ns, pub_ns = op
            if k not in channels:
                with pytest.raises(KeyError):
                    writer.write(1000 + k, data, log_ns, pub_ns)
                continue
            assert writer.write(channels[k], data, log_ns, pub_ns)
            expected.append((f'/t{k}', log_ns, log_ns if pub_ns is None else pub_ns, data))
        elif op[0] == 'bad':
            _, k, bad, as_log = op
            channel = channels.get(k) or _add(writer, k)
            channels[k] = channel
            with pytest.raises(ValueError, match='must be in'):
                if as_log:
                    writer.write(channel, b'x', bad)
                else:
                    writer.write(channel, b'x', 5, bad)
        elif op[0] == 'flush':
            writer.flush()
        else:
            writer.tick()
    writer.close()
    assert writer.error is None and writer.dropped == 0
    assert writer.accepted == writer.message_count == len(expected)
    for call in (lambda: writer.write(1, b'', 0), lambda: _add(writer, 99), writer.flush):
        with pytest.raises((BagWriteError, KeyError)):
            call()
    writer.tick()  # no-op once closed
    writer.close()  # idempotent
    return expected


@SETTINGS
@given(ops=st.lists(_OP, max_size=40),
       chunk_size=st.sampled_from([1, 100, 4096, 1 << 30]),
       flush_interval=st.sampled_from([0.0, 0.002, 100.0]),
       compression=st.sampled_from(['none', 'lz4', 'zstd']))
def test_random_calls_read_back_the_same_with_and_without_thread(
        tmp_path_factory, ops, chunk_size, flush_interval, compression):
    tmp = tmp_path_factory.mktemp('ops')
    files = {}
    for background in (False, True):
        path = tmp / f'bg{int(background)}.mcap'
        expected = _play(path, ops, background, chunk_size, flush_interval, compression)
        files[background] = _read_all(path, tmp)
        assert files[background] == expected
    assert files[True] == files[False]


def test_bad_times_are_rejected_and_leave_the_file_intact(tmp_path):
    """A negative or > uint64 time used to corrupt the chunk (direct) or end the recording
    (thread), losing what was queued; now ValueError, and the recording goes on."""
    for background in (False, True):
        path = tmp_path / f'bad{int(background)}.mcap'
        writer = Rosbag2McapWriter(path, background=background, compression='none')
        ch = _add(writer, 0)
        assert writer.write(ch, b'a', 10)
        for log_ns, pub_ns in ((-1, None), (U64 + 1, None), (5, -5), (5, U64 + 1)):
            with pytest.raises(ValueError, match='must be in'):
                writer.write(ch, b'b', log_ns, pub_ns)
        with pytest.raises(TypeError):
            writer.write(ch, b'b', 1.5)
        with pytest.raises(TypeError):
            writer.write(ch, 'not bytes', 11)
        assert writer.write(ch, bytearray(b'c'), 12, U64)
        writer.close()
        assert writer.error is None and writer.accepted == writer.message_count == 2
        assert _read_all(path, tmp_path) == [('/t0', 10, 10, b'a'), ('/t0', 12, U64, b'c')]


def test_a_bytearray_changed_after_write_is_recorded_as_it_was(tmp_path):
    path = tmp_path / 'mutable.mcap'
    writer = Rosbag2McapWriter(path, background=True, flush_interval=100.0)
    ch = _add(writer, 0)
    data = bytearray(b'before')
    writer.write(ch, data, 1)
    data[:] = b'after!'
    writer.close()
    assert [m[3] for m in _own(path)] == [b'before']


class _CloseWhileWriting:
    """A queue_size whose comparison runs close() in another thread, in the middle of write()."""

    def __init__(self, writer: Rosbag2McapWriter) -> None:
        self.writer, self.close_error = writer, None

    def __le__(self, other: int) -> bool:  # `len(queue) >= queue_size`
        def close():
            try:
                self.writer.close()
            except BaseException as exc:  # noqa: B902 (reported by the test)
                self.close_error = exc
        closer = threading.Thread(target=close)
        closer.start()
        closer.join(20.0)
        return False


def test_write_racing_close_is_written_or_refused_never_silently_lost(tmp_path):
    path = tmp_path / 'race.mcap'
    writer = Rosbag2McapWriter(path, background=True, flush_interval=100.0)
    ch = _add(writer, 0)
    assert writer.write(ch, b'first', 1)
    writer.queue_size = _CloseWhileWriting(writer)
    # close() runs to its end inside write(), before the message is queued: it is refused.
    with pytest.raises(BagWriteError, match='closed'):
        writer.write(ch, b'racing', 2)
    assert writer.queue_size.close_error is None and writer.closed and not writer.running
    want = [b'first']
    assert writer.accepted == writer.message_count == len(want)
    assert [m[3] for m in _read_all(path, tmp_path)] == want


def test_writes_from_threads_racing_close(tmp_path):
    """Every write that returned True is in the file; the others raised BagWriteError."""
    path = tmp_path / 'threads.mcap'
    # A queue longer than all the producers can write: nothing is dropped, whatever the GIL.
    writer = Rosbag2McapWriter(path, background=True, flush_interval=0.001, chunk_size=512,
                               queue_size=500_000)
    channels = [_add(writer, k) for k in range(4)]
    accepted = [[] for _ in channels]
    start = threading.Barrier(len(channels) + 1)

    def produce(k):
        start.wait()
        for i in range(100_000):
            try:
                if writer.write(channels[k], i.to_bytes(4, 'little'), i):
                    accepted[k].append(i)
            except BagWriteError:
                return
    threads = [threading.Thread(target=produce, args=(k,)) for k in range(len(channels))]
    for thread in threads:
        thread.start()
    start.wait()
    deadline = time.monotonic() + 20.0  # a failure bound: producers that all stopped early
    while (sum(map(len, accepted)) < 2000 and any(t.is_alive() for t in threads)
           and time.monotonic() < deadline):
        threading.Event().wait(0.001)
    writer.close()
    for thread in threads:
        thread.join(20.0)
    got = _own(path)
    for k, ch in enumerate(channels):
        mine = [int.from_bytes(d, 'little') for t, _, _, d in got if t == f'/t{k}']
        assert mine == accepted[k]
    assert writer.message_count == sum(map(len, accepted)) and writer.dropped == 0


# -- a file that fails ----------------------------------------------------------------------
class _FailingFile:
    """The real file, but `method` raises ENOSPC from its `at`-th call on (a full disk)."""

    def __init__(self, real, method: str, at: int) -> None:
        self.real, self.method, self.at, self.calls = real, method, at, 0

    def _maybe_fail(self, method: str) -> None:
        if method == self.method:
            self.calls += 1
            if self.calls >= self.at:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        self._maybe_fail('write')
        return self.real.write(data)

    def flush(self) -> None:
        self._maybe_fail('flush')
        self.real.flush()

    def fileno(self) -> int:
        self._maybe_fail('fileno')
        return self.real.fileno()

    def tell(self) -> int:
        return self.real.tell()

    def close(self) -> None:
        self.real.close()


@SETTINGS
@given(method=st.sampled_from(['write', 'flush', 'fileno']), at=st.integers(1, 60),
       background=st.booleans(), n=st.integers(0, 80),
       flush_every=st.sampled_from([1, 7, 1000]))
@example(method='fileno', at=1, background=False, n=0, flush_every=1)  # fileno() unguarded
@example(method='fileno', at=3, background=False, n=5, flush_every=1000)  # ... in close()
@example(method='write', at=9, background=True, n=40, flush_every=7)
@example(method='write', at=4, background=False, n=40, flush_every=1000)  # chunk, no index
def test_disk_full_at_any_call_stops_reports_and_keeps_what_was_flushed(
        tmp_path_factory, monkeypatch, method, at, background, n, flush_every):
    tmp = tmp_path_factory.mktemp('enospc')
    path = tmp / 'f.mcap'
    opened = []

    def failing_open(file, mode='r', *args, **kwargs):
        opened.append(_FailingFile(open(file, mode, *args, **kwargs), method, at))
        return opened[-1]
    monkeypatch.setattr(writer_module, 'open', failing_open, raising=False)
    try:
        writer = Rosbag2McapWriter(path, chunk_size=300, flush_interval=100.0,
                                   background=background, close_timeout=20.0)
    except BagWriteError as exc:
        assert exc.errno == errno.ENOSPC and str(path) in str(exc)
        assert opened[0].real.closed  # the handle is not leaked
        return
    finally:
        monkeypatch.undo()
    ch = _add(writer, 0)
    accepted, flushed, error, tried = [], 0, None, None
    try:
        for i in range(n):
            tried = i
            writer.write(ch, b'%d' % i * 20, 10 ** 9 + i)
            accepted.append(i)
            if i % flush_every == flush_every - 1:
                writer.flush()
                if not background:
                    flushed = len(accepted)
            writer.tick()
        writer.close()
    except BagWriteError as exc:
        error = exc
        writer.close()  # after a failure close only closes the file (and never raises again)
    assert writer.closed and not writer.running and opened[0].real.closed
    if error is None and writer.error is not None:
        error = writer.error
    if error is not None:
        assert str(path) in str(error) and 'No space left' in str(error)
        assert writer.failed.errno == errno.ENOSPC
    reader = BagReader(path)
    got = [int(m.data[:len(m.data) // 20]) for m in reader.messages()]
    # a prefix of what was accepted, at least what a returned direct flush() wrote; the
    # message whose write() raised may be in the file too (its chunk was written, the
    # indexes after it failed)
    if len(got) > len(accepted) and not background:
        assert got[-1] == tried and tried not in accepted
        got.pop()
    assert got == accepted[:len(got)] and len(got) >= flushed
    if error is None:
        assert got == accepted and reader.complete and not reader.damage
