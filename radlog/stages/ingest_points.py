"""Ingest of point-cloud radar captures in the View-of-Delft (KITTI-like) layout.

A capture directory with

* ``radar/ID.bin`` — float32 points ``N x 7`` (x, y, z, RCS, v_r, v_r_compensated, time; VoD radar frame
  x forward, y left, z up), one file per frame;
* ``image_2/ID.jpg`` (or ``.png``) — the camera image of the same frame id (optional per frame);
* ``calib/ID.txt`` — KITTI calibration: ``P2`` -> intrinsics (K = P2[:, :3], no distortion: VoD images are
  rectified), ``Tr_velo_to_cam`` -> the nominal extrinsic on ``/tf_static`` (in VoD it maps *radar*
  coordinates to the camera; converted to radlog's radar frame, see
  :func:`radlog.radar.pointcloud.vod_extrinsic`).

becomes ``/radar/points`` (foxglove.PointCloud, radlog radar frame, float32 fields x, y, z, velocity (= v_r),
score (1 for every raw point), rcs, velocity_compensated, time), ``/camera/image`` (the file bytes, not
re-encoded), ``/camera/calibration`` and ``/tf_static``.  Frames are taken in frame-id order; VoD files carry
no clock, so the time of frame ``ID`` is ``start_time_ns + ID * frame_period_s`` (the numeric id is the
sensor's frame counter; VoD records at 10 Hz), and radar points and the image of a frame share that time.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from radlog.errors import CaptureFormatError, ConfigError, InputError

_IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


@dataclass(frozen=True)
class PointIngestConfig:
    """Resolved configuration of ingesting a View-of-Delft layout capture (recorded as provenance)."""

    capture_dir: str
    """The capture directory (radar/, image_2/, calib/)."""
    frame_period_s: float = 0.1
    """Time between consecutive frame ids (s); VoD: 0.1 (10 Hz)."""
    start_time_ns: int = 0
    """Time of frame id 0 (ns since the Unix epoch)."""
    compression: str = "zstd"
    """MCAP chunk compression: zstd, lz4 or none."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        if not self.frame_period_s > 0:
            raise ConfigError(f"--frame-period must be > 0 s, got {self.frame_period_s}")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"unknown compression '{self.compression}' (zstd, lz4 or none)")


@dataclass(frozen=True)
class PointIngestSummary:
    """What a point-cloud ingest wrote."""

    radar_frames: int
    """/radar/points messages."""
    camera_frames: int
    """/camera/image messages."""
    points: int
    """Radar points in all."""
    elapsed_s: float
    """Wall time (s)."""


def is_vod_capture(capture_dir: str | os.PathLike[str]) -> bool:
    """True when ``capture_dir`` has the View-of-Delft layout (a ``radar/`` folder of ``.bin`` files and ``calib/``)."""
    d = Path(capture_dir)
    return (d / "radar").is_dir() and (d / "calib").is_dir() and any((d / "radar").glob("*.bin"))


def _frame_ids(d: Path) -> list[str]:
    ids = sorted((p.stem for p in (d / "radar").glob("*.bin")), key=lambda s: (len(s), s))
    if not ids:
        raise InputError(f"{d / 'radar'}: no .bin point files")
    for i in ids:
        if not (i.isascii() and i.isdigit()):
            raise InputError(f"{d / 'radar' / (i + '.bin')}: frame id '{i}' is not a number")
    return ids


def _image_path(d: Path, frame_id: str) -> Path | None:
    for suffix in _IMAGE_SUFFIXES:
        p = d / "image_2" / f"{frame_id}{suffix}"
        if p.is_file():
            return p
    return None


def run_ingest_points(config: PointIngestConfig, output: str, *, quiet: bool | None = None) -> PointIngestSummary:
    """Write the MCAP log of a View-of-Delft layout capture to ``output`` (path or ``-``); see the module doc.

    Raises:
        InputError: missing files, unreadable points, calibration or images.
    """
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    from radlog.geometry.se3 import matrix_to_quat
    from radlog.logio import open_output
    from radlog.logio.timeconv import ns_to_timestamp
    from radlog.logio.topics import FrameId, Topic
    from radlog.progress import Progress
    from radlog.radar.pointcloud import read_kitti_calib, read_kitti_points, vod_extrinsic, vod_points
    from radlog.stages.detect import pack_point_cloud
    from radlog.vision.frames import check_image_bytes, image_size
    from radlog.vision.intrinsics import CameraIntrinsics, to_foxglove_calibration

    config.validate()
    start = time.monotonic()
    d = Path(config.capture_dir)
    if not is_vod_capture(d):
        raise InputError(f"{d}: not a View-of-Delft layout capture (needs radar/*.bin and calib/)")
    ids = _frame_ids(d)
    period_ns = config.frame_period_s * 1e9
    n_images = n_points = 0
    wrote_static = False
    with (
        open_output(output, stage="ingest", config=config, inputs=[str(d)], compression=config.compression) as out,
        Progress(len(ids), "radlog ingest", quiet=quiet) as progress,
    ):
        for fid in ids:
            t_ns = config.start_time_ns + round(int(fid) * period_ns)
            if not 0 <= t_ns < 2**63:
                raise InputError(
                    f"{d / 'radar' / (fid + '.bin')}: frame id {fid} puts the frame at {t_ns} ns, outside the "
                    "log's time range (0 .. 2**63 ns)"
                )
            calib_path = d / "calib" / f"{fid}.txt"
            image_path = _image_path(d, fid)
            image = None
            if image_path is not None:
                image = image_path.read_bytes()
                fmt = check_image_bytes(image, str(image_path))
            if not wrote_static:
                if not calib_path.is_file():
                    raise InputError(f"{calib_path}: calibration file not found")
                calib = read_kitti_calib(calib_path)
                r, t = vod_extrinsic(calib)
                tf = FrameTransform(
                    timestamp=ns_to_timestamp(t_ns), parent_frame_id=FrameId.CAMERA, child_frame_id=FrameId.RADAR
                )
                tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in t)
                q = matrix_to_quat(r)
                tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = (float(v) for v in q)
                out.write(Topic.TF_STATIC, tf, t_ns)
                if image is not None:
                    width, height = image_size(image, name=str(image_path))
                    k = calib.P2[:, :3]
                    try:
                        intr = CameraIntrinsics(
                            width=width, height=height, K=k, distortion_model="none", D=np.zeros(0), P=calib.P2
                        )
                    except InputError as err:
                        raise CaptureFormatError(f"{calib_path}: P2 is not a camera matrix: {err}") from err
                    out.write(Topic.CAMERA_CALIBRATION, to_foxglove_calibration(intr, t_ns), t_ns)
                wrote_static = True
            pts = vod_points(read_kitti_points(d / "radar" / f"{fid}.bin", 7))
            n = pts.xyz_m.shape[0]
            cloud = pack_point_cloud(
                {
                    "x": pts.xyz_m[:, 0],
                    "y": pts.xyz_m[:, 1],
                    "z": pts.xyz_m[:, 2],
                    "velocity": pts.radial_velocity_mps,
                    "score": np.ones(n),
                    "rcs": pts.rcs_dbsm,
                    "velocity_compensated": pts.velocity_compensated_mps,
                    "time": pts.time_s,
                },
                t_ns,
            )
            out.write(Topic.RADAR_POINTS, cloud, t_ns)
            n_points += n
            if image is not None:
                img = CompressedImage(timestamp=ns_to_timestamp(t_ns), frame_id=FrameId.CAMERA, data=image, format=fmt)
                out.write(Topic.CAMERA_IMAGE, img, t_ns)
                n_images += 1
            progress.advance()
    return PointIngestSummary(len(ids), n_images, n_points, time.monotonic() - start)


__all__ = ["PointIngestConfig", "PointIngestSummary", "is_vod_capture", "run_ingest_points"]
