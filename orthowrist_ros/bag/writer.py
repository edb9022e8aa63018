"""Rosbag2McapWriter: raw CDR messages into a rosbag2-compatible (Jazzy) MCAP file.

The file has the header profile `ros2`, one `ros2msg` schema per type in rosbag2's dependency
layout, one `cdr` channel per topic with `offered_qos_profiles` and `topic_type_hash` metadata,
chunked messages with message indexes, and on close the `rosbag2` metadata record
(`serialized_metadata`) and the summary.

Durability: a chunk is closed when it exceeds `chunk_size` bytes or when `flush_interval`
seconds have passed since the last flush (checked on every write and by `tick()`); a flush
writes the chunk and its message indexes and fsyncs the file. After a crash the file is readable
up to its last complete chunk, so at most `flush_interval` s (or one chunk) of data is lost.

With `background=True` a writer thread owns the mcap Writer and the file: `write()` and
`add_topic()` only append to a bounded queue (never blocking; a message that finds the queue
full is dropped and counted in `dropped`), and the thread adds the queued messages every
`POLL_S` s, closes chunks, flushes and fsyncs as above, and on `close()` writes the metadata
record and the summary. A crash then also loses what is still queued (at most `POLL_S` s when
the thread keeps up). A write error stops the thread; the next `write()` or `tick()` raises it.
`close()` waits at most `close_timeout` s for the thread and raises BagWriteError if it is
still running (stuck in a write or an fsync); the thread, a daemon, then keeps the file.

What the writer counts as written is what the file holds. A write error (a full disk, a file
size limit) leaves the file as it was after the last chunk or flush handed to it whole: it is
cut back to there, and `counts()` / `message_count` go back to what it held then, so they equal
what a reader finds in the file afterwards. Each flush also checks that the file is still at
`path` (not removed, its directory not removed, not replaced): a file that is gone is a write
error too, and then nothing of it is written (counts 0). With `exclusive` the file is created
with O_EXCL: a path that exists is refused, so two writers never share one file.
"""

import errno
import operator
import os
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Deque, Dict, Optional, Tuple, Union

import yaml
from mcap.writer import CompressionType, Writer

from . import qos as qos_yaml
from .mcap_fast import ChunkIndexRecords, speed_up
from .metadata import bagfile_information
from .schema import full_definition, type_hash as installed_type_hash
from ..errors import InputError, OrthowristError

LIBRARY = 'orthowrist_ros rosbag2-mcap writer'
_COMPRESSION = {'none': CompressionType.NONE, 'lz4': CompressionType.LZ4,
                'zstd': CompressionType.ZSTD}
# Seconds between two looks of the writer thread at its queue.
POLL_S = 0.01
# Queue items the thread adds before it pauses for _PAUSE_S: a waiting executor thread takes
# the GIL then, instead of after the interpreter's switch interval (sys.getswitchinterval)
# when the thread has a backlog to write (`orthowrist bench pipeline --record` measures it).
_BATCH = 64
_PAUSE_S = 0.0001
# Queue items: (channel_id, data, log_time_ns, publish_time_ns) for a message; channel id 0
# marks a call (0, function, args, expected result) that must run in order with the messages.
_CALL = 0
_Item = Tuple[Any, Any, Any, Any]
# MCAP times are uint64 ns.
_U64 = (1 << 64) - 1


def _checked_time(value: Any, name: str) -> int:
    """Return `value` as an int in MCAP's uint64 ns range; InputError/TypeError otherwise."""
    value = operator.index(value)
    if not 0 <= value <= _U64:
        raise InputError(f'{name} must be in [0, 2**64) ns, got {value}')
    return value


class BagWriteError(OrthowristError, OSError):
    """Writing the bag failed (unwritable path, full disk, ...); the message names the file."""

    def __str__(self) -> str:
        """Return the message alone (it names the file), not OSError's '[Errno n] ...' form."""
        return self.strerror if self.strerror else super().__str__()


@dataclass
class TopicRecord:
    """One recorded topic: its rosbag2 topic metadata and its message count."""

    name: str
    type_name: str
    qos_profiles_yaml: str
    type_hash: str
    channel_id: int
    written: int = 0
    # written as of the last flush to the file that succeeded (what the file holds)
    in_file: int = 0


@dataclass
class _Span:
    first_ns: Optional[int] = None
    last_ns: Optional[int] = None
    count: int = 0


class Rosbag2McapWriter:
    """Write raw CDR messages to `path` in the rosbag2 MCAP layout."""

    def __init__(self, path: Union[str, Path], chunk_size: int = 1024 * 1024,
                 flush_interval: float = 0.5, compression: str = 'zstd',
                 clock: Callable[[], float] = time.monotonic, background: bool = False,
                 queue_size: int = 100_000, close_timeout: float = 10.0,
                 exclusive: bool = False) -> None:
        """
        Open `path` (truncating it, or with `exclusive` creating it) and write the MCAP header.

        The header is fsynced at once.

        :param path: output .mcap file; its directory must exist.
        :param chunk_size: uncompressed chunk size in bytes after which a chunk is closed.
        :param flush_interval: seconds after which the open chunk is closed, the file flushed and
            fsynced; 0 flushes after every message.
        :param compression: chunk compression, 'zstd', 'lz4' or 'none'.
        :param clock: monotonic clock in seconds used for the flush interval.
        :param background: write from a thread of its own (see the module docstring).
        :param queue_size: with `background`, messages the queue holds at most.
        :param close_timeout: with `background`, seconds `close()` waits for the thread.
        :param exclusive: create the file (O_EXCL): a path that exists is refused (errno
            EEXIST) instead of written over.
        :raises BagWriteError: the file cannot be created or written, or it exists and
            `exclusive` is set.
        """
        if chunk_size <= 0:
            raise InputError(f'chunk_size must be positive, got {chunk_size}')
        if flush_interval < 0:
            raise InputError(f'flush_interval must be >= 0 s, got {flush_interval}')
        if compression not in _COMPRESSION:
            raise InputError(f'compression must be one of {sorted(_COMPRESSION)}')
        if queue_size <= 0:
            raise InputError(f'queue_size must be positive, got {queue_size}')
        self.path = Path(path)
        self.flush_interval = float(flush_interval)
        self.queue_size = int(queue_size)
        self.close_timeout = float(close_timeout)
        self._clock = clock
        self._topics: Dict[str, TopicRecord] = {}
        self._by_channel: Dict[int, TopicRecord] = {}
        self._schemas: Dict[str, int] = {}
        self._span = _Span()
        self._closed = False
        self._failed: Optional[BaseException] = None
        self._error: Optional[BagWriteError] = None
        self._queue: Deque[_Item] = deque()
        self._accepted = 0
        self._dropped = 0
        self._unflushed = False
        self._thread: Optional[threading.Thread] = None
        self._stop = threading.Event()
        self._custom_data: Optional[Dict[str, str]] = None
        # what the last flush that succeeded left in the file: its size and message count
        self._file_end = 0
        self._file_count = 0
        self._gone = False
        self._absolute = os.path.abspath(self.path)
        try:
            self._stream = open(self.path, 'xb' if exclusive else 'wb')
        except FileExistsError:
            raise BagWriteError(errno.EEXIST, f'cannot create bag {self.path}: it exists (a bag '
                                'is never written over)', str(self.path)) from None
        except OSError as exc:
            raise BagWriteError(exc.errno, f'cannot create bag {self.path}: {exc.strerror}',
                                str(self.path)) from None
        try:
            self._identity = self._file_identity()
        except OSError:
            self._identity = None
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=_COMPRESSION[compression])
        speed_up(self._writer, os.path.dirname(self._absolute))
        # the mcap Writer's statistics: its chunk count tells when add_message closed a chunk
        self._stats = getattr(self._writer, '_Writer__statistics', None)
        self._chunks = 0
        try:
            self._guard(self._writer.start, 'ros2', LIBRARY)
            self.flush()
        except BagWriteError:
            try:
                self._stream.close()
            except OSError:
                pass
            raise
        if background:
            self._thread = threading.Thread(target=self._run, name=f'bag writer {self.path.name}',
                                            daemon=True)
            self._thread.start()

    # -- errors -------------------------------------------------------------------------------
    def _guard(self, func: Callable, *args, **kwargs):
        self._check()
        try:
            return func(*args, **kwargs)
        except OSError as exc:
            self._roll_back()
            self._set_failed(exc)
            raise self._error from None

    def _check(self) -> None:
        if self._error is not None:
            raise BagWriteError(f'bag {self.path} is no longer writable: {self._failed}')
        if self._closed:
            raise BagWriteError(f'bag {self.path} is closed')

    def _file_identity(self) -> Tuple[int, int]:
        st = os.stat(self._absolute)
        return st.st_dev, st.st_ino

    def _check_in_place(self) -> None:
        """Raise OSError when the file is no longer at `path` (removed, or replaced)."""
        if self._identity is None:
            return
        try:
            identity = self._file_identity()
        except FileNotFoundError:
            identity = None
        if identity != self._identity:
            self._gone = True
            raise OSError(errno.ENOENT, 'the file is gone (removed, its directory removed, or '
                                        'replaced): nothing of it is left at that path')

    def _mark_in_file(self) -> None:
        """After a flush to the file that succeeded: the file holds what was written so far."""
        self._file_end = self._stream.tell()
        self._file_count = self._span.count
        if self._stats is not None:
            # (a flush closes the open chunk too: the next message is in a new one)
            self._chunks = self._stats.chunk_count
        for record in self._topics.values():
            record.in_file = record.written

    def _roll_back(self) -> None:
        """After a write error: count only what the last flush that succeeded left in the file.

        (The file itself is cut back to that flush once it is closed, `_cut_back`.) A file that
        is gone holds nothing.
        """
        if self._gone:
            self._file_count = 0
            for record in self._topics.values():
                record.in_file = 0
        self._span.count = self._file_count
        for record in self._topics.values():
            record.written = record.in_file

    def _close_stream(self) -> None:
        """Close the file; after a write error, cut it back to the last flush that succeeded."""
        try:
            self._stream.close()
        except OSError:
            pass
        indices = getattr(self._writer, '_Writer__chunk_indices', None)
        if isinstance(indices, ChunkIndexRecords):
            indices.close()
        if self._error is None or self._gone:
            return
        # by path, once closed (closing may still write what the file object buffered), and
        # only while the path is still this file
        try:
            if self._file_identity() == self._identity \
                    and os.stat(self._absolute).st_size > self._file_end:
                os.truncate(self._absolute, self._file_end)
        except OSError:
            pass

    def _set_failed(self, exc: BaseException) -> None:
        if isinstance(exc, OSError) and exc.errno is not None:
            error = BagWriteError(exc.errno, f'writing bag {self.path} failed: {exc.strerror}',
                                  str(self.path))
        else:
            detail = exc if isinstance(exc, OSError) else repr(exc)
            error = BagWriteError(f'writing bag {self.path} failed: {detail}')
        self._failed = exc
        self._error = error

    @property
    def failed(self) -> Optional[BaseException]:
        """The exception (an OSError but for a bug) that made the bag unwritable, or None."""
        return self._failed

    @property
    def error(self) -> Optional[BagWriteError]:
        """The BagWriteError naming the file for `failed`, or None."""
        return self._error

    # -- topics and messages ------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos_profiles_yaml: str = '',
                  type_hash: Optional[str] = None, definition: Optional[str] = None) -> int:
        """
        Register a topic (idempotent per name) and return its channel id.

        :param name: fully qualified topic name.
        :param type_name: 'pkg/msg/Type'.
        :param qos_profiles_yaml: offered_qos_profiles YAML (see `qos.dump_profiles`).
        :param type_hash: RIHS01 hash; looked up from the installed .json when None.
        :param definition: ros2msg schema text; built from the installed .msg files when None.
        """
        if name in self._topics:
            return self._topics[name].channel_id
        if qos_profiles_yaml:
            qos_yaml.parse_profiles(qos_profiles_yaml)
        if type_hash is None:
            type_hash = installed_type_hash(type_name)
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            text = full_definition(type_name) if definition is None else definition
            # the mcap Writer numbers schemas and channels 1, 2, ... in registration order
            schema_id = self._call(len(self._schemas) + 1, self._writer.register_schema,
                                   type_name, 'ros2msg', text.encode('utf-8'))
            self._schemas[type_name] = schema_id
        channel_id = self._call(
            len(self._by_channel) + 1, self._writer.register_channel, name, 'cdr', schema_id,
            {'offered_qos_profiles': qos_profiles_yaml, 'topic_type_hash': type_hash})
        record = TopicRecord(name, type_name, qos_profiles_yaml, type_hash, channel_id)
        self._topics[name] = record
        self._by_channel[channel_id] = record
        return channel_id

    def _call(self, expected: int, func: Callable, *args) -> int:
        """Run `func(*args)` (returning `expected`) now, or queue it for the thread."""
        if self._thread is None:
            got = self._guard(func, *args)
            if got != expected:
                raise RuntimeError(f'mcap Writer returned id {got}, expected {expected}')
            return got
        self._check()
        # never dropped: the messages after it need it
        self._queue.append((_CALL, func, args, expected))
        return expected

    def write(self, channel_id: int, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> bool:
        """
        Append one serialised message (with `background`: queue it).

        :param channel_id: from `add_topic`.
        :param data: CDR bytes.
        :param log_time_ns: receive time in ns.
        :param publish_time_ns: header stamp in ns; the receive time when None.
        :returns: False when the queue was full and the message dropped (counted in `dropped`).
        :raises BagWriteError: the file cannot be written (the message is not counted).
        :raises InputError: a time is outside MCAP's uint64 ns (the message is not counted).
        :raises TypeError: `data` is not bytes-like, or a time is not an integer.
        """
        if channel_id not in self._by_channel:
            raise KeyError(f'no channel {channel_id} in bag {self.path}')
        # checked here, not in the mcap Writer: there a bad value corrupts the chunk (or, in
        # the thread, ends the recording)
        if not (log_time_ns.__class__ is int and 0 <= log_time_ns <= _U64):
            log_time_ns = _checked_time(log_time_ns, 'log_time_ns')
        if publish_time_ns is not None and not (
                publish_time_ns.__class__ is int and 0 <= publish_time_ns <= _U64):
            publish_time_ns = _checked_time(publish_time_ns, 'publish_time_ns')
        if data.__class__ is not bytes:
            data = memoryview(data).tobytes()  # TypeError for a str; a copy of a bytearray
        if self._thread is None:
            self._guard(self._add, (channel_id, data, log_time_ns, publish_time_ns))
            if self._clock() - self._last_flush >= self.flush_interval:
                self.flush()
            return True
        if self._error is not None or self._closed:
            self._check()
        queue = self._queue
        if len(queue) >= self.queue_size:
            self._dropped += 1
            return False
        item = (channel_id, data, log_time_ns, publish_time_ns)
        queue.append(item)
        if self._closed:
            # close() (another thread) ran since the check: the thread may have ended without
            # this message; take it back unless the thread took it
            try:
                queue.remove(item)
            except ValueError:
                pass
            else:
                self._check()
        self._accepted += 1
        return True

    def _add(self, item: _Item) -> None:
        channel_id, data, log_time_ns, publish_time_ns = item
        record = self._by_channel[channel_id]
        self._writer.add_message(channel_id, log_time_ns, data,
                                 log_time_ns if publish_time_ns is None else publish_time_ns,
                                 record.written)
        self._unflushed = True
        record.written += 1
        span = self._span
        span.count += 1
        if span.first_ns is None or log_time_ns < span.first_ns:
            span.first_ns = log_time_ns
        if span.last_ns is None or log_time_ns > span.last_ns:
            span.last_ns = log_time_ns
        stats = self._stats
        if stats is not None and stats.chunk_count != self._chunks:
            # the message closed a chunk (chunk_size): hand it to the file now, so that a
            # later write error keeps it (the file is cut back to the last such point)
            self._stream.flush()
            self._mark_in_file()

    def tick(self) -> None:
        """
        Flush if `flush_interval` s have passed since the last flush (call periodically).

        With `background` the thread flushes by itself; this only reports its failure.

        :raises BagWriteError: the bag is no longer writable.
        """
        if self._error is not None:
            self._check()
        if self._thread is None and not self._closed \
                and self._clock() - self._last_flush >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk, write it with its message indexes and fsync the file.

        With `background` the thread does it at its next look at the queue.
        """
        if self._thread is not None:
            self._check()
            self._last_flush = float('-inf')
            return
        self._flush_now()

    def _flush_now(self) -> None:
        self._guard(self._writer.flush)
        self._guard(self._fsync)
        self._guard(self._check_in_place)
        self._mark_in_file()
        self._unflushed = False
        self._last_flush = self._clock()

    def _fsync(self) -> None:
        # fileno() inside the guard too: its OSError is a write error like fsync's
        os.fsync(self._stream.fileno())

    # -- the writer thread --------------------------------------------------------------------
    def _run(self) -> None:
        """Add what is queued every POLL_S s, flush every flush_interval s; finish on close."""
        queue, add, clock = self._queue, self._add, self._clock
        try:
            while True:
                stopping = self._stop.wait(POLL_S)
                batch = 0
                while True:
                    try:
                        item = queue.popleft()
                    except IndexError:
                        break
                    batch += 1
                    if batch == _BATCH:
                        batch = 0
                        time.sleep(_PAUSE_S)
                    if item[0] == _CALL:
                        _, func, args, expected = item
                        got = func(*args)
                        if got != expected:
                            raise RuntimeError(f'mcap Writer returned id {got}, '
                                               f'expected {expected}')
                    else:
                        add(item)
                    if clock() - self._last_flush >= self.flush_interval:
                        self._sync()
                if stopping:
                    self._finish()
                    return
                if clock() - self._last_flush >= self.flush_interval:
                    self._sync()
        except BaseException as exc:  # reported by write(), tick() and close()
            self._roll_back()  # before the error shows: counts exact once it does
            self._set_failed(exc)
        finally:
            self._close_stream()

    def _sync(self) -> None:
        """Flush and fsync in the thread (the file only when something was added)."""
        if self._unflushed:
            self._writer.flush()
            os.fsync(self._stream.fileno())
            self._check_in_place()
            self._mark_in_file()
            self._unflushed = False
        else:
            self._check_in_place()
        self._last_flush = self._clock()

    def _finish(self) -> None:
        text = yaml.safe_dump(self.bagfile_information(self._custom_data),
                              default_flow_style=False, sort_keys=False)
        self._writer.add_metadata('rosbag2', {'serialized_metadata': text})
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._check_in_place()
        self._mark_in_file()

    # -- summary ------------------------------------------------------------------------------
    @property
    def topics(self) -> Dict[str, TopicRecord]:
        """Registered topics by name."""
        return dict(self._topics)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._span.count

    @property
    def accepted(self) -> int:
        """Messages `write()` took (with `background`: queued, written or not)."""
        return self._span.count if self._thread is None else self._accepted

    @property
    def running(self) -> bool:
        """Whether the writer thread is alive (messages queued may still be written)."""
        return self._thread is not None and self._thread.is_alive()

    @property
    def pending(self) -> int:
        """Messages queued and not written yet; 0 once the thread ended (or without one)."""
        return max(self._accepted - self._span.count, 0) if self.running else 0

    @property
    def dropped(self) -> int:
        """Messages `write()` dropped because the queue was full."""
        return self._dropped

    def counts(self) -> Dict[str, int]:
        """Messages written per topic."""
        return {name: t.written for name, t in self._topics.items()}

    def bagfile_information(self, custom_data: Optional[Dict[str, str]] = None) -> dict:
        """Return the rosbag2 bagfile information (metadata.yaml content) for what was written."""
        span = self._span
        return bagfile_information(self.path.name, span.first_ns or 0,
                                   (span.last_ns - (span.first_ns or 0)) if span.count else 0,
                                   span.count, self._topics.values(), custom_data)

    def close(self, custom_data: Optional[Dict[str, str]] = None) -> None:
        """
        Write the rosbag2 metadata record and the summary, fsync and close; idempotent.

        With `background` the thread writes what is queued first; close waits for it at most
        `close_timeout` s. After a write failure only the file handle is closed: what was
        flushed stays readable.

        :raises BagWriteError: the end could not be written, or the thread did not finish.
        """
        if self._closed:
            return
        if self._thread is not None:
            failed_before = self._error is not None
            self._custom_data = custom_data
            self._closed = True
            self._stop.set()
            self._thread.join(self.close_timeout)
            if self._thread.is_alive():
                # the thread still owns the file: leave it to the thread (a daemon)
                self._set_failed(TimeoutError(
                    f'the writer thread did not finish within {self.close_timeout:g} s, '
                    f'{self._accepted - self._span.count} queued messages not written'))
                raise self._error
            if self._error is not None and not failed_before:
                raise self._error
            return
        try:
            if self._failed is None:
                text = yaml.safe_dump(self.bagfile_information(custom_data),
                                      default_flow_style=False, sort_keys=False)
                self._guard(self._writer.add_metadata, 'rosbag2', {'serialized_metadata': text})
                self._guard(self._writer.finish)
                self._guard(self._stream.flush)
                self._guard(self._fsync)
                self._guard(self._check_in_place)
                self._mark_in_file()
        finally:
            self._closed = True
            self._close_stream()

    @property
    def closed(self) -> bool:
        """Whether close() ran."""
        return self._closed

    def __enter__(self) -> 'Rosbag2McapWriter':
        """Use as a context manager; closes on exit."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the bag."""
        self.close()
