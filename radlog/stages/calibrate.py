"""``radlog calibrate``: ingest → rad → detect → match → solve in one streaming process.

The capture directory is read as ``radlog ingest`` reads it (the same messages: /radar/config, /radar/adc,
/camera/calibration, /camera/image [, /tf_static], merged in time order), but nothing is written in between:
each message is handed, in memory, to the stage processors in turn (:class:`~radlog.stages.rad.RadStage`,
:class:`~radlog.stages.detect.DetectStage`, :class:`~radlog.stages.match.MatchEngine`, the solve stage's
collector), each seeing the messages of its consumed topics in the order the piped stages would read them
from their input file (a consumed message first, then what the upstream stage made of it).  The result is
the one ``radlog ingest | radlog rad | radlog detect | radlog match | radlog solve`` gives (a test checks).

With ``-o``, the output log holds everything but the heavy /radar/adc and /radar/rad channels (/radar/config,
/camera/*, /radar/detections, /radar/points, /radar/range_azimuth, /calib/*), and records this stage's
provenance.
"""

from __future__ import annotations

import heapq
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from radlog.errors import CalibrationError, ConfigError, InputError
from radlog.logio.stage import OutMessage
from radlog.logio.topics import FrameId, Topic
from radlog.stages.detect import DetectStageConfig
from radlog.stages.ingest import IngestConfig
from radlog.stages.match import MatchStageConfig
from radlog.stages.rad import RadStageConfig
from radlog.stages.solve import SolveStageConfig

#: Channels not written to calibrate's output log (heavy; the chain consumes them in memory).
HEAVY_TOPICS: frozenset[str] = frozenset({Topic.RADAR_ADC, Topic.RADAR_RAD})


def default_solve_config() -> SolveStageConfig:
    """The solver settings of ``radlog calibrate``: every matched pair is used (``sampling="all"``).

    Matched pairs cluster on the few moving objects of a scene, so the paper's block sampling would thin a
    minute's ~1000 pairs to a dozen or so; ``--sampling blocks`` still selects it.
    """
    from dataclasses import replace

    from radlog.geometry.pnp import SolverConfig

    return SolveStageConfig(solver=replace(SolverConfig(), sampling="all"))


@dataclass(frozen=True)
class CalibrateConfig:
    """Resolved configuration of ``radlog calibrate``: one config per chained stage."""

    ingest: IngestConfig
    """Where the capture is and how to read it."""
    rad: RadStageConfig = field(default_factory=RadStageConfig)
    """The DSP chain."""
    detect: DetectStageConfig = field(default_factory=DetectStageConfig)
    """Radar and camera detectors (the camera detector must not be ``none``)."""
    match: MatchStageConfig = field(default_factory=MatchStageConfig)
    """Matching."""
    solve: SolveStageConfig = field(default_factory=default_solve_config)
    """Solver (batch or online); by default every matched pair is used (:func:`default_solve_config`)."""
    threads: int = 2
    """Pipeline threads: 2 runs reading + RAD on one thread and detection + matching + solving on another (same
    results; 1.2x faster on 2 cores, the Python-level work of both halves shares the interpreter lock); 1 runs the
    chain on one thread."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        self.rad.validate()
        self.detect.validate()
        if self.detect.camera_detector == "none":
            raise ConfigError("calibrate needs camera detections: pass --camera-detector (e.g. import:PATH)")
        self.match.validate()
        self.solve.validate()
        if self.threads not in (1, 2):
            raise ConfigError(f"--threads must be 1 or 2, got {self.threads}")


@dataclass(frozen=True)
class MemMessage:
    """A message passed in memory between chained stages (the part of LogMessage the processors use)."""

    topic: str
    log_time_ns: int
    message: Any
    publish_time_ns: int = 0

    def decode(self) -> Any:
        """The protobuf message itself (no serialisation in between)."""
        return self.message


def capture_messages(config: IngestConfig) -> Iterator[MemMessage]:
    """The messages ``radlog ingest`` would write for ``config``, in the same order, without writing them.

    The capture is checked now (InputError / ConfigError for a missing or bad capture, as ``run_ingest``
    raises them); the messages come as they are read.
    """
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    from radlog.logio.timeconv import ns_to_timestamp
    from radlog.radar.adc_message import config_to_proto, encode_adc_frame
    from radlog.radar.dca1000 import DCA1000Reader, find_capture_files, read_capture_start_time
    from radlog.radar.formats import find_radar_config, load_radar_config
    from radlog.stages.ingest import frame_time_ns, load_nominal_extrinsic
    from radlog.vision.frames import discover_camera, discover_intrinsics, iter_camera_frames, open_camera_source
    from radlog.vision.intrinsics import load_intrinsics, to_foxglove_calibration

    cap = Path(config.capture_dir)
    if not cap.is_dir():
        raise InputError(f"{cap}: capture directory does not exist or is not a directory")
    cfg_path = Path(config.radar_config) if config.radar_config else find_radar_config(cap)
    if cfg_path is None or not any(cap.glob("*.bin")):
        raise InputError(f"{cap}: calibrate needs a DCA1000 capture (adc_data_Raw_0.bin) and its radar config")
    radar_cfg, source_format = load_radar_config(cfg_path)
    reader = DCA1000Reader(find_capture_files(cap), radar_cfg, frames_per_read=config.frames_per_read)
    start_ns = config.start_time_ns if config.start_time_ns is not None else read_capture_start_time(cap)
    if start_ns is None:
        raise InputError(
            f"{cap}: no capture start time (no DCA1000 record log adc_data_Raw_LogFile.csv); pass --start-time"
        )
    camera = open_camera_source(config.camera) if config.camera else discover_camera(cap)
    if camera is None:
        raise InputError(f"{cap}: no camera frames or video")
    intr_path = Path(config.intrinsics) if config.intrinsics else discover_intrinsics(cap)
    intrinsics = load_intrinsics(intr_path) if intr_path is not None else None
    nominal = load_nominal_extrinsic(config.nominal) if config.nominal else None

    def radar() -> Iterator[tuple[int, int, int, MemMessage]]:
        msg = config_to_proto(radar_cfg, start_ns, source=cfg_path.name, source_format=source_format)
        yield start_ns, 0, 0, MemMessage(Topic.RADAR_CONFIG, start_ns, msg)
        for k, frame in enumerate(reader.frames()):
            t = frame_time_ns(start_ns, frame.frame_index, radar_cfg.frame_period_s)
            adc = encode_adc_frame(frame.iq, t, frame.frame_index, stream_offset=frame.stream_offset)
            yield t, 2, k + 1, MemMessage(Topic.RADAR_ADC, t, adc)

    def images() -> Iterator[tuple[int, int, int, MemMessage]]:
        first = True
        for k, cf in enumerate(
            iter_camera_frames(camera, start_time_ns=config.camera_start_time_ns, jpeg_quality=config.jpeg_quality)
        ):
            if first and intrinsics is not None:
                yield (
                    cf.t_ns,
                    1,
                    -1,
                    MemMessage(Topic.CAMERA_CALIBRATION, cf.t_ns, to_foxglove_calibration(intrinsics, cf.t_ns)),
                )
            first = False
            img = CompressedImage(
                timestamp=ns_to_timestamp(cf.t_ns), frame_id=FrameId.CAMERA, data=cf.data, format=cf.format
            )
            yield cf.t_ns, 3, k, MemMessage(Topic.CAMERA_IMAGE, cf.t_ns, img)

    def merged() -> Iterator[MemMessage]:
        wrote_tf = nominal is None
        for t_ns, _, _, m in heapq.merge(radar(), images(), key=lambda e: (e[0], e[1])):
            if not wrote_tf and nominal is not None:
                (tx, ty, tz), (qx, qy, qz, qw) = nominal
                tf = FrameTransform(
                    timestamp=ns_to_timestamp(t_ns), parent_frame_id=FrameId.CAMERA, child_frame_id=FrameId.RADAR
                )
                tf.translation.x, tf.translation.y, tf.translation.z = tx, ty, tz
                tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = qx, qy, qz, qw
                yield MemMessage(Topic.TF_STATIC, t_ns, tf)
                wrote_tf = True
            yield m

    return merged()


def detect_config_for(camera_detector: str, discriminator: Any, **options: Any) -> DetectStageConfig:
    """The detect stage config whose embeddings are those ``discriminator`` was trained on.

    The radar side: ``cfar-stats-v1`` needs ``radar_features="none"`` (the CFAR detector's own embedding), any
    other name the learned features (``auto``).  The camera side: the discriminator's image embedding.
    """
    radar_features = "none" if discriminator.radar_embedding.startswith("cfar-") else "auto"
    return DetectStageConfig(
        camera_detector=camera_detector,
        radar_features=radar_features,
        camera_embedding=discriminator.image_embedding,
        **options,
    )


class ChainStage(NamedTuple):
    """One processor in the chain and the topics it consumes."""

    name: str
    processor: Any
    consumes: frozenset[str]


class CalibrateRun(NamedTuple):
    """What :func:`run_calibrate` did."""

    outcome: Any
    """The solve stage's :class:`~radlog.stages.solve.SolveOutcome`."""
    match: Any
    """The :class:`~radlog.stages.match.MatchEngine` (counts, pairs)."""
    score: Any
    """:class:`~radlog.stages.match.MatchScore` when labels were given, else None."""
    radar_frames: int
    """Radar frames processed."""
    elapsed_s: float
    """Wall time of the run (s)."""


def _run_chain(source: Iterable[MemMessage], stages: list[ChainStage], sink: Any | None, progress: Any | None) -> None:
    """Push every source message through the stages; ``sink(message)`` gets what is kept (not the heavy topics)."""
    keep = _keeper(sink)
    for m in source:
        _push_from(0, [m], stages, keep)
        if progress is not None and m.topic == Topic.RADAR_ADC:
            progress.advance()
    for level, st in enumerate(stages):
        _push_from(level + 1, _mem(st.processor.finish()), stages, keep)


def _keeper(sink: Any | None) -> Any | None:
    """``sink`` restricted to the topics calibrate keeps (:data:`HEAVY_TOPICS` are dropped)."""
    if sink is None:
        return None

    def keep(m: MemMessage) -> None:
        if m.topic not in HEAVY_TOPICS:
            sink(m)

    return keep


_END = object()
"""Marks the end of the producer's stream in :func:`_run_chain_pipelined`."""


class _Failed(NamedTuple):
    error: BaseException


def _run_chain_pipelined(
    source: Iterable[MemMessage],
    stages: list[ChainStage],
    sink: Any | None,
    progress: Any | None,
    split: int,
    queue_size: int = 16,
) -> None:
    """:func:`_run_chain` on two threads: ``stages[:split]`` (with the source: reading, decoding, the RAD cube)
    feed ``stages[split:]`` (detection, matching, solving) through a bounded queue.

    The heavy work of both halves (torch, OpenCV, numpy) runs outside the GIL, so the halves overlap on a
    multi-core CPU.  Messages reach the second half in exactly the order :func:`_run_chain` gives them, so the
    results are the same.  An error on either side stops both and is raised here; so is Ctrl-C.
    """
    import queue
    import threading

    q: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
    stop = threading.Event()
    head, tail = stages[:split], stages[split:]

    def put(item: Any) -> None:
        while not stop.is_set():
            try:
                q.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def produce() -> None:
        try:
            batch: list[MemMessage] = []

            def collect(m: MemMessage) -> None:
                batch.append(m)

            for m in source:
                if stop.is_set():
                    return
                _push_from(0, [m], head, collect)
                if progress is not None and m.topic == Topic.RADAR_ADC:
                    progress.advance()
                if batch:
                    put(list(batch))
                    batch.clear()
            for level, st in enumerate(head):
                _push_from(level + 1, _mem(st.processor.finish()), head, collect)
            if batch:
                put(list(batch))
            put(_END)
        except BaseException as err:  # handed to the consumer, which raises it
            put(_Failed(err))

    keep = _keeper(sink)
    worker = threading.Thread(target=produce, name="radlog-calibrate-front", daemon=True)
    worker.start()
    try:
        while True:
            try:
                item = q.get(timeout=0.5)
            except queue.Empty:
                if not worker.is_alive():
                    raise CalibrationError("the reading thread of calibrate stopped without a result") from None
                continue
            if item is _END:
                break
            if isinstance(item, _Failed):
                raise item.error
            for m in item:
                _push_from(0, [m], tail, keep)
        for level, st in enumerate(tail):
            _push_from(level + 1, _mem(st.processor.finish()), tail, keep)
    finally:
        stop.set()
        worker.join(timeout=5.0)


def _push_from(level: int, msgs: Iterable[MemMessage], stages: list[ChainStage], sink: Any | None) -> None:
    """Push ``msgs`` into ``stages[level:]``; what leaves the last stage goes to ``sink(message)``."""
    for m in msgs:
        if level == len(stages):
            if sink is not None:
                sink(m)
            continue
        st = stages[level]
        _push_from(level + 1, [m], stages, sink)
        if m.topic in st.consumes:
            _push_from(level + 1, _mem(st.processor.on_message(m)), stages, sink)


def _mem(outs: Iterable[OutMessage]) -> list[MemMessage]:
    return [MemMessage(o.topic, o.log_time_ns, o.message) for o in outs]


def run_calibrate(
    config: CalibrateConfig,
    *,
    json_path: str | None,
    output: str | None = None,
    ros_yaml: str | None = None,
    labels: str | None = None,
    quiet: bool | None = None,
) -> CalibrateRun:
    """Run the whole chain on ``config.ingest.capture_dir``; writes ``json_path`` (and ``output``, ``ros_yaml``).

    ``labels``: a labels.jsonl to score the matches against (scoring only).
    """
    from radlog.progress import Progress
    from radlog.stages import detect as detect_stage
    from radlog.stages import match as match_stage
    from radlog.stages import rad as rad_stage
    from radlog.stages import solve as solve_stage
    from radlog.stages.solve import _check_output_dir, write_side_outputs

    t0 = time.monotonic()
    config.validate()
    for path, what in ((output, "output log"), (json_path, "extrinsic JSON"), (ros_yaml, "ROS YAML")):
        _check_output_dir(path, what)
    src = str(config.ingest.capture_dir)
    messages = capture_messages(config.ingest)  # checks the capture before the stages load their models
    lab = Path(labels) if labels is not None else None
    if lab is not None and not lab.is_file():
        raise InputError(f"{lab}: labels file does not exist")
    rad = rad_stage.RadStage(config.rad, src)
    engine, scorer = match_stage.make_engine(config.match, src, lab)
    solver = solve_stage._LogCollector(src, config.solve, None, None)
    stages = [
        ChainStage("rad", rad, rad_stage.SPEC.consumes),
        ChainStage("detect", detect_stage.DetectStage(config.detect, src), detect_stage.SPEC.consumes),
        ChainStage("match", engine, match_stage.SPEC.consumes),
        ChainStage("solve", solver, solve_stage.SPEC.consumes),
    ]

    def run_chain(source: Iterable[MemMessage], chain: list[ChainStage], sink: Any | None, progress: Any) -> None:
        if config.threads >= 2:
            _run_chain_pipelined(source, chain, sink, progress, split=1)  # ingest + rad | detect + match + solve
        else:
            _run_chain(source, chain, sink, progress)

    with Progress(None, "calibrate", unit="frames", quiet=quiet) as progress:
        if output is not None:
            from radlog.logio.writer import open_output

            with open_output(output, stage="calibrate", config=config, inputs=[src]) as writer:
                run_chain(messages, stages, lambda m: writer.write(m.topic, m.message, m.log_time_ns), progress)
        else:
            run_chain(messages, stages, None, progress)
    if solver.outcome is None:
        raise CalibrationError(f"{src}: no result")
    write_side_outputs(solver.outcome, json_path, ros_yaml)
    score = scorer.score(engine.emitted) if scorer is not None else None
    return CalibrateRun(solver.outcome, engine, score, rad.frames_out, time.monotonic() - t0)


def print_summary(run: CalibrateRun) -> None:
    """Match and solve summaries, and the wall time, on stderr."""
    from radlog.stages.match import MatchRun, format_summary
    from radlog.stages.solve import format_summary as solve_summary

    print(format_summary(MatchRun(run.match, run.score)), file=sys.stderr)
    print(solve_summary(run.outcome), file=sys.stderr)
    print(f"calibrate: {run.radar_frames} radar frames in {run.elapsed_s:.1f} s", file=sys.stderr)


__all__ = [
    "HEAVY_TOPICS",
    "CalibrateConfig",
    "CalibrateRun",
    "MemMessage",
    "capture_messages",
    "default_solve_config",
    "detect_config_for",
    "print_summary",
    "run_calibrate",
]
