"""Tests of the common-feature discriminator: cues, features, training on synthetic logs, weights I/O."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "stages"))

from synth_detections import write_synthetic_log

from radlog.errors import ConfigError, InputError
from radlog.models.discriminator import (
    CUE_NAMES,
    DEFAULT_WEIGHTS,
    Discriminator,
    ImageSide,
    RadarSide,
    load_discriminator,
    pair_cues,
    pair_features,
)
from radlog.models.discriminator_train import (
    Samples,
    TrainConfig,
    _auc,
    _concat_samples,
    fit,
    samples_from_log,
    train_discriminator,
)


def _sides() -> tuple[RadarSide, ImageSide]:
    # a car at 20 m receding at 2 m/s and a person at 10 m approaching at 1 m/s
    radar = RadarSide(np.zeros((2, 1)), np.array([20.0, 10.0]), np.array([2.0, -1.0]), ("unknown", "person"))
    fy = 1000.0
    boxes = np.array([[0, 0, 4.5 * fy / 20, 1.5 * fy / 20], [0, 0, 0.5 * fy / 10, 1.75 * fy / 10]])
    image = ImageSide(np.zeros((2, 1)), boxes, ("car", "person"), np.array([-0.1, 0.1]), np.array([5, 5]))
    return radar, image


def test_cues_of_true_pairs_are_consistent() -> None:
    radar, image = _sides()
    cues = pair_cues(radar, image, 1000.0, 1000.0)
    assert cues.shape == (2, 2, len(CUE_NAMES))
    assert cues[0, 0, 0] == pytest.approx(0.0, abs=1e-9)  # car height vs range
    assert cues[1, 1, 0] == pytest.approx(0.0, abs=1e-9)  # person height vs range
    assert abs(cues[0, 1, 0]) > 0.5 and abs(cues[1, 0, 0]) > 0.5  # crossed pairs disagree
    assert cues[0, 0, 2] == pytest.approx(0.0, abs=1e-9)  # shrinking at -v/r = -0.1 /s
    assert cues[1, 1, 2] == pytest.approx(0.0, abs=1e-9)
    assert cues[0, 0, 6] == 0.5 and cues[1, 1, 6] == 1.0 and cues[1, 0, 6] == 0.0  # class agreement
    assert pair_features(radar, image, 1000.0, 1000.0).shape == (2, 2, 1 + 1 + len(CUE_NAMES))


def test_cues_do_not_depend_on_the_image_resolution() -> None:
    """The same scene at half the resolution (boxes and focal lengths halved) gives the same cues."""
    radar, image = _sides()
    half = image._replace(boxes_px=image.boxes_px / 2.0)
    np.testing.assert_allclose(pair_cues(radar, half, 500.0, 500.0), pair_cues(radar, image, 1000.0, 1000.0))


def test_weights_of_other_cues_are_refused() -> None:
    """A model trained on other cue names, on another number of cues, or older than the recorded names (then
    trained on the box height in px), is refused with a message that says to retrain."""
    from radlog.models.discriminator import DiscriminatorNet

    n = 2 + len(CUE_NAMES)
    meta = {"radar_embedding": "r", "image_embedding": "i", "radar_dim": 1, "image_dim": 1, "hidden": [4]}
    Discriminator(DiscriminatorNet(n, (4,)), {**meta, "num_features": n, "cues": list(CUE_NAMES)}).check(
        "r", 1, "i", 1, "log"
    )
    other = [*CUE_NAMES[:-1], "some other cue"]
    for bad in ({"num_features": n, "cues": other}, {"num_features": n - 2}, {"num_features": n}):
        model = Discriminator(DiscriminatorNet(int(bad["num_features"]), (4,)), {**meta, **bad})
        with pytest.raises(ConfigError, match="pair cues"):
            model.check("r", 1, "i", 1, "log")


def test_auc() -> None:
    assert _auc(np.array([0.9, 0.8, 0.1, 0.2]), np.array([1, 1, 0, 0], dtype=np.float32)) == 1.0
    assert _auc(np.array([0.1, 0.9]), np.array([1, 0], dtype=np.float32)) == 0.0
    assert math.isnan(_auc(np.array([0.1]), np.array([1], dtype=np.float32)))


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Discriminator, Path]:
    import torch

    from radlog.models.discriminator import Discriminator

    torch.set_num_threads(1)
    d = tmp_path_factory.mktemp("disc")
    train_log = write_synthetic_log(d / "det.mcap", seed=1)
    s = samples_from_log(train_log, train_log.parent / "labels.jsonl")
    cfg = TrainConfig(seeds=(1000, 1001), epochs=30, batch_size=128)
    net, _ = fit(s.features, s.label, cfg, epochs=30)
    meta = {"radar_embedding": s.radar_embedding, "image_embedding": s.image_embedding, "radar_dim": s.radar_dim,
            "image_dim": s.image_dim, "num_features": s.features.shape[1], "hidden": list(cfg.hidden),
            "cues": list(CUE_NAMES)}  # fmt: skip
    model = Discriminator(net, meta)
    path = d / "disc.pt"
    model.save(path)
    return model, path


def test_trained_model_separates_held_out_pairs(trained: tuple[Discriminator, Path], tmp_path: Path) -> None:
    model, path = trained
    log = write_synthetic_log(tmp_path / "det.mcap", seed=2)
    s = samples_from_log(log, tmp_path / "labels.jsonl")
    p = model.probability(s.features)
    assert _auc(p, s.label) > 0.9
    loaded = load_discriminator(path)
    np.testing.assert_allclose(loaded.probability(s.features[:50]), p[:50], atol=1e-6)


def test_fit_keeps_the_net_of_its_best_validation_epoch(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``keep_best`` returns the net a fit stopped at the best validation epoch returns (same seed, same batches),
    so the training recipe need not train it twice; ``progress`` prints one line per epoch."""
    import torch

    torch.set_num_threads(1)
    train, val = _two_synthetic_samples(tmp_path)
    cfg = TrainConfig(seeds=(1000, 1001), batch_size=16, learning_rate=0.05)  # high: the AUC peaks early
    kept, aucs = fit(train.features, train.label, cfg, epochs=8, x_val=val.features, y_val=val.label,
                     keep_best=True, progress="test")  # fmt: skip
    assert capsys.readouterr().err.count("train: test: epoch ") == 8
    best = int(np.argmax(aucs)) + 1
    last, _ = fit(train.features, train.label, cfg, epochs=8)
    stopped, aucs_stopped = fit(train.features, train.label, cfg, epochs=best, x_val=val.features, y_val=val.label)
    assert aucs_stopped == aucs[:best]
    for name, value in stopped.state_dict().items():
        assert torch.equal(kept.state_dict()[name], value), name
    assert best < 8
    assert any(not torch.equal(last.state_dict()[n], v) for n, v in kept.state_dict().items())


def test_model_refuses_other_embeddings(trained: tuple[Discriminator, Path]) -> None:
    model, _ = trained
    model.check("test-radar", 3, "test-image", 2, "x")
    with pytest.raises(ConfigError, match="trained on embeddings"):
        model.check("cfar-stats-v1", 3, "test-image", 2, "x")
    with pytest.raises(ConfigError, match="sizes"):
        model.check("test-radar", 4, "test-image", 2, "x")


def test_load_bad_weights(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="do not exist"):
        load_discriminator(tmp_path / "nope.pt")
    import torch

    torch.save({"something": torch.zeros(2)}, str(tmp_path / "bad.pt"))
    with pytest.raises(InputError, match="not discriminator weights"):
        load_discriminator(tmp_path / "bad.pt")


def test_train_config_rejects_evaluation_seeds() -> None:
    with pytest.raises(ConfigError, match="disjoint"):
        TrainConfig(seeds=(5, 1000)).validate()


def test_train_config_radar_detector() -> None:
    TrainConfig(radar_detector="yolo").validate()
    with pytest.raises(ConfigError, match="--radar-detector"):
        TrainConfig(radar_detector="none").validate()


def test_train_config_camera_boxes() -> None:
    assert TrainConfig().camera_boxes == ("labels",)
    TrainConfig(camera_boxes=("labels", "builtin")).validate()
    TrainConfig(camera_boxes=("builtin",)).validate()
    for bad in ((), ("labels", "labels"), ("labels", " ")):
        with pytest.raises(ConfigError, match="camera boxes"):
            TrainConfig(camera_boxes=bad).validate()


def test_train_config_scenarios() -> None:
    assert TrainConfig().scenarios == ("parking-lot",)
    TrainConfig(scenarios=("parking-lot", "street")).validate()
    for bad, message in (((), "one or more"), (("street", "street"), "distinct"), (("parking", ""), "unknown")):
        with pytest.raises(ConfigError, match=message):
            TrainConfig(scenarios=bad).validate()


def _two_synthetic_samples(tmp_path: Path) -> tuple[Samples, Samples]:
    """The samples of two synthetic detection logs (seeds 1 and 2), each in its own folder with its labels."""
    out = []
    for seed, name in ((1, "a"), (2, "b")):
        (tmp_path / name).mkdir()
        log = write_synthetic_log(tmp_path / name / "det.mcap", seed=seed)
        out.append(samples_from_log(log, tmp_path / name / "labels.jsonl"))
    return out[0], out[1]


def test_samples_of_several_box_sources_concatenate(tmp_path: Path) -> None:
    a, b = _two_synthetic_samples(tmp_path)
    both = _concat_samples([a, b])
    assert both.features.shape == (a.label.size + b.label.size, a.features.shape[1])
    np.testing.assert_array_equal(both.label, np.concatenate([a.label, b.label]))
    with pytest.raises(InputError, match="different embeddings"):
        _concat_samples([a, b._replace(image_embedding="other")])


def test_training_takes_the_pairs_of_every_box_source_and_validates_on_the_last(tmp_path: Path) -> None:
    """Each training capture gives the pairs of every camera-box source; the validation capture those of the last
    source only (the detector's boxes, as inference sees them).  The captures' detection logs are reused."""
    config = TrainConfig(seeds=(1000, 1001), seconds=2.0, epochs=3, threads=1, camera_boxes=("labels", "builtin"))
    counts = _synthetic_captures(tmp_path, config, {"parking-lot": 0})
    report = train_discriminator(config, tmp_path, tmp_path / "disc.pt", quiet=True)
    assert report.train_samples == 2 * counts["parking-lot", 1000]
    assert report.val_samples == counts["parking-lot", 1001]
    assert report.validation_seed == 1001
    assert report.scenarios == ["parking-lot"]
    metrics = json.loads((tmp_path / "disc.metrics.json").read_text())
    assert metrics["config"]["camera_boxes"] == ["labels", "builtin"]
    load_discriminator(tmp_path / "disc.pt")


def test_training_over_several_scenarios_validates_on_the_last_seed_of_each(tmp_path: Path) -> None:
    """Every seed is a capture in each scenario; the last seed's capture of every scenario validates."""
    config = TrainConfig(
        seeds=(1000, 1001, 1002), seconds=2.0, epochs=3, threads=1, scenarios=("parking-lot", "street")
    )
    counts = _synthetic_captures(tmp_path, config, {"parking-lot": 0, "street": 10})
    report = train_discriminator(config, tmp_path, tmp_path / "disc.pt", quiet=True)
    assert report.train_samples == sum(counts[sc, seed] for sc in config.scenarios for seed in (1000, 1001))
    assert report.val_samples == counts["parking-lot", 1002] + counts["street", 1002]
    assert report.scenarios == ["parking-lot", "street"]
    metrics = json.loads((tmp_path / "disc.metrics.json").read_text())
    assert metrics["config"]["scenarios"] == ["parking-lot", "street"]


def _synthetic_captures(tmp_path: Path, config: TrainConfig, seed_offset: dict[str, int]) -> dict[tuple[str, int], int]:
    """Capture folders ``SCENARIO-SEED`` holding synthetic detection logs under every box source's file name
    (detections_log's names) and a ground truth of the configured length; -> pairs per (scenario, seed)."""
    tags = {"labels": "det-none-crop-hist-hog-v1", "builtin": "det-none-crop-hist-hog-v1-builtin"}
    counts = {}
    for scenario in config.scenarios:
        for seed in config.seeds:
            cap = tmp_path / f"{scenario}-{seed}"
            cap.mkdir()
            for source in config.camera_boxes:
                write_synthetic_log(cap / f"{tags[source]}.mcap", seed=seed + seed_offset[scenario])
            (cap / "ground_truth.json").write_text(json.dumps({"duration_s": config.seconds}))
            log = cap / f"{tags[config.camera_boxes[-1]]}.mcap"
            counts[scenario, seed] = samples_from_log(log, cap / "labels.jsonl").label.size
    return counts


def test_radar_detector_recorded_in_weights(tmp_path: Path) -> None:
    """The detector a model was trained to pair travels in its weights; weights without it mean cfar."""
    from radlog.models.discriminator import DiscriminatorNet
    from radlog.stages.calibrate import detect_config_for

    meta = {"radar_embedding": "r", "image_embedding": "i", "radar_dim": 1, "image_dim": 1, "num_features": 3}
    meta["hidden"] = [4]
    for recorded, expected in (({"radar_detector": "yolo"}, "yolo"), ({}, "cfar")):
        Discriminator(DiscriminatorNet(3, (4,)), {**meta, **recorded}).save(tmp_path / "d.pt")
        model = load_discriminator(tmp_path / "d.pt")
        assert model.radar_detector == expected
        assert detect_config_for("builtin", model).radar_detector == expected
        assert detect_config_for("builtin", model, radar_detector="cfar").radar_detector == "cfar"


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_shipped_weights_and_metrics() -> None:
    model = load_discriminator()
    metrics = json.loads(DEFAULT_WEIGHTS.with_suffix("").with_suffix(".metrics.json").read_text())
    assert metrics["radar_embedding"] == model.radar_embedding
    assert metrics["image_embedding"] == model.image_embedding
    assert not set(metrics["seeds"]) & set(range(100))
    assert metrics["val_auc"] > 0.8


def test_detector_family_and_check(tmp_path: Path) -> None:
    """match refuses detections of the other trainable detector; names it cannot place pass."""
    from radlog.models.discriminator import DiscriminatorNet, detector_family

    assert [detector_family(n) for n in ("cfar-ca", "cfar-os", "yolo-rad-v1", "cluster-dbscan", "")] == [
        "cfar",
        "cfar",
        "yolo",
        "cluster",
        "",
    ]
    meta = {"radar_embedding": "r", "image_embedding": "i", "radar_dim": 1, "image_dim": 1, "num_features": 3}
    model = Discriminator(DiscriminatorNet(3, (4,)), {**meta, "hidden": [4], "radar_detector": "yolo"})
    for ok in ("yolo-rad-v1", "synth", ""):
        model.check_detector(ok, "log")
    with pytest.raises(ConfigError, match="trained to pair yolo detections, the log has cfar-ca"):
        model.check_detector("cfar-ca", "log")


def test_training_capture_is_reused_only_at_the_asked_length(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A training capture is simulated once and reused at the same length; one of another length (e.g. left by
    the other trainer in a shared work folder) is simulated afresh, not reused silently."""
    import radlog.stages.simulate as simulate
    from radlog.models.discriminator_train import training_capture

    made: list[tuple[str, int, float]] = []

    def fake_simulate(config: Any, out: Path, *, force: bool, quiet: bool) -> None:
        assert force
        sc = config.scenario
        made.append((sc.scenario, sc.seed, sc.duration_s))
        out.mkdir(parents=True, exist_ok=True)
        (out / "labels.jsonl").write_text("")
        (out / "ground_truth.json").write_text(json.dumps({"duration_s": sc.duration_s}))

    monkeypatch.setattr(simulate, "run_simulate", fake_simulate)
    first = training_capture(tmp_path, "street", 1003, 8.0)
    again = training_capture(tmp_path, "street", 1003, 8.0)
    longer = training_capture(tmp_path, "street", 1003, 20.0)
    assert first == again == longer == tmp_path / "street-1003"
    assert made == [("street", 1003, 8.0), ("street", 1003, 20.0)]
