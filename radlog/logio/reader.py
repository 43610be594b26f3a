"""Reading MCAP logs in one validated pass, from seekable files and from non-seekable streams alike.

:func:`open_log` returns a :class:`LogReader`.  Its :meth:`LogReader.messages` walks the file once, in
file order, using the ``mcap`` package's record parsers; the same code serves regular files and
pipes (``-`` is stdin), so a stage behaves identically in both.  While it walks it validates:

* the magic at both ends and every record's framing (a truncated file is named as such, with the byte
  position of the record that is cut off);
* each chunk's CRC over its decompressed records, the data-section CRC in the DataEnd record and the
  summary CRC in the Footer (``validate_crcs``; CRCs of 0 mean "not computed" in MCAP and are skipped).

``salvage=True`` turns a truncated tail (or a corrupted chunk) into a warning on stderr: the messages of
every whole, valid chunk before it are still delivered.

For a seekable file the summary section (channels, statistics, chunk indexes, metadata) is also
available before the pass, through :meth:`LogReader.summary`, :meth:`LogReader.channels` and
:meth:`LogReader.provenance`; for a stream these fill in as the pass goes.
"""

from __future__ import annotations

import io
import os
import struct
import sys
import zlib
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from types import TracebackType
from typing import IO, Any

from radlog.errors import InputError, LogFormatError, MissingTopicError
from radlog.logio.records import LogChannel, LogIdentity, LogMessage, LogSchema
from radlog.logio.topics import PROVENANCE_METADATA

MAGIC = b"\x89MCAP0\r\n"
#: Largest record the reader accepts (protects against corrupted lengths); 4 GiB as in the mcap package.
RECORD_SIZE_LIMIT = 4 * 2**30
_READ_BLOCK = 1 << 20

_OP_HEADER = 0x01
_OP_FOOTER = 0x02
_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_ATTACHMENT = 0x09
_OP_METADATA = 0x0C
_OP_DATA_END = 0x0F
_MESSAGE_PREFIX = struct.Struct("<HIQQ")
# Footer record: opcode, length (20), summary start, summary offset start, summary CRC.
_FOOTER = struct.Struct("<BQQQI")


_OPCODE_NAMES = {
    0x01: "header",
    0x02: "footer",
    0x03: "schema",
    0x04: "channel",
    0x05: "message",
    0x06: "chunk",
    0x07: "message index",
    0x08: "chunk index",
    0x09: "attachment",
    0x0A: "attachment index",
    0x0B: "statistics",
    0x0C: "metadata",
    0x0D: "metadata index",
    0x0E: "summary offset",
    0x0F: "data end",
}


class _TruncatedError(Exception):
    def __init__(self, position: int, wanted: int, got: int, opcode: int | None = None) -> None:
        super().__init__(position, wanted, got)
        self.position = position
        self.wanted = wanted
        self.got = got
        self.opcode = opcode

    def what(self) -> str:
        if self.opcode is None:
            return "record"
        return f"{_OPCODE_NAMES.get(self.opcode, f'opcode 0x{self.opcode:02x}')} record"


class _Source:
    """Exact reads from a binary stream, counting bytes and keeping a running CRC-32."""

    def __init__(self, stream: IO[bytes], crc: bool) -> None:
        self._stream = stream
        self.count = 0
        self.crc = 0
        self._do_crc = crc

    def read_exact(self, n: int) -> bytes:
        if n == 0:
            return b""
        data = self._stream.read(n)
        if len(data) < n:
            # Pipes may deliver less than asked for before EOF: keep reading.
            parts = [data]
            got = len(data)
            while got < n:
                more = self._stream.read(n - got)
                if not more:
                    break
                parts.append(more)
                got += len(more)
            data = b"".join(parts)
            if len(data) < n:
                start = self.count
                self.count += len(data)
                raise _TruncatedError(start, n, len(data))
        self.count += n
        if self._do_crc:
            self.crc = zlib.crc32(data, self.crc)
        return data


@dataclass(frozen=True)
class LogHeader:
    """The MCAP header: ``profile`` and ``library`` (the writer's name and version)."""

    profile: str
    library: str


@dataclass
class ScanStats:
    """What the pass has seen so far (complete once :meth:`LogReader.messages` is exhausted)."""

    message_counts: Counter[str] = field(default_factory=Counter)
    """Messages per topic."""
    first_log_time_ns: dict[str, int] = field(default_factory=dict)
    """Earliest log time per topic (ns)."""
    last_log_time_ns: dict[str, int] = field(default_factory=dict)
    """Latest log time per topic (ns)."""
    chunk_compression: Counter[str] = field(default_factory=Counter)
    """Chunks per compression ("" = none)."""
    chunk_bytes_compressed: int = 0
    """Sum of the chunks' compressed payload sizes."""
    chunk_bytes_uncompressed: int = 0
    """Sum of the chunks' uncompressed sizes."""
    attachments: int = 0
    """Attachment records seen."""
    complete: bool = False
    """True once the pass reached the end of the file (or the salvage point)."""
    salvaged: bool = False
    """True if the pass stopped early or skipped a chunk because of ``salvage``."""


def _is_regular_file(path: str) -> bool:
    try:
        import stat

        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


class LogReader:
    """One MCAP log opened for a single validated pass (see the module doc). Use :func:`open_log`."""

    def __init__(self, source: str, *, validate_crcs: bool = True, salvage: bool = False) -> None:
        self._validate = validate_crcs
        self._salvage = salvage
        self._own_stream = False
        if source == "-":
            self.name = "<stdin>"
            self._path: str | None = None
            self._identity = LogIdentity("<stdin>")
            self._stream: IO[bytes] = sys.stdin.buffer
            self.seekable = False
            self.size: int | None = None
        else:
            self.name = source
            if not os.path.exists(source):
                raise InputError(f"{source}: no such file")
            if os.path.isdir(source):
                raise InputError(f"{source}: is a directory, not an MCAP log")
            try:
                stream = open(source, "rb")
            except OSError as err:
                raise InputError(f"{source}: cannot open: {err.strerror}") from err
            self._own_stream = True
            self._stream = stream
            self._path = os.path.abspath(source)
            self.seekable = _is_regular_file(source)
            st = os.fstat(stream.fileno())
            self.size = st.st_size if self.seekable else None
            self._identity = LogIdentity(self._path, self.size, st.st_mtime_ns if self.seekable else None)
        self._src = _Source(self._stream, crc=validate_crcs)
        self._schemas: dict[int, LogSchema] = {}
        self._channels: dict[int, LogChannel] = {}
        self._metadata: list[tuple[str, dict[str, str]]] = []
        self._required: set[str] = set()
        self._started = False
        self._active: Iterator[LogMessage] | None = None
        self._summary: Any = None
        self._summary_read = False
        self.stats = ScanStats()
        try:
            self.header = self._read_start()
        except BaseException:
            self.close()
            raise

    # ----- context manager -------------------------------------------------------------------------
    def __enter__(self) -> LogReader:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the file (stdin is left open)."""
        if self._own_stream:
            self._stream.close()
            self._own_stream = False

    # ----- public API ------------------------------------------------------------------------------
    def identity(self) -> LogIdentity:
        """Absolute path, size and mtime of the input file, or ``<stdin>``."""
        if self._path is None:
            return LogIdentity("<stdin>", self._src.count if self.stats.complete else None)
        return self._identity

    @property
    def bytes_read(self) -> int:
        """Bytes consumed by the pass so far (for progress)."""
        return self._src.count

    def summary(self) -> Any:
        """The summary section (``mcap.summary.Summary``) of a seekable file, or ``None`` (streams, no summary)."""
        if not self.seekable or self._path is None:
            return None
        if not self._summary_read:
            self._summary_read = True
            from mcap.exceptions import McapError
            from mcap.reader import SeekingReader

            try:
                with open(self._path, "rb") as f:
                    if self._summary_is_sound(f):
                        f.seek(0)
                        self._summary = SeekingReader(f, validate_crcs=self._validate).get_summary()
            except (McapError, struct.error, OSError, ValueError, UnicodeDecodeError):
                self._summary = None  # a damaged summary: the pass will say what is wrong
        return self._summary

    def _summary_is_sound(self, f: IO[bytes]) -> bool:
        """Footer and closing magic in place, summary inside the file, summary CRC right (when validating)."""
        size = self.size or 0
        tail = _FOOTER.size + len(MAGIC)
        if size < len(MAGIC) + tail:
            return False
        f.seek(size - tail)
        data = f.read(tail)
        if data[-len(MAGIC) :] != MAGIC:
            return False
        opcode, length, summary_start, _offsets, summary_crc = _FOOTER.unpack_from(data)
        if opcode != _OP_FOOTER or length != 20 or summary_start == 0 or summary_start >= size - tail:
            return False
        if self._validate and summary_crc != 0:
            f.seek(summary_start)
            summary = f.read(size - tail - summary_start)
            if zlib.crc32(data[: _FOOTER.size - 4], zlib.crc32(summary)) != summary_crc:
                return False
        return True

    def channels(self) -> list[LogChannel]:
        """Channels of the log: all of them for a seekable file with a summary, else those seen so far."""
        summary = self.summary()
        if summary is not None and not self.stats.complete:
            out = []
            for ch in summary.channels.values():
                sch = summary.schemas.get(ch.schema_id)
                schema = LogSchema(sch.name, sch.encoding, sch.data) if sch is not None else None
                out.append(LogChannel(ch.topic, ch.message_encoding, schema, tuple(ch.metadata.items())))
            return out
        return list(self._channels.values())

    def topics(self) -> list[str]:
        """Topics of :meth:`channels`, in order, without repeats."""
        return list(dict.fromkeys(ch.topic for ch in self.channels()))

    def require_topics(self, topics: Iterable[str]) -> None:
        """Demand that each topic has at least one message: raise :class:`MissingTopicError` if not.

        A seekable file with a summary is checked now; otherwise the check runs when :meth:`messages`
        reaches the end of the log.
        """
        wanted = set(topics)
        summary = self.summary()
        if summary is not None and summary.statistics is not None and not self._started:
            counts: Counter[str] = Counter()
            for ch_id, n in summary.statistics.channel_message_counts.items():
                ch = summary.channels.get(ch_id)
                if ch is not None:
                    counts[ch.topic] += n
            for topic in sorted(wanted):
                if counts[topic] == 0:
                    raise MissingTopicError(self.name, topic)
        self._required |= wanted

    def metadata(self) -> list[tuple[str, dict[str, str]]]:
        """All metadata records (name, key/values) seen by the pass, in file order.

        For a seekable file whose pass has not finished, read through the summary's metadata index.
        For an unfinished stream, the rest of the stream is read first (messages are skipped).
        """
        if self.stats.complete:
            return list(self._metadata)
        summary = self.summary()
        if summary is not None:
            from mcap.exceptions import McapError
            from mcap.reader import SeekingReader

            try:
                with open(self.name, "rb") as f:
                    return [(m.name, dict(m.metadata)) for m in SeekingReader(f).iter_metadata()]
            except (McapError, struct.error, OSError, ValueError, UnicodeDecodeError) as err:
                raise LogFormatError(f"{self.name}: unreadable metadata record: {err}") from err
        if not self._started:
            self.messages(topics=())
        if self._active is not None:
            for _ in self._active:  # finish the pass the caller left (messages discarded)
                pass
        if not self.stats.complete:
            raise RuntimeError(f"{self.name}: the pass over the stream was closed before its end")
        return list(self._metadata)

    def provenance(self) -> list[dict[str, str]]:
        """The ``radlog.stage`` provenance records of the log, in file order (see :mod:`radlog.logio.provenance`)."""
        return [dict(data) for name, data in self.metadata() if name == PROVENANCE_METADATA]

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[LogMessage]:
        """Yield the log's messages in file order, one pass; ``topics`` limits which are yielded.

        Raises :class:`LogFormatError` on a corrupted or truncated log and :class:`MissingTopicError`
        at the end when a topic passed to :meth:`require_topics` never had a message.  A pass left
        unfinished is completed (its messages discarded) when :meth:`provenance` is asked for.
        """
        if self._started:
            raise RuntimeError(f"{self.name}: messages() can be iterated only once (single pass)")
        self._started = True
        wanted = None if topics is None else frozenset(topics)
        self._active = self._messages(wanted)
        return self._active

    def _messages(self, wanted: frozenset[str] | None) -> Iterator[LogMessage]:
        yield from self._pass(wanted)
        self.stats.complete = True
        for topic in sorted(self._required):
            if self.stats.message_counts[topic] == 0:
                raise MissingTopicError(self.name, topic)

    # ----- internals -------------------------------------------------------------------------------
    def _error(self, what: str) -> LogFormatError:
        return LogFormatError(f"{self.name}: {what}")

    def _warn(self, what: str) -> None:
        print(f"radlog: warning: {self.name}: {what}", file=sys.stderr)

    def _read_start(self) -> LogHeader:
        try:
            magic = self._src.read_exact(len(MAGIC))
        except _TruncatedError as err:
            if err.got == 0 and self._path is None:
                raise self._error(
                    "empty input, not an MCAP log (did the command before it in the pipe fail?)"
                ) from None
            raise self._error(f"not an MCAP file (only {err.got} bytes)") from None
        if magic != MAGIC:
            raise self._error("not an MCAP file (bad magic at byte 0)")
        try:
            opcode, body, _ = self._next_record()
        except _TruncatedError as err:
            raise self._error(f"truncated MCAP: header record cut off at byte {err.position}") from None
        if opcode != _OP_HEADER:
            raise self._error(f"corrupted MCAP: expected the header record at byte 8, found opcode 0x{opcode:02x}")
        from mcap.exceptions import McapError
        from mcap.records import Header

        try:
            header = Header.read(self._body_stream(body))
        except (McapError, struct.error, UnicodeDecodeError, ValueError, IndexError) as err:
            raise self._error(f"corrupted MCAP: unreadable header record at byte 8 ({type(err).__name__})") from err
        return LogHeader(header.profile, header.library)

    def _next_record(self) -> tuple[int, bytes, int]:
        """Read one top-level record: (opcode, body, start offset)."""
        start = self._src.count
        prefix = self._src.read_exact(9)
        opcode = prefix[0]
        (length,) = struct.unpack_from("<Q", prefix, 1)
        if length > RECORD_SIZE_LIMIT:
            raise self._error(f"corrupted MCAP: record at byte {start} (opcode 0x{opcode:02x}) claims {length} bytes")
        if self.size is not None and start + 9 + length > self.size:
            # Do not try to allocate what cannot be there.
            raise _TruncatedError(start, 9 + length, self.size - start, opcode)
        try:
            body = self._src.read_exact(length)
        except _TruncatedError as err:
            raise _TruncatedError(start, 9 + length, 9 + err.got, opcode) from None
        return opcode, body, start

    @staticmethod
    def _body_stream(body: bytes) -> Any:
        from mcap.data_stream import ReadDataStream

        return ReadDataStream(io.BytesIO(body))

    def _register_schema(self, body: bytes) -> None:
        from mcap.records import Schema

        s = Schema.read(self._body_stream(body))
        if s.id != 0:
            self._schemas[s.id] = LogSchema(s.name, s.encoding, s.data)

    def _register_channel(self, body: bytes) -> None:
        from mcap.records import Channel

        c = Channel.read(self._body_stream(body))
        schema = self._schemas.get(c.schema_id) if c.schema_id != 0 else None
        if c.schema_id != 0 and schema is None:
            raise self._error(f"corrupted MCAP: channel '{c.topic}' refers to unknown schema id {c.schema_id}")
        self._channels[c.id] = LogChannel(c.topic, c.message_encoding, schema, tuple(c.metadata.items()))

    def _message(self, view: memoryview, offset: int, length: int, wanted: frozenset[str] | None) -> LogMessage | None:
        if length < _MESSAGE_PREFIX.size:
            raise self._error("corrupted MCAP: message record too short")
        channel_id, sequence, log_time, publish_time = _MESSAGE_PREFIX.unpack_from(view, offset)
        channel = self._channels.get(channel_id)
        if channel is None:
            raise self._error(f"corrupted MCAP: message on unknown channel id {channel_id}")
        topic = channel.topic
        stats = self.stats
        stats.message_counts[topic] += 1
        first = stats.first_log_time_ns.get(topic)
        if first is None or log_time < first:
            stats.first_log_time_ns[topic] = log_time
        if log_time > stats.last_log_time_ns.get(topic, -1):
            stats.last_log_time_ns[topic] = log_time
        if wanted is not None and topic not in wanted:
            return None
        data = bytes(view[offset + _MESSAGE_PREFIX.size : offset + length])
        return LogMessage(
            topic, channel.schema_name, channel.message_encoding, log_time, publish_time, sequence, data, channel
        )

    def _chunk_records(self, body: bytes, start: int) -> bytes | None:
        """Decompress and CRC-check a chunk; return its records, or None when salvage skips it."""
        from mcap.records import Chunk

        chunk = Chunk.read(self._body_stream(body))
        self.stats.chunk_compression[chunk.compression] += 1
        self.stats.chunk_bytes_compressed += len(chunk.data)
        self.stats.chunk_bytes_uncompressed += chunk.uncompressed_size
        try:
            if chunk.compression == "zstd":
                import zstandard

                data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
            elif chunk.compression == "lz4":
                import lz4.frame

                data = lz4.frame.decompress(chunk.data)
            elif chunk.compression == "":
                data = chunk.data
            else:
                raise self._error(f"chunk at byte {start}: unsupported compression '{chunk.compression}'")
        except LogFormatError:
            raise
        except Exception as err:  # zstd/lz4 raise their own error types
            problem = f"corrupted MCAP: chunk at byte {start} does not decompress ({chunk.compression}: {err})"
            if self._salvage:
                self._warn(problem + "; skipped (--salvage)")
                self.stats.salvaged = True
                return None
            raise self._error(problem) from err
        if len(data) != chunk.uncompressed_size:
            problem = (
                f"corrupted MCAP: chunk at byte {start} decompresses to {len(data)} bytes, "
                f"header says {chunk.uncompressed_size}"
            )
            if self._salvage:
                self._warn(problem + "; skipped (--salvage)")
                self.stats.salvaged = True
                return None
            raise self._error(problem)
        if self._validate and chunk.uncompressed_crc != 0:
            crc = zlib.crc32(data)
            if crc != chunk.uncompressed_crc:
                problem = (
                    f"corrupted MCAP: CRC mismatch in chunk at byte {start} "
                    f"(stored 0x{chunk.uncompressed_crc:08x}, computed 0x{crc:08x})"
                )
                if self._salvage:
                    self._warn(problem + "; skipped (--salvage)")
                    self.stats.salvaged = True
                    return None
                raise self._error(problem)
        return data

    def _pass(self, wanted: frozenset[str] | None) -> Iterator[LogMessage]:
        from mcap.exceptions import McapError
        from mcap.records import DataEnd, Footer, Metadata

        src = self._src
        in_summary = False
        try:
            while True:
                crc_before = src.crc
                opcode, body, start = self._next_record()
                if opcode == _OP_CHUNK:
                    data = self._chunk_records(body, start)
                    if data is None:
                        continue
                    view = memoryview(data)
                    pos = 0
                    end = len(data)
                    out: list[LogMessage] = []
                    while pos < end:
                        if pos + 9 > end:
                            raise self._error(f"corrupted MCAP: record cut off inside chunk at byte {start}")
                        inner_op = data[pos]
                        (inner_len,) = struct.unpack_from("<Q", data, pos + 1)
                        body_start = pos + 9
                        if body_start + inner_len > end:
                            raise self._error(f"corrupted MCAP: record overruns chunk at byte {start}")
                        if inner_op == _OP_MESSAGE:
                            msg = self._message(view, body_start, inner_len, wanted)
                            if msg is not None:
                                out.append(msg)
                        elif inner_op == _OP_SCHEMA:
                            self._register_schema(data[body_start : body_start + inner_len])
                        elif inner_op == _OP_CHANNEL:
                            self._register_channel(data[body_start : body_start + inner_len])
                        pos = body_start + inner_len
                    del view
                    yield from out
                elif opcode == _OP_MESSAGE:
                    msg = self._message(memoryview(body), 0, len(body), wanted)
                    if msg is not None:
                        yield msg
                elif opcode == _OP_SCHEMA:
                    if not in_summary:
                        self._register_schema(body)
                elif opcode == _OP_CHANNEL:
                    if not in_summary:
                        self._register_channel(body)
                elif opcode == _OP_METADATA:
                    m = Metadata.read(self._body_stream(body))
                    self._metadata.append((m.name, dict(m.metadata)))
                elif opcode == _OP_ATTACHMENT:
                    self.stats.attachments += 1
                elif opcode == _OP_DATA_END:
                    de = DataEnd.read(self._body_stream(body))
                    if self._validate and de.data_section_crc != 0 and de.data_section_crc != crc_before:
                        problem = (
                            f"corrupted MCAP: data section CRC mismatch (stored 0x{de.data_section_crc:08x}, "
                            f"computed 0x{crc_before:08x})"
                        )
                        if not self._salvage:
                            raise self._error(problem)
                        if not self.stats.salvaged:  # a skipped chunk explains it already
                            self._warn(problem + " (--salvage: messages kept)")
                            self.stats.salvaged = True
                    in_summary = True
                    src.crc = 0
                elif opcode == _OP_FOOTER:
                    footer = Footer.read(self._body_stream(body))
                    # The summary CRC covers the summary section and the footer up to its CRC field.
                    summary_crc = zlib.crc32(bytes([opcode]) + struct.pack("<Q", len(body)) + body[:16], crc_before)
                    if (
                        self._validate
                        and in_summary
                        and footer.summary_crc != 0
                        and footer.summary_start != 0
                        and footer.summary_crc != summary_crc
                    ):
                        problem = (
                            f"corrupted MCAP: summary CRC mismatch (stored 0x{footer.summary_crc:08x}, "
                            f"computed 0x{summary_crc:08x})"
                        )
                        if not self._salvage:
                            raise self._error(problem)
                        self._warn(problem + " (--salvage: messages kept)")
                        self.stats.salvaged = True
                    magic = src.read_exact(len(MAGIC))
                    if magic != MAGIC:
                        raise self._error(f"corrupted MCAP: bad magic at the end (byte {start + 9 + len(body)})")
                    break
                elif opcode == _OP_HEADER:
                    raise self._error(f"corrupted MCAP: second header record at byte {start}")
                # Everything else (indexes, statistics, summary offsets, unknown opcodes) is skipped.
        except _TruncatedError as err:
            problem = (
                f"truncated MCAP: the {err.what()} at byte {err.position} needs {err.wanted} bytes, "
                f"only {max(err.got, 0)} are left"
            )
            if not self._salvage:
                raise self._error(problem + " (--salvage reads the whole chunks before it)") from None
            self._warn(problem + f"; salvaged {sum(self.stats.message_counts.values())} messages before it")
            self.stats.salvaged = True
        except LogFormatError:
            raise
        except (McapError, struct.error, UnicodeDecodeError, ValueError, IndexError) as err:
            # a record body too short for its fields (mcap's EndOfFile), bad UTF-8, bad lengths
            raise self._error(f"corrupted MCAP near byte {src.count}: {err or type(err).__name__}") from err


def open_log(path_or_dash: str | os.PathLike[str], *, validate_crcs: bool = True, salvage: bool = False) -> LogReader:
    """Open an MCAP log (a path, or ``"-"`` for stdin) for one validated pass; use as a context manager."""
    return LogReader(os.fspath(path_or_dash), validate_crcs=validate_crcs, salvage=salvage)


__all__ = ["LogHeader", "LogReader", "ScanStats", "open_log"]
