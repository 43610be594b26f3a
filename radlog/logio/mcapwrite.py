"""A streaming MCAP record writer with a choice of compression level, built on the ``mcap`` package's records.

Why not ``mcap.writer.Writer`` directly: it compresses every chunk with zstd level 3, which runs at
~90 MB/s here and would cap ``radlog ingest`` far below its 200 MB/s target, while zstd level 1 keeps
almost the same ratio on ADC data at several times the speed; and it needs ``tell()`` on its output,
which a pipe to stdout does not have.  This writer serializes every record with ``mcap.records`` (so the
byte layout is the package's), keeps its own byte count, and lays the file out exactly as
``mcap.writer.Writer(enable_data_crcs=True)`` does: with ``compression="zstd", level=3`` or
``compression="none"`` the bytes are identical (``tests/logio/test_mcapwrite.py`` checks it).

Layout: magic, header, chunks (schemas and channels go into the chunk where they are first used,
followed by the chunk's message indexes), metadata records, DataEnd with the data-section CRC, a
summary (schemas, channels, statistics, chunk indexes, attachment and metadata indexes, summary
offsets), the footer with the summary CRC, magic.
"""

from __future__ import annotations

import queue
import struct
import threading
import zlib
from collections import defaultdict
from dataclasses import dataclass
from typing import IO, Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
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

MAGIC = b"\x89MCAP0\r\n"
#: Chunk compressions this writer offers.
COMPRESSIONS = ("zstd", "lz4", "none")
#: A chunk whose compression saves less than this fraction of its size is stored uncompressed (MCAP compression
#: ``""``, which every reader takes).  Float16 RAD cubes (zstd saves ~16 %) and JPEG images (~0 %) hardly
#: compress, and every reader of the log would pay to decompress each such chunk (a RAD cube's chunk costs
#: ``radlog detect`` as much time as its 3D-CNN features); int16 ADC frames (~53 % saved), detections and
#: pairs keep their compression.
MIN_SAVING: float = 0.2


# Opcode, record length, channel id, sequence, log time, publish time (a Message record's head).
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
# Opcode, record length, start, end, uncompressed size, uncompressed CRC, compression name length.
_CHUNK_HEAD = struct.Struct("<BQQQQII")


class _AbortedError(Exception):
    """The output is being discarded: the background thread skips the chunks still queued."""


@dataclass
class _ChunkJob:
    """A closed chunk waiting to be compressed and written."""

    parts: list[bytes]
    start: int
    end: int
    message_indices: dict[int, MessageIndex]


def _record_bytes(record: Any) -> bytes:
    """A record serialized by its ``mcap.records`` class."""
    rb = RecordBuilder()
    record.write(rb)
    return _end(rb)


def _end(builder: Any) -> bytes:
    """The bytes of a ``RecordBuilder`` (which it then forgets)."""
    return bytes(builder.end())


class McapRecordWriter:
    """Writes MCAP records to a binary stream that needs only ``write`` (files and pipes alike).

    ``chunk_size`` is the uncompressed size (bytes) at which a chunk is closed; ``compression`` one of
    :data:`COMPRESSIONS`; ``level`` the zstd level (ignored otherwise).
    """

    def __init__(
        self,
        out: IO[bytes],
        *,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        level: int = 1,
        profile: str = "",
        library: str = "",
        background: bool = True,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"unknown MCAP chunk compression {compression!r} (choose from {', '.join(COMPRESSIONS)})")
        self._out = out
        self._pos = 0
        self._crc = 0
        self._chunk_size = chunk_size
        self._compression = compression
        self._compress: Any = None
        if compression == "zstd":
            import zstandard

            self._compress = zstandard.ZstdCompressor(level=level).compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lz4.frame.compress
        self._chunk_parts: list[bytes] = []
        self._chunk_len = 0
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._message_indices: dict[int, MessageIndex] = {}
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._stats = Statistics(
            attachment_count=0,
            channel_count=0,
            channel_message_counts=defaultdict(int),
            chunk_count=0,
            message_count=0,
            metadata_count=0,
            message_start_time=0,
            message_end_time=0,
            schema_count=0,
        )
        self._finished = False
        self._error: BaseException | None = None
        self._queue: queue.Queue[_ChunkJob | None] | None = None
        self._thread: threading.Thread | None = None
        self._emit(MAGIC)
        self._emit_record(Header(profile, library))
        if background:
            self._queue = queue.Queue(maxsize=2)
            self._thread = threading.Thread(target=self._work, name="radlog-mcap-chunks", daemon=True)
            self._thread.start()

    @property
    def bytes_written(self) -> int:
        """Bytes written to the output so far."""
        return self._pos

    @property
    def message_count(self) -> int:
        """Messages added so far."""
        return int(self._stats.message_count)

    def _emit(self, data: bytes) -> None:
        self._out.write(data)
        self._pos += len(data)
        self._crc = zlib.crc32(data, self._crc)

    def _emit_record(self, record: Any) -> int:
        rb = RecordBuilder()
        record.write(rb)
        data = _end(rb)
        self._emit(data)
        return len(data)

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema; returns its id (1, 2, ...)."""
        schema_id = len(self._schemas) + 1
        schema = Schema(id=schema_id, data=data, encoding=encoding, name=name)
        self._schemas[schema_id] = schema
        self._stats.schema_count += 1
        self._chunk_append(_record_bytes(schema))
        return schema_id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        """Register a channel; returns its id (1, 2, ...)."""
        channel_id = len(self._channels) + 1
        channel = Channel(
            id=channel_id, topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata=metadata
        )
        self._channels[channel_id] = channel
        self._stats.channel_count += 1
        self._chunk_append(_record_bytes(channel))
        return channel_id

    def add_message(self, channel_id: int, log_time: int, publish_time: int, sequence: int, data: bytes) -> None:
        """Append a message to the open chunk (closing the chunk when it passes ``chunk_size``)."""
        stats = self._stats
        if stats.message_count == 0:
            stats.message_start_time = log_time
        else:
            stats.message_start_time = min(log_time, stats.message_start_time)
        stats.message_end_time = max(log_time, stats.message_end_time)
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if self._chunk_messages == 0:
            self._chunk_start = log_time
        else:
            self._chunk_start = min(self._chunk_start, log_time)
        self._chunk_end = max(self._chunk_end, log_time)
        index = self._message_indices.get(channel_id)
        if index is None:
            index = self._message_indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
        index.records.append((log_time, self._chunk_len))
        self._chunk_messages += 1
        # The Message record (as mcap.records.Message.write lays it out), without copying ``data``.
        self._chunk_parts.append(
            _MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        )
        self._chunk_parts.append(data)
        self._chunk_len += _MESSAGE_HEAD.size + len(data)
        self._maybe_finish_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a metadata record (into the data section, indexed in the summary)."""
        self._sync()
        offset = self._pos
        length = self._emit_record(Metadata(name=name, metadata=data))
        self._stats.metadata_count += 1
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def _chunk_append(self, record: bytes) -> None:
        self._chunk_parts.append(record)
        self._chunk_len += len(record)
        self._maybe_finish_chunk()

    def _maybe_finish_chunk(self) -> None:
        if self._chunk_len > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """Hand the open chunk to the background thread (or write it now)."""
        if self._chunk_messages == 0:
            return
        self._stats.chunk_count += 1
        job = _ChunkJob(self._chunk_parts, self._chunk_start, self._chunk_end, self._message_indices)
        self._chunk_parts = []
        self._chunk_len = 0
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._message_indices = {}
        if self._error is not None:
            raise self._error
        if self._queue is None:
            self._write_chunk(job)
        else:
            self._queue.put(job)

    def _work(self) -> None:
        """Background thread: compress and write chunks in order (zstd, lz4, zlib and file writes release the GIL)."""
        if self._queue is None:
            return
        while True:
            job = self._queue.get()
            try:
                if job is None:
                    return
                if self._error is None:
                    self._write_chunk(job)
            except BaseException as err:  # handed to the producing thread by _sync / _finish_chunk
                self._error = err
            finally:
                self._queue.task_done()

    def _sync(self) -> None:
        """Wait until every handed-over chunk is written; re-raise a failure of the background thread."""
        if self._queue is not None:
            self._queue.join()
        if self._error is not None:
            raise self._error

    def _stop_worker(self, timeout: float | None = None) -> None:
        if self._thread is not None and self._queue is not None:
            try:
                self._queue.put(None, timeout=timeout)
            except queue.Full:
                return  # the thread is stuck writing; it is a daemon and dies with the process
            self._thread.join(timeout)
            self._thread = None

    def abort(self) -> None:
        """Stop the background thread without writing what is still queued (the output is being discarded)."""
        if self._error is None:
            self._error = _AbortedError()
        self._stop_worker(timeout=10.0)

    def _write_chunk(self, job: _ChunkJob) -> None:
        raw = b"".join(job.parts)
        crc = zlib.crc32(raw)
        name, payload = "", raw
        if self._compress is not None:
            packed = self._compress(raw)
            if len(packed) <= (1.0 - MIN_SAVING) * len(raw):
                name, payload = self._compression, packed
        chunk_start = self._pos
        head = _CHUNK_HEAD.pack(
            Opcode.CHUNK,
            _CHUNK_HEAD.size - 9 + len(name) + 8 + len(payload),
            job.start,
            job.end,
            len(raw),
            crc,
            len(name),
        )
        self._emit(head + name.encode() + struct.pack("<Q", len(payload)))
        self._emit(payload)
        chunk_length = self._pos - chunk_start
        index = ChunkIndex(
            message_start_time=job.start,
            message_end_time=job.end,
            chunk_start_offset=chunk_start,
            chunk_length=chunk_length,
            message_index_offsets={},
            message_index_length=0,
            compression=name,
            compressed_size=len(payload),
            uncompressed_size=len(raw),
        )
        rb = RecordBuilder()
        base = self._pos
        for channel_id, message_index in job.message_indices.items():
            index.message_index_offsets[channel_id] = base + rb.count
            message_index.write(rb)
        index.message_index_length = rb.count
        self._emit(_end(rb))
        self._chunk_indexes.append(index)

    def finish(self) -> None:
        """Close the last chunk and write DataEnd, the summary, the footer and the closing magic."""
        if self._finished:
            return
        self._finish_chunk()
        self._sync()
        self._stop_worker()
        self._finished = True
        self._emit_record(DataEnd(self._crc))
        summary_start = self._pos
        rb = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: list[Any]) -> None:
            start = rb.count
            for record in records:
                record.write(rb)
            offsets.append(
                SummaryOffset(group_opcode=opcode, group_start=summary_start + start, group_length=rb.count - start)
            )

        group(Opcode.SCHEMA, list(self._schemas.values()))
        group(Opcode.CHANNEL, list(self._channels.values()))
        group(Opcode.STATISTICS, [self._stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + rb.count
        for offset in offsets:
            offset.write(rb)
        summary = _end(rb)
        summary_crc = zlib.crc32(summary)
        summary_crc = zlib.crc32(
            struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start if summary else 0, summary_offset_start),
            summary_crc,
        )
        self._emit(summary)
        self._emit_record(
            Footer(
                summary_start=summary_start if summary else 0,
                summary_offset_start=summary_offset_start,
                summary_crc=summary_crc,
            )
        )
        self._emit(MAGIC)


__all__ = ["COMPRESSIONS", "McapRecordWriter"]
