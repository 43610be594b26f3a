"""Camera detectors behind one interface: ``ImageDetector.detect(image_bgr) -> list[Box]``.

Implementations (``make_detector(spec)``, the ``--camera-detector`` values of ``radlog detect``):

* ``builtin`` (:class:`BuiltinDetector`): radlog's own small YOLO-style network
  (:mod:`radlog.models.camera_yolo`) with the weights shipped in ``radlog/models/weights/camera_detector.pt``
  (or ``builtin:PATH`` for other weights of the same architecture), run with torch on the CPU.
* ``onnx:PATH`` (:class:`OnnxDetector`): a YOLOv5- or YOLOv8-format ONNX model run with ``cv2.dnn``.  Both
  output layouts are understood: ``[1, N, 5 + C]`` (v5: cx, cy, w, h, objectness, C class scores) and
  ``[1, 4 + C, N]`` (v8: cx, cy, w, h, C class scores), in network-input pixels; the input is letterboxed
  (grey bars, RGB or BGR as :class:`OnnxOptions` says; the input size is read from the model, else 640 x 640).
  Class names, in this order of preference: a ``PATH.names`` / ``<stem>.names`` text file beside the model (one
  name per line), the model's ``names`` metadata (as Ultralytics and radlog exports write it), else the 80
  COCO names for an 80-class model.  Names are mapped to radlog's classes: car, truck, bus -> car; bicycle,
  motorcycle -> cyclist; person -> person; anything else is dropped (``keep_other_classes`` keeps it).
* ``import:PATH``: detections made elsewhere (:mod:`radlog.vision.import_detections`); not an image detector,
  the detect stage looks the boxes up by timestamp.

Every detector's boxes get the same detector-independent embedding in the detect stage
(:mod:`radlog.models.image_embedding`).

Box coordinates are image pixels with pixel centres at integers (DESIGN.md).
"""

from __future__ import annotations

import ast
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, cast

import numpy as np
import numpy.typing as npt

from radlog.errors import InputError

if TYPE_CHECKING:
    from radlog.models.camera_yolo import Letterbox

#: COCO class names (the 80-class order of YOLOv5/YOLOv8 COCO models).
COCO_CLASSES: tuple[str, ...] = (
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat", "traffic light",
    "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog", "horse", "sheep", "cow",
    "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella", "handbag", "tie", "suitcase", "frisbee",
    "skis", "snowboard", "sports ball", "kite", "baseball bat", "baseball glove", "skateboard", "surfboard",
    "tennis racket", "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple",
    "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "couch",
    "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote", "keyboard",
    "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book", "clock", "vase", "scissors",
    "teddy bear", "hair drier", "toothbrush",
)  # fmt: skip
#: Detector class names -> radlog classes (names not listed and not radlog classes are dropped).
CLASS_MAP: dict[str, str] = {
    "car": "car", "truck": "car", "bus": "car", "van": "car", "parked_car": "car",
    "person": "person", "pedestrian": "person",
    "bicycle": "cyclist", "motorcycle": "cyclist", "motorbike": "cyclist", "cyclist": "cyclist",
}  # fmt: skip


class Box(NamedTuple):
    """One detected object (image px, pixel centres at integers)."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float
    class_name: str
    """radlog class (car, person, cyclist) or, with keep_other_classes, the detector's own name."""
    score: float
    """Confidence in [0, 1]."""


class ImageDetector(Protocol):
    """What every camera detector offers."""

    name: str
    """Recorded in ImageDetections.detector (e.g. ``builtin``, ``onnx:yolov8n.onnx``)."""

    def detect(self, image_bgr: npt.NDArray[np.uint8]) -> list[Box]:
        """Objects in one ``[H, W, 3]`` uint8 BGR image, best first."""
        ...


def detect_images(detector: ImageDetector, images_bgr: Sequence[npt.NDArray[np.uint8]]) -> list[list[Box]]:
    """Each image's boxes: one batched call where the detector has ``detect_many`` (the builtin network), else
    :meth:`ImageDetector.detect` image by image."""
    many = getattr(detector, "detect_many", None)
    if callable(many):
        return cast("list[list[Box]]", many(images_bgr))
    return [detector.detect(im) for im in images_bgr]


class DecodedImage(NamedTuple):
    """An image decoded for detection, possibly at a reduced size (see :func:`decode_image`)."""

    bgr: npt.NDArray[np.uint8]
    """``[h, w, 3]`` uint8 BGR."""
    scale: float
    """Decoded px per original image px (0.5 after a half-size JPEG decode, else 1)."""
    width: int
    """Width of the original image (px)."""
    height: int
    """Height of the original image (px)."""


def jpeg_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a JPEG's SOF header, or None when ``data`` is not a readable JPEG."""
    if len(data) < 4 or data[:2] != b"\xff\xd8":
        return None
    i, n = 2, len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:
            i += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        seg = int.from_bytes(data[i + 2 : i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            if i + 9 > n:
                return None
            h = int.from_bytes(data[i + 5 : i + 7], "big")
            w = int.from_bytes(data[i + 7 : i + 9], "big")
            return (w, h) if w > 0 and h > 0 else None
        if marker == 0xDA:
            return None
        i += 2 + seg
    return None


def decode_image(data: bytes, *, min_width: int = 640, source: str = "image") -> DecodedImage:
    """Decode compressed image bytes for detection, halving in the JPEG decoder where the result stays wide enough.

    A JPEG at least ``2 * min_width`` px wide is decoded at half size (``cv2.IMREAD_REDUCED_COLOR_2``:
    the decoder skips the fine DCT work, and the detector downscales anyway); anything else is decoded fully.

    Raises:
        InputError: the bytes do not decode to an image.
    """
    import cv2

    buf = np.frombuffer(data, dtype=np.uint8)
    size = jpeg_size(data)
    if size is not None and size[0] >= 2 * min_width:
        img = cv2.imdecode(buf, cv2.IMREAD_REDUCED_COLOR_2)
        if img is not None:
            return DecodedImage(np.asarray(img, dtype=np.uint8), img.shape[1] / size[0], size[0], size[1])
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{source}: the image does not decode")
    return DecodedImage(np.asarray(img, dtype=np.uint8), 1.0, int(img.shape[1]), int(img.shape[0]))


# ----------------------------------------------------------------------------------------------- decoding


def _nms(
    boxes_in: npt.NDArray[np.float64], scores: npt.NDArray[np.float64], class_ids: npt.NDArray[np.int64],
    iou_threshold: float, max_detections: int,
) -> npt.NDArray[np.int64]:  # fmt: skip
    """Indices kept by class-wise NMS (cv2.dnn.NMSBoxesBatched), best first."""
    import cv2

    if len(scores) == 0:
        return np.zeros(0, dtype=np.int64)
    xywh = np.column_stack(
        [boxes_in[:, 0], boxes_in[:, 1], boxes_in[:, 2] - boxes_in[:, 0], boxes_in[:, 3] - boxes_in[:, 1]]
    )
    keep = cv2.dnn.NMSBoxesBatched(
        xywh.tolist(), scores.astype(float).tolist(), class_ids.astype(int).tolist(), 0.0, float(iou_threshold)
    )
    idx = np.asarray(keep, dtype=np.int64).reshape(-1)
    idx = idx[np.argsort(-scores[idx], kind="stable")]
    return idx[:max_detections]


def yolo_boxes(
    cxcywh: npt.NDArray[np.float64],
    class_scores: npt.NDArray[np.float64],
    names: Sequence[str],
    lb: Letterbox,
    image_size: tuple[int, int],
    *,
    score_threshold: float,
    iou_threshold: float,
    max_detections: int = 100,
    keep_other_classes: bool = False,
) -> list[Box]:
    """Boxes in image px from YOLO candidates: ``cxcywh [N, 4]`` (network-input px), ``class_scores [N, C]``.

    Per candidate the best class is taken; candidates under ``score_threshold`` and classes that map to no
    radlog class (unless ``keep_other_classes``) are dropped; then class-wise NMS; boxes are clipped to the
    ``image_size = (width, height)`` image.
    """
    from radlog.models.camera_yolo import boxes_from_input

    if class_scores.shape[0] == 0:
        return []
    cls = np.argmax(class_scores, axis=1)
    conf = class_scores[np.arange(len(cls)), cls]
    mapped = [CLASS_MAP.get(n, n if n in ("car", "person", "cyclist") else None) for n in names]
    ok_cls = np.array([m is not None or keep_other_classes for m in mapped], dtype=bool)
    m = (conf >= score_threshold) & ok_cls[cls]
    if not m.any():
        return []
    c = cxcywh[m].astype(np.float64)
    xyxy = np.column_stack([c[:, 0] - c[:, 2] / 2, c[:, 1] - c[:, 3] / 2, c[:, 0] + c[:, 2] / 2, c[:, 1] + c[:, 3] / 2])
    cls_m, conf_m = cls[m], conf[m].astype(np.float64)
    out_names = [mapped[k] or names[k] for k in cls_m]
    group = np.array([sorted(set(out_names)).index(n) for n in out_names], dtype=np.int64)
    keep = _nms(xyxy, conf_m, group, iou_threshold, max_detections)
    img = boxes_from_input(xyxy[keep], lb)
    w, h = image_size
    img[:, 0::2] = np.clip(img[:, 0::2], -0.5, w - 0.5)
    img[:, 1::2] = np.clip(img[:, 1::2], -0.5, h - 0.5)
    boxes = []
    for b, k in zip(img, keep, strict=True):
        if b[2] - b[0] > 0 and b[3] - b[1] > 0:
            boxes.append(Box(float(b[0]), float(b[1]), float(b[2]), float(b[3]), out_names[int(k)], float(conf_m[k])))
    return boxes


def split_yolo_output(
    out: npt.NDArray[np.float32], num_classes: int | None, source: str
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(cxcywh [N, 4], class_scores [N, C])`` of a YOLOv5 ``[1, N, 5 + C]`` or YOLOv8 ``[1, 4 + C, N]`` output.

    ``num_classes`` (when the class names are known) decides the layout; without it an 80-class (COCO) layout
    where exactly one fits, else the longer axis is the candidate axis.  v5 scores are objectness x class
    probability.

    Raises:
        InputError: an output of another shape.
    """
    a = np.asarray(out, dtype=np.float32)
    while a.ndim > 3 and a.shape[0] == 1:
        a = a[0]
    if a.ndim == 2:
        a = a[None]
    shape = tuple(int(s) for s in np.asarray(out).shape)
    if a.ndim != 3 or a.shape[0] != 1 or min(a.shape[1:]) < 5:
        raise InputError(
            f"{source}: unexpected ONNX output shape {shape} (want [1, N, 5+C] (YOLOv5) or [1, 4+C, N] (YOLOv8))"
        )
    _, d1, d2 = a.shape
    v8 = num_classes is not None and d1 == 4 + num_classes and not (d2 == 5 + num_classes and d1 > d2)
    v5 = num_classes is not None and d2 == 5 + num_classes and not v8
    if num_classes is None:  # an 80-class (COCO) layout where one fits, else the longer axis holds the candidates
        coco8, coco5 = d1 == 4 + len(COCO_CLASSES), d2 == 5 + len(COCO_CLASSES)
        v8 = (coco8 and not coco5) or (coco8 == coco5 and d1 < d2)
        v5 = not v8
    if v8:
        t = a[0].T.astype(np.float64)
        return t[:, :4], t[:, 4:]
    if v5:
        t = a[0].astype(np.float64)
        return t[:, :4], t[:, 5:] * t[:, 4:5]
    raise InputError(
        f"{source}: ONNX output shape {shape} fits neither [1, N, {5 + (num_classes or 0)}] (YOLOv5) nor "
        f"[1, {4 + (num_classes or 0)}, N] (YOLOv8) for {num_classes} classes"
    )


# ----------------------------------------------------------------------------------------------- builtin


#: The weights shipped with radlog.
BUILTIN_WEIGHTS = Path(__file__).resolve().parents[1] / "models" / "weights" / "camera_detector.pt"


def load_camera_checkpoint(path: str | os.PathLike[str]) -> Any:
    """The :class:`~radlog.models.camera_yolo.CameraYolo` module (eval mode) of a weights file.

    Raises:
        InputError: a missing or unreadable file, or weights of another architecture (keys or shapes).
    """
    import torch

    from radlog.models.camera_yolo import ARCH_NAME, CAMERA_CLASSES, CameraYolo

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such camera detector weights file")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:
        raise InputError(
            f"{p}: not a torch weights file ({type(err).__name__}: {str(err).splitlines()[0][:120]})"
        ) from err
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise InputError(f"{p}: not a radlog camera detector checkpoint (no 'state_dict')")
    if ckpt.get("arch") != ARCH_NAME or list(ckpt.get("classes", [])) != list(CAMERA_CLASSES):
        raise InputError(f"{p}: weights of another architecture ({ckpt.get('arch')!r}, want {ARCH_NAME!r})")
    net = CameraYolo.create()
    own = net.state_dict()
    sd = ckpt["state_dict"]
    missing = sorted(set(own) - set(sd))
    extra = sorted(set(sd) - set(own))
    wrong = sorted(k for k in set(own) & set(sd) if tuple(own[k].shape) != tuple(sd[k].shape))
    if missing or extra or wrong:
        what = []
        if missing:
            what.append(f"missing {missing[0]}")
        if extra:
            what.append(f"unexpected {extra[0]}")
        if wrong:
            k = wrong[0]
            what.append(f"shape of {k} {tuple(sd[k].shape)} != {tuple(own[k].shape)}")
        raise InputError(f"{p}: weights of another architecture ({'; '.join(what)})")
    net.load_state_dict(sd)
    net.eval()
    return net


@dataclass(frozen=True)
class DetectorOptions:
    """Thresholds shared by the camera detectors."""

    score_threshold: float = 0.3
    """Keep boxes at least this confident."""
    iou_threshold: float = 0.5
    """NMS overlap (same class)."""
    max_detections: int = 100
    """At most this many boxes per image."""
    keep_other_classes: bool = False
    """ONNX models: keep classes that map to no radlog class (under their own names)."""
    rgb: bool | None = None
    """ONNX models: feed RGB (True) or BGR (False); None: the model's ``radlog.channel_order`` metadata, else RGB."""
    input_size: tuple[int, int] | None = None
    """ONNX models: input (width, height); None: from the model (640 x 640 for dynamic shapes)."""
    threads: int = 1
    """torch CPU threads (builtin; 1 is fastest on a busy 2-core CPU)."""

    def boxes(
        self,
        cxcywh: npt.NDArray[np.float64],
        class_scores: npt.NDArray[np.float64],
        names: Sequence[str],
        lb: Letterbox,
        image_size: tuple[int, int],
    ) -> list[Box]:
        """:func:`yolo_boxes` of one image's candidates under these thresholds."""
        return yolo_boxes(
            cxcywh,
            class_scores,
            names,
            lb,
            image_size,
            score_threshold=self.score_threshold,
            iou_threshold=self.iou_threshold,
            max_detections=self.max_detections,
            keep_other_classes=self.keep_other_classes,
        )


class BuiltinDetector:
    """radlog's own network (see :mod:`radlog.models.camera_yolo`)."""

    def __init__(self, weights: str | os.PathLike[str] | None = None, options: DetectorOptions | None = None) -> None:
        import torch

        from radlog.models.inference import for_cpu_inference

        self.options = options or DetectorOptions()
        self.weights = Path(weights) if weights is not None else BUILTIN_WEIGHTS
        self.net = for_cpu_inference(load_camera_checkpoint(self.weights))
        self._grid: torch.Tensor = self.net.get_buffer("grid")
        self.name = "builtin" if weights is None else f"builtin:{self.weights.name}"
        torch.set_num_threads(max(1, self.options.threads))

    def detect(self, image_bgr: npt.NDArray[np.uint8]) -> list[Box]:
        """Objects in one BGR image (image px)."""
        return self.detect_many([image_bgr])[0]

    def detect_many(self, images_bgr: Sequence[npt.NDArray[np.uint8]]) -> list[list[Box]]:
        """:meth:`detect` of several images, the network run once on all (each image's boxes are the same as
        alone: :mod:`radlog.models.inference`; a batch of 8 takes ~0.75x the time per image)."""
        import torch

        from radlog.models.camera_yolo import CAMERA_CLASSES, decode_raw, letterbox_image
        from radlog.models.inference import nhwc_images_tensor

        if not images_bgr:
            return []
        boxed = [letterbox_image(np.asarray(im, dtype=np.uint8)) for im in images_bgr]
        with torch.inference_mode():
            raw = self.net(nhwc_images_tensor(np.stack([img for img, _ in boxed]))).contiguous()
            outs = [decode_raw(raw[i : i + 1], self._grid)[0].numpy() for i in range(raw.shape[0])]
        return [
            self.options.boxes(out[:4].T, out[4:].T, CAMERA_CLASSES, lb, (im.shape[1], im.shape[0]))
            for out, (_, lb), im in zip(outs, boxed, images_bgr, strict=True)
        ]


# ----------------------------------------------------------------------------------------------- ONNX


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    v, shift = 0, 0
    while True:
        if i >= len(buf):
            raise ValueError("truncated varint")
        b = buf[i]
        i += 1
        v |= (b & 0x7F) << shift
        if not b & 0x80:
            return v, i
        shift += 7


def _fields(buf: bytes) -> list[tuple[int, int, Any]]:
    """``(field number, wire type, value)`` of a protobuf message (bytes for length-delimited fields)."""
    out: list[tuple[int, int, Any]] = []
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wt = key >> 3, key & 7
        v: Any
        if wt == 0:
            v, i = _varint(buf, i)
        elif wt == 1:
            v, i = buf[i : i + 8], i + 8
        elif wt == 2:
            n, i = _varint(buf, i)
            v, i = buf[i : i + n], i + n
        elif wt == 5:
            v, i = buf[i : i + 4], i + 4
        else:
            raise ValueError(f"unsupported wire type {wt}")
        out.append((num, wt, v))
    return out


class OnnxInfo(NamedTuple):
    """What radlog reads from an ONNX file besides the graph."""

    metadata: dict[str, str]
    """ModelProto.metadata_props."""
    input_shape: tuple[int | None, ...]
    """Shape of the first graph input (None for symbolic dimensions)."""


def read_onnx_info(path: str | os.PathLike[str]) -> OnnxInfo:
    """Metadata and first input shape of an ONNX model (a minimal protobuf reader; no onnx package needed).

    Raises:
        InputError: the file is not an ONNX model.
    """
    p = Path(path)
    try:
        top = _fields(p.read_bytes())
        meta: dict[str, str] = {}
        shape: tuple[int | None, ...] = ()
        for num, wt, v in top:
            if num == 14 and wt == 2:  # metadata_props: StringStringEntryProto(key=1, value=2)
                kv = {n: bytes(x).decode("utf-8", "replace") for n, w, x in _fields(v) if w == 2}
                meta[kv.get(1, "")] = kv.get(2, "")
            elif num == 7 and wt == 2 and not shape:  # graph -> input(11) -> type(2) -> tensor_type(1) -> shape(2)
                gf = _fields(v)
                inits: set[str] = set()
                for n, w, t in gf:
                    if n == 5 and w == 2:  # initializer TensorProto: name = 8
                        inits.update(bytes(x).decode("utf-8", "replace") for a, b, x in _fields(t) if a == 8 and b == 2)
                for n, w, vi in gf:
                    if n != 11 or w != 2:
                        continue
                    vf = _fields(vi)
                    name = next((bytes(x).decode("utf-8", "replace") for a, b, x in vf if a == 1 and b == 2), "")
                    if name in inits:
                        continue
                    dims: list[int | None] = []
                    for a, b, t in vf:
                        if a == 2 and b == 2:
                            for a2, b2, tt in _fields(t):
                                if a2 == 1 and b2 == 2:
                                    for a3, b3, sh in _fields(tt):
                                        if a3 == 2 and b3 == 2:
                                            for a4, b4, d in _fields(sh):
                                                if a4 == 1 and b4 == 2:
                                                    dv = [x for a5, b5, x in _fields(d) if a5 == 1 and b5 == 0]
                                                    dims.append(int(dv[0]) if dv else None)
                    shape = tuple(dims)
                    break
    except (OSError, ValueError, IndexError) as err:
        raise InputError(f"{p}: not a readable ONNX model ({err})") from err
    if not any(num == 7 for num, _, _ in top):
        raise InputError(f"{p}: not an ONNX model (no graph)")
    return OnnxInfo(meta, shape)


def parse_names(text: str) -> list[str] | None:
    """Class names from ONNX ``names`` metadata: a dict literal ``{0: 'person', ...}`` or a list literal."""
    try:
        v = ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return None
    if isinstance(v, dict):
        try:
            return [str(v[k]) for k in sorted(v, key=int)]
        except (TypeError, ValueError):
            return None
    if isinstance(v, (list, tuple)):
        return [str(x) for x in v]
    return None


class OnnxDetector:
    """A user's YOLOv5 / YOLOv8 ONNX model through ``cv2.dnn`` (see the module docstring)."""

    def __init__(self, path: str | os.PathLike[str], options: DetectorOptions | None = None) -> None:
        import cv2

        self.options = o = options or DetectorOptions()
        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"{self.path}: no such ONNX model file")
        info = read_onnx_info(self.path)
        self.names = self._names(info)
        try:
            self.net = cv2.dnn.readNetFromONNX(str(self.path))
        except cv2.error as err:
            raise InputError(
                f"{self.path}: cv2.dnn cannot load the model ({str(err).strip().splitlines()[-1][:160]})"
            ) from err
        shape = info.input_shape
        if o.input_size is not None:
            self.input_w, self.input_h = o.input_size
        elif len(shape) == 4 and shape[2] and shape[3]:
            self.input_h, self.input_w = int(shape[2]), int(shape[3])
        else:
            self.input_w = self.input_h = 640
        order = info.metadata.get("radlog.channel_order", "rgb").lower()
        self.rgb = o.rgb if o.rgb is not None else order != "bgr"
        self.name = f"onnx:{self.path.name}"

    def _names(self, info: OnnxInfo) -> list[str] | None:
        for side in (self.path.with_name(self.path.name + ".names"), self.path.with_suffix(".names")):
            if side.is_file():
                names = [ln.strip() for ln in side.read_text().splitlines() if ln.strip()]
                if names:
                    return names
        if "names" in info.metadata:
            parsed = parse_names(info.metadata["names"])
            if parsed:
                return parsed
        return None

    def detect(self, image_bgr: npt.NDArray[np.uint8]) -> list[Box]:
        """Objects in one BGR image (image px)."""
        import cv2

        from radlog.models.camera_yolo import letterbox_image

        img, lb = letterbox_image(np.asarray(image_bgr, dtype=np.uint8), self.input_w, self.input_h)
        blob = cv2.dnn.blobFromImage(img, 1.0 / 255.0, (self.input_w, self.input_h), swapRB=self.rgb, crop=False)
        self.net.setInput(blob)
        try:
            out = self.net.forward()
        except cv2.error as err:
            raise InputError(
                f"{self.path}: cv2.dnn inference failed ({str(err).strip().splitlines()[-1][:160]})"
            ) from err
        names: list[str] | None = self.names
        cxcywh, scores = split_yolo_output(
            np.asarray(out, dtype=np.float32), len(names) if names else None, str(self.path)
        )
        if names is None:
            if scores.shape[1] != len(COCO_CLASSES):
                raise InputError(
                    f"{self.path}: {scores.shape[1]} classes and no class names (give {self.path.name}.names, "
                    "one name per line, or 'names' metadata)"
                )
            names = list(COCO_CLASSES)
        return self.options.boxes(cxcywh, scores, names, lb, (image_bgr.shape[1], image_bgr.shape[0]))


def make_detector(spec: str, options: DetectorOptions | None = None) -> ImageDetector:
    """The image detector of a ``--camera-detector`` value: ``builtin``, ``builtin:WEIGHTS`` or ``onnx:PATH``.

    Raises:
        InputError: a missing or bad model file.
        ConfigError: another spec (``import:`` and ``none`` are handled by the detect stage).
    """
    from radlog.errors import ConfigError

    if spec == "builtin":
        return BuiltinDetector(None, options)
    if spec.startswith("builtin:") and len(spec) > len("builtin:"):
        return BuiltinDetector(spec[len("builtin:") :], options)
    if spec.startswith("onnx:") and len(spec) > len("onnx:"):
        return OnnxDetector(spec[len("onnx:") :], options)
    raise ConfigError(
        f"unknown camera detector '{spec}' (available: builtin, builtin:WEIGHTS, onnx:PATH, import:PATH, none)"
    )


__all__ = [
    "BUILTIN_WEIGHTS",
    "CLASS_MAP",
    "COCO_CLASSES",
    "Box",
    "BuiltinDetector",
    "DecodedImage",
    "DetectorOptions",
    "ImageDetector",
    "OnnxDetector",
    "OnnxInfo",
    "decode_image",
    "detect_images",
    "jpeg_size",
    "load_camera_checkpoint",
    "make_detector",
    "parse_names",
    "read_onnx_info",
    "split_yolo_output",
    "yolo_boxes",
]
