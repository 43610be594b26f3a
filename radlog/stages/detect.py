"""The ``detect`` stage: radar and camera detections.

Inputs -> outputs (DESIGN.md channels):

* ``/radar/rad`` (radlog.RadCube) -> ``/radar/detections`` (radlog.RadarDetections) + ``/radar/points``
  (foxglove.PointCloud of the detections: fields x, y, z, velocity, score; ``pose`` identity; frame ``radar``),
  with CFAR (:mod:`radlog.radar.cfar`).
* ``/radar/points`` of a point-cloud radar (any layout other than the detections' own x, y, z, velocity,
  score; e.g. what the point-cloud ingest writes) -> ``/radar/detections`` by clustering
  (:mod:`radlog.radar.pointcloud`); the raw point cloud stays on ``/radar/points``.  A ``/radar/points``
  message with exactly the detections' layout is a previous run's output and is replaced.
* ``/camera/image`` (foxglove.CompressedImage) -> ``/camera/detections`` (radlog.ImageDetections, one per image)
  and ``/camera/annotations`` (foxglove.ImageAnnotations: boxes as line loops, labels as texts), with the
  built-in network (default; :mod:`radlog.vision.detectors`), a YOLOv5/v8 ONNX model (``onnx:PATH``) or
  imported boxes (``import:PATH``).  Every box gets the same detector-independent embedding of its crop
  (``crop-cnn-v1``, :mod:`radlog.models.image_embedding`; or ``crop-hist-hog-v1``).  Large JPEGs are decoded at
  half size (the detector downscales anyway); boxes are always written in full-image pixels.

A log without camera images still gets radar detections and the reverse.  ``/radar/rad`` is dropped by
default (heavy; the matcher needs only detections): ``--keep /radar/rad`` keeps it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import ConfigError, LogFormatError
from radlog.logio.records import LogMessage
from radlog.logio.stage import OutMessage, StageSpec
from radlog.logio.topics import FrameId, Topic
from radlog.radar.cfar import CfarParams, RadarObjects
from radlog.radar.pointcloud import ClusterParams, RadarPoints

RADAR_DETECTORS: tuple[str, ...] = ("auto", "yolo", "cfar", "none")
#: Camera detectors (``--camera-detector``); PATH stands for a file.
CAMERA_DETECTORS: tuple[str, ...] = ("builtin", "builtin:WEIGHTS", "onnx:PATH", "import:PATH", "none")
#: Field names of the /radar/points clouds this stage writes for detections.
DETECTION_POINT_FIELDS: tuple[str, ...] = ("x", "y", "z", "velocity", "score")

#: Messages read (decompressed, CRC-checked) ahead of the detectors by a second thread (radlog.logio.stage).
READ_AHEAD: int = 4
#: Batches (of radlog.logio.stage.PREFETCH_BATCH consumed messages) decoded and run through the detectors
#: (:meth:`DetectStage.prefetch_batch`) on a third thread, ahead of the features, embeddings and output messages.
PREFETCH: int = 2

_ENCODING_NAMES = {1: "magnitude_float16", 2: "db_float16", 3: "complex64"}
_FLOAT32 = 7  # foxglove.PackedElementField.NumericType.FLOAT32
_LINE_LOOP = 2  # foxglove.PointsAnnotation.Type.LINE_LOOP

SPEC = StageSpec(
    "detect",
    consumes={Topic.RADAR_RAD, Topic.RADAR_POINTS, Topic.CAMERA_IMAGE},
    produces={Topic.RADAR_DETECTIONS, Topic.RADAR_POINTS, Topic.CAMERA_DETECTIONS, Topic.CAMERA_ANNOTATIONS},
    requires=(),
    default_drop={Topic.RADAR_RAD},
)
"""Channel contract of the stage (raw point clouds on /radar/points are re-emitted by the stage itself)."""


@dataclass(frozen=True)
class DetectStageConfig:
    """Resolved configuration of ``radlog detect`` (recorded as provenance)."""

    radar_detector: str = "auto"
    """yolo: the learned RAD detector (radlog.models.radar_yolo) on cubes (a cube of another shape than its
    weights' is an error); cfar: CFAR on cubes; auto: yolo on cubes of its weights' shape, cfar on others; none:
    no radar detections.  Raw /radar/points point clouds are clustered whichever is chosen."""
    radar_weights: str = ""
    """Weights of the yolo radar detector; empty: the shipped radlog/models/weights/radar_detector.pt."""
    radar_features: str = "auto"
    """3D-CNN radar features (embedding radar-3dcnn-v1 and class of every cube detection, yolo and cfar alike):
    auto: the shipped weights, on cubes of the shape they were trained on (other cubes keep the detector's own
    embedding); none: keep the detector's own embedding; a PATH: those weights, on every cube."""
    threads: int = 1
    """torch CPU threads of the stage's networks (radar and camera alike; set when the stage starts).  Its
    networks are small: one thread is as fast as two on an idle 2-core CPU and several times faster on a
    busy one (OpenMP workers wait for descheduled peers)."""
    yolo_threshold: float = 0.3
    """yolo: objectness x class probability a box needs to be reported."""
    camera_detector: str = "builtin"
    """builtin (radlog's own network; builtin:WEIGHTS for other weights of it), onnx:PATH (a YOLOv5/YOLOv8
    ONNX model via cv2.dnn), import:PATH (CSV / parquet / MCAP with foxglove ImageAnnotations) or none."""
    camera_score_threshold: float = 0.3
    """builtin / onnx: the confidence a camera box needs."""
    camera_embedding: str = "crop-cnn-v1"
    """Embedding of every camera box, whichever detector drew it: crop-cnn-v1 (the shipped learned crop
    embedding, radlog.models.image_embedding) or crop-hist-hog-v1 (a fixed colour/gradient descriptor)."""
    cfar: CfarParams = field(default_factory=CfarParams)
    """CFAR options."""
    cluster: ClusterParams = field(default_factory=ClusterParams)
    """Point-clustering options (point-cloud radars)."""
    match_tolerance_ns: int = 1_000_000
    """An imported detection belongs to the image within this many ns of its timestamp."""
    compression: str = "zstd"
    """MCAP chunk compression of the output: zstd, lz4 or none."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        if self.radar_detector not in RADAR_DETECTORS:
            raise ConfigError(
                f"unknown radar detector '{self.radar_detector}' (available: {', '.join(RADAR_DETECTORS)})"
            )
        if self.threads < 1:
            raise ConfigError(f"threads must be >= 1, got {self.threads}")
        if not 0.0 < self.yolo_threshold < 1.0:
            raise ConfigError(f"yolo threshold must be within (0, 1), got {self.yolo_threshold}")
        cam = self.camera_detector
        if cam not in ("none", "builtin") and not any(
            cam.startswith(p) and len(cam) > len(p) for p in ("import:", "onnx:", "builtin:")
        ):
            raise ConfigError(
                f"unknown camera detector '{cam}' (available: builtin, builtin:WEIGHTS, onnx:PATH, import:PATH, none)"
            )
        if not 0.0 < self.camera_score_threshold < 1.0:
            raise ConfigError(f"camera score threshold must be within (0, 1), got {self.camera_score_threshold}")
        if self.camera_embedding not in ("crop-cnn-v1", "crop-hist-hog-v1"):
            raise ConfigError(
                f"unknown camera embedding '{self.camera_embedding}' (available: crop-cnn-v1, crop-hist-hog-v1)"
            )
        self.cfar.validate()
        self.cluster.validate()
        if self.match_tolerance_ns < 0:
            raise ConfigError(f"match tolerance must be >= 0, got {self.match_tolerance_ns} ns")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"unknown compression '{self.compression}' (zstd, lz4 or none)")

    @property
    def import_path(self) -> str | None:
        """The file of ``import:PATH``, or None."""
        return self.camera_detector[len("import:") :] if self.camera_detector.startswith("import:") else None


# ----------------------------------------------------------------------------------------------- messages


def pack_point_cloud(columns: dict[str, npt.ArrayLike], t_ns: int, frame_id: str = FrameId.RADAR) -> Any:
    """A foxglove.PointCloud with float32 fields ``columns`` (name -> ``[N]``), identity ``pose``."""
    from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    from foxglove_schemas_protobuf.Pose_pb2 import Pose

    from radlog.logio.timeconv import ns_to_timestamp

    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype="<f4").reshape(-1) for n in names]) if names else None
    msg = PointCloud(
        timestamp=ns_to_timestamp(t_ns),
        frame_id=frame_id,
        pose=Pose(),
        point_stride=4 * len(names),
        fields=[PackedElementField(name=n, offset=4 * i, type=_FLOAT32) for i, n in enumerate(names)],  # type: ignore[arg-type]
        data=np.ascontiguousarray(data, dtype="<f4").tobytes() if data is not None else b"",
    )
    msg.pose.position.SetInParent()  # present (all zeros), not just defaulted
    msg.pose.orientation.w = 1.0
    return msg


def unpack_point_cloud(msg: Any, source: str = Topic.RADAR_POINTS) -> dict[str, npt.NDArray[np.float64]]:
    """The numeric fields of a foxglove.PointCloud as ``{name: [N] float64}``.

    Raises:
        LogFormatError: a stride or field that does not fit the data, or a numeric type radlog cannot read.
    """
    types = {1: "u1", 2: "i1", 3: "<u2", 4: "<i2", 5: "<u4", 6: "<i4", 7: "<f4", 8: "<f8"}
    stride = int(msg.point_stride)
    data = bytes(msg.data)
    if stride <= 0 or len(data) % stride:
        raise LogFormatError(f"{source}: point cloud of {len(data)} bytes does not fit its stride {stride}")
    n = len(data) // stride
    raw = np.frombuffer(data, dtype=np.uint8).reshape(n, stride)
    out: dict[str, npt.NDArray[np.float64]] = {}
    for f in msg.fields:
        dt = types.get(int(f.type))
        if dt is None:
            raise LogFormatError(f"{source}: point cloud field '{f.name}' has unknown numeric type {f.type}")
        size = np.dtype(dt).itemsize
        if f.offset + size > stride:
            raise LogFormatError(f"{source}: point cloud field '{f.name}' lies outside the point stride")
        out[f.name] = raw[:, f.offset : f.offset + size].copy().view(dt).reshape(n).astype(np.float64)
    return out


def radar_points_from_cloud(cols: dict[str, npt.NDArray[np.float64]], source: str) -> RadarPoints:
    """:class:`RadarPoints` from point-cloud columns x, y, z and velocity [, velocity_compensated, rcs, time].

    Raises:
        LogFormatError: x, y or z missing.
    """
    missing = [c for c in ("x", "y", "z") if c not in cols]
    if missing:
        raise LogFormatError(f"{source}: point cloud has no field(s) {', '.join(missing)}")
    n = cols["x"].shape[0]
    zeros = np.zeros(n)
    vel = cols.get("velocity", zeros)
    return RadarPoints(
        xyz_m=np.column_stack([cols["x"], cols["y"], cols["z"]]),
        radial_velocity_mps=vel,
        velocity_compensated_mps=cols.get("velocity_compensated", vel),
        rcs_dbsm=cols.get("rcs", zeros),
        time_s=cols.get("time", zeros),
    )


def radar_detections_message(
    objects: RadarObjects, t_ns: int, frame_index: int, detector: str, embedding_name: str, range_bins: int = 0
) -> Any:
    """radlog.RadarDetections of ``objects`` (``range_bins``: the cube's, 0 when they did not come from one)."""
    from radlog._proto import RadarDetections_pb2
    from radlog.logio.timeconv import ns_to_timestamp

    msg = RadarDetections_pb2.RadarDetections(
        timestamp=ns_to_timestamp(t_ns),
        frame_id=FrameId.RADAR,
        frame_index=frame_index,
        detector=detector,
        embedding_name=embedding_name,
        range_bins=range_bins,
    )
    for i in range(objects.count):
        d = msg.detections.add()
        d.x, d.y, d.z = (float(v) for v in objects.xyz_m[i])
        d.range_m = float(objects.range_m[i])
        d.azimuth_rad = float(objects.azimuth_rad[i])
        d.elevation_rad = float(objects.elevation_rad[i])
        d.radial_velocity_mps = float(objects.radial_velocity_mps[i])
        d.score = float(objects.score[i])
        d.class_name = objects.class_name[i]
        d.embedding.extend(np.asarray(objects.embedding[i], dtype=np.float64).tolist())
        d.has_elevation = bool(objects.has_elevation[i])
        d.num_cells = int(objects.num_cells[i])
        b = objects.bins[i]
        if np.all(b >= 0):
            d.has_bins = True
            (
                d.range_bin_min,
                d.range_bin_max,
                d.azimuth_bin_min,
                d.azimuth_bin_max,
                d.doppler_bin_min,
                d.doppler_bin_max,
            ) = (int(v) for v in b)
    return msg


def detection_points_message(objects: RadarObjects, t_ns: int) -> Any:
    """foxglove.PointCloud of the objects (x, y, z, velocity, score)."""
    return pack_point_cloud(
        {
            "x": objects.xyz_m[:, 0],
            "y": objects.xyz_m[:, 1],
            "z": objects.xyz_m[:, 2],
            "velocity": objects.radial_velocity_mps,
            "score": objects.score,
        },
        t_ns,
    )


def image_annotations_message(boxes_px: npt.NDArray[np.float64], labels: list[str], t_ns: int) -> Any:
    """foxglove.ImageAnnotations: each box as a LINE_LOOP (metadata class/score), its label as a text."""
    from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations

    from radlog.logio.timeconv import ns_to_timestamp

    msg = ImageAnnotations()
    ts = ns_to_timestamp(t_ns)
    for box, label in zip(boxes_px, labels, strict=True):
        x0, y0, x1, y1 = (float(v) for v in box)
        ann = msg.points.add()
        ann.timestamp.CopyFrom(ts)
        ann.type = _LINE_LOOP
        for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            q = ann.points.add()
            q.x, q.y = x, y
        ann.outline_color.r, ann.outline_color.g, ann.outline_color.b, ann.outline_color.a = 0.1, 0.9, 0.2, 1.0
        ann.thickness = 2.0
        cls, _, score = label.rpartition(" ")
        for key, value in (("class", cls), ("score", score)):
            kv = ann.metadata.add()
            kv.key, kv.value = key, value
        text = msg.texts.add()
        text.timestamp.CopyFrom(ts)
        text.position.x, text.position.y = x0, y0
        text.text = label
        text.font_size = 14.0
        text.text_color.r = text.text_color.g = text.text_color.b = text.text_color.a = 1.0
        text.background_color.a = 0.6
    return msg


# ----------------------------------------------------------------------------------------------- the stage


class _CubeWork(NamedTuple):
    """A /radar/rad message after :meth:`DetectStage.prefetch`: decoded, its power, the detector's output."""

    msg: Any
    power: Any
    """``[K, A, D]`` float32 power (a :class:`~radlog.radar.cfar.MagnitudePower` for a magnitude cube on the learned
    detector's path)."""
    elevation: Any
    range_m: npt.NDArray[Any]
    azimuth_sin: npt.NDArray[Any]
    velocity_mps: npt.NDArray[Any]
    pools: dict[int, Any]
    """Doppler-pooled power by group size (radlog.models.radar_features.doppler_pooled), shared by the models."""
    found: Any
    """yolo: DecodedBoxes of the cube (None until :meth:`DetectStage._detect_cubes` runs the detector); cfar: its
    RadarObjects."""
    yolo: bool = False
    """``found`` is the yolo detector's."""
    objects: Any = None
    """The cube's RadarObjects, with the 3D-CNN features where they run (set by :meth:`DetectStage.complete_batch`;
    None until then)."""
    detector: str = ""
    """Recorded as RadarDetections.detector."""
    embedding_name: str = ""
    """Recorded as RadarDetections.embedding_name."""


class _ImageWork(NamedTuple):
    """A /camera/image message after :meth:`DetectStage.prefetch`: decoded, the camera detector's boxes."""

    msg: Any
    t_ns: int
    boxes_px: npt.NDArray[np.float64]
    """``[N, 4]`` x_min, y_min, x_max, y_max in full-image px."""
    classes: list[str]
    scores: npt.NDArray[np.float64]
    decoded: Any
    """radlog.vision.detectors.decode_image's result, or None (imported boxes, none for this image)."""
    embedding: Any = None
    """``[N, E]`` the boxes' crop embeddings (set by :meth:`DetectStage.complete_batch`)."""
    complete: bool = False
    """The embeddings are made (:meth:`DetectStage.complete_batch`)."""


class DetectStage:
    """The :class:`~radlog.logio.stage.StageProcessor` of ``radlog detect``."""

    def __init__(self, config: DetectStageConfig, source: str) -> None:
        from radlog.vision.import_detections import ImageMatcher, load_imported_detections

        config.validate()
        self.config = config
        self.source = source
        self.radar_frames = 0
        self.images = 0
        self.radar_detections = 0
        self.camera_detections = 0
        self._matcher: ImageMatcher | None = None
        self._yolo: Any = None
        self._features: Any = None
        self._features_strict = config.radar_features not in ("auto", "none")
        self._features_note = False
        radar_nets = config.radar_detector in ("yolo", "auto") or (
            config.radar_detector != "none" and config.radar_features != "none"
        )
        if radar_nets or config.camera_detector != "none":
            from radlog.radar.dsp import import_torch

            import_torch().set_num_threads(config.threads)
        self._load_radar_models()
        path = config.import_path
        if path is not None:
            self._imported = load_imported_detections(path)
            self._matcher = ImageMatcher(self._imported, config.match_tolerance_ns)
            self._detector_name = f"import:{path.rsplit('/', 1)[-1]}"
        self._image_detector: Any = None
        self._embedder: Any = None
        if config.camera_detector != "builtin":  # a named model file: load it now (bad files fail early)
            self._load_camera_models()

    def _load_camera_models(self) -> None:
        """The image detector (builtin / onnx) and the crop embedding the config asks for (InputError if bad)."""
        from radlog.vision.detectors import DetectorOptions, make_detector

        cfg = self.config
        if cfg.camera_detector == "none":
            return
        if self._matcher is None and self._image_detector is None:
            self._image_detector = make_detector(
                cfg.camera_detector, DetectorOptions(score_threshold=cfg.camera_score_threshold)
            )
            self._detector_name = self._image_detector.name
        if self._embedder is None and cfg.camera_embedding == "crop-cnn-v1":
            from radlog.models.image_embedding import ImageEmbedder

            self._embedder = ImageEmbedder()

    def _load_radar_models(self) -> None:
        """Load the yolo detector and the 3D-CNN features the config asks for (InputError for bad weights)."""
        cfg = self.config
        if cfg.radar_detector in ("yolo", "auto"):
            from radlog.models.radar_yolo import RadarYoloDetector, default_detector_path

            self._yolo = RadarYoloDetector.load(cfg.radar_weights or default_detector_path(), cfg.yolo_threshold)
        if cfg.radar_detector != "none" and self._features_strict:
            from radlog.models.radar_features import RadarFeatureExtractor

            self._features = RadarFeatureExtractor.load(cfg.radar_features)

    def _detect_cubes(self, messages: Sequence[LogMessage]) -> list[_CubeWork]:
        """First half of /radar/rad messages (prefetch thread): decode, power, the detector itself (the yolo
        detector on all of them at once: a cube's boxes do not depend on the batch)."""
        works = [self._prepare_cube(m) for m in messages]
        batch = [i for i, w in enumerate(works) if w.yolo]
        if batch:
            groups = self._yolo.geo.doppler_groups
            pooled = [works[i].pools[works[i].power.shape[2] // groups] for i in batch]  # the detector's input
            found = self._yolo.predict([works[i].power for i in batch], pooled)
            for i, boxes in zip(batch, found, strict=True):
                works[i] = works[i]._replace(found=boxes)
        return works

    def _complete_cubes(self, works: list[_CubeWork]) -> list[_CubeWork]:
        """The works with their objects: each cube's, then the 3D-CNN features of all their boxes in one call."""
        from radlog.models.radar_dataset import CLASSES

        staged = [self._radar_objects(w) for w in works]
        todo = [i for i, (_, _, _, crops) in enumerate(staged) if crops is not None]
        if todo:
            results = self._features.features_many([staged[i][3] for i in todo])
            for i, (emb, prob) in zip(todo, results, strict=True):
                names = tuple(CLASSES[int(k)] for k in np.argmax(prob, axis=1)) if len(prob) else ()
                objects, name, _, _ = staged[i]
                staged[i] = (objects._replace(embedding=emb, class_name=names), name, self._features_name(), None)
        return [
            w._replace(objects=objects, detector=name, embedding_name=emb_name)
            for w, (objects, name, emb_name, _) in zip(works, staged, strict=True)
        ]

    def _prepare_cube(self, message: LogMessage) -> _CubeWork:
        """One cube decoded, with its power and pools, and its CFAR objects in ``found`` (yolo: None, the
        detector's boxes come from :meth:`_detect_cubes`)."""
        from radlog.radar.cfar import MagnitudePower, as_power_array, cube_power, detect_cube
        from radlog.stages.rad import cube_header, decode_cube

        raw = message.decode()
        msg = cube_header(raw)
        try:
            cube, elevation = decode_cube(raw)
        except LogFormatError as err:
            raise LogFormatError(f"{self.source}: {Topic.RADAR_RAD}: {err}") from err
        encoding = _ENCODING_NAMES.get(int(msg.encoding))
        if encoding is None:
            raise LogFormatError(f"{self.source}: {Topic.RADAR_RAD}: unknown encoding {msg.encoding}")
        # magnitudes are squared where read (the learned detector reads a pooled copy and a few boxes)
        power: Any = MagnitudePower(cube) if encoding == "magnitude_float16" else cube_power(cube, encoding)
        range_m = np.asarray(msg.range_m)
        azimuth_sin = np.asarray(msg.azimuth_sin)
        velocity_mps = np.asarray(msg.velocity_mps)
        pools: dict[int, Any] = {}
        # auto runs yolo only on cubes of its weights' shape; yolo itself refuses others (below)
        use_yolo = self._yolo is not None and (
            self.config.radar_detector == "yolo" or tuple(power.shape) == self._yolo.geo.cube_shape
        )
        if use_yolo:
            from radlog.models.radar_features import doppler_pooled

            geo = self._yolo.geo
            try:
                geo.check_cube(power.shape, f"{self.source}: {Topic.RADAR_RAD} frame {msg.frame_index}")
            except ConfigError as err:
                raise LogFormatError(f"{self.source}: {Topic.RADAR_RAD} frame {msg.frame_index}: {err}") from err
            group = power.shape[2] // geo.doppler_groups
            pools[group] = doppler_pooled(power, group)  # shared with the features' crops when groups agree
            found: Any = None  # the detector's boxes: _detect_cubes runs it on the batch
        else:
            power = as_power_array(power)
            found = detect_cube(power, range_m, azimuth_sin, velocity_mps, self.config.cfar, elevation_rad=elevation)
            if self.config.radar_features != "none" and found.count:
                from radlog.models.radar_features import FeatureGeometry, doppler_pooled

                feats = self._features  # None until the main thread loads them: then the shipped crop size
                crop = feats.geo.crop_size if feats is not None else FeatureGeometry().crop_size
                group = max(power.shape[2] // crop, 1)
                pools[group] = doppler_pooled(power, group)  # the crops' pooling, here rather than after
        return _CubeWork(msg, power, elevation, range_m, azimuth_sin, velocity_mps, pools, found, use_yolo)

    def _radar_objects(self, work: _CubeWork) -> tuple[RadarObjects, str, str, Any]:
        """(objects, detector name, embedding name, the 3D-CNN features' input or None) of one detected cube."""
        from radlog.radar.cfar import CFAR_EMBEDDING_NAME

        power = work.power
        if work.yolo:
            from radlog.models.radar_yolo import DETECTOR_NAME, boxes_to_objects

            objects = boxes_to_objects(
                work.found, power, work.elevation, work.range_m, work.azimuth_sin, work.velocity_mps, self._yolo.geo
            )
            name, emb_name = DETECTOR_NAME, "none"
        else:
            objects = work.found
            name, emb_name = f"cfar-{self.config.cfar.method}", CFAR_EMBEDDING_NAME
        if self.config.radar_features == "auto" and self._features is None and self._features_fit(power.shape):
            from radlog.models.radar_features import RadarFeatureExtractor, default_features_path

            self._features = RadarFeatureExtractor.load(default_features_path())  # on the first fitting cube
        if self._features is not None and (self._features_strict or self._features_fit(power.shape)):
            pool = work.pools.get(max(power.shape[2] // self._features.geo.crop_size, 1))  # when the detector made it
            return objects, name, emb_name, self._features_input(objects, power, work.range_m, work.azimuth_sin, pool)
        return objects, name, emb_name, None

    def _features_fit(self, shape: tuple[int, ...]) -> bool:
        """auto mode: the shipped features run on cubes of the shape the radar models were trained on."""
        from radlog.models.radar_yolo import YoloGeometry

        g = YoloGeometry()
        fits = tuple(shape) == (g.range_bins, g.azimuth_bins, g.doppler_bins)
        if not fits and not self._features_note:
            self._features_note = True
            import sys

            print(
                f"detect: note: cubes of shape {list(shape)} differ from the radar features' training cubes; "
                "the detections keep the detector's own embedding (--radar-features PATH forces the model)",
                file=sys.stderr,
            )
        return fits

    @staticmethod
    def _features_name() -> str:
        from radlog.models.radar_features import EMBEDDING_NAME

        return EMBEDDING_NAME

    @staticmethod
    def _features_input(
        objects: RadarObjects,
        power: Any,
        range_m: npt.NDArray[Any],
        azimuth_sin: npt.NDArray[Any],
        pooled: Any = None,
    ) -> tuple[Any, npt.NDArray[np.int64], npt.NDArray[Any], npt.NDArray[Any], Any]:
        """What the 3D-CNN features need for the objects' RAD boxes (a one-cell box where none):
        ``(power, bins, range_m, azimuth_sin, pooled)`` for :meth:`RadarFeatureExtractor.features_many`.

        ``pooled``: the cube's Doppler-pooled power for the crops (:func:`radlog.models.radar_features.doppler_pooled`).
        """
        bins = objects.bins[:, :4].copy()
        none = np.any(bins < 0, axis=1)
        if none.any():
            dr = float(range_m[1] - range_m[0]) if len(range_m) > 1 else 1.0
            du = float(azimuth_sin[1] - azimuth_sin[0]) if len(azimuth_sin) > 1 else 1.0
            r = np.clip(np.round((objects.range_m - range_m[0]) / dr), 0, len(range_m) - 1)
            u = objects.xyz_m[:, 0] / np.maximum(objects.range_m, 1e-9)
            a = np.clip(np.round((u - azimuth_sin[0]) / du), 0, len(azimuth_sin) - 1)
            bins[none] = np.stack([r, r, a, a], axis=1)[none].astype(np.int64)
        return power, bins, range_m, azimuth_sin, pooled

    def on_message(self, message: LogMessage) -> Iterable[OutMessage]:
        """Handle one /radar/rad, /radar/points or /camera/image message (both halves on this thread)."""
        return self.on_prefetched(message, self.prefetch(message))

    def prefetch(self, message: LogMessage) -> Any:
        """The half of the work that needs no stage state, run ahead on a second thread by ``run_stage``.

        Decoding, the cube's power and the radar detector; the image's decoding and the camera detector.  What
        follows (the 3D-CNN features, the crop embedding: :meth:`complete_batch`; the messages) is
        :meth:`on_prefetched`'s.
        """
        return self.prefetch_batch([message])[0]

    def prefetch_batch(self, messages: Sequence[LogMessage]) -> list[Any]:
        """:meth:`prefetch` of several messages, in order: the radar detector runs once on all their cubes, the
        camera detector once on all their images.  Each message's result is the same as :meth:`prefetch` gives
        it alone (the networks' outputs do not depend on the batch: :mod:`radlog.models.inference`), so the
        runners may group the messages as they like."""
        from radlog.logio.stage import batch_at

        cfg = self.config
        cubes = [m.topic == Topic.RADAR_RAD and cfg.radar_detector != "none" for m in messages]
        images = [m.topic == Topic.CAMERA_IMAGE and cfg.camera_detector != "none" for m in messages]
        radar = batch_at(messages, cubes, self._detect_cubes)
        camera = batch_at(messages, images, self._detect_images)
        return [c if c is not None else r for r, c in zip(radar, camera, strict=True)]

    def complete_batch(self, prefetched: Sequence[Any]) -> list[Any]:
        """The second networks on a batch of :meth:`prefetch_batch` results (caller's thread, in order): the 3D-CNN
        features once on all the cubes' boxes, the crop embedding once on all the images' boxes.  None and
        completed results pass unchanged; :meth:`on_prefetched` completes what was not."""
        from radlog.logio.stage import batch_at

        cubes = [isinstance(p, _CubeWork) and p.objects is None for p in prefetched]
        images = [isinstance(p, _ImageWork) and not p.complete for p in prefetched]
        radar = batch_at(prefetched, cubes, self._complete_cubes)
        camera = batch_at(prefetched, images, self._with_embeddings)
        out = list(prefetched)
        for k, (cube, image) in enumerate(zip(radar, camera, strict=True)):
            if cube is not None or image is not None:
                out[k] = cube if cube is not None else image
        return out

    def on_prefetched(self, message: LogMessage, prefetched: Any) -> Iterable[OutMessage]:
        """The messages to write for ``message``, given :meth:`prefetch`'s result for it (completed here where
        :meth:`complete_batch` has not)."""
        if prefetched is not None:
            prefetched = self.complete_batch([prefetched])[0]
        if message.topic == Topic.RADAR_RAD:
            return self._on_cube(message, prefetched) if prefetched is not None else []
        if message.topic == Topic.RADAR_POINTS:
            return self._on_points(message)
        self.images += 1
        return self._on_image(message, prefetched) if prefetched is not None else []

    def finish(self) -> Iterable[OutMessage]:
        """Check that every imported detection matched an image."""
        if self._matcher is not None:
            self._matcher.check_all_matched(self.images)
        return []

    def _on_cube(self, message: LogMessage, work: _CubeWork) -> list[OutMessage]:
        from radlog.logio.timeconv import timestamp_to_ns

        msg = work.msg
        objects, name, emb_name = work.objects, work.detector, work.embedding_name
        t_ns = timestamp_to_ns(msg.timestamp) if msg.HasField("timestamp") else message.log_time_ns
        self.radar_frames += 1
        self.radar_detections += objects.count
        return [
            OutMessage(
                Topic.RADAR_DETECTIONS,
                radar_detections_message(objects, t_ns, int(msg.frame_index), name, emb_name, len(work.range_m)),
                message.log_time_ns,
            ),
            OutMessage(Topic.RADAR_POINTS, detection_points_message(objects, t_ns), message.log_time_ns),
        ]

    def _on_points(self, message: LogMessage) -> list[OutMessage]:
        from radlog.logio.timeconv import timestamp_to_ns
        from radlog.radar.pointcloud import POINT_EMBEDDING_NAME, cluster_objects

        msg = message.decode()
        names = tuple(f.name for f in msg.fields)
        if names == DETECTION_POINT_FIELDS:
            return []  # a previous detect run's output: replaced by this run's
        outs = [OutMessage(Topic.RADAR_POINTS, msg, message.log_time_ns)]  # the raw cloud stays
        if self.config.radar_detector == "none":
            return outs
        points = radar_points_from_cloud(unpack_point_cloud(msg, f"{self.source}: {Topic.RADAR_POINTS}"), self.source)
        objects, _ = cluster_objects(points, self.config.cluster)
        t_ns = timestamp_to_ns(msg.timestamp) if msg.HasField("timestamp") else message.log_time_ns
        self.radar_frames += 1
        self.radar_detections += objects.count
        det = radar_detections_message(objects, t_ns, self.radar_frames - 1, "cluster-dbscan", POINT_EMBEDDING_NAME)
        outs.append(OutMessage(Topic.RADAR_DETECTIONS, det, message.log_time_ns))
        return outs

    def _detect_images(self, messages: Sequence[LogMessage]) -> list[_ImageWork]:
        """First half of /camera/image messages (prefetch thread): decode, the camera detector's boxes (one
        batched call of the builtin network for all the images)."""
        from radlog.logio.timeconv import timestamp_to_ns
        from radlog.vision.detectors import detect_images

        if not messages:
            return []
        if self._matcher is None and self._image_detector is None:
            self._load_camera_models()  # builtin: on the first image (a log without images needs no weights)
        works: list[_ImageWork] = []
        for message in messages:
            msg = message.decode()
            t_ns = timestamp_to_ns(msg.timestamp) if msg.HasField("timestamp") else message.log_time_ns
            if self._matcher is not None:
                idx = self._matcher.for_image(t_ns)
                imp = self._imported
                boxes = imp.boxes_px[idx]
                classes, scores = [imp.class_name[i] for i in idx], imp.score[idx]
                decoded = self._decode(msg, t_ns) if idx.size else None
            else:
                decoded = self._decode(msg, t_ns)
                boxes, classes, scores = np.zeros((0, 4)), [], np.zeros(0)
            works.append(_ImageWork(msg, t_ns, boxes, classes, scores, decoded))
        if self._matcher is None:
            found_all = detect_images(self._image_detector, [w.decoded.bgr for w in works])
            for k, (work, found) in enumerate(zip(works, found_all, strict=True)):
                s = work.decoded.scale  # detector px -> full image px (pixel centres at integers)
                boxes = np.array(
                    [[(v + 0.5) / s - 0.5 for v in (b.x_min, b.y_min, b.x_max, b.y_max)] for b in found],
                    dtype=np.float64,
                ).reshape(-1, 4)
                classes, scores = [b.class_name for b in found], np.array([b.score for b in found], dtype=np.float64)
                works[k] = work._replace(boxes_px=boxes, classes=classes, scores=scores)
        return works

    def _with_embeddings(self, works: list[_ImageWork]) -> list[_ImageWork]:
        """The works with their boxes' crop embeddings (crop-cnn-v1: one network call for all the images)."""
        with_boxes = [k for k, w in enumerate(works) if w.decoded is not None and len(w.classes)]
        crops = []
        for k in with_boxes:
            w = works[k]
            crops.append((w.decoded.bgr, (w.boxes_px + 0.5) * w.decoded.scale - 0.5))  # boxes in the decoded image
        if self._embedder is not None:
            embs = self._embedder.embed_many(crops)
        else:
            from radlog.vision.crop_embedding import crop_embedding

            embs = [np.stack([crop_embedding(img, b) for b in small]) for img, small in crops]
        out = [w._replace(complete=True) for w in works]
        for k, emb in zip(with_boxes, embs, strict=True):
            out[k] = out[k]._replace(embedding=emb)
        return out

    def _on_image(self, message: LogMessage, work: _ImageWork) -> list[OutMessage]:
        det = self._image_detections(work)
        labels = [f"{c} {sc:.2f}" for c, sc in zip(work.classes, work.scores, strict=True)]
        self.camera_detections += len(work.classes)
        return [
            OutMessage(Topic.CAMERA_DETECTIONS, det, message.log_time_ns),
            OutMessage(
                Topic.CAMERA_ANNOTATIONS,
                image_annotations_message(work.boxes_px, labels, work.t_ns),
                message.log_time_ns,
            ),
        ]

    def _decode(self, msg: Any, t_ns: int) -> Any:
        """The image decoded for detection (half size for large JPEGs; :func:`radlog.vision.detectors.decode_image`)."""
        from radlog.vision.detectors import decode_image

        return decode_image(bytes(msg.data), source=f"{self.source}: {Topic.CAMERA_IMAGE} at {t_ns} ns")

    def _image_detections(self, work: _ImageWork) -> Any:
        """radlog.ImageDetections of the work's boxes (full image px), each with its crop embedding."""
        from radlog._proto import ImageDetections_pb2
        from radlog.logio.timeconv import ns_to_timestamp

        out = ImageDetections_pb2.ImageDetections(
            timestamp=ns_to_timestamp(work.t_ns),
            frame_id=work.msg.frame_id or FrameId.CAMERA,
            detector=self._detector_name,
            embedding_name=self.config.camera_embedding,
        )
        decoded = work.decoded
        if decoded is None:
            return out
        out.image_height, out.image_width = int(decoded.height), int(decoded.width)
        if len(work.classes) == 0:
            return out
        for box, cls, score, e in zip(work.boxes_px, work.classes, work.scores, work.embedding, strict=True):
            d = out.detections.add()
            d.x_min, d.y_min, d.x_max, d.y_max = (float(v) for v in box)
            d.class_name = cls
            d.score = float(score)
            d.embedding.extend(np.asarray(e, dtype=np.float64).tolist())
        return out


def run_detect(
    config: DetectStageConfig,
    input: str,
    output: str,
    *,
    drop: Iterable[str] = (),
    keep: Iterable[str] = (),
    salvage: bool = False,
    quiet: bool | None = None,
) -> DetectStage:
    """Run the stage from ``input`` to ``output`` (paths or ``-``); returns the stage with its counts."""
    from radlog.logio.stage import run_stage

    config.validate()
    stage = DetectStage(config, input)
    extra = [config.import_path] if config.import_path else []
    run_stage(
        SPEC,
        stage,
        input=input,
        output=output,
        config=config,
        drop=drop,
        keep=keep,
        salvage=salvage,
        quiet=quiet,
        extra_inputs=extra,
        compression=config.compression,
        read_ahead=READ_AHEAD,
        prefetch=PREFETCH,
    )
    return stage


__all__ = [
    "CAMERA_DETECTORS",
    "DETECTION_POINT_FIELDS",
    "RADAR_DETECTORS",
    "SPEC",
    "DetectStage",
    "DetectStageConfig",
    "detection_points_message",
    "image_annotations_message",
    "pack_point_cloud",
    "radar_detections_message",
    "radar_points_from_cloud",
    "run_detect",
    "unpack_point_cloud",
]
