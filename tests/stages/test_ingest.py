"""Tests of the ingest stage (radlog.stages.ingest) through the ``radlog ingest`` command line."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from radlog.radar.adc_message import config_from_proto, decode_adc_frame_int16
from radlog.radar.config import RadarConfig, awr1843_default_config
from radlog.radar.dca1000 import DCA1000Writer, write_capture_log
from radlog.radar.mmwave_json import write_mmwave_json
from radlog.radar.sdk_cfg import write_sdk_cfg
from radlog.stages.ingest import frame_time_ns, load_nominal_extrinsic, parse_time_ns

START_NS = 1_765_598_449_000_000_000


def small_cfg() -> RadarConfig:
    return dataclasses.replace(awr1843_default_config(), num_loops=8, num_adc_samples=64, chirp_tx=((0,), (2,), (1,)))


def make_radar(d: Path, cfg: RadarConfig, n_frames: int, *, log: bool = True, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    frames = rng.integers(-1500, 1500, size=(n_frames, *cfg.adc_frame_shape, 2), dtype=np.int16)
    with DCA1000Writer(d, cfg, max_file_bytes=50_000) as w:
        for f in frames:
            w.write_frame(f)
    write_mmwave_json(d / "capture.mmwave.json", cfg)
    if log:
        write_capture_log(d, START_NS)
    return frames


def make_camera(d: Path, n: int, t0_ns: int, dt_ns: int) -> list[bytes]:
    import cv2

    from radlog.vision.intrinsics import CameraIntrinsics, write_ros_camera_info

    cam = d / "camera"
    cam.mkdir(parents=True)
    rows = ["filename,timestamp_ns"]
    images = []
    for k in range(n):
        img = np.full((48, 64, 3), 20 * k, dtype=np.uint8)
        ok, buf = cv2.imencode(".jpg", img)
        assert ok
        data = buf.tobytes()
        (cam / f"{k:06d}.jpg").write_bytes(data)
        images.append(data)
        rows.append(f"{k:06d}.jpg,{t0_ns + k * dt_ns}")
    (cam / "timestamps.csv").write_text("\n".join(rows) + "\n")
    write_ros_camera_info(d / "camera.yaml", CameraIntrinsics.pinhole(64, 48, 50.0, 50.0, 32.0, 24.0))
    return images


def run_cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[bytes]:
    full_env = {**os.environ, "RADLOG_QUIET": "1", **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "radlog", "ingest", *args], capture_output=True, env=full_env, timeout=120
    )


def run_main(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    """``radlog ingest ARGS`` in this process (faster than a subprocess); returns (exit code, stderr)."""
    from radlog.cli import main

    capsys.readouterr()
    try:
        main(["ingest", *args])
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


def read_log(path: Path) -> list[tuple[str, int, object]]:
    from radlog.logio import open_log

    with open_log(str(path)) as reader:
        return [(m.topic, m.log_time_ns, m.decode()) for m in reader.messages()]


def test_radar_and_camera_capture(tmp_path: Path) -> None:
    cfg = small_cfg()
    cap = tmp_path / "cap"
    frames = make_radar(cap, cfg, 6)
    images = make_camera(cap, 5, START_NS + 10_000_000, 40_000_000)
    nominal = tmp_path / "extrinsic.json"
    r = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]  # radar y forward -> camera z forward
    nominal.write_text(
        json.dumps(
            {
                "parent_frame": "camera",
                "child_frame": "radar",
                "rotation_matrix": r,
                "translation_m": [0.1, -0.05, 0.02],
            }
        )
    )
    out = tmp_path / "out.mcap"
    res = run_cli(str(cap), "-o", str(out), "--nominal", str(nominal))
    assert res.returncode == 0, res.stderr.decode()
    msgs = read_log(out)
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    topics = [t for t, _, _ in msgs]
    assert topics[0] == "/tf_static"
    assert topics.count("/radar/config") == 1 and topics.count("/camera/calibration") == 1
    assert topics.count("/radar/adc") == 6 and topics.count("/camera/image") == 5
    cfg_msg = next(m for t, _, m in msgs if t == "/radar/config")
    got_cfg = config_from_proto(cfg_msg)
    assert got_cfg.chirp_tx == cfg.chirp_tx
    assert cfg_msg.source_format == "mmwave-json"
    assert cfg_msg.range_resolution_m == pytest.approx(cfg.range_resolution_m)
    assert len(cfg_msg.antenna.tx_positions) == 3
    adc = [(t, m) for topic, t, m in msgs if topic == "/radar/adc"]
    for k, (t, m) in enumerate(adc):
        assert t == frame_time_ns(START_NS, k, got_cfg.frame_period_s)
        assert m.frame_index == k
        np.testing.assert_array_equal(decode_adc_frame_int16(m), frames[k])
    imgs = [(t, m) for topic, t, m in msgs if topic == "/camera/image"]
    assert [m.data for _, m in imgs] == images  # passed through, not re-encoded
    assert all(m.frame_id == "camera" and m.format == "jpeg" for _, m in imgs)
    assert [t for t, _ in imgs] == [START_NS + 10_000_000 + k * 40_000_000 for k in range(5)]
    from radlog.logio import open_log
    from radlog.logio.provenance import parse_chain

    with open_log(str(out)) as reader:
        chain = parse_chain(reader.provenance())
    assert [r.stage for r in chain] == ["ingest"]
    assert chain[0].config["capture_dir"] == str(cap)
    assert chain[0].config["nominal"] == str(nominal)
    tf = next(m for t, _, m in msgs if t == "/tf_static")
    assert (tf.parent_frame_id, tf.child_frame_id) == ("camera", "radar")
    assert tf.translation.x == pytest.approx(0.1)
    assert [tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w] == pytest.approx(
        [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]
    )


def test_stdout_gives_the_same_bytes_as_a_file(tmp_path: Path) -> None:
    cap = tmp_path / "cap"
    make_radar(cap, small_cfg(), 3)
    env = {"SOURCE_DATE_EPOCH": "1765000000"}
    out = tmp_path / "a.mcap"
    assert run_cli(str(cap), "-o", str(out), env=env).returncode == 0
    piped = run_cli(str(cap), "-o", "-", env=env)
    assert piped.returncode == 0, piped.stderr.decode()
    assert piped.stdout == out.read_bytes()


def test_radar_only_with_sdk_cfg_and_iso_start_time(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = small_cfg()
    cap = tmp_path / "cap"
    make_radar(cap, cfg, 2, log=False)
    (cap / "capture.mmwave.json").unlink()
    write_sdk_cfg(cap / "profile.cfg", cfg)
    out = tmp_path / "o.mcap"
    code, err = run_main(capsys, str(cap), "-o", str(out))
    assert code == 2
    assert "--start-time" in err and not out.exists()
    code, err = run_main(
        capsys, str(cap), "-o", str(out), "--start-time", "2025-12-13T04:00:49.5Z", "--compression", "lz4"
    )
    assert code == 0, err
    msgs = read_log(out)
    assert msgs[0][0] == "/radar/config" and msgs[0][1] == START_NS + 500_000_000
    assert msgs[0][2].source_format == "sdk-cfg"


def test_warns_when_camera_and_radar_do_not_overlap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cap = tmp_path / "cap"
    make_radar(cap, small_cfg(), 2)
    make_camera(cap, 2, START_NS + 3600 * 10**9, 33_000_000)  # an hour later: wrong clock or start time
    code, err = run_main(capsys, str(cap), "-o", str(tmp_path / "o.mcap"), "-q")
    assert code == 0, err
    assert "do not overlap in time" in err


def test_camera_only_capture(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cap = tmp_path / "cap"
    make_camera(cap, 3, START_NS, 33_000_000)
    out = tmp_path / "o.mcap"
    code, err = run_main(capsys, str(cap), "-o", str(out))
    assert code == 0, err
    assert [t for t, _, _ in read_log(out)] == [
        "/camera/calibration",
        "/camera/image",
        "/camera/image",
        "/camera/image",
    ]


def test_partial_last_frame_warns_and_is_dropped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = small_cfg()
    cap = tmp_path / "cap"
    make_radar(cap, cfg, 3)
    files = sorted(cap.glob("adc_data_Raw_*.bin"), key=lambda p: int(p.stem.split("_")[-1]))
    total = sum(p.stat().st_size for p in files)
    with files[-1].open("ab") as fh:  # the user stopped the capture: whole 1456-byte packets, mid-frame
        fh.write(b"\1\0" * ((-total) % 1456 // 2 + 728))
    out = tmp_path / "o.mcap"
    code, err = run_main(capsys, str(cap), "-o", str(out), "--quiet")
    assert code == 0, err
    assert "radlog: warning:" in err and "1984 of 24576 bytes" in err
    assert [t for t, _, _ in read_log(out)].count("/radar/adc") == 3


def _bad_capture(tmp_path: Path, kind: str) -> Path:
    cfg = small_cfg()
    cap = tmp_path / kind
    if kind == "missing":
        return cap
    make_radar(cap, cfg, 2)
    if kind == "small_bin":
        for p in cap.glob("*.bin"):
            p.unlink()
        (cap / "adc_data_Raw_0.bin").write_bytes(b"\0" * 1000)
    elif kind == "size_contradicts":
        with (cap / "adc_data_Raw_0.bin").open("ab") as fh:
            fh.write(b"\0\0")
    elif kind == "bad_json":
        (cap / "capture.mmwave.json").write_text('{"mmWaveDevices": [')
    elif kind == "no_tx":
        text = (cap / "capture.mmwave.json").read_text().replace('"txChannelEn": "0x7"', '"txChannelEn": "0x0"')
        (cap / "capture.mmwave.json").write_text(text)
    elif kind == "cfg_unknown_cmd":
        (cap / "capture.mmwave.json").unlink()
        write_sdk_cfg(cap / "p.cfg", cfg)
        (cap / "p.cfg").write_text((cap / "p.cfg").read_text() + "warpDrive 9\n")
    elif kind == "cfg_arity":
        (cap / "capture.mmwave.json").unlink()
        write_sdk_cfg(cap / "p.cfg", cfg)
        (cap / "p.cfg").write_text((cap / "p.cfg").read_text().replace("frameCfg 0 2 8 0", "frameCfg 0 2 8"))
    elif kind == "intrinsics_not_3x3":
        make_camera(cap, 2, START_NS, 33_000_000)
        (cap / "camera.yaml").write_text(
            "image_width: 64\nimage_height: 48\ncamera_matrix:\n  rows: 2\n  cols: 3\n  data: [50, 0, 32, 0, 50, 24]\n"
            "distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n"
        )
    elif kind == "unreadable_video":
        (cap / "camera.mp4").write_bytes(b"this is not a video" * 100)
        (cap / "camera.timestamps.csv").write_text("timestamp_ns\n1\n")
    elif kind == "no_config":
        (cap / "capture.mmwave.json").unlink()
    return cap


@pytest.mark.parametrize(
    ("kind", "needle"),
    [
        ("missing", "does not exist"),
        ("small_bin", "smaller than one frame"),
        ("size_contradicts", "2-lane sample groups"),
        ("bad_json", "not valid JSON"),
        ("no_tx", "no TX channel"),
        ("cfg_unknown_cmd", "unknown command 'warpDrive'"),
        ("cfg_arity", "frameCfg takes 7 arguments"),
        ("intrinsics_not_3x3", "camera.yaml"),
        ("unreadable_video", "camera.mp4"),
        ("no_config", "no radar config"),
    ],
)
def test_bad_inputs_exit_2_with_one_line_and_no_output(tmp_path: Path, kind: str, needle: str) -> None:
    cap = _bad_capture(tmp_path, kind)
    out = tmp_path / "out.mcap"
    res = run_cli(str(cap), "-o", str(out))
    err = res.stderr.decode()
    assert res.returncode == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("radlog: error: "), err
    assert needle in lines[0]
    assert "Traceback" not in err
    assert not out.exists()
    assert not list(tmp_path.glob(".out.mcap*"))  # no temporary file left behind


def test_existing_output_needs_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cap = tmp_path / "cap"
    make_radar(cap, small_cfg(), 1)
    out = tmp_path / "o.mcap"
    out.write_bytes(b"keep me")
    code, err = run_main(capsys, str(cap), "-o", str(out))
    assert code == 2 and "--force" in err
    assert out.read_bytes() == b"keep me"
    assert run_main(capsys, str(cap), "-o", str(out), "--force")[0] == 0
    assert out.read_bytes()[:8] == b"\x89MCAP0\r\n"


def test_parse_time_ns() -> None:
    assert parse_time_ns("1765598449000000001") == 1_765_598_449_000_000_001
    assert parse_time_ns("2025-12-13T04:00:49.123456789Z") == START_NS + 123_456_789
    assert parse_time_ns("2025-12-13T05:00:49+01:00") == START_NS
    assert parse_time_ns("2025-12-13 04:00:49") == START_NS
    from radlog.errors import InputError

    with pytest.raises(InputError, match="--start-time"):
        parse_time_ns("yesterday")


def test_nominal_extrinsic_checks(tmp_path: Path) -> None:
    from radlog.errors import ConfigError

    p = tmp_path / "e.json"
    p.write_text(json.dumps({"rotation_matrix": [[1, 0], [0, 1]], "translation_m": [0, 0, 0]}))
    with pytest.raises(ConfigError, match="3x3"):
        load_nominal_extrinsic(p)
    p.write_text(json.dumps({"rotation_matrix": [[2, 0, 0], [0, 1, 0], [0, 0, 1]], "translation_m": [0, 0, 0]}))
    with pytest.raises(ConfigError, match="not a rotation"):
        load_nominal_extrinsic(p)
    p.write_text(json.dumps({"quaternion_xyzw": [0, 0, 0, 1], "translation_m": [1, 2, 3]}))
    assert load_nominal_extrinsic(p) == ((1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0))


def test_nearest_per_slot_keeps_the_item_nearest_each_slot_time() -> None:
    from radlog.stages.ingest import nearest_per_slot

    # slots of 100 around 0, 100, 200, ...: 40 and 60 -> slot 0 and 1; 150 is halfway: the later slot (2)
    times = [-30, 10, 40, 60, 90, 150, 160, 240, 260, 420]
    kept = list(nearest_per_slot(times, lambda t: t, 0, 100))
    assert kept == [10, 90, 160, 260, 420]
    assert list(nearest_per_slot([95, 105], lambda t: t, 0, 100)) == [95]  # a tie: the earlier
    assert list(nearest_per_slot([], lambda t: t, 0, 100)) == []
    with pytest.raises(ValueError, match="step"):
        list(nearest_per_slot(times, lambda t: t, 0, 0))


def test_frame_stride_keeps_every_nth_radar_frame_and_the_image_nearest_each(tmp_path: Path) -> None:
    cfg = small_cfg()
    cap = tmp_path / "cap"
    frames = make_radar(cap, cfg, 6)
    period_ns = round(cfg.frame_period_s * 1e9)
    dt_ns = period_ns // 2  # two images per radar frame, the first 5 ms after the radar's start
    images = make_camera(cap, 12, START_NS + 5_000_000, dt_ns)
    out = tmp_path / "out.mcap"
    res = run_cli(str(cap), "-o", str(out), "--frame-stride", "3")
    assert res.returncode == 0, res.stderr.decode()
    msgs = read_log(out)
    adc = [m for topic, _, m in msgs if topic == "/radar/adc"]
    assert [m.frame_index for m in adc] == [0, 3]
    for m in adc:
        np.testing.assert_array_equal(decode_adc_frame_int16(m), frames[m.frame_index])
    kept = [(t, m.data) for topic, t, m in msgs if topic == "/camera/image"]
    image_times = [START_NS + 5_000_000 + k * dt_ns for k in range(12)]
    for m in adc:  # each kept radar frame keeps the image a match would pair with it
        t_radar = frame_time_ns(START_NS, m.frame_index, cfg.frame_period_s)
        k = min(range(12), key=lambda j: abs(image_times[j] - t_radar))
        assert (image_times[k], images[k]) in kept
    assert len(kept) == 3  # 12 images over 6 frame periods: one per slot of 3 periods (the last has no radar frame)
    assert [t for topic, t, _ in msgs if topic == "/camera/calibration"] == [kept[0][0]]


def test_frame_stride_without_radar_keeps_every_nth_image(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cap = tmp_path / "cap"
    images = make_camera(cap, 5, START_NS, 33_000_000)
    out = tmp_path / "o.mcap"
    code, err = run_main(capsys, str(cap), "-o", str(out), "--frame-stride", "2")
    assert code == 0, err
    assert [m.data for t, _, m in read_log(out) if t == "/camera/image"] == images[::2]


@pytest.mark.parametrize(("stride", "shown"), [("0", "0"), ("-2", "-2"), ("1.5", "'1.5'"), ("fast", "'fast'")])
def test_bad_frame_stride_is_exit_2_with_one_line_and_no_output(tmp_path: Path, stride: str, shown: str) -> None:
    cap = tmp_path / "cap"
    make_radar(cap, small_cfg(), 2)
    out = tmp_path / "out.mcap"
    res = run_cli(str(cap), "-o", str(out), "--frame-stride", stride)
    err = res.stderr.decode().strip()
    assert res.returncode == 2, err
    assert err.splitlines() == [f"radlog: error: --frame-stride must be 'auto' or a whole number >= 1, got {shown}"]
    assert not out.exists()


def test_auto_frame_stride_keeps_at_most_15_radar_frames_a_second() -> None:
    from radlog.stages.ingest import AUTO_MAX_FRAME_RATE_HZ, auto_frame_stride, parse_frame_stride

    assert AUTO_MAX_FRAME_RATE_HZ == 15.0
    rates_hz = {30.0: 2, 20.0: 2, 15.0: 1, 10.0: 1, 60.0: 4, 16.0: 2, 5.0: 1}
    assert {hz: auto_frame_stride(1.0 / hz) for hz in rates_hz} == rates_hz
    assert auto_frame_stride(None) == auto_frame_stride(0.0) == auto_frame_stride(float("nan")) == 1
    assert parse_frame_stride("auto") is None and parse_frame_stride(" AUTO ") is None
    assert parse_frame_stride("3") == 3


def test_frame_stride_auto_is_the_radar_rates_stride_and_the_metadata_holds_it(tmp_path: Path) -> None:
    """The 30 fps test radar: auto keeps every other frame, as --frame-stride 2 does, and says 2 in its record."""
    from radlog.logio.provenance import parse_chain
    from radlog.logio.reader import open_log

    cfg = small_cfg()
    assert abs(cfg.frame_period_s - 1 / 30) < 1e-9
    cap = tmp_path / "cap"
    make_radar(cap, cfg, 5)
    make_camera(cap, 10, START_NS + 5_000_000, round(cfg.frame_period_s * 1e9) // 2)
    logs = {}
    for stride in ("auto", "2", "1"):
        out = tmp_path / f"{stride}.mcap"
        res = run_cli(str(cap), "-o", str(out), "--frame-stride", stride)
        assert res.returncode == 0, res.stderr.decode()
        with open_log(str(out)) as reader:
            (record,) = parse_chain(reader.provenance())
        logs[stride] = ([(topic, t) for topic, t, _ in read_log(out)], record.config["frame_stride"])
    assert logs["auto"] == logs["2"] and logs["auto"][1] == 2
    assert logs["1"][1] == 1 and len(logs["1"][0]) > len(logs["2"][0])
