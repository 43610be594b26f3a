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
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

from radlog.errors import CalibrationError, ConfigError, InputError
from radlog.logio.stage import OutMessage
from radlog.logio.topics import FrameId, Topic
from radlog.stages.detect import DetectStage, DetectStageConfig
from radlog.stages.ingest import IngestConfig, resolve_frame_stride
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
    """2: the pipelined chain — reading + RAD, the detectors (the detect stage's prefetch, on batches of cubes) and
    the 3D-CNN features + matching + solving on three threads (same results; their Python-level work shares the
    interpreter lock); 1: the chain on one thread."""
    camera_process: bool = True
    """Run the camera half of detect (reading and decoding the images, the camera detector, the crop embedding)
    in a child process (:class:`CameraProcess`; same results), when the camera detector runs a network."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        self.ingest.validate()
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
    precomputed: tuple[OutMessage, ...] | None = None
    """What the detect stage makes of this message, already made elsewhere (calibrate's camera process)."""

    def decode(self) -> Any:
        """The protobuf message itself (no serialisation in between)."""
        return self.message


def capture_messages(
    config: IngestConfig, camera_stream: Callable[[], Iterator[tuple[int, int, int, MemMessage]]] | None = None
) -> Iterator[MemMessage]:
    """The messages ``radlog ingest`` would write for ``config``, in the same order, without writing them.

    The capture is checked now (InputError / ConfigError for a missing or bad capture, as ``run_ingest``
    raises them); the messages come as they are read.  ``camera_stream``: called when the first message is
    asked for, it gives the camera's messages as :func:`camera_messages` does, made elsewhere
    (:meth:`CameraProcess.messages`), instead of reading the frames here.
    """
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    from radlog.logio.timeconv import ns_to_timestamp
    from radlog.radar.adc_message import config_to_proto, encode_adc_frame
    from radlog.radar.dca1000 import DCA1000Reader, find_capture_files
    from radlog.radar.formats import load_radar_config
    from radlog.stages.ingest import (
        auto_frame_stride,
        capture_start_ns,
        frame_time_ns,
        load_nominal_extrinsic,
        radar_config_path,
        radar_slots,
    )

    cap = Path(config.capture_dir)
    if not cap.is_dir():
        raise InputError(f"{cap}: capture directory does not exist or is not a directory")
    config.validate()
    cfg_path = radar_config_path(config)
    if cfg_path is None or not any(cap.glob("*.bin")):
        raise InputError(f"{cap}: calibrate needs a DCA1000 capture (adc_data_Raw_0.bin) and its radar config")
    radar_cfg, source_format = load_radar_config(cfg_path)
    if config.frame_stride is None:
        config = replace(config, frame_stride=auto_frame_stride(radar_cfg.frame_period_s))
    reader = DCA1000Reader(find_capture_files(cap), radar_cfg, frames_per_read=config.frames_per_read)
    start_ns = capture_start_ns(config)
    if start_ns is None:
        raise InputError(
            f"{cap}: no capture start time (no DCA1000 record log adc_data_Raw_LogFile.csv); pass --start-time"
        )
    camera, intrinsics = _camera_source(config)
    nominal = load_nominal_extrinsic(config.nominal) if config.nominal else None

    def radar() -> Iterator[tuple[int, int, int, MemMessage]]:
        msg = config_to_proto(radar_cfg, start_ns, source=cfg_path.name, source_format=source_format)
        yield start_ns, 0, 0, MemMessage(Topic.RADAR_CONFIG, start_ns, msg)
        k = 0
        for frame in reader.frames():
            if frame.frame_index % config.stride:
                continue
            t = frame_time_ns(start_ns, frame.frame_index, radar_cfg.frame_period_s)
            adc = encode_adc_frame(frame.iq, t, frame.frame_index, stream_offset=frame.stream_offset)
            k += 1
            yield t, 2, k, MemMessage(Topic.RADAR_ADC, t, adc)

    def merged() -> Iterator[MemMessage]:
        wrote_tf = nominal is None
        if camera_stream is not None:
            images = camera_stream()
        else:
            slots = radar_slots(config, start_ns, radar_cfg.frame_period_s)
            images = camera_messages(config, camera, intrinsics, slots)
        for t_ns, _, _, m in heapq.merge(radar(), images, key=lambda e: (e[0], e[1])):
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


def camera_slots(config: IngestConfig) -> tuple[int, int] | None:
    """The radar slots of ``config.frame_stride`` (:func:`radlog.stages.ingest.radar_slots`) read from the
    capture's radar config and start time, for a process that reads only the camera (None for stride 1)."""
    from radlog.radar.formats import load_radar_config
    from radlog.stages.ingest import capture_start_ns, radar_config_path, radar_slots

    config = resolve_frame_stride(config)
    if config.stride == 1:
        return None
    cfg_path = radar_config_path(config)
    if cfg_path is None:
        return None
    radar_cfg, _ = load_radar_config(cfg_path)
    return radar_slots(config, capture_start_ns(config), radar_cfg.frame_period_s)


def _camera_source(config: IngestConfig) -> tuple[Any, Any]:
    """The capture's camera source and intrinsics (None when there are none), as ``radlog ingest`` finds them."""
    from radlog.vision.frames import discover_camera, discover_intrinsics, open_camera_source
    from radlog.vision.intrinsics import load_intrinsics

    cap = Path(config.capture_dir)
    camera = open_camera_source(config.camera) if config.camera else discover_camera(cap)
    if camera is None:
        raise InputError(f"{cap}: no camera frames or video")
    intr_path = Path(config.intrinsics) if config.intrinsics else discover_intrinsics(cap)
    return camera, (load_intrinsics(intr_path) if intr_path is not None else None)


def camera_messages(
    config: IngestConfig, camera: Any, intrinsics: Any, slots: tuple[int, int] | None = None
) -> Iterator[tuple[int, int, int, MemMessage]]:
    """``(t_ns, order, index, message)`` of the capture's /camera/calibration (first) and /camera/image messages.

    ``order`` ranks messages of equal time in :func:`capture_messages`'s merge (calibration 1, images 3).
    ``slots``: the radar slots of ``config.frame_stride`` (:func:`radlog.stages.ingest.radar_slots`), whose
    nearest frames are kept, as ``radlog ingest`` keeps them.
    """
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    from radlog.logio.timeconv import ns_to_timestamp
    from radlog.stages.ingest import strided_camera_frames
    from radlog.vision.frames import iter_camera_frames
    from radlog.vision.intrinsics import to_foxglove_calibration

    first = True
    frames = iter_camera_frames(camera, start_time_ns=config.camera_start_time_ns, jpeg_quality=config.jpeg_quality)
    for k, cf in enumerate(strided_camera_frames(frames, lambda f: f.t_ns, config, slots)):
        if first and intrinsics is not None:
            calib = to_foxglove_calibration(intrinsics, cf.t_ns)
            yield cf.t_ns, 1, -1, MemMessage(Topic.CAMERA_CALIBRATION, cf.t_ns, calib)
        first = False
        img = CompressedImage(
            timestamp=ns_to_timestamp(cf.t_ns), frame_id=FrameId.CAMERA, data=cf.data, format=cf.format
        )
        yield cf.t_ns, 3, k, MemMessage(Topic.CAMERA_IMAGE, cf.t_ns, img)


#: Camera messages held ahead of the chain (:mod:`radlog.stages.camera_process` is the child's side).
CAMERA_QUEUE: int = 64
_CHILD_GONE = "calibrate's camera process ended without a result"


def camera_process_wanted(camera_detector: str) -> bool:
    """Whether calibrate's camera half is worth a process of its own: a camera detector (by its name, as
    ``DetectStageConfig.camera_detector`` holds it) that runs a network."""
    return camera_detector != "none" and not camera_detector.startswith("import:")


class CameraProcess:
    """The camera half of calibrate's detect stage in a child process: image reading, decoding, the camera
    detector and the crop embedding run there, beside (not under) this process's interpreter lock.

    ``CameraProcess()`` starts the child, which imports its modules while the caller goes on; :meth:`start` then
    gives it its work.  :meth:`messages` gives the camera messages in :func:`camera_messages`'s form, each image
    carrying the detect outputs made for it (``MemMessage.precomputed``); :class:`_DetectWithCameraProcess` passes
    those on.  The outputs are those the detect stage makes in this process (the same code on the same bytes).  An error
    in the child is raised here as the same radlog error class; :meth:`close` ends the child.
    """

    def __init__(self) -> None:
        """Start the child.  It imports its modules (torch, OpenCV, the camera models) at once, then waits for
        :meth:`start`'s configs: a caller can start it before its own imports and model loading."""
        import os
        import subprocess
        from multiprocessing.connection import Connection

        # A fresh interpreter (python -m radlog.stages.camera_process), not multiprocessing's fork (this process
        # runs threads) or spawn (which re-runs the caller's main module: a script without a __main__ guard).
        from radlog.threads import single_threaded_env

        read_fd, write_fd = os.pipe()
        proc: subprocess.Popen[bytes] | None = None
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "radlog.stages.camera_process", str(write_fd)],
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                pass_fds=(write_fd,),
                env=single_threaded_env(),  # the two processes are the parallelism (radlog.threads)
            )
            os.close(write_fd)
            write_fd = -1
            if proc.stdin is None:  # not with stdin=PIPE
                raise CalibrationError("calibrate's camera process has no input pipe")
        except BaseException:  # e.g. Ctrl-C right now: the child must not outlive this
            if proc is not None:
                proc.kill()
                proc.wait()
            for fd in (read_fd, write_fd):
                if fd >= 0:
                    os.close(fd)
            raise
        self._proc = proc
        self._stdin = proc.stdin
        self._conn = Connection(read_fd, writable=False)
        self._closed = False

    def start(self, ingest: IngestConfig, detect: DetectStageConfig, source: str) -> None:
        """Send the child its work (once): the capture to read and the camera half of ``detect`` to run.

        Raises:
            CalibrationError: the child was started already, or closed.
        """
        from radlog.stages.camera_process import config_json

        if self._closed:
            raise CalibrationError("calibrate's camera process was closed")
        if self._stdin.closed:
            raise CalibrationError("calibrate's camera process was started already")
        try:
            self._stdin.write(config_json(ingest, detect, source))
            self._stdin.close()
        except OSError:  # the child died: reading its pipe reports it (_CHILD_GONE)
            pass

    def _records(self) -> Iterator[tuple[int, int, int, MemMessage]]:
        """The child's records, decoded, until its ``end`` (its ``error`` raised as the same radlog error)."""
        from radlog.stages.camera_process import decode_record

        while True:
            try:
                item = decode_record(self._conn.recv_bytes())
            except (EOFError, OSError) as err:
                raise CalibrationError(_CHILD_GONE) from err
            except ValueError as err:
                raise CalibrationError(f"{_CHILD_GONE}: {err}") from err
            if isinstance(item, dict):
                if item["kind"] == "end":
                    return
                raise _child_error(item.get("name", ""), item.get("message", ""))
            pre = tuple(OutMessage(ot, _decode(ot, op), ol) for ot, ol, op in item.outs)
            msg = MemMessage(item.topic, item.t_ns, _decode(item.topic, item.payload), precomputed=pre or None)
            yield item.t_ns, item.order, item.position, msg

    def messages(self) -> Iterator[tuple[int, int, int, MemMessage]]:
        """``(t_ns, order, index, message)`` of the camera, images with their detect outputs precomputed.

        A thread reads and decodes the pipe up to :data:`CAMERA_QUEUE` messages ahead, so that the child runs
        ahead of the chain.
        """
        from radlog.logio.stage import run_ahead

        return run_ahead(self._records(), CAMERA_QUEUE, "radlog-calibrate-camera-pipe")

    def close(self) -> None:
        """End the child (at once if it is still running) and the pipes; a second call does nothing more."""
        import subprocess

        self._closed = True
        try:
            self._stdin.close()  # not started: the child reads no configs and ends by itself
        except OSError:  # it has gone
            pass
        if self._proc.poll() is None:
            self._proc.terminate()
        try:
            self._proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._conn.close()


def _decode(topic: str, payload: bytes) -> Any:
    """A camera-side message of ``topic`` from its serialised bytes."""
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

    from radlog._proto.ImageDetections_pb2 import ImageDetections

    kinds: dict[str, Any] = {
        Topic.CAMERA_IMAGE: CompressedImage,
        Topic.CAMERA_CALIBRATION: CameraCalibration,
        Topic.CAMERA_DETECTIONS: ImageDetections,
        Topic.CAMERA_ANNOTATIONS: ImageAnnotations,
    }
    return kinds[topic].FromString(payload)


def _child_error(name: str, message: str) -> BaseException:
    """The radlog error the camera process raised (by class name; CalibrationError for anything else)."""
    from radlog import errors

    cls = getattr(errors, name, None)
    if isinstance(cls, type) and issubclass(cls, errors.RadlogError):
        return cls(message)
    return CalibrationError(f"calibrate's camera process failed: {name}: {message}")


class _DetectWithCameraProcess:
    """The detect stage with its camera outputs made by a :class:`CameraProcess` (radar work stays here)."""

    def __init__(self, detect: DetectStage) -> None:
        self.detect = detect

    def prefetch(self, message: Any) -> Any:
        """The detect stage's prefetch, for what is not made by the camera process."""
        return self.prefetch_batch([message])[0]

    def prefetch_batch(self, messages: Sequence[Any]) -> list[Any]:
        """The detect stage's batched prefetch of the messages that are not images (None for images)."""
        from radlog.logio.stage import batch_at

        return batch_at(messages, [m.topic != Topic.CAMERA_IMAGE for m in messages], self.detect.prefetch_batch)

    def complete_batch(self, prefetched: Sequence[Any]) -> list[Any]:
        """The detect stage's completion of the batch (its images' are None: the camera process made theirs)."""
        return self.detect.complete_batch(prefetched)

    def on_prefetched(self, message: Any, prefetched: Any) -> Iterable[OutMessage]:
        if message.topic == Topic.CAMERA_IMAGE:
            return self.on_message(message)
        return self.detect.on_prefetched(message, prefetched)

    def on_message(self, message: Any) -> Iterable[OutMessage]:
        pre = getattr(message, "precomputed", None)
        if message.topic == Topic.CAMERA_IMAGE and pre is not None:
            self.detect.images += 1
            self.detect.camera_detections += sum(
                len(o.message.detections) for o in pre if o.topic == Topic.CAMERA_DETECTIONS
            )
            return list(pre)
        if message.topic == Topic.CAMERA_IMAGE:  # an image the camera process found nothing to say about
            self.detect.images += 1
            return []
        return self.detect.on_message(message)

    def finish(self) -> Iterable[OutMessage]:
        return self.detect.finish()


def detect_config_for(camera_detector: str, discriminator: Any, **options: Any) -> DetectStageConfig:
    """The detect stage config whose embeddings are those ``discriminator`` was trained on.

    The radar side: the detector the discriminator was trained on (``radar_detector`` in ``options``
    overrides it); ``cfar-stats-v1`` needs ``radar_features="none"`` (the CFAR detector's own embedding), any
    other name the learned features (``auto``).  The camera side: the discriminator's image embedding.
    """
    radar_features = "none" if discriminator.radar_embedding.startswith("cfar-") else "auto"
    options.setdefault("radar_detector", discriminator.radar_detector)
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
    from radlog.interrupts import check

    keep = _keeper(sink)
    for m in source:
        check()  # a Ctrl-C that Python dropped (it landed in an import's callback) stops the run here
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


def _run_chain_pipelined(
    source: Iterable[MemMessage],
    stages: list[ChainStage],
    sink: Any | None,
    progress: Any | None,
    split: int,
    queue_size: int = 16,
) -> None:
    """:func:`_run_chain` on two threads: ``stages[:split]`` (with the source: reading, decoding, the RAD cube)
    feed ``stages[split:]`` (detection, matching, solving) through a bounded queue.  When the first stage of
    the second half is a :class:`~radlog.logio.stage.PrefetchingProcessor` (the detect stage), a third thread
    runs its ``prefetch`` (decoding, the detectors) between the two.

    The heavy work of each thread (torch, OpenCV, numpy) runs outside the GIL, so they overlap on a
    multi-core CPU.  Messages reach the second half in exactly the order :func:`_run_chain` gives them, so the
    results are the same.  An error on any side stops all and is raised here; so is Ctrl-C.
    """
    from contextlib import closing

    from radlog.interrupts import check
    from radlog.logio.stage import PREFETCH_BATCH, complete_pairs, run_ahead

    head, tail = stages[:split], stages[split:]
    first = tail[0] if tail else None
    prefetch = getattr(first.processor, "prefetch", None) if first is not None else None

    def front() -> Iterator[list[MemMessage]]:
        """What the first half makes of each source message (reading, RAD), a list per source message."""
        batch: list[MemMessage] = []
        for m in source:
            _push_from(0, [m], head, batch.append)
            if progress is not None and m.topic == Topic.RADAR_ADC:
                progress.advance()
            if batch:
                yield batch
                batch = []
        for level, st in enumerate(head):
            _push_from(level + 1, _mem(st.processor.finish()), head, batch.append)
        if batch:
            yield batch

    keep = _keeper(sink)
    batches = run_ahead(front(), queue_size, "radlog-calibrate-front")
    if first is None or not callable(prefetch):
        with closing(batches):  # on an error here, the front thread stops too
            for batch in batches:
                check()  # a Ctrl-C that Python dropped stops the run here (see radlog.interrupts)
                for m in batch:
                    _push_from(0, [m], tail, keep)
    else:
        consumes = first.consumes

        def prefetched() -> Iterator[list[tuple[MemMessage, Any]]]:
            # the front's batches, joined until they hold PREFETCH_BATCH consumed messages (e.g. the RAD stage's
            # 8 cubes and the images between them): the networks run once on each joined batch
            try:
                pending: list[MemMessage] = []
                consumed = 0
                for batch in batches:
                    pending.extend(batch)
                    consumed += sum(m.topic in consumes for m in batch)
                    if consumed >= PREFETCH_BATCH:
                        yield list(zip(pending, _prefetch_all(first, pending), strict=True))
                        pending, consumed = [], 0
                if pending:
                    yield list(zip(pending, _prefetch_all(first, pending), strict=True))
            finally:
                batches.close()  # closed by the thread that runs this generator: the front thread stops too

        complete = getattr(first.processor, "complete_batch", None)
        with closing(run_ahead(prefetched(), queue_size, "radlog-calibrate-prefetch")) as pairs:
            for items in pairs:
                check()  # a Ctrl-C that Python dropped stops the run here (see radlog.interrupts)
                items = complete_pairs(items, complete)  # the batch's second networks (the features), here
                for m, pre in items:  # the first tail stage's work on m was begun by the prefetch thread
                    _push_from(1, [m], tail, keep)
                    if m.topic in consumes:
                        _push_from(1, _mem(first.processor.on_prefetched(m, pre)), tail, keep)
    for level, st in enumerate(tail):
        _push_from(level + 1, _mem(st.processor.finish()), tail, keep)


def _prefetch_all(stage: ChainStage, msgs: list[MemMessage]) -> list[Any]:
    """The stage's prefetch of each of ``msgs`` (None for those it does not consume), in one
    ``prefetch_batch`` call where it has one (:class:`~radlog.logio.stage.BatchPrefetchingProcessor`)."""
    from radlog.logio.stage import batch_at

    batch_fn = getattr(stage.processor, "prefetch_batch", None)
    if not callable(batch_fn):

        def batch_fn(ms: list[MemMessage]) -> list[Any]:
            return [stage.processor.prefetch(m) for m in ms]

    return batch_at(msgs, [m.topic in stage.consumes for m in msgs], batch_fn)


def _complete_all(stage: ChainStage, msgs: list[MemMessage]) -> list[Any]:
    """:func:`_prefetch_all`, completed by the stage's ``complete_batch`` where it has one (the same thread)."""
    pre = _prefetch_all(stage, msgs)
    complete = getattr(stage.processor, "complete_batch", None)
    return complete(pre) if callable(complete) else pre


def _push_from(level: int, msgs: Iterable[MemMessage], stages: list[ChainStage], sink: Any | None) -> None:
    """Push ``msgs`` into ``stages[level:]``; what leaves the last stage goes to ``sink(message)``.

    A stage that prefetches in batches (the detect stage) gets the prefetch of all of ``msgs`` it consumes in
    one call first (e.g. the RAD stage's batch of cubes), then each message as usual: the same results as
    message by message (:class:`~radlog.logio.stage.BatchPrefetchingProcessor`).
    """
    msgs = list(msgs)
    if level == len(stages):
        if sink is not None:
            for m in msgs:
                sink(m)
        return
    st = stages[level]
    batched = callable(getattr(st.processor, "prefetch_batch", None)) and (
        sum(m.topic in st.consumes for m in msgs) > 1
    )
    pre = _complete_all(st, msgs) if batched else None
    for i, m in enumerate(msgs):
        _push_from(level + 1, [m], stages, sink)
        if m.topic in st.consumes:
            outs = st.processor.on_prefetched(m, pre[i]) if pre is not None else st.processor.on_message(m)
            _push_from(level + 1, _mem(outs), stages, sink)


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
    camera_process: CameraProcess | None = None,
) -> CalibrateRun:
    """Run the whole chain on ``config.ingest.capture_dir``; writes ``json_path`` (and ``output``, ``ros_yaml``).

    ``labels``: a labels.jsonl to score the matches against (scoring only).  ``camera_process``: a
    :class:`CameraProcess` the caller made ahead, so that the child's imports overlap the caller's; this run
    starts it if the config wants a camera process, and closes it in any case.  Without one, a run that wants a
    camera process makes its own.
    """
    from radlog.progress import Progress
    from radlog.stages import detect as detect_stage
    from radlog.stages import match as match_stage
    from radlog.stages import rad as rad_stage
    from radlog.stages import solve as solve_stage
    from radlog.stages.solve import _check_output_dir, write_side_outputs
    from radlog.threads import single_threaded_blas

    t0 = time.monotonic()
    camera_proc: CameraProcess | None = camera_process
    try:
        config.validate()
        # --frame-stride auto, from the capture's radar config: the camera process and the metadata get the result
        config = replace(config, ingest=resolve_frame_stride(config.ingest))
        for path, what in ((output, "output log"), (json_path, "extrinsic JSON"), (ros_yaml, "ROS YAML")):
            _check_output_dir(path, what)
        src = str(config.ingest.capture_dir)

        def remote_camera() -> Iterator[tuple[int, int, int, MemMessage]]:
            if camera_proc is None:
                raise CalibrationError("calibrate's camera process is not running")
            return camera_proc.messages()

        use_process = config.camera_process and camera_process_wanted(config.detect.camera_detector)
        if not use_process and camera_proc is not None:
            camera_proc.close()
            camera_proc = None
        # checks the capture before the stages load their models
        messages = capture_messages(config.ingest, remote_camera if use_process else None)
        lab = Path(labels) if labels is not None else None
        if lab is not None and not lab.is_file():
            raise InputError(f"{lab}: labels file does not exist")

        def run_chain(source: Iterable[MemMessage], chain: list[ChainStage], sink: Any | None, progress: Any) -> None:
            if config.threads >= 2:
                _run_chain_pipelined(source, chain, sink, progress, split=1)  # ingest + rad | detect + match + solve
            else:
                _run_chain(source, chain, sink, progress)

        if use_process:  # first: its start (torch, the camera models) overlaps this process's model loading
            if camera_proc is None:
                camera_proc = CameraProcess()
            camera_proc.start(config.ingest, config.detect, src)
        rad = rad_stage.RadStage(config.rad, src, in_memory=True)  # /radar/rad is never written here (HEAVY_TOPICS)
        engine, scorer = match_stage.make_engine(config.match, src, lab)
        solver = solve_stage._LogCollector(src, config.solve, None, None)
        detect = detect_stage.DetectStage(config.detect, src)
        stages = [
            ChainStage("rad", rad, rad_stage.SPEC.consumes),
            ChainStage(
                "detect", _DetectWithCameraProcess(detect) if use_process else detect, detect_stage.SPEC.consumes
            ),
            ChainStage("match", engine, match_stage.SPEC.consumes),
            ChainStage("solve", solver, solve_stage.SPEC.consumes),
        ]
        with single_threaded_blas(), Progress(None, "calibrate", unit="frames", quiet=quiet) as progress:
            if output is not None:
                from radlog.logio.writer import open_output

                with open_output(output, stage="calibrate", config=config, inputs=[src]) as writer:
                    run_chain(messages, stages, lambda m: writer.write(m.topic, m.message, m.log_time_ns), progress)
            else:
                run_chain(messages, stages, None, progress)
    finally:
        if camera_proc is not None:
            camera_proc.close()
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
