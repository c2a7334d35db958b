"""A lean MCAP file writer for the episode log (mcap_log.EpisodeLogWriter): the same file
as mcap's `Writer` makes (chunked, zstd, message indexes, the summary with statistics and
chunk, attachment and metadata indexes, CRCs), with messages added in batches.

mcap's Writer builds a `Message` record object per message and writes its five fields
one `struct.pack` and one buffer write at a time, then updates the chunk's index and the
statistics field by field: ~50 µs a message on this machine, most of what logging cost
(docs/LOGS.md). Here a message is one `struct.pack` of its 31-byte record header added to
the chunk's bytearray, its index entry and counts kept in lists; every other record
(header, schema, channel, chunk, indexes, summary, footer) is written by mcap's own record
classes, so the format is theirs.
"""

import struct
import zlib
from collections import defaultdict
from collections.abc import Iterable
from typing import IO, Any

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MCAP_MAGIC = b"\x89MCAP0\r\n"
# opcode, record length, channel id, sequence, log time, publish time (then the data)
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS_BYTES = 2 + 4 + 8 + 8

# A message to add: (channel id, log time ns, publish time ns, serialized data).
McapMessage = tuple[int, int, int, bytes]


class McapFileWriter:
    """Writes an MCAP file to `stream` (see the module): start(), register_schema,
    register_channel, add_messages (batches), flush() (closes the chunk in progress and
    flushes the stream: what is written is readable after a crash), add_attachment,
    add_metadata, finish()."""

    def __init__(self, stream: IO[bytes], chunk_size: int = 1 << 20) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._records = RecordBuilder()
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start_ns = 0
        self._chunk_end_ns = 0
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._statistics = Statistics(
            attachment_count=0,
            channel_count=0,
            channel_message_counts=defaultdict(int),
            chunk_count=0,
            message_count=0,
            message_end_time=0,
            message_start_time=0,
            metadata_count=0,
            schema_count=0,
        )
        self._compressor = zstandard.ZstdCompressor()

    def _write_records(self) -> None:
        self._stream.write(self._records.end())  # type: ignore[no-untyped-call]

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MCAP_MAGIC)
        Header(profile, library).write(self._records)
        self._write_records()

    def _add_to_chunk(self, record: Schema | Channel) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._chunk += builder.end()  # type: ignore[no-untyped-call]

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._statistics.schema_count += 1
        self._add_to_chunk(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata={}
        )
        self._channels[channel.id] = channel
        self._statistics.channel_count += 1
        self._add_to_chunk(channel)
        return channel.id

    def add_messages(self, messages: Iterable[McapMessage]) -> None:
        """Adds messages to the chunk in progress; a chunk is closed once it passes
        chunk_size (after the message that made it pass, as mcap's Writer does)."""
        pack, limit = _MESSAGE_HEADER.pack, self._chunk_size
        counts = self._statistics.channel_message_counts
        chunk, index = self._chunk, self._chunk_index
        start_ns, end_ns, n = self._chunk_start_ns, self._chunk_end_ns, self._chunk_messages
        for channel, log_ns, publish_ns, data in messages:
            if n == 0:
                start_ns = end_ns = log_ns
            elif log_ns < start_ns:
                start_ns = log_ns
            elif log_ns > end_ns:
                end_ns = log_ns
            entries = index.get(channel)
            if entries is None:
                entries = index[channel] = []
            entries.append((log_ns, len(chunk)))
            chunk += pack(Opcode.MESSAGE, _MESSAGE_FIELDS_BYTES + len(data), channel, 0, log_ns, publish_ns)
            chunk += data
            counts[channel] += 1
            n += 1
            if len(chunk) > limit:
                self._chunk_start_ns, self._chunk_end_ns, self._chunk_messages = start_ns, end_ns, n
                self._close_chunk()
                chunk, index, n = self._chunk, self._chunk_index, 0
        self._chunk_start_ns, self._chunk_end_ns, self._chunk_messages = start_ns, end_ns, n

    def _close_chunk(self) -> None:
        if self._chunk_messages == 0:
            return
        stats = self._statistics
        if stats.chunk_count == 0:
            stats.message_start_time, stats.message_end_time = self._chunk_start_ns, self._chunk_end_ns
        else:
            stats.message_start_time = min(stats.message_start_time, self._chunk_start_ns)
            stats.message_end_time = max(stats.message_end_time, self._chunk_end_ns)
        stats.chunk_count += 1
        stats.message_count += self._chunk_messages
        data = bytes(self._chunk)
        compressed = self._compressor.compress(data)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=self._chunk_start_ns,
            message_end_time=self._chunk_end_ns,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
        chunk_start = self._stream.tell()
        chunk.write(self._records)
        chunk_length = self._records.count
        self._write_records()
        index_start = self._stream.tell()
        offsets = {}
        for channel, entries in self._chunk_index.items():
            offsets[channel] = index_start + self._records.count
            MessageIndex(channel_id=channel, records=entries).write(self._records)
        index_length = self._records.count
        self._write_records()
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_start_ns,
                message_end_time=self._chunk_end_ns,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=index_length,
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._chunk = bytearray()
        self._chunk_index = {}
        self._chunk_messages = 0

    def flush(self) -> None:
        """Closes the chunk in progress (if it has messages) and flushes the stream."""
        self._close_chunk()
        self._stream.flush()

    def add_attachment(self, create_time_ns: int, log_time_ns: int, name: str, media_type: str, data: bytes) -> None:
        self._close_chunk()
        offset = self._stream.tell()
        Attachment(log_time=log_time_ns, create_time=create_time_ns, name=name, media_type=media_type, data=data).write(
            self._records
        )
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=self._records.count,
                log_time=log_time_ns,
                create_time=create_time_ns,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._statistics.attachment_count += 1
        self._write_records()

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        self._close_chunk()
        offset = self._stream.tell()
        Metadata(name=name, metadata=metadata).write(self._records)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._records.count, name=name))
        self._statistics.metadata_count += 1
        self._write_records()

    def finish(self) -> None:
        """The data end, the summary (schemas, channels, statistics, the indexes and their
        offsets), the footer and the closing magic; the stream stays open."""
        self._close_chunk()
        DataEnd(0).write(self._records)
        self._write_records()
        summary_start = self._stream.tell()
        summary = RecordBuilder()
        offsets = []
        groups: list[tuple[int, list[Any]]] = [
            (Opcode.SCHEMA, list(self._schemas.values())),
            (Opcode.CHANNEL, list(self._channels.values())),
            (Opcode.STATISTICS, [self._statistics]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        for opcode, records in groups:
            group_start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode, group_start=summary_start + group_start, group_length=summary.count - group_start
                )
            )
        summary_offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()  # type: ignore[no-untyped-call]
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), zlib.crc32(data))
        self._stream.write(data)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(self._records)
        self._write_records()
        self._stream.write(MCAP_MAGIC)
