"""McapRecordWriter lays files out exactly as the mcap package's own Writer does."""

from __future__ import annotations

import io
from typing import Any

import pytest
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.writer import CompressionType, Writer

from radlog.logio.mcapwrite import McapRecordWriter


def _script(writer: Any, *, ours: bool) -> None:
    """The same sequence of calls on either writer."""
    schema_a = (
        writer.register_schema("a.A", "protobuf", b"\x01\x02")
        if not ours
        else writer.add_schema("a.A", "protobuf", b"\x01\x02")
    )
    schema_b = (
        writer.register_schema("b.B", "jsonschema", b"{}")
        if not ours
        else writer.add_schema("b.B", "jsonschema", b"{}")
    )
    add_channel = writer.add_channel if ours else (lambda t, e, s, m: writer.register_channel(t, e, s, m))
    ch1 = add_channel("/a", "protobuf", schema_a, {"k": "v"})
    ch2 = add_channel("/b", "json", schema_b, {})
    for i in range(300):
        data = bytes((i * 7 + j) % 256 for j in range(i % 50)) * 20
        channel = ch1 if i % 3 else ch2
        t = 1_000 + 10 * i - (5 if i % 7 == 0 else 0)
        if ours:
            writer.add_message(channel, t, t + 1, i, data)
        else:
            writer.add_message(channel_id=channel, log_time=t, data=data, publish_time=t + 1, sequence=i)
        if i == 150:
            writer.add_metadata("mid", {"x": "1", "y": "two"})
    writer.add_metadata("end", {"z": "3"})
    writer.finish()


@pytest.mark.parametrize("background", [True, False])
@pytest.mark.parametrize(
    ("ours_compression", "theirs_compression"),
    [("none", CompressionType.NONE), ("zstd", CompressionType.ZSTD)],
)
def test_same_bytes_as_mcap_writer(
    ours_compression: str, theirs_compression: CompressionType, background: bool
) -> None:
    theirs = io.BytesIO()
    w = Writer(theirs, chunk_size=4096, compression=theirs_compression, enable_data_crcs=True)
    w.start(profile="p", library="lib")
    _script(w, ours=False)
    ours = io.BytesIO()
    _script(
        McapRecordWriter(
            ours,
            chunk_size=4096,
            compression=ours_compression,
            level=3,
            profile="p",
            library="lib",
            background=background,
        ),
        ours=True,
    )
    assert ours.getvalue() == theirs.getvalue()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_readable_by_mcap_readers(compression: str) -> None:
    out = io.BytesIO()
    _script(McapRecordWriter(out, chunk_size=4096, compression=compression, level=1), ours=True)
    data = out.getvalue()
    seeking = SeekingReader(io.BytesIO(data), validate_crcs=True)
    summary = seeking.get_summary()
    assert summary is not None and summary.statistics.message_count == 300
    assert len(summary.chunk_indexes) > 3
    assert {i.compression for i in summary.chunk_indexes} == {"" if compression == "none" else compression}
    # Index-driven reading (chunk indexes + message indexes), one topic, in log-time order.
    times = [m.log_time for _, _, m in seeking.iter_messages(topics=["/b"])]
    assert len(times) == 100 and times == sorted(times)
    streamed = list(NonSeekingReader(io.BytesIO(data), validate_crcs=True).iter_messages())
    assert len(streamed) == 300
    assert [m.name for m in seeking.iter_metadata()] == ["mid", "end"]


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_chunks_that_do_not_compress_are_stored_plain(compression: str) -> None:
    """Random bytes (like float16 noise floors or JPEG data) go uncompressed; compressible chunks stay compressed."""
    import random

    from radlog.logio.mcapwrite import MIN_SAVING

    rng = random.Random(0)
    out = io.BytesIO()
    w = McapRecordWriter(out, chunk_size=8192, compression=compression)
    ch = w.add_channel("/noise", "raw", w.add_schema("", "", b""), {})
    payloads = [rng.randbytes(3000) if i < 20 else bytes(3000) for i in range(40)]
    for i, data in enumerate(payloads):
        w.add_message(ch, 1_000 + i, 1_000 + i, i, data)
    w.finish()
    seeking = SeekingReader(io.BytesIO(out.getvalue()), validate_crcs=True)
    summary = seeking.get_summary()
    assert summary is not None
    kinds = [i.compression for i in summary.chunk_indexes]
    assert kinds[0] == "" and kinds[-1] == compression  # noise plain, zeros compressed
    for i in summary.chunk_indexes:
        assert i.compression == "" or i.compressed_size <= (1 - MIN_SAVING) * i.uncompressed_size
    for reader in (seeking, NonSeekingReader(io.BytesIO(out.getvalue()), validate_crcs=True)):
        assert [m.data for _, _, m in reader.iter_messages()] == payloads


def test_unknown_compression_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown MCAP chunk compression"):
        McapRecordWriter(io.BytesIO(), compression="brotli")


class _FailingSink:
    """A binary sink that fails with ENOSPC after ``limit`` bytes."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.n = 0

    def write(self, data: bytes) -> int:
        if self.n + len(data) > self.limit:
            raise OSError(28, "No space left on device")
        self.n += len(data)
        return len(data)


@pytest.mark.parametrize("background", [True, False])
def test_write_errors_reach_the_caller(background: bool) -> None:
    w = McapRecordWriter(_FailingSink(20_000), chunk_size=4096, background=background)
    channel = w.add_channel("/a", "json", 0, {})
    with pytest.raises(OSError, match="No space left"):
        for i in range(1000):
            w.add_message(channel, i, i, i, bytes(range(256)) * 8)
        w.finish()
    w.abort()
