"""Tests of radlog calibrate: the in-memory chain gives what the piped stages give; bad inputs."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from radlog.calib.matching import MatchConfig
from radlog.cli import app
from radlog.errors import CalibrationError, ConfigError, InputError
from radlog.logio.reader import open_log
from radlog.logio.topics import Topic
from radlog.models.discriminator import DEFAULT_WEIGHTS
from radlog.stages.match import MatchStageConfig

# a short capture: few frames to vote over, so the votes are made easy to get
#: Short vote windows for the 1 s captures; every box yields pairs (the occlusion rule leaves their solve too few).
MATCH = MatchStageConfig(match=MatchConfig(window_frames=4, min_votes=2, occlusion_max_overlap=1.0))


def _pairs(path: Path) -> list[Any]:
    with open_log(str(path)) as r:
        return [m.decode() for m in r.messages(topics={Topic.CALIB_PAIRS})]


@pytest.fixture(scope="module")
def piped(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A 1 s simulated capture, camera boxes from its labels (test-only detections), and the piped stages' run."""
    from radlog.geometry.pnp import SolverConfig
    from radlog.models.discriminator import load_discriminator
    from radlog.models.discriminator_train import import_csv_from_labels
    from radlog.sim.scenarios import ScenarioConfig
    from radlog.stages.calibrate import detect_config_for
    from radlog.stages.detect import run_detect
    from radlog.stages.ingest import IngestConfig, run_ingest
    from radlog.stages.match import run_match
    from radlog.stages.rad import RadStageConfig, run_rad
    from radlog.stages.simulate import SimulateConfig, run_simulate
    from radlog.stages.solve import SolveStageConfig, run_solve_log

    d = tmp_path_factory.mktemp("cal")
    cap = d / "cap"
    run_simulate(
        SimulateConfig(scenario=ScenarioConfig(scenario="parking-lot", seed=3, duration_s=1.0)), cap, quiet=True
    )
    dets = d / "dets.csv"
    import_csv_from_labels(cap / "labels.jsonl", dets)
    det_cfg = detect_config_for(f"import:{dets}", load_discriminator())
    solve_cfg = SolveStageConfig(solver=SolverConfig(sampling="all"))
    a, b, c, m = (d / f"{n}.mcap" for n in ("ingest", "rad", "detect", "match"))
    run_ingest(IngestConfig(capture_dir=str(cap)), str(a), quiet=True)
    run_rad(RadStageConfig(), str(a), str(b), quiet=True)
    run_detect(det_cfg, str(b), str(c), quiet=True)
    run_match(MATCH, str(c), str(m), quiet=True)
    out: dict[str, Any] = {
        "cap": cap, "detect": det_cfg, "solve": solve_cfg, "pairs": _pairs(m), "json": None, "rad": b
    }  # fmt: skip
    try:
        run_solve_log(solve_cfg, str(m), None, json_path=str(d / "piped.json"), quiet=True)
        out["json"] = json.loads((d / "piped.json").read_text())
    except CalibrationError as err:
        out["error"] = str(err)
    return out


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped discriminator weights")
def test_calibrate_equals_piped_stages(piped: dict[str, Any], tmp_path: Path) -> None:
    from radlog.stages.calibrate import CalibrateConfig, run_calibrate
    from radlog.stages.ingest import IngestConfig

    cfg = CalibrateConfig(
        ingest=IngestConfig(capture_dir=str(piped["cap"])), detect=piped["detect"], match=MATCH, solve=piped["solve"]
    )
    js, log = tmp_path / "x.json", tmp_path / "x.mcap"
    if piped["json"] is None:  # a 1 s capture may be degenerate: then calibrate fails the same way
        with pytest.raises(CalibrationError) as err:
            run_calibrate(cfg, json_path=str(js), output=str(log), quiet=True)
        assert str(err.value) == piped["error"]
        assert not js.exists() and not log.exists()
        return
    run = run_calibrate(cfg, json_path=str(js), output=str(log), quiet=True)
    assert json.loads(js.read_text()) == piped["json"]
    mem = _pairs(log)
    assert [m.SerializeToString() for m in mem] == [m.SerializeToString() for m in piped["pairs"]]
    assert run.match.pairs_out == sum(len(m.pairs) for m in mem)
    with open_log(str(log)) as r:
        topics = {m.topic for m in r.messages()}
    assert Topic.RADAR_ADC not in topics and Topic.RADAR_RAD not in topics
    assert {Topic.CALIB_PAIRS, Topic.CALIB_RESULT, Topic.CALIB_EXTRINSIC, Topic.RADAR_DETECTIONS} <= topics


def test_batched_detectors_give_each_frame_what_it_gets_alone(piped: dict[str, Any]) -> None:
    """The detect stage's prefetch and completion of a batch (the radar detector and the 3D-CNN features on all its
    cubes, the builtin camera detector and the crop embedding on all its images) give each message the outputs
    that it gets on its own, bit for bit."""
    from radlog.stages.detect import SPEC, DetectStage, DetectStageConfig

    with open_log(str(piped["rad"])) as r:
        messages = [m for m in r.messages() if m.topic in SPEC.consumes]
    topics = [m.topic for m in messages]
    assert topics.count(Topic.RADAR_RAD) >= 8 and topics.count(Topic.CAMERA_IMAGE) >= 8
    cfg = DetectStageConfig(camera_detector="builtin")
    batched, alone = DetectStage(cfg, "batched"), DetectStage(cfg, "alone")
    pre = batched.complete_batch(batched.prefetch_batch(messages))
    assert all(p.objects is not None for p in pre if p is not None and hasattr(p, "objects"))
    assert sum(len(p.classes) for p in pre if p is not None and hasattr(p, "classes")) > 0  # the images have boxes
    for m, p in zip(messages, pre, strict=True):
        got = [(o.topic, o.message.SerializeToString()) for o in batched.on_prefetched(m, p)]
        want = [(o.topic, o.message.SerializeToString()) for o in alone.on_message(m)]
        assert got == want, m.topic
    assert batched.radar_detections == alone.radar_detections > 0


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped discriminator weights")
@pytest.mark.parametrize("threads", [1, 2])
def test_chain_pairs_equal_piped_pairs(piped: dict[str, Any], threads: int) -> None:
    from radlog.stages import detect as det_stage
    from radlog.stages import match as match_stage
    from radlog.stages import rad as rad_stage
    from radlog.stages.calibrate import CalibrateConfig, ChainStage, _run_chain, _run_chain_pipelined, capture_messages
    from radlog.stages.ingest import IngestConfig

    cap = str(piped["cap"])
    cfg = CalibrateConfig(ingest=IngestConfig(capture_dir=cap), detect=piped["detect"], match=MATCH)
    engine, _ = match_stage.make_engine(cfg.match, cap, None)
    stages = [
        ChainStage("rad", rad_stage.RadStage(cfg.rad, cap), rad_stage.SPEC.consumes),
        ChainStage("detect", det_stage.DetectStage(cfg.detect, cap), det_stage.SPEC.consumes),
        ChainStage("match", engine, match_stage.SPEC.consumes),
    ]
    kept: list[Any] = []
    if threads == 1:
        _run_chain(capture_messages(cfg.ingest), stages, kept.append, None)
    else:  # the two-thread chain hands the messages over in the same order
        _run_chain_pipelined(capture_messages(cfg.ingest), stages, kept.append, None, split=1, queue_size=2)
    mem = [m.message for m in kept if m.topic == Topic.CALIB_PAIRS]
    assert len(mem) > 0
    assert [m.SerializeToString() for m in mem] == [m.SerializeToString() for m in piped["pairs"]]
    assert not any(m.topic in (Topic.RADAR_ADC, Topic.RADAR_RAD) for m in kept)


def test_calibrate_bad_inputs(tmp_path: Path) -> None:
    from radlog.stages.calibrate import CalibrateConfig, run_calibrate
    from radlog.stages.detect import DetectStageConfig
    from radlog.stages.ingest import IngestConfig

    no_camera = CalibrateConfig(
        ingest=IngestConfig(capture_dir=str(tmp_path)), detect=DetectStageConfig(camera_detector="none")
    )
    with pytest.raises(ConfigError, match="camera detections"):
        run_calibrate(no_camera, json_path=None)
    cfg = CalibrateConfig(
        ingest=IngestConfig(capture_dir=str(tmp_path / "nope")),
        detect=DetectStageConfig(camera_detector="import:x.csv"),
    )
    with pytest.raises(InputError):
        run_calibrate(cfg, json_path=str(tmp_path / "x.json"))
    (tmp_path / "empty").mkdir()
    cfg = CalibrateConfig(
        ingest=IngestConfig(capture_dir=str(tmp_path / "empty")),
        detect=DetectStageConfig(camera_detector="import:x.csv"),
    )
    with pytest.raises(InputError, match="DCA1000"):
        run_calibrate(cfg, json_path=str(tmp_path / "x.json"))
    res = CliRunner().invoke(app, ["calibrate", str(tmp_path / "nope"), "--json", str(tmp_path / "x.json")])
    assert res.exit_code == 2
    assert "radlog: error:" in res.stderr
    assert not (tmp_path / "x.json").exists()
    res = CliRunner().invoke(
        app, ["calibrate", str(tmp_path / "empty"), "--json", str(tmp_path / "x.json"), "--occlusion-overlap", "2"]
    )
    assert res.exit_code == 2 and "occlusion overlap must be in [0, 1]" in res.stderr
    res = CliRunner().invoke(
        app, ["calibrate", str(tmp_path / "empty"), "--json", str(tmp_path / "x.json"), "--min-box-score", "2"]
    )
    assert res.exit_code == 2 and "min box score must be in [0, 1]" in res.stderr
    assert not (tmp_path / "x.json").exists()
    assert _camera_children() == []  # the CLI starts its camera process first, and ends it on bad input too


def _camera_children() -> list[Any]:
    """This process's camera processes (radlog.stages.camera_process) that are still alive."""
    import psutil

    alive = []
    for c in psutil.Process().children(recursive=True):
        try:
            if "radlog.stages.camera_process" in " ".join(c.cmdline()) and c.status() != psutil.STATUS_ZOMBIE:
                alive.append(c)
        except psutil.Error:  # it ended meanwhile
            pass
    return alive


def test_a_camera_process_made_ahead_is_closed_when_the_run_does_not_want_it(tmp_path: Path) -> None:
    """run_calibrate closes a camera process handed to it that the config does not use, and one of a failed run."""
    from radlog.stages.calibrate import CalibrateConfig, CameraProcess, run_calibrate
    from radlog.stages.detect import DetectStageConfig
    from radlog.stages.ingest import IngestConfig

    for detector, error in (("import:x.csv", InputError), ("builtin", InputError)):
        child = CameraProcess()
        cfg = CalibrateConfig(
            ingest=IngestConfig(capture_dir=str(tmp_path / "nope")), detect=DetectStageConfig(camera_detector=detector)
        )
        with pytest.raises(error):
            run_calibrate(cfg, json_path=str(tmp_path / "x.json"), camera_process=child)
        assert child._proc.poll() is not None  # ended, and reaped
        child.close()  # a second close does nothing more
    child = CameraProcess()
    child.close()  # never started: it ends, reading no configs
    assert child._proc.poll() is not None
    with pytest.raises(CalibrationError, match="was closed"):
        child.start(IngestConfig(capture_dir=str(tmp_path)), DetectStageConfig(), "src")
    child = CameraProcess()
    child.start(IngestConfig(capture_dir=str(tmp_path / "nope")), DetectStageConfig(), "src")
    with pytest.raises(CalibrationError, match="started already"):
        child.start(IngestConfig(capture_dir=str(tmp_path / "nope")), DetectStageConfig(), "src")
    child.close()
    assert _camera_children() == []


def test_pipelined_chain_raises_a_front_error_and_stops() -> None:
    from radlog.stages.calibrate import ChainStage, MemMessage, _run_chain_pipelined

    class Boom:
        def on_message(self, m: Any) -> list[Any]:
            if m.log_time_ns == 3:
                raise InputError("bad frame 3")
            return []

        def finish(self) -> list[Any]:
            return []

    class Count:
        seen = 0

        def on_message(self, m: Any) -> list[Any]:
            Count.seen += 1
            return []

        def finish(self) -> list[Any]:
            return []

    source = (MemMessage(Topic.RADAR_ADC, i, None) for i in range(1000))
    stages = [
        ChainStage("a", Boom(), frozenset({Topic.RADAR_ADC})),
        ChainStage("b", Count(), frozenset({Topic.RADAR_ADC})),
    ]
    with pytest.raises(InputError, match="bad frame 3"):
        _run_chain_pipelined(source, stages, None, None, split=1)
    assert Count.seen == 3  # frames 0-2 went through; nothing after the error


def _chain_log(
    cap: Path, tmp: Path, camera_process: bool, name: str, ahead: bool = False, frame_stride: int = 1
) -> tuple[Any, list[tuple[str, int, bytes]]]:
    """calibrate with the built-in camera detector: (the JSON or the error text, the log's camera-side messages).

    ``ahead``: the camera process is made before the run (as the CLI does) and handed to it.
    """
    from radlog.models.discriminator import load_discriminator
    from radlog.stages.calibrate import CalibrateConfig, CameraProcess, detect_config_for, run_calibrate
    from radlog.stages.ingest import IngestConfig

    child = CameraProcess() if ahead else None

    cfg = CalibrateConfig(
        ingest=IngestConfig(capture_dir=str(cap), frame_stride=frame_stride),
        detect=detect_config_for("builtin", load_discriminator()),
        match=MATCH,
        camera_process=camera_process,
    )
    js, log = tmp / f"{name}.json", tmp / f"{name}.mcap"
    try:
        run_calibrate(cfg, json_path=str(js), output=str(log), quiet=True, camera_process=child)
        result: Any = json.loads(js.read_text())
    except CalibrationError as err:  # a 1 s capture may be degenerate: then both fail the same way
        result = str(err)
    if not log.exists():
        return result, []
    with open_log(str(log)) as r:
        camera = {Topic.CAMERA_IMAGE, Topic.CAMERA_DETECTIONS, Topic.CAMERA_ANNOTATIONS, Topic.CALIB_PAIRS}
        return result, [(m.topic, m.log_time_ns, m.data) for m in r.messages(topics=camera)]


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped discriminator weights")
def test_camera_process_gives_the_in_process_chain(piped: dict[str, Any], tmp_path: Path) -> None:
    """The camera half of detect in a child process: the same images, detections, pairs and result."""
    remote = _chain_log(piped["cap"], tmp_path, True, "remote")
    ahead = _chain_log(piped["cap"], tmp_path, True, "ahead", ahead=True)  # made before the run, as the CLI does
    local = _chain_log(piped["cap"], tmp_path, False, "local")
    assert sum(1 for t, _, _ in local[1] if t == Topic.CAMERA_DETECTIONS) == 30  # one per image of the 1 s capture
    assert remote == local
    assert ahead == local
    assert _camera_children() == []


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped discriminator weights")
def test_camera_process_keeps_the_frames_of_the_frame_stride(piped: dict[str, Any], tmp_path: Path) -> None:
    """With --frame-stride the child keeps the images the in-process chain keeps (it reads the radar's timing
    itself): the same images, detections, pairs and result."""
    remote = _chain_log(piped["cap"], tmp_path, True, "remote", frame_stride=2)
    local = _chain_log(piped["cap"], tmp_path, False, "local", frame_stride=2)
    assert sum(1 for t, _, _ in local[1] if t == Topic.CAMERA_DETECTIONS) == 15  # half the 1 s capture's images
    assert remote == local
    assert _camera_children() == []


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped discriminator weights")
def test_calibrate_with_a_frame_stride_equals_the_piped_stages_with_it(piped: dict[str, Any], tmp_path: Path) -> None:
    """``radlog ingest --frame-stride 2 | rad | detect | match`` gives the pairs calibrate --frame-stride 2 gives."""
    from radlog.stages.calibrate import CalibrateConfig, run_calibrate
    from radlog.stages.detect import run_detect
    from radlog.stages.ingest import IngestConfig, run_ingest
    from radlog.stages.match import run_match
    from radlog.stages.rad import RadStageConfig, run_rad

    ingest = IngestConfig(capture_dir=str(piped["cap"]), frame_stride=2)
    a, b, c, m = (tmp_path / f"{n}.mcap" for n in ("ingest", "rad", "detect", "match"))
    run_ingest(ingest, str(a), quiet=True)
    with open_log(str(a)) as r:
        msgs = list(r.messages(topics={Topic.RADAR_ADC, Topic.CAMERA_IMAGE}))
    assert [msg.decode().frame_index for msg in msgs if msg.topic == Topic.RADAR_ADC] == list(range(0, 30, 2))
    kept = {str(msg.log_time_ns) for msg in msgs if msg.topic == Topic.CAMERA_IMAGE}
    # the label boxes of the kept images only (import: refuses boxes of images it is not given)
    rows = Path(piped["detect"].camera_detector.removeprefix("import:")).read_text().splitlines()
    dets = tmp_path / "dets.csv"
    dets.write_text("\n".join([rows[0], *(r for r in rows[1:] if r.split(",")[0] in kept)]) + "\n")
    detect = replace(piped["detect"], camera_detector=f"import:{dets}")
    run_rad(RadStageConfig(), str(a), str(b), quiet=True)
    run_detect(detect, str(b), str(c), quiet=True)
    run_match(MATCH, str(c), str(m), quiet=True)
    cfg = CalibrateConfig(ingest=ingest, detect=detect, match=MATCH, solve=piped["solve"])
    log = tmp_path / "x.mcap"
    run_calibrate(cfg, json_path=str(tmp_path / "x.json"), output=str(log), quiet=True)
    piped_pairs = [p.SerializeToString() for p in _pairs(m)]
    assert piped_pairs and [p.SerializeToString() for p in _pairs(log)] == piped_pairs


def test_camera_process_error_is_the_in_process_error(piped: dict[str, Any], tmp_path: Path) -> None:
    """A frame that does not decode fails the run with the same error class and message, child process or not."""
    import shutil

    from radlog.errors import RadlogError

    cap = tmp_path / "cap"
    shutil.copytree(piped["cap"], cap)
    frames = sorted((cap / "camera").glob("*.jpg"))
    frames[5].write_bytes(b"not a jpeg")
    errors = []
    for camera_process in (True, False):
        with pytest.raises(RadlogError) as err:
            _chain_log(cap, tmp_path, camera_process, f"bad{camera_process}")
        errors.append((type(err.value), str(err.value)))
        assert not list(tmp_path.glob(f"bad{camera_process}.*"))  # nothing half-written
    assert errors[0] == errors[1]


def test_camera_process_wire_format_round_trips() -> None:
    """Records and configs cross the pipe as length-prefixed JSON + bytes (no pickle), and come back equal."""
    from radlog.radar.cfar import CfarParams
    from radlog.stages.camera_process import (
        Record,
        _from_dict,
        config_json,
        decode_record,
        encode_control,
        encode_record,
    )
    from radlog.stages.detect import DetectStageConfig
    from radlog.stages.ingest import IngestConfig

    rec = Record(
        17, 3, 5, Topic.CAMERA_IMAGE, b"\xff\xd8jpeg", [(Topic.CAMERA_DETECTIONS, 17, b"\x00d"), ("/x", 18, b"")]
    )
    assert decode_record(encode_record(rec)) == rec
    assert decode_record(encode_control("error", name="InputError", message="bad frame")) == {
        "kind": "error",
        "name": "InputError",
        "message": "bad frame",
    }
    with pytest.raises(ValueError, match="header"):
        decode_record(encode_record(rec) + b"extra")
    ingest = IngestConfig(capture_dir="/cap", start_time_ns=5, jpeg_quality=80)
    detect = DetectStageConfig(
        camera_detector="onnx:/m.onnx", cfar=CfarParams(threshold_db=11.5, max_range_m=float("inf"))
    )
    cfg = json.loads(config_json(ingest, detect, "src"))
    assert _from_dict(IngestConfig, cfg["ingest"]) == ingest
    assert _from_dict(DetectStageConfig, cfg["detect"]) == detect and cfg["source"] == "src"


def _online_options(command: str) -> set[str]:
    """The long option names of a radlog command that configure the online solve and its decalibration test."""
    import typer.main

    group = typer.main.get_command(app)
    cmd = group.commands[command]  # type: ignore[attr-defined]
    names = {opt for p in cmd.params for opt in getattr(p, "opts", []) if opt.startswith("--")}
    online = {"--online", "--window", "--step", "--detect-block", "--reference", "--nominal", "--online-test"}
    return {n for n in names if n in online or n.startswith(("--online-", "--glr-", "--cusum-"))}


def test_calibrate_takes_the_online_options_of_solve() -> None:
    """calibrate --online tests for decalibration as solve --online does: the same options, a nominal included."""
    assert _online_options("calibrate") == _online_options("solve")
    assert {"--reference", "--nominal", "--glr-clip", "--cusum-cap", "--detect-block"} <= _online_options("calibrate")


def test_calibrate_online_options_reach_the_chain(
    piped: dict[str, Any], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The CLI hands --nominal to the chain's ingest (its /tf_static) and the test's options to its solve stage."""
    import radlog.stages.calibrate as cal

    seen: list[Any] = []

    def fake_run(cfg: Any, **kwargs: Any) -> None:
        seen.append(cfg)

    monkeypatch.setattr(cal, "run_calibrate", fake_run)
    monkeypatch.setattr(cal, "print_summary", lambda run: None)
    nominal = str(piped["cap"] / "ground_truth.json")  # extrinsic.json keys: a stand-in for a user's nominal
    args = ["calibrate", str(piped["cap"]), "--json", str(tmp_path / "x.json"), "--no-camera-process", "--online"]
    res = CliRunner().invoke(app, [*args, "--window", "20s", "--step", "4s", "--detect-block", "1s",
                                   "--reference", "nominal", "--nominal", nominal, "--glr-clip", "block",
                                   "--glr-threshold", "30", "--glr-blocks", "3", "--online-statistic", "cusum",
                                   "--cusum-cap", "5"])  # fmt: skip
    assert res.exit_code == 0, res.output
    (cfg,) = seen
    assert cfg.ingest.nominal == nominal
    online = cfg.solve.online
    assert (online.window_s, online.step_s, online.block_s) == (20.0, 4.0, 1.0)
    assert (online.reference, online.glr_clip, online.glr_threshold, online.glr_blocks) == ("nominal", "block", 30, 3)
    assert (online.statistic, online.cusum_cap, online.test) == ("cusum", 5.0, "rotation")
    seen.clear()
    res = CliRunner().invoke(app, [*args[:-1], "--nominal", nominal])  # batch: the nominal is published only
    assert res.exit_code == 0, res.output
    assert seen[0].ingest.nominal == nominal and seen[0].solve.online is None


def test_calibrate_online_bad_options_are_exit_2_before_the_chain(tmp_path: Path) -> None:
    """A nominal reference without --nominal (a capture has no /tf_static), a bad duration or choice: exit 2 with one
    line, before any frame is read, nothing written."""
    out = tmp_path / "x.json"
    base = ["calibrate", str(tmp_path), "--json", str(out), "--online"]
    for extra, message in (
        (["--reference", "nominal"], "--reference nominal needs a nominal extrinsic: give --nominal"),
        (["--window", "soon"], "--window: cannot read duration 'soon'"),
        (["--reference", "yesterday"], "--reference must be 'running' or 'nominal'"),
        (["--glr-clip", "sometimes"], "--glr-clip"),
    ):
        res = CliRunner().invoke(app, [*base, *extra])
        assert res.exit_code == 2, (extra, res.output)
        assert message in res.stderr and len(res.stderr.strip().splitlines()) == 1
        assert not out.exists()
    assert _camera_children() == []


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped discriminator weights")
def test_calibrate_publishes_the_nominal_as_ingest_does(piped: dict[str, Any], tmp_path: Path) -> None:
    """With a nominal, the chain's log carries the /tf_static radlog ingest --nominal writes (what solve's
    --reference nominal reads), and the batch result does not change."""
    from radlog.stages.calibrate import CalibrateConfig, run_calibrate
    from radlog.stages.ingest import IngestConfig, run_ingest

    nominal = str(piped["cap"] / "ground_truth.json")
    ingested = tmp_path / "ingest.mcap"
    run_ingest(IngestConfig(capture_dir=str(piped["cap"]), nominal=nominal), str(ingested), quiet=True)
    with open_log(str(ingested)) as r:
        (want,) = [m.decode().SerializeToString() for m in r.messages(topics={Topic.TF_STATIC})]
    cfg = CalibrateConfig(
        ingest=IngestConfig(capture_dir=str(piped["cap"]), nominal=nominal),
        detect=piped["detect"],
        match=MATCH,
        solve=piped["solve"],
    )
    log, js = tmp_path / "x.mcap", tmp_path / "x.json"
    assert piped["json"] is not None, piped.get("error")  # the fixture's capture calibrates
    run_calibrate(cfg, json_path=str(js), output=str(log), quiet=True)
    with open_log(str(log)) as r:
        got = [m.decode().SerializeToString() for m in r.messages(topics={Topic.TF_STATIC})]
    assert got == [want]
    assert json.loads(js.read_text()) == piped["json"]


def test_frame_stride_auto_feeds_the_chain_what_stride_2_does_at_30_fps(piped: dict[str, Any]) -> None:
    """The simulated radar runs at 30 fps: auto resolves to 2, in the chain's source as in ``radlog ingest``."""
    from radlog.stages.calibrate import camera_slots, capture_messages
    from radlog.stages.ingest import IngestConfig, resolve_frame_stride

    auto, two = (IngestConfig(capture_dir=str(piped["cap"]), frame_stride=s) for s in (None, 2))
    assert resolve_frame_stride(auto).frame_stride == 2 and resolve_frame_stride(two) is two
    streams = [[(m.topic, m.log_time_ns) for m in capture_messages(c)] for c in (auto, two)]
    assert streams[0] == streams[1]
    assert camera_slots(auto) == camera_slots(two) is not None  # the camera process keeps the same images
