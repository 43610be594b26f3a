"""The UDP receiver: loopback delivery, frame timing by the kernel's receive timestamps, stop conditions."""

from __future__ import annotations

import random
import socket
import threading
import time

import pytest

from radlog.capture.packets import encode_data_packet, packet_spans
from radlog.capture.reassembly import FrameAssembler
from radlog.capture.udp import UdpReceiver
from radlog.errors import InputError

BPF = 20_000


def _send(port: int, stream: bytes) -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for sp in packet_spans(len(stream), 1456):
        s.sendto(
            encode_data_packet(sp.seq, sp.byte_offset, stream[sp.byte_offset : sp.byte_offset + sp.length]),
            ("127.0.0.1", port),
        )
    s.close()


def test_frames_are_timed_when_their_packets_arrived_not_when_read() -> None:
    stream = random.Random(3).randbytes(3 * BPF)
    with UdpReceiver("127.0.0.1", 0) as rx:
        if not rx.kernel_timestamps:
            pytest.skip("no kernel receive timestamps on this OS")
        # Linux turns receive timestamping on asynchronously (a deferred static key): a datagram arriving in the
        # first moments after the socket asked for it may go unstamped and be timed when read.  A capture's
        # stream starts long after its socket opens; give the test's the same head start.
        time.sleep(0.1)
        t_sent = time.time_ns()
        _send(rx.address[1], stream)
        t_sent_end = time.time_ns()  # loopback delivers each datagram as it is sent
        time.sleep(0.3)  # the receiver is late: the datagrams wait in the socket buffer
        t_read = time.time_ns()
        asm = FrameAssembler(BPF)
        frames = []
        res = rx.receive(asm, frames.extend, threading.Event(), idle_timeout_s=0.2)
        frames += asm.finish()
    assert res.reason == "idle" and res.packets == len(list(packet_spans(len(stream), 1456)))
    assert b"".join(bytes(f.data) for f in frames) == stream
    for f in frames:  # kernel arrival times, during the sending, >= 0.3 s before the loop read them
        assert t_sent <= f.t_ns <= t_sent_end, (f.t_ns - t_sent, t_sent_end - t_sent)
        assert t_read - f.t_ns >= 300_000_000


def test_user_clock_fallback_and_stop_event() -> None:
    stream = random.Random(4).randbytes(2 * BPF)
    with UdpReceiver("127.0.0.1", 0, kernel_timestamps=False) as rx:
        _send(rx.address[1], stream)
        time.sleep(0.1)
        t_read = time.time_ns()
        asm = FrameAssembler(BPF)
        frames = []
        stop = threading.Event()
        threading.Timer(0.3, stop.set).start()
        res = rx.receive(asm, frames.extend, stop, idle_timeout_s=0)
        frames += asm.finish()
    assert res.reason == "stopped"
    assert all(f.t_ns >= t_read for f in frames)  # read (user-space) times
    assert b"".join(bytes(f.data) for f in frames) == stream


def test_deadline_and_no_stream() -> None:
    with UdpReceiver("127.0.0.1", 0) as rx:
        asm = FrameAssembler(BPF)
        t0 = time.monotonic()
        res = rx.receive(asm, lambda _: None, threading.Event(), wait_s=0.2)
        assert res.reason == "no-stream" and res.packets == 0 and 0.15 < time.monotonic() - t0 < 2
        res = rx.receive(asm, lambda _: None, threading.Event(), deadline_ns=time.time_ns() + 100_000_000)
        assert res.reason == "deadline"


def test_oversize_datagram_is_malformed_and_busy_port_is_an_error() -> None:
    with UdpReceiver("127.0.0.1", 0) as rx:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.sendto(encode_data_packet(1, 0, bytes(4000)), rx.address)
        s.close()
        asm = FrameAssembler(BPF)
        rx.receive(asm, lambda _: None, threading.Event(), idle_timeout_s=0.1)
        assert asm.summary().malformed_reasons == {"oversize": 1}
        with pytest.raises(InputError, match="cannot listen"):
            UdpReceiver("127.0.0.1", rx.address[1])
