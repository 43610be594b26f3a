"""DCA1000 raw ADC captures: ``adc_data.bin`` or ``adc_data_Raw_0.bin``, ``_Raw_1.bin``, ... as one stream.

Byte layout (xWR16xx/xWR18xx with DCA1000, "mmWave Radar Device ADC Raw Data Capture" guide):
little-endian int16.  For complex output the two LVDS lanes deliver groups of four int16,
``I0 I1 Q0 Q1``, that hold two consecutive complex samples; with ``iq_swap`` (iqSwapSel = 1) the
groups are ``Q0 Q1 I0 I1``.  The complex sequence runs chirp by chirp (all chirps of a frame in
transmit order, loop after loop); within a chirp it is RX-major (``[rx][sample]``) when the
channels are not interleaved (chInterleave = 1, the only mode of the xWR18xx), or sample-major
(``[sample][rx]``) when they are.  Real output is plain int16 samples in the same chirp order.

A frame is ``bytes_per_frame`` bytes; frames may straddle the split files (mmWave Studio cuts
files at the last whole 1456-byte packet below 1 GiB, not at frame boundaries), so the reader
treats the files as one stream.  A trailing partial frame (a capture stopped mid-frame) is
reported by :attr:`DCA1000Reader.partial_frame_bytes` and never yielded.  The DCA1000 streams
1456-byte packets, so a capture stopped by the user ends on a packet boundary, while one that ran
to its numFrames ends on a frame boundary: a size that ends mid-frame *and* mid-packet means the
config does not describe the capture, and is refused.

Also here: :class:`DCA1000Writer` (the exact inverse, with the same file splitting) and the
DCA1000 CLI record log (``adc_data_Raw_LogFile.csv``) with the capture start time.
"""

from __future__ import annotations

import io
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone, tzinfo
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import CaptureFormatError, ConfigError, OutputError
from radlog.radar.config import RadarConfig

#: Payload bytes of one DCA1000 raw-mode UDP packet; mmWave Studio splits files on packet boundaries.
DCA1000_PACKET_BYTES = 1456
#: mmWave Studio's file split size.
DEFAULT_MAX_FILE_BYTES = 1 << 30
#: Suffix of the DCA1000 CLI record log, after the file prefix.
LOG_FILE_SUFFIX = "_Raw_LogFile.csv"

_RAW_RE = re.compile(r"^(?P<prefix>.+)_Raw_(?P<n>\d+)\.bin$")
_SPLIT_RE = re.compile(r"^(?P<prefix>.+)_(?P<n>\d+)\.bin$")


# ----------------------------------------------------------------------------------------------- layout math


def sample_group_bytes(cfg: RadarConfig) -> int:
    """Smallest whole unit of the byte stream: one 2-lane group (4 int16 complex, 2 int16 real) -> bytes."""
    return 8 if cfg.complex_output else 4


def _check_layout(cfg: RadarConfig) -> None:
    if cfg.num_lanes != 2:
        raise ConfigError(f"{cfg.num_lanes} LVDS lanes: radlog reads the 2-lane xWR16xx/xWR18xx DCA1000 layout only")
    per_frame = cfg.num_chirps_per_frame * cfg.num_rx * cfg.num_adc_samples
    if per_frame % 2:  # a 2-lane group holds two samples (complex or real): frames are whole groups
        kind = "complex" if cfg.complex_output else "real"
        raise ConfigError(f"{per_frame} {kind} samples per frame: the 2-lane layout needs an even count")


def _unpack_lanes(words: npt.NDArray[np.int16], out: npt.NDArray[np.int16], iq_swap: bool) -> None:
    """2-lane groups ``I0 I1 Q0 Q1`` (``Q0 Q1 I0 I1`` with IQ swap) -> ``I0 Q0 I1 Q1``, flat int16 -> flat int16.

    Column copies over ``[groups, 4]`` views (about 1.7 GB/s here, 6x a generic strided copyto).
    """
    src = words.reshape(-1, 4)
    dst = out.reshape(-1, 4)
    perm = (2, 0, 3, 1) if iq_swap else (0, 2, 1, 3)
    if not iq_swap:
        np.copyto(out, words)  # columns 0 and 3 stay in place
    for j, k in enumerate(perm):
        if j != k:
            dst[:, j] = src[:, k]


def raw_to_iq(
    raw: npt.NDArray[np.int16], cfg: RadarConfig, out: npt.NDArray[np.int16] | None = None
) -> npt.NDArray[np.int16]:
    """Reorganise DCA1000 int16 words of whole frames into IQ samples.

    Args:
        raw: int16 words of ``B`` whole frames, any shape with ``B * bytes_per_frame / 2`` elements.
        cfg: the configuration (IQ swap, interleave, frame shape).
        out: optional output buffer of the returned shape.

    Returns:
        int16 ``[B, loops, chirps_per_loop, rx, samples, 2]`` (I, Q) for complex output, or
        ``[B, loops, chirps_per_loop, rx, samples]`` for real output.
    """
    _check_layout(cfg)
    words_per_frame = cfg.bytes_per_frame // 2
    flat = np.asarray(raw).reshape(-1)
    if flat.size % words_per_frame:
        raise ValueError(f"{flat.size} int16 words are not whole frames of {words_per_frame}")
    b = flat.size // words_per_frame
    loops, chirps, rx, samples = cfg.adc_frame_shape
    if cfg.complex_output:
        shape: tuple[int, ...] = (b, loops, chirps, rx, samples, 2)
        if out is None:
            out = np.empty(shape, dtype=np.int16)
        if cfg.channel_interleave:
            tmp = np.empty(flat.size, dtype=np.int16)
            _unpack_lanes(flat, tmp, cfg.iq_swap)
            np.copyto(out, tmp.reshape(b, loops, chirps, samples, rx, 2).transpose(0, 1, 2, 4, 3, 5))
        else:
            _unpack_lanes(flat, out.reshape(-1), cfg.iq_swap)
        return out
    shape = (b, loops, chirps, rx, samples)
    if out is None:
        out = np.empty(shape, dtype=np.int16)
    if cfg.channel_interleave:
        np.copyto(out, flat.reshape(b, loops, chirps, samples, rx).transpose(0, 1, 2, 4, 3))
    else:
        np.copyto(out, flat.reshape(shape))
    return out


def iq_to_raw(iq: npt.NDArray[np.int16], cfg: RadarConfig) -> npt.NDArray[np.int16]:
    """The inverse of :func:`raw_to_iq`: IQ samples of whole frames -> DCA1000 int16 words (flat, C order).

    Args:
        iq: int16 ``[..., loops, chirps_per_loop, rx, samples, 2]`` (complex) or
            ``[..., loops, chirps_per_loop, rx, samples]`` (real), leading axes are frames.
    """
    _check_layout(cfg)
    loops, chirps, rx, samples = cfg.adc_frame_shape
    a = np.asarray(iq)
    if a.dtype != np.int16:
        raise ValueError(f"ADC samples must be int16, got {a.dtype}")
    if cfg.complex_output:
        a = a.reshape(-1, loops, chirps, rx, samples, 2)
        if cfg.channel_interleave:
            a = a.transpose(0, 1, 2, 4, 3, 5)
        pairs = np.ascontiguousarray(a).reshape(-1, 2, 2)  # [group, sample of pair, I/Q]
        if cfg.iq_swap:
            pairs = pairs[:, :, ::-1]
        return np.ascontiguousarray(pairs.swapaxes(1, 2)).reshape(-1)
    a = a.reshape(-1, loops, chirps, rx, samples)
    if cfg.channel_interleave:
        a = a.transpose(0, 1, 2, 4, 3)
    return np.ascontiguousarray(a).reshape(-1)


def iq_to_complex64(iq: npt.NDArray[np.int16]) -> npt.NDArray[np.complex64]:
    """int16 ``[..., 2]`` (I, Q) -> complex64 ``[...]`` (one conversion, no Python loop)."""
    return np.ascontiguousarray(iq).astype(np.float32).view(np.complex64)[..., 0]


# ----------------------------------------------------------------------------------------------- files


def _numbered_group(files: list[Path], regex: re.Pattern[str]) -> dict[str, list[tuple[int, Path]]]:
    groups: dict[str, list[tuple[int, Path]]] = {}
    for f in files:
        m = regex.match(f.name)
        if m:
            groups.setdefault(m.group("prefix"), []).append((int(m.group("n")), f))
    return groups


def _ordered(prefix: str, members: list[tuple[int, Path]], where: Path) -> list[Path]:
    members.sort()
    numbers = [n for n, _ in members]
    if numbers != list(range(len(numbers))):
        raise CaptureFormatError(
            f"{where}: capture files {prefix}_*.bin are numbered {numbers}; expected 0..{len(numbers) - 1} without gaps"
        )
    return [p for _, p in members]


def find_capture_files(path: str | Path) -> list[Path]:
    """The DCA1000 files of a capture, in stream order.

    ``path`` is a capture directory or one ``.bin`` file.  In a directory: the ``<prefix>_Raw_<n>.bin``
    group (as mmWave Studio and the DCA1000 CLI record), else ``adc_data.bin`` / one ``*.bin``, else a
    post-processed ``<prefix>_<n>.bin`` group.  Numbered files are sorted numerically and must be
    numbered 0, 1, 2, ... without gaps.  A ``*_Raw_0.bin`` file brings its siblings.

    Raises:
        CaptureFormatError: nothing found, several candidate captures, or a gap in the numbering.
    """
    p = Path(path)
    if p.is_file():
        m = _RAW_RE.match(p.name)
        if m and int(m.group("n")) == 0:
            group = _numbered_group(sorted(p.parent.glob("*.bin")), _RAW_RE)[m.group("prefix")]
            return _ordered(m.group("prefix"), group, p.parent)
        return [p]
    if not p.is_dir():
        raise CaptureFormatError(f"{p}: capture path does not exist")
    bins = sorted(f for f in p.glob("*.bin") if f.is_file())
    raw_groups = _numbered_group(bins, _RAW_RE)
    if len(raw_groups) > 1:
        raise CaptureFormatError(f"{p}: several DCA1000 captures ({', '.join(sorted(raw_groups))}_Raw_*.bin)")
    raw_bins = {f for members in raw_groups.values() for _, f in members}
    post = [f for f in bins if f not in raw_bins]  # post-processed (packet reorder / zero fill) output
    post_choice: list[Path] | None = None
    if (p / "adc_data.bin").is_file():
        post_choice = [p / "adc_data.bin"]
    elif post:
        split_groups = _numbered_group(post, _SPLIT_RE)
        if len(split_groups) == 1 and len(post) == sum(len(v) for v in split_groups.values()):
            prefix, members = next(iter(split_groups.items()))
            post_choice = _ordered(prefix, members, p)
        elif len(post) == 1:
            post_choice = post
    if raw_groups:
        prefix, members = next(iter(raw_groups.items()))
        raw_choice = _ordered(prefix, members, p)
        # mmWave Studio's raw dump keeps the UDP packet headers; its post-processed twin is the data
        if post_choice is not None and _has_packet_headers(raw_choice[0]):
            return post_choice
        return raw_choice
    if post_choice is not None:
        return post_choice
    if not bins:
        raise CaptureFormatError(f"{p}: no DCA1000 capture (adc_data_Raw_0.bin or adc_data.bin)")
    raise CaptureFormatError(f"{p}: several .bin files and no adc_data_Raw_<n>.bin group: {[b.name for b in bins]}")


class AdcFrame(NamedTuple):
    """One frame read from a capture."""

    frame_index: int
    """0-based frame index in the capture."""
    stream_offset: int
    """Byte offset of the frame in the concatenated capture stream."""
    iq: npt.NDArray[np.int16]
    """int16 ``[loops, chirps_per_loop, rx, samples, 2]`` (complex) or ``[..., samples]`` (real)."""


@dataclass(frozen=True)
class CaptureLayout:
    """Sizes of a capture against its configuration."""

    files: tuple[Path, ...]
    """The capture files, in stream order."""
    file_bytes: tuple[int, ...]
    """Size of each file (bytes)."""
    bytes_per_frame: int
    """Bytes of one frame (from the config)."""

    @property
    def total_bytes(self) -> int:
        """Bytes in all files."""
        return sum(self.file_bytes)

    @property
    def num_frames(self) -> int:
        """Whole frames in the capture."""
        return self.total_bytes // self.bytes_per_frame

    @property
    def partial_frame_bytes(self) -> int:
        """Bytes of a trailing incomplete frame (0 when the capture ends on a frame boundary)."""
        return self.total_bytes % self.bytes_per_frame


class _ConcatenatedFiles:
    """Several files read as one byte stream (``readinto`` crosses file boundaries)."""

    def __init__(self, files: Sequence[Path]) -> None:
        self._files = list(files)
        self._next = 0
        self._fh: io.BufferedReader | None = None

    def readinto(self, buf: memoryview) -> int:
        got = 0
        while got < len(buf):
            if self._fh is None:
                if self._next >= len(self._files):
                    break
                path = self._files[self._next]
                self._next += 1
                try:
                    self._fh = open(path, "rb")
                except OSError as err:
                    raise CaptureFormatError(f"{path}: cannot read ({err})") from err
            n = self._fh.readinto(buf[got:])
            if not n:
                self._fh.close()
                self._fh = None
                continue
            got += n
        return got

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> _ConcatenatedFiles:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _has_packet_headers(path: Path) -> bool:
    """True when ``path`` starts like a dump of DCA1000 raw-mode packets *with* their 10-byte headers.

    Such a dump has, at offsets 0 and 1466, ``uint32 sequence`` (1, 2) then ``uint48 bytes sent so far``
    (0, 1456).  ADC data matching both by chance is vanishingly unlikely.
    """
    step = DCA1000_PACKET_BYTES + 10
    try:
        with open(path, "rb") as fh:
            head = fh.read(step + 10)
    except OSError:
        return False
    if len(head) < step + 10:
        return False

    def header(off: int) -> tuple[int, int]:
        return int.from_bytes(head[off : off + 4], "little"), int.from_bytes(head[off + 4 : off + 10], "little")

    return header(0) == (1, 0) and header(step) == (2, DCA1000_PACKET_BYTES)


class DCA1000Reader:
    """Stream the frames of a DCA1000 capture (one or several files) with bounded memory.

    Reads ``frames_per_read`` frames at a time with ``readinto`` into one reused buffer and
    reorganises them into a reused output array; the arrays yielded by :meth:`frames` are views
    of that buffer, valid until the next frame is requested (pass ``copy=True`` to keep them).

    Raises (on construction):
        CaptureFormatError: missing files; a capture smaller than one frame; a size that is not a
            whole number of 2-lane sample groups; more whole frames than the config's numFrames.
        ConfigError: a configuration the DCA1000 layout cannot carry.
    """

    def __init__(
        self, source: str | Path | Sequence[str | Path], cfg: RadarConfig, *, frames_per_read: int = 4
    ) -> None:
        _check_layout(cfg)
        if isinstance(source, (str, Path)):
            files = find_capture_files(source)
        else:
            files = [Path(f) for f in source]
            if not files:
                raise CaptureFormatError("no capture files given")
        sizes = []
        for f in files:
            try:
                sizes.append(f.stat().st_size)
            except FileNotFoundError as err:
                raise CaptureFormatError(f"{f}: capture file does not exist") from err
        self.cfg = cfg
        self.layout = CaptureLayout(tuple(files), tuple(sizes), cfg.bytes_per_frame)
        self.frames_per_read = max(1, int(frames_per_read))
        name = str(files[0]) if len(files) == 1 else f"{files[0]} (+{len(files) - 1} more)"
        self.name = name
        total = self.layout.total_bytes
        shape = "x".join(str(s) for s in cfg.adc_frame_shape)
        if total < cfg.bytes_per_frame:
            raise CaptureFormatError(
                f"{name}: {total} bytes, smaller than one frame ({cfg.bytes_per_frame} bytes for "
                f"[loops x chirps x rx x samples] = {shape}); the capture is empty or the config does not match it"
            )
        if _has_packet_headers(files[0]):
            raise CaptureFormatError(
                f"{files[0]}: starts with DCA1000 UDP packet headers (sequence number + byte count every "
                f"{DCA1000_PACKET_BYTES + 10} bytes): a raw packet dump; convert it with mmWave Studio's "
                "'Packet Reorder Zerofill' (or record with the DCA1000 CLI) first"
            )
        group = sample_group_bytes(cfg)
        if total % group:
            raise CaptureFormatError(
                f"{name}: {total} bytes is not a whole number of {group}-byte 2-lane sample groups; "
                "this is not a DCA1000 capture of the configured format"
            )
        if cfg.num_frames and self.layout.num_frames > cfg.num_frames:
            raise CaptureFormatError(
                f"{name}: holds {self.layout.num_frames} frames of {cfg.bytes_per_frame} bytes but the config "
                f"sets numFrames = {cfg.num_frames}; the config does not match this capture"
            )
        partial = self.layout.partial_frame_bytes
        if partial and total % DCA1000_PACKET_BYTES:
            raise CaptureFormatError(
                f"{name}: {total} bytes end {partial} bytes into a frame of {cfg.bytes_per_frame}, and not on a "
                f"{DCA1000_PACKET_BYTES}-byte DCA1000 packet boundary, so this is not a capture stopped mid-frame: "
                f"the config ({shape} samples per frame) does not match this capture"
            )

    @property
    def num_frames(self) -> int:
        """Whole frames that :meth:`frames` yields."""
        return self.layout.num_frames

    @property
    def partial_frame_bytes(self) -> int:
        """Bytes of a trailing incomplete frame, dropped (0 if none)."""
        return self.layout.partial_frame_bytes

    def partial_frame_message(self) -> str | None:
        """A one-line description of the dropped partial frame, or None."""
        extra = self.partial_frame_bytes
        if not extra:
            return None
        chirp_bytes = self.cfg.bytes_per_frame // self.cfg.num_chirps_per_frame
        return (
            f"{self.name}: the last frame is incomplete ({extra} of {self.cfg.bytes_per_frame} bytes, "
            f"{extra // chirp_bytes} whole chirps); dropped it, keeping {self.num_frames} frames"
        )

    def raw_batches(self) -> Iterator[tuple[int, npt.NDArray[np.int16]]]:
        """Yield ``(first_frame_index, raw int16 words of up to frames_per_read whole frames)`` (reused buffer)."""
        bpf = self.cfg.bytes_per_frame
        buf = bytearray(bpf * self.frames_per_read)
        view = memoryview(buf)
        with _ConcatenatedFiles(self.layout.files) as stream:
            index = 0
            while index < self.num_frames:
                want = min(self.frames_per_read, self.num_frames - index)
                got = stream.readinto(view[: want * bpf])
                if got < want * bpf:
                    raise CaptureFormatError(
                        f"{self.name}: capture shrank while reading (got {got} of {want * bpf} bytes)"
                    )
                yield index, np.frombuffer(buf, dtype="<i2", count=want * bpf // 2)
                index += want

    def frames(self, *, copy: bool = False) -> Iterator[AdcFrame]:
        """Yield every whole frame as :class:`AdcFrame` (int16 IQ), in capture order."""
        bpf = self.cfg.bytes_per_frame
        out: npt.NDArray[np.int16] | None = None
        for first, raw in self.raw_batches():
            n = raw.size * 2 // bpf
            if out is None or out.shape[0] < n:
                out = raw_to_iq(raw, self.cfg)
                batch = out
            else:
                batch = raw_to_iq(raw, self.cfg, out=out[:n])
            for k in range(n):
                iq = batch[k].copy() if copy else batch[k]
                yield AdcFrame(first + k, (first + k) * bpf, iq)

    def __iter__(self) -> Iterator[AdcFrame]:
        return self.frames()


def read_capture(source: str | Path | Sequence[str | Path], cfg: RadarConfig) -> npt.NDArray[np.int16]:
    """All whole frames of a (small) capture at once: int16 ``[frames, loops, chirps, rx, samples(, 2)]``."""
    reader = DCA1000Reader(source, cfg)
    return np.stack([f.iq for f in reader.frames(copy=True)])


# ----------------------------------------------------------------------------------------------- writer


class DCA1000Writer:
    """Write frames in the DCA1000 byte layout, split into ``<prefix>_Raw_<n>.bin`` like mmWave Studio.

    Each file but the last holds the largest whole number of ``packet_bytes`` packets that fits in
    ``max_file_bytes`` (mmWave Studio's files are 1 GiB less a partial packet); frames straddle files.

    Args:
        directory: output directory (created if missing).
        cfg: the configuration that fixes the layout.
        max_file_bytes: split size (default 1 GiB).
        packet_bytes: split granularity (DCA1000 packet payload, 1456); None splits at exactly max_file_bytes.
        prefix: file name prefix (``adc_data`` -> ``adc_data_Raw_0.bin``).
    """

    def __init__(
        self,
        directory: str | Path,
        cfg: RadarConfig,
        max_file_bytes: int = DEFAULT_MAX_FILE_BYTES,
        *,
        packet_bytes: int | None = DCA1000_PACKET_BYTES,
        prefix: str = "adc_data",
    ) -> None:
        _check_layout(cfg)
        self.directory = Path(directory)
        self.cfg = cfg
        self.prefix = prefix
        if max_file_bytes <= 0:
            raise ValueError("max_file_bytes must be positive")
        if packet_bytes and max_file_bytes >= packet_bytes:
            self.file_bytes = max_file_bytes // packet_bytes * packet_bytes
        else:
            self.file_bytes = max_file_bytes
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(f"{self.directory}: cannot create capture directory ({err})") from err
        self.files: list[Path] = []
        self.bytes_written = 0
        self.frames_written = 0
        self._fh: BinaryIO | None = None
        self._in_file = 0

    def _next_file(self) -> None:
        if self._fh is not None:
            self._fh.close()
        path = self.directory / f"{self.prefix}_Raw_{len(self.files)}.bin"
        try:
            self._fh = open(path, "wb")
        except OSError as err:
            raise OutputError(f"{path}: cannot write ({err})") from err
        self.files.append(path)
        self._in_file = 0

    def write_bytes(self, data: bytes | memoryview) -> None:
        """Append raw stream bytes (already in DCA1000 layout), splitting files as needed."""
        mv = memoryview(data).cast("B")
        while len(mv):
            if self._fh is None or self._in_file >= self.file_bytes:
                self._next_file()
            n = min(len(mv), self.file_bytes - self._in_file)
            self._fh.write(mv[:n])  # type: ignore[union-attr]
            self._in_file += n
            self.bytes_written += n
            mv = mv[n:]

    def write_frame(self, iq: npt.NDArray[np.int16]) -> None:
        """Append one frame (or a batch of frames) of int16 IQ in :func:`raw_to_iq`'s output shape."""
        raw = iq_to_raw(iq, self.cfg)
        self.write_bytes(raw.astype("<i2", copy=False).data)
        self.frames_written += raw.size * 2 // self.cfg.bytes_per_frame

    def close(self) -> None:
        """Close the current file."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> DCA1000Writer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


# ----------------------------------------------------------------------------------------------- record log

_CTIME = "%a %b %d %H:%M:%S %Y"
_START_RE = re.compile(r"^\s*Capture start time\s*[-:,]\s*(?P<t>.+?)\s*,?\s*$", re.IGNORECASE | re.MULTILINE)


def _format_ctime(t_ns: int, tz: tzinfo) -> str:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    dt = datetime.fromtimestamp(sec, tz)
    if not nsec:
        return dt.strftime(_CTIME)
    frac = f"{nsec:09d}".rstrip("0")
    return dt.strftime(f"%a %b %d %H:%M:%S.{frac} %Y")


def write_capture_log(
    directory: str | Path,
    start_time_ns: int,
    *,
    end_time_ns: int | None = None,
    num_packets: int = 0,
    dropped_packets: int = 0,
    zero_filled_packets: int = 0,
    out_of_sequence_packets: int = 0,
    prefix: str = "adc_data",
    tz: tzinfo = timezone.utc,
) -> Path:
    """Write the DCA1000 CLI record log ``<prefix>_Raw_LogFile.csv`` with the capture start time and counts.

    Times are written the way the CLI does (C ``ctime`` style, ``Sun Dec 13 04:00:49 2026``) in the
    time zone ``tz``; a start time with a sub-second part gets a fraction after the seconds.  The packet
    counts are those of the capture (a file-based or simulated capture has no drops).
    """
    d = Path(directory)
    end = end_time_ns if end_time_ns is not None else start_time_ns
    lines = [
        f"Capture start time - {_format_ctime(start_time_ns, tz)}",
        f"Capture end time - {_format_ctime(end, tz)}",
        f"Duration(sec) - {max(0, (end - start_time_ns) // 1_000_000_000)}",
        f"Num of received packets - {num_packets}",
        f"Num of dropped packets - {dropped_packets}",
        f"Num of zero filled packets - {zero_filled_packets}",
        f"Num of out of sequence packets - {out_of_sequence_packets}",
    ]
    path = d / f"{prefix}{LOG_FILE_SUFFIX}"
    try:
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err})") from err
    return path


def parse_capture_time(text: str, *, tz: tzinfo = timezone.utc) -> int:
    """A DCA1000 log time (ctime style, optional fraction; or ISO 8601) -> ns since the Unix epoch.

    Naive times are taken in ``tz`` (the CLI writes the capture PC's local time without a zone).

    Raises:
        ValueError: the text is not a recognised time.
    """
    s = " ".join(text.strip().split())
    frac_ns = 0
    m = re.match(r"^(?P<head>.*\d{2}:\d{2}:\d{2})\.(?P<frac>\d{1,9})(?P<tail>.*)$", s)
    if m:
        frac_ns = int(m.group("frac").ljust(9, "0"))
        s = m.group("head") + m.group("tail")
    dt: datetime | None = None
    for fmt in (_CTIME, "%d-%b-%Y %H:%M:%S", "%Y-%m-%d %H:%M:%S"):
        try:
            dt = datetime.strptime(s, fmt)
            break
        except ValueError:
            continue
    if dt is None:
        dt = datetime.fromisoformat(s)
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=tz)
    epoch = datetime(1970, 1, 1, tzinfo=timezone.utc)
    delta = dt - epoch
    return (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000 + frac_ns


def find_capture_log(directory: str | Path) -> Path | None:
    """The DCA1000 record log (``*_LogFile.csv`` / ``*_LogFile.txt``) of a capture directory, or None."""
    d = Path(directory)
    if not d.is_dir():
        return None
    for pattern in (f"*{LOG_FILE_SUFFIX}", "*_LogFile.csv", "*_LogFile.txt"):
        found = sorted(d.glob(pattern))
        if found:
            return found[0]
    return None


def read_capture_start_time(directory: str | Path, *, tz: tzinfo = timezone.utc) -> int | None:
    """The capture start time from the DCA1000 record log of ``directory`` (ns), or None without a log.

    Raises:
        CaptureFormatError: a log whose start time is missing or unreadable.
    """
    path = find_capture_log(directory)
    if path is None:
        return None
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as err:
        raise CaptureFormatError(f"{path}: cannot read ({err})") from err
    m = _START_RE.search(text)
    if not m:
        raise CaptureFormatError(f"{path}: no 'Capture start time' line (pass --start-time)")
    try:
        return parse_capture_time(m.group("t"), tz=tz)
    except ValueError as err:
        raise CaptureFormatError(f"{path}: unreadable capture start time {m.group('t')!r} (pass --start-time)") from err
