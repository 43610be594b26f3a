"""``radlog solve``: table and MCAP paths against a known pose, online decalibration, bad input, degenerate input."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pytest
import yaml
from _testload import load_helper
from typer.testing import CliRunner

from radlog.calib.pairs_table import pairs_to_messages, validate_pairs, write_pairs
from radlog.cli import app
from radlog.geometry.extrinsic_io import Extrinsic, to_frame_transform
from radlog.geometry.metrics import rotation_error_deg, translation_error_m
from radlog.geometry.radar_noise import RadarNoiseModel
from radlog.geometry.se3 import rotvec_to_matrix
from radlog.logio.reader import open_log
from radlog.logio.timeconv import ns_to_timestamp, timestamp_to_ns
from radlog.logio.topics import Topic
from radlog.logio.writer import open_output
from radlog.vision.intrinsics import to_foxglove_calibration, write_ros_camera_info


def _synth():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_synth_pairs", "calib/synth_pairs.py")


sp = _synth()
NOISE = RadarNoiseModel(0.02, math.radians(0.3), math.radians(1.0))
NOISE_ARGS = ["--sigma-range", "0.02", "--sigma-azimuth", "0.3", "--sigma-elevation", "1.0", "--pixel-sigma", "1.0"]


@dataclasses.dataclass(frozen=True)
class _WriterConfig:
    """Config recorded by the test's hand-made logs."""

    purpose: str = "solve test input"
    """Why the log exists."""


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["RADLOG_QUIET"] = "1"
    return env


def _radlog(*args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        [sys.executable, "-m", "radlog", *args], input=stdin, capture_output=True, env=_env(), timeout=120
    )


def _invoke(*args: str) -> Any:
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def stream() -> Any:
    return sp.make_stream(11, duration_s=20.0, per_frame=3, outlier_fraction=0.25, noise=NOISE, pixel_sigma_px=1.0)


@pytest.fixture
def files(tmp_path: Path, stream: Any) -> dict[str, Path]:
    pairs = tmp_path / "pairs.parquet"
    write_pairs(pairs, stream.table)
    cam = tmp_path / "camera.yaml"
    write_ros_camera_info(cam, stream.intrinsics)
    return {"pairs": pairs, "camera": cam, "dir": tmp_path}


def _write_log(path: Path, stream: Any, *, image_size: tuple[int, int] | None = None, nominal: Any = None) -> None:
    import cv2
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    df = validate_pairs(stream.table)
    t0 = int(df["timestamp_ns"].min())
    with open_output(path, stage="test", config=_WriterConfig(), inputs=[]) as w:
        w.write(Topic.CAMERA_CALIBRATION, to_foxglove_calibration(stream.intrinsics, t0), t0)
        if image_size is not None:
            ok, jpg = cv2.imencode(".jpg", np.zeros((image_size[1], image_size[0], 3), np.uint8))
            assert ok
            img = CompressedImage(timestamp=ns_to_timestamp(t0), frame_id="camera", format="jpeg", data=jpg.tobytes())
            w.write(Topic.CAMERA_IMAGE, img, t0)
        if nominal is not None:
            w.write(Topic.TF_STATIC, to_frame_transform(nominal, t0), t0)
        for msg in pairs_to_messages(df):
            w.write(Topic.CALIB_PAIRS, msg, timestamp_to_ns(msg.timestamp))


def _topics(path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with open_log(str(path)) as reader:
        for m in reader.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts


def test_table_path_recovers_the_known_pose(files: dict[str, Path], stream: Any) -> None:
    out_json, ros, out_mcap = files["dir"] / "extrinsic.json", files["dir"] / "tf.launch.yaml", files["dir"] / "o.mcap"
    proc = _radlog(
        "solve", "--pairs", str(files["pairs"]), "--intrinsics", str(files["camera"]), "--json", str(out_json),
        "--ros-yaml", str(ros), "-o", str(out_mcap), "--sampling", "all", *NOISE_ARGS,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr.decode()
    ext = json.loads(out_json.read_text())
    for key in ("parent_frame", "child_frame", "rotation_matrix", "translation_m", "quaternion_xyzw", "num_points",
                "num_inliers", "inlier_indices", "mare_px", "rmsre_px", "uncertainty"):  # fmt: skip
        assert key in ext, key
    assert (ext["parent_frame"], ext["child_frame"]) == ("camera", "radar")
    r, t = np.array(ext["rotation_matrix"]), np.array(ext["translation_m"])
    assert rotation_error_deg(r, stream.R_camera_radar) < 0.2
    assert translation_error_m(t, stream.t_camera_radar_m) < 0.03
    inl = np.array(ext["inlier_indices"])
    assert ext["num_points"] == stream.table.height
    outliers_kept = np.count_nonzero(stream.is_outlier[inl])
    assert outliers_kept <= 0.02 * inl.size  # a wrong match rarely survives the gate
    assert inl.size >= 0.9 * np.count_nonzero(~stream.is_outlier)
    # 1σ is honest: the error is within 4σ per axis
    from radlog.geometry.uncertainty import rotation_error_axes_rad

    err_deg = np.degrees(np.abs(rotation_error_axes_rad(r, stream.R_camera_radar)))
    assert np.all(err_deg <= 4 * np.array(ext["uncertainty"]["rotation_sigma_deg"]))
    # the paper's Table I on stderr (RADLOG_QUIET silences progress only; -q the summary too)
    assert "MARE" in proc.stderr.decode() and "RMSRE" in proc.stderr.decode()
    launch = yaml.safe_load(ros.read_text())
    node = launch["launch"][0]["node"]
    assert (node["pkg"], node["exec"]) == ("tf2_ros", "static_transform_publisher")
    args = node["args"].split()
    vals = {args[i].lstrip("-"): args[i + 1] for i in range(0, len(args), 2)}
    assert (vals["frame-id"], vals["child-frame-id"]) == ("camera", "radar")
    np.testing.assert_allclose([float(vals[k]) for k in ("x", "y", "z")], t, atol=1e-8)
    np.testing.assert_allclose([float(vals[k]) for k in ("qx", "qy", "qz", "qw")], ext["quaternion_xyzw"], atol=1e-10)
    counts = _topics(out_mcap)
    assert counts[Topic.CALIB_EXTRINSIC] == 1 and counts[Topic.CALIB_RESULT] == 1
    assert counts[Topic.CAMERA_CALIBRATION] == 1 and counts[Topic.CALIB_PAIRS] == 200
    with open_log(str(out_mcap)) as reader:
        res = next(m.decode() for m in reader.messages([Topic.CALIB_RESULT]))
    assert res.num_inliers == ext["num_inliers"] and list(res.inlier_indices) == ext["inlier_indices"]
    np.testing.assert_allclose(np.array(res.rotation_matrix).reshape(3, 3), r, atol=1e-12)
    assert res.rmsre_px_inliers == pytest.approx(ext["rmsre_px"]["inliers"])


def test_mcap_path_gives_the_table_answer_and_passes_channels_through(files: dict[str, Path], stream: Any) -> None:
    log = files["dir"] / "in.mcap"
    _write_log(log, stream, image_size=(sp.WIDTH, sp.HEIGHT))
    table_json, log_json, out = files["dir"] / "t.json", files["dir"] / "l.json", files["dir"] / "out.mcap"
    res = _invoke("solve", "--pairs", str(files["pairs"]), "--intrinsics", str(files["camera"]), "--json",
                  str(table_json), "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    proc = _radlog("solve", "-", "-o", str(out), "--json", str(log_json), stdin=log.read_bytes())  # a stream
    assert proc.returncode == 0, proc.stderr.decode()
    a, b = json.loads(table_json.read_text()), json.loads(log_json.read_text())
    np.testing.assert_allclose(a["rotation_matrix"], b["rotation_matrix"], atol=1e-9)
    np.testing.assert_allclose(a["translation_m"], b["translation_m"], atol=1e-9)
    assert a["inlier_indices"] == b["inlier_indices"]
    counts = _topics(out)
    assert counts[Topic.CAMERA_IMAGE] == 1 and counts[Topic.CALIB_PAIRS] == 200
    assert counts[Topic.CALIB_EXTRINSIC] == 1 and counts[Topic.CALIB_RESULT] == 1
    with open_log(str(out)) as reader:
        tf = next(m.decode() for m in reader.messages([Topic.CALIB_EXTRINSIC]))
        chain = reader.provenance()
    assert (tf.parent_frame_id, tf.child_frame_id) == ("camera", "radar")
    assert [rec.get("stage") for rec in chain][-2:] == ["test", "solve"]
    # rerunning solve on its own output replaces its channels instead of doubling them
    out2 = files["dir"] / "out2.mcap"
    assert _invoke("solve", str(out), "-o", str(out2), "-q").exit_code == 0
    assert _topics(out2)[Topic.CALIB_RESULT] == 1


def test_sampling_defaults_to_blocks_in_batch_and_to_every_pair_online(tmp_path: Path) -> None:
    from radlog.logio.provenance import parse_chain

    s = sp.make_stream(13, duration_s=20.0, per_frame=3, noise=NOISE, pixel_sigma_px=1.0)
    pairs, cam = tmp_path / "p.parquet", tmp_path / "cam.yaml"
    write_pairs(pairs, s.table)
    write_ros_camera_info(cam, s.intrinsics)
    for extra, expected in (([], "blocks"), (["--online", "--window", "10s", "--step", "5s"], "all")):
        out = tmp_path / f"o_{expected}.mcap"
        res = _invoke("solve", "--pairs", str(pairs), "--intrinsics", str(cam), "-o", str(out), *extra, *NOISE_ARGS)
        assert res.exit_code == 0, res.output
        with open_log(str(out)) as reader:
            chain = parse_chain(reader.provenance())
        assert chain[-1].stage == "solve" and chain[-1].config["solver"]["sampling"] == expected


def test_online_flags_a_planted_jump_and_writes_a_time_series(tmp_path: Path) -> None:
    s = sp.make_stream(12, duration_s=40.0, per_frame=2, jump_at_s=22.0, jump_deg=1.0, noise=NOISE, pixel_sigma_px=1.0)
    pairs, cam = tmp_path / "p.parquet", tmp_path / "cam.yaml"
    write_pairs(pairs, s.table)
    write_ros_camera_info(cam, s.intrinsics)
    out, ext_json = tmp_path / "o.mcap", tmp_path / "e.json"
    res = _invoke("solve", "--pairs", str(pairs), "--intrinsics", str(cam), "-o", str(out), "--json", str(ext_json),
                  "--online", "--window", "10s", "--step", "5s", "--sampling", "all", *NOISE_ARGS)  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "DECALIBRATION" in res.output
    ext = json.loads(ext_json.read_text())
    assert ext["online"]["decalibrated"] is True
    change = ext["online"]["changes"][0]
    assert 0 <= change["detected_at_ns"] - s.jump_time_ns <= 10e9
    assert abs(change["change_time_ns"] - s.jump_time_ns) <= 5e9
    # extrinsic.json holds the estimate after the alarm: the new mount
    assert rotation_error_deg(np.array(ext["rotation_matrix"]), s.R_after_jump) < 0.3
    with open_log(str(out)) as reader:
        results = [m.decode() for m in reader.messages([Topic.CALIB_RESULT])]
    assert len(results) == ext["online"]["windows"] >= 6
    assert [r.decalibrated for r in results].index(True) >= 3
    assert all(results[i].timestamp.seconds <= results[i + 1].timestamp.seconds for i in range(len(results) - 1))


def test_online_stable_stream_raises_no_alarm(tmp_path: Path) -> None:
    s = sp.make_stream(13, duration_s=40.0, per_frame=2, noise=NOISE, pixel_sigma_px=1.0)
    pairs, cam = tmp_path / "p.parquet", tmp_path / "cam.yaml"
    write_pairs(pairs, s.table)
    write_ros_camera_info(cam, s.intrinsics)
    ext_json = tmp_path / "e.json"
    res = _invoke("solve", "--pairs", str(pairs), "--intrinsics", str(cam), "--json", str(ext_json), "--online",
                  "--window", "10s", "--step", "5s", "--sampling", "all", *NOISE_ARGS)  # fmt: skip
    assert res.exit_code == 0, res.output
    ext = json.loads(ext_json.read_text())
    assert ext["online"]["decalibrated"] is False
    assert rotation_error_deg(np.array(ext["rotation_matrix"]), s.R_camera_radar) < 0.2
    # what the test could have seen (known once its window of blocks is full)
    seen = ext["online"]["detectable_rotation"]
    assert seen["windows_known"] >= 3 and 0 <= seen["windows_blind"] <= seen["windows_known"]
    assert "the test flags a rotation jump within its horizon from" in res.output


def test_online_detectable_rotation_in_the_result_messages_and_the_blind_clip(tmp_path: Path) -> None:
    """Each /calib/result carries the smallest jump the test could flag there (NaN before its window fills);
    ``--glr-clip`` reaches the test."""
    s = sp.make_stream(13, duration_s=40.0, per_frame=2, noise=NOISE, pixel_sigma_px=1.0)
    pairs, cam = tmp_path / "p.parquet", tmp_path / "cam.yaml"
    write_pairs(pairs, s.table)
    write_ros_camera_info(cam, s.intrinsics)
    figures = {}
    for clip in ("block", "window"):
        out, ext_json = tmp_path / f"{clip}.mcap", tmp_path / f"{clip}.json"
        res = _invoke("solve", "--pairs", str(pairs), "--intrinsics", str(cam), "-o", str(out), "--json",
                      str(ext_json), "--online", "--window", "10s", "--step", "5s", "--sampling", "all",
                      "--glr-clip", clip, *NOISE_ARGS)  # fmt: skip
        assert res.exit_code == 0, res.output
        with open_log(str(out)) as reader:
            values = [m.decode().detectable_rotation_deg for m in reader.messages([Topic.CALIB_RESULT])]
        assert math.isnan(values[0]) and all(v > 0 for v in values if not math.isnan(v))
        figures[clip] = json.loads(ext_json.read_text())["online"]["detectable_rotation"]["median_deg"]
        blind_line = "the test could flag no rotation jump within its horizon, of any size" in res.output
        assert blind_line == (figures[clip] is None)
    # the block clip leaves the test blind to a yaw jump of any size on this stream (its windows' scale exceeds
    # twice the cap); the window clip sees one of a fraction of a degree
    assert figures["block"] is None
    assert figures["window"] is not None and 0.01 < figures["window"] < 1.0
    res = _invoke("solve", "--pairs", str(pairs), "--intrinsics", str(cam), "--json", str(tmp_path / "x.json"),
                  "--online", "--glr-clip", "sometimes")  # fmt: skip
    assert res.exit_code == 2 and "glr_clip" in res.output


def test_online_against_the_logs_nominal_tf_static(files: dict[str, Path], stream: Any) -> None:
    off = Extrinsic(rotvec_to_matrix([0.0, math.radians(1.0), 0.0]) @ stream.R_camera_radar, stream.t_camera_radar_m)
    log = files["dir"] / "in.mcap"
    _write_log(log, stream, nominal=off)
    args = ["--online", "--window", "10s", "--step", "5s", "--reference", "nominal", "--sampling", "all", *NOISE_ARGS]
    res = _invoke("solve", str(log), *args)
    assert res.exit_code == 0, res.output
    assert res.output.count("DECALIBRATION") == 1  # against a wrong nominal: one alarm, at the first block
    _write_log(log, stream)
    res = _invoke("solve", str(log), *args)
    assert res.exit_code == 2 and "nominal" in res.output


def _no_outputs(d: Path) -> None:
    left = sorted(
        p.name for p in d.iterdir() if p.name not in ("pairs.parquet", "camera.yaml", "in.mcap", "bad.parquet")
    )
    assert left == [], left


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.drop("v"), "missing column(s) v"),
        (
            lambda d: d.with_columns(pl.when(pl.int_range(pl.len()) == 3).then(None).otherwise(pl.col("u")).alias("u")),
            "column u has 1 null",
        ),
        (
            lambda d: d.with_columns(
                pl.when(pl.int_range(pl.len()) == 3).then(math.nan).otherwise(pl.col("radar_y")).alias("radar_y")
            ),
            "column radar_y has 1 NaN",
        ),
    ],
)
def test_bad_tables_exit_2_and_write_nothing(files: dict[str, Path], stream: Any, mutate: Any, needle: str) -> None:
    bad = files["dir"] / "bad.parquet"
    mutate(stream.table).write_parquet(bad)
    files["pairs"].unlink()
    res = _invoke("solve", "--pairs", str(bad), "--intrinsics", str(files["camera"]), "-o",
                  str(files["dir"] / "o.mcap"), "--json", str(files["dir"] / "e.json"))  # fmt: skip
    assert res.exit_code == 2, res.output
    assert "radlog: error:" in res.output and needle in res.output and "bad.parquet" in res.output
    _no_outputs(files["dir"])


def test_intrinsics_that_disagree_with_the_images_exit_2(files: dict[str, Path], stream: Any) -> None:
    log = files["dir"] / "in.mcap"
    _write_log(log, stream, image_size=(640, 480))
    res = _invoke("solve", str(log), "-o", str(files["dir"] / "o.mcap"), "--json", str(files["dir"] / "e.json"))
    assert res.exit_code == 2, res.output
    assert "640x480" in res.output and "1280x720" in res.output
    _no_outputs(files["dir"])


@pytest.mark.parametrize(
    "args",
    [
        ["--pairs", "{pairs}"],  # no intrinsics
        ["{pairs}", "--pairs", "{pairs}", "--intrinsics", "{camera}"],  # both
        ["--pairs", "{dir}/missing.parquet", "--intrinsics", "{camera}"],
        ["--pairs", "{pairs}", "--intrinsics", "{dir}/missing.yaml"],
        ["--pairs", "{pairs}", "--intrinsics", "{camera}", "--estimate-time-offset"],  # no motion columns
        ["--pairs", "{pairs}", "--intrinsics", "{camera}", "--loss", "l1"],
        ["--pairs", "{pairs}", "--intrinsics", "{camera}", "--json", "{dir}/no/such/dir/e.json"],
    ],
)
def test_bad_usage_exits_2(files: dict[str, Path], args: list[str]) -> None:
    subst = {k: str(v) for k, v in files.items()}
    res = _invoke("solve", *[a.format(**subst) for a in args])
    assert res.exit_code == 2, res.output
    assert "radlog: error:" in res.output


def test_degenerate_correspondences_exit_1_and_write_nothing(files: dict[str, Path], stream: Any) -> None:
    d = validate_pairs(stream.table)
    one_depth = d.with_columns(radar_y=pl.lit(8.0), radar_x=pl.col("radar_x") * 0.2, radar_z=pl.lit(0.0))
    few = d.head(4)
    for table, needle in ((one_depth, "one depth"), (few, "too few")):
        bad = files["dir"] / "bad.parquet"
        write_pairs(bad, table)
        out, ext = files["dir"] / "o.mcap", files["dir"] / "e.json"
        res = _invoke("solve", "--pairs", str(bad), "--intrinsics", str(files["camera"]), "-o", str(out), "--json",
                      str(ext), "--sampling", "all")  # fmt: skip
        assert res.exit_code == 1, res.output
        assert needle in res.output
        assert not out.exists() and not ext.exists()
    files["pairs"].unlink()
    _no_outputs(files["dir"])


def test_matches_cut_by_the_border_or_a_nearer_box_are_left_out(files: dict[str, Path], stream: Any) -> None:
    """Rows with a ``cut_by`` (matches that are no correspondences) do not reach the solver: a table with such rows
    interleaved — their pixels far off — gives the solve of the table without them, and its inlier indices (rows of
    the whole table) name no cut row; a table of cut rows only exits 1 with the reason."""
    from radlog.stages.solve import SolveStageConfig, solve_table

    d = validate_pairs(stream.table)
    cut = d.with_columns(u=pl.col("u") + 300.0, cut_by=pl.lit("image_border"))
    mixed = pl.concat([d.with_columns(cut_by=pl.lit(None, dtype=pl.String)), cut]).sort(
        "timestamp_ns", maintain_order=True
    )
    is_cut = mixed["cut_by"].is_not_null().to_numpy()
    assert is_cut.sum() == d.height
    config = SolveStageConfig()
    config = dataclasses.replace(config, solver=dataclasses.replace(config.solver, sampling="all", radar_noise=NOISE))
    alone = solve_table(d, stream.intrinsics, config)
    with_cut = solve_table(validate_pairs(mixed), stream.intrinsics, config)
    np.testing.assert_allclose(with_cut.solution.R_camera_radar, alone.solution.R_camera_radar, atol=1e-9)
    np.testing.assert_allclose(with_cut.solution.t_camera_radar_m, alone.solution.t_camera_radar_m, atol=1e-9)
    inl = np.array(with_cut.extrinsic.inlier_indices)
    assert inl.size == len(alone.extrinsic.inlier_indices) and not is_cut[inl].any()
    np.testing.assert_array_equal(np.flatnonzero(~is_cut)[np.array(alone.extrinsic.inlier_indices)], inl)
    only_cut = files["dir"] / "cut.parquet"
    write_pairs(only_cut, cut)
    res = _invoke("solve", "--pairs", str(only_cut), "--intrinsics", str(files["camera"]), "--json",
                  str(files["dir"] / "e.json"))  # fmt: skip
    assert res.exit_code == 1 and "cut_by" in res.output
    assert not (files["dir"] / "e.json").exists()


def test_time_offset_is_estimated_from_image_motion(tmp_path: Path) -> None:
    s = sp.make_stream(14, duration_s=20.0, per_frame=3, outlier_fraction=0.1, noise=NOISE, pixel_sigma_px=1.0)
    rng = np.random.default_rng(5)
    offset_s = 0.040
    rate = rng.normal(0.0, 150.0, (s.table.height, 2))  # px/s
    table = s.table.with_columns(
        u=pl.col("u") + rate[:, 0] * offset_s,
        v=pl.col("v") + rate[:, 1] * offset_s,
        u_rate_px_per_s=pl.Series(rate[:, 0]),
        v_rate_px_per_s=pl.Series(rate[:, 1]),
    )
    pairs, cam, ext_json = tmp_path / "p.parquet", tmp_path / "cam.yaml", tmp_path / "e.json"
    write_pairs(pairs, table)
    write_ros_camera_info(cam, s.intrinsics)
    res = _invoke("solve", "--pairs", str(pairs), "--intrinsics", str(cam), "--json", str(ext_json), "--sampling",
                  "all", "--estimate-time-offset", *NOISE_ARGS)  # fmt: skip
    assert res.exit_code == 0, res.output
    ext = json.loads(ext_json.read_text())
    sigma = ext["uncertainty"]["time_offset_sigma_s"]
    assert abs(ext["time_offset_s"] - offset_s) <= max(4 * sigma, 0.005)
    assert "time offset" in res.output


def test_object_offsets_widen_the_reported_sigma(tmp_path: Path, stream: Any) -> None:
    """Pairs grouped into objects (``camera_object_id``): the 1σ carries the offsets each object's pairs share
    (spreads from the point model by ``class_name``) and keeps the independent-pair 1σ beside it; the estimate is
    the same; ``--no-object-biases`` reports the independent-pair 1σ alone."""
    import polars as pl

    table = stream.table.with_columns(
        (pl.int_range(0, pl.len()) // 20).cast(pl.Int64).alias("camera_object_id"),
        pl.lit("person").alias("class_name"),
    )
    pairs = tmp_path / "objects.parquet"
    write_pairs(pairs, table)
    cam = tmp_path / "camera.yaml"
    write_ros_camera_info(cam, stream.intrinsics)
    common = ["solve", "--pairs", str(pairs), "--intrinsics", str(cam), "--sampling", "all", *NOISE_ARGS]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    proc = _radlog(*common, "--json", str(a))
    assert proc.returncode == 0, proc.stderr.decode()
    assert _radlog(*common, "--json", str(b), "--no-object-biases").returncode == 0
    with_b, without = json.loads(a.read_text()), json.loads(b.read_text())
    np.testing.assert_allclose(with_b["rotation_matrix"], without["rotation_matrix"], atol=1e-12)
    u = with_b["uncertainty"]
    assert u["objects"] == 30  # 600 pairs, 20 to an object
    np.testing.assert_allclose(u["noise_only"]["rotation_sigma_deg"], without["uncertainty"]["rotation_sigma_deg"])
    assert all(w > n for w, n in zip(u["rotation_sigma_deg"], u["noise_only"]["rotation_sigma_deg"], strict=True))
    assert "noise_only" not in without["uncertainty"] and "objects" not in without["uncertainty"]
    assert "objects' pairs share" in proc.stderr.decode()
