"""Tests of the match stage (radlog match) on synthetic detection logs."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parent))

from synth_detections import R_CAMERA_RADAR, T_CAMERA_RADAR, write_synthetic_log

from radlog.cli import app
from radlog.errors import ConfigError, MissingTopicError
from radlog.logio.reader import open_log
from radlog.logio.topics import Topic
from radlog.stages.match import MatchStageConfig, run_match


@pytest.fixture(scope="module")
def weights(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A discriminator trained on a synthetic log of another seed (the test embeddings)."""
    import torch

    from radlog.models.discriminator import CUE_NAMES, Discriminator
    from radlog.models.discriminator_train import TrainConfig, fit, samples_from_log

    torch.set_num_threads(1)
    d = tmp_path_factory.mktemp("w")
    log = write_synthetic_log(d / "det.mcap", seed=11)
    s = samples_from_log(log, d / "labels.jsonl")
    cfg = TrainConfig(seeds=(1000, 1001))
    net, _ = fit(s.features, s.label, cfg, epochs=30)
    meta = {"radar_embedding": s.radar_embedding, "image_embedding": s.image_embedding, "radar_dim": s.radar_dim,
            "image_dim": s.image_dim, "num_features": s.features.shape[1], "hidden": list(cfg.hidden),
            "cues": list(CUE_NAMES)}  # fmt: skip
    path = d / "disc.pt"
    Discriminator(net, meta).save(path)
    return path


def _pairs(path: Path) -> list[Any]:
    with open_log(str(path)) as r:
        return [m.decode() for m in r.messages(topics={Topic.CALIB_PAIRS})]


def test_match_is_precise_on_a_synthetic_log(weights: Path, tmp_path: Path) -> None:
    import polars as pl

    from radlog.calib.pairs_table import read_pairs

    log = write_synthetic_log(tmp_path / "det.mcap", seed=3)
    out, table = tmp_path / "pairs.mcap", tmp_path / "pairs.parquet"
    run = run_match(MatchStageConfig(weights=str(weights)), str(log), str(out), table=str(table), quiet=True)
    score = run.score
    assert score is not None  # labels.jsonl lies beside the log
    assert score.pairs > 50
    assert score.precision >= 0.95
    assert score.recall >= 0.5
    msgs = _pairs(out)
    assert sum(len(m.pairs) for m in msgs) == run.engine.pairs_out == score.pairs
    df = read_pairs(table)
    assert df.height == score.pairs
    for col in ("radar_object_id", "camera_object_id", "class_name", "u_rate_px_per_s", "range_m"):
        assert col in df.columns
    assert df["radar_z"].null_count() == 0
    # the input channels are passed through
    with open_log(str(out)) as r:
        topics = {m.topic for m in r.messages()}
    assert {Topic.RADAR_DETECTIONS, Topic.CAMERA_DETECTIONS, Topic.CALIB_PAIRS} <= topics
    # the correspondences fit the true extrinsic: centre points project near the box centres (horizontally: the
    # synthetic elevation noise, 2 deg = 28 px, dominates vertically)
    p = df.select(["radar_x", "radar_y", "radar_z"]).to_numpy()
    uv = df.select(["u", "v"]).to_numpy()
    pc = p @ R_CAMERA_RADAR.T + T_CAMERA_RADAR
    proj = pc[:, :2] / pc[:, 2:3] * 800.0 + np.array([640.0, 360.0])
    err = np.abs(proj[:, 0] - uv[:, 0])
    assert np.median(err) < 15.0
    assert isinstance(df, pl.DataFrame)


def test_match_without_votes_yields_more_but_worse_pairs(weights: Path, tmp_path: Path) -> None:
    from radlog.calib.matching import MatchConfig

    log = write_synthetic_log(tmp_path / "det.mcap", seed=4)
    voted = run_match(MatchStageConfig(weights=str(weights)), str(log), str(tmp_path / "a.mcap"), quiet=True)
    loose = run_match(
        MatchStageConfig(match=MatchConfig(min_votes=1, window_frames=1), weights=str(weights)),
        str(log),
        str(tmp_path / "b.mcap"),
        quiet=True,
    )
    assert voted.score is not None and loose.score is not None
    assert loose.score.pairs >= voted.score.pairs
    assert voted.score.precision >= loose.score.precision


def test_lookahead_recalls_the_first_frames_of_a_track(weights: Path, tmp_path: Path) -> None:
    """A frame decided after later frames have voted: every pair a causal vote emits is emitted too, plus the
    first frames of each confirmed track, at the same precision."""
    from radlog.calib.matching import MatchConfig

    log = write_synthetic_log(tmp_path / "det.mcap", seed=6)
    causal = run_match(
        MatchStageConfig(match=MatchConfig(lookahead_frames=0), weights=str(weights)),
        str(log),
        str(tmp_path / "a.mcap"),
        quiet=True,
    )
    ahead = run_match(
        MatchStageConfig(match=MatchConfig(lookahead_frames=7), weights=str(weights)),
        str(log),
        str(tmp_path / "b.mcap"),
        quiet=True,
    )
    assert causal.score is not None and ahead.score is not None
    assert ahead.score.recall > causal.score.recall
    assert ahead.score.precision >= causal.score.precision - 0.02
    # the messages stay in radar-frame order
    times = [m.timestamp.ToNanoseconds() for m in _pairs(tmp_path / "b.mcap")]
    assert times == sorted(times)
    with pytest.raises(ConfigError, match="lookahead"):
        MatchConfig(window_frames=5, lookahead_frames=5).validate()


def test_boxes_cut_by_the_image_border_make_no_correspondences(weights: Path, tmp_path: Path) -> None:
    """A match whose box the border cuts is written with cut_by 'image_border' (no correspondence); with
    cut_pairs False only the correspondences are written, the same ones."""
    from radlog.calib.matching import MatchConfig

    log = write_synthetic_log(tmp_path / "det.mcap", seed=7)
    keep = run_match(
        MatchStageConfig(match=MatchConfig(border_margin_px=-1), weights=str(weights)),
        str(log),
        str(tmp_path / "a.mcap"),
        quiet=True,
    )
    cut = run_match(
        MatchStageConfig(match=MatchConfig(border_margin_px=310), weights=str(weights)),
        str(log),
        str(tmp_path / "b.mcap"),
        quiet=True,
    )
    only = run_match(
        MatchStageConfig(match=MatchConfig(border_margin_px=310, cut_pairs=False), weights=str(weights)),
        str(log),
        str(tmp_path / "c.mcap"),
        quiet=True,
    )
    assert not any("image_border" in p.cut_by for m in _pairs(tmp_path / "a.mcap") for p in m.pairs)
    assert keep.engine.correspondences_out > cut.engine.correspondences_out > 0
    assert cut.engine.pairs_out > cut.engine.correspondences_out
    used = []
    for msg in _pairs(tmp_path / "b.mcap"):
        for pair in msg.pairs:
            reasons = set(pair.cut_by.split(",")) - {""}
            assert reasons <= {"image_border", "nearer_box", "range_limit"}
            if "image_border" not in reasons:  # no box within 310 px of the border: the box centres lie further in
                assert pair.u > 310 and pair.v > 310
            if not reasons:
                used.append((pair.u, pair.v, pair.radar_x))
    assert only.engine.pairs_out == only.engine.correspondences_out == cut.engine.correspondences_out
    assert [(p.u, p.v, p.radar_x) for m in _pairs(tmp_path / "c.mcap") for p in m.pairs] == used


def test_match_cli_and_labels_option(weights: Path, tmp_path: Path) -> None:
    log = write_synthetic_log(tmp_path / "det.mcap", seed=5, labels=False)
    (tmp_path / "other").mkdir()
    write_synthetic_log(tmp_path / "other" / "det.mcap", seed=5)
    res = CliRunner().invoke(
        app,
        ["match", str(log), "-o", str(tmp_path / "out.mcap"), "--weights", str(weights), "-q",
         "--labels", str(tmp_path / "other" / "labels.jsonl"), "--table", str(tmp_path / "t.parquet")],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "precision" in res.stderr
    # the command's defaults are the stage's defaults
    import polars as pl

    run_match(
        MatchStageConfig(weights=str(weights)),
        str(log),
        str(tmp_path / "api.mcap"),
        table=str(tmp_path / "a.parquet"),
        quiet=True,
    )
    assert pl.read_parquet(tmp_path / "t.parquet").equals(pl.read_parquet(tmp_path / "a.parquet"))


def test_no_cut_pairs_option_writes_only_correspondences(weights: Path, tmp_path: Path) -> None:
    log = write_synthetic_log(tmp_path / "det.mcap", seed=3, labels=False)
    outs = {}
    for flag in ("--cut-pairs", "--no-cut-pairs"):
        out = tmp_path / f"{flag}.mcap"
        res = CliRunner().invoke(app, ["match", str(log), "-o", str(out), "--weights", str(weights), "-q", flag])
        assert res.exit_code == 0, res.output
        outs[flag] = [(p.u, p.v, p.cut_by) for m in _pairs(out) for p in m.pairs]
    assert any(c for _u, _v, c in outs["--cut-pairs"])  # the default writes cut matches too
    assert outs["--no-cut-pairs"] == [p for p in outs["--cut-pairs"] if not p[2]]


def test_match_missing_calibration_is_bad_input(weights: Path, tmp_path: Path) -> None:
    log = write_synthetic_log(tmp_path / "det.mcap", seed=6, with_calibration=False, labels=False)
    with pytest.raises(MissingTopicError):
        run_match(MatchStageConfig(weights=str(weights)), str(log), str(tmp_path / "o.mcap"), quiet=True)
    assert not (tmp_path / "o.mcap").exists()
    res = CliRunner().invoke(app, ["match", str(log), "-o", str(tmp_path / "o.mcap"), "--weights", str(weights)])
    assert res.exit_code == 2
    assert "radlog: error:" in res.stderr


def test_match_refuses_other_embeddings(weights: Path, tmp_path: Path) -> None:
    log = write_synthetic_log(tmp_path / "det.mcap", seed=7, radar_embedding="cfar-stats-v1", labels=False)
    with pytest.raises(ConfigError, match="trained on embeddings"):
        run_match(MatchStageConfig(weights=str(weights)), str(log), str(tmp_path / "o.mcap"), quiet=True)
    assert not (tmp_path / "o.mcap").exists()


def test_match_bad_options(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["match", str(tmp_path / "x.mcap"), "-o", str(tmp_path / "y"), "--threshold", "2"])
    assert res.exit_code == 2
    res = CliRunner().invoke(app, ["match", str(tmp_path / "x.mcap"), "-o", str(tmp_path / "y"), "--weights", "n.pt"])
    assert res.exit_code == 2
    res = CliRunner().invoke(
        app, ["match", str(tmp_path / "x.mcap"), "-o", str(tmp_path / "y"), "--occlusion-overlap", "-0.1"]
    )
    assert res.exit_code == 2 and "occlusion overlap must be in [0, 1]" in res.stderr


def test_recall_counts_boxes_cut_by_the_border_apart(weights: Path, tmp_path: Path) -> None:
    """A box cut by the image border yields no correspondence: the score's second recall leaves those out."""
    from dataclasses import replace

    log = write_synthetic_log(tmp_path / "det.mcap", seed=3)
    base = MatchStageConfig(weights=str(weights))
    scores = {}
    for margin in (-1.0, 2.0, 1e6):
        cfg = replace(base, match=replace(base.match, border_margin_px=margin, occlusion_max_overlap=1.0))
        score = run_match(cfg, str(log), str(tmp_path / f"p{margin}.mcap"), quiet=True).score
        assert score is not None
        scores[margin] = score
    keep_all, default, cut_all = scores[-1.0], scores[2.0], scores[1e6]
    assert (keep_all.matchable_uncut, keep_all.recalled_uncut) == (keep_all.matchable, keep_all.recalled)
    assert default.matchable_uncut <= default.matchable and default.recalled_uncut <= default.recalled
    assert cut_all.correspondences == 0 and cut_all.matchable_uncut == 0 and cut_all.matchable == keep_all.matchable
    assert keep_all.correspondences == keep_all.pairs and default.correspondences <= default.pairs
    # the match figures count every written pair, cut or not
    assert cut_all.pairs > 0 and cut_all.recalled > 0


def test_boxes_a_nearer_box_hides_yield_no_pairs(tmp_path: Path, weights: Path) -> None:
    """A box covered in part by a nearer box yields no correspondence; the score's second recall leaves it out."""
    from dataclasses import replace

    from radlog.calib.matching import occluded_boxes

    log = write_synthetic_log(tmp_path / "det.mcap", seed=3)
    base = MatchStageConfig(weights=str(weights))
    runs = {}
    for overlap in (1.0, 0.0):
        cfg = replace(base, match=replace(base.match, border_margin_px=-1.0, occlusion_max_overlap=overlap))
        runs[overlap] = run_match(cfg, str(log), str(tmp_path / f"o{overlap}.mcap"), quiet=True)
    keep, strict = runs[1.0].score, runs[0.0].score
    assert keep is not None and strict is not None
    assert (keep.matchable_uncut, keep.matchable) == (keep.matchable, strict.matchable)
    assert strict.matchable_uncut < strict.matchable and 0 < strict.correspondences < keep.correspondences
    # no correspondence of the strict run has a box that a nearer box of its image overlaps; the matches that
    # have one say so
    for e in runs[0.0].engine.emitted:
        hidden = occluded_boxes(e.image.boxes_px, 0.0)[e.cols]
        assert not hidden[e.usable].any()
        assert all(("nearer_box" in c.split(",")) == h for c, h in zip(e.cut_by, hidden, strict=True))


def test_detections_the_range_limit_cuts_yield_no_pairs(tmp_path: Path, weights: Path) -> None:
    """A detection whose extent reaches the cube's last range bins is cut (the range limit hides the object's far
    part); extents and the cube's size come from /radar/detections; no extent or an unknown cube: kept."""
    from dataclasses import replace

    from radlog._proto.RadarDetections_pb2 import RadarDetections
    from radlog.models.discriminator import load_discriminator
    from radlog.stages.match import MatchEngine, decode_radar_detections

    msg = RadarDetections(frame_index=4, range_bins=256)
    for last in (255, 254, 253, 100):
        msg.detections.add(x=1.0, y=20.0, range_m=20.0, has_bins=True, range_bin_min=last - 5, range_bin_max=last)
    msg.detections.add(x=0.0, y=24.9, range_m=24.9)  # no extent (e.g. a point-cloud cluster)
    frame = decode_radar_detections(msg, 0)
    assert frame.range_bins == 256 and frame.range_bin_max is not None
    assert frame.range_bin_max.tolist() == [255, 254, 253, 100, -1]
    base = MatchStageConfig(weights=str(weights))
    model = load_discriminator(str(weights))
    cuts = {}
    for margin in (1, 0, -1):
        cfg = replace(base, match=replace(base.match, radar_range_margin_bins=margin))
        cuts[margin] = MatchEngine(cfg, "src", model).radar_cut(frame).tolist()
    assert cuts[1] == [True, True, False, False, False]  # the default: the last two bins
    assert cuts[0] == [True, False, False, False, False]
    assert cuts[-1] == [False] * 5  # negative: keep every detection
    unknown = frame._replace(range_bins=0)  # a log written before the cube's size was recorded
    assert not MatchEngine(base, "src", model).radar_cut(unknown).any()


def test_scorer_leaves_range_cut_detections_out_of_the_uncut_recall(tmp_path: Path) -> None:
    """An object seen by both sensors counts as matchable; it can yield a correspondence (the second recall) only
    if one of its radar detections is not cut by the range limit (and its box is not cut)."""
    import json

    from radlog.calib.matching import BoxTracks
    from radlog.stages.match import GroundTruth, ImageFrame, MatchScorer

    box3d = {"center_m": [0.0, 24.0, 0.0], "size_m": [4.5, 1.8, 1.5], "rotation_matrix": np.eye(3).tolist()}
    labels = tmp_path / "labels.jsonl"
    labels.write_text(
        json.dumps(
            {"sensor": "radar", "frame_index": 0, "t_ns": 0, "objects": [{"object_id": 5, "box3d_radar": box3d}]}
        )
        + "\n"
        + json.dumps({"sensor": "camera", "t_ns": 0, "objects": [{"object_id": 5, "bbox_px": [100, 100, 200, 160]}]})
        + "\n"
    )
    truth = GroundTruth(labels)
    one = np.zeros(1)
    tracks = BoxTracks(np.zeros(1, np.int64), one, one, one, np.ones(1, np.int64))
    image = ImageFrame(0, np.array([[100.0, 100.0, 200.0, 160.0]]), ("car",), one, np.zeros((1, 1)), "x", tracks)
    frame = _frame_with([[0.0, 24.0, 0.0], [0.5, 23.5, 0.0]])  # two detections of object 5
    for cut, uncut in (([True, True], 0), ([True, False], 1), ([False, False], 1)):
        scorer = MatchScorer(truth, radar_cut=lambda f, c=cut: np.array(c))
        scorer.hook(frame, image, np.zeros((2, 1, 1)))
        assert (scorer.matchable, scorer.matchable_uncut) == (1, uncut), cut


def _frame_with(xyz: list[list[float]], frame_index: int = 0) -> Any:
    from radlog.stages.match import RadarFrame

    p = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    zeros = np.zeros(n)
    return RadarFrame(0, 0, frame_index, p, zeros, zeros, zeros, zeros, ("car",) * n, np.zeros((n, 1)), "x",
                      np.arange(n, dtype=np.int64))  # fmt: skip


def test_ground_truth_places_radar_detections_by_their_ground_footprint(tmp_path: Path) -> None:
    """A detection belongs to the object whose footprint (3D box from above, grown by the margin) holds its x/y,
    however wrong its z (the radar's elevation of a weak return scatters by metres); the nearest centre wins
    where footprints overlap; a detection outside every footprint belongs to none."""
    import json
    import math

    from radlog.stages.match import GroundTruth

    yaw = math.radians(90.0)  # a car parked along the line of sight: its 4.5 m length runs along radar y
    rot = [[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]]
    objects = [
        {"object_id": 7, "class": "parked_car",
         "box3d_radar": {"center_m": [0.0, 20.0, -0.3], "size_m": [4.5, 1.8, 1.5], "rotation_matrix": rot}},
        {"object_id": 3, "class": "person",
         "box3d_radar": {"center_m": [1.8, 18.2, 0.0], "size_m": [0.5, 0.5, 1.75],
                         "rotation_matrix": np.eye(3).tolist()}},
    ]  # fmt: skip
    labels = tmp_path / "labels.jsonl"
    labels.write_text(json.dumps({"sensor": "radar", "frame_index": 0, "t_ns": 0, "objects": objects}) + "\n")
    truth = GroundTruth(labels)
    ids = truth.radar_ids(
        _frame_with(
            [
                [0.6, 18.2, -0.2],  # the car's near end, good elevation
                [-0.5, 21.9, 3.5],  # its far end, 3.8 m too high: still the car
                [1.0, 20.0, float("nan")],  # no elevation
                [1.3, 18.4, 0.1],  # in both grown footprints, nearer the person's centre
                [2.0, 20.0, -0.3],  # 2 m beside the car's centre line: outside its 1.8 m (+ 2 x 0.5 m) width
                [0.0, 23.0, -0.3],  # beyond the car's far end
            ]
        )
    )
    assert ids.tolist() == [7, 7, 7, 3, -1, -1]
    assert truth.radar_ids(_frame_with([[0.0, 20.0, 0.0]], frame_index=5)).tolist() == [-1]  # unlabelled frame
    assert truth.radar_ids(_frame_with([])).shape == (0,)


def test_continuation_needs_an_established_track(weights: Path) -> None:
    """A box left unassigned at the threshold keeps the radar object its camera track's votes tie it to, at the
    lower continuation threshold; a box of a track without such votes is not continued, and neither is a pair
    below the continuation threshold."""
    from radlog.calib.matching import BoxTracks
    from radlog.models.discriminator import load_discriminator
    from radlog.stages.match import ImageFrame, MatchEngine

    engine = MatchEngine(MatchStageConfig(weights=str(weights)), "src", load_discriminator(str(weights)))
    for k in range(6):  # track 7's votes: radar detection 0's place; track 8 has none
        engine.voter.add(np.array([7]), np.array([[0.0, 20.0]]), k * 0.05 - 0.3)
    frame = _frame_with([[0.0, 20.0, 0.0], [6.0, 12.0, 0.0]])
    one = np.ones(2)
    tracks = BoxTracks(np.array([7, 8], np.int64), one, one, one, np.full(2, 50, np.int64))
    boxes = np.array([[100.0, 100.0, 200.0, 160.0], [400.0, 100.0, 500.0, 160.0]])
    image = ImageFrame(0, boxes, ("car", "car"), np.full(2, 0.9), np.zeros((2, 1)), "x", tracks)
    none = np.zeros(0, np.int64)
    for prob, expected in (
        ([[0.3, 0.1], [0.1, 0.45]], [(0, 0)]),  # below the 0.5 threshold: only the established pair is kept
        ([[0.15, 0.1], [0.1, 0.45]], []),  # the established pair below the continuation threshold
    ):
        rows, cols = engine._continue_tracks(np.array(prob), none, none, frame, image, 0.2)
        assert list(zip(rows.tolist(), cols.tolist(), strict=True)) == expected


def test_weak_boxes_are_tracked_but_not_matched(weights: Path, tmp_path: Path) -> None:
    """Boxes whose detector score is below ``min_box_score`` get no match (the synthetic boxes score 0.9)."""
    from dataclasses import replace

    from radlog.stages.match import format_summary

    log = write_synthetic_log(tmp_path / "det.mcap", seed=3)
    base = MatchStageConfig(weights=str(weights))
    runs = {}
    for min_score in (0.0, 0.85, 0.95):
        cfg = replace(base, match=replace(base.match, min_box_score=min_score))
        runs[min_score] = run_match(cfg, str(log), str(tmp_path / f"{min_score}.mcap"), quiet=True)
    assert runs[0.0].score is not None and runs[0.95].score is not None
    assert runs[0.0].score.pairs > 50 and runs[0.85].engine.pairs_out == runs[0.0].engine.pairs_out
    assert runs[0.95].score.pairs == 0
    assert runs[0.95].engine.paired_frames == runs[0.0].engine.paired_frames  # the frames are still paired
    # the summary says how many boxes were left out (a box counted once per radar frame it was matched against)
    weak = runs[0.95].engine
    assert weak.weak_boxes == weak.boxes_matched_against > 0 and runs[0.0].engine.weak_boxes == 0
    assert "below the minimum box score 0.95" in format_summary(runs[0.95])
    assert "minimum box score" not in format_summary(runs[0.0])
    with pytest.raises(ConfigError, match="min box score"):
        replace(base.match, min_box_score=1.5).validate()
