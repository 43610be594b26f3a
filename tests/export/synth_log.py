"""A small synthetic radlog log (every channel the rerun export draws), for the export and audit tests.

Not a test module: loaded by path from the tests that need it.  Built with the logio writer from synthetic
messages: pairs with a known T_camera_radar (tests/calib/synth_pairs.py), radar detections at the radar side of
the pairs, images, a range-azimuth heatmap, camera boxes, a nominal /tf_static and a /calib/result.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
from _testload import load_helper


def load_synth_pairs() -> Any:
    return load_helper("radlog_tests_synth_pairs", "calib/synth_pairs.py")


@dataclasses.dataclass(frozen=True)
class SynthLogConfig:
    """Config recorded by the tests' hand-made logs."""

    purpose: str = "export/audit test input"
    """Why the log exists."""


def rotation_about_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]])


def write_log(
    path: Path,
    *,
    seed: int = 3,
    duration_s: float = 4.0,
    images: bool = True,
    pairs: bool = True,
    result: bool = True,
    nominal_offset_deg: float | None = 0.0,
    corrupt_topic: str | None = None,
) -> Any:
    """Write the log; returns the synth_pairs stream (with the true pose).

    ``nominal_offset_deg``: the nominal /tf_static is the true pose turned by this much about the camera y axis
    (None: no /tf_static).  ``corrupt_topic``: that channel's messages are written as undecodable bytes.
    """
    import cv2
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

    from radlog._proto.CalibrationResult_pb2 import CalibrationResult
    from radlog._proto.ImageDetections_pb2 import ImageDetection, ImageDetections
    from radlog._proto.RadarDetections_pb2 import RadarDetection, RadarDetections
    from radlog.calib.pairs_table import pairs_to_messages, validate_pairs
    from radlog.geometry.extrinsic_io import Extrinsic, to_frame_transform
    from radlog.geometry.radar_noise import RadarNoiseModel
    from radlog.geometry.se3 import matrix_to_quat
    from radlog.logio.timeconv import ns_to_timestamp, timestamp_to_ns
    from radlog.logio.topics import Topic
    from radlog.logio.writer import open_output
    from radlog.vision.intrinsics import to_foxglove_calibration

    sp = load_synth_pairs()
    noise = RadarNoiseModel(0.02, math.radians(0.3), math.radians(1.0))
    stream = sp.make_stream(
        seed, duration_s=duration_s, per_frame=4, outlier_fraction=0.1, pixel_sigma_px=1.0, noise=noise
    )
    import polars as pl

    # object ids as a tracker would give them (the k-th point of every frame is one object): Fig. 4 tracks
    df = validate_pairs(stream.table).with_columns(pl.col("radar_object_id") % 4)
    t0 = int(df["timestamp_ns"].min())
    r_true, t_true = stream.R_camera_radar, stream.t_camera_radar_m
    with open_output(path, stage="test", config=SynthLogConfig(), inputs=[]) as w:

        def put(topic: str, msg: Any, t_ns: int) -> None:
            if topic == corrupt_topic:
                w.write_raw(_channel(topic, type(msg)), b"\xff\xff\xff\x01garbage", t_ns)
            else:
                w.write(topic, msg, t_ns)

        put(Topic.CAMERA_CALIBRATION, to_foxglove_calibration(stream.intrinsics, t0), t0)
        if nominal_offset_deg is not None:
            nominal = Extrinsic(rotation_about_y(nominal_offset_deg) @ r_true, t_true)
            put(Topic.TF_STATIC, to_frame_transform(nominal, t0), t0)
        ok, jpg = cv2.imencode(".jpg", np.full((72, 128, 3), 90, np.uint8))
        if not ok:
            raise RuntimeError("cv2.imencode failed")
        messages = pairs_to_messages(df)
        for k, msg in enumerate(messages):
            t = timestamp_to_ns(msg.timestamp)
            if images:
                img = CompressedImage(
                    timestamp=ns_to_timestamp(t), frame_id="camera", format="jpeg", data=jpg.tobytes()
                )
                put(Topic.CAMERA_IMAGE, img, t)
                boxes = ImageDetections(timestamp=ns_to_timestamp(t), frame_id="camera", detector="test")
                for p in msg.pairs:
                    boxes.detections.append(
                        ImageDetection(x_min=p.u - 10, y_min=p.v - 10, x_max=p.u + 10, y_max=p.v + 10, class_name="car")
                    )
                put(Topic.CAMERA_DETECTIONS, boxes, t)
            dets = RadarDetections(timestamp=ns_to_timestamp(t), frame_id="radar", frame_index=k, detector="test")
            for p in msg.pairs:
                rng = math.sqrt(p.radar_x**2 + p.radar_y**2 + p.radar_z**2)
                dets.detections.append(
                    RadarDetection(x=p.radar_x, y=p.radar_y, z=p.radar_z, range_m=rng, score=20.0, class_name="car")
                )
            put(Topic.RADAR_DETECTIONS, dets, t)
            heat = (np.arange(32 * 16, dtype=np.uint32).reshape(32, 16) * 7 % 256).astype(np.uint8)
            raw = RawImage(
                timestamp=ns_to_timestamp(t), frame_id="radar", width=16, height=32, encoding="mono8", step=16
            )
            raw.data = heat.tobytes()
            put(Topic.RADAR_RANGE_AZIMUTH, raw, t)
            if pairs:
                put(Topic.CALIB_PAIRS, msg, t)
        if result:
            t1 = int(df["timestamp_ns"].max())
            n = df.height
            res = CalibrationResult(
                timestamp=ns_to_timestamp(t1),
                parent_frame_id="camera",
                child_frame_id="radar",
                status=CalibrationResult.OK,
                num_input=n,
                num_points=n,
                num_inliers=int(0.9 * n),
                mare_px_all=3.0,
                mare_px_inliers=1.2,
                rmsre_px_all=5.0,
                rmsre_px_inliers=1.5,
            )
            res.rotation_matrix.extend(r_true.reshape(-1).tolist())
            res.translation_m.extend(t_true.tolist())
            res.quaternion_xyzw.extend(matrix_to_quat(r_true).tolist())
            res.rotation_sigma_deg.extend([0.1, 0.1, 0.1])
            res.translation_sigma_cm.extend([1.0, 1.0, 1.0])
            put(Topic.CALIB_EXTRINSIC, to_frame_transform(Extrinsic(r_true, t_true), t1), t1)
            put(Topic.CALIB_RESULT, res, t1)
    return stream


def _channel(topic: str, cls: type[Any]) -> Any:
    """A well-formed channel of ``topic`` (its real schema) for writing bad payload bytes on it."""
    from radlog.logio.records import LogChannel, LogSchema
    from radlog.logio.schemas import file_descriptor_set

    full_name = cls.DESCRIPTOR.full_name
    return LogChannel(topic, "protobuf", LogSchema(full_name, "protobuf", file_descriptor_set(cls)))
