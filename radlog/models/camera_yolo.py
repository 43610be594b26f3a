"""The built-in camera detector: a small anchor-free, YOLO-style network (pure torch + numpy).

Architecture (``CameraYolo``, ~0.1 GMAC at 320 x 192):

* input: a BGR uint8 image letterboxed to ``INPUT_W x INPUT_H`` = 320 x 192 px (1280 x 720 -> 320 x 180 + 6 px
  grey bars above and below), scaled to [0, 1];
* backbone: 3x3 conv + BatchNorm + ReLU blocks down to stride 32 (channels 16, 32, 48, 64, 96);
* neck: a light FPN (1x1 lateral convs, nearest x2 upsampling, sums) back to stride 8 (a 40 x 24 grid);
* head, per grid cell: 4 box distances (left, top, right, bottom from the cell centre, as
  ``exp(raw) * stride`` px) and ``C`` class logits (car, person, cyclist).

The module's ``forward`` returns the raw map ``[B, 4 + C, H/8, W/8]`` (training);
:func:`decoded_yolo` wraps it to return the YOLOv8 output layout ``[B, 4 + C, N]`` (``cx, cy, w, h`` in input
pixels, then sigmoid class scores), which is also what the ONNX export holds, so the exported model runs
through the same ``onnx:PATH`` decoding as any YOLOv8 model.

Coordinates: pixel centres at integers (DESIGN.md); a letterbox with scale ``s`` and padding ``(px, py)`` maps
an image point ``u`` to ``(u + 0.5) * s - 0.5 + px``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, cast

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import torch

#: radlog's camera classes, in the network's class order.
CAMERA_CLASSES: tuple[str, ...] = ("car", "person", "cyclist")
#: Network input size (px): width, height.
INPUT_W, INPUT_H = 320, 192
#: Output stride of the detection grid (px of the network input).
STRIDE = 8
#: Architecture tag stored with the weights (a state dict of another architecture is refused).
ARCH_NAME = "camera-yolo-v1"
#: Grey value of the letterbox bars.
PAD_VALUE = 114


class Letterbox(NamedTuple):
    """How an image was fitted into the network input (uniform scale, centred, grey bars)."""

    scale: float
    """Input px per image px."""
    pad_x: float
    """Left bar width (input px)."""
    pad_y: float
    """Top bar height (input px)."""
    new_w: int
    """Width of the resized image inside the input (px)."""
    new_h: int
    """Height of the resized image inside the input (px)."""


def letterbox_geometry(width: int, height: int, in_w: int = INPUT_W, in_h: int = INPUT_H) -> Letterbox:
    """The letterbox that fits a ``width x height`` image into ``in_w x in_h`` (no upscaling limit)."""
    scale = min(in_w / width, in_h / height)
    new_w = max(1, min(in_w, round(width * scale)))
    new_h = max(1, min(in_h, round(height * scale)))
    return Letterbox(scale, (in_w - new_w) // 2, (in_h - new_h) // 2, new_w, new_h)


def letterbox_image(
    image_bgr: npt.NDArray[np.uint8], in_w: int = INPUT_W, in_h: int = INPUT_H
) -> tuple[npt.NDArray[np.uint8], Letterbox]:
    """``([in_h, in_w, 3] uint8, Letterbox)``: the image resized (area interpolation) into grey bars."""
    import cv2

    h, w = image_bgr.shape[:2]
    lb = letterbox_geometry(w, h, in_w, in_h)
    out = np.full((in_h, in_w, 3), PAD_VALUE, dtype=np.uint8)
    resized = cv2.resize(image_bgr, (lb.new_w, lb.new_h), interpolation=cv2.INTER_AREA)
    out[int(lb.pad_y) : int(lb.pad_y) + lb.new_h, int(lb.pad_x) : int(lb.pad_x) + lb.new_w] = resized
    return out, lb


def boxes_to_input(
    boxes_px: npt.NDArray[np.float64], lb: Letterbox, image_scale: float = 1.0
) -> npt.NDArray[np.float64]:
    """``[N, 4]`` boxes (x_min, y_min, x_max, y_max; image px / ``image_scale``) -> network-input px.

    ``image_scale`` is the size of the letterboxed image relative to the boxes' image (e.g. 0.5 when the
    boxes refer to the full-size image and the letterbox was made from a half-size decode).
    """
    s = lb.scale * image_scale
    b = np.asarray(boxes_px, dtype=np.float64).reshape(-1, 4)
    out = (b + 0.5) * s - 0.5
    out[:, 0::2] += lb.pad_x
    out[:, 1::2] += lb.pad_y
    return out


def boxes_from_input(
    boxes_in: npt.NDArray[np.float64], lb: Letterbox, image_scale: float = 1.0
) -> npt.NDArray[np.float64]:
    """Inverse of :func:`boxes_to_input`."""
    s = lb.scale * image_scale
    b = np.array(boxes_in, dtype=np.float64).reshape(-1, 4)
    b[:, 0::2] -= lb.pad_x
    b[:, 1::2] -= lb.pad_y
    return (b + 0.5) / s - 0.5


def grid_centres(in_w: int = INPUT_W, in_h: int = INPUT_H, stride: int = STRIDE) -> npt.NDArray[np.float32]:
    """``[N, 2]`` (x, y) input-px centres of the detection grid cells, row-major (N = (in_h/stride)(in_w/stride))."""
    gy, gx = np.meshgrid(np.arange(in_h // stride), np.arange(in_w // stride), indexing="ij")
    return (np.stack([gx.ravel(), gy.ravel()], axis=1) * stride + (stride - 1) / 2).astype(np.float32)


def _build_module(num_classes: int) -> torch.nn.Module:
    import torch
    from torch import nn

    def cbr(ci: int, co: int, s: int) -> nn.Sequential:
        return nn.Sequential(nn.Conv2d(ci, co, 3, s, 1, bias=False), nn.BatchNorm2d(co), nn.ReLU(inplace=True))

    class _Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.num_classes = num_classes
            self.stem = nn.Sequential(cbr(3, 16, 2), cbr(16, 32, 2))
            self.c3 = nn.Sequential(cbr(32, 48, 2), cbr(48, 48, 1))
            self.c4 = nn.Sequential(cbr(48, 64, 2), cbr(64, 64, 1))
            self.c5 = nn.Sequential(cbr(64, 96, 2), cbr(96, 96, 1))
            self.l5 = nn.Conv2d(96, 48, 1)
            self.l4 = nn.Conv2d(64, 48, 1)
            self.l3 = nn.Conv2d(48, 48, 1)
            self.m4 = cbr(48, 48, 1)
            self.m3 = cbr(48, 48, 1)
            self.head = nn.Sequential(
                nn.Conv2d(48, 48, 1), nn.BatchNorm2d(48), nn.ReLU(inplace=True), nn.Conv2d(48, 4 + num_classes, 1)
            )
            self.up = nn.Upsample(scale_factor=2, mode="nearest")
            grid = torch.from_numpy(grid_centres()).T.reshape(1, 2, -1)
            self.register_buffer("grid", grid, persistent=False)
            last = self.head[-1]
            if isinstance(last, nn.Conv2d) and last.bias is not None:
                with torch.no_grad():  # start with rare objects (focal-loss prior) and ~2-cell boxes
                    last.bias[4:].fill_(-4.6)
                    last.bias[:4].fill_(0.7)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            c3 = self.c3(self.stem(x))
            c4 = self.c4(c3)
            c5 = self.c5(c4)
            p4 = self.m4(self.l4(c4) + self.up(self.l5(c5)))
            p3 = self.m3(self.l3(c3) + self.up(p4))
            out: torch.Tensor = self.head(p3)
            return out

    return _Net()


class CameraYolo:
    """Factory namespace: :meth:`create` builds the torch module (``forward`` raw, ``decoded`` YOLOv8 layout)."""

    @staticmethod
    def create(num_classes: int = len(CAMERA_CLASSES)) -> torch.nn.Module:
        """A fresh :mod:`torch` module of the architecture (random weights)."""
        return _build_module(num_classes)


def raw_to_ltrb(raw: torch.Tensor) -> torch.Tensor:
    """``[B, 4, N]`` box distances (left, top, right, bottom; input px) from the raw head's first 4 channels."""
    import torch

    return torch.exp(raw.clamp(-6.0, 6.0)) * STRIDE


def decode_raw(raw: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """YOLOv8 layout ``[B, 4 + C, N]`` (cx, cy, w, h input px; sigmoid scores) from the raw map ``[B, 4+C, H, W]``.

    ``grid``: ``[1, 2, N]`` cell centres (input px).
    """
    import torch

    b, ch = raw.shape[0], raw.shape[1]
    flat = raw.reshape(b, ch, -1)
    ltrb = raw_to_ltrb(flat[:, :4])
    x0 = grid[:, 0:1] - ltrb[:, 0:1]
    y0 = grid[:, 1:2] - ltrb[:, 1:2]
    x1 = grid[:, 0:1] + ltrb[:, 2:3]
    y1 = grid[:, 1:2] + ltrb[:, 3:4]
    box = torch.cat([(x0 + x1) * 0.5, (y0 + y1) * 0.5, x1 - x0, y1 - y0], dim=1)
    return torch.cat([box, torch.sigmoid(flat[:, 4:])], dim=1)


def decoded_yolo(net: torch.nn.Module) -> torch.nn.Module:
    """A module around ``net`` whose ``forward`` returns the YOLOv8 layout (what the ONNX export holds)."""
    from torch import nn

    class _Decoded(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = net

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return decode_raw(self.net(x), cast("torch.Tensor", self.net.grid))

    return _Decoded()


def to_input_tensor(images_in: npt.NDArray[np.uint8]) -> torch.Tensor:
    """``[B, 3, H, W]`` float32 in [0, 1] (BGR order kept) from ``[B, H, W, 3]`` or ``[H, W, 3]`` uint8 inputs
    (contiguous; :func:`~radlog.models.inference.nhwc_images_tensor` gives the channels-last form)."""
    from radlog.models.inference import nhwc_images_tensor

    return nhwc_images_tensor(images_in).contiguous()


def export_onnx(net: torch.nn.Module, path: str, *, opset: int = 17) -> None:
    """Export the network (YOLOv8 output layout ``[1, 4 + C, N]``, BGR input ``[1, 3, INPUT_H, INPUT_W]`` in [0, 1])
    to a self-contained ONNX file (needs the ``onnx`` and ``onnxscript`` packages).

    The file's metadata holds ``names`` (``{0: 'car', ...}``, as Ultralytics writes it) and
    ``radlog.channel_order`` = ``bgr``, so ``radlog detect --camera-detector onnx:PATH`` runs it as it was trained.
    """
    import onnx
    import torch

    net.eval()
    wrapped = decoded_yolo(net).eval()
    dummy = torch.zeros(1, 3, INPUT_H, INPUT_W)
    torch.onnx.export(
        wrapped,
        (dummy,),
        path,
        input_names=["images"],
        output_names=["output0"],
        opset_version=opset,
        external_data=False,
        dynamo=False,
    )
    model = onnx.load(path)
    for key, value in (
        ("names", str(dict(enumerate(CAMERA_CLASSES)))),
        ("radlog.channel_order", "bgr"),
        ("radlog.arch", ARCH_NAME),
    ):
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.save(model, path)


__all__ = [
    "ARCH_NAME",
    "CAMERA_CLASSES",
    "INPUT_H",
    "INPUT_W",
    "PAD_VALUE",
    "STRIDE",
    "CameraYolo",
    "Letterbox",
    "boxes_from_input",
    "boxes_to_input",
    "decode_raw",
    "decoded_yolo",
    "export_onnx",
    "grid_centres",
    "letterbox_geometry",
    "letterbox_image",
    "raw_to_ltrb",
    "to_input_tensor",
]
