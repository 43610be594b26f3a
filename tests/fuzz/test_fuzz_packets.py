"""Fuzz DCA1000 data packets: random datagrams into parse_data_packet and FrameAssembler, hostile byte counts."""

from __future__ import annotations

import tracemalloc

from fuzz_support import bounded
from hypothesis import example, given
from hypothesis import strategies as st

from radlog.capture.packets import HEADER_BYTES, MAX_PAYLOAD_BYTES, DataPacket, MalformedPacket, parse_data_packet
from radlog.capture.reassembly import AssembledFrame, FrameAssembler

_OFFSETS = st.one_of(
    st.integers(0, 20_000),
    st.integers(0, 2**48 - 1),
    st.sampled_from([2**47, 2**48 - 1, 2**48 - 2, 2**32, 2**32 - 1]),
)


@st.composite
def _datagram(draw: st.DrawFn) -> bytes:
    """A datagram: mostly well-formed headers with arbitrary fields, sometimes plain random bytes."""
    if draw(st.integers(0, 4)) == 0:
        return draw(st.binary(max_size=MAX_PAYLOAD_BYTES + 40))
    seq = draw(st.integers(0, 2**32 - 1))
    offset = draw(_OFFSETS)
    size = draw(st.sampled_from([0, 1, 2, 64, 100, 1456, 1457, 1458]) | st.integers(0, 1500))
    return seq.to_bytes(4, "little") + offset.to_bytes(6, "little") + bytes(size)


@given(st.binary(max_size=1600), st.integers(0, 1700))
def test_parse_data_packet_never_raises(buf: bytes, extra: int) -> None:
    for nbytes in (None, min(extra, len(buf))):
        pkt = parse_data_packet(buf, nbytes)
        n = len(buf) if nbytes is None else nbytes
        if isinstance(pkt, DataPacket):
            assert len(pkt.payload) == n - HEADER_BYTES and len(pkt.payload) % 2 == 0
            assert 0 <= pkt.byte_offset < 2**48 and 0 <= pkt.seq < 2**32
        else:
            assert isinstance(pkt, MalformedPacket) and pkt.kind in ("short", "oversize", "odd")


@given(
    st.integers(2, 5000).map(lambda n: n * 2),
    st.integers(1, 6),
    st.integers(0, 200),
    st.lists(_datagram(), max_size=40),
    st.lists(st.integers(0, 10**9), max_size=40),
)
@example(1000, 4, 64, [(1).to_bytes(4, "little") + (2**47).to_bytes(6, "little") + bytes(100)], [0])
@example(
    1000, 4, 64,
    [(1).to_bytes(4, "little") + (0).to_bytes(6, "little") + bytes(100),
     (2).to_bytes(4, "little") + (2**47).to_bytes(6, "little") + bytes(100),
     (3).to_bytes(4, "little") + (2**47 - 3000).to_bytes(6, "little") + bytes(100)],
    [0, 1, 2],
)  # fmt: skip
def test_assembler_takes_any_datagrams_with_bounded_memory(
    bpf: int, window: int, max_skip: int, datagrams: list[bytes], gaps_ns: list[int]
) -> None:
    asm = FrameAssembler(bpf, reorder_window_frames=window, max_skip_frames=max_skip, frame_period_ns=33_000_000)
    emitted: list[AssembledFrame] = []
    t = 1_700_000_000_000_000_000
    tracemalloc.start()
    try:
        with bounded():
            for i, dgram in enumerate(datagrams):
                t += gaps_ns[i] if i < len(gaps_ns) else 1000
                emitted += asm.add_datagram(dgram, len(dgram), t)
                assert asm.frames_in_flight <= window
            emitted += asm.finish()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # Memory: the window of frames, the frames emitted per packet (at most a skip's worth of zero frames), and
    # small bookkeeping; never anything proportional to a hostile byte count.
    per_packet_frames = window + max_skip + 2
    assert peak < (per_packet_frames + len(emitted) + 4) * (bpf + 512) + 2_000_000, peak
    summary = asm.summary()
    assert summary.packets == len(datagrams)
    assert summary.frames == len(emitted)
    for k, frame in enumerate(emitted):
        assert frame.frame_index == k and len(frame.data) == bpf
        assert all(0 <= off and 0 < n and off + n <= bpf for off, n in frame.gaps)
    text = summary.format()
    assert isinstance(text, str) and text


@given(st.integers(1, 3), st.lists(st.tuples(st.integers(0, 2**32 - 1), _OFFSETS, st.integers(1, 728)), max_size=30))
def test_assembler_add_of_well_formed_packets(window: int, packets: list[tuple[int, int, int]]) -> None:
    asm = FrameAssembler(2912, reorder_window_frames=window)
    with bounded():
        n = 0
        for i, (seq, offset, half) in enumerate(packets):
            n += len(asm.add(DataPacket(seq, offset, memoryview(bytes(2 * half))), 10_000 * i))
        n += len(asm.finish())
    assert asm.summary().frames == n
