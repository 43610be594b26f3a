"""Fitting the point-pair model (``radlog train point-model``) on simulated training captures.

Recipe (what :func:`train_point_model` does):

1. Simulate captures for the training seeds and scenarios (default parking-lot and street, seeds 1000–1005;
   evaluation uses seeds 0–99), ``seconds`` each, unless the work folder already holds them.
2. Run ingest → rad → detect on each with the detectors ``radlog calibrate`` uses (the radar detector of
   ``radar_detector``, the built-in camera detector): the offsets are those of the detectors at inference.
3. Associate each radar detection with the labelled object whose ground footprint (grown by 0.5 m) holds it, and each
   camera box with the labelled box of IoU ≥ 0.5 (objects cut by the image border left out); the labels give
   each object's 3D centre in the radar frame and, projected, in the image.  Classes are named as the
   detectors name them (:data:`DETECTOR_CLASS`: a parked car is a car), since at inference the pair's class is
   the camera's.  This is the only place labels
   are read, and it is training only.
4. :func:`radlog.calib.point_model.fit_point_model` per class; the file records seeds, counts and the command.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from radlog.calib.point_model import CameraSamples, PointModel, RadarSamples, fit_point_model
from radlog.errors import ConfigError

#: Default training seeds (disjoint from the evaluation seeds 0–99).
TRAIN_SEEDS: tuple[int, ...] = tuple(range(1000, 1006))

#: Simulator classes as the detectors name them (a parked car is a car to the camera); others are left out.
DETECTOR_CLASS: dict[str, str] = {"car": "car", "parked_car": "car", "person": "person", "cyclist": "cyclist"}


@dataclass(frozen=True)
class PointModelTrainConfig:
    """Options of ``radlog train point-model``."""

    seeds: tuple[int, ...] = TRAIN_SEEDS
    """Simulation seeds (keep them disjoint from the evaluation seeds 0–99)."""
    scenarios: tuple[str, ...] = ("parking-lot", "street")
    """Simulated scenarios; every seed is simulated in each."""
    seconds: float = 8.0
    """Length of each capture (s)."""
    min_samples: int = 30
    """Fewest samples for a class side to be fitted (otherwise the prior stays)."""
    radar_detector: str = "yolo"
    """``radlog detect --radar-detector`` of the training logs: the offsets are those of this detector's points
    (fit it for the detector the shipped discriminator pairs, which is the one calibrate runs)."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        if not self.seeds:
            raise ConfigError("--seeds: no seeds")
        if any(0 <= s < 100 for s in self.seeds):
            raise ConfigError("--seeds: seeds 0-99 are the evaluation seeds; train on others (e.g. 1000-1005)")
        if not (math.isfinite(self.seconds) and self.seconds > 0):
            raise ConfigError(f"--seconds must be > 0, got {self.seconds}")
        if self.min_samples < 1:
            raise ConfigError(f"--min-samples must be >= 1, got {self.min_samples}")
        from radlog.models.discriminator import check_trainable_radar_detector

        check_trainable_radar_detector(self.radar_detector)


def samples_from_log(det_log: str | Path, labels_path: str | Path) -> tuple[RadarSamples, CameraSamples]:
    """Radar and camera samples of one detection log, associated with its labels (training only)."""
    from radlog.geometry.projection import camera_model, project_camera_points
    from radlog.logio.reader import open_log
    from radlog.logio.topics import Topic
    from radlog.stages.match import GroundTruth, decode_image_detections, decode_radar_detections
    from radlog.vision.intrinsics import from_foxglove_calibration

    truth = GroundTruth(labels_path)
    r_cls: list[str] = []
    r_det: list[np.ndarray] = []
    r_cen: list[np.ndarray] = []
    r_key: list[str] = []
    c_cls: list[str] = []
    c_box: list[np.ndarray] = []
    c_uv: list[np.ndarray] = []
    c_key: list[str] = []
    cam: Any = None
    topics = {Topic.RADAR_DETECTIONS, Topic.CAMERA_DETECTIONS, Topic.CAMERA_CALIBRATION}
    with open_log(str(det_log)) as reader:
        for m in reader.messages(topics=topics):
            if m.topic == Topic.CAMERA_CALIBRATION:
                if cam is None:
                    intr = from_foxglove_calibration(m.decode(), source=f"{det_log}: {m.topic}")
                    cam = camera_model(intr.K, intr.D, intr.distortion_model)
                continue
            if m.topic == Topic.RADAR_DETECTIONS:
                frame = decode_radar_detections(m.decode(), m.log_time_ns)
                objs = {int(o["object_id"]): o for o in truth.radar.get(frame.frame_index, [])}
                for i, oid in enumerate(truth.radar_ids(frame)):
                    o = objs.get(int(oid))
                    if o is None or str(o["class"]) not in DETECTOR_CLASS:
                        continue
                    r_cls.append(DETECTOR_CLASS[str(o["class"])])
                    r_det.append(frame.xyz_m[i])
                    r_cen.append(np.asarray(o["box3d_radar"]["center_m"], dtype=np.float64))
                    r_key.append(f"{det_log}:{int(oid)}")
                continue
            if cam is None:
                continue
            image = decode_image_detections(m.decode(), m.log_time_ns)  # no tracks needed for association
            objs = {int(o["object_id"]): o for o in truth.camera.get(image.t_ns, [])}
            for j, oid in enumerate(truth.camera_ids(image)):
                o = objs.get(int(oid))
                if o is None or o.get("truncated", False) or str(o["class"]) not in DETECTOR_CLASS:
                    continue
                centre_cam = np.asarray(o["box3d_camera"]["center_m"], dtype=np.float64)[None, :]
                if centre_cam[0, 2] <= 0.5:
                    continue
                c_cls.append(DETECTOR_CLASS[str(o["class"])])
                c_box.append(image.boxes_px[j])
                c_uv.append(project_camera_points(centre_cam, cam)[0])
                c_key.append(f"{det_log}:{int(oid)}")
    radar = RadarSamples(
        r_cls,
        np.asarray(r_det, dtype=np.float64).reshape(-1, 3),
        np.asarray(r_cen, dtype=np.float64).reshape(-1, 3),
        r_key,
    )
    camera = CameraSamples(
        c_cls,
        np.asarray(c_box, dtype=np.float64).reshape(-1, 4),
        np.asarray(c_uv, dtype=np.float64).reshape(-1, 2),
        c_key,
    )
    return radar, camera


def _concat_radar(parts: Sequence[RadarSamples]) -> RadarSamples:
    return RadarSamples(
        [c for p in parts for c in p.class_name],
        np.concatenate([p.detection_m for p in parts]) if parts else np.zeros((0, 3)),
        np.concatenate([p.centre_m for p in parts]) if parts else np.zeros((0, 3)),
        [k for p in parts for k in p.object_key],
    )


def _concat_camera(parts: Sequence[CameraSamples]) -> CameraSamples:
    return CameraSamples(
        [c for p in parts for c in p.class_name],
        np.concatenate([p.boxes_px for p in parts]) if parts else np.zeros((0, 4)),
        np.concatenate([p.centre_uv_px for p in parts]) if parts else np.zeros((0, 2)),
        [k for p in parts for k in p.object_key],
    )


def train_point_model(
    config: PointModelTrainConfig,
    work_dir: str | Path,
    out_path: str | Path,
    *,
    quiet: bool = False,
    command: str = "",
) -> PointModel:
    """The recipe of the module doc: simulate, detect, associate, fit, write ``out_path``."""
    from radlog.models.discriminator_train import detections_log, training_capture

    config.validate()
    t0 = time.monotonic()
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    radar_parts: list[RadarSamples] = []
    camera_parts: list[CameraSamples] = []
    for scenario in config.scenarios:
        for seed in config.seeds:
            cap = training_capture(work, scenario, seed, config.seconds)
            # the detectors calibrate runs: the default radar detector and the built-in camera detector
            log = detections_log(
                cap,
                radar_detector=config.radar_detector,
                radar_features="none",
                camera_embedding="crop-cnn-v1",
                camera_detector="builtin",
                quiet=True,
            )
            r, c = samples_from_log(log, cap / "labels.jsonl")
            radar_parts.append(r)
            camera_parts.append(c)
            if not quiet:
                print(
                    f"train: {scenario} seed {seed}: {len(r.class_name)} radar, {len(c.class_name)} camera samples",
                    file=sys.stderr,
                )
    radar, camera = _concat_radar(radar_parts), _concat_camera(camera_parts)
    info = {
        "seeds": list(config.seeds),
        "scenarios": list(config.scenarios),
        "seconds": config.seconds,
        "radar_samples": len(radar.class_name),
        "camera_samples": len(camera.class_name),
        "radar_detector": config.radar_detector,
        "camera_detector": "builtin",
        "elapsed_s": 0.0,
        "command": command,
    }
    model = fit_point_model(radar, camera, min_samples=config.min_samples, fit_info=info)
    info["elapsed_s"] = round(time.monotonic() - t0, 1)
    model = PointModel(model.classes, model.default, model.pixel_sigma_floor_px, str(out_path), info)
    model.save(out_path)
    return model


__all__ = [
    "DETECTOR_CLASS",
    "TRAIN_SEEDS",
    "PointModelTrainConfig",
    "samples_from_log",
    "train_point_model",
]
