"""radlog audit: a folder mixing good, truncated and unrelated files completes with an error row per bad file."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pytest
from _testload import load_helper

from radlog.audit.core import AuditConfig, AuditRow, audit_log, drift_verdict, extrinsic_difference
from radlog.audit.engine import AuditRun, audit_table, expand_inputs, format_summary, run_audit, write_table
from radlog.errors import ConfigError, InputError


def _synth_log() -> Any:
    return load_helper("radlog_tests_synth_log", "export/synth_log.py")


sl = _synth_log()


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("fleet")
    sl.write_log(d / "a_good.mcap", images=False, nominal_offset_deg=0.0)
    sl.write_log(d / "b_drifted.mcap", images=False, nominal_offset_deg=4.0)
    sl.write_log(d / "c_pairs_only.mcap", images=False, result=False, duration_s=20.0, nominal_offset_deg=0.0)
    sl.write_log(d / "d_no_nominal.mcap", images=False, nominal_offset_deg=None)
    sl.write_log(d / "e_no_calib.mcap", images=False, pairs=False, result=False)
    good = (d / "a_good.mcap").read_bytes()
    (d / "f_truncated.mcap").write_bytes(good[: len(good) // 2])
    (d / "g_notes.txt").write_text("not a log\n")
    (d / "sub").mkdir()
    (d / "sub" / "h_random.mcap").write_bytes(os.urandom(3000))
    (d / ".hidden.mcap").write_bytes(b"skipped")
    return d


EXPECTED = {
    "a_good.mcap": "ok",
    "b_drifted.mcap": "drift",
    "c_pairs_only.mcap": "ok",
    "d_no_nominal.mcap": "no-nominal",
    "e_no_calib.mcap": "failed",
    "f_truncated.mcap": "failed",
    "g_notes.txt": "failed",
    "h_random.mcap": "failed",
}


def _check_rows(df: pl.DataFrame) -> None:
    got = {Path(p).name: v for p, v in zip(df["log"], df["verdict"], strict=True)}
    assert got == EXPECTED
    bad = df.filter(pl.col("verdict") == "failed")
    assert bad["error"].null_count() == 0
    for log, err in zip(bad["log"], bad["error"], strict=True):
        assert Path(log).name in err
    ok = df.filter(pl.col("verdict") != "failed")
    assert ok["error"].null_count() == ok.height


def test_folder_of_good_truncated_and_unrelated_files(fleet: Path) -> None:
    paths = expand_inputs([str(fleet)])
    assert [Path(p).name for p in paths] == sorted(EXPECTED)
    run = run_audit(paths, AuditConfig(), workers=1, quiet=True)
    df = audit_table(run.rows)
    _check_rows(df)
    by = {Path(p).name: r for p, r in zip(df["log"], df.iter_rows(named=True), strict=True)}
    assert by["a_good.mcap"]["source"] == "result"
    assert by["a_good.mcap"]["rotation_diff_deg"] < 1e-6 and by["a_good.mcap"]["translation_diff_cm"] < 1e-6
    assert by["a_good.mcap"]["inlier_fraction"] == pytest.approx(0.9, abs=0.01)
    assert by["b_drifted.mcap"]["rotation_diff_deg"] == pytest.approx(4.0, abs=1e-6)
    assert by["c_pairs_only.mcap"]["source"] == "solved-pairs"
    assert by["c_pairs_only.mcap"]["rotation_diff_deg"] < 1.0
    assert by["c_pairs_only.mcap"]["num_pairs"] > 100
    assert "truncated" in by["f_truncated.mcap"]["error"]
    assert "/calib/result" in by["e_no_calib.mcap"]["error"]
    assert by["a_good.mcap"]["log_duration_s"] == pytest.approx(3.9, abs=0.01)
    summary = format_summary(run)
    assert summary.startswith("audit: 8 log(s)") and "2 ok" in summary and "4 failed" in summary


def test_cli_with_two_workers_writes_the_table(fleet: Path, tmp_path: Path) -> None:
    table = tmp_path / "audit.parquet"
    env = dict(os.environ, RADLOG_QUIET="1")
    res = subprocess.run(
        [sys.executable, "-m", "radlog", "audit", str(fleet), "--table", str(table), "--workers", "2"],
        capture_output=True,
        text=True,
        env=env,
        timeout=180,
    )
    assert res.returncode == 0, res.stderr
    assert "2 worker(s)" in res.stderr and "1 drift" in res.stderr
    df = pl.read_parquet(table)
    _check_rows(df)
    assert df["worker"].n_unique() >= 1 and (df["elapsed_s"] >= 0).all()


def test_ray_engine(fleet: Path) -> None:
    """The Ray engine gives the local engine's rows, and a Ray it started leaves the host's signal handlers as it
    found them (ray.init installs a SIGTERM handler of its own)."""
    import signal

    pytest.importorskip("ray")
    before = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]
    paths = [str(fleet / n) for n in ("a_good.mcap", "b_drifted.mcap", "f_truncated.mcap")]
    run = run_audit(paths, AuditConfig(), engine="ray", workers=1, quiet=True)
    assert run.engine == "ray"
    assert [r.verdict for r in run.rows] == ["ok", "drift", "failed"]
    assert [r.log for r in run.rows] == paths
    assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == before


def test_pure_comparison_and_verdicts() -> None:
    from radlog.geometry.se3 import rotvec_to_matrix

    r = rotvec_to_matrix([0.0, np.radians(2.0), 0.0])
    d_rot, d_t = extrinsic_difference(r, [0.0, 0.0, 0.03], np.eye(3), [0.0, 0.0, 0.0])
    assert d_rot == pytest.approx(2.0) and d_t == pytest.approx(3.0)
    cfg = AuditConfig(drift_rotation_deg=1.0, drift_translation_cm=5.0)
    assert drift_verdict(0.5, 1.0, None, cfg) == "ok"
    assert drift_verdict(1.5, 1.0, None, cfg) == "drift"
    assert drift_verdict(0.5, 6.0, False, cfg) == "drift"
    assert drift_verdict(0.1, 0.1, True, cfg) == "drift"
    assert drift_verdict(None, None, None, cfg) == "no-nominal"


def test_missing_path_is_an_error_row_and_bad_options_are_input_errors(tmp_path: Path) -> None:
    row = audit_log(str(tmp_path / "nope.mcap"))
    assert row.verdict == "failed" and "no such file" in (row.error or "")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="no logs"):
        expand_inputs([str(empty)])
    with pytest.raises(InputError, match="engine"):
        run_audit(["x"], AuditConfig(), engine="spark", quiet=True)
    with pytest.raises(InputError, match="drift-rotation"):
        run_audit(["x"], AuditConfig(drift_rotation_deg=-1.0), quiet=True)


def test_table_schema_is_fixed_and_written_atomically(tmp_path: Path) -> None:
    df = audit_table([AuditRow(log="x", error="x: bad")])
    assert df.schema["rotation_diff_deg"] == pl.Float64 and df.schema["num_points"] == pl.Int64
    assert df.schema["decalibrated"] == pl.Boolean and df.schema["log"] == pl.String
    out = tmp_path / "t.parquet"
    write_table(df, str(out))
    assert pl.read_parquet(out).equals(df)
    assert [p.name for p in tmp_path.iterdir()] == ["t.parquet"]
    assert "x: bad" in format_summary(AuditRun([AuditRow(log="x", error="x: bad")], "local", 1, 0.5))


def test_capture_dir_is_calibrated_and_without_a_camera_detector_fails_with_the_reason(tmp_path: Path) -> None:
    cap = tmp_path / "capture"
    cap.mkdir()
    (cap / "adc_data_Raw_0.bin").write_bytes(b"\0" * 64)
    (cap / "radar.cfg").write_text("% not read: calibrate refuses before reading\n")
    assert expand_inputs([str(tmp_path)]) == [str(cap)]
    row = audit_log(str(cap), AuditConfig(camera_detector="none"))
    assert row.kind == "capture" and row.verdict == "failed"
    assert "camera" in (row.error or "") and str(cap) in (row.error or "")


def test_capture_dir_with_a_frame_stride_is_calibrated_on_every_other_frame(tmp_path: Path) -> None:
    """``AuditConfig.frame_stride`` reaches calibrate: the capture's estimate comes from about half the pairs."""
    from radlog.sim.scenarios import ScenarioConfig
    from radlog.stages.simulate import CameraSimConfig, SimulateConfig, run_simulate

    cap = tmp_path / "capture"
    # 2 s: in 1 s the strided half holds a dozen pairs of each of two objects, too few to rely on a consensus of both
    scenario = ScenarioConfig(scenario="parking-lot", seed=8, duration_s=2.0)
    run_simulate(SimulateConfig(scenario=scenario, camera=CameraSimConfig(width=640, height=360)), cap, quiet=True)
    rows = [audit_log(str(cap), AuditConfig(frame_stride=stride)) for stride in (1, 2)]
    assert [(r.kind, r.source) for r in rows] == [("capture", "calibrate")] * 2, [r.error for r in rows]
    every, strided = (int(r.num_pairs or 0) for r in rows)
    assert 0 < strided < every
    with pytest.raises(ConfigError, match="--frame-stride"):
        AuditConfig(frame_stride=0).validate()


def test_an_online_log_reports_what_its_change_test_could_see(tmp_path: Path) -> None:
    """An online solve's log: the audit row carries the median over its results of the smallest jump the test
    could flag (the same figure as extrinsic.json's), and ``decalibrated`` False for a stable stream."""
    import json
    import math

    from typer.testing import CliRunner

    from radlog.calib.pairs_table import write_pairs
    from radlog.cli import app
    from radlog.geometry.radar_noise import RadarNoiseModel
    from radlog.logio.reader import open_log
    from radlog.logio.topics import Topic
    from radlog.vision.intrinsics import write_ros_camera_info

    sp = load_helper("radlog_tests_synth_pairs", "calib/synth_pairs.py")
    noise = RadarNoiseModel(0.02, math.radians(0.3), math.radians(1.0))
    s = sp.make_stream(13, duration_s=40.0, per_frame=2, noise=noise, pixel_sigma_px=1.0)
    pairs, cam, out, ext_json = tmp_path / "p.parquet", tmp_path / "cam.yaml", tmp_path / "o.mcap", tmp_path / "e.json"
    write_pairs(pairs, s.table)
    write_ros_camera_info(cam, s.intrinsics)
    args = ["solve", "--pairs", str(pairs), "--intrinsics", str(cam), "-o", str(out), "--json", str(ext_json),
            "--online", "--window", "10s", "--step", "5s", "--sampling", "all", "--sigma-range", "0.02",
            "--sigma-azimuth", "0.3", "--sigma-elevation", "1.0", "--pixel-sigma", "1.0"]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    with open_log(str(out)) as reader:
        figures = [m.decode().detectable_rotation_deg for m in reader.messages([Topic.CALIB_RESULT])]
    known = [v for v in figures if not math.isnan(v)]
    assert known and len(known) < len(figures)  # unknown while the test's first window fills
    row = audit_log(str(out))
    assert row.error is None and row.decalibrated is False
    assert row.detectable_rotation_deg == pytest.approx(float(np.median(known)))
    assert json.loads(ext_json.read_text())["online"]["detectable_rotation"]["windows_known"] == len(known)
    assert audit_table([row]).schema["detectable_rotation_deg"] == pl.Float64
    # a batch log has no online results: null
    batch = tmp_path / "b.mcap"
    assert CliRunner().invoke(app, [*args[:5], "-o", str(batch), "--json", str(tmp_path / "b.json")]).exit_code == 0
    assert audit_log(str(batch)).detectable_rotation_deg is None
