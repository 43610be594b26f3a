"""Fuzz the DCA1000 reader: any valid config x random bytes, truncations, wrong lengths, packet-header dumps."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from fuzz_strategies import radar_configs
from fuzz_support import outcome
from hypothesis import given
from hypothesis import strategies as st

from radlog.errors import CaptureFormatError, ConfigError
from radlog.radar.config import RadarConfig
from radlog.radar.dca1000 import (
    DCA1000_PACKET_BYTES,
    DCA1000Reader,
    DCA1000Writer,
    iq_to_raw,
    parse_capture_time,
    raw_to_iq,
    read_capture_start_time,
)


def _read_all(path: Path | list[Path], cfg: RadarConfig) -> list[np.ndarray]:
    reader = DCA1000Reader(path, cfg, frames_per_read=3)
    frames = [f.iq.copy() for f in reader.frames()]
    assert len(frames) == reader.num_frames
    return frames


def _iq(cfg: RadarConfig, n_frames: int, seed: int) -> np.ndarray:
    if cfg.num_frames:
        n_frames = min(n_frames, cfg.num_frames)  # a capture holds at most numFrames frames
    shape = (n_frames, *cfg.adc_frame_shape) + ((2,) if cfg.complex_output else ())
    return np.random.default_rng(seed).integers(-32768, 32768, size=shape, dtype=np.int16)


@given(radar_configs(dca_layout=True), st.integers(1, 4), st.integers(0, 2**32 - 1))
def test_iq_to_raw_to_file_to_reader_round_trips(cfg: RadarConfig, n_frames: int, seed: int) -> None:
    iq = _iq(cfg, n_frames, seed)
    raw = iq_to_raw(iq, cfg)
    assert np.array_equal(raw_to_iq(raw, cfg), iq)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "adc_data.bin"
        path.write_bytes(raw.astype("<i2").tobytes())
        assert np.array_equal(np.stack(_read_all(path, cfg)), iq)


@given(radar_configs(dca_layout=True), st.integers(1, 3), st.integers(0, 2**32 - 1), st.integers(1, 5))
def test_split_files_round_trip(cfg: RadarConfig, n_frames: int, seed: int, packets_per_file: int) -> None:
    iq = _iq(cfg, n_frames, seed)
    with tempfile.TemporaryDirectory() as d:
        with DCA1000Writer(d, cfg, max_file_bytes=packets_per_file * DCA1000_PACKET_BYTES) as w:
            w.write_frame(iq)
        assert np.array_equal(np.stack(_read_all(Path(d), cfg)), iq)


@given(radar_configs(), st.binary(max_size=4096) | st.integers(0, 6000).map(lambda n: bytes(n)))
def test_random_bytes_under_any_config(cfg: RadarConfig, data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "adc_data.bin"
        path.write_bytes(data)
        result = outcome(lambda: _read_all(path, cfg))
        if isinstance(result, (CaptureFormatError, ConfigError)):
            return
        assert not isinstance(result, BaseException), result
        # a valid result: whole frames of the configured shape, and nothing beyond the bytes there
        assert len(result) == len(data) // cfg.bytes_per_frame
        for frame in result:
            assert frame.shape[:4] == cfg.adc_frame_shape


@given(radar_configs(dca_layout=True), st.integers(1, 3), st.data())
def test_truncated_and_padded_captures(cfg: RadarConfig, n_frames: int, data: st.DataObject) -> None:
    raw = iq_to_raw(_iq(cfg, n_frames, 7), cfg).astype("<i2").tobytes()
    cut = data.draw(st.integers(0, len(raw) + 3 * DCA1000_PACKET_BYTES))
    blob = raw[:cut] if cut <= len(raw) else raw + bytes(cut - len(raw))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "adc_data.bin"
        path.write_bytes(blob)
        result = outcome(lambda: _read_all(path, cfg))
        if isinstance(result, list):
            assert len(result) == len(blob) // cfg.bytes_per_frame


@given(radar_configs(dca_layout=True), st.integers(2, 4), st.integers(0, 2**32 - 1), st.data())
def test_packet_header_dumps(cfg: RadarConfig, n_packets: int, seed: int, data: st.DataObject) -> None:
    """Raw dumps with the 10-byte UDP headers kept (mmWave Studio's raw file), with variants of the header."""
    rng = np.random.default_rng(seed)
    first_seq = data.draw(st.sampled_from([1, 0, 2, 2**32 - 1]))
    chunks = []
    for k in range(n_packets):
        seq = (first_seq + k) % 2**32
        count = data.draw(st.sampled_from([k * DCA1000_PACKET_BYTES, 0, 2**47]))
        chunks.append(seq.to_bytes(4, "little") + count.to_bytes(6, "little") + rng.bytes(DCA1000_PACKET_BYTES))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "adc_data_Raw_0.bin"
        path.write_bytes(b"".join(chunks))
        result = outcome(lambda: _read_all(Path(d), cfg))
        if first_seq == 1 and all(
            int.from_bytes(c[4:10], "little") == k * DCA1000_PACKET_BYTES for k, c in enumerate(chunks[:2])
        ):
            assert isinstance(result, CaptureFormatError) and "packet headers" in str(result)


@given(st.lists(st.sampled_from(["adc_data_Raw_0.bin", "adc_data_Raw_1.bin", "adc_data_Raw_3.bin", "adc_data.bin",
                                 "x_0.bin", "x_1.bin", "other.bin", "b_Raw_0.bin", "adc_data_Raw_01.bin"]),
                unique=True, max_size=5), radar_configs(dca_layout=True))  # fmt: skip
def test_capture_directories_of_any_file_set(names: list[str], cfg: RadarConfig) -> None:
    with tempfile.TemporaryDirectory() as d:
        for name in names:
            (Path(d) / name).write_bytes(bytes(cfg.bytes_per_frame))
        result = outcome(lambda: _read_all(Path(d), cfg))
        assert isinstance(result, (list, CaptureFormatError, ConfigError))


@given(st.text(max_size=80))
def test_capture_log_start_time(text: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "adc_data_Raw_LogFile.csv").write_text(f"Capture start time - {text}\n", encoding="utf-8")
        result = outcome(lambda: read_capture_start_time(d))
        assert result is None or isinstance(result, (int, CaptureFormatError))


@given(st.text(max_size=40))
def test_parse_capture_time_raises_only_value_error(text: str) -> None:
    try:
        t = parse_capture_time(text)
    except ValueError:
        return
    assert isinstance(t, int)


def test_real_output_with_an_odd_sample_count_is_refused_by_reader_and_writer() -> None:
    """Regression: real output with an odd sample count per frame was written, then refused as a partial group."""
    import dataclasses

    from radlog.radar.config import awr1843_default_config

    cfg = dataclasses.replace(
        awr1843_default_config(), complex_output=False, num_adc_samples=1, num_loops=1, rx_channels=(0,),
        chirp_tx=((0,),),
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "adc_data.bin").write_bytes(bytes(4))
        for call in (lambda: DCA1000Reader(d, cfg), lambda: DCA1000Writer(d, cfg)):
            result = outcome(call)
            assert isinstance(result, ConfigError) and "even count" in str(result)
