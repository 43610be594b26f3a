"""End-to-end tests of the ``rad`` stage (``radlog rad``) on tiny MCAP logs of synthesized point targets."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _testload import load_helper
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from typer.testing import CliRunner

from radlog.cli import app
from radlog.logio import Topic, open_log, open_output
from radlog.radar.adc_message import config_to_proto, encode_adc_frame
from radlog.radar.config import awr1843_default_config
from radlog.radar.dsp import RadProcessor, peak_index, velocity_bin
from radlog.stages.rad import decode_cube, heatmap_mono8


def _load_pointtarget():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_pointtarget", "radar/pointtarget.py")


pt = _load_pointtarget()

#: A small config (64 samples, 16 loops, 3 TX x 4 RX) so the logs stay tiny.
CFG = dataclasses.replace(awr1843_default_config(), num_adc_samples=64, num_loops=16)
T0_NS = 1_700_000_000_000_000_000
N_FRAMES = 5
RANGE_BIN, AZ_SIN, VEL_BINS = 20, 0.375, 3


def _velocity() -> float:
    return VEL_BINS * CFG.velocity_resolution_mps


@pytest.fixture(autouse=True)
def _quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RADLOG_QUIET", "1")


def _write_log(path: Path, *, with_config: bool = True, with_adc: bool = True) -> None:
    range_m = RANGE_BIN * CFG.range_resolution_m
    period_ns = round(CFG.frame_period_s * 1e9)
    with open_output(path, stage="test-fixture", config=None, inputs=[]) as writer:
        if with_config:
            writer.write(Topic.RADAR_CONFIG, config_to_proto(CFG, T0_NS, "test", "test"), T0_NS)
        writer.write(Topic.CAMERA_CALIBRATION, CameraCalibration(width=640, height=480, frame_id="camera"), T0_NS)
        for i in range(N_FRAMES if with_adc else 0):
            # the target moves on between frames; each frame starts where the last left it
            r = range_m + _velocity() * i * CFG.frame_period_s
            tgt = pt.radial_target(r, AZ_SIN, elevation_sin=0.2, radial_velocity_mps=_velocity())
            iq = pt.synthesize(CFG, [tgt], noise_std=2.0, seed=i)
            frame = np.stack([iq.real, iq.imag], axis=-1).round().astype(np.int16)
            t_ns = T0_NS + i * period_ns
            writer.write(Topic.RADAR_ADC, encode_adc_frame(frame, t_ns, i), t_ns)


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.stderr


def _read(path: Path) -> tuple[dict[str, list[object]], list[dict[str, str]]]:
    by_topic: dict[str, list[object]] = {}
    with open_log(path) as reader:
        for msg in reader.messages():
            by_topic.setdefault(msg.topic, []).append(msg)
        prov = reader.provenance()
    return by_topic, prov


def test_rad_stage_end_to_end(tmp_path: Path) -> None:
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    _write_log(src)
    code, err = _run("rad", str(src), "-o", str(out))
    assert code == 0, err
    by_topic, prov = _read(out)
    assert Topic.RADAR_ADC not in by_topic  # dropped by default
    assert len(by_topic[Topic.CAMERA_CALIBRATION]) == 1  # passed through
    assert len(by_topic[Topic.RADAR_CONFIG]) == 1
    cubes = by_topic[Topic.RADAR_RAD]
    images = by_topic[Topic.RADAR_RANGE_AZIMUTH]
    assert len(cubes) == len(images) == N_FRAMES
    ref = RadProcessor(CFG)
    for i, (cm, im) in enumerate(zip(cubes, images, strict=True)):
        assert cm.schema_name == "radlog.RadCube" and im.schema_name == "foxglove.RawImage"
        msg = cm.decode()
        assert cm.log_time_ns == T0_NS + i * round(CFG.frame_period_s * 1e9)
        assert msg.frame_index == i and msg.frame_id == "radar"
        assert msg.timestamp.seconds * 10**9 + msg.timestamp.nanos == cm.log_time_ns
        cube, elevation = decode_cube(msg)
        assert cube.shape == ref.cube_shape == tuple(msg.shape)
        k, a, d = peak_index(cube)
        assert abs(k - RANGE_BIN) <= 1
        assert msg.azimuth_sin[a] == pytest.approx(AZ_SIN)
        assert d == velocity_bin(ref.axes, _velocity())
        assert msg.velocity_mps[d] > 0 and msg.azimuth_rad[a] > 0
        assert np.asarray(msg.range_m) == pytest.approx(ref.axes.range_m)
        assert elevation is not None and list(msg.elevation_shape) == [cube.shape[0], cube.shape[1]]
        assert float(elevation[k, a]) == pytest.approx(np.arcsin(0.2), abs=0.05)
        processing = json.loads(msg.processing)
        assert processing["range_window"] == "hann" and processing["cube_shape"] == list(cube.shape)
        img = im.decode()
        assert (img.width, img.height, img.encoding, img.step) == (cube.shape[1], cube.shape[0], "mono8", img.width)
        pixels = np.frombuffer(img.data, dtype=np.uint8).reshape(img.height, img.width)
        row, col = np.unravel_index(int(np.argmax(pixels)), pixels.shape)
        assert (cube.shape[0] - 1 - row, col) == (k, a)  # far range at the top
    assert prov[-1]["stage"] == "rad"
    config = json.loads(prov[-1]["config"])
    assert config["params"]["azimuth_bins"] == 64 and config["batch_frames"] == 8


def test_rad_options_keep_drop_and_encoding(tmp_path: Path) -> None:
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    _write_log(src)
    code, err = _run(
        "rad",
        str(src),
        "-o",
        str(out),
        "--keep",
        Topic.RADAR_ADC,
        "--drop",
        Topic.CAMERA_CALIBRATION,
        "--encoding",
        "db_float16",
        "--elevation",
        "cell",
        "--batch",
        "2",
        "--remove-clutter",
    )
    assert code == 0, err
    by_topic, _ = _read(out)
    assert len(by_topic[Topic.RADAR_ADC]) == N_FRAMES
    assert Topic.CAMERA_CALIBRATION not in by_topic
    msg = by_topic[Topic.RADAR_RAD][0].decode()
    assert msg.encoding == 2  # LOG_DB_FLOAT16
    cube, elevation = decode_cube(msg)
    assert elevation is not None and elevation.shape == cube.shape
    assert json.loads(msg.processing)["remove_static_clutter"] is True


@pytest.mark.parametrize(
    ("kwargs", "topic"),
    [({"with_adc": False}, Topic.RADAR_ADC), ({"with_config": False}, Topic.RADAR_CONFIG)],
)
def test_missing_topic_is_exit_2_and_leaves_no_output(tmp_path: Path, kwargs: dict[str, bool], topic: str) -> None:
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    _write_log(src, **kwargs)
    code, err = _run("rad", str(src), "-o", str(out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("radlog: error:")
    assert topic in lines[0] and str(src) in lines[0]
    assert not out.exists()
    assert not [p for p in os.listdir(tmp_path) if p != "in.mcap"]  # no temporary left behind either


def test_rad_streams_stdin_to_stdout(tmp_path: Path) -> None:
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    _write_log(src)
    env = dict(os.environ, RADLOG_QUIET="1")
    with src.open("rb") as stdin:
        proc = subprocess.run(
            [sys.executable, "-m", "radlog", "rad", "-", "-o", "-", "--batch", "3"],
            stdin=stdin,
            capture_output=True,
            env=env,
            timeout=120,
        )
    assert proc.returncode == 0, proc.stderr.decode()
    piped = tmp_path / "piped.mcap"
    piped.write_bytes(proc.stdout)
    code, err = _run("rad", str(src), "-o", str(out))
    assert code == 0, err
    a, _ = _read(piped)
    b, _ = _read(out)
    assert [m.data for m in a[Topic.RADAR_RAD]] == [m.data for m in b[Topic.RADAR_RAD]]
    assert [m.log_time_ns for m in a[Topic.RADAR_RANGE_AZIMUTH]] == [
        m.log_time_ns for m in b[Topic.RADAR_RANGE_AZIMUTH]
    ]


def test_bad_option_is_exit_2(tmp_path: Path) -> None:
    src, out = tmp_path / "in.mcap", tmp_path / "out.mcap"
    _write_log(src)
    code, err = _run("rad", str(src), "-o", str(out), "--range-window", "kaiser")
    assert code == 2 and "kaiser" in err
    assert not out.exists()


def test_heatmap_mono8_orientation_and_scale() -> None:
    db = np.full((4, 3), -100.0, dtype=np.float32)
    db[0, 2] = 10.0  # nearest range, rightmost azimuth
    db[3, 0] = -20.0  # farthest range, leftmost azimuth: 30 dB down
    img = heatmap_mono8(db, 40.0)
    assert img.shape == (4, 3) and img.dtype == np.uint8
    assert img[3, 2] == 255  # nearest range is the bottom row
    assert img[0, 0] == 63  # 30 dB below the peak of a 40 dB scale: int(255 * 10 / 40)
    assert img[1, 1] == 0


def test_in_memory_cubes_hold_what_the_serialised_ones_do(tmp_path: Path) -> None:
    from radlog.stages.rad import CubeInMemory, RadStage, RadStageConfig, cube_header

    src = tmp_path / "in.mcap"
    _write_log(src)
    with open_log(src) as reader:
        messages = [m for m in reader.messages() if m.topic in (Topic.RADAR_CONFIG, Topic.RADAR_ADC)]
    outs = {}
    for in_memory in (False, True):
        stage = RadStage(RadStageConfig(batch_frames=2), "test", in_memory=in_memory)
        got = [o for m in messages for o in stage.on_message(m)] + list(stage.finish())
        outs[in_memory] = [o.message for o in got if o.topic == Topic.RADAR_RAD]
    assert len(outs[True]) == len(outs[False]) == N_FRAMES
    for wire, mem in zip(outs[False], outs[True], strict=True):
        assert isinstance(mem, CubeInMemory) and not mem.header.data
        cube_w, elev_w = decode_cube(wire)
        cube_m, elev_m = decode_cube(mem)
        np.testing.assert_array_equal(cube_m, cube_w)
        assert elev_w is not None and elev_m is not None
        np.testing.assert_array_equal(elev_m, elev_w)
        header = cube_header(mem)
        assert header.frame_index == wire.frame_index and list(header.range_m) == list(wire.range_m)
        assert cube_header(wire) is wire
