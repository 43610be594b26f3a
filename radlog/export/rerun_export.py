"""``radlog export rerun``: an MCAP log from any stage → a rerun ``.rrd`` recording for visual audit.

What the recording holds (entity paths; every time on the ``log_time`` timeline, ns since the epoch):

* ``world`` — the radar frame (x right, y forward, z up);
  ``world/radar/detections`` (/radar/detections as 3D points, coloured by score),
  ``world/radar/points`` (/radar/points), ``world/radar/pairs`` (the radar side of /calib/pairs: the
  correspondences magenta, the matches cut by the image border, a nearer box or the range limit grey);
* ``world/camera`` — the camera pose from the estimated extrinsic (/calib/result or /calib/extrinsic; the
  nominal /tf_static where there is no estimate), with ``world/camera/image`` the pinhole (frustum in 3D) and
  the camera images (/camera/image), and on top of them:
  ``…/image/radar_estimated`` and ``…/image/radar_nominal`` (the radar detections projected through the estimated
  and the nominal extrinsic), ``…/image/detections`` (/camera/detections boxes), ``…/image/pairs`` (a line from each
  corresponding pixel to its projected radar point), ``…/image/trajectory_image`` and ``…/image/trajectory_radar``
  (accumulated tracks of the matched pixels and of their projected radar points: the paper's Fig. 4);
* ``radar/range_azimuth`` — the /radar/range_azimuth heatmap;
* ``plots/extrinsic/*`` — misalignment angles (deg, :func:`radlog.export.views.mount_angles_deg`) and translation
  (cm) of each estimate, and of the nominal for comparison; ``plots/residuals/*`` — MARE/RMSRE of each estimate and
  the mean pixel error of each frame's correspondences; ``plots/nominal_difference/*``.

A channel that fails to export (undecodable message, unknown encoding) is a warning on stderr and is skipped
from then on; the rest still exports.  The .rrd is written to a temporary file beside the target and renamed
when complete.  Input ``-`` (stdin) is spooled to a temporary file first (the export reads the log twice:
once for the calibration context, once to draw).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radlog.errors import InputError, OutputError
from radlog.fsutil import check_writable, remove_stale_temps, temp_path_for
from radlog.logio.topics import FrameId, Topic

CONTEXT_TOPICS = frozenset({Topic.CAMERA_CALIBRATION, Topic.TF_STATIC, Topic.CALIB_EXTRINSIC, Topic.CALIB_RESULT})
"""Topics read in the first pass: what the drawing needs before it starts."""

DRAWN_TOPICS = frozenset(
    {
        Topic.CAMERA_IMAGE,
        Topic.RADAR_DETECTIONS,
        Topic.RADAR_POINTS,
        Topic.RADAR_RANGE_AZIMUTH,
        Topic.CAMERA_DETECTIONS,
        Topic.CALIB_PAIRS,
        Topic.CALIB_EXTRINSIC,
        Topic.CALIB_RESULT,
        Topic.TF_STATIC,
    }
)
"""Topics drawn in the second pass."""

TIMELINE = "log_time"
"""Name of the rerun timeline (a timestamp timeline holding each message's log time, ns)."""

_GREEN = (40, 220, 60)
_ORANGE = (255, 150, 30)
_CYAN = (40, 200, 255)
_MAGENTA = (230, 60, 230)
_YELLOW = (250, 230, 40)
_GREY = (150, 150, 150)


@dataclass(frozen=True)
class RerunExportConfig:
    """Resolved configuration of ``radlog export rerun`` (what to draw and how)."""

    application_id: str = "radlog"
    """rerun application id of the recording."""
    images: bool = True
    """Log the camera images (False: only overlays, smaller files)."""
    image_every: int = 1
    """Log every N-th camera image (overlays are drawn for all)."""
    range_azimuth: bool = True
    """Log the /radar/range_azimuth heatmap."""
    trajectory_update_s: float = 1.0
    """How often (s of log time) the accumulated Fig. 4 trajectories are re-logged; they are also logged at the end."""
    score_range: tuple[float, float] = (10.0, 30.0)
    """Detection score range mapped to the colour scale (CFAR SNR in dB: blue at the low end, red at the high)."""

    def validate(self) -> None:
        """Raise :class:`InputError` for an impossible option."""
        if self.image_every < 1:
            raise InputError(f"--image-every must be >= 1, got {self.image_every}")
        if not self.trajectory_update_s > 0:
            raise InputError(f"--trajectory-every must be > 0 s, got {self.trajectory_update_s}")


@dataclass
class ExportReport:
    """What an export wrote."""

    output: str
    """The .rrd path."""
    counts: Counter[str] = field(default_factory=Counter)
    """Messages exported per input topic."""
    warnings: list[str] = field(default_factory=list)
    """One line per channel (or context) that could not be exported."""
    wall_s: float = 0.0
    """Wall time of the export (s)."""


# ------------------------------------------------------------------------------------------------------------
# the calibration context (first pass)


@dataclass
class _Context:
    intrinsics: Any = None
    nominal: Any = None  # Extrinsic camera <- radar
    estimates: list[tuple[int, Any]] = field(default_factory=list)  # (t_ns, Extrinsic), time order
    from_results: bool = False

    def estimate_at(self, t_ns: int) -> Any:
        """The latest estimate at or before ``t_ns`` (the first one before it exists; None without any)."""
        if not self.estimates:
            return None
        best = self.estimates[0][1]
        for t, ext in self.estimates:
            if t > t_ns:
                break
            best = ext
        return best


def _camera_from_radar(ext: Any) -> Any:
    """``ext`` as T_camera_radar (inverted if it is radar <- camera), or None for other frames."""
    if (ext.parent_frame, ext.child_frame) == (FrameId.CAMERA, FrameId.RADAR):
        return ext
    if (ext.parent_frame, ext.child_frame) == (FrameId.RADAR, FrameId.CAMERA):
        return ext.inverse()
    return None


def _extrinsic_from_result(msg: Any) -> Any:
    """Extrinsic of an OK ``radlog.CalibrationResult``, or None."""
    from radlog._proto.CalibrationResult_pb2 import CalibrationResult
    from radlog.geometry.extrinsic_io import Extrinsic

    if msg.status != CalibrationResult.OK or len(msg.rotation_matrix) != 9 or len(msg.translation_m) != 3:
        return None
    return Extrinsic(
        np.asarray(msg.rotation_matrix, dtype=np.float64).reshape(3, 3),
        np.asarray(msg.translation_m, dtype=np.float64),
        parent_frame=msg.parent_frame_id or FrameId.CAMERA,
        child_frame=msg.child_frame_id or FrameId.RADAR,
    )


def _read_context(path: str, warn: Callable[[str], None], salvage: bool) -> _Context:
    from radlog.geometry.extrinsic_io import from_frame_transform
    from radlog.logio.reader import open_log
    from radlog.vision.intrinsics import from_foxglove_calibration

    ctx = _Context()
    results: list[tuple[int, Any]] = []
    transforms: list[tuple[int, Any]] = []
    failed: set[str] = set()
    with open_log(path, salvage=salvage) as reader:
        for m in reader.messages(topics=CONTEXT_TOPICS):
            if m.topic in failed:
                continue
            try:
                if m.topic == Topic.CAMERA_CALIBRATION and ctx.intrinsics is None:
                    ctx.intrinsics = from_foxglove_calibration(m.decode(), source=f"{path}: {m.topic}")
                elif m.topic == Topic.TF_STATIC and ctx.nominal is None:
                    ctx.nominal = _camera_from_radar(from_frame_transform(m.decode(), source=f"{path}: {m.topic}"))
                elif m.topic == Topic.CALIB_RESULT:
                    ext = _extrinsic_from_result(m.decode())
                    if ext is not None and (ext := _camera_from_radar(ext)) is not None:
                        results.append((m.log_time_ns, ext))
                elif m.topic == Topic.CALIB_EXTRINSIC:
                    ext = _camera_from_radar(from_frame_transform(m.decode(), source=f"{path}: {m.topic}"))
                    if ext is not None:
                        transforms.append((m.log_time_ns, ext))
            except Exception as err:
                failed.add(m.topic)
                warn(f"{path}: {m.topic}: cannot be read ({_one_line(err)}); left out")
    ctx.from_results = bool(results)
    ctx.estimates = sorted(results or transforms, key=lambda p: p[0])
    return ctx


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) < 300 else text[:297] + "..."


# ------------------------------------------------------------------------------------------------------------
# the drawing (second pass)


class _Drawer:
    """Logs one message at a time into a rerun RecordingStream."""

    def __init__(self, rec: Any, ctx: _Context, config: RerunExportConfig) -> None:
        self.rec = rec
        self.ctx = ctx
        self.config = config
        self.images_seen = 0
        self.camera_pose_logged: Any = None
        from radlog.export.views import TrajectoryAccumulator

        self.traj_image = TrajectoryAccumulator()
        self.traj_radar = TrajectoryAccumulator()
        self.traj_next_ns: int | None = None
        self.pair_frame = 0

    # --- static scaffolding ---------------------------------------------------------------------------
    def log_static(self) -> None:
        import rerun as rr

        rec, ctx = self.rec, self.ctx
        rec.log("world", rr.ViewCoordinates.RFU, static=True)
        for name, color in (
            ("rotation_x_deg", (230, 60, 60)),
            ("rotation_y_deg", (60, 200, 60)),
            ("rotation_z_deg", (60, 110, 240)),
            ("translation_x_cm", (230, 60, 60)),
            ("translation_y_cm", (60, 200, 60)),
            ("translation_z_cm", (60, 110, 240)),
        ):
            rec.log(f"plots/extrinsic/{name}", rr.SeriesLines(colors=[color], names=[name]), static=True)
        if ctx.intrinsics is not None:
            intr = ctx.intrinsics
            rec.log(
                "world/camera/image",
                rr.Pinhole(
                    image_from_camera=np.asarray(intr.K, dtype=np.float64),
                    width=int(intr.width),
                    height=int(intr.height),
                    camera_xyz=rr.ViewCoordinates.RDF,
                    image_plane_distance=2.0,
                ),
                static=True,
            )
        first = ctx.estimates[0][1] if ctx.estimates else ctx.nominal
        if first is not None:
            self._log_camera_pose(first, static=True)

    def _log_camera_pose(self, ext: Any, *, static: bool = False) -> None:
        import rerun as rr

        self.rec.log(
            "world/camera",
            rr.Transform3D(
                translation=np.asarray(ext.t_m, dtype=np.float32),
                mat3x3=np.asarray(ext.R, dtype=np.float32),
                relation=rr.TransformRelation.ChildFromParent,
            ),
            static=static,
        )
        self.camera_pose_logged = ext

    def set_time(self, t_ns: int) -> None:
        self.rec.set_time(TIMELINE, timestamp=np.datetime64(int(t_ns), "ns"))

    # --- per topic ---------------------------------------------------------------------------------------
    def draw(self, message: Any) -> None:
        handler = _HANDLERS.get(message.topic)
        if handler is None:
            return
        self.set_time(message.log_time_ns)
        handler(self, message)

    def camera_image(self, message: Any) -> None:
        import rerun as rr

        self.images_seen += 1
        if not self.config.images or (self.images_seen - 1) % self.config.image_every:
            return
        msg = message.decode()
        fmt = (msg.format or "").lower()
        media = {"jpeg": "image/jpeg", "jpg": "image/jpeg", "png": "image/png"}.get(fmt)
        if media is None:
            raise ValueError(f"unsupported CompressedImage format '{msg.format}'")
        if not msg.data:
            raise ValueError("empty image data")
        self.rec.log("world/camera/image", rr.EncodedImage(contents=bytes(msg.data), media_type=media))

    def radar_detections(self, message: Any) -> None:
        import rerun as rr

        from radlog.export.views import score_colors

        msg = message.decode()
        dets = list(msg.detections)
        xyz = np.array([[d.x, d.y, d.z] for d in dets], dtype=np.float64).reshape(-1, 3)
        score = np.array([d.score for d in dets], dtype=np.float64)
        labels = [f"{d.class_name or 'object'} {d.range_m:.1f} m" for d in dets]
        self.rec.log(
            "world/radar/detections",
            rr.Points3D(xyz, colors=score_colors(score, *self.config.score_range), radii=0.15, labels=labels),
        )
        self._project("radar_estimated", xyz, self.ctx.estimate_at(message.log_time_ns), _GREEN, labels)
        self._project("radar_nominal", xyz, self.ctx.nominal, _ORANGE, labels)

    def _project(self, name: str, xyz: np.ndarray, ext: Any, color: tuple[int, int, int], labels: list[str]) -> None:
        import rerun as rr

        from radlog.export.views import project_radar_px

        if ext is None or self.ctx.intrinsics is None:
            return
        uv, ok = project_radar_px(xyz, ext.R, ext.t_m, self.ctx.intrinsics)
        self.rec.log(
            f"world/camera/image/{name}",
            rr.Points2D(
                uv[ok], colors=[color], radii=6.0, labels=[lab for lab, k in zip(labels, ok, strict=True) if k]
            ),
        )

    def radar_points(self, message: Any) -> None:
        import rerun as rr

        from radlog.export.views import point_cloud_fields

        msg = message.decode()
        fields = [(f.name, int(f.offset), int(f.type)) for f in msg.fields]
        cols = point_cloud_fields(bytes(msg.data), int(msg.point_stride), fields, ("x", "y", "z"))
        xyz = np.stack([cols["x"], cols["y"], cols["z"]], axis=-1)
        if msg.HasField("pose"):
            from radlog.geometry.se3 import quat_to_matrix

            q = msg.pose.orientation
            quat = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
            if np.any(quat):
                xyz = xyz @ quat_to_matrix(quat / np.linalg.norm(quat)).T
            p = msg.pose.position
            xyz = xyz + np.array([p.x, p.y, p.z])
        self.rec.log("world/radar/points", rr.Points3D(xyz, colors=[_YELLOW], radii=0.08))

    def range_azimuth(self, message: Any) -> None:
        import rerun as rr

        from radlog.export.views import raw_image_array

        if not self.config.range_azimuth:
            return
        msg = message.decode()
        img = raw_image_array(msg.encoding, int(msg.width), int(msg.height), int(msg.step), bytes(msg.data))
        self.rec.log("radar/range_azimuth", rr.Image(img))

    def camera_detections(self, message: Any) -> None:
        import rerun as rr

        msg = message.decode()
        boxes = np.array([[d.x_min, d.y_min, d.x_max, d.y_max] for d in msg.detections], dtype=np.float64)
        labels = [f"{d.class_name} {d.score:.2f}" for d in msg.detections]
        self.rec.log(
            "world/camera/image/detections",
            rr.Boxes2D(array=boxes.reshape(-1, 4), array_format=rr.Box2DFormat.XYXY, labels=labels, colors=[_CYAN]),
        )

    def calib_pairs(self, message: Any) -> None:
        import rerun as rr

        from radlog.export.views import pixel_errors_px, project_radar_px

        msg = message.decode()
        pairs = list(msg.pairs)
        xyz = np.array(
            [[p.radar_x, p.radar_y, p.radar_z if p.HasField("radar_z") else np.nan] for p in pairs], dtype=np.float64
        ).reshape(-1, 3)
        uv = np.array([[p.u, p.v] for p in pairs], dtype=np.float64).reshape(-1, 2)
        used = np.array([not p.cut_by for p in pairs], dtype=bool)  # correspondences; the others are cut matches
        colors = np.where(used[:, None], np.array(_MAGENTA, np.uint8), np.array(_GREY, np.uint8)).astype(np.uint8)
        self.pair_frame += 1
        keys = [_pair_key(p, self.pair_frame, i) for i, p in enumerate(pairs)]
        self.rec.log(
            "world/radar/pairs",
            rr.Points3D(np.where(np.isfinite(xyz), xyz, 0.0), colors=colors.reshape(-1, 3), radii=0.2),
        )
        self.rec.log("world/camera/image/pairs_pixel", rr.Points2D(uv, colors=colors.reshape(-1, 3), radii=4.0))
        self.traj_image.add(keys, uv)
        ext = self.ctx.estimate_at(message.log_time_ns)
        if ext is not None and self.ctx.intrinsics is not None and len(pairs):
            proj, ok = project_radar_px(xyz, ext.R, ext.t_m, self.ctx.intrinsics)
            ok &= used  # lines and residuals: the correspondences only
            strips = [np.stack([uv[i], proj[i]]) for i in np.flatnonzero(ok)]
            self.rec.log("world/camera/image/pairs", rr.LineStrips2D(strips, colors=[_MAGENTA], radii=1.5))
            self.traj_radar.add([k for k, o in zip(keys, ok, strict=True) if o], proj[ok])
            err = pixel_errors_px(proj[ok], uv[ok])
            if err.size:
                self.rec.log("plots/residuals/pairs_frame_mean_px", rr.Scalars([float(np.mean(err))]))
        t = message.log_time_ns
        if self.traj_next_ns is None or t >= self.traj_next_ns:
            self.log_trajectories()
            self.traj_next_ns = t + round(self.config.trajectory_update_s * 1e9)

    def log_trajectories(self) -> None:
        import rerun as rr

        for name, acc, color in (
            ("trajectory_image", self.traj_image, _CYAN),
            ("trajectory_radar", self.traj_radar, _GREEN),
        ):
            if not len(acc):
                continue
            strips, singles = acc.strips()
            if strips:
                self.rec.log(f"world/camera/image/{name}", rr.LineStrips2D(strips, colors=[color], radii=1.0))
            if singles.size:
                self.rec.log(f"world/camera/image/{name}_points", rr.Points2D(singles, colors=[color], radii=2.0))

    def calib_extrinsic(self, message: Any) -> None:
        if self.ctx.from_results:
            return  # the results carry the same estimates, with their residuals
        from radlog.geometry.extrinsic_io import from_frame_transform

        ext = _camera_from_radar(from_frame_transform(message.decode()))
        if ext is not None:
            self._plot_extrinsic("plots/extrinsic", ext)
            self._log_camera_pose(ext)

    def calib_result(self, message: Any) -> None:
        import rerun as rr

        msg = message.decode()
        ext = _extrinsic_from_result(msg)
        if ext is None:
            self.rec.log("log/calibration", rr.TextLog(f"no estimate: {msg.message}", level=rr.TextLogLevel.WARN))
            return
        ext = _camera_from_radar(ext)
        if ext is None:
            return
        self._plot_extrinsic("plots/extrinsic", ext)
        self._log_camera_pose(ext)
        for name in ("mare_px_all", "mare_px_inliers", "rmsre_px_all", "rmsre_px_inliers"):
            self.rec.log(f"plots/residuals/{name}", rr.Scalars([float(getattr(msg, name))]))
        if msg.num_points:
            self.rec.log("plots/residuals/inlier_fraction", rr.Scalars([msg.num_inliers / msg.num_points]))
        if self.ctx.nominal is not None:
            from radlog.geometry.se3 import rotation_distance_rad

            d_rot = float(np.degrees(rotation_distance_rad(ext.R, self.ctx.nominal.R)))
            d_t = float(np.linalg.norm(ext.t_m - self.ctx.nominal.t_m)) * 100.0
            self.rec.log("plots/nominal_difference/rotation_deg", rr.Scalars([d_rot]))
            self.rec.log("plots/nominal_difference/translation_cm", rr.Scalars([d_t]))
        self.rec.log(
            "log/calibration",
            rr.TextLog(
                f"estimate: {msg.num_inliers}/{msg.num_points} inliers, MARE {msg.mare_px_inliers:.2f} px (inliers)"
                + (" DECALIBRATED" if msg.decalibrated else ""),
                level=rr.TextLogLevel.WARN if msg.decalibrated else rr.TextLogLevel.INFO,
            ),
        )

    def tf_static(self, message: Any) -> None:
        if self.ctx.nominal is not None:
            self._plot_extrinsic("plots/extrinsic_nominal", self.ctx.nominal)

    def _plot_extrinsic(self, base: str, ext: Any) -> None:
        import rerun as rr

        from radlog.export.views import mount_angles_deg

        angles = mount_angles_deg(ext.R)
        for axis, a, t in zip("xyz", angles, ext.t_m, strict=True):
            self.rec.log(f"{base}/rotation_{axis}_deg", rr.Scalars([float(a)]))
            self.rec.log(f"{base}/translation_{axis}_cm", rr.Scalars([float(t) * 100.0]))


def _pair_key(pair: Any, frame: int, index: int) -> tuple[Any, ...]:
    """Track key of a correspondence: its radar object id, else its camera object id, else unique to it."""
    if pair.HasField("radar_object_id"):
        return ("radar", int(pair.radar_object_id))
    if pair.HasField("camera_object_id"):
        return ("camera", int(pair.camera_object_id))
    return ("pair", frame, index)


_HANDLERS: dict[str, Callable[[_Drawer, Any], None]] = {
    Topic.CAMERA_IMAGE: _Drawer.camera_image,
    Topic.RADAR_DETECTIONS: _Drawer.radar_detections,
    Topic.RADAR_POINTS: _Drawer.radar_points,
    Topic.RADAR_RANGE_AZIMUTH: _Drawer.range_azimuth,
    Topic.CAMERA_DETECTIONS: _Drawer.camera_detections,
    Topic.CALIB_PAIRS: _Drawer.calib_pairs,
    Topic.CALIB_EXTRINSIC: _Drawer.calib_extrinsic,
    Topic.CALIB_RESULT: _Drawer.calib_result,
    Topic.TF_STATIC: _Drawer.tf_static,
}


# ------------------------------------------------------------------------------------------------------------
# entry point


@contextmanager
def _seekable_input(input: str) -> Iterator[str]:
    """``input`` itself, or stdin spooled to a temporary file (removed afterwards)."""
    if input != "-":
        if not os.path.exists(input):
            raise InputError(f"{input}: no such file")
        yield input
        return
    fd, tmp = tempfile.mkstemp(prefix="radlog-export-", suffix=".mcap")
    try:
        with os.fdopen(fd, "wb") as f:
            shutil.copyfileobj(sys.stdin.buffer, f)
        yield tmp
    finally:
        Path(tmp).unlink(missing_ok=True)


def _recording_id(path: str, config: RerunExportConfig) -> uuid.UUID:
    """A recording id that depends only on the input log and the config (same log, same id).

    The log's size and its last MiB (the MCAP summary: chunk indexes with their CRCs) fingerprint it cheaply.
    """
    import hashlib

    digest = hashlib.sha256(repr(config).encode())
    with open(path, "rb") as f:
        size = f.seek(0, os.SEEK_END)
        f.seek(max(0, size - (1 << 20)))
        digest.update(size.to_bytes(8, "little"))
        digest.update(f.read())
    return uuid.UUID(bytes=digest.digest()[:16], version=4)


def _check_output(output: str) -> Path:
    if output in ("", "-"):
        raise InputError("radlog export rerun needs an output path (-o X.rrd); an .rrd cannot go to stdout")
    out = Path(output)
    if out.is_dir():
        raise OutputError(f"{out}: is a directory")
    if not out.parent.resolve().is_dir():
        raise OutputError(f"{out}: the folder {out.parent} does not exist")
    check_writable(out, "recording")
    return out


FLUSH_POLL_S = 0.5
"""How long one wait for rerun's file writer to flush lasts before the file's growth is checked."""
FLUSH_STALL_S = 15.0
"""A flush that has not completed, while the file has not grown for this long, has failed."""


class _SinkStoppedError(Exception):
    """rerun's file writer stopped before the recording was flushed; ``reason`` says why, in one line."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def _close_file_sink(rec: Any, tmp: Path) -> None:
    """Flush the recording ``rec`` into its file ``tmp`` and close it, or raise :class:`_SinkStoppedError`.

    rerun's file writer (0.41) stops at its first failed write (a full disk, a file size limit). A flush after
    that either says so or, depending on timing, never completes, and a ``disconnect`` then blocks for good. So
    the flush waits in steps of :data:`FLUSH_POLL_S` for as long as the file still grows, and gives up once it has
    not grown for :data:`FLUSH_STALL_S`; the caller must then not disconnect (:func:`_abandon`).
    """
    size, grown_at = -1, time.monotonic()
    while True:
        try:
            rec.flush(timeout_sec=FLUSH_POLL_S)
            break
        except RuntimeError as err:
            if "timed out" not in str(err):
                raise _SinkStoppedError(_write_failure(tmp, _one_line(err))) from err
        now = tmp.stat().st_size if tmp.exists() else -1
        if now != size:
            size, grown_at = now, time.monotonic()
        elif time.monotonic() - grown_at > FLUSH_STALL_S:
            raise _SinkStoppedError(_write_failure(tmp, f"rerun's file writer stalled for {FLUSH_STALL_S:.0f} s"))
    try:
        rec.disconnect()
    except RuntimeError as err:
        raise _SinkStoppedError(_write_failure(tmp, _one_line(err))) from err


def _write_failure(tmp: Path, reason: str) -> str:
    """Why writing ``tmp`` failed: the OS's own words where one more byte cannot be written, else ``reason``.

    rerun reports a failed write only as "File-writer thread shut down prematurely" (the errno goes to its log);
    the temporary is deleted afterwards, so appending to it to learn the cause harms nothing.
    """
    try:
        with tmp.open("ab") as probe:
            probe.write(b"\0")
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as err:
        return err.strerror or str(err)
    return reason


def _abandon(rec: Any) -> None:
    """Give up on ``rec`` without the ``disconnect`` that would block on its stopped writer (see above).

    Dropping the recording disconnects it too (``RecordingStream.__del__``, at the latest when the interpreter
    exits), and so does rerun's exit hook: the hook is removed and the recording is given a reference that is never
    released, so that the process can still exit.
    """
    import ctypes

    import rerun as rr

    ctypes.pythonapi.Py_IncRef(ctypes.py_object(rec))
    rr.unregister_shutdown()


def export_rerun(
    config: RerunExportConfig,
    input: str,
    output: str,
    *,
    quiet: bool | None = None,
    salvage: bool = False,
    warn: Callable[[str], None] | None = None,
) -> ExportReport:
    """Export the log ``input`` (path or ``-``) to the rerun recording ``output`` (atomically).

    Raises :class:`InputError` / :class:`LogFormatError` when the input cannot be read at all (not an MCAP
    log, no such file; a truncated log unless ``salvage``) or the output cannot be written; per-channel
    failures are warnings (``warn``, default: ``radlog: warning: …`` on stderr) listed in the report.
    """
    import rerun as rr

    from radlog.logio.reader import open_log
    from radlog.progress import Progress

    config.validate()
    t_start = time.perf_counter()
    out = _check_output(output)
    report = ExportReport(output=str(out))

    def _warn(text: str) -> None:
        report.warnings.append(text)
        if warn is not None:
            warn(text)
        else:
            print(f"radlog: warning: {text}", file=sys.stderr)

    with _seekable_input(input) as path:
        name = "<stdin>" if input == "-" else input
        ctx = _read_context(path, _warn, salvage)
        if ctx.intrinsics is None:
            _warn(f"{name}: no {Topic.CAMERA_CALIBRATION}: no pinhole, no projections into the image")
        if not ctx.estimates and ctx.nominal is None:
            _warn(f"{name}: no extrinsic ({Topic.CALIB_RESULT}, {Topic.CALIB_EXTRINSIC} or {Topic.TF_STATIC})")
        remove_stale_temps(out)
        tmp = temp_path_for(out, suffix=".rrd")
        rec = rr.RecordingStream(config.application_id, recording_id=_recording_id(path, config), send_properties=False)
        # rerun stamps every row with its own wall-clock `log_time`, which would overwrite the log's times on
        # our timeline of that name (and make every export differ): the log's own times only
        rec.set_log_time_enabled(False)
        stopped = False  # rerun's file writer stopped on a failed write: the recording cannot be closed
        try:
            try:
                rec.save(str(tmp))
            except RuntimeError as err:  # rerun reports I/O failures as RuntimeError
                raise OutputError(f"{out}: cannot write: {_one_line(err)}") from err
            drawer = _Drawer(rec, ctx, config)
            drawer.log_static()
            failed: set[str] = set()
            size = os.path.getsize(path)
            with (
                open_log(path, salvage=salvage) as reader,
                Progress(size, "export rerun", unit="B", quiet=quiet) as progress,
            ):
                for m in reader.messages(topics=DRAWN_TOPICS):
                    if m.topic in failed:
                        continue
                    try:
                        drawer.draw(m)
                    except Exception as err:
                        failed.add(m.topic)
                        _warn(f"{name}: {m.topic}: cannot be exported ({_one_line(err)}); channel skipped")
                        continue
                    report.counts[m.topic] += 1
                    progress.update(reader.bytes_read)
                progress.update(size)
            drawer.log_trajectories()
            try:
                _close_file_sink(rec, tmp)
            except _SinkStoppedError as err:
                stopped = True
                raise OutputError(f"{out}: cannot write: {err.reason}") from err
            if not tmp.exists():
                raise OutputError(f"{out}: rerun wrote no file")
            os.replace(tmp, out)
        except BaseException as err:
            if stopped:
                _abandon(rec)
            else:
                try:
                    rec.disconnect()
                except Exception:
                    pass
            tmp.unlink(missing_ok=True)
            if isinstance(err, OSError):
                raise OutputError(f"{out}: cannot write: {err.strerror or err}") from err
            raise
    report.wall_s = time.perf_counter() - t_start
    return report


def format_report(report: ExportReport) -> str:
    """A short human summary (for stderr)."""
    parts = ", ".join(f"{topic} {n}" for topic, n in sorted(report.counts.items())) or "nothing"
    text = f"wrote {report.output} ({parts}; {report.wall_s:.1f} s)"
    if report.warnings:
        text += f"; {len(report.warnings)} warning(s)"
    return text + f"\nopen it with: rerun {report.output}"


__all__ = [
    "CONTEXT_TOPICS",
    "DRAWN_TOPICS",
    "TIMELINE",
    "ExportReport",
    "RerunExportConfig",
    "export_rerun",
    "format_report",
]
