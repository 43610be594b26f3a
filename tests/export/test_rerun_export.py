"""radlog export rerun: the .rrd of a synthetic log passes `rerun rrd verify` and holds the expected entities."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _testload import load_helper

from radlog.export.views import (
    R_AXES_CAMERA_RADAR,
    TrajectoryAccumulator,
    mount_angles_deg,
    pixel_errors_px,
    point_cloud_fields,
    project_radar_px,
    raw_image_array,
    score_colors,
)
from radlog.geometry.se3 import rotvec_to_matrix
from radlog.vision.intrinsics import CameraIntrinsics


def _synth_log() -> Any:
    return load_helper("radlog_tests_synth_log", "export/synth_log.py")


sl = _synth_log()


def _env(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["RADLOG_QUIET"] = "1"
    home = tmp_path / "home"
    home.mkdir(exist_ok=True)
    env["HOME"] = str(home)  # rerun's analytics config lives in a HOME of its own
    return env


def _radlog(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "radlog", *args], capture_output=True, text=True, env=_env(tmp_path), timeout=120
    )


def _rerun(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rerun", *args], capture_output=True, text=True, env=_env(tmp_path), timeout=120
    )


def _verify_and_list(tmp_path: Path, rrd: Path) -> dict[str, set[str]]:
    """`rerun rrd verify` must pass; returns entity path -> archetype columns from `rerun rrd print`."""
    verify = _rerun(tmp_path, "rrd", "verify", str(rrd))
    assert verify.returncode == 0, verify.stderr[-2000:]
    printed = _rerun(tmp_path, "rrd", "print", str(rrd))
    assert printed.returncode == 0, printed.stderr[-2000:]
    entities: dict[str, set[str]] = {}
    for line in printed.stdout.splitlines():
        if not line.startswith("Chunk(") or " - /" not in line or "data columns: [" not in line:
            continue
        path = line.split(" - /", 1)[1].split(" - data columns", 1)[0]
        cols = line.split("data columns: [", 1)[1].rstrip("]").split()
        entities.setdefault("/" + path, set()).update(c.split(":")[0] for c in cols)
    return entities


def _export(log: Path, out: Path) -> list[str]:
    """Export in this process; returns the warnings."""
    from radlog.export.rerun_export import RerunExportConfig, export_rerun

    warnings: list[str] = []
    export_rerun(RerunExportConfig(), str(log), str(out), quiet=True, warn=warnings.append)
    return warnings


@pytest.fixture(scope="module")
def full_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("export") / "full.mcap"
    sl.write_log(path, nominal_offset_deg=2.0)
    return path


def test_full_log_exports_every_view_and_passes_rrd_verify(tmp_path: Path, full_log: Path) -> None:
    out = tmp_path / "x.rrd"
    res = _radlog(tmp_path, "export", "rerun", str(full_log), "-o", str(out))
    assert res.returncode == 0, res.stderr
    assert "warning" not in res.stderr
    assert f"rerun {out}" in res.stderr
    ent = _verify_and_list(tmp_path, out)
    assert "EncodedImage" in ent["/world/camera/image"]
    assert "Pinhole" in ent["/world/camera/image"]
    assert "Transform3D" in ent["/world/camera"]
    assert "ViewCoordinates" in ent["/world"]
    assert "Points3D" in ent["/world/radar/detections"]
    assert "Points2D" in ent["/world/camera/image/radar_estimated"]
    assert "Points2D" in ent["/world/camera/image/radar_nominal"]
    assert "LineStrips2D" in ent["/world/camera/image/pairs"]
    assert "Boxes2D" in ent["/world/camera/image/detections"]
    assert "Image" in ent["/radar/range_azimuth"]
    assert "LineStrips2D" in ent["/world/camera/image/trajectory_image"]
    assert "LineStrips2D" in ent["/world/camera/image/trajectory_radar"]
    for name in ("rotation_x_deg", "translation_z_cm"):
        assert "Scalars" in ent[f"/plots/extrinsic/{name}"]
        assert "Scalars" in ent[f"/plots/extrinsic_nominal/{name}"]
    assert "Scalars" in ent["/plots/residuals/mare_px_inliers"]
    assert "Scalars" in ent["/plots/residuals/pairs_frame_mean_px"]
    assert "Scalars" in ent["/plots/nominal_difference/rotation_deg"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".x.rrd")]  # no temp file left


def test_report_counts_and_projection_through_the_true_pose(tmp_path: Path, full_log: Path) -> None:
    from radlog.export.rerun_export import RerunExportConfig, export_rerun

    warnings: list[str] = []
    report = export_rerun(
        RerunExportConfig(image_every=2), str(full_log), str(tmp_path / "y.rrd"), warn=warnings.append
    )
    assert warnings == []
    assert report.counts["/camera/image"] == 40
    assert report.counts["/calib/pairs"] == 40
    assert report.counts["/calib/result"] == 1
    assert (tmp_path / "y.rrd").stat().st_size > 10_000


def test_log_without_images_still_exports_the_rest(tmp_path: Path) -> None:
    log = tmp_path / "noimg.mcap"
    sl.write_log(log, images=False)
    out = tmp_path / "noimg.rrd"
    _export(log, out)
    ent = _verify_and_list(tmp_path, out)
    assert "EncodedImage" not in ent.get("/world/camera/image", set())
    assert "Pinhole" in ent["/world/camera/image"]
    assert "LineStrips2D" in ent["/world/camera/image/pairs"]
    assert "Points3D" in ent["/world/radar/detections"]


def test_corrupt_channel_is_a_warning_and_the_rest_exports(tmp_path: Path) -> None:
    log = tmp_path / "corrupt.mcap"
    sl.write_log(log, corrupt_topic="/radar/detections")
    out = tmp_path / "corrupt.rrd"
    res = _radlog(tmp_path, "export", "rerun", str(log), "-o", str(out))
    assert res.returncode == 0, res.stderr
    warn = [line for line in res.stderr.splitlines() if line.startswith("radlog: warning:")]
    assert len(warn) == 1 and "/radar/detections" in warn[0], res.stderr
    ent = _verify_and_list(tmp_path, out)
    assert "/world/radar/detections" not in ent
    assert "EncodedImage" in ent["/world/camera/image"]
    assert "LineStrips2D" in ent["/world/camera/image/pairs"]


def test_corrupt_calibration_context_is_a_warning(tmp_path: Path) -> None:
    log = tmp_path / "badcal.mcap"
    sl.write_log(log, corrupt_topic="/camera/calibration")
    out = tmp_path / "badcal.rrd"
    warnings = _export(log, out)
    assert any("/camera/calibration" in w and "cannot be read" in w for w in warnings), warnings
    ent = _verify_and_list(tmp_path, out)
    assert "Points3D" in ent["/world/radar/detections"]
    assert "/world/camera/image/radar_estimated" not in ent  # nothing to project with


def test_not_a_log_exits_2_and_leaves_no_output(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file at all")
    out = tmp_path / "bad.rrd"
    res = _radlog(tmp_path, "export", "rerun", str(bad), "-o", str(out))
    assert res.returncode == 2
    assert res.stderr.startswith("radlog: error:") and "bad.mcap" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "home") == ["bad.mcap"]


# ------------------------------------------------------------------------------------------------------------
# the pure views


def test_mount_angles_are_zero_for_the_aligned_mount_and_recover_a_yaw() -> None:
    assert np.allclose(mount_angles_deg(R_AXES_CAMERA_RADAR), 0.0, atol=1e-12)
    r = rotvec_to_matrix([0.0, math.radians(2.5), 0.0]) @ R_AXES_CAMERA_RADAR
    assert np.allclose(mount_angles_deg(r), [0.0, 2.5, 0.0], atol=1e-9)


def test_projection_masks_points_behind_and_outside() -> None:
    intr = CameraIntrinsics.pinhole(640, 480, 500.0, 500.0, 319.5, 239.5)
    pts = np.array([[0.0, 10.0, 0.0], [0.0, -10.0, 0.0], [100.0, 1.0, 0.0], [1.0, 10.0, np.nan]])
    uv, ok = project_radar_px(pts, R_AXES_CAMERA_RADAR, np.zeros(3), intr)
    assert ok.tolist() == [True, False, False, True]
    assert np.allclose(uv[0], [319.5, 239.5])
    assert np.allclose(uv[3], [319.5 + 50.0, 239.5])
    assert np.allclose(pixel_errors_px(uv[[0]], [[322.5, 243.5]]), [5.0])


def test_point_cloud_fields_and_raw_images() -> None:
    rec = np.zeros(3, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("i", "<u2")])
    rec["x"], rec["y"], rec["z"] = [1, 2, 3], [4, 5, 6], [7, 8, 9]
    cols = point_cloud_fields(rec.tobytes(), 14, [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)], ("x", "y", "z"))
    assert cols["y"].tolist() == [4.0, 5.0, 6.0]
    with pytest.raises(ValueError, match="whole number"):
        point_cloud_fields(rec.tobytes()[:-1], 14, [("x", 0, 7)], ("x",))
    with pytest.raises(ValueError, match="no field 'z'"):
        point_cloud_fields(rec.tobytes(), 14, [("x", 0, 7)], ("z",))
    img = np.arange(12, dtype=np.uint8).reshape(3, 4)
    padded = np.zeros((3, 6), np.uint8)
    padded[:, :4] = img
    assert np.array_equal(raw_image_array("mono8", 4, 3, 6, padded.tobytes()), img)
    bgr = np.zeros((2, 2, 3), np.uint8)
    bgr[..., 0] = 255
    assert raw_image_array("bgr8", 2, 2, 6, bgr.tobytes())[0, 0].tolist() == [0, 0, 255]
    with pytest.raises(ValueError, match="unsupported"):
        raw_image_array("yuv422", 2, 2, 4, b"\0" * 8)
    with pytest.raises(ValueError, match="do not hold"):
        raw_image_array("mono8", 4, 3, 4, b"\0" * 5)


def test_trajectories_and_colours() -> None:
    acc = TrajectoryAccumulator(max_points_per_track=3)
    for k in range(5):
        acc.add([1, 2] if k == 0 else [1], [[k, k], [9, 9]] if k == 0 else [[k, k]])
    acc.add([3], [[np.nan, 1.0]])
    strips, singles = acc.strips()
    assert len(strips) == 1 and strips[0].tolist() == [[2, 2], [3, 3], [4, 4]]
    assert singles.tolist() == [[9.0, 9.0]]
    c = score_colors([0.0, 20.0, 40.0], 10.0, 30.0)
    assert c[0].tolist() == [0, 0, 255] and c[1].tolist() == [0, 255, 0] and c[2].tolist() == [255, 0, 0]


class _StalledRecording:
    """Stands in for a rerun recording whose file writer stopped mid-flush (rerun 0.41 does so only by chance:
    the flush then never completes and a disconnect blocks for good)."""

    def __init__(self) -> None:
        self.flushes = 0
        self.disconnected = False

    def flush(self, *, timeout_sec: float) -> None:
        self.flushes += 1
        raise RuntimeError("Flush timed out - not all log messages were sent")

    def disconnect(self) -> None:
        self.disconnected = True


def test_a_stalled_file_writer_is_given_up_without_a_disconnect(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from radlog.export import rerun_export as rx

    monkeypatch.setattr(rx, "FLUSH_POLL_S", 0.01)
    monkeypatch.setattr(rx, "FLUSH_STALL_S", 0.2)
    monkeypatch.setattr(rx.time, "monotonic", _clock(step_s=0.05))
    tmp = tmp_path / "x.rrd"
    tmp.write_bytes(b"RRF2")
    rec = _StalledRecording()
    with pytest.raises(rx._SinkStoppedError, match="stalled") as caught:
        rx._close_file_sink(rec, tmp)
    assert rec.flushes >= 4 and not rec.disconnected
    assert caught.value.reason == "rerun's file writer stalled for 0 s"  # the disk itself takes writes


def _clock(step_s: float) -> Any:
    t = [0.0]

    def monotonic() -> float:
        t[0] += step_s
        return t[0]

    return monotonic


def test_the_reason_of_a_failed_write_is_the_operating_systems(tmp_path: Path) -> None:
    from radlog.export.rerun_export import _write_failure

    full = Path("/dev/full")  # every write fails with ENOSPC
    if not full.exists():
        pytest.skip("no /dev/full here")
    assert _write_failure(full, "File-writer thread shut down prematurely") == "No space left on device"
    writable = tmp_path / "x.rrd"
    assert _write_failure(writable, "rerun's words") == "rerun's words"  # nothing wrong with the disk
