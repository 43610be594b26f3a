"""``radlog detect --radar-detector yolo|cfar`` with the learned radar models on a simulated street log."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from radlog.cli import app
from radlog.logio import Topic, open_log, open_output
from radlog.models.radar_dataset import CLASSES, label_boxes
from radlog.models.radar_features import EMBEDDING_NAME, FeatureGeometry
from radlog.radar.adc_message import config_to_proto, encode_adc_frame
from radlog.radar.config import awr1843_default_config

T0_NS = 1_700_000_000_000_000_000
SEED = 11  # an evaluation seed (0-99): never trained on


@pytest.fixture(autouse=True)
def _quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RADLOG_QUIET", "1")


@pytest.fixture(scope="module")
def street_rad(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[np.ndarray]]:
    """A /radar/rad log of two simulated street frames and the labelled car centres of each frame."""
    from radlog.sim.radar_synth import RadarSynthConfig, RadarSynthesizer
    from radlog.sim.scenarios import ScenarioConfig, build_world
    from radlog.stages.simulate import radar_frame_record

    cfg = awr1843_default_config()
    world = build_world(ScenarioConfig(scenario="street", seed=SEED, duration_s=4.0))
    syn = RadarSynthesizer(cfg, world, RadarSynthConfig(), SEED)
    d = tmp_path_factory.mktemp("radar-detect")
    raw, rad = d / "raw.mcap", d / "rad.mcap"
    cars = []
    with open_output(raw, stage="test-fixture", config=None, inputs=[]) as w:
        w.write(Topic.RADAR_CONFIG, config_to_proto(cfg, T0_NS, "test", "test"), T0_NS)
        for k, i in enumerate((60, 66)):
            t = i * cfg.frame_period_s
            t_ns = T0_NS + round(t * 1e9)
            w.write(Topic.RADAR_ADC, encode_adc_frame(syn.frame_iq(t), t_ns, k), t_ns)
            rec = radar_frame_record(world, cfg, i, t, syn.t_ref_s, 0, syn.last_parts)
            _, cls, centres, _ = label_boxes(rec, cfg.max_range_m)
            cars.append(centres[cls == 0])
    result = CliRunner().invoke(app, ["rad", str(raw), "-o", str(rad), "-q"])
    assert result.exit_code == 0, result.stderr
    return rad, cars


def _detections(path: Path) -> list[object]:
    with open_log(path) as reader:
        return [m.decode() for m in reader.messages([Topic.RADAR_DETECTIONS])]


def test_yolo_detections_carry_3dcnn_features_and_find_the_cars(
    street_rad: tuple[Path, list[np.ndarray]], tmp_path: Path
) -> None:
    rad, cars = street_rad
    out = tmp_path / "yolo.mcap"
    result = CliRunner().invoke(app, ["detect", str(rad), "-o", str(out), "--radar-detector", "yolo", "-q"])
    assert result.exit_code == 0, result.stderr
    dets = _detections(out)
    assert len(dets) == 2
    near = total = 0
    for msg, truth in zip(dets, cars, strict=True):
        assert msg.detector == "yolo-rad-v1" and msg.embedding_name == EMBEDDING_NAME  # type: ignore[attr-defined]
        assert msg.range_bins == 256  # type: ignore[attr-defined]  # the cube's (256 ADC samples, complex)
        assert all(d.range_bin_max < msg.range_bins for d in msg.detections)  # type: ignore[attr-defined]
        xyz = np.array([[d.x, d.y, d.z] for d in msg.detections]).reshape(-1, 3)  # type: ignore[attr-defined]
        for d in msg.detections:  # type: ignore[attr-defined]
            assert len(d.embedding) == FeatureGeometry().embedding_dim and d.class_name in CLASSES
            assert d.range_m == pytest.approx(np.linalg.norm([d.x, d.y, d.z]), rel=1e-5) and d.has_bins
        for c in truth:
            total += 1
            near += int(len(xyz) > 0 and np.min(np.linalg.norm(xyz[:, :2] - c[:2], axis=1)) < 1.5)
    assert total >= 1 and near / total >= 0.5, f"{near} of {total} cars found"


def test_cfar_detections_get_the_3dcnn_embedding_too(street_rad: tuple[Path, list[np.ndarray]], tmp_path: Path) -> None:
    rad, _ = street_rad
    out = tmp_path / "cfar.mcap"
    result = CliRunner().invoke(app, ["detect", str(rad), "-o", str(out), "--radar-detector", "cfar", "-q"])
    assert result.exit_code == 0, result.stderr
    msg = _detections(out)[0]
    assert msg.detector == "cfar-ca" and msg.embedding_name == EMBEDDING_NAME  # type: ignore[attr-defined]
    assert all(len(d.embedding) == FeatureGeometry().embedding_dim for d in msg.detections)  # type: ignore[attr-defined]
    out2 = tmp_path / "cfar-own.mcap"
    args = ["detect", str(rad), "-o", str(out2), "--radar-detector", "cfar", "--radar-features", "none", "-q"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.stderr
    assert _detections(out2)[0].embedding_name == "cfar-stats-v1"  # type: ignore[attr-defined]


def test_auto_runs_yolo_on_the_trained_cube_shape(street_rad: tuple[Path, list[np.ndarray]], tmp_path: Path) -> None:
    """The default detector (auto) is yolo on cubes of its weights' shape (other shapes: tests/stages/test_detect)."""
    rad, _ = street_rad
    out = tmp_path / "auto.mcap"
    result = CliRunner().invoke(app, ["detect", str(rad), "-o", str(out), "-q"])
    assert result.exit_code == 0, result.stderr
    assert {m.detector for m in _detections(out)} == {"yolo-rad-v1"}  # type: ignore[attr-defined]


def test_bad_weights_exit_2(street_rad: tuple[Path, list[np.ndarray]], tmp_path: Path) -> None:
    rad, _ = street_rad
    missing = tmp_path / "nope.pt"
    for args in (
        ["--radar-detector", "yolo", "--radar-weights", str(missing)],
        ["--radar-features", str(missing)],
        [
            "--radar-detector",
            "yolo",
            "--radar-weights",
            str(Path(__file__).parents[2] / "radlog/models/weights/radar_features.pt"),
        ],
    ):
        result = CliRunner().invoke(app, ["detect", str(rad), "-o", str(tmp_path / "x.mcap"), *args, "-q"])
        assert result.exit_code == 2, (args, result.stderr)
        assert "radlog: error:" in result.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_stage_embeddings_are_those_of_the_boxes_by_definition(
    street_rad: tuple[Path, list[np.ndarray]], tmp_path: Path
) -> None:
    """The stage shares one Doppler pooling of the cube between the detector and the crops: the same values.

    And the batched crops are the box-by-box definition (torch's own trilinear resampling) to float rounding.
    """
    import torch

    from radlog.models.radar_features import (
        RadarFeatureExtractor,
        _crop_box_reference,
        crop_box,
        default_features_path,
    )
    from radlog.radar.cfar import cube_power
    from radlog.stages.detect import DetectStageConfig, run_detect
    from radlog.stages.rad import decode_cube

    rad, _ = street_rad
    out = tmp_path / "yolo.mcap"
    stage = run_detect(DetectStageConfig(radar_detector="yolo", camera_detector="none"), str(rad), str(out), quiet=True)
    assert stage.radar_frames == 2 and torch.get_num_threads() == 1  # DetectStageConfig.threads
    feats = RadarFeatureExtractor.load(default_features_path())
    with open_log(rad) as reader:
        cubes = [m.decode() for m in reader.messages([Topic.RADAR_RAD])]
    for cube_msg, det in zip(cubes, _detections(out), strict=True):
        cube, _ = decode_cube(cube_msg)
        power = cube_power(cube, "magnitude_float16")
        bins = np.array(
            [[d.range_bin_min, d.range_bin_max, d.azimuth_bin_min, d.azimuth_bin_max] for d in det.detections]  # type: ignore[attr-defined]
        )
        assert len(bins) >= 1
        ra, az = np.asarray(cube_msg.range_m), np.asarray(cube_msg.azimuth_sin)
        crops, scal = crop_box(power, bins, ra, az, feats.geo)
        ref_crops, ref_scal = _crop_box_reference(power, bins, ra, az, feats.geo)
        np.testing.assert_allclose(crops.numpy(), ref_crops.numpy(), rtol=0, atol=1e-5)
        np.testing.assert_allclose(scal.numpy(), ref_scal.numpy(), rtol=1e-6, atol=1e-6)
        with torch.inference_mode():
            emb, _ = feats.model(crops, scal)
        got = np.array([list(d.embedding) for d in det.detections], dtype=np.float32)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(got, emb.numpy().astype(np.float32))


def test_threads_option_is_checked() -> None:
    from radlog.errors import ConfigError
    from radlog.stages.detect import DetectStageConfig

    with pytest.raises(ConfigError, match="threads"):
        DetectStageConfig(threads=0).validate()


def test_read_ahead_keeps_order_and_raises_the_readers_error_in_place() -> None:
    """radlog detect reads ahead on a second thread (radlog.logio.stage.run_ahead)."""
    from radlog.errors import LogFormatError
    from radlog.logio.stage import run_ahead

    def source():  # type: ignore[no-untyped-def]
        yield from range(50)
        raise LogFormatError("x.mcap: corrupted MCAP")

    got = []
    with pytest.raises(LogFormatError, match="corrupted"):
        for m in run_ahead(source(), 4):
            got.append(m)
    assert got == list(range(50))
    early = run_ahead(iter(range(1000)), 2)
    assert [next(early) for _ in range(3)] == [0, 1, 2]
    early.close()  # the caller stops: the thread ends


def test_prefetch_thread_gives_the_one_thread_output(
    street_rad: tuple[Path, list[np.ndarray]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Decoding and the detector run on a prefetch thread (DetectStage.prefetch): the same messages as inline."""
    import radlog.stages.detect as detect_stage

    rad, _ = street_rad
    assert detect_stage.PREFETCH > 0
    outs = []
    for prefetch, read_ahead in ((detect_stage.PREFETCH, detect_stage.READ_AHEAD), (0, 0)):
        monkeypatch.setattr(detect_stage, "PREFETCH", prefetch)
        monkeypatch.setattr(detect_stage, "READ_AHEAD", read_ahead)
        out = tmp_path / f"p{prefetch}.mcap"
        cfg = detect_stage.DetectStageConfig(radar_detector="yolo", camera_detector="none")
        detect_stage.run_detect(cfg, str(rad), str(out), quiet=True)
        with open_log(out) as reader:
            outs.append([(m.topic, m.log_time_ns, m.data) for m in reader.messages()])
    assert outs[0] == outs[1]
