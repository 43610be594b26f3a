"""``radlog simulate``: write a synthetic capture directory with ground truth.

The directory is what a real AWR1843BOOST + DCA1000 + USB camera rig leaves on disk (DESIGN.md
"Raw inputs"), so ``radlog ingest`` cannot tell it from a real capture::

    adc_data_Raw_0.bin [_Raw_1.bin ...]   DCA1000 stream (split past 1 GiB like mmWave Studio)
    adc_data_Raw_LogFile.csv              DCA1000 CLI log with the capture start time
    radar.mmwave.json, radar.cfg          the radar configuration (mmWave Studio JSON, SDK CLI)
    camera/000000.jpg ... + camera/timestamps.csv   (or camera.mp4 + camera.timestamps.csv with --video)
    camera.yaml                           ROS camera_info
    ground_truth.json                     T_camera_radar, clock offset, scenario, seed, decalibration
    labels.jsonl                          per radar frame and per image object labels (ground truth only)

Clocks: the radar clock is the reference, frame ``i`` starts at ``start + i * frame_period``.  The
camera's timestamps are its true capture times on the radar clock plus ``time_offset_s`` plus
jitter: ``t_camera = t_radar_clock + time_offset_s + jitter``.

The radar synthesis runs in a second process (spawned) while this one renders the camera, so both
cores work.  Everything is written into a temporary directory beside OUT_DIR and renamed at the end;
an error or Ctrl-C leaves nothing at OUT_DIR.
"""
# ruff: noqa: N806 - math notation: R, T_camera_radar, L x C x R x N (DESIGN.md names)

from __future__ import annotations

import contextlib
import heapq
import json
import math
import multiprocessing as mp
import os
import queue
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from radlog.errors import InputError, OutputError, RadlogError
from radlog.fsutil import exchange_paths, remove_stale_temps, temp_path_for
from radlog.sim.radar_synth import RadarSynthConfig
from radlog.sim.scenarios import SCENARIOS, ScenarioConfig

#: Default start of the radar clock: 2025-06-14 10:00:00 UTC (ns since the Unix epoch).
DEFAULT_START_TIME_NS: int = 1_749_895_200 * 1_000_000_000

RADAR_LABELS_TMP = ".radar_labels.jsonl"
CAMERA_LABELS_PREFIX = ".camera_labels."


@dataclass(frozen=True)
class CameraSimConfig:
    """The simulated camera."""

    width: int = 1280
    """Image width (px)."""
    height: int = 720
    """Image height (px)."""
    fps: float = 30.0
    """Frame rate (Hz)."""
    hfov_deg: float = 70.0
    """Horizontal field of view of the undistorted pinhole (degrees)."""
    distortion: tuple[float, float, float, float, float] = (-0.08, 0.012, 0.0004, -0.0003, 0.0)
    """plumb_bob coefficients k1, k2, p1, p2, k3 (monotonic radial mapping)."""
    jpeg_quality: int = 90
    """JPEG quality of the frames (1..100)."""
    video: bool = False
    """Write camera.mp4 (+ camera.timestamps.csv) instead of a folder of JPEG frames."""
    time_offset_s: float | None = None
    """Camera clock minus radar clock (s); None draws one from the seed, uniform in +-50 ms."""
    jitter_ms: float = 2.0
    """Standard deviation of the camera timestamps' jitter (ms, clipped to 3 sigma)."""


@dataclass(frozen=True)
class SimulateConfig:
    """Everything ``radlog simulate`` needs (the stage's resolved config, written to ground_truth.json)."""

    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    """World: scenario name, seed, duration, mount, decalibration."""
    camera: CameraSimConfig = field(default_factory=CameraSimConfig)
    """Camera model, frame rate, clock."""
    synth: RadarSynthConfig = field(default_factory=RadarSynthConfig)
    """Radar radio link, clutter and noise."""
    radar_config_path: str | None = None
    """A radar configuration file (*.mmwave.json / *.cfg) to simulate; None: the AWR1843BOOST default."""
    start_time_ns: int = DEFAULT_START_TIME_NS
    """Radar clock at the first frame (ns since the Unix epoch; whole seconds, as the DCA1000 log has)."""
    max_file_bytes: int = 1 << 30
    """DCA1000 file split size (bytes); mmWave Studio splits at 1 GiB."""
    radar_process: bool = True
    """Synthesise the radar in a second process (False: sequentially in this one)."""


@dataclass(frozen=True)
class SimulateSummary:
    """What was written."""

    out_dir: Path
    radar_frames: int
    camera_frames: int
    radar_files: tuple[str, ...]
    wall_s: float
    radar_wall_s: float
    camera_wall_s: float
    images_by_radar_process: int = 0


def default_intrinsics(cam: CameraSimConfig) -> Any:
    """The simulated camera's CameraIntrinsics (pinhole from the field of view, plumb_bob)."""
    from radlog.vision.intrinsics import CameraIntrinsics

    if cam.width <= 0 or cam.height <= 0:
        raise InputError(f"camera resolution {cam.width}x{cam.height} must be positive")
    if not 10.0 <= cam.hfov_deg <= 150.0:
        raise InputError(f"camera field of view {cam.hfov_deg} deg must be within 10..150")
    f = cam.width / 2 / math.tan(math.radians(cam.hfov_deg) / 2)
    return CameraIntrinsics.pinhole(
        cam.width, cam.height, f, f, (cam.width - 1) / 2 + 0.004 * cam.width, (cam.height - 1) / 2 - 0.006 * cam.height,
        distortion_model="plumb_bob", D=np.asarray(cam.distortion, dtype=np.float64),
    )  # fmt: skip


def _load_radar_config(path: str | None) -> Any:
    from radlog.radar.config import awr1843_default_config

    if path is None:
        return awr1843_default_config()
    from radlog.radar.formats import load_radar_config

    return load_radar_config(path)[0]


def _check(cfg: SimulateConfig) -> None:
    sc = cfg.scenario
    if sc.scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {sc.scenario!r}; choose one of: {', '.join(SCENARIOS)}")
    if not (math.isfinite(sc.duration_s) and 0 < sc.duration_s <= 3600):
        raise InputError(f"--seconds must be a number in (0, 3600], got {sc.duration_s}")
    cam = cfg.camera
    if not (math.isfinite(cam.fps) and 1 <= cam.fps <= 240):
        raise InputError(f"--fps must be within 1..240, got {cam.fps}")
    if not 1 <= cam.jpeg_quality <= 100:
        raise InputError(f"--jpeg-quality must be within 1..100, got {cam.jpeg_quality}")
    if cam.time_offset_s is not None and not (math.isfinite(cam.time_offset_s) and abs(cam.time_offset_s) < 60):
        raise InputError(f"--clock-offset must be a finite number of seconds below 60, got {cam.time_offset_s}")
    if not (cam.jitter_ms >= 0 and cam.jitter_ms * 3e-3 < 0.5 / cam.fps):
        raise InputError(f"--jitter-ms {cam.jitter_ms} must be >= 0 and keep the timestamps in order at {cam.fps} fps")
    if cfg.synth.noise_std_counts < 0 or not math.isfinite(cfg.synth.noise_std_counts):
        raise InputError(f"--noise must be a non-negative number of ADC counts, got {cfg.synth.noise_std_counts}")
    if cfg.start_time_ns % 1_000_000_000:
        raise InputError("the radar start time must be a whole second (the DCA1000 log has 1 s resolution)")


# --- radar (runs in a child process) -----------------------------------------------------------


def radar_frame_record(
    world: Any, radar: Any, i: int, t_frame_s: float, t_ref_s: float, start_ns: int, parts: dict[int, Any] | None = None
) -> dict[str, Any]:
    """labels.jsonl record of radar frame ``i`` (objects at the frame's reference time ``t_frame_s + t_ref_s``).

    ``parts``: body parts by object id at that time, when the synthesiser already has them.
    """
    from radlog.sim.labels import radar_object_label

    t = t_frame_s + t_ref_s
    T_rw = np.linalg.inv(world.pose_radar(t))
    T_cw = np.linalg.inv(world.pose_camera(t))
    objs = []
    for obj in world.snapshot(t).objects:
        lab = radar_object_label(obj, T_rw, T_cw, radar, parts=(parts or {}).get(obj.object_id))
        if lab["in_radar_fov"] or obj.cls not in ("kerb", "pole"):
            if lab["range_m"] < 2 * radar.max_range_m:
                objs.append(lab)
    return {
        "sensor": "radar",
        "frame_index": i,
        "t_ns": start_ns + round(t_frame_s * 1e9),
        "t_true_s": round(t_frame_s, 9),
        "t_ref_s": round(t, 9),
        "objects": objs,
    }


class CameraJob(NamedTuple):
    """What a process needs to render camera frames (picklable, sent to the radar process too)."""

    world: Any
    cfg: SimulateConfig
    intr: Any
    out_dir: str
    t_true: np.ndarray
    stamps_ns: np.ndarray


def _radar_job(
    world: Any, radar: Any, synth: RadarSynthConfig, seed: int, n_frames: int, start_ns: int, out_dir: str,
    max_file_bytes: int, counter: Any, camera: CameraJob | None = None, next_image: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """Synthesise and write every radar frame, then help render camera frames; returns timing and files.

    ``counter`` (a shared integer or None) counts finished frames of both sensors for the progress;
    with ``camera`` and ``next_image`` (a shared integer: the next camera frame nobody has claimed)
    this process renders camera frames after the radar is done, until none are left.
    """
    from radlog.radar.dca1000 import DCA1000Writer, write_capture_log
    from radlog.sim.radar_synth import RadarSynthesizer

    t0 = time.perf_counter()

    def tick() -> None:
        if counter is not None:
            with counter.get_lock():
                counter.value += 1

    syn = RadarSynthesizer(radar, world, synth, seed)
    period = radar.frame_period_s
    out = Path(out_dir)
    with DCA1000Writer(out, radar, max_file_bytes) as writer, open(out / RADAR_LABELS_TMP, "w") as lab:
        for i in range(n_frames):
            t = i * period
            writer.write_frame(syn.frame_iq(t))
            rec = radar_frame_record(world, radar, i, t, syn.t_ref_s, start_ns, syn.last_parts)
            lab.write(json.dumps(rec) + "\n")
            tick()
        files = [p.name for p in writer.files]
        n_bytes = writer.bytes_written
    packets = math.ceil(n_bytes / 1456)
    write_capture_log(out, start_ns, end_time_ns=start_ns + round(n_frames * period * 1e9), num_packets=packets)
    radar_s = time.perf_counter() - t0
    n_images = 0
    if camera is not None and next_image is not None:
        n_images = render_jpeg_frames(camera, _claimer(next_image, len(camera.t_true)), tick, "1")
    return {"files": files, "wall_s": radar_s, "images": n_images, "total_s": time.perf_counter() - t0}


def _claimer(next_image: Any, n: int) -> Callable[[], int | None]:
    """Claim camera frame indices from a shared counter (None when all are taken)."""

    def claim() -> int | None:
        with next_image.get_lock():
            j = int(next_image.value)
            if j >= n:
                return None
            next_image.value = j + 1
            return j

    return claim


def _exit_with_parent(parent_pid: int) -> None:
    """Poll (daemon thread) and end this process when its parent is gone (SIGKILL of ``radlog simulate``)."""
    while os.getppid() == parent_pid:
        time.sleep(0.25)
    os._exit(1)


def _radar_child(args: tuple[Any, ...], kwargs: dict[str, Any], results: Any) -> None:
    import threading

    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    try:
        results.put(("ok", _radar_job(*args, **kwargs)))
    except KeyboardInterrupt:
        results.put(("interrupted", None))
    except OSError as err:  # e.g. a full disk: the parent reports it as radlog's error
        where = err.filename or args[6]
        results.put(("error", (type(err).__name__, f"{where}: cannot write: {err.strerror or err}", True)))
    except BaseException as err:
        results.put(("error", (type(err).__name__, str(err), isinstance(err, RadlogError))))


def _raise_child_failure(status: str, payload: Any) -> None:
    """Re-raise, in the parent, what stopped the radar process."""
    if status == "interrupted":
        raise KeyboardInterrupt
    name, msg, is_radlog = payload
    if is_radlog:
        raise InputError(msg)
    raise RuntimeError(f"radar synthesis failed: {name}: {msg}")


# --- camera ------------------------------------------------------------------------------------


def camera_times(cfg: SimulateConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """(true capture times [M] s, camera timestamps [M] ns offsets from start, time_offset_s)."""
    cam = cfg.camera
    n = math.floor(cfg.scenario.duration_s * cam.fps + 1e-9)
    phase = float(rng.uniform(0.0, 1.0 / cam.fps))
    offset = float(rng.uniform(-0.05, 0.05)) if cam.time_offset_s is None else float(cam.time_offset_s)
    t_true = phase + np.arange(n) / cam.fps
    t_true = t_true[t_true < cfg.scenario.duration_s]
    sigma = cam.jitter_ms * 1e-3
    jitter = np.clip(rng.normal(0.0, sigma, size=len(t_true)), -3 * sigma, 3 * sigma) if sigma > 0 else 0.0
    stamps_ns = np.rint((t_true + offset + jitter) * 1e9).astype(np.int64)
    return t_true, stamps_ns, offset


def _camera_parts(obj: Any) -> Any:
    from radlog.sim.bodies import body_parts

    return body_parts(obj, with_velocity=False)


class _Camera:
    """A renderer for the job's world, rendering frame ``j`` with its labels record."""

    def __init__(self, job: CameraJob) -> None:
        from radlog.sim.camera_render import CameraRenderer, RenderStyle

        ex = job.world.extras
        style = RenderStyle(
            markings=ex.get("markings", "parking"),
            road_center_m=tuple(ex.get("road_center_m", (0.0, 0.0))),
            road_heading_deg=float(ex.get("road_heading_deg", 0.0)),
        )
        self.job = job
        self.pose = np.linalg.inv(job.world.pose_camera(0.0))
        self.renderer = CameraRenderer(
            job.intr, self.pose, job.world.lighting, job.cfg.scenario.seed, style=style, parts_fn=_camera_parts
        )

    def frame(self, j: int, image_name: str) -> tuple[Any, dict[str, Any]]:
        """(RenderResult, labels.jsonl record) of camera frame ``j``."""
        from radlog.sim.labels import camera_object_label

        world, intr = self.job.world, self.job.intr
        t = float(self.job.t_true[j])
        T_cw = np.linalg.inv(world.pose_camera(t))
        if not np.array_equal(T_cw, self.pose):
            self.renderer.set_pose(T_cw)
            self.pose = T_cw
        snap = world.snapshot(t)
        res = self.renderer.render(snap)
        T_rw = np.linalg.inv(world.pose_radar(t))
        objs = []
        for obj in snap.objects:
            rec = camera_object_label(obj, T_cw, T_rw, intr, res)
            if rec["bbox_px"] is not None:
                objs.append(rec)
        t_ns = self.job.cfg.start_time_ns + int(self.job.stamps_ns[j])
        record = {"sensor": "camera", "frame_index": j, "t_ns": t_ns, "t_true_s": round(t, 9), "image": image_name,
                  "objects": objs}  # fmt: skip
        return res, record


def render_jpeg_frames(job: CameraJob, claim: Callable[[], int | None], done: Callable[[], None], tag: str) -> int:
    """Render the camera frames ``claim()`` hands out into ``camera/NNNNNN.jpg``; returns how many.

    Label records go to ``.camera_labels.<tag>.jsonl`` (merged later).  Every frame depends only on
    the world and its index, so it does not matter which process renders it.
    """
    out = Path(job.out_dir)
    cam: _Camera | None = None
    n = 0
    with open(out / f"{CAMERA_LABELS_PREFIX}{tag}.jsonl", "w") as lab:
        while (j := claim()) is not None:
            if cam is None:
                cam = _Camera(job)
            fname = f"{j:06d}.jpg"
            res, record = cam.frame(j, f"camera/{fname}")
            (out / "camera" / fname).write_bytes(cam.renderer.encode_jpeg(res.image_bgr, job.cfg.camera.jpeg_quality))
            lab.write(json.dumps(record) + "\n")
            n += 1
            done()
    return n


def render_video(job: CameraJob, done: Callable[[], None]) -> int:
    """Render every camera frame into ``camera.mp4`` (mp4v) in order; returns how many."""
    import cv2

    out = Path(job.out_dir)
    intr = job.intr
    path = out / "camera.mp4"
    video = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), job.cfg.camera.fps, (intr.width, intr.height))
    if not video.isOpened():
        raise OutputError(f"{path}: OpenCV cannot open an mp4v video writer")
    cam = _Camera(job)
    try:
        with open(out / f"{CAMERA_LABELS_PREFIX}0.jsonl", "w") as lab:
            for j in range(len(job.t_true)):
                res, record = cam.frame(j, f"camera.mp4#{j}")
                video.write(res.image_bgr)
                lab.write(json.dumps(record) + "\n")
                done()
    finally:
        video.release()
    return len(job.t_true)


def write_camera_timestamps(job: CameraJob) -> None:
    """camera/timestamps.csv (filename,timestamp_ns) or camera.timestamps.csv (frame,timestamp_ns) for video."""
    out = Path(job.out_dir)
    start = job.cfg.start_time_ns
    if job.cfg.camera.video:
        path, lines = out / "camera.timestamps.csv", ["frame,timestamp_ns"]
        lines += [f"{j},{start + int(st)}" for j, st in enumerate(job.stamps_ns)]
    else:
        path, lines = out / "camera" / "timestamps.csv", ["filename,timestamp_ns"]
        lines += [f"{j:06d}.jpg,{start + int(st)}" for j, st in enumerate(job.stamps_ns)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# --- ground truth ------------------------------------------------------------------------------


def ground_truth_dict(world: Any, cfg: SimulateConfig, radar: Any, time_offset_s: float) -> dict[str, Any]:
    """The ground_truth.json content."""
    from radlog.geometry.se3 import matrix_to_quat
    from radlog.sim.mount import boresight_angle_deg

    T = world.T_camera_radar0
    gt: dict[str, Any] = {
        "parent_frame": "camera",
        "child_frame": "radar",
        "rotation_matrix": np.round(T[:3, :3], 12).tolist(),
        "translation_m": np.round(T[:3, 3], 12).tolist(),
        "quaternion_xyzw": np.round(matrix_to_quat(T[:3, :3]), 12).tolist(),
        "time_offset_s": time_offset_s,
        "time_offset_definition": "camera timestamp = radar clock time + time_offset_s (+ jitter)",
        "camera_jitter_ms": cfg.camera.jitter_ms,
        "boresight_angle_deg": round(boresight_angle_deg(T), 6),
        "scenario": cfg.scenario.scenario,
        "seed": cfg.scenario.seed,
        "duration_s": cfg.scenario.duration_s,
        "radar_start_time_ns": cfg.start_time_ns,
        "radar_frame_period_s": radar.frame_period_s,
        "T_world_camera": np.round(world.T_world_camera, 12).tolist(),
        "T_world_radar": np.round(world.T_world_radar, 12).tolist(),
        "mount": asdict(cfg.scenario.mount),
        "radar_synthesis": asdict(cfg.synth),
        "objects": [{"object_id": tr.object_id, "class": tr.cls, "size_m": tr.size_m.round(4).tolist()}
                    for tr in world.tracks]
        + [{"object_id": o.object_id, "class": o.cls, "size_m": o.size_m.round(4).tolist()} for o in world.statics],
        "decalibration": None,
    }  # fmt: skip
    d = world.decalibration
    if d is not None:
        T1 = world.T_camera_radar(d.t_s)
        gt["decalibration"] = {
            "t_s": d.t_s,
            "t_ns": cfg.start_time_ns + round(d.t_s * 1e9),
            "rotation_delta_deg_roll_pitch_yaw": list(d.rotation_delta_deg),
            "translation_delta_m": d.translation_delta_m.tolist(),
            "rotation_matrix": np.round(T1[:3, :3], 12).tolist(),
            "translation_m": np.round(T1[:3, 3], 12).tolist(),
            "quaternion_xyzw": np.round(matrix_to_quat(T1[:3, :3]), 12).tolist(),
        }
    return gt


def _merge_labels(tmp: Path) -> None:
    """labels.jsonl: the radar records and every process's camera records, in time order."""
    cam_files = sorted(tmp.glob(f"{CAMERA_LABELS_PREFIX}*.jsonl"))
    cam: list[tuple[int, str]] = []
    for p in cam_files:
        with open(p) as fh:
            cam.extend((json.loads(line)["t_ns"], line) for line in fh)
    cam.sort(key=lambda x: x[0])

    def radar() -> Any:
        with open(tmp / RADAR_LABELS_TMP) as fh:
            for line in fh:
                yield (json.loads(line)["t_ns"], line)

    with open(tmp / "labels.jsonl", "w") as out:
        for _, line in heapq.merge(radar(), cam, key=lambda x: x[0]):
            out.write(line)
    (tmp / RADAR_LABELS_TMP).unlink()
    for p in cam_files:
        p.unlink()


def prepare_out_dir(out_dir: Path, force: bool) -> None:
    """Raise OutputError if OUT_DIR cannot be (re)placed."""
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: exists and is not a directory")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not force:
        raise OutputError(f"{out_dir}: directory exists and is not empty (use --force to replace it)")
    parent = out_dir.resolve().parent
    if not parent.is_dir():
        raise OutputError(f"{out_dir}: parent directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{out_dir}: parent directory {parent} is not writable")


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends, then deliver them (main thread only; elsewhere a no-op).

    Starting the radar process writes its start-up data down a pipe; a signal in the middle would end this process
    with the child half-fed, and the child would print a traceback.  Deferred, the signal arrives once the child
    has all it needs, and the usual clean-up terminates it quietly.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def hold(signum: int, frame: object) -> None:
        caught.append(signum)

    for sig in previous:
        signal.signal(sig, hold)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for signum in dict.fromkeys(caught):
            os.kill(os.getpid(), signum)


def run_simulate(
    cfg: SimulateConfig, out_dir: str | Path, *, force: bool = False, quiet: bool = False
) -> SimulateSummary:
    """Write the capture directory ``out_dir`` for ``cfg`` (see the module docstring)."""
    from radlog.progress import Progress
    from radlog.radar.mmwave_json import mmwave_json_dict
    from radlog.radar.sdk_cfg import write_sdk_cfg
    from radlog.sim.scenarios import build_world
    from radlog.vision.intrinsics import write_ros_camera_info

    t_start = time.perf_counter()
    _check(cfg)
    out = Path(out_dir)
    prepare_out_dir(out, force)
    radar = _load_radar_config(cfg.radar_config_path)
    intr = default_intrinsics(cfg.camera)
    world = build_world(cfg.scenario)
    rng_cam = np.random.default_rng(np.random.SeedSequence([cfg.scenario.seed & 0xFFFFFFFF, 0xCA3]))
    t_true, stamps_ns, offset = camera_times(cfg, rng_cam)
    n_radar = math.floor(cfg.scenario.duration_s / radar.frame_period_s + 1e-9)
    if n_radar < 1 or len(t_true) < 1:
        raise InputError(
            f"--seconds {cfg.scenario.duration_s} is shorter than one radar frame ({radar.frame_period_s * 1e3:g} ms) "
            f"or one camera frame ({1e3 / cfg.camera.fps:g} ms)"
        )

    remove_stale_temps(out.resolve())  # leftovers of a killed run (see radlog.fsutil)
    tmp = temp_path_for(out.resolve())
    try:
        tmp.mkdir()
    except OSError as err:
        raise OutputError(f"{out}: cannot write in {tmp.parent}: {err.strerror or err}") from err
    proc = None
    results: Any = None
    try:
        # mmWave Studio stamps its JSON with the creation time: use the capture start, so that the
        # same seed gives the same bytes
        created = datetime.fromtimestamp(cfg.start_time_ns // 1_000_000_000, timezone.utc)
        (tmp / "radar.mmwave.json").write_text(
            json.dumps(mmwave_json_dict(radar, created_on=created), indent=2) + "\n", encoding="utf-8"
        )
        write_sdk_cfg(tmp / "radar.cfg", radar)
        write_ros_camera_info(tmp / "camera.yaml", intr)
        ctx = mp.get_context("spawn")
        counter = ctx.Value("l", 0)
        next_image = ctx.Value("l", 0)
        job = CameraJob(world, cfg, intr, str(tmp), t_true, stamps_ns)
        if not cfg.camera.video:
            (tmp / "camera").mkdir()
        args = (world, radar, cfg.synth, cfg.scenario.seed, n_radar, cfg.start_time_ns, str(tmp), cfg.max_file_bytes)
        total = n_radar + len(t_true)
        main_images = [0]
        t_cam = time.perf_counter()
        with Progress(total, "simulate", unit="frames", quiet=quiet) as prog:
            pending: list[tuple[str, Any]] = []  # the radar process's result, once it is in

            def check_child() -> None:
                """Stop early (raise) when the radar process has failed, instead of rendering on."""
                if proc is None or pending or proc.is_alive():
                    return
                try:
                    pending.append(results.get_nowait())
                except queue.Empty:
                    return
                if pending[0][0] != "ok":
                    _raise_child_failure(*pending[0])

            def tick() -> None:
                main_images[0] += 1
                prog.update(main_images[0] + counter.value)
                check_child()

            def render_here() -> None:
                if cfg.camera.video:
                    render_video(job, tick)
                else:
                    render_jpeg_frames(job, _claimer(next_image, len(t_true)), tick, "0")

            radar_result: dict[str, Any] | None = None
            if cfg.radar_process:
                results = ctx.Queue()
                share = None if cfg.camera.video else job  # a video is written in order, by this process
                kwargs = {"counter": counter, "camera": share, "next_image": next_image}
                saved = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
                for k in saved:
                    os.environ[k] = "1"
                try:
                    proc = ctx.Process(target=_radar_child, args=(args, kwargs, results), daemon=True)
                    with _signals_deferred():  # a child whose start-up data is cut off prints a traceback
                        proc.start()
                finally:
                    for k, v in saved.items():
                        if v is None:
                            os.environ.pop(k, None)
                        else:
                            os.environ[k] = v
                render_here()
                cam_wall = time.perf_counter() - t_cam
                while not pending:
                    try:
                        pending.append(results.get(timeout=0.2))
                    except queue.Empty:
                        prog.update(main_images[0] + counter.value)
                        if not proc.is_alive() and results.empty():
                            raise RadlogError(f"radar synthesis process died (exit code {proc.exitcode})") from None
                proc.join()
                status, payload = pending[0]
                if status != "ok":
                    _raise_child_failure(status, payload)
                radar_result = payload
            else:
                radar_result = _radar_job(*args, counter=counter)
                t_cam = time.perf_counter()
                render_here()
                cam_wall = time.perf_counter() - t_cam
            prog.update(total)
        write_camera_timestamps(job)
        _merge_labels(tmp)
        gt = ground_truth_dict(world, cfg, radar, offset)
        (tmp / "ground_truth.json").write_text(json.dumps(gt, indent=2) + "\n", encoding="utf-8")
        if out.exists():  # --force: swap atomically, so that OUT_DIR is never missing nor half removed
            if exchange_paths(tmp, out):
                shutil.rmtree(tmp, ignore_errors=True)  # now the old capture
            else:
                old_dir = temp_path_for(out.resolve())
                os.replace(out, old_dir)
                os.replace(tmp, out)
                shutil.rmtree(old_dir, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException as err:
        if proc is not None and proc.is_alive():
            proc.terminate()
            proc.join(5)
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(err, OSError):  # full disk, unwritable folder: one line, exit 2
            where = err.filename or out
            raise OutputError(f"{where}: cannot write: {err.strerror or err}") from err
        raise
    if radar_result is None:
        raise RuntimeError("radar synthesis returned no result")
    summary = SimulateSummary(
        out_dir=out,
        radar_frames=n_radar,
        camera_frames=len(t_true),
        radar_files=tuple(radar_result["files"]),
        wall_s=time.perf_counter() - t_start,
        radar_wall_s=float(radar_result["wall_s"]),
        camera_wall_s=float(cam_wall),
        images_by_radar_process=int(radar_result.get("images", 0)),
    )
    if not quiet:
        print(
            f"simulate: {cfg.scenario.scenario} seed {cfg.scenario.seed}: {n_radar} radar frames, {len(t_true)} images "
            f"-> {out} in {summary.wall_s:.1f} s (radar {summary.radar_wall_s:.1f} s, "
            f"camera {summary.camera_wall_s:.1f} s; {summary.images_by_radar_process} images rendered by the radar "
            "process once the radar was done)",
            file=sys.stderr,
        )
    return summary
