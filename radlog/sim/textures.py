"""Procedural textures for the simulated camera: periodic noise tiles and their sampling.

Pure numpy/OpenCV helpers, no I/O. A noise tile is a periodic float32 image with zero mean and unit
standard deviation whose features are about `feature_texels` texels wide; sampling it at world
coordinates divided by a texel size gives a stationary texture of any extent without seams.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray


def periodic_noise_tile(rng: np.random.Generator, size: int = 256, feature_texels: float = 3.0) -> NDArray[np.float32]:
    """A periodic smooth noise tile, float32 [size, size], mean 0, std 1.

    White noise blurred with a Gaussian of sigma `feature_texels` under wrap-around borders, so the
    tile repeats without seams when sampled with `sample_tile`.
    """
    white = rng.standard_normal((size, size)).astype(np.float32)
    pad = int(np.ceil(4.0 * feature_texels)) + 1
    padded = np.pad(white, pad, mode="wrap")
    blurred = cv2.GaussianBlur(padded, (0, 0), sigmaX=feature_texels, borderType=cv2.BORDER_REFLECT)
    tile = blurred[pad : pad + size, pad : pad + size]
    tile = tile - float(tile.mean())
    std = float(tile.std())
    return (tile / std if std > 0 else tile).astype(np.float32)


def sample_tile(
    tile: NDArray[np.float32], u_texels: NDArray[np.float32], v_texels: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Bilinear samples of a periodic tile at texel coordinates (u along columns, v along rows).

    `u_texels`, `v_texels`: float32 arrays of one shape [H, W]; any real values (the tile wraps).
    Returns float32 [H, W].
    """
    size_v, size_u = tile.shape
    u = np.mod(u_texels, size_u).astype(np.float32)
    v = np.mod(v_texels, size_v).astype(np.float32)
    out = np.asarray(cv2.remap(tile, u, v, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP), np.float32)
    return out


def box_coverage(
    dist_m: NDArray[np.float32], half_width_m: float, footprint_m: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Fraction [0, 1] of a pixel covered by a stripe, box-filtered over the pixel's footprint.

    `dist_m`: distance of the pixel's ground point from the stripe's centre line; `half_width_m`:
    half the stripe width; `footprint_m`: the pixel's footprint on the ground (same shape as
    `dist_m`). Exact for a box pixel filter, so thin far lines fade instead of aliasing.
    """
    lo = np.maximum(dist_m - 0.5 * footprint_m, -half_width_m)
    hi = np.minimum(dist_m + 0.5 * footprint_m, half_width_m)
    out: NDArray[np.float32] = np.clip((hi - lo) / footprint_m, 0.0, 1.0).astype(np.float32)
    return out


def interval_coverage(
    coord_m: NDArray[np.float32], lo_m: float, hi_m: float, footprint_m: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Fraction [0, 1] of a pixel footprint centred at `coord_m` that lies inside [lo_m, hi_m]."""
    lo = np.maximum(coord_m - 0.5 * footprint_m, lo_m)
    hi = np.minimum(coord_m + 0.5 * footprint_m, hi_m)
    out: NDArray[np.float32] = np.clip((hi - lo) / footprint_m, 0.0, 1.0).astype(np.float32)
    return out


def smoothstep(edge0: float, edge1: float, x: NDArray[np.float32]) -> NDArray[np.float32]:
    """Hermite step from 0 at `edge0` to 1 at `edge1`, elementwise."""
    t = np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0)
    out: NDArray[np.float32] = (t * t * (3.0 - 2.0 * t)).astype(np.float32)
    return out


def periodic_noise_1d(rng: np.random.Generator, size: int = 4096, feature_texels: float = 8.0) -> NDArray[np.float32]:
    """A periodic smooth 1-D noise profile, float32 [size], mean 0, std 1 (circular Gaussian blur)."""
    white = rng.standard_normal(size)
    freq = np.fft.rfftfreq(size)
    spectrum = np.fft.rfft(white) * np.exp(-2.0 * (np.pi * freq * feature_texels) ** 2)
    prof = np.fft.irfft(spectrum, n=size)
    prof -= prof.mean()
    std = float(prof.std())
    return (prof / std if std > 0 else prof).astype(np.float32)
