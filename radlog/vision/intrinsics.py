"""Camera intrinsics: the :class:`CameraIntrinsics` record, its file formats, and Foxglove conversion.

Files read (auto-detected by :func:`load_intrinsics`):

- ROS ``camera_info`` YAML, as ``camera_calibration`` / ``camera_calibration_parsers`` write it: ``image_width``,
  ``image_height``, ``camera_name``, ``camera_matrix`` / ``distortion_coefficients`` / ``rectification_matrix`` /
  ``projection_matrix`` as ``{rows, cols, data}`` maps, ``distortion_model``.
- OpenCV ``FileStorage`` YAML (``%YAML:1.0`` or ``%YAML 1.2`` header, ``!!opencv-matrix`` nodes) or XML, as
  ``cv::FileStorage`` writes it (e.g. OpenCV's calibration sample): ``image_width``, ``image_height``,
  ``camera_matrix``, ``distortion_coefficients`` (4 or 5 → plumb_bob, 8 → rational_polynomial), optional
  ``distortion_model``.  Parsed with ``cv2.FileStorage``, OpenCV's own parser.

Pixels follow OpenCV/ROS: origin at the centre of the top-left pixel (DESIGN.md).  The camera frame is
``camera`` (OpenCV optical: x right, y down, z forward).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from radlog.errors import InputError, OutputError
from radlog.fsutil import atomic_output_path, atomic_write_text
from radlog.vision.camera import DISTORTION_COEFF_COUNTS

FloatArray = npt.NDArray[np.float64]

#: Distortion-model names accepted on input, mapped to radlog's names.
_MODEL_ALIASES: dict[str, str] = {
    "plumb_bob": "plumb_bob",
    "radtan": "plumb_bob",
    "rational_polynomial": "rational_polynomial",
    "equidistant": "equidistant",
    "fisheye": "equidistant",
    "kannala_brandt": "equidistant",
    "none": "none",
    "": "none",
}

#: radlog model name → Foxglove CameraCalibration ``distortion_model`` (Foxglove calls OpenCV fisheye
#: ``kannala_brandt``; it has no "none", so an undistorted camera is written as plumb_bob with zeros).
_FOXGLOVE_MODEL: dict[str, str] = {
    "plumb_bob": "plumb_bob",
    "rational_polynomial": "rational_polynomial",
    "equidistant": "kannala_brandt",
    "none": "plumb_bob",
}


def _readonly(a: FloatArray) -> FloatArray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class CameraIntrinsics:
    """Intrinsic calibration of one camera (the content of a ROS ``sensor_msgs/CameraInfo``).

    Arrays are stored read-only.  Equality is identity; compare with :meth:`allclose`.
    Validation happens on construction and raises :class:`~radlog.errors.InputError`.
    """

    width: int
    """Image width (px)."""
    height: int
    """Image height (px)."""
    K: FloatArray
    """Camera matrix ``[3, 3]`` of the raw (distorted) image: ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` (px)."""
    distortion_model: str = "plumb_bob"
    """``plumb_bob`` | ``rational_polynomial`` | ``equidistant`` | ``none`` (see :mod:`radlog.vision.camera`)."""
    D: FloatArray = field(default_factory=lambda: np.zeros(5))
    """Distortion coefficients in ROS/OpenCV order; count fixed by the model (5, 8, 4, 0)."""
    R: FloatArray = field(default_factory=lambda: np.eye(3))
    """Rectification rotation ``[3, 3]`` (identity for a monocular camera)."""
    P: FloatArray | None = None
    """Projection matrix ``[3, 4]`` of the rectified image (px); ``None`` → ``[K | 0]``."""
    frame_id: str = "camera"
    """Coordinate frame of the camera (DESIGN.md: ``camera``)."""
    camera_name: str = "camera"
    """Camera name (ROS ``camera_name``)."""

    def __post_init__(self) -> None:
        if isinstance(self.width, bool) or isinstance(self.height, bool):
            raise InputError("camera intrinsics: image size must be integers")
        try:
            width, height = int(self.width), int(self.height)
        except (TypeError, ValueError) as err:
            raise InputError(f"camera intrinsics: image size {self.width!r}x{self.height!r} is not integer") from err
        if width != self.width or height != self.height or width <= 0 or height <= 0:
            raise InputError(f"camera intrinsics: image size {self.width}x{self.height} must be positive integers")
        model = self.distortion_model
        if model not in DISTORTION_COEFF_COUNTS:
            raise InputError(
                f"camera intrinsics: unknown distortion model {model!r} (known: {', '.join(DISTORTION_COEFF_COUNTS)})"
            )
        k = _matrix(self.K, 3, 3, "camera matrix K")
        if abs(k[2, 0]) > 1e-9 or abs(k[2, 1]) > 1e-9 or abs(k[2, 2] - 1.0) > 1e-9 or abs(k[1, 0]) > 1e-9:
            raise InputError(
                f"camera intrinsics: camera matrix K is not of the form [[fx,s,cx],[0,fy,cy],[0,0,1]]: {k.tolist()}"
            )
        if k[0, 0] <= 0 or k[1, 1] <= 0:
            raise InputError(f"camera intrinsics: focal lengths must be positive, got fx={k[0, 0]}, fy={k[1, 1]}")
        d = np.asarray(self.D, dtype=np.float64).reshape(-1)
        if d.size != DISTORTION_COEFF_COUNTS[model] or not np.all(np.isfinite(d)):
            raise InputError(
                f"camera intrinsics: distortion model {model!r} needs {DISTORTION_COEFF_COUNTS[model]} finite "
                f"coefficients, got {d.size}"
            )
        r = _matrix(self.R, 3, 3, "rectification matrix R")
        p = np.hstack([k, np.zeros((3, 1))]) if self.P is None else _matrix(self.P, 3, 4, "projection matrix P")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        object.__setattr__(self, "K", _readonly(k))
        object.__setattr__(self, "D", _readonly(d))
        object.__setattr__(self, "R", _readonly(r))
        object.__setattr__(self, "P", _readonly(p))

    # -- convenience -------------------------------------------------------------------------------------------
    @classmethod
    def pinhole(
        cls,
        width: int,
        height: int,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        *,
        distortion_model: str = "plumb_bob",
        D: npt.ArrayLike | None = None,  # noqa: N803 - ROS name
        frame_id: str = "camera",
        camera_name: str = "camera",
    ) -> CameraIntrinsics:
        """Monocular camera with ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, R = I, P = [K | 0].

        ``D`` defaults to zeros of the model's length.
        """
        k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        n = DISTORTION_COEFF_COUNTS.get(distortion_model, 0)
        d = np.zeros(n) if D is None else np.asarray(D, dtype=np.float64)
        return cls(width, height, k, distortion_model, d, np.eye(3), None, frame_id, camera_name)

    @property
    def projection(self) -> FloatArray:
        """The projection matrix ``P`` ``[3, 4]`` (never None after construction)."""
        return self.P if self.P is not None else np.hstack([self.K, np.zeros((3, 1))])

    @property
    def fx(self) -> float:
        """Focal length along u (px)."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length along v (px)."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point u (px, origin at the centre of the top-left pixel)."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point v (px)."""
        return float(self.K[1, 2])

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view of the undistorted pinhole (rad), from the image edges."""
        return math.atan((self.cx + 0.5) / self.fx) + math.atan((self.width - 0.5 - self.cx) / self.fx)

    def allclose(self, other: CameraIntrinsics, *, atol: float = 1e-9) -> bool:
        """Same size, model, frame and camera name, and K, D, R, P equal within ``atol``."""
        return (
            self.width == other.width
            and self.height == other.height
            and self.distortion_model == other.distortion_model
            and self.frame_id == other.frame_id
            and self.camera_name == other.camera_name
            and self.D.shape == other.D.shape
            and bool(np.allclose(self.K, other.K, atol=atol, rtol=0))
            and bool(np.allclose(self.D, other.D, atol=atol, rtol=0))
            and bool(np.allclose(self.R, other.R, atol=atol, rtol=0))
            and bool(np.allclose(self.projection, other.projection, atol=atol, rtol=0))
        )


def _matrix(value: Any, rows: int, cols: int, what: str) -> FloatArray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"camera intrinsics: {what} is not numeric") from err
    if a.size != rows * cols or (a.ndim == 2 and a.shape != (rows, cols)):
        raise InputError(f"camera intrinsics: {what} must be {rows}x{cols}, got shape {list(a.shape)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"camera intrinsics: {what} has non-finite entries")
    return a.reshape(rows, cols)


def check_image_size(intr: CameraIntrinsics, width: int, height: int, *, source: str = "images") -> None:
    """Raise :class:`InputError` unless images of ``width``×``height`` px match the intrinsics' size."""
    if (int(width), int(height)) != (intr.width, intr.height):
        raise InputError(
            f"{source}: images are {width}x{height} px but the camera intrinsics are for {intr.width}x{intr.height} px"
        )


# ---------------------------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------------------------


def load_intrinsics(path: str | os.PathLike[str]) -> CameraIntrinsics:
    """Read camera intrinsics from a ROS camera_info YAML or an OpenCV FileStorage YAML/XML file (auto-detected).

    Raises :class:`InputError` naming the file for a missing/unreadable file, a parse error, a missing image size,
    a matrix of the wrong shape, a wrong coefficient count, non-numeric or non-finite values.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: intrinsics file does not exist")
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"{p}: cannot read intrinsics file: {err.strerror or err}") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{p}: intrinsics file is not UTF-8 text") from err
    head = text.lstrip()[:64]
    is_opencv = (
        p.suffix.lower() == ".xml"
        or head.startswith("<?xml")
        or head.startswith("%YAML:")
        or "!!opencv-matrix" in text
        or "!<tag:yaml.org,2002:opencv-matrix>" in text
    )
    try:
        if is_opencv:
            return _intrinsics_from_mapping(_read_opencv(p), p, opencv=True)
        return _intrinsics_from_mapping(_read_ros_yaml(text, p), p, opencv=False)
    except InputError as err:
        msg = str(err)
        if msg.startswith("camera intrinsics: "):
            msg = msg[len("camera intrinsics: ") :]
        if msg.startswith(f"{p}: "):
            raise
        raise InputError(f"{p}: {msg}") from err


def _read_ros_yaml(text: str, p: Path) -> dict[str, Any]:
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise InputError(f"{p}: not valid YAML{where}") from err
    except (ValueError, OverflowError, RecursionError) as err:  # e.g. a date like 2001-02-30, absurd nesting
        raise InputError(f"{p}: not valid YAML ({type(err).__name__}: {err})") from err
    if not isinstance(data, dict):
        raise InputError(f"{p}: not a camera_info YAML mapping (top level is {type(data).__name__})")
    return data


def _read_opencv(p: Path) -> dict[str, Any]:
    """Read the top-level nodes of an OpenCV FileStorage file into Python values (matrices → numpy)."""
    import cv2

    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as err:
        cause = err.__cause__ if isinstance(err, SystemError) and err.__cause__ is not None else err
        detail = str(cause).strip().splitlines()[-1] if str(cause).strip() else type(cause).__name__
        raise InputError(f"{p}: not a valid OpenCV FileStorage file: {detail}") from err
    try:
        if not fs.isOpened():
            raise InputError(f"{p}: OpenCV FileStorage cannot open the file")
        root = fs.root()
        return {key: _node_value(root.getNode(key)) for key in root.keys()}
    except cv2.error as err:  # e.g. an !!opencv-matrix whose rows x cols disagree with its data
        detail = str(err).strip().splitlines()[-1] if str(err).strip() else "cv2.error"
        raise InputError(f"{p}: not a valid OpenCV FileStorage file: {detail}") from err
    except RecursionError as err:
        raise InputError(f"{p}: not a valid OpenCV FileStorage file: nested too deeply") from err
    except ValueError as err:  # a matrix node that does not add up (see _matrix_value)
        raise InputError(f"{p}: not a valid OpenCV FileStorage file: {err}") from err
    finally:
        fs.release()


def _node_value(node: Any) -> Any:
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return float(node.real())
    if node.isString():
        return node.string()
    if node.isMap():
        keys = node.keys()
        if {"rows", "cols", "dt", "data"} <= set(keys):
            return _matrix_value(node)
        return {k: _node_value(node.getNode(k)) for k in keys}
    if node.isSeq():
        return [_node_value(node.at(i)) for i in range(node.size())]
    return None


def _matrix_value(node: Any) -> FloatArray:
    """An ``!!opencv-matrix`` node (rows, cols, dt, data) -> float array ``[rows, cols]`` (``[rows, cols, ch]``).

    Read element by element, never with ``FileNode.mat()``: OpenCV 5.1 writes all of ``data`` into a matrix of
    ``rows x cols`` before checking the count, a heap overflow (and a later abort) on a damaged file.

    Raises:
        ValueError: rows/cols not non-negative integers, an unknown dt, a non-numeric entry, or a count that
            disagrees with rows x cols x channels.
    """
    import re

    rows_node, cols_node, data_node = node.getNode("rows"), node.getNode("cols"), node.getNode("data")
    if not (rows_node.isInt() and cols_node.isInt()):
        raise ValueError("matrix rows/cols are not integers")
    rows, cols = int(rows_node.real()), int(cols_node.real())
    dt = node.getNode("dt").string() if node.getNode("dt").isString() else ""
    m = re.fullmatch(r"([1-9][0-9]*)?([ucwsifdh])", dt.strip())
    if m is None:
        raise ValueError(f"matrix dt {dt!r} is not an OpenCV element type")
    channels = int(m.group(1) or 1)
    n = data_node.size() if data_node.isSeq() else (1 if data_node.isInt() or data_node.isReal() else 0)
    if rows < 0 or cols < 0 or rows * cols * channels != n:
        raise ValueError(f"matrix declares {rows}x{cols}x{channels} but has {n} values")
    items = [data_node.at(i) for i in range(n)] if data_node.isSeq() else [data_node]
    if not all(item.isInt() or item.isReal() for item in items):
        raise ValueError("matrix data has a non-numeric entry")
    values = np.array([item.real() for item in items], dtype=np.float64)
    return values.reshape((rows, cols) if channels == 1 else (rows, cols, channels))


_SIZE_KEYS_W = ("image_width", "width", "imageWidth")
_SIZE_KEYS_H = ("image_height", "height", "imageHeight")
_K_KEYS = ("camera_matrix", "cameraMatrix", "K", "intrinsic_matrix")
_D_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "distortion_coeffs", "D")


def _first(data: dict[str, Any], keys: tuple[str, ...]) -> tuple[str | None, Any]:
    for k in keys:
        if k in data and data[k] is not None:
            return k, data[k]
    return None, None


def _size(data: dict[str, Any], p: Path) -> tuple[int, int]:
    _, w = _first(data, _SIZE_KEYS_W)
    _, h = _first(data, _SIZE_KEYS_H)
    if (w is None or h is None) and "image_size" in data:
        size = data["image_size"]
        if isinstance(size, (list, tuple)) and len(size) == 2:
            w, h = size
        elif isinstance(size, np.ndarray) and size.size == 2:
            w, h = size.reshape(-1).tolist()
    if w is None or h is None:
        raise InputError(f"{p}: missing image size (image_width / image_height)")
    out = []
    for name, v in (("image_width", w), ("image_height", h)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise InputError(f"{p}: {name} is not a number: {v!r}")
        if not math.isfinite(float(v)) or float(v) != int(v) or int(v) <= 0:
            raise InputError(f"{p}: {name} must be a positive integer, got {v!r}")
        out.append(int(v))
    return out[0], out[1]


def _ros_matrix(value: Any, name: str, p: Path, *, rows: int | None, cols: int | None) -> FloatArray:
    """A ``{rows, cols, data}`` map (ROS), an OpenCV matrix, or a plain list → float array checked against rows/cols."""
    declared_rows = declared_cols = None
    data = value
    if isinstance(value, dict):
        if "data" not in value:
            raise InputError(f"{p}: {name} has no 'data'")
        data = value["data"]
        declared_rows, declared_cols = value.get("rows"), value.get("cols")
    if isinstance(data, np.ndarray):
        arr = data.astype(np.float64)
        if arr.ndim == 2:
            declared_rows, declared_cols = arr.shape
        arr = arr.reshape(-1)
    else:
        if not isinstance(data, (list, tuple)):
            raise InputError(f"{p}: {name} data is not a list of numbers")
        flat: list[Any] = []
        for item in data:
            flat.extend(item if isinstance(item, (list, tuple)) else [item])
        for item in flat:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise InputError(f"{p}: {name} has a non-numeric entry {item!r}")
        try:
            arr = np.asarray(flat, dtype=np.float64)
        except OverflowError as err:  # an integer beyond float range
            raise InputError(f"{p}: {name} has a value too large for a number") from err
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{p}: {name} has non-finite entries")
    for what, declared in (("rows", declared_rows), ("cols", declared_cols)):
        if declared is not None and (isinstance(declared, bool) or not isinstance(declared, (int, np.integer))):
            raise InputError(f"{p}: {name} {what} is not an integer: {declared!r}")
    if declared_rows is not None and declared_cols is not None and int(declared_rows) * int(declared_cols) != arr.size:
        raise InputError(f"{p}: {name} declares {declared_rows}x{declared_cols} but has {arr.size} values")
    if rows is not None and cols is not None:
        if (
            declared_rows is not None and declared_cols is not None and (declared_rows, declared_cols) != (rows, cols)
        ) or (arr.size != rows * cols):
            shape = f"{declared_rows}x{declared_cols}" if declared_rows is not None else f"{arr.size} values"
            raise InputError(f"{p}: {name} must be {rows}x{cols}, got {shape}")
        return arr.reshape(rows, cols)
    return arr


def _normalise_distortion(model: str, d: FloatArray, p: Path) -> FloatArray:
    """Pad/trim coefficient lists the way OpenCV reads them (4 → 5 for plumb_bob; zero tails dropped)."""
    need = DISTORTION_COEFF_COUNTS[model]
    if d.size == need:
        return d
    if model == "plumb_bob" and d.size == 4:
        return np.concatenate([d, [0.0]])
    if d.size > need and np.all(d[need:] == 0.0):
        return d[:need]
    raise InputError(f"{p}: distortion model {model!r} needs {need} coefficients, got {d.size}")


def _intrinsics_from_mapping(data: dict[str, Any], p: Path, *, opencv: bool) -> CameraIntrinsics:
    width, height = _size(data, p)
    k_key, k_val = _first(data, _K_KEYS)
    if k_key is None:
        raise InputError(f"{p}: no camera_matrix")
    k = _ros_matrix(k_val, k_key, p, rows=3, cols=3)
    d_key, d_val = _first(data, _D_KEYS)
    d = np.zeros(0) if d_key is None else _ros_matrix(d_val, d_key, p, rows=None, cols=None)
    model_raw = data.get("distortion_model")
    if model_raw is None:
        if opencv or d_key is not None:
            model_raw = {0: "none", 4: "plumb_bob", 5: "plumb_bob", 8: "rational_polynomial"}.get(d.size, "plumb_bob")
        else:
            model_raw = "none"
    if not isinstance(model_raw, str):
        raise InputError(f"{p}: distortion_model is not a string: {model_raw!r}")
    model = _MODEL_ALIASES.get(model_raw.strip().lower())
    if model is None:
        raise InputError(
            f"{p}: unsupported distortion_model {model_raw!r} (supported: plumb_bob, rational_polynomial, "
            "equidistant, none)"
        )
    if model == "none" and d.size and np.any(d != 0):
        raise InputError(f"{p}: distortion_model 'none' with non-zero distortion coefficients")
    d = np.zeros(0) if model == "none" else _normalise_distortion(model, d, p)
    r = (
        _ros_matrix(data["rectification_matrix"], "rectification_matrix", p, rows=3, cols=3)
        if data.get("rectification_matrix") is not None
        else np.eye(3)
    )
    proj = (
        _ros_matrix(data["projection_matrix"], "projection_matrix", p, rows=3, cols=4)
        if data.get("projection_matrix") is not None
        else None
    )
    name = data.get("camera_name", "camera")
    frame_id = data.get("frame_id", "camera")
    return CameraIntrinsics(
        width=width,
        height=height,
        K=k,
        distortion_model=model,
        D=d,
        R=r,
        P=proj,
        frame_id=str(frame_id),
        camera_name=str(name),
    )


# ---------------------------------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------------------------------


def _fmt(x: float) -> str:
    return repr(float(x))


def _yaml_matrix(name: str, a: FloatArray, rows: int, cols: int) -> str:
    values = ", ".join(_fmt(v) for v in np.asarray(a, dtype=np.float64).reshape(-1))
    return f"{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [{values}]\n"


def ros_camera_info_yaml(intr: CameraIntrinsics) -> str:
    """The ROS camera_info YAML text of ``intr``, laid out as ROS ``camera_calibration`` writes it."""
    d = intr.D
    return (
        f"image_width: {intr.width}\n"
        f"image_height: {intr.height}\n"
        f"camera_name: {intr.camera_name}\n"
        + _yaml_matrix("camera_matrix", intr.K, 3, 3)
        + f"distortion_model: {intr.distortion_model}\n"
        + _yaml_matrix("distortion_coefficients", d, 1, d.size)
        + _yaml_matrix("rectification_matrix", intr.R, 3, 3)
        + _yaml_matrix("projection_matrix", intr.projection, 3, 4)
    )


def write_ros_camera_info(path: str | os.PathLike[str], intr: CameraIntrinsics) -> None:
    """Write ``intr`` as a ROS camera_info YAML file (atomically: temp file beside it, then rename)."""
    atomic_write_text(Path(path), ros_camera_info_yaml(intr))


def write_opencv_yaml(path: str | os.PathLike[str], intr: CameraIntrinsics) -> None:
    """Write ``intr`` as an OpenCV FileStorage YAML with ``cv2.FileStorage`` (image_width, image_height,
    camera_matrix, distortion_model, distortion_coefficients, rectification_matrix, projection_matrix)."""
    import cv2

    p = Path(path)
    if not p.parent.is_dir():
        raise OutputError(f"{p}: cannot write: directory {p.parent} does not exist")
    with atomic_output_path(p, suffix=p.suffix or ".yaml") as tmp:
        fs = cv2.FileStorage(str(tmp), cv2.FILE_STORAGE_WRITE)
        if not fs.isOpened():
            raise OutputError(f"{p}: cannot write")
        fs.write("image_width", intr.width)
        fs.write("image_height", intr.height)
        fs.write("camera_name", intr.camera_name)
        fs.write("camera_matrix", np.ascontiguousarray(intr.K))
        fs.write("distortion_model", intr.distortion_model)
        if intr.D.size:
            fs.write("distortion_coefficients", np.ascontiguousarray(intr.D.reshape(1, -1)))
        fs.write("rectification_matrix", np.ascontiguousarray(intr.R))
        fs.write("projection_matrix", np.ascontiguousarray(intr.projection))
        fs.release()


# ---------------------------------------------------------------------------------------------------------------
# Foxglove
# ---------------------------------------------------------------------------------------------------------------


def to_foxglove_calibration(intr: CameraIntrinsics, t_ns: int) -> Any:
    """``foxglove.CameraCalibration`` for ``intr`` at ``t_ns`` (ns since the epoch); K/R/P row-major.

    ``equidistant`` is written as Foxglove's ``kannala_brandt`` (the same OpenCV fisheye model); ``none`` as
    ``plumb_bob`` with five zeros, since Foxglove has no name for it.
    """
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration

    from radlog.logio.timeconv import ns_to_timestamp

    d = intr.D if intr.distortion_model != "none" else np.zeros(5)
    return CameraCalibration(
        timestamp=ns_to_timestamp(t_ns),
        frame_id=intr.frame_id,
        width=intr.width,
        height=intr.height,
        distortion_model=_FOXGLOVE_MODEL[intr.distortion_model],
        D=[float(v) for v in d],
        K=[float(v) for v in intr.K.reshape(-1)],
        R=[float(v) for v in intr.R.reshape(-1)],
        P=[float(v) for v in intr.projection.reshape(-1)],
    )


def from_foxglove_calibration(msg: Any, *, source: str = "foxglove.CameraCalibration") -> CameraIntrinsics:
    """:class:`CameraIntrinsics` from a ``foxglove.CameraCalibration`` message; ``source`` names it in errors.

    An empty R becomes the identity and an empty P ``[K | 0]``; ``kannala_brandt`` becomes ``equidistant``.
    """
    model = _MODEL_ALIASES.get(msg.distortion_model.strip().lower())
    if model is None:
        raise InputError(f"{source}: unsupported distortion_model {msg.distortion_model!r}")
    d = np.asarray(list(msg.D), dtype=np.float64)
    if model == "none" and d.size and np.any(d != 0):
        raise InputError(f"{source}: distortion_model '' with non-zero D")
    try:
        d = np.zeros(0) if model == "none" else _normalise_distortion(model, d, Path(source))
        if len(msg.K) != 9:
            raise InputError(f"{source}: K must have 9 values (3x3), got {len(msg.K)}")
        if len(msg.R) not in (0, 9):
            raise InputError(f"{source}: R must have 9 values (3x3), got {len(msg.R)}")
        if len(msg.P) not in (0, 12):
            raise InputError(f"{source}: P must have 12 values (3x4), got {len(msg.P)}")
        return CameraIntrinsics(
            width=int(msg.width),
            height=int(msg.height),
            K=np.asarray(list(msg.K)).reshape(3, 3),
            distortion_model=model,
            D=d,
            R=np.asarray(list(msg.R)).reshape(3, 3) if len(msg.R) else np.eye(3),
            P=np.asarray(list(msg.P)).reshape(3, 4) if len(msg.P) else None,
            frame_id=msg.frame_id or "camera",
        )
    except InputError as err:
        msg_text = str(err)
        if msg_text.startswith(source):
            raise
        raise InputError(f"{source}: {msg_text.removeprefix('camera intrinsics: ')}") from err


__all__ = [
    "CameraIntrinsics",
    "check_image_size",
    "from_foxglove_calibration",
    "load_intrinsics",
    "ros_camera_info_yaml",
    "to_foxglove_calibration",
    "write_opencv_yaml",
    "write_ros_camera_info",
]
