"""End-to-end tests of the ``detect`` stage (``radlog detect``) and of the point-cloud ingest on small MCAP logs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import polars as pl
import pytest
from _testload import load_helper
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from typer.testing import CliRunner

from radlog.cli import app
from radlog.logio import Topic, open_log, open_output
from radlog.logio.timeconv import ns_to_timestamp
from radlog.models.image_embedding import EMBEDDING_DIM, IMAGE_EMBEDDING_NAME
from radlog.radar.adc_message import config_to_proto, encode_adc_frame
from radlog.radar.cfar import CFAR_EMBEDDING_FIELDS
from radlog.radar.config import awr1843_default_config
from radlog.radar.pointcloud import POINT_EMBEDDING_FIELDS
from radlog.stages.detect import DETECTION_POINT_FIELDS, pack_point_cloud, unpack_point_cloud
from radlog.stages.ingest_points import PointIngestConfig, is_vod_capture, run_ingest_points


def _load_pointtarget():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_pointtarget", "radar/pointtarget.py")


pt = _load_pointtarget()

CFG = dataclasses.replace(awr1843_default_config(), num_adc_samples=128, num_loops=32)
T0_NS = 1_700_000_000_000_000_000
PERIOD_NS = round(CFG.frame_period_s * 1e9)
N_FRAMES = 3
#: (position m, velocity m/s) of the scatterers; the second is 1.5 m up.
TARGETS = (
    pt.PointTarget((-2.0, 5.0, 0.0), (0.0, 1.0, 0.0), 3000.0),
    pt.PointTarget((1.5, 8.0, 1.5), (0.0, 0.0, 0.0), 3000.0),
)
VOD = Path(__file__).parents[2] / ".." / "shared" / "data" / "vod-example"


@pytest.fixture(autouse=True)
def _quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RADLOG_QUIET", "1")


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    return result.exit_code, result.stderr


def _read(path: Path) -> dict[str, list[object]]:
    by_topic: dict[str, list[object]] = {}
    with open_log(path) as reader:
        for m in reader.messages():
            by_topic.setdefault(m.topic, []).append(m.decode())
    return by_topic


def _jpeg(i: int) -> bytes:
    img = np.zeros((96, 128, 3), dtype=np.uint8)
    img[20 + i : 60 + i, 30:70] = (40, 200, 40)
    img[20 + i : 60 + i : 5, 30:70] = (10, 60, 10)
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    return buf.tobytes()


def _write_log(path: Path, *, radar: bool = True, camera: bool = True) -> None:
    with open_output(path, stage="test-fixture", config=None, inputs=[]) as w:
        if radar:
            w.write(Topic.RADAR_CONFIG, config_to_proto(CFG, T0_NS, "test", "test"), T0_NS)
        for i in range(N_FRAMES):
            t_ns = T0_NS + i * PERIOD_NS
            if radar:
                iq = pt.synthesize(CFG, list(TARGETS), noise_std=10.0, seed=i)
                frame = np.stack([iq.real, iq.imag], axis=-1).round().astype(np.int16)
                w.write(Topic.RADAR_ADC, encode_adc_frame(frame, t_ns, i), t_ns)
            if camera:
                img = CompressedImage(timestamp=ns_to_timestamp(t_ns), frame_id="camera", data=_jpeg(i), format="jpeg")
                w.write(Topic.CAMERA_IMAGE, img, t_ns)


@pytest.fixture(scope="module")
def rad_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A log of N_FRAMES radar frames (through ``radlog rad``) and images."""
    d = tmp_path_factory.mktemp("detect")
    raw = d / "raw.mcap"
    _write_log(raw)
    out = d / "rad.mcap"
    result = CliRunner().invoke(app, ["rad", str(raw), "-o", str(out), "-q"])
    assert result.exit_code == 0, result.stderr
    return out


def _csv(path: Path, times: list[int]) -> Path:
    n = len(times)
    pl.DataFrame(
        {
            "timestamp_ns": times,
            "x_min": [30.0] * n,
            "y_min": [20.0] * n,
            "x_max": [69.0] * n,
            "y_max": [59.0] * n,
            "class": ["car"] * n,
            "score": [0.8] * n,
        }
    ).write_csv(path)
    return path


def test_cube_log_gets_radar_and_camera_detections(rad_log: Path, tmp_path: Path) -> None:
    csv = _csv(tmp_path / "boxes.csv", [T0_NS + i * PERIOD_NS for i in range(N_FRAMES)] + [T0_NS])
    out = tmp_path / "det.mcap"
    code, err = _run("detect", str(rad_log), "-o", str(out), "--camera-detector", f"import:{csv}", "-q")
    assert code == 0, err
    logs = _read(out)
    assert Topic.RADAR_RAD not in logs  # dropped by default
    assert Topic.CAMERA_IMAGE in logs and Topic.RADAR_CONFIG in logs  # passed through
    dets = logs[Topic.RADAR_DETECTIONS]
    assert len(dets) == N_FRAMES and len(logs[Topic.RADAR_POINTS]) == N_FRAMES
    for i, msg in enumerate(dets):
        assert msg.frame_id == "radar" and msg.frame_index == i and msg.detector == "cfar-ca"  # type: ignore[attr-defined]
        xyz = np.array([[d.x, d.y, d.z] for d in msg.detections])  # type: ignore[attr-defined]
        for t in TARGETS:
            p = np.asarray(t.position_m) + np.asarray(t.velocity_mps) * i * CFG.frame_period_s
            assert np.min(np.linalg.norm(xyz[:, :2] - p[:2], axis=1)) < 0.6
        high = int(np.argmin(np.linalg.norm(xyz[:, :2] - np.asarray(TARGETS[1].position_m)[:2], axis=1)))
        assert xyz[high, 2] > 0.8  # the elevated target is up
        d0 = msg.detections[0]  # type: ignore[attr-defined]
        assert len(d0.embedding) == len(CFAR_EMBEDDING_FIELDS) and d0.has_bins and d0.has_elevation
        assert d0.range_m == pytest.approx(np.linalg.norm([d0.x, d0.y, d0.z]))
        assert len(msg.detections) <= len(TARGETS) + 3  # type: ignore[attr-defined]
    cloud = logs[Topic.RADAR_POINTS][0]
    assert cloud.frame_id == "radar" and cloud.HasField("pose") and cloud.pose.orientation.w == 1.0  # type: ignore[attr-defined]
    assert cloud.pose.HasField("position") and cloud.pose.HasField("orientation")  # type: ignore[attr-defined]
    assert tuple(f.name for f in cloud.fields) == DETECTION_POINT_FIELDS  # type: ignore[attr-defined]
    cols = unpack_point_cloud(cloud)
    np.testing.assert_allclose(cols["x"], [d.x for d in dets[0].detections], rtol=1e-6)  # type: ignore[attr-defined]

    cams = logs[Topic.CAMERA_DETECTIONS]
    assert len(cams) == N_FRAMES and len(logs[Topic.CAMERA_ANNOTATIONS]) == N_FRAMES
    assert [len(c.detections) for c in cams] == [2, 1, 1]  # type: ignore[attr-defined]
    first = cams[0].detections[0]  # type: ignore[attr-defined]
    assert first.class_name == "car" and first.score == pytest.approx(0.8)
    assert len(first.embedding) == EMBEDDING_DIM and cams[0].embedding_name == IMAGE_EMBEDDING_NAME  # type: ignore[attr-defined]
    assert cams[0].image_width == 128 and cams[0].detector == "import:boxes.csv"  # type: ignore[attr-defined]
    ann = logs[Topic.CAMERA_ANNOTATIONS][0]
    assert len(ann.points) == 2 and len(ann.points[0].points) == 4 and ann.texts[0].text == "car 0.80"  # type: ignore[attr-defined]


def test_keep_rad_and_os_cfar(rad_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "det.mcap"
    code, err = _run(
        "detect", str(rad_log), "-o", str(out), "--keep", Topic.RADAR_RAD, "--cfar-method", "os",
        "--camera-detector", "none", "-q",
    )  # fmt: skip
    assert code == 0, err
    logs = _read(out)
    assert len(logs[Topic.RADAR_RAD]) == N_FRAMES
    assert logs[Topic.RADAR_DETECTIONS][0].detector == "cfar-os"  # type: ignore[attr-defined]
    assert Topic.CAMERA_DETECTIONS not in logs  # no camera detector chosen
    # rerunning detect on its own output replaces its channels instead of doubling them
    again = tmp_path / "again.mcap"
    code, err = _run("detect", str(out), "-o", str(again), "-q")
    assert code == 0, err
    logs2 = _read(again)
    assert len(logs2[Topic.RADAR_DETECTIONS]) == N_FRAMES and len(logs2[Topic.RADAR_POINTS]) == N_FRAMES
    assert logs2[Topic.RADAR_DETECTIONS][0].detector == "cfar-ca"  # type: ignore[attr-defined]


def test_log_without_camera_gets_radar_detections_and_the_reverse(rad_log: Path, tmp_path: Path) -> None:
    rad = tmp_path / "rad.mcap"
    with open_log(rad_log) as reader, open_output(rad, stage="test-fixture", config=None, inputs=[]) as w:
        for m in reader.messages():
            if m.topic != Topic.CAMERA_IMAGE:
                w.copy(m)
    out = tmp_path / "det.mcap"
    assert _run("detect", str(rad), "-o", str(out), "-q")[0] == 0
    logs = _read(out)
    assert len(logs[Topic.RADAR_DETECTIONS]) == N_FRAMES and Topic.CAMERA_DETECTIONS not in logs

    camera_only = tmp_path / "camera.mcap"
    _write_log(camera_only, radar=False)
    csv = _csv(tmp_path / "b.csv", [T0_NS + PERIOD_NS])
    out2 = tmp_path / "det2.mcap"
    code, err = _run("detect", str(camera_only), "-o", str(out2), "--camera-detector", f"import:{csv}", "-q")
    assert code == 0, err
    logs = _read(out2)
    assert Topic.RADAR_DETECTIONS not in logs
    assert [len(c.detections) for c in logs[Topic.CAMERA_DETECTIONS]] == [0, 1, 0]  # type: ignore[attr-defined]


def test_bad_import_files_exit_2_and_leave_no_output(tmp_path: Path) -> None:
    log = tmp_path / "camera.mcap"
    _write_log(log, radar=False)
    bad = tmp_path / "bad.csv"
    bad.write_text("timestamp_ns,x_min,y_min\n1,2,3\n")
    out = tmp_path / "out.mcap"
    code, err = _run("detect", str(log), "-o", str(out), "--camera-detector", f"import:{bad}")
    assert code == 2 and "missing column(s) x_max, y_max, class" in err and "bad.csv" in err
    assert not out.exists()
    stray = _csv(tmp_path / "stray.csv", [T0_NS, T0_NS + 12_345_678])
    code, err = _run("detect", str(log), "-o", str(out), "--camera-detector", f"import:{stray}")
    assert code == 2 and "match no image" in err and "stray.csv" in err
    assert not out.exists() and not list(tmp_path.glob("out.mcap*"))
    code, err = _run("detect", str(log), "-o", str(out), "--camera-detector", "yolo")
    assert code == 2 and "unknown camera detector" in err
    code, err = _run("detect", str(log), "-o", str(out), "--radar-detector", "magic")
    assert code == 2 and "unknown radar detector" in err


def test_point_cloud_log_is_clustered(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    blob_a = rng.normal([2.0, 10.0, 0.5], 0.2, size=(8, 3))
    blob_b = rng.normal([-5.0, 20.0, 1.0], 0.2, size=(5, 3))
    xyz = np.vstack([blob_a, blob_b])
    v = np.concatenate([np.full(8, 3.0), np.full(5, -1.0)])
    log = tmp_path / "points.mcap"
    with open_output(log, stage="test-fixture", config=None, inputs=[]) as w:
        cloud = pack_point_cloud(
            {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "velocity": v, "rcs": np.full(13, 3.0)}, T0_NS
        )
        w.write(Topic.RADAR_POINTS, cloud, T0_NS)
    out = tmp_path / "det.mcap"
    code, err = _run("detect", str(log), "-o", str(out), "-q")
    assert code == 0, err
    logs = _read(out)
    (det,) = logs[Topic.RADAR_DETECTIONS]
    assert det.detector == "cluster-dbscan" and len(det.detections) == 2  # type: ignore[attr-defined]
    a = det.detections[0]  # type: ignore[attr-defined]
    np.testing.assert_allclose([a.x, a.y, a.z], blob_a.mean(axis=0), rtol=1e-6)
    assert a.radial_velocity_mps == pytest.approx(3.0) and a.num_cells == 8 and a.has_elevation
    assert len(a.embedding) == len(POINT_EMBEDDING_FIELDS) and not a.has_bins
    (raw,) = logs[Topic.RADAR_POINTS]  # the raw cloud stays, once
    assert unpack_point_cloud(raw)["x"].shape == (13,)


@pytest.mark.skipif(not (VOD / "radar").is_dir(), reason="View-of-Delft example frames not present")
def test_vod_capture_ingest_and_detect(tmp_path: Path) -> None:
    assert is_vod_capture(VOD) and not is_vod_capture(tmp_path)
    log = tmp_path / "vod.mcap"
    summary = run_ingest_points(PointIngestConfig(str(VOD), start_time_ns=T0_NS), str(log), quiet=True)
    assert summary.radar_frames == 3 and summary.camera_frames == 3
    logs = _read(log)
    cal = logs[Topic.CAMERA_CALIBRATION][0]
    assert (cal.width, cal.height) == (1936, 1216) and cal.K[0] == pytest.approx(1495.468642)  # type: ignore[attr-defined]
    (tf,) = logs[Topic.TF_STATIC]
    assert tf.parent_frame_id == "camera" and tf.child_frame_id == "radar"  # type: ignore[attr-defined]
    assert [m.timestamp.ToNanoseconds() for m in logs[Topic.RADAR_POINTS]] == [  # type: ignore[attr-defined]
        T0_NS + k * 100_000_000 for k in (549, 1047, 1201)
    ]
    # labelled boxes of the first frame, imported, land on the first image
    rows = [line.split() for line in (VOD / "label_2d" / "00549.txt").read_text().splitlines()]
    pl.DataFrame(
        {
            "timestamp_ns": [T0_NS + 549 * 100_000_000] * len(rows),
            "x_min": [float(r[4]) for r in rows],
            "y_min": [float(r[5]) for r in rows],
            "x_max": [float(r[6]) for r in rows],
            "y_max": [float(r[7]) for r in rows],
            "class": [r[0] for r in rows],
        }
    ).write_parquet(tmp_path / "labels.parquet")
    out = tmp_path / "det.mcap"
    code, err = _run("detect", str(log), "-o", str(out), "--camera-detector", f"import:{tmp_path / 'labels.parquet'}")
    assert code == 0, err
    logs = _read(out)
    assert len(logs[Topic.RADAR_DETECTIONS]) == 3
    assert all(len(d.detections) >= 10 for d in logs[Topic.RADAR_DETECTIONS])  # type: ignore[attr-defined]
    assert [len(c.detections) for c in logs[Topic.CAMERA_DETECTIONS]] == [len(rows), 0, 0]  # type: ignore[attr-defined]
    assert len(logs[Topic.RADAR_POINTS]) == 3
