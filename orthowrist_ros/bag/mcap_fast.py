"""The mcap library's Writer made cheaper per message and bounded in memory (speed_up).

The same bytes as mcap writes them: a chunk builder and message index with fewer Python
calls per message, and the chunk index list (held until the summary) spilled to an unnamed
file beside the bag instead of held as objects.
"""

import struct
import tempfile
from typing import Any

from mcap._chunk_builder import ChunkBuilder
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Message, MessageIndex
from mcap.writer import Writer

# A Message record up to its data: opcode, length, channel id, sequence, log and publish time.
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
# The same up to the record list of a MessageIndex record: opcode, length, channel id, length.
_INDEX_HEAD = struct.Struct('<BQHI')


class _MessageIndex(MessageIndex):
    """MessageIndex writing its records with one struct.pack (mcap's: two calls per message)."""

    def write(self, stream) -> None:
        flat = [value for record in self.records for value in record]
        stream.write(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 8 * len(flat), self.channel_id,
                                      8 * len(flat)))
        stream.write(struct.pack(f'<{len(flat)}Q', *flat))


class ChunkBuilderFast(ChunkBuilder):
    """mcap's ChunkBuilder writing the same bytes with fewer Python calls per message.

    It also makes the writer thread hold the GIL for shorter stretches.
    """

    def add_message(self, message: Message) -> None:
        log_time = message.log_time
        if self.num_messages == 0:
            self.message_start_time = log_time
        elif log_time < self.message_start_time:
            self.message_start_time = log_time
        if log_time > self.message_end_time:
            self.message_end_time = log_time
        index = self.message_indices.get(message.channel_id)
        if index is None:
            index = self.message_indices[message.channel_id] = _MessageIndex(
                channel_id=message.channel_id, records=[])
        buffer = self.record_writer._buffer
        index.records.append((log_time, buffer.tell()))
        self.num_messages += 1
        data = message.data
        buffer.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), message.channel_id,
                                        message.sequence, log_time, message.publish_time))
        buffer.write(data)


class ChunkIndexRecords:
    """mcap's list of chunk indexes, spilled as their records' bytes to an unnamed file.

    The Writer holds one ChunkIndex per chunk until close, for the summary section: a Python
    object each (with a dict of its channels' message index offsets), a chunk every
    `flush_interval`, so a recording's memory grew with its length. Here each record (its
    MCAP bytes: 73, 10 per channel and the compression's name) goes to an unnamed temporary
    file beside the bag as it comes and is read back in blocks for the summary: bounded
    memory whatever the length. The Writer only appends and, for the summary, iterates
    writing each.
    """

    BLOCK = 1 << 16  # bytes read back at a time

    def __init__(self, spill) -> None:
        self._file = spill
        self._count = 0

    def append(self, index: Any) -> None:
        builder = RecordBuilder()
        index.write(builder)
        self._file.write(builder.end())
        self._count += 1

    def __len__(self) -> int:
        return self._count

    def __iter__(self):
        self._file.flush()
        self._file.seek(0)
        while True:
            block = self._file.read(self.BLOCK)
            if not block:
                return
            yield _RawRecords(block)

    def close(self) -> None:
        self._file.close()


class _RawRecords:
    """Serialized records written as they are (what the Writer calls .write on)."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def write(self, builder: RecordBuilder) -> None:
        builder.write(self.data)


def speed_up(writer: Writer, directory: str) -> None:
    """Give `writer` the faster chunk builder and the chunk index list spilled to a file.

    Each only when this mcap version has the attribute replaced, as the type it replaces; the
    spill file in `directory` (the bag's), else none when it cannot be made there.
    """
    if type(getattr(writer, '_Writer__chunk_builder', None)) is ChunkBuilder \
            and hasattr(ChunkBuilder(), 'record_writer'):
        writer._Writer__chunk_builder = ChunkBuilderFast()
    if getattr(writer, '_Writer__chunk_indices', None) == []:
        try:
            spill = tempfile.TemporaryFile(dir=directory)
        except OSError:
            return
        writer._Writer__chunk_indices = ChunkIndexRecords(spill)
