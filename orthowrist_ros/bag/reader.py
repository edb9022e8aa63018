"""Read rosbag2 MCAP files record by record, tolerating a truncated or damaged tail.

The reader scans the data section linearly (it needs no summary, so files left by a killed
recorder read up to their last complete chunk). Damage is reported as `BagDamage` naming the
file and the byte offset where it starts: a record running past the end of the file, an invalid
opcode, a chunk whose CRC or compression is wrong (that chunk is skipped and reading goes on
when the record framing is intact). `strict=True` raises `BagFormatError` instead, after the
readable messages have been yielded.
"""

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Tuple, Union

import yaml

from ..errors import BagReadError, OrthowristError

MAGIC = b'\x89MCAP0\r\n'
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x03, 0x04, 0x05, 0x06
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
_KNOWN_OPS = range(0x01, 0x10)
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_MSG_HEAD = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')


class BagFormatError(OrthowristError, ValueError):
    """A bag is not readable as MCAP (or, strict, is damaged); names the file and offset."""

    def __init__(self, path: Union[str, Path], offset: int, reason: str) -> None:
        """Build the message '<path>: <reason> at byte <offset>'."""
        super().__init__(f'{path}: {reason} at byte {offset}')
        self.path = str(path)
        self.offset = offset
        self.reason = reason


@dataclass(frozen=True)
class BagDamage:
    """Where and how a bag is damaged."""

    path: str
    offset: int
    reason: str

    def __str__(self) -> str:
        """Return '<path>: <reason> at byte <offset>'."""
        return f'{self.path}: {self.reason} at byte {self.offset}'


@dataclass(frozen=True)
class Channel:
    """A recorded topic as declared by its MCAP channel and schema."""

    id: int
    topic: str
    type_name: str
    message_encoding: str
    qos_profiles_yaml: str
    type_hash: str
    schema_encoding: str
    definition: str


@dataclass(frozen=True)
class RawMessage:
    """One recorded message: raw CDR bytes with times in ns."""

    channel: Channel
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


class _Corrupt(Exception):
    def __init__(self, offset: int, reason: str) -> None:
        super().__init__(reason)
        self.offset = offset
        self.reason = reason


def _string(buf: bytes, pos: int) -> Tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise struct.error('string past end of record')
    return buf[pos + 4:end].decode('utf-8'), end


def _string_map(buf: bytes, pos: int) -> Tuple[Dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out: Dict[str, str] = {}
    while pos < end:
        key, pos = _string(buf, pos)
        value, pos = _string(buf, pos)
        out[key] = value
    return out, end


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError(f'unsupported chunk compression {compression!r}')


@dataclass
class _State:
    schemas: Dict[int, Tuple[str, str, str]] = field(default_factory=dict)
    channels: Dict[int, Channel] = field(default_factory=dict)
    metadata: Dict[str, Dict[str, str]] = field(default_factory=dict)
    damage: List[BagDamage] = field(default_factory=list)
    complete: bool = False


class BagReader:
    """Iterate the messages of one rosbag2 MCAP file, reporting damage with byte offsets."""

    def __init__(self, path: Union[str, Path], strict: bool = False) -> None:
        """
        Open `path` and check the MCAP magic and header.

        :param path: the .mcap file.
        :param strict: raise BagFormatError on damage (after yielding what precedes it).
        :raises BagFormatError: not an MCAP file, or no ros2 profile header.
        :raises BagReadError: the file does not exist or cannot be read (an OSError).
        """
        self.path = Path(path)
        self.strict = strict
        self._state = _State()
        with self._open() as stream:
            head = stream.read(8)
            if head != MAGIC:
                reason = 'empty file' if not head else 'no MCAP magic'
                raise BagFormatError(self.path, 0, reason)
        self.size = self.path.stat().st_size

    def _open(self):
        try:
            return open(self.path, 'rb')
        except OSError as exc:
            raise BagReadError(self.path, exc) from None

    @property
    def channels(self) -> Dict[int, Channel]:
        """Channels seen so far by the last scan."""
        return dict(self._state.channels)

    @property
    def metadata(self) -> Dict[str, Dict[str, str]]:
        """Metadata records (name -> key/values) seen by the last scan."""
        return dict(self._state.metadata)

    @property
    def damage(self) -> List[BagDamage]:
        """Damage found by the last scan."""
        return list(self._state.damage)

    @property
    def complete(self) -> bool:
        """Whether the last scan reached a DataEnd record (the file was closed properly)."""
        return self._state.complete

    def messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[RawMessage]:
        """Yield the readable messages in file order, optionally only those of `topics`."""
        wanted = None if topics is None else set(topics)
        for message in self._scan():
            if wanted is None or message.channel.topic in wanted:
                yield message
        if self.strict and self._state.damage:
            first = self._state.damage[0]
            raise BagFormatError(first.path, first.offset, first.reason)

    # -- scanning -----------------------------------------------------------------------------
    def _damaged(self, offset: int, reason: str) -> None:
        self._state.damage.append(BagDamage(str(self.path), offset, reason))

    def _scan(self) -> Iterator[RawMessage]:
        self._state = _State()
        with self._open() as stream:
            pos = 8
            stream.seek(pos)
            while True:
                head = stream.read(9)
                if not head:
                    self._damaged(pos, 'file ends before the DataEnd record (not closed)')
                    return
                if len(head) < 9:
                    self._damaged(pos, f'truncated record header ({len(head)} of 9 bytes)')
                    return
                opcode = head[0]
                (length,) = _U64.unpack_from(head, 1)
                if opcode not in _KNOWN_OPS and opcode < 0x80:
                    self._damaged(pos, f'invalid record opcode 0x{opcode:02x}')
                    return
                if pos + 9 + length > self.size:
                    self._damaged(pos, f'truncated record (opcode 0x{opcode:02x}, {length} bytes '
                                       f'declared, {self.size - pos - 9} present)')
                    return
                if opcode == OP_DATA_END:
                    self._state.complete = True
                    return
                if opcode in (OP_CHUNK, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_METADATA):
                    body = stream.read(length)
                    try:
                        if opcode == OP_CHUNK:
                            yield from self._chunk(body, pos)
                        else:
                            message = self._record(opcode, body, pos)
                            if message is not None:
                                yield message
                    except _Corrupt as exc:
                        self._damaged(exc.offset, exc.reason)
                else:
                    stream.seek(length, 1)
                pos += 9 + length

    def _chunk(self, body: bytes, offset: int) -> Iterator[RawMessage]:
        try:
            _, _, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
            compression, p = _string(body, _CHUNK_HEAD.size)
            (n,) = _U64.unpack_from(body, p)
            data = body[p + 8:p + 8 + n]
            if len(data) != n:
                raise _Corrupt(offset, 'chunk records run past the chunk record')
            records = _decompress(compression, data, size)
        except _Corrupt:
            raise
        except Exception as exc:
            raise _Corrupt(offset, f'unreadable chunk ({exc})') from None
        if len(records) != size:
            raise _Corrupt(offset, f'chunk decompresses to {len(records)} bytes, not {size}')
        if crc and zlib.crc32(records) != crc:
            raise _Corrupt(offset, 'chunk CRC mismatch')
        pos = 0
        while pos < len(records):
            if pos + 9 > len(records):
                raise _Corrupt(offset, f'truncated record inside chunk (at {pos} of its data)')
            opcode = records[pos]
            (length,) = _U64.unpack_from(records, pos + 1)
            end = pos + 9 + length
            if end > len(records):
                raise _Corrupt(offset, f'record inside chunk runs past it (at {pos})')
            message = self._record(opcode, records[pos + 9:end], offset)
            if message is not None:
                yield message
            pos = end

    def _record(self, opcode: int, body: bytes, report: int) -> Optional[RawMessage]:
        """Parse one schema/channel/message/metadata record; `report` is the damage offset."""
        state = self._state
        try:
            if opcode == OP_MESSAGE:
                channel_id, seq, log_time, pub_time = _MSG_HEAD.unpack_from(body, 0)
                channel = state.channels.get(channel_id)
                if channel is None:
                    raise _Corrupt(report, f'message on unknown channel {channel_id}')
                return RawMessage(channel, log_time, pub_time, seq, body[_MSG_HEAD.size:])
            if opcode == OP_SCHEMA:
                (schema_id,) = _U16.unpack_from(body, 0)
                name, p = _string(body, 2)
                encoding, p = _string(body, p)
                (n,) = _U32.unpack_from(body, p)
                state.schemas[schema_id] = (name, encoding,
                                            body[p + 4:p + 4 + n].decode('utf-8'))
            elif opcode == OP_CHANNEL:
                channel_id, schema_id = struct.unpack_from('<HH', body, 0)
                topic, p = _string(body, 4)
                encoding, p = _string(body, p)
                meta, _ = _string_map(body, p)
                type_name, schema_encoding, definition = state.schemas.get(schema_id,
                                                                           ('', '', ''))
                state.channels[channel_id] = Channel(
                    channel_id, topic, type_name, encoding,
                    meta.get('offered_qos_profiles', ''), meta.get('topic_type_hash', ''),
                    schema_encoding, definition)
            elif opcode == OP_METADATA:
                name, p = _string(body, 0)
                state.metadata[name], _ = _string_map(body, p)
        except (struct.error, UnicodeDecodeError) as exc:
            raise _Corrupt(report, f'malformed record opcode 0x{opcode:02x} ({exc})') from None
        return None


def rosbag2_metadata(reader: BagReader) -> Optional[dict]:
    """Return the rosbag2 bagfile information of the last scan (written on close)."""
    text = reader.metadata.get('rosbag2', {}).get('serialized_metadata')
    if not text:
        return None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    return data if isinstance(data, dict) else None


def _received(meta: dict) -> Optional[Dict[str, int]]:
    """Return the received count per topic (custom_data `orthowrist.received`).

    {} when the bag has none; None when it has them but they do not parse.
    """
    custom = meta.get('custom_data') or {}
    try:
        received = yaml.safe_load(custom.get('orthowrist.received') or '{}')
    except yaml.YAMLError:
        return None
    if not isinstance(received, dict) or not all(isinstance(v, int)
                                                 for v in received.values()):
        return None
    return {str(k): v for k, v in received.items()}


def _listed(meta: dict) -> Dict[str, int]:
    """Return the messages per topic the rosbag2 metadata lists (written), or {}."""
    listed: Dict[str, int] = {}
    for entry in meta.get('topics_with_message_count') or []:
        try:
            listed[str(entry['topic_metadata']['name'])] = int(entry['message_count'])
        except (KeyError, TypeError, ValueError):
            continue
    return listed


def count_damage(reader: BagReader, counts: Dict[str, int]) -> List[str]:
    """Return one line per topic whose readable messages fall short of what the bag says.

    counts: the readable messages per topic of the last scan of `reader`. A topic is short of
    the count its rosbag2 metadata lists (written, not readable: a damaged chunk), or of what
    the recorder received (custom_data `orthowrist.received`: lost before they were written,
    a full queue or a write error).
    """
    meta = rosbag2_metadata(reader) or {}
    lines = []
    received, listed = _received(meta), _listed(meta)
    if received is None:
        lines.append(f'{reader.path}: the received counts (orthowrist.received) do not parse: '
                     'what the recorder lost is unknown')
        received = {}
    for name in sorted(set(received) | set(listed)):
        have = counts.get(name, 0)
        written = listed.get(name, have)
        if have < written:
            lines.append(f'{reader.path}: {name}: {have} of the {written} messages the bag '
                         f'lists are readable ({written - have} unreadable)')
        if name in received and written < received[name]:
            lines.append(f'{reader.path}: {name}: {written} of {received[name]} received '
                         f'messages recorded ({received[name] - written} lost)')
    return lines


def bag_damage(reader: BagReader, counts: Dict[str, int]) -> List[str]:
    """Every damage of a scanned bag, one line each: the reader's, then count_damage's."""
    return [str(d) for d in reader.damage] + count_damage(reader, counts)


def bag_info(path: Union[str, Path]) -> dict:
    """
    Scan a bag and summarise it.

    :returns: {path, size_bytes, complete, message_count, start_ns, end_ns, duration_s,
        topics: [{name, type, count, first_ns, last_ns, type_hash, qos, received}],
        damage: [{offset, reason, message}], custom_data}.
    """
    reader = BagReader(path)
    counts: Dict[int, int] = {}
    first: Dict[int, int] = {}
    last: Dict[int, int] = {}
    for msg in reader.messages():
        cid = msg.channel.id
        counts[cid] = counts.get(cid, 0) + 1
        if cid not in first or msg.log_time_ns < first[cid]:
            first[cid] = msg.log_time_ns
        if cid not in last or msg.log_time_ns > last[cid]:
            last[cid] = msg.log_time_ns
    meta = rosbag2_metadata(reader) or {}
    custom = meta.get('custom_data') or {}
    received = _received(meta) or {}
    topics = []
    for cid, channel in sorted(reader.channels.items()):
        topics.append({
            'name': channel.topic, 'type': channel.type_name, 'count': counts.get(cid, 0),
            'first_ns': first.get(cid), 'last_ns': last.get(cid),
            'type_hash': channel.type_hash, 'qos': channel.qos_profiles_yaml,
            'received': received.get(channel.topic),
        })
    start = min(first.values()) if first else None
    end = max(last.values()) if last else None
    return {
        'path': str(path), 'size_bytes': reader.size, 'complete': reader.complete,
        'message_count': sum(counts.values()), 'start_ns': start, 'end_ns': end,
        'duration_s': (end - start) * 1e-9 if first else 0.0,
        'topics': topics,
        'damage': [{'offset': d.offset, 'reason': d.reason, 'message': str(d)}
                   for d in reader.damage],
        'custom_data': custom,
    }
