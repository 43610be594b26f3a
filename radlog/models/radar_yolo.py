"""A YOLO-style radar object detector on RAD cubes (RADDet-like: Doppler bins as the channels of a 2D CNN).

Input (:func:`yolo_input`): the cube's linear power ``[K, A, D]`` (range, azimuth, Doppler; the ``radlog rad``
defaults, K = 256, A = 64, D = 64) is max-pooled over groups of Doppler bins (D / ``doppler_groups``
channels) and pairs of range bins, turned into dB and normalised by the frame's median (noise floor) and
10 dB: ``[doppler_groups, K / range_pool, A]`` (the median of every 7th cell).

Network (:class:`RadarYoloNet`): a small residual CNN with stride 4 over range x azimuth, and a YOLO head
per grid cell: objectness, box centre offset within the cell (2), log box size in cells (2), class
scores (:data:`~radlog.models.radar_dataset.CLASSES`).  Training targets (:func:`encode_targets`): each
labelled box is assigned to the cell of its centre; the objectness target is a Gaussian around it
(CenterNet-style focal loss), so decoding (:func:`decode_boxes`) takes local maxima of the objectness.
With ``regression_radius`` 1 (the shipped recipe) the 8 neighbours of the centre cell learn the box and class
too (their centre offset spans -1..2 cells, ``YoloGeometry.offset_span`` 3): an objectness peak that lands
one cell off still decodes to a trained box.

Boxes are in bin-index units of the full cube: centre ``(range index, azimuth index)`` and size (bins), a
labelled inclusive box ``[r0, r1] x [a0, a1]`` having centre ``((r0 + r1) / 2, (a0 + a1) / 2)`` and size
``(r1 - r0 + 1, a1 - a0 + 1)``.  :func:`boxes_to_objects` turns them into detections: range and azimuth
from the centre, elevation from the cube's elevation field at the strongest cell in the box, radial
velocity from the Doppler profile inside the box.
"""
# ruff: noqa: N806, E402 - K x A x D cube notation; torch is imported after import_torch()

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.radar.dsp import import_torch

import_torch()  # first torch import with OpenMP workers that sleep, not spin, on a shared CPU (radlog.radar.dsp)
import torch
from torch import nn

from radlog.errors import ConfigError
from radlog.models.inference import channels_last
from radlog.models.radar_dataset import CLASSES
from radlog.models.radar_features import power_tensor
from radlog.radar.cfar import MagnitudePower

ARCH: str = "radar-yolo-v1"
"""Architecture tag stored in the weights."""
DETECTOR_NAME: str = "yolo-rad-v1"
#: Bird's-eye IoU above which :func:`decode_boxes` suppresses the weaker of two boxes (models with offset_span > 1).
NMS_IOU: float = 0.6
#: Weight of the L1 box loss (offset + log size) against the objectness focal loss and the class loss.
BOX_LOSS_WEIGHT: float = 1.0


@dataclass(frozen=True)
class YoloGeometry:
    """Input and grid sizes of the detector (stored in the weights' hparams)."""

    range_bins: int = 256
    """Range bins of the cube the detector was trained on (K)."""
    azimuth_bins: int = 64
    """Azimuth bins (A)."""
    doppler_bins: int = 64
    """Doppler bins (D)."""
    doppler_groups: int = 16
    """Input channels: max of power over D / doppler_groups consecutive Doppler bins each."""
    range_pool: int = 2
    """Range bins max-pooled into one input row."""
    stride: int = 4
    """Grid cell size in input pixels (the network's total stride)."""
    width: int = 16
    """Channels of the first stage (the second has twice as many)."""
    offset_span: int = 1
    """Cells the predicted centre offset can span: ``offset_span * sigmoid(logit) - (offset_span - 1) / 2``
    (1: the centre lies in the predicting cell, ``radar-yolo-v1`` weights without this field; 3: it may
    lie in a neighbouring cell, so the neighbours of a box's centre cell can regress its box too)."""

    @property
    def input_shape(self) -> tuple[int, int, int]:
        """``(channels, rows, cols)`` of the network input."""
        return (self.doppler_groups, self.range_bins // self.range_pool, self.azimuth_bins)

    @property
    def grid_shape(self) -> tuple[int, int]:
        """``(range cells, azimuth cells)`` of the head's output."""
        _, h, w = self.input_shape
        return (h // self.stride, w // self.stride)

    @property
    def cell_bins(self) -> tuple[int, int]:
        """Full-cube bins per grid cell: (range, azimuth)."""
        return (self.range_pool * self.stride, self.stride)

    def offset(self, logit: torch.Tensor) -> torch.Tensor:
        """Centre offset (cells, from the cell's corner) of offset logits."""
        return torch.sigmoid(logit) * self.offset_span - (self.offset_span - 1) / 2

    @property
    def cube_shape(self) -> tuple[int, int, int]:
        """The trained cube shape ``(K, A, D)``."""
        return (self.range_bins, self.azimuth_bins, self.doppler_bins)

    def check_cube(self, shape: tuple[int, ...], source: str = "cube") -> None:
        """Raise ConfigError when a cube ``[K, A, D]`` does not have the trained shape."""
        want = self.cube_shape
        if tuple(shape) != want:
            raise ConfigError(
                f"{source}: RAD cube of shape {list(shape)}, the YOLO detector was trained on {list(want)}"
            )


def yolo_input(
    power: npt.NDArray[Any] | torch.Tensor | MagnitudePower, geo: YoloGeometry, pooled: torch.Tensor | None = None
) -> torch.Tensor:
    """Network input ``[G, K / range_pool, A]`` (float32) of one cube's linear power ``[K, A, D]``.

    The max over each (range rows of a pool x Doppler group) is taken as element-wise maxima of strided
    views (the same values as one 5-D ``amax``, several times faster on a CPU).  ``pooled``: the cube's
    power already max-pooled over the Doppler groups, ``[K, A, G]``
    (:func:`radlog.models.radar_features.doppler_pooled` with ``group = D / G``), when at hand.
    """
    return _yolo_input_hwc(power, geo, pooled).permute(2, 0, 1).contiguous()


def _yolo_input_hwc(
    power: npt.NDArray[Any] | torch.Tensor | MagnitudePower, geo: YoloGeometry, pooled: torch.Tensor | None = None
) -> torch.Tensor:
    """:func:`yolo_input` as ``[K / range_pool, A, G]``: a batch of these stacked and permuted to
    ``[B, G, K', A]`` is the channels-last input of the CPU inference form, without a copy."""
    K, A, D = power.shape
    rp, dg = geo.range_pool, D // geo.doppler_groups
    if pooled is None:
        p = power_tensor(power)
        x = p[0::rp]
        for i in range(1, rp):
            x = torch.maximum(x, p[i::rp])  # [K', A, D]
        m = x[..., 0::dg]
        for j in range(1, dg):
            m = torch.maximum(m, x[..., j::dg])  # [K', A, G]
    else:
        if tuple(pooled.shape) != (K, A, geo.doppler_groups):
            raise ConfigError(f"pooled power of shape {list(pooled.shape)}, expected {[K, A, geo.doppler_groups]}")
        m = pooled[0::rp]
        for i in range(1, rp):
            m = torch.maximum(m, pooled[i::rp])  # [K', A, G]
    db = torch.log10(m.clamp_min(1e-6)).mul_(10.0)
    floor = db.flatten()[::7].median()  # the median of every 7th cell: the same floor to ~0.01 dB, 20x cheaper
    return db.sub_(floor).div_(10.0)


def _yolo_input_reference(power: npt.NDArray[Any] | torch.Tensor, geo: YoloGeometry) -> torch.Tensor:
    """:func:`yolo_input` as one 5-D ``amax`` (the definition; tests compare the two)."""
    p = torch.as_tensor(power).float()
    K, A, D = p.shape
    g = geo.doppler_groups
    p = p.view(K // geo.range_pool, geo.range_pool, A, g, D // g).amax(dim=(1, 4))  # [K', A, G]
    db = torch.log10(p.clamp_min(1e-6)).mul_(10.0)
    floor = db.flatten()[::7].median()
    return db.sub_(floor).div_(10.0).permute(2, 0, 1).contiguous()


def _conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.SiLU(inplace=True))


class _Residual(nn.Module):
    def __init__(self, c: int) -> None:
        super().__init__()
        self.a = _conv_bn(c, c)
        self.b = nn.Sequential(nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c))
        self.act = nn.SiLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.act(x + self.b(self.a(x)))
        return out


class RadarYoloNet(nn.Module):
    """Backbone (stride 4, two residual stages) + YOLO head: ``[B, G, H, W]`` -> ``[B, 5 + classes, H/4, W/4]``.

    Output channels: 0 objectness logit, 1-2 centre offset logits (range, azimuth), 3-4 log size in cells
    (range, azimuth), 5.. class logits.
    """

    def __init__(self, geo: YoloGeometry, num_classes: int = len(CLASSES)) -> None:
        super().__init__()
        w = geo.width
        self.geo = geo
        self.features = nn.Sequential(
            _conv_bn(geo.doppler_groups, w, 2),
            _Residual(w),
            _conv_bn(w, 2 * w, 2),
            _Residual(2 * w),
            _Residual(2 * w),
            _conv_bn(2 * w, 2 * w),
        )
        self.head = nn.Conv2d(2 * w, 5 + num_classes, 1)
        bias = self.head.bias
        if bias is not None:
            with torch.no_grad():
                bias.zero_()
                bias[0] = -4.0  # objectness prior ~2 %

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.head(self.features(x))
        return out


class YoloTargets(NamedTuple):
    """Training targets of one frame on the grid ``[H, W]``."""

    heat: npt.NDArray[np.float32]
    """``[H, W]`` Gaussian objectness target (1 at each box's centre cell)."""
    cells: npt.NDArray[np.int64]
    """``[M]`` flat cell index of each box's centre."""
    box: npt.NDArray[np.float32]
    """``[M, 4]`` offset within the cell (range, azimuth; 0..1) and log size in cells (range, azimuth)."""
    cls: npt.NDArray[np.int64]
    """``[M]`` class index."""
    reg_cells: npt.NDArray[np.int64]
    """``[Q]`` cells trained to regress a box and class (the centre cells, and with ``radius`` their
    neighbours; each cell belongs to the box whose centre is nearest in units of its Gaussian)."""
    reg_box: npt.NDArray[np.float32]
    """``[Q, 4]`` their targets: centre offset from the cell (cells; -1..2 for neighbours) and log size."""
    reg_cls: npt.NDArray[np.int64]
    """``[Q]`` their class."""
    reg_weight: npt.NDArray[np.float32]
    """``[Q]`` loss weight: 1 at a centre cell, ``max(Gaussian, 0.3)`` at a neighbour."""


def encode_targets(
    boxes: npt.NDArray[np.int64], classes: npt.NDArray[np.int64], geo: YoloGeometry, radius: int = 0
) -> YoloTargets:
    """Targets from inclusive bin boxes ``[M, >=4]`` (range min, max, azimuth min, max, ...) and classes ``[M]``.

    ``radius``: also train the cells within this many cells (Chebyshev) of each centre cell to regress the
    box (needs ``geo.offset_span >= 2 radius + 1``): where the objectness peak lands one cell off, the
    decoded box is still trained.
    """
    H, W = geo.grid_shape
    cr, ca = geo.cell_bins
    if radius and geo.offset_span < 2 * radius + 1:
        raise ConfigError(f"regression radius {radius} needs offset_span >= {2 * radius + 1}, got {geo.offset_span}")
    heat = np.zeros((H, W), dtype=np.float32)
    idx, tbox, tcls = [], [], []
    owner_w = np.full(H * W, -1.0)
    owner: dict[int, tuple[float, list[float], int, float]] = {}
    rr, aa = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    for (r0, r1, a0, a1), c in zip(np.asarray(boxes)[:, :4], classes, strict=True):
        rc = (r0 + r1 + 1) / 2 / cr  # centre in cells (continuous; cell i spans [i, i + 1))
        ac = (a0 + a1 + 1) / 2 / ca
        i, j = min(int(rc), H - 1), min(int(ac), W - 1)
        hr, ha = (r1 - r0 + 1) / cr, (a1 - a0 + 1) / ca
        sr, sa = max(hr / 6, 0.4), max(ha / 6, 0.4)
        g = np.exp(-((rr - i) ** 2) / (2 * sr**2) - ((aa - j) ** 2) / (2 * sa**2))
        np.maximum(heat, g.astype(np.float32), out=heat)
        idx.append(i * W + j)
        tbox.append([rc - i, ac - j, np.log(hr), np.log(ha)])
        tcls.append(int(c))
        for di in range(-radius, radius + 1):
            for dj in range(-radius, radius + 1):
                ii, jj = i + di, j + dj
                if not (0 <= ii < H and 0 <= jj < W):
                    continue
                k = ii * W + jj
                gk = 2.0 if (di, dj) == (0, 0) else float(g[ii, jj])  # a centre cell always wins
                if gk > owner_w[k]:
                    owner_w[k] = gk
                    owner[k] = (gk, [rc - ii, ac - jj, np.log(hr), np.log(ha)], int(c), 1.0 if gk > 1 else max(gk, 0.3))
    for k in idx:
        heat.flat[k] = 1.0
    reg = sorted(owner)
    return YoloTargets(
        heat,
        np.asarray(idx, dtype=np.int64),
        np.asarray(tbox, dtype=np.float32).reshape(-1, 4),
        np.asarray(tcls, dtype=np.int64),
        np.asarray(reg, dtype=np.int64),
        np.asarray([owner[k][1] for k in reg], dtype=np.float32).reshape(-1, 4),
        np.asarray([owner[k][2] for k in reg], dtype=np.int64),
        np.asarray([owner[k][3] for k in reg], dtype=np.float32),
    )


def yolo_loss(
    out: torch.Tensor, targets: list[YoloTargets], geo: YoloGeometry | None = None
) -> tuple[torch.Tensor, dict[str, float]]:
    """Focal objectness loss (CenterNet) + L1 box + cross-entropy class, for a batch ``out [B, 5 + C, H, W]``.

    Box and class losses are weighted means over the targets' regression cells (``reg_*``); ``geo`` gives
    the offset parameterisation (default: :class:`YoloGeometry`'s).
    """
    geo = geo or YoloGeometry()
    B, _, H, W = out.shape
    heat_t = torch.from_numpy(np.stack([t.heat for t in targets]))
    logit = out[:, 0]
    p = torch.sigmoid(logit).clamp(1e-4, 1 - 1e-4)
    pos = heat_t.eq(1.0)
    pos_loss = -(torch.log(p) * (1 - p) ** 2)[pos].sum()
    neg_loss = -(torch.log(1 - p) * p**2 * (1 - heat_t) ** 4)[~pos].sum()
    n_pos = max(int(pos.sum()), 1)
    obj = (pos_loss + neg_loss) / n_pos
    flat = out.view(B, out.shape[1], H * W)
    b_idx = torch.cat([torch.full((len(t.reg_cells),), i, dtype=torch.long) for i, t in enumerate(targets)])
    c_idx = torch.from_numpy(np.concatenate([t.reg_cells for t in targets]))
    if c_idx.numel():
        sel = flat[b_idx, :, c_idx]  # [Q, 5 + C]
        tb = torch.from_numpy(np.concatenate([t.reg_box for t in targets]))
        w = torch.from_numpy(np.concatenate([t.reg_weight for t in targets]))
        l1 = (geo.offset(sel[:, 1:3]) - tb[:, :2]).abs().sum(1) + (sel[:, 3:5] - tb[:, 2:]).abs().sum(1)
        box = (w * l1).sum() / w.sum()
        ce = nn.functional.cross_entropy(
            sel[:, 5:], torch.from_numpy(np.concatenate([t.reg_cls for t in targets])), reduction="none"
        )
        cls = (w * ce).sum() / w.sum()
    else:
        box = cls = out.sum() * 0.0
    total = obj + BOX_LOSS_WEIGHT * box + cls
    return total, {"obj": float(obj.detach()), "box": float(box.detach()), "cls": float(cls.detach())}


class DecodedBoxes(NamedTuple):
    """``N`` boxes of one frame in full-cube bin-index units."""

    center: npt.NDArray[np.float64]
    """``[N, 2]`` (range index, azimuth index), continuous."""
    size: npt.NDArray[np.float64]
    """``[N, 2]`` (range bins, azimuth bins)."""
    score: npt.NDArray[np.float64]
    """``[N]`` objectness x class probability."""
    cls: npt.NDArray[np.int64]
    """``[N]`` class index."""
    class_prob: npt.NDArray[np.float64]
    """``[N, C]`` class probabilities."""

    def inclusive_bins(self, geo: YoloGeometry) -> npt.NDArray[np.int64]:
        """``[N, 4]`` inclusive (range min, max, azimuth min, max) bins, clipped to the cube."""
        lo = np.round(self.center - (self.size - 1) / 2)
        hi = np.round(self.center + (self.size - 1) / 2)
        out = np.stack([lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]], axis=1) if len(lo) else np.zeros((0, 4))
        out[:, :2] = np.clip(out[:, :2], 0, geo.range_bins - 1)
        out[:, 2:] = np.clip(out[:, 2:], 0, geo.azimuth_bins - 1)
        out[:, 1] = np.maximum(out[:, 1], out[:, 0])
        out[:, 3] = np.maximum(out[:, 3], out[:, 2])
        return out.astype(np.int64)


def _nms_keep(boxes: DecodedBoxes, geo: YoloGeometry, iou_threshold: float) -> npt.NDArray[np.int64]:
    """Indices (into ``boxes``, sorted by descending score) that greedy NMS on bird's-eye boxes keeps.

    The bird's-eye box of a RAD box is its polar sector's x-y bounding box (the AP metric's,
    :func:`radlog.models.radar_train.bev_boxes`); IoU does not depend on the range bin size, so the sectors
    are built in range-bin units on the ``radlog rad`` azimuth grid (``u = -1 + 2 b / A``).
    """
    from radlog.models.radar_train import bev_boxes, iou_matrix

    n = len(boxes.score)
    if n <= 1:
        return np.arange(n, dtype=np.int64)
    bev = bev_boxes(
        boxes.inclusive_bins(geo),
        np.arange(geo.range_bins, dtype=np.float64),
        -1.0 + 2.0 * np.arange(geo.azimuth_bins, dtype=np.float64) / geo.azimuth_bins,
    )
    iou = iou_matrix(bev, bev)
    suppressed = np.zeros(n, dtype=bool)
    keep = []
    for i in range(n):
        if not suppressed[i]:
            keep.append(i)
            suppressed |= iou[i] > iou_threshold
    return np.asarray(keep, dtype=np.int64)


def decode_boxes(
    out: torch.Tensor, geo: YoloGeometry, threshold: float = 0.3, max_boxes: int = 64, nms_iou: float = NMS_IOU
) -> list[DecodedBoxes]:
    """Boxes of a batch of head outputs ``[B, 5 + C, H, W]`` whose objectness exceeds ``threshold``.

    A model whose neighbour cells were trained to regress boxes (``geo.offset_span > 1``): every cell above
    the threshold proposes its box, and greedy non-maximum suppression on bird's-eye boxes (IoU above
    ``nms_iou``, :func:`_nms_keep`) removes the copies that the cells around one object propose, while
    adjacent objects (pedestrians side by side, a person beside a car: centres one cell apart) keep their
    own boxes.  A ``radar-yolo-v1`` model of ``offset_span`` 1 (only centre cells trained): objectness local
    maxima (3x3).  At most ``max_boxes`` per frame, strongest first.
    """
    cr, ca = geo.cell_bins
    heat = torch.sigmoid(out[:, 0:1])
    by_peak = geo.offset_span == 1
    peak = heat == nn.functional.max_pool2d(heat, 3, 1, 1) if by_peak else None
    result = []
    for b in range(out.shape[0]):
        h = heat[b, 0]
        mask = h > threshold
        if peak is not None:
            mask &= peak[b, 0]
        ii, jj = torch.nonzero(mask, as_tuple=True)
        o = out[b][:, ii, jj]  # [5 + C, N]
        prob = torch.softmax(o[5:], dim=0)
        pmax, cls = prob.max(dim=0)
        score = h[ii, jj] * pmax
        order = torch.argsort(score, descending=True)[: max_boxes if by_peak else 4 * max_boxes]
        off = geo.offset(o[1:3])
        center = torch.stack([(ii + off[0]) * cr, (jj + off[1]) * ca], dim=1) - 0.5
        size = torch.stack([torch.exp(o[3]) * cr, torch.exp(o[4]) * ca], dim=1)
        boxes = DecodedBoxes(
            center[order].double().numpy(),
            size[order].double().clamp_min(1.0).numpy(),
            score[order].double().numpy(),
            cls[order].numpy().astype(np.int64),
            prob[:, order].T.double().numpy(),
        )
        if not by_peak:
            keep = _nms_keep(boxes, geo, nms_iou)[:max_boxes]
            boxes = DecodedBoxes(
                boxes.center[keep], boxes.size[keep], boxes.score[keep], boxes.cls[keep], boxes.class_prob[keep]
            )
        result.append(boxes)
    return result


def boxes_to_objects(
    boxes: DecodedBoxes,
    power: npt.NDArray[np.float32] | MagnitudePower,
    elevation_rad: npt.NDArray[Any] | None,
    range_m: npt.NDArray[np.float64],
    azimuth_sin: npt.NDArray[np.float64],
    velocity_mps: npt.NDArray[np.float64],
    geo: YoloGeometry,
    embedding: npt.NDArray[np.float32] | None = None,
) -> Any:
    """:class:`~radlog.radar.cfar.RadarObjects` of decoded boxes on one cube (power ``[K, A, D]``, axes in m, sin, m/s).

    Range and azimuth from the box centre; elevation from ``elevation_rad`` (``[K, A]`` or ``[K, A, D]``) at
    the box's strongest range/azimuth cell; radial velocity from the peak of the Doppler profile summed over
    the box (parabolic interpolation); Doppler bins: the profile's extent within 10 dB of its peak.
    """
    from radlog.radar.cfar import objects_from_points

    n = len(boxes.score)
    bins = boxes.inclusive_bins(geo)
    dr = float(range_m[1] - range_m[0]) if len(range_m) > 1 else 1.0
    du = float(azimuth_sin[1] - azimuth_sin[0]) if len(azimuth_sin) > 1 else 1.0
    dv = float(velocity_mps[1] - velocity_mps[0]) if len(velocity_mps) > 1 else 1.0
    D = power.shape[2]
    xyz = np.zeros((n, 3))
    vel = np.zeros(n)
    has_el = np.zeros(n, dtype=bool)
    full_bins = np.zeros((n, 6), dtype=np.int64)
    cells = np.zeros(n, dtype=np.int64)
    for k in range(n):
        r0, r1, a0, a1 = (int(v) for v in bins[k])
        sub = power[r0 : r1 + 1, a0 : a1 + 1]  # [r, a, D]
        prof = sub.sum(axis=(0, 1), dtype=np.float64)
        m = int(np.argmax(prof))
        lm, l0, lp = (float(np.log(max(prof[(m + s) % D], 1e-30))) for s in (-1, 0, 1))
        den = lm - 2 * l0 + lp
        frac = 0.5 * (lm - lp) / den if den < 0 else 0.0
        vel[k] = float(velocity_mps[m]) + float(np.clip(frac, -0.5, 0.5)) * dv
        above = prof >= prof[m] * 0.1
        lo = m
        while above[(lo - 1) % D] and (m - lo) < D - 1:
            lo -= 1
        hi = m
        while above[(hi + 1) % D] and (hi - lo) < D - 1:
            hi += 1
        ra = sub.max(axis=2)
        pr, pa = np.unravel_index(int(np.argmax(ra)), ra.shape)
        rng = float(range_m[0]) + boxes.center[k, 0] * dr
        u = float(np.clip(float(azimuth_sin[0]) + boxes.center[k, 1] * du, -1.0, 1.0))
        el = 0.0
        if elevation_rad is not None:
            e = elevation_rad[r0 + pr, a0 + pa]
            e = float(e[m]) if np.ndim(e) else float(e)
            if np.isfinite(e):
                el, has_el[k] = e, True
        x, z = rng * u, rng * np.sin(el)
        xyz[k] = (x, np.sqrt(max(rng * rng - x * x - z * z, 0.0)), z)
        full_bins[k] = (r0, r1, a0, a1, lo % D, hi % D)
        cells[k] = sub.shape[0] * sub.shape[1]
    names = tuple(CLASSES[int(c)] for c in boxes.cls)
    emb = np.zeros((n, 0), dtype=np.float32) if embedding is None else embedding
    return objects_from_points(
        xyz, vel, boxes.score, emb, has_elevation=has_el, num_cells=cells, bins=full_bins, class_name=names
    )


class RadarYoloDetector:
    """The trained detector: weights -> :meth:`predict` on cubes (in :func:`~radlog.models.inference.for_cpu_inference`
    form)."""

    def __init__(self, model: RadarYoloNet, geo: YoloGeometry, threshold: float = 0.3) -> None:
        from radlog.models.inference import for_cpu_inference

        self.model = for_cpu_inference(model.eval())
        self.geo = geo
        self.threshold = threshold

    @classmethod
    def load(cls, path: str | Any, threshold: float = 0.3) -> RadarYoloDetector:
        """Load a weights file (InputError: missing, unreadable or another architecture)."""
        from radlog.models.radar_weights import load_state_strict, load_weights

        hp, sd = load_weights(path, ARCH)
        geo = YoloGeometry(**{k: int(v) for k, v in hp.items() if k in YoloGeometry.__dataclass_fields__})
        model = RadarYoloNet(geo)
        load_state_strict(model, sd, path)
        return cls(model, geo, threshold)

    def predict(
        self, powers: Sequence[npt.NDArray[np.float32] | MagnitudePower], pooled: list[torch.Tensor] | None = None
    ) -> list[DecodedBoxes]:
        """Decoded boxes of a batch of cubes' power ``[K, A, D]`` (``pooled``: see :func:`yolo_input`).

        A cube's boxes are the same whatever batch it is in: the network runs on oneDNN at every batch size
        (:mod:`radlog.models.inference`) and each cube's output is decoded on its own.  Batches of ~8 cubes
        take ~0.6x the time per cube of one at a time.
        """
        for p in powers:
            self.geo.check_cube(p.shape)
        if not powers:
            return []
        with torch.inference_mode():
            pools = pooled if pooled is not None else [None] * len(powers)
            x = torch.stack([_yolo_input_hwc(p, self.geo, q) for p, q in zip(powers, pools, strict=True)])
            x = channels_last(x.permute(0, 3, 1, 2))  # [B, G, K', A], already channels-last: no copy
            out = self.model(x).contiguous()
            return [decode_boxes(out[i : i + 1], self.geo, self.threshold)[0] for i in range(out.shape[0])]


def default_detector_path() -> Any:
    """The shipped weights file."""
    from radlog.models.radar_weights import WEIGHTS_DIR

    return WEIGHTS_DIR / "radar_detector.pt"


__all__ = [
    "ARCH",
    "DETECTOR_NAME",
    "NMS_IOU",
    "DecodedBoxes",
    "RadarYoloDetector",
    "RadarYoloNet",
    "YoloGeometry",
    "YoloTargets",
    "boxes_to_objects",
    "decode_boxes",
    "default_detector_path",
    "encode_targets",
    "yolo_input",
]
