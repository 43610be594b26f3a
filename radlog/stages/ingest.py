"""The ``ingest`` stage: a capture directory (what real sensors write) -> an MCAP log.

Output channels (DESIGN.md):

* ``/radar/config`` (radlog.RadarConfig) once, at the first radar frame's time;
* ``/radar/adc`` (radlog.RadarAdcFrame), one per DCA1000 frame, frame ``k`` at ``start + k * period``;
* ``/camera/image`` (foxglove.CompressedImage, frame_id ``camera``): JPEG/PNG bytes passed through;
* ``/camera/calibration`` (foxglove.CameraCalibration) once, at the first image's time;
* ``/tf_static`` (foxglove.FrameTransform, parent ``camera``, child ``radar``) from ``--nominal``.

Radar and camera messages are merged by time while streaming (memory does not grow with the
capture).  A radar-only or camera-only capture is fine.  The radar start time comes from the
``start_time_ns`` option or the DCA1000 record log's "Capture start time"; without either the
stage refuses to guess.
"""

from __future__ import annotations

import heapq
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TypeVar

from radlog.errors import ConfigError, InputError, OutputError
from radlog.logio.stage import run_ahead

_T = TypeVar("_T")

#: Chunk compressions the writer offers.
COMPRESSIONS: tuple[str, ...] = ("zstd", "lz4", "none")


@dataclass(frozen=True)
class IngestConfig:
    """Resolved configuration of one ``radlog ingest`` run (recorded as provenance)."""

    capture_dir: str
    """The capture directory."""
    radar_config: str | None = None
    """Radar config file (``*.mmwave.json`` or ``*.cfg``); None: discovered in the capture directory."""
    camera: str | None = None
    """Camera source (a folder of frames or a video file); None: discovered in the capture directory."""
    intrinsics: str | None = None
    """Camera intrinsics (ROS camera_info or OpenCV YAML); None: discovered in the capture directory."""
    nominal: str | None = None
    """A nominal extrinsic (DESIGN.md extrinsic.json) to publish on /tf_static; None: no /tf_static."""
    start_time_ns: int | None = None
    """Radar capture start (time of frame 0), ns since the Unix epoch; None: from the DCA1000 record log."""
    camera_start_time_ns: int | None = None
    """Time of the first video frame, for a video without a timestamps file (ns since the Unix epoch)."""
    compression: str = "zstd"
    """MCAP chunk compression: zstd, lz4 or none."""
    frames_per_read: int = 8
    """DCA1000 frames read and reorganised per batch (memory: this many frames)."""
    jpeg_quality: int = 95
    """JPEG quality where a video's frames must be encoded (non-MJPEG codecs)."""
    frame_stride: int | None = 1
    """Keep every Nth radar frame (frame indices 0, N, 2N, …) and, of the camera frames, the one nearest each
    kept radar frame's time (:func:`nearest_per_slot`; without radar, every Nth camera frame): 1/N of the
    downstream work.  1 (the default): every frame.  None (``--frame-stride auto``): the smallest N that keeps at
    most :data:`AUTO_MAX_FRAME_RATE_HZ` radar frames a second (:func:`auto_frame_stride`: 2 for a 30 fps radar,
    1 for 10-15 fps or without radar), for fleets of mixed radar rates; resolved from the capture's radar
    config (:func:`resolve_frame_stride`) before anything is read, and the output's metadata holds the result."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        check_frame_stride(self.frame_stride)

    @property
    def stride(self) -> int:
        """The frame stride, once :func:`resolve_frame_stride` has resolved ``auto`` (ConfigError before)."""
        if self.frame_stride is None:
            raise ConfigError("--frame-stride auto is not resolved yet (radlog.stages.ingest.resolve_frame_stride)")
        return self.frame_stride


AUTO_MAX_FRAME_RATE_HZ = 15.0
"""``--frame-stride auto`` keeps at most this many radar frames a second.  Calibration gains little from more:
at 30 fps, successive frames see the same objects a few centimetres apart and their pairs' errors are mostly
shared (the solver's per-object offsets); on the parking-lot benchmark every other frame is as accurate, in
about half the time (README, ``pipelines/bench_calib.py --frame-stride 2``)."""


def check_frame_stride(value: object) -> None:
    """Raise :class:`ConfigError` unless ``value`` is None (auto) or a whole number >= 1 (``--frame-stride``)."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"--frame-stride must be 'auto' or a whole number >= 1, got {value!r}")


def parse_frame_stride(text: str) -> int | None:
    """``--frame-stride``'s value: ``auto`` (None) or a whole number >= 1 (ConfigError otherwise)."""
    if text.strip().lower() == "auto":
        return None
    try:
        value = int(text)
    except ValueError:
        raise ConfigError(f"--frame-stride must be 'auto' or a whole number >= 1, got {text!r}") from None
    check_frame_stride(value)
    return value


def auto_frame_stride(frame_period_s: float | None) -> int:
    """The smallest stride that keeps at most :data:`AUTO_MAX_FRAME_RATE_HZ` frames a second of a radar whose
    frames are ``frame_period_s`` apart (1 without a radar: None or not positive)."""
    if frame_period_s is None or not math.isfinite(frame_period_s) or frame_period_s <= 0:
        return 1
    return max(1, math.ceil(1.0 / (frame_period_s * AUTO_MAX_FRAME_RATE_HZ) - 1e-9))


def resolve_frame_stride(config: IngestConfig) -> IngestConfig:
    """``config`` with ``frame_stride`` auto (None) replaced by :func:`auto_frame_stride` of the capture's radar
    (its radar config, found as :func:`radar_config_path` finds it); ``config`` itself when already set.

    Raises:
        ConfigError: the radar config cannot be read.
    """
    if config.frame_stride is not None:
        return config
    from radlog.radar.formats import load_radar_config

    cfg_path = radar_config_path(config)
    period = load_radar_config(cfg_path)[0].frame_period_s if cfg_path is not None else None
    return replace(config, frame_stride=auto_frame_stride(period))


@dataclass(frozen=True)
class IngestSummary:
    """What an ingest run wrote."""

    radar_frames: int
    """/radar/adc messages."""
    camera_frames: int
    """/camera/image messages."""
    adc_bytes: int
    """DCA1000 bytes ingested (whole frames)."""
    dropped_bytes: int
    """Bytes of a dropped partial last frame."""
    elapsed_s: float
    """Wall time of the run (s)."""
    output_bytes: int
    """Bytes written to the output."""


def parse_time_ns(text: str, what: str = "--start-time") -> int:
    """A time given on the command line -> ns since the Unix epoch.

    Accepts an integer (ns since the epoch) or ISO 8601 (``2026-12-13T04:00:49.5Z``; a time without
    a zone is UTC; up to nine fractional digits are kept exactly).

    Raises:
        InputError: neither form.
    """
    s = text.strip()
    if s.lstrip("+-").isdigit():
        return int(s)
    frac_ns = 0
    core = s
    if "." in s:
        head, _, rest = s.partition(".")
        digits = ""
        for ch in rest:
            if ch.isdigit():
                digits += ch
            else:
                break
        if digits:
            frac_ns = int(digits[:9].ljust(9, "0"))
            core = head + rest[len(digits) :]
    if core.endswith(("Z", "z")):
        core = core[:-1] + "+00:00"
    try:
        dt = datetime.fromisoformat(core)
    except ValueError:
        raise InputError(f"{what}: {text!r} is neither ns since the epoch nor an ISO 8601 time") from None
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=timezone.utc)
    delta = dt - datetime(1970, 1, 1, tzinfo=timezone.utc)
    return (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + frac_ns


def rotation_matrix_to_quaternion_xyzw(r: Any) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a 3x3 rotation matrix (Shepperd's method, w >= 0)."""
    import numpy as np

    m = np.asarray(r, dtype=np.float64)
    tr = float(m[0, 0] + m[1, 1] + m[2, 2])
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s)
    v = np.asarray(q, dtype=np.float64)
    v /= np.linalg.norm(v)
    if v[3] < 0:
        v = -v
    return (float(v[0]), float(v[1]), float(v[2]), float(v[3]))


def load_nominal_extrinsic(path: str | Path) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """``(translation_m, quaternion_xyzw)`` of T_camera_radar from a DESIGN.md ``extrinsic.json``.

    Uses ``rotation_matrix`` (3x3, rows) when present, else ``quaternion_xyzw``; ``translation_m`` [3].

    Raises:
        ConfigError: unreadable or invalid JSON, wrong frames, a matrix that is not a 3x3 rotation.
    """
    import numpy as np

    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise ConfigError(f"{p}: nominal extrinsic does not exist") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot read nominal extrinsic ({err})") from err
    except json.JSONDecodeError as err:
        raise ConfigError(f"{p}: not valid JSON ({err.msg} at line {err.lineno})") from err
    if not isinstance(doc, dict):
        raise ConfigError(f"{p}: expected a JSON object")
    for key, want in (("parent_frame", "camera"), ("child_frame", "radar")):
        if key in doc and doc[key] != want:
            raise ConfigError(f"{p}: {key} is {doc[key]!r}; radlog's extrinsic is T_camera_radar ({want!r})")
    try:
        t = np.asarray(doc["translation_m"], dtype=np.float64)
    except KeyError:
        raise ConfigError(f"{p}: translation_m: missing") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{p}: translation_m: expected 3 numbers") from None
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ConfigError(f"{p}: translation_m: expected 3 finite numbers, got shape {list(t.shape)}")
    if "rotation_matrix" in doc:
        try:
            r = np.asarray(doc["rotation_matrix"], dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(f"{p}: rotation_matrix: expected a 3x3 array of numbers") from None
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise ConfigError(f"{p}: rotation_matrix: expected 3x3, got shape {list(r.shape)}")
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
            raise ConfigError(f"{p}: rotation_matrix is not a rotation (not orthonormal with det +1)")
        q = rotation_matrix_to_quaternion_xyzw(r)
    elif "quaternion_xyzw" in doc:
        try:
            qa = np.asarray(doc["quaternion_xyzw"], dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(f"{p}: quaternion_xyzw: expected 4 numbers") from None
        n = float(np.linalg.norm(qa)) if qa.shape == (4,) else 0.0
        if qa.shape != (4,) or not math.isfinite(n) or abs(n - 1.0) > 1e-3:
            raise ConfigError(f"{p}: quaternion_xyzw: expected a unit quaternion [x, y, z, w]")
        qa = qa / n
        q = (float(qa[0]), float(qa[1]), float(qa[2]), float(qa[3]))
    else:
        raise ConfigError(f"{p}: neither rotation_matrix nor quaternion_xyzw")
    return (float(t[0]), float(t[1]), float(t[2])), q


def frame_time_ns(start_ns: int, index: int, period_s: float) -> int:
    """Start time of radar frame ``index``: ``start + round(index * period)`` (ns)."""
    return int(start_ns) + round(index * period_s * 1e9)


def radar_config_path(config: IngestConfig) -> Path | None:
    """The capture's radar config: ``config.radar_config``, else the ``*.mmwave.json`` / ``*.cfg`` found in the
    capture directory (None: none)."""
    from radlog.radar.formats import find_radar_config

    return Path(config.radar_config) if config.radar_config else find_radar_config(Path(config.capture_dir))


def capture_start_ns(config: IngestConfig) -> int | None:
    """The radar capture's start time (ns since the epoch): ``config.start_time_ns``, else the DCA1000 record
    log's (None: neither)."""
    from radlog.radar.dca1000 import read_capture_start_time

    if config.start_time_ns is not None:
        return config.start_time_ns
    return read_capture_start_time(Path(config.capture_dir))


def nearest_per_slot(items: Iterable[_T], t_ns: Callable[[_T], int], origin_ns: int, step_ns: int) -> Iterator[_T]:
    """Of time-ordered ``items``, the one nearest each slot time ``origin + k * step`` (any whole ``k``), in order.

    An item belongs to the slot ``k = floor((t - origin) / step + 1/2)`` (the nearest slot time; halfway: the
    later slot); of a slot's items the nearest to its time is kept (a tie: the earlier).  With ``origin`` a
    radar frame's time and ``step`` the kept radar frames' spacing (``--frame-stride`` × the frame period), each
    kept radar frame keeps the camera frame a match would pair with it.  Streams: one item is held back.
    """
    if step_ns <= 0:
        raise ValueError(f"slot step must be > 0 ns, got {step_ns}")
    best: _T | None = None
    best_slot, best_dist = 0, 0
    for item in items:
        t = int(t_ns(item))
        slot = (t - origin_ns + step_ns // 2) // step_ns
        dist = abs(t - (origin_ns + slot * step_ns))
        if best is not None and slot == best_slot:
            if dist < best_dist:
                best, best_dist = item, dist
            continue
        if best is not None:
            yield best
        best, best_slot, best_dist = item, slot, dist
    if best is not None:
        yield best


def radar_slots(config: IngestConfig, start_ns: int | None, frame_period_s: float | None) -> tuple[int, int] | None:
    """``(origin_ns, step_ns)`` of :func:`nearest_per_slot` for the camera frames of ``config``'s frame stride:
    the radar's start and its kept frames' spacing; None for a stride of 1 or without radar (then every
    ``frame_stride``-th camera frame is kept)."""
    if config.stride == 1 or start_ns is None or not frame_period_s:
        return None
    return int(start_ns), round(config.stride * frame_period_s * 1e9)


def strided_camera_frames(
    frames: Iterable[_T], t_ns: Callable[[_T], int], config: IngestConfig, slots: tuple[int, int] | None
) -> Iterator[_T]:
    """The camera frames ``config.frame_stride`` keeps: all (stride 1), the nearest of each radar slot
    (``slots`` from :func:`radar_slots`), or every Nth one (no radar)."""
    if config.stride == 1:
        yield from frames
    elif slots is not None:
        yield from nearest_per_slot(frames, t_ns, *slots)
    else:
        for k, frame in enumerate(frames):
            if k % config.stride == 0:
                yield frame


class _Event:
    """One message to write, ordered by time and then by kind (config/calibration before data)."""

    __slots__ = ("emit", "priority", "t_ns")

    def __init__(self, t_ns: int, priority: int, emit: Callable[[], None]) -> None:
        self.t_ns = t_ns
        self.priority = priority
        self.emit = emit


def _merge(a: Iterator[_Event], b: Iterator[_Event]) -> Iterator[_Event]:
    """Merge two time-ordered event streams by (time, priority); ``a`` first on ties."""
    return heapq.merge(a, b, key=lambda e: (e.t_ns, e.priority))


def _warn(message: str) -> None:
    print(f"radlog: warning: {' '.join(message.split())}", file=sys.stderr)


def run_ingest(config: IngestConfig, output: str, *, force: bool = False, quiet: bool | None = None) -> IngestSummary:
    """Run the ingest stage: read ``config.capture_dir`` and write the MCAP log ``output`` (path or ``-``).

    Raises:
        InputError and subclasses: a missing capture, a bad config, a .bin that contradicts the
            config, a missing start time, unreadable camera data, bad intrinsics, an existing output
            without ``force``.  Nothing is left at ``output`` on error.
    """
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    from radlog.logio import FrameId, Topic, ns_to_timestamp
    from radlog.logio.writer import open_output
    from radlog.progress import Progress
    from radlog.radar.adc_message import config_to_proto, encode_adc_frame
    from radlog.radar.dca1000 import DCA1000Reader, find_capture_files
    from radlog.radar.formats import load_radar_config
    from radlog.vision.frames import discover_camera, discover_intrinsics, iter_camera_frames, open_camera_source
    from radlog.vision.intrinsics import load_intrinsics, to_foxglove_calibration

    # FFmpeg (inside OpenCV) prints its own lines on stderr for a bad video; radlog reports it in one line.
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    t0 = time.monotonic()
    cap = Path(config.capture_dir)
    if not cap.exists():
        raise InputError(f"{cap}: capture directory does not exist")
    if not cap.is_dir():
        raise InputError(f"{cap}: not a directory (ingest reads a capture directory)")
    if config.compression not in COMPRESSIONS:
        raise InputError(f"--compression {config.compression!r}: use one of {', '.join(COMPRESSIONS)}")
    if output != "-" and Path(output).exists() and not force:
        raise OutputError(f"{output}: exists (pass --force to overwrite)")
    config.validate()

    # ----- radar
    reader: DCA1000Reader | None = None
    radar_cfg = None
    source_format = ""
    cfg_path = radar_config_path(config)
    has_bins = any(cap.glob("*.bin"))
    if cfg_path is not None or has_bins:
        if cfg_path is None:
            raise ConfigError(f"{cap}: DCA1000 .bin files but no radar config (*.mmwave.json or *.cfg); pass --config")
        radar_cfg, source_format = load_radar_config(cfg_path)
        if not has_bins:
            raise InputError(f"{cap}: radar config {cfg_path.name} but no DCA1000 capture (adc_data_Raw_0.bin)")
        reader = DCA1000Reader(find_capture_files(cap), radar_cfg, frames_per_read=config.frames_per_read)
    if config.frame_stride is None:  # auto: from the radar's frame rate (the metadata records the result)
        config = replace(config, frame_stride=auto_frame_stride(radar_cfg.frame_period_s if radar_cfg else None))
    start_ns = config.start_time_ns
    if reader is not None:
        start_ns = capture_start_ns(config)
        if start_ns is None:
            raise InputError(
                f"{cap}: no capture start time (no DCA1000 record log adc_data_Raw_LogFile.csv); "
                "pass --start-time (ns since the epoch or ISO 8601)"
            )

    # ----- camera
    camera = open_camera_source(config.camera) if config.camera else discover_camera(cap)
    intr_path = Path(config.intrinsics) if config.intrinsics else discover_intrinsics(cap)
    intrinsics = load_intrinsics(intr_path) if intr_path is not None else None
    if reader is None and camera is None:
        raise InputError(f"{cap}: nothing to ingest (no DCA1000 capture and no camera frames or video)")
    nominal = load_nominal_extrinsic(config.nominal) if config.nominal else None

    if reader is not None and (msg := reader.partial_frame_message()) is not None:
        _warn(msg)

    counts = {"radar": 0, "camera": 0}
    camera_span = [sys.maxsize, -sys.maxsize]
    with open_output(output, stage="ingest", config=config, inputs=[str(cap)], compression=config.compression) as out:

        def radar_events() -> Iterator[_Event]:
            if reader is None or radar_cfg is None or start_ns is None:
                return
            src = str(cfg_path.name) if cfg_path is not None else ""
            cfg_msg = config_to_proto(radar_cfg, start_ns, source=src, source_format=source_format)
            yield _Event(start_ns, 0, lambda: out.write(Topic.RADAR_CONFIG, cfg_msg, start_ns))
            period = radar_cfg.frame_period_s

            def encoded() -> Iterator[tuple[int, Any]]:
                for frame in reader.frames():
                    if frame.frame_index % config.stride:
                        continue
                    t = frame_time_ns(start_ns, frame.frame_index, period)
                    yield t, encode_adc_frame(frame.iq, t, frame.frame_index, stream_offset=frame.stream_offset)

            for t, msg in run_ahead(encoded(), 2 * config.frames_per_read, "radlog-ingest-reader"):

                def emit(msg: Any = msg, t: int = t) -> None:
                    out.write(Topic.RADAR_ADC, msg, t)
                    counts["radar"] += 1
                    progress.advance()

                yield _Event(t, 2, emit)

        def camera_events() -> Iterator[_Event]:
            if camera is None:
                return
            first = True
            cam_start = config.camera_start_time_ns
            frames = iter_camera_frames(camera, start_time_ns=cam_start, jpeg_quality=config.jpeg_quality)
            slots = radar_slots(config, start_ns, radar_cfg.frame_period_s if radar_cfg is not None else None)
            for cf in strided_camera_frames(frames, lambda f: f.t_ns, config, slots):
                if first and intrinsics is not None:
                    cal = to_foxglove_calibration(intrinsics, cf.t_ns)

                    def emit_cal(cal: Any = cal, t: int = cf.t_ns) -> None:
                        out.write(Topic.CAMERA_CALIBRATION, cal, t)

                    yield _Event(cf.t_ns, 1, emit_cal)
                first = False
                img = CompressedImage(
                    timestamp=ns_to_timestamp(cf.t_ns), frame_id=FrameId.CAMERA, data=cf.data, format=cf.format
                )

                def emit(img: Any = img, t: int = cf.t_ns) -> None:
                    out.write(Topic.CAMERA_IMAGE, img, t)
                    counts["camera"] += 1
                    camera_span[0] = min(camera_span[0], t)
                    camera_span[1] = max(camera_span[1], t)
                    if reader is None:
                        progress.advance()

                yield _Event(cf.t_ns, 3, emit)

        total = reader.num_frames if reader is not None else (camera.frame_count_hint if camera else None)
        if total:
            total = -(-total // config.stride)  # the frames kept
        with Progress(total or None, "ingest", unit="frames", quiet=quiet) as progress:
            wrote_tf = nominal is None
            for event in _merge(radar_events(), camera_events()):
                if not wrote_tf and nominal is not None:
                    (tx, ty, tz), (qx, qy, qz, qw) = nominal
                    tf = FrameTransform(
                        timestamp=ns_to_timestamp(event.t_ns),
                        parent_frame_id=FrameId.CAMERA,
                        child_frame_id=FrameId.RADAR,
                    )
                    tf.translation.x, tf.translation.y, tf.translation.z = tx, ty, tz
                    tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = qx, qy, qz, qw
                    out.write(Topic.TF_STATIC, tf, event.t_ns)
                    wrote_tf = True
                event.emit()
    out_bytes = out.bytes_written  # after close: includes the summary and footer
    if reader is not None and radar_cfg is not None and start_ns is not None and counts["camera"]:
        radar_end = frame_time_ns(start_ns, max(reader.num_frames - 1, 0), radar_cfg.frame_period_s)
        if camera_span[0] > radar_end or camera_span[1] < start_ns:
            _warn(
                f"{cap}: the camera ({camera_span[0]} .. {camera_span[1]} ns) and the radar ({start_ns} .. "
                f"{radar_end} ns) do not overlap in time; check --start-time / the camera timestamps"
            )
    elapsed = time.monotonic() - t0
    adc_bytes = counts["radar"] * (radar_cfg.bytes_per_frame if radar_cfg is not None else 0)
    return IngestSummary(
        radar_frames=counts["radar"],
        camera_frames=counts["camera"],
        adc_bytes=adc_bytes,
        dropped_bytes=reader.partial_frame_bytes if reader is not None else 0,
        elapsed_s=elapsed,
        output_bytes=out_bytes,
    )
