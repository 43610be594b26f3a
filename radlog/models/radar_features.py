"""3D-CNN radar features: the RAD data inside a detection's box -> an embedding and class probabilities.

Crop (:func:`crop_box`): the cube's power inside the box's range x azimuth bins (one bin of margin each
side; at least ``min_range_bins`` x ``min_azimuth_bins``), all Doppler bins max-pooled to ``crop_size``,
in dB relative to the frame's median (noise floor) / 10 dB, resampled bilinearly to a fixed
``crop_size^3`` grid (range, azimuth, Doppler).  Four scalars go with it (what the fixed-size resampling
loses): range / 25 m, range extent / 5 m, cross-range extent / 5 m, and peak level over the floor / 30 dB.

Network (:class:`RadarFeatureNet`): three 3D conv stages (the first with stride 2, max-pooling before
the last) -> global average and max pooling -> with the scalars, a linear layer -> the embedding
(L2-normalised, ``embedding_dim``) -> class logits (:data:`~radlog.models.radar_dataset.CLASSES`).
The embedding is recorded as ``radar-3dcnn-v1``.
"""
# ruff: noqa: N806, E402 - K x A x D cube notation; torch is imported after import_torch()

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from radlog.radar.dsp import import_torch

import_torch()  # first torch import with OpenMP workers that sleep, not spin, on a shared CPU (radlog.radar.dsp)
import torch
from torch import nn

from radlog.models.radar_dataset import CLASSES
from radlog.radar.cfar import MagnitudePower, as_power_array

# This module reads cubes through tensors over the read-only bytes of their messages and never writes them;
# torch's warning about tensors over non-writable arrays (given once per process) is not for that use.  One
# filter here, not a catch_warnings per cube: that would rewrite the process-wide filters from the detect
# stage's prefetch thread while other threads run.
warnings.filterwarnings(
    "ignore", message="The given NumPy array is not writable", category=UserWarning, module=__name__
)

ARCH: str = "radar-3dcnn-v1"
"""Architecture tag stored in the weights."""
EMBEDDING_NAME: str = "radar-3dcnn-v1"
"""embedding_name of the detections whose embedding this model fills."""
NUM_SCALARS: int = 4


@dataclass(frozen=True)
class FeatureGeometry:
    """Crop and network sizes (stored in the weights' hparams)."""

    crop_size: int = 16
    """Crop grid edge (range = azimuth = Doppler cells)."""
    embedding_dim: int = 64
    """Embedding length."""
    width: int = 8
    """Channels of the first 3D conv stage (then 2x, 4x)."""
    min_range_bins: int = 6
    """Smallest crop in range (bins) — small boxes (CFAR peaks) are widened to it around their centre."""
    min_azimuth_bins: int = 4
    """Smallest crop in azimuth (bins)."""


def power_tensor(power: npt.NDArray[Any] | torch.Tensor | MagnitudePower) -> torch.Tensor:
    """A power cube as a float32 tensor (a :class:`~radlog.radar.cfar.MagnitudePower` squared in full)."""
    if isinstance(power, torch.Tensor):
        return power.float()
    return torch.from_numpy(as_power_array(power))


def doppler_pooled(power: npt.NDArray[np.float32] | torch.Tensor | MagnitudePower, group: int) -> torch.Tensor:
    """``[K, A, D // group]`` max of the power ``[K, A, D]`` over each run of ``group`` Doppler bins (float32).

    Element-wise maxima of strided views (exactly the values of a reshape + ``amax``, several times faster);
    computed once per cube, it is shared by the crops of all boxes (and by the detector's input).  A
    :class:`~radlog.radar.cfar.MagnitudePower` is pooled on its magnitudes (:func:`doppler_pooled_magnitude`,
    the same values) without squaring the whole cube.
    """
    if isinstance(power, MagnitudePower):
        return doppler_pooled_magnitude(power.magnitude, group)
    p = power_tensor(power)
    D = p.shape[2]
    m = p[..., 0 : group * (D // group) : group]
    for j in range(1, group):
        m = torch.maximum(m, p[..., j : group * (D // group) : group])
    return m


def doppler_pooled_magnitude(magnitude: npt.NDArray[np.float16], group: int) -> torch.Tensor:
    """:func:`doppler_pooled` of a ``magnitude_float16`` cube's power, from the magnitudes ``[K, A, D]`` themselves.

    The same float32 values as ``doppler_pooled(cube_power(magnitude), group)``: squaring is monotonic, so the
    group maxima are taken on the magnitudes (as their float16 bit patterns, which order non-negative halves
    as integers do) and only the maxima are squared — a quarter of the cells, and no float32 copy of the cube.
    Magnitudes are never negative.
    """
    m = np.ascontiguousarray(magnitude)
    if m.dtype != np.float16 or m.ndim != 3:
        raise ValueError(f"a float16 magnitude cube [K, A, D] is needed, got {m.dtype} {list(m.shape)}")
    bits = torch.from_numpy(m.view(np.int16))  # a read-only view of the message's bytes, only read (see above)
    D = bits.shape[2]
    top = bits[..., 0 : group * (D // group) : group]
    for j in range(1, group):
        top = torch.maximum(top, bits[..., j : group * (D // group) : group])
    return top.view(torch.float16).float().square_()


def crop_box(
    power: npt.NDArray[np.float32] | torch.Tensor | MagnitudePower,
    bins: npt.NDArray[np.int64],
    range_m: npt.NDArray[np.float64],
    azimuth_sin: npt.NDArray[np.float64],
    geo: FeatureGeometry,
    floor_db: float | None = None,
    pooled: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Crops ``[N, 1, S, S, S]`` and scalars ``[N, 4]`` of inclusive boxes ``bins [N, >=4]`` on a cube ``[K, A, D]``.

    ``floor_db``: the frame's median power in dB (computed when not given).  ``pooled``: the cube's
    :func:`doppler_pooled` power with ``group = max(D // S, 1)`` when already at hand (e.g. from the YOLO
    detector's input).

    All boxes are resampled at once: the trilinear weights of ``interpolate(..., align_corners=False)`` are
    separable, so each axis is one gather and one weighted sum over the batch (the values of the box-by-box
    :func:`_crop_box_reference` to float rounding, several times faster for a frame's dozen boxes).
    """
    K, A, D = (int(v) for v in power.shape)
    S = geo.crop_size
    g = max(D // S, 1)
    b = np.asarray(bins, dtype=np.int64).reshape(-1, np.shape(bins)[-1] if np.ndim(bins) == 2 else 4)
    n = b.shape[0]
    if n == 0:
        return torch.zeros((0, 1, S, S, S)), torch.zeros((0, NUM_SCALARS))
    exact_groups = g * (D // g) == D
    if pooled is not None and exact_groups:
        q = pooled  # [K, A, Dg]; the full power is not needed then
    else:
        p = power_tensor(power)
        q = doppler_pooled(p, g)
    if floor_db is None:
        # median over every 4th range row of the Doppler maxima: the same noise floor, 4x cheaper than all rows
        rows = q[::4].amax(dim=2) if exact_groups else p[::4].amax(dim=2)  # the max of the group maxima: the same
        floor_db = float(torch.log10(rows.clamp_min(1e-6)).median()) * 10.0
    box = np.empty((n, 4), dtype=np.int64)
    for k in range(n):
        lo_r, hi_r, lo_a, hi_a = (int(v) for v in b[k, :4])
        box[k, :2] = _widen(lo_r - 1, hi_r + 1, geo.min_range_bins, K)
        box[k, 2:] = _widen(lo_a - 1, hi_a + 1, geo.min_azimuth_bins, A)
    r0, r1, a0, a1 = box.T
    len_r, len_a = r1 - r0 + 1, a1 - a0 + 1
    # every box's window, padded to the longest (the padding gets zero weight and no say in the peak)
    span_r, span_a = np.arange(int(len_r.max())), np.arange(int(len_a.max()))
    in_r, in_a = span_r[None] < len_r[:, None], span_a[None] < len_a[:, None]  # [N, Lr], [N, La]
    ri = torch.from_numpy(np.minimum(r0[:, None] + span_r, K - 1))
    ai = torch.from_numpy(np.minimum(a0[:, None] + span_a, A - 1))
    win = q[ri[:, :, None], ai[:, None, :]]  # [N, Lr, La, Dg] linear power
    inside = torch.from_numpy(in_r[:, :, None] & in_a[:, None, :])
    peak = win.amax(dim=3).masked_fill_(~inside, 0.0).amax(dim=(1, 2)).double().numpy()
    db = torch.log10(win.clamp_min_(1e-6)).mul_(10.0).sub_(floor_db).div_(10.0)  # the crops' units
    w_r = _linear_weights(len_r, span_r.size, S)  # [N, S, Lr]
    w_a = _linear_weights(len_a, span_a.size, S)  # [N, S, La]
    x = torch.bmm(w_r, db.reshape(n, span_r.size, -1)).reshape(n, S, span_a.size, -1)  # [N, S, La, Dg]
    crops = torch.matmul(w_a[:, None], x)  # [N, S, S, Dg]
    Dg = q.shape[2]
    if Dg != S:  # Doppler resampled too (a cube with fewer than S Doppler bins, or not a multiple of S)
        crops = crops @ _linear_weights(np.array([Dg]), Dg, S)[0].T
    peak_db = 10.0 * np.log10(np.maximum(peak, 1e-6))  # the boxes' peaks in dB (log is monotonic)
    dr = float(range_m[1] - range_m[0]) if len(range_m) > 1 else 1.0
    du = float(azimuth_sin[1] - azimuth_sin[0]) if len(azimuth_sin) > 1 else 1.0
    rc = float(range_m[0]) + (r0 + r1) / 2 * dr
    scal = np.stack([rc / 25.0, len_r * dr / 5.0, rc * len_a * du / 5.0, (peak_db - floor_db) / 30.0], axis=1)
    return crops[:, None].contiguous(), torch.from_numpy(scal.astype(np.float32))


def _linear_weights(length: npt.NDArray[np.int64], width: int, size: int) -> torch.Tensor:
    """``[N, size, width]`` weights of a linear resampling of runs of ``length`` (<= width) samples to ``size``.

    Row ``j`` of run ``n`` holds the two taps of torch's ``interpolate(..., align_corners=False)``: source
    coordinate ``(j + 0.5) length / size - 0.5``, clamped at 0, in float32 (its arithmetic).
    """
    n = length.shape[0]
    scale = (length.astype(np.float32) / np.float32(size))[:, None]
    src = np.maximum(scale * (np.arange(size, dtype=np.float32) + np.float32(0.5)) - np.float32(0.5), np.float32(0))
    lo = src.astype(np.int64)
    hi = lo + (lo < (length[:, None] - 1))
    w1 = np.clip(src - lo, 0.0, 1.0).astype(np.float32)
    w = np.zeros((n, size, width), dtype=np.float32)
    rows, cols = np.meshgrid(np.arange(n), np.arange(size), indexing="ij")
    w[rows, cols, lo] = 1.0 - w1
    w[rows, cols, hi] += w1
    return torch.from_numpy(w)


def _crop_box_reference(
    power: npt.NDArray[np.float32] | torch.Tensor,
    bins: npt.NDArray[np.int64],
    range_m: npt.NDArray[np.float64],
    azimuth_sin: npt.NDArray[np.float64],
    geo: FeatureGeometry,
    floor_db: float | None = None,
    pooled: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`crop_box` box by box, with torch's own trilinear ``interpolate`` (the definition; tests compare)."""
    p = torch.as_tensor(power).float()
    K, A, D = p.shape
    S = geo.crop_size
    g = max(D // S, 1)
    b = np.asarray(bins, dtype=np.int64).reshape(-1, np.shape(bins)[-1] if np.ndim(bins) == 2 else 4)
    n = b.shape[0]
    crops = torch.zeros((n, 1, S, S, S))
    scal = torch.zeros((n, NUM_SCALARS))
    if n == 0:
        return crops, scal
    if floor_db is None:
        # median over every 4th range row of the Doppler maxima: the same noise floor, 4x cheaper than all rows
        if pooled is not None and g * (D // g) == D:
            rows = pooled[::4].amax(dim=2)  # the max of the group maxima: the same values
        else:
            rows = p[::4].amax(dim=2)
        floor_db = float(torch.log10(rows.clamp_min(1e-6)).median()) * 10.0
    dr = float(range_m[1] - range_m[0]) if len(range_m) > 1 else 1.0
    du = float(azimuth_sin[1] - azimuth_sin[0]) if len(azimuth_sin) > 1 else 1.0
    for k in range(n):
        r0, r1, a0, a1 = (int(v) for v in b[k, :4])
        r0, r1 = _widen(r0 - 1, r1 + 1, geo.min_range_bins, K)
        a0, a1 = _widen(a0 - 1, a1 + 1, geo.min_azimuth_bins, A)
        if pooled is None:
            sub = p[r0 : r1 + 1, a0 : a1 + 1]  # [r, a, D]
            sub = sub[..., : g * (D // g)].reshape(sub.shape[0], sub.shape[1], D // g, g).amax(dim=3)
        else:
            sub = pooled[r0 : r1 + 1, a0 : a1 + 1]  # the same values, pooled once for the cube
        db = torch.log10(sub.clamp_min(1e-6)).mul_(10.0)  # [r, a, D // g]
        peak = float(db.max())
        x = db.sub_(floor_db).div_(10.0)[None, None]
        crops[k] = nn.functional.interpolate(x, size=(S, S, S), mode="trilinear", align_corners=False)[0]
        rc = float(range_m[0]) + (r0 + r1) / 2 * dr
        scal[k] = torch.tensor(
            [rc / 25.0, (r1 - r0 + 1) * dr / 5.0, rc * (a1 - a0 + 1) * du / 5.0, (peak - floor_db) / 30.0]
        )
    return crops, scal


def _widen(lo: int, hi: int, min_len: int, n: int) -> tuple[int, int]:
    """Inclusive ``[lo, hi]`` grown symmetrically to ``min_len`` and clipped to ``[0, n - 1]``."""
    grow = max(min_len - (hi - lo + 1), 0)
    lo, hi = lo - grow // 2, hi + grow - grow // 2
    return max(lo, 0), min(max(hi, lo), n - 1)


def _stage(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv3d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm3d(cout), nn.ReLU(inplace=True))


class RadarFeatureNet(nn.Module):
    """``(crops [N, 1, S, S, S], scalars [N, 4])`` -> ``(embedding [N, E] L2-normalised, class logits [N, C])``."""

    def __init__(self, geo: FeatureGeometry, num_classes: int = len(CLASSES)) -> None:
        super().__init__()
        w = geo.width
        self.geo = geo
        self.body = nn.Sequential(_stage(1, w, 2), _stage(w, 2 * w), nn.MaxPool3d(2), _stage(2 * w, 4 * w))
        self.embed = nn.Linear(8 * w + NUM_SCALARS, geo.embedding_dim)
        self.classify = nn.Linear(geo.embedding_dim, num_classes)

    def forward(self, crops: torch.Tensor, scalars: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        f = self.body(crops)
        pooled = torch.cat([f.mean(dim=(2, 3, 4)), f.amax(dim=(2, 3, 4)), scalars], dim=1)
        e = torch.relu(self.embed(pooled))
        return nn.functional.normalize(e, dim=1), self.classify(e)


class RadarFeatureExtractor:
    """The trained feature model: weights -> :meth:`features` of boxes on a cube (in
    :func:`~radlog.models.inference.for_cpu_inference` form)."""

    def __init__(self, model: RadarFeatureNet, geo: FeatureGeometry) -> None:
        from radlog.models.inference import for_cpu_inference

        self.model = for_cpu_inference(model.eval())  # crops have one channel: their layout is channels-last too
        self.geo = geo

    @classmethod
    def load(cls, path: str | Any) -> RadarFeatureExtractor:
        """Load a weights file (InputError: missing, unreadable or another architecture)."""
        from radlog.models.radar_weights import load_state_strict, load_weights

        hp, sd = load_weights(path, ARCH)
        geo = FeatureGeometry(**{k: int(v) for k, v in hp.items() if k in FeatureGeometry.__dataclass_fields__})
        model = RadarFeatureNet(geo)
        load_state_strict(model, sd, path)
        return cls(model, geo)

    def features(
        self,
        power: npt.NDArray[np.float32] | MagnitudePower,
        bins: npt.NDArray[np.int64],
        range_m: npt.NDArray[np.float64],
        azimuth_sin: npt.NDArray[np.float64],
        pooled: torch.Tensor | None = None,
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """``(embedding [N, E], class probabilities [N, C])`` of boxes ``bins [N, >=4]`` on one cube ``[K, A, D]``.

        ``pooled``: the cube's :func:`doppler_pooled` power (group ``D // crop_size``) when already computed.
        """
        return self.features_many([(power, bins, range_m, azimuth_sin, pooled)])[0]

    def features_many(
        self, cubes: Sequence[tuple[Any, npt.NDArray[np.int64], npt.NDArray[Any], npt.NDArray[Any], Any]]
    ) -> list[tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]]:
        """:meth:`features` of several cubes' boxes, ``(power, bins, range_m, azimuth_sin, pooled)`` each, with
        the network run once on all their crops (each box's result is the same as alone:
        :mod:`radlog.models.inference`)."""
        counts = [int(np.shape(c[1])[0]) for c in cubes]
        empty = (np.zeros((0, self.geo.embedding_dim), np.float32), np.zeros((0, len(CLASSES)), np.float32))
        if sum(counts) == 0:
            return [empty for _ in cubes]
        with torch.inference_mode():
            made = [
                crop_box(power, bins, range_m, azimuth_sin, self.geo, pooled=pooled)
                for (power, bins, range_m, azimuth_sin, pooled), n in zip(cubes, counts, strict=True)
                if n
            ]
            emb_t, logits = self.model(torch.cat([c for c, _ in made]), torch.cat([s for _, s in made]))
            emb = emb_t.numpy().astype(np.float32)
            prob = torch.softmax(logits, dim=1).numpy().astype(np.float32)
        cuts = np.cumsum(counts)[:-1]
        return list(zip(np.split(emb, cuts), np.split(prob, cuts), strict=True))


def default_features_path() -> Any:
    """The shipped weights file."""
    from radlog.models.radar_weights import WEIGHTS_DIR

    return WEIGHTS_DIR / "radar_features.pt"


__all__ = [
    "ARCH",
    "EMBEDDING_NAME",
    "FeatureGeometry",
    "RadarFeatureExtractor",
    "RadarFeatureNet",
    "crop_box",
    "default_features_path",
    "doppler_pooled",
]
