"""The point pair of a match: which radar point and which pixel stand for one physical point, and how well.

A radar detection is a scattering centre of the object (CFAR's peak cell, or the centre of a YOLO box); a
camera detection is a box.  Neither is the object's centre, and how far each lies from it depends on the class:
a person's strongest return comes from the torso, a car's from whichever corner or side faces the radar; a
person's box centre is close to the image of its 3D centre, a car's lies below it (the visible silhouette of a
car seen from above its roof line is weighted towards the near bottom).

A :class:`PointModel` holds, per class, the mean offset of each side from the object's 3D centre and the
spread about that mean:

* radar side, in the detection's own spherical frame: a radial offset (m, along the horizontal line of sight),
  a height offset (m), and 1σ in range (m), azimuth (rad) and elevation (rad) — the radar's measurement noise
  and the scatter of the scattering centre over the body together;
* camera side, as fractions of the box: the offset of the 3D centre's image from the box centre
  (``du = offset_u · width``, ``dv = offset_v · height``) and 1σ the same way, with a floor in px.

:func:`PointModel.apply` moves both sides to the object's centre and returns the per-pair 1σ, which the match
stage writes as the pairs' ``sigma_*`` columns and the solver uses to weight each pair
(:class:`radlog.geometry.pnp.PairSigmas`).  Cars scatter far more than people about their centre, so they
count for less, as they should.

:func:`fit_point_model` estimates the model from detections and ground-truth labels of simulated TRAINING logs
(``radlog train point-model``; seeds disjoint from evaluation); the labels never reach inference.  The shipped
model is ``radlog/models/weights/point_model.json`` (plain JSON), with the figures it was fitted on beside it.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import InputError

FloatArray = npt.NDArray[np.float64]

#: Format tag of the JSON file.
POINT_MODEL_FORMAT = "radlog.point-model.v1"


@dataclass(frozen=True)
class ClassPointModel:
    """Offsets of one class's radar point and box centre from the object's 3D centre, and their spreads."""

    radial_offset_m: float = 0.0
    """Added to the detection's horizontal range along its line of sight (m): centre minus detection."""
    height_offset_m: float = 0.0
    """Added to the detection's z (m): centre minus detection."""
    sigma_range_m: float = 0.3
    """1σ of the (corrected) radar point about the centre, radially (m)."""
    sigma_azimuth_rad: float = math.radians(2.0)
    """1σ in azimuth (rad)."""
    sigma_elevation_rad: float = math.radians(3.0)
    """1σ in elevation (rad)."""
    offset_u: float = 0.0
    """Image of the 3D centre minus the box centre, horizontally, as a fraction of the box width."""
    offset_v: float = 0.0
    """The same vertically, as a fraction of the box height."""
    sigma_u: float = 0.05
    """1σ of the (corrected) pixel about the centre's image, as a fraction of the box width."""
    sigma_v: float = 0.05
    """1σ vertically, as a fraction of the box height."""
    samples_radar: int = 0
    """Radar detections the class was fitted on (0: a prior, not fitted)."""
    samples_camera: int = 0
    """Camera boxes the class was fitted on."""
    bias_radial_m: float = 0.15
    """1σ over objects of one object's own radar-point offset, after the class's mean offset, along the line of
    sight (m): what all of that object's pairs share (the solver's covariance, :class:`ObjectBiases`)."""
    bias_tangential_m: float = 0.15
    """The same across the line of sight, horizontally (m)."""
    bias_height_m: float = 0.1
    """The same vertically (m)."""
    bias_u: float = 0.03
    """1σ over objects of one object's own box-centre offset, horizontally, as a fraction of the box width."""
    bias_v: float = 0.03
    """The same vertically, as a fraction of the box height."""
    objects_radar: int = 0
    """Objects the radar-side offsets were fitted on (0: the prior)."""
    objects_camera: int = 0
    """Objects the box offsets were fitted on."""

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not math.isfinite(float(value)):
                raise InputError(f"point model: {name} must be finite, got {value}")
        for name in ("sigma_range_m", "sigma_azimuth_rad", "sigma_elevation_rad", "sigma_u", "sigma_v"):
            if getattr(self, name) <= 0:
                raise InputError(f"point model: {name} must be > 0, got {getattr(self, name)}")
        for name in ("bias_radial_m", "bias_tangential_m", "bias_height_m", "bias_u", "bias_v"):
            if getattr(self, name) < 0:
                raise InputError(f"point model: {name} must be >= 0, got {getattr(self, name)}")


class PairPoints(NamedTuple):
    """Output of :meth:`PointModel.apply` for ``K`` pairs."""

    points_radar_m: FloatArray
    """``[K, 3]`` radar points moved to the object's centre (m, radar frame; z NaN stays NaN)."""
    uv_px: FloatArray
    """``[K, 2]`` pixels moved to the image of the object's centre (px)."""
    sigma_range_m: FloatArray
    """``[K]`` 1σ radial (m)."""
    sigma_azimuth_rad: FloatArray
    """``[K]`` 1σ azimuth (rad)."""
    sigma_elevation_rad: FloatArray
    """``[K]`` 1σ elevation (rad)."""
    sigma_u_px: FloatArray
    """``[K]`` 1σ horizontal pixel (px)."""
    sigma_v_px: FloatArray
    """``[K]`` 1σ vertical pixel (px)."""


@dataclass(frozen=True)
class PointModel:
    """Per-class point-pair model (module docstring)."""

    classes: Mapping[str, ClassPointModel] = field(default_factory=dict)
    """Class name -> its model."""
    default: ClassPointModel = field(default_factory=ClassPointModel)
    """Used for a class the model does not know."""
    pixel_sigma_floor_px: float = 1.0
    """Smallest pixel 1σ (px): box edges are quantised to pixels."""
    source: str = "prior"
    """Where the model came from (a file path, or ``prior``)."""
    fit: Mapping[str, Any] = field(default_factory=dict)
    """How it was fitted (seeds, scenarios, counts), as recorded in the file."""

    def for_class(self, name: str) -> ClassPointModel:
        """The model of class ``name`` (the default for an unknown class)."""
        return self.classes.get(name, self.default)

    def _field_per_pair(self, class_names: Sequence[str]) -> Callable[[str], FloatArray]:
        """``name -> [K]``: that field of each of ``K`` pairs' class models."""
        models = [self.for_class(c) for c in class_names]

        def col(name: str) -> FloatArray:
            return np.array([float(getattr(m, name)) for m in models], dtype=np.float64)

        return col

    def apply(self, points_radar_m: npt.ArrayLike, boxes_px: npt.ArrayLike, class_names: Sequence[str]) -> PairPoints:
        """Move ``K`` matched pairs to the objects' centres and give their 1σ.

        Args:
            points_radar_m: ``[K, 3]`` detections (m, radar frame; z NaN without elevation).
            boxes_px: ``[K, 4]`` boxes (x_min, y_min, x_max, y_max px).
            class_names: ``K`` class names (the camera's class: it classifies better than the radar).
        """
        p = np.asarray(points_radar_m, dtype=np.float64).reshape(-1, 3).copy()
        b = np.asarray(boxes_px, dtype=np.float64).reshape(-1, 4)
        k = p.shape[0]
        if b.shape[0] != k or len(class_names) != k:
            raise ValueError("points, boxes and class names must have the same length")
        col = self._field_per_pair(class_names)

        ground = np.hypot(p[:, 0], p[:, 1])
        scale = np.where(
            ground > 1e-6, np.maximum(ground + col("radial_offset_m"), 0.05) / np.maximum(ground, 1e-6), 1.0
        )
        p[:, 0] *= scale
        p[:, 1] *= scale
        p[:, 2] = p[:, 2] + col("height_offset_m")  # NaN stays NaN
        w = np.maximum(b[:, 2] - b[:, 0], 0.0)
        h = np.maximum(b[:, 3] - b[:, 1], 0.0)
        uv = np.column_stack(
            [(b[:, 0] + b[:, 2]) / 2 + col("offset_u") * w, (b[:, 1] + b[:, 3]) / 2 + col("offset_v") * h]
        )
        floor = self.pixel_sigma_floor_px
        return PairPoints(
            points_radar_m=p,
            uv_px=uv,
            sigma_range_m=col("sigma_range_m"),
            sigma_azimuth_rad=col("sigma_azimuth_rad"),
            sigma_elevation_rad=col("sigma_elevation_rad"),
            sigma_u_px=np.hypot(floor, col("sigma_u") * w),
            sigma_v_px=np.hypot(floor, col("sigma_v") * h),
        )

    def object_biases(
        self, class_names: Sequence[str], sigma_u_px: npt.ArrayLike, sigma_v_px: npt.ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """1σ of the offsets each pair shares with its object's other pairs, for ``K`` pairs of a pairs table.

        Returns ``(radial m, tangential m, height m, u px, v px)``, each ``[K]``.  The pixel offsets are fractions of
        the box, and a pairs table keeps no box: its size is read back from the pair's own pixel 1σ
        (``sigma_u_px = hypot(floor, sigma_u · width)``, :meth:`apply`); a NaN pixel 1σ gives a zero pixel offset.
        """
        col = self._field_per_pair(class_names)

        floor2 = self.pixel_sigma_floor_px**2
        su = np.asarray(sigma_u_px, dtype=np.float64).reshape(-1)
        sv = np.asarray(sigma_v_px, dtype=np.float64).reshape(-1)
        if su.shape[0] != len(class_names) or sv.shape[0] != len(class_names):
            raise ValueError("class names and pixel sigmas must have the same length")
        width = np.sqrt(np.maximum(np.nan_to_num(su) ** 2 - floor2, 0.0)) / col("sigma_u")
        height = np.sqrt(np.maximum(np.nan_to_num(sv) ** 2 - floor2, 0.0)) / col("sigma_v")
        return (col("bias_radial_m"), col("bias_tangential_m"), col("bias_height_m"), col("bias_u") * width,
                col("bias_v") * height)  # fmt: skip

    # ---------------------------------------------------------------------------------------------- files
    def to_dict(self) -> dict[str, Any]:
        """The JSON form (:data:`POINT_MODEL_FORMAT`)."""
        return {
            "format": POINT_MODEL_FORMAT,
            "pixel_sigma_floor_px": self.pixel_sigma_floor_px,
            "default": asdict(self.default),
            "classes": {name: asdict(m) for name, m in sorted(self.classes.items())},
            "fit": dict(self.fit),
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON file atomically."""
        from radlog.fsutil import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")


def _class_model(d: Any, where: str) -> ClassPointModel:
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected an object")
    known = set(ClassPointModel.__dataclass_fields__)
    unknown = set(d) - known
    if unknown:
        raise InputError(f"{where}: unknown fields {sorted(unknown)}")
    try:
        values = {k: (int(v) if k.startswith(("samples_", "objects_")) else float(v)) for k, v in d.items()}
    except (TypeError, ValueError) as err:
        raise InputError(f"{where}: fields must be numbers ({err})") from err
    return ClassPointModel(**values)  # type: ignore[arg-type]


def point_model_from_dict(data: Any, source: str) -> PointModel:
    """A :class:`PointModel` from its JSON form; :class:`InputError` naming ``source`` when malformed."""
    if not isinstance(data, dict) or data.get("format") != POINT_MODEL_FORMAT:
        raise InputError(f"{source}: not a radlog point model (expected format '{POINT_MODEL_FORMAT}')")
    try:
        floor = float(data.get("pixel_sigma_floor_px", 1.0))
    except (TypeError, ValueError) as err:
        raise InputError(f"{source}: pixel_sigma_floor_px must be a number") from err
    if not (math.isfinite(floor) and floor > 0):
        raise InputError(f"{source}: pixel_sigma_floor_px must be > 0, got {floor}")
    classes_raw = data.get("classes", {})
    if not isinstance(classes_raw, dict):
        raise InputError(f"{source}: 'classes' must be an object")
    classes = {str(k): _class_model(v, f"{source}: class '{k}'") for k, v in classes_raw.items()}
    default = _class_model(data.get("default", {}), f"{source}: default")
    fit = data.get("fit", {})
    return PointModel(classes, default, floor, source, fit if isinstance(fit, dict) else {})


def prior_point_model() -> PointModel:
    """The model before any fit: the radar point pushed back by half the class-typical horizontal depth (the
    facing side is unknown without a heading), the box centre taken as it is, spreads from the class size."""
    from radlog.calib.matching import CLASS_EXTENTS_M

    classes = {}
    for name, (length, width, _height) in CLASS_EXTENTS_M.items():
        depth = 0.25 * (length + width)
        classes[name] = ClassPointModel(
            radial_offset_m=depth,
            sigma_range_m=max(0.1, depth),
            sigma_azimuth_rad=math.radians(1.5),
            sigma_elevation_rad=math.radians(5.0),
            sigma_u=0.1,
            sigma_v=0.1,
        )
    return PointModel(classes=classes, source="prior")


def default_point_model_path() -> Path:
    """The shipped model: ``radlog/models/weights/point_model.json``."""
    return Path(__file__).resolve().parents[1] / "models" / "weights" / "point_model.json"


def load_point_model(path: str | os.PathLike[str] | None = None) -> PointModel:
    """Read a point model (None: the shipped one, or :func:`prior_point_model` when none is shipped; ``prior``:
    the prior)."""
    if path is None and not default_point_model_path().is_file():
        return prior_point_model()
    if path is not None and str(path) == "prior":
        return prior_point_model()
    p = Path(path) if path is not None else default_point_model_path()
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(f"{p}: cannot read the point model ({err.strerror or err})") from err
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError(f"{p}: not JSON ({err.msg} at line {err.lineno})") from err
    return point_model_from_dict(data, str(p))


# -------------------------------------------------------------------------------------------------- fitting


class RadarSamples(NamedTuple):
    """Radar detections with the centre of the object each belongs to (training only)."""

    class_name: list[str]
    """``N`` ground-truth class names."""
    detection_m: FloatArray
    """``[N, 3]`` detections (m, radar frame; z NaN without elevation)."""
    centre_m: FloatArray
    """``[N, 3]`` the objects' 3D centres (m, radar frame)."""
    object_key: Sequence[str] = ()
    """``N`` keys naming the object of each sample (log and object id), or empty: no per-object offsets fitted."""


class CameraSamples(NamedTuple):
    """Camera boxes with the image of the centre of the object each shows (training only)."""

    class_name: list[str]
    """``N`` ground-truth class names."""
    boxes_px: FloatArray
    """``[N, 4]`` detected boxes (px)."""
    centre_uv_px: FloatArray
    """``[N, 2]`` the objects' 3D centres projected into the image (px)."""
    object_key: Sequence[str] = ()
    """``N`` keys naming the object of each sample, or empty: no per-object offsets fitted."""


def _robust_centre_and_sigma(x: FloatArray, min_sigma: float) -> tuple[float, float]:
    """Median and 1.4826·MAD (floored at ``min_sigma``) of ``x`` (finite entries)."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return 0.0, min_sigma
    med = float(np.median(x))
    mad = float(np.median(np.abs(x - med))) * 1.4826
    return med, max(mad, min_sigma)


def _object_spread(keys: npt.NDArray[np.object_], values: FloatArray, min_samples: int) -> tuple[FloatArray, int]:
    """``[C]`` robust spread about zero, over objects, of each object's median of ``values [N, C]`` (the offsets
    left after the class's mean correction), and the number of objects with at least ``min_samples`` samples.

    An object's offset is its median; the spread is ``√(m² + (1.4826·MAD)²)`` of those medians (``m`` their
    median): a root mean square about zero that one odd object does not inflate.
    """
    medians = []
    for key in np.unique(keys):
        v = values[keys == key]
        v = v[np.all(np.isfinite(v), axis=1)]
        if v.shape[0] >= min_samples:
            medians.append(np.median(v, axis=0))
    if not medians:
        return np.zeros(values.shape[1]), 0
    m = np.asarray(medians)
    centre = np.median(m, axis=0)
    mad = 1.4826 * np.median(np.abs(m - centre), axis=0)
    return np.sqrt(centre**2 + mad**2), m.shape[0]


def fit_point_model(
    radar: RadarSamples,
    camera: CameraSamples,
    *,
    min_samples: int = 30,
    min_objects: int = 5,
    min_object_samples: int = 20,
    prior: ClassPointModel | None = None,
    fit_info: Mapping[str, Any] | None = None,
) -> PointModel:
    """Fit the per-class offsets (medians) and spreads (1.4826·MAD) from training samples and, where the
    samples name their objects, the spread over objects of each object's own offset (:func:`_object_spread`;
    objects with at least ``min_object_samples`` samples, classes with at least ``min_objects`` of them).

    A class with fewer than ``min_samples`` samples on a side keeps ``prior``'s values for that side.  The
    spreads are robust: a few wrong associations in the samples do not inflate them.
    """
    base = prior or ClassPointModel()
    names = sorted(set(radar.class_name) | set(camera.class_name))
    classes: dict[str, ClassPointModel] = {}
    r_cls = np.asarray(radar.class_name, dtype=object)
    c_cls = np.asarray(camera.class_name, dtype=object)
    for name in names:
        values: dict[str, Any] = asdict(base)
        m = r_cls == name
        if int(np.count_nonzero(m)) >= min_samples:
            d, c = radar.detection_m[m], radar.centre_m[m]
            ground_d, ground_c = np.hypot(d[:, 0], d[:, 1]), np.hypot(c[:, 0], c[:, 1])
            radial_left = ground_c - ground_d
            radial, s_r = _robust_centre_and_sigma(radial_left, 0.02)
            height, _ = _robust_centre_and_sigma(c[:, 2] - d[:, 2], 0.01)
            az_err = np.arctan2(d[:, 0], d[:, 1]) - np.arctan2(c[:, 0], c[:, 1])
            _, s_az = _robust_centre_and_sigma(np.angle(np.exp(1j * az_err)), math.radians(0.1))
            z_fixed = d[:, 2] + height
            el_err = np.arctan2(z_fixed, ground_d + radial) - np.arctan2(c[:, 2], ground_c)
            _, s_el = _robust_centre_and_sigma(el_err, math.radians(0.1))
            values.update(
                radial_offset_m=radial,
                height_offset_m=height,
                sigma_range_m=s_r,
                sigma_azimuth_rad=s_az,
                sigma_elevation_rad=s_el,
                samples_radar=int(np.count_nonzero(m)),
            )
            if len(radar.object_key) == r_cls.size:
                los = d[:, :2] / np.maximum(ground_d, 1e-6)[:, None]
                across = (c[:, 0] - d[:, 0]) * los[:, 1] - (c[:, 1] - d[:, 1]) * los[:, 0]
                left = np.column_stack([radial_left - radial, across, c[:, 2] - z_fixed])
                keys = np.asarray(radar.object_key, dtype=object)[m]
                spread, n_obj = _object_spread(keys, left, min_object_samples)
                if n_obj >= min_objects:
                    values.update(
                        bias_radial_m=float(spread[0]),
                        bias_tangential_m=float(spread[1]),
                        bias_height_m=float(spread[2]),
                        objects_radar=n_obj,
                    )
        m = c_cls == name
        if int(np.count_nonzero(m)) >= min_samples:
            b, uv = camera.boxes_px[m], camera.centre_uv_px[m]
            w = np.maximum(b[:, 2] - b[:, 0], 1.0)
            h = np.maximum(b[:, 3] - b[:, 1], 1.0)
            frac_u = (uv[:, 0] - (b[:, 0] + b[:, 2]) / 2) / w  # centre's image minus box centre, of the box
            frac_v = (uv[:, 1] - (b[:, 1] + b[:, 3]) / 2) / h
            ou, su = _robust_centre_and_sigma(frac_u, 1e-3)
            ov, sv = _robust_centre_and_sigma(frac_v, 1e-3)
            values.update(offset_u=ou, offset_v=ov, sigma_u=su, sigma_v=sv, samples_camera=int(np.count_nonzero(m)))
            if len(camera.object_key) == c_cls.size:
                left = np.column_stack([frac_u - ou, frac_v - ov])
                keys = np.asarray(camera.object_key, dtype=object)[m]
                spread, n_obj = _object_spread(keys, left, min_object_samples)
                if n_obj >= min_objects:
                    values.update(bias_u=float(spread[0]), bias_v=float(spread[1]), objects_camera=n_obj)
        classes[name] = ClassPointModel(**values)
    return PointModel(classes=classes, default=base, source="fit", fit=dict(fit_info or {}))


__all__ = [
    "POINT_MODEL_FORMAT",
    "CameraSamples",
    "ClassPointModel",
    "PairPoints",
    "PointModel",
    "RadarSamples",
    "default_point_model_path",
    "fit_point_model",
    "load_point_model",
    "point_model_from_dict",
    "prior_point_model",
]
