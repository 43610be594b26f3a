"""Classical radar detection on RAD cubes: CA-CFAR / OS-CFAR, peak grouping, angle and velocity estimation.

Pure numpy; nothing here knows MCAP.  The input is one frame's cube ``[range K, azimuth A, Doppler D]`` as
made by :class:`radlog.radar.dsp.RadProcessor` (any of its encodings), its axes, and optionally its
elevation field (``[K, A]`` or ``[K, A, D]``, rad).

The chain (:func:`detect_cube`):

1. **Power** ``|cube|^2`` (linear), whatever the encoding (:func:`cube_power`).
2. **Detection map**: ``range_doppler`` (power summed over azimuth, a non-coherent integration; the default,
   as in TI's SDK), ``range_azimuth`` (summed over Doppler) or ``cube`` (the 3-D cube itself).
3. **CFAR**: the local noise level of every cell from its training cells (outside a guard band):

   * ``ca`` (cell averaging): mean power of the box annulus ``(guard + train)`` minus ``guard`` on every axis;
   * ``os`` (ordered statistic): the ``os_rank`` quantile of the training cells on a cross through the cell
     (the ``train`` cells beyond the guard on each side along each axis) — robust next to other targets.

   The Doppler axis is circular (wraps); range and azimuth edges are mirrored.  A cell is detected when
   its power exceeds the noise level by ``threshold_db`` and it is a local maximum of the map (3 x ... x 3).
4. **Angle and velocity**: from a range-Doppler peak, the azimuth peaks of the cube row ``[k, :, d]``
   within ``azimuth_peak_db`` of the strongest one (up to ``max_azimuth_peaks``); from a range-azimuth peak,
   the strongest Doppler bin.
5. **Grouping**: detections closer than ``group_bins`` on every axis are one object (the strongest
   survives: non-maximum suppression); at most ``max_detections`` objects, strongest first.
6. **Refinement**: 3-point parabolic interpolation of log power around the peak along range, azimuth
   (direction cosine ``u_x``) and Doppler gives sub-bin range, ``u_x`` and velocity.  Elevation comes
   from the cube's elevation field at the peak cell (``u_z = sin(elevation)``); the point is
   ``X = r (u_x, sqrt(1 - u_x^2 - u_z^2), u_z)`` in the radar frame (DESIGN.md frames).

Each object carries an embedding ``cfar-stats-v1`` (:data:`CFAR_EMBEDDING_FIELDS`): SNR, peak power,
bin extents at ``extent_db`` below the peak and the power-weighted Doppler and azimuth spreads.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

CFAR_METHODS: tuple[str, ...] = ("ca", "os")
CFAR_MAPS: tuple[str, ...] = ("range_doppler", "range_azimuth", "cube")

#: Name of the embedding that :func:`detect_cube` attaches (RadarDetections.embedding_name).
CFAR_EMBEDDING_NAME = "cfar-stats-v1"
#: Meaning of each embedding element of :data:`CFAR_EMBEDDING_NAME`.
CFAR_EMBEDDING_FIELDS: tuple[str, ...] = (
    "snr_db / 10",
    "peak_power_db / 10 (10 log10 of the peak cell's |cube|^2)",
    "range extent (bins at extent_db below the peak)",
    "azimuth extent (bins)",
    "Doppler extent (bins)",
    "power-weighted Doppler spread of the peak's range/azimuth cell (m/s)",
    "power-weighted azimuth spread of the peak's range/Doppler cell (direction cosine u_x)",
)

_TINY = 1e-30


@dataclass(frozen=True)
class CfarParams:
    """Options of the CFAR detector (``radlog detect --radar-detector cfar``)."""

    method: str = "ca"
    """CFAR noise estimate: ca (cell averaging over a box annulus) or os (ordered statistic on a cross)."""
    detection_map: str = "range_doppler"
    """Where CFAR runs: range_doppler (power summed over azimuth), range_azimuth (summed over Doppler), cube."""
    guard_range: int = 2
    """Guard cells on each side along range (excluded from the noise estimate)."""
    guard_azimuth: int = 8
    """Guard cells on each side along azimuth (range_azimuth and cube maps); at least the main-lobe half width,
    azimuth bins / horizontal virtual elements (8 for 64 bins and the AWR1843's 8), or a target masks itself."""
    guard_doppler: int = 2
    """Guard cells on each side along Doppler."""
    train_range: int = 8
    """Training cells beyond the guard on each side along range."""
    train_azimuth: int = 8
    """Training cells beyond the guard on each side along azimuth (range_azimuth and cube maps)."""
    train_doppler: int = 4
    """Training cells beyond the guard on each side along Doppler."""
    threshold_db: float = 13.0
    """A cell is detected when its power exceeds the noise estimate by this much (dB)."""
    os_rank: float = 0.75
    """OS-CFAR: quantile (0..1) of the sorted training cells taken as the noise level."""
    min_range_m: float = 0.5
    """Ignore detections nearer than this (DC and antenna leakage)."""
    max_range_m: float = 0.0
    """Ignore detections farther than this; 0 = no limit."""
    azimuth_peak_db: float = 9.0
    """From a range-Doppler peak: keep azimuth peaks within this of the row's strongest (dB)."""
    max_azimuth_peaks: int = 2
    """From a range-Doppler peak: at most this many azimuth peaks."""
    group_range_bins: int = 2
    """Detections within this many range bins (and the azimuth/Doppler limits) are one object."""
    group_azimuth_bins: int = 3
    """Azimuth bins within which detections are grouped."""
    group_doppler_bins: int = 2
    """Doppler bins within which detections are grouped (circular)."""
    max_detections: int = 64
    """At most this many objects per frame (strongest first)."""
    extent_db: float = 6.0
    """Bin boxes and extents span the contiguous cells within this of the peak power (dB)."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        if self.method not in CFAR_METHODS:
            raise ConfigError(f"unknown CFAR method '{self.method}' (choose from {', '.join(CFAR_METHODS)})")
        if self.detection_map not in CFAR_MAPS:
            raise ConfigError(f"unknown CFAR map '{self.detection_map}' (choose from {', '.join(CFAR_MAPS)})")
        for name in (
            "guard_range",
            "guard_azimuth",
            "guard_doppler",
            "train_range",
            "train_azimuth",
            "train_doppler",
            "group_range_bins",
            "group_azimuth_bins",
            "group_doppler_bins",
        ):
            if getattr(self, name) < 0:
                raise ConfigError(f"CFAR {name.replace('_', ' ')} must be >= 0, got {getattr(self, name)}")
        if self.train_range + self.train_azimuth + self.train_doppler == 0:
            raise ConfigError("CFAR needs training cells on at least one axis")
        if not 0.0 < self.os_rank < 1.0:
            raise ConfigError(f"CFAR OS rank must be in (0, 1), got {self.os_rank}")
        if self.max_azimuth_peaks < 1 or self.max_detections < 1:
            raise ConfigError("CFAR max azimuth peaks and max detections must be >= 1")
        if self.min_range_m < 0 or self.max_range_m < 0:
            raise ConfigError("CFAR range limits must be >= 0")


class RadarObjects(NamedTuple):
    """``N`` detected radar objects of one frame (radar frame: x right, y forward, z up)."""

    xyz_m: FloatArray
    """``[N, 3]`` position (m)."""
    range_m: FloatArray
    """``[N]`` range |X| (m)."""
    azimuth_rad: FloatArray
    """``[N]`` atan2(x, y) (rad, positive right)."""
    elevation_rad: FloatArray
    """``[N]`` atan2(z, hypot(x, y)) (rad, positive up); 0 where ``has_elevation`` is False."""
    radial_velocity_mps: FloatArray
    """``[N]`` radial velocity (m/s, positive receding)."""
    score: FloatArray
    """``[N]`` detector confidence (CFAR: SNR in dB)."""
    has_elevation: npt.NDArray[np.bool_]
    """``[N]`` the elevation was measured."""
    bins: npt.NDArray[np.int64]
    """``[N, 6]`` (range min, max, azimuth min, max, Doppler min, max) bin box, inclusive; -1 where none."""
    num_cells: npt.NDArray[np.int64]
    """``[N]`` cells (or points) grouped into the object."""
    embedding: npt.NDArray[np.float32]
    """``[N, E]`` feature vector per object."""
    class_name: tuple[str, ...]
    """``N`` class names ("unknown" where the detector does not classify)."""

    @property
    def count(self) -> int:  # type: ignore[override]
        """``N``, the number of objects."""
        return int(self.range_m.shape[0])


def objects_from_points(
    xyz_m: npt.ArrayLike,
    radial_velocity_mps: npt.ArrayLike,
    score: npt.ArrayLike,
    embedding: npt.ArrayLike,
    *,
    has_elevation: bool | npt.ArrayLike = True,
    num_cells: npt.ArrayLike | None = None,
    bins: npt.ArrayLike | None = None,
    class_name: tuple[str, ...] | None = None,
) -> RadarObjects:
    """Build :class:`RadarObjects` from positions ``[N, 3]`` (m, radar frame), deriving range and angles."""
    p = np.asarray(xyz_m, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    horiz = np.hypot(p[:, 0], p[:, 1])
    has_el = np.broadcast_to(np.asarray(has_elevation, dtype=bool), (n,)).copy()
    emb = np.asarray(embedding, dtype=np.float32)
    emb = emb.reshape(n, emb.shape[-1] if emb.ndim == 2 else -1)
    return RadarObjects(
        xyz_m=p,
        range_m=np.linalg.norm(p, axis=1),
        azimuth_rad=np.arctan2(p[:, 0], p[:, 1]),
        elevation_rad=np.where(has_el, np.arctan2(p[:, 2], horiz), 0.0),
        radial_velocity_mps=np.asarray(radial_velocity_mps, dtype=np.float64).reshape(n),
        score=np.asarray(score, dtype=np.float64).reshape(n),
        has_elevation=has_el,
        bins=np.full((n, 6), -1, dtype=np.int64) if bins is None else np.asarray(bins, dtype=np.int64).reshape(n, 6),
        num_cells=np.ones(n, dtype=np.int64) if num_cells is None else np.asarray(num_cells, dtype=np.int64),
        embedding=emb,
        class_name=class_name if class_name is not None else ("unknown",) * n,
    )


def empty_objects(embedding_size: int) -> RadarObjects:
    """No objects (``N = 0``) with an embedding width of ``embedding_size``."""
    return objects_from_points(np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, embedding_size)))


# ----------------------------------------------------------------------------------------------- power


def _square_half(a: npt.NDArray[np.float16]) -> npt.NDArray[np.float32]:
    """``a^2`` as float32.

    Where torch is already loaded (e.g. the RAD chain runs in the same process) its vectorised half -> float
    conversion is used (~3x numpy's); it is not imported for this alone (its import costs seconds).
    """
    torch = sys.modules.get("torch")
    if torch is None:
        out: npt.NDArray[np.float32] = np.square(a, dtype=np.float32)
        return out
    src = a if a.flags.writeable and a.flags.c_contiguous else np.array(a, order="C")
    fast: npt.NDArray[np.float32] = torch.from_numpy(src).float().square_().numpy()
    return fast


def cube_power(cube: npt.ArrayLike, encoding: str) -> npt.NDArray[np.float32]:
    """Linear power ``|value|^2`` of a cube (float32, same shape).

    Args:
        cube: the values; ``encoding`` says what they are: ``magnitude_float16`` (linear magnitude),
            ``db_float16`` (20 log10 magnitude) or ``complex64`` (complex beams).

    Raises:
        ConfigError: unknown encoding.
    """
    a = np.asarray(cube)
    if encoding == "complex64":
        c = a.astype(np.complex64, copy=False)
        return (c.real * c.real + c.imag * c.imag).astype(np.float32)
    if encoding == "magnitude_float16":
        if a.dtype == np.float16:
            return _square_half(a)
        sq: npt.NDArray[np.float32] = np.square(a, dtype=np.float32)
        return sq
    if encoding == "db_float16":
        lin: npt.NDArray[np.float32] = np.power(np.float32(10.0), a.astype(np.float32) / np.float32(10.0))
        return lin
    raise ConfigError(f"unknown cube encoding '{encoding}'")


class MagnitudePower:
    """The linear power of a ``magnitude_float16`` cube ``[K, A, D]``, squared where it is read.

    ``power[key]`` is ``cube_power(magnitude)[key]`` (the same float32 values), computed for that part only:
    the learned detector reads the power of a few boxes and a Doppler-pooled copy
    (:func:`radlog.models.radar_features.doppler_pooled_magnitude`), so squaring all of a 1-M-cell cube for
    them would be most of the work.  ``np.asarray(power)`` (or :meth:`full`) gives the whole cube, once.
    """

    def __init__(self, magnitude: npt.NDArray[np.float16]) -> None:
        m = np.asarray(magnitude)
        if m.dtype != np.float16 or m.ndim != 3:
            raise ValueError(f"a float16 magnitude cube [K, A, D] is needed, got {m.dtype} {list(m.shape)}")
        self.magnitude = m
        self._full: npt.NDArray[np.float32] | None = None

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(K, A, D)``."""
        k, a, d = self.magnitude.shape
        return (int(k), int(a), int(d))

    def __getitem__(self, key: Any) -> npt.NDArray[np.float32]:
        out: npt.NDArray[np.float32]
        if self._full is not None:
            out = self._full[key]
        else:
            out = np.asarray(np.square(self.magnitude[key], dtype=np.float32), dtype=np.float32)
        return out

    def full(self) -> npt.NDArray[np.float32]:
        """The whole power cube (float32; computed on the first call)."""
        if self._full is None:
            self._full = _square_half(self.magnitude)
        return self._full

    def __array__(self, dtype: Any = None, copy: Any = None) -> npt.NDArray[Any]:
        full = self.full()
        return full if dtype is None else full.astype(dtype, copy=False)


def as_power_array(power: npt.ArrayLike | MagnitudePower) -> npt.NDArray[np.float32]:
    """A power cube as a float32 array (a :class:`MagnitudePower` squared in full)."""
    if isinstance(power, MagnitudePower):
        return power.full()
    out: npt.NDArray[np.float32] = np.asarray(power, dtype=np.float32)
    return out


# ----------------------------------------------------------------------------------------------- CFAR


def _pad(x: npt.NDArray[np.float64], widths: tuple[int, ...], wrap: tuple[bool, ...]) -> npt.NDArray[np.float64]:
    """Pad each axis by ``widths[i]`` on both sides: circular where ``wrap[i]``, else mirrored (symmetric)."""
    out = x
    for axis, (w, circ) in enumerate(zip(widths, wrap, strict=True)):
        if w == 0:
            continue
        pw = [(0, 0)] * out.ndim
        pw[axis] = (w, w)
        n = out.shape[axis]
        if circ or w > n:
            out = np.pad(out, pw, mode="wrap")
        else:
            out = np.pad(out, pw, mode="symmetric")
    return out


def _box_sum(x: npt.NDArray[np.float64], half: tuple[int, ...]) -> npt.NDArray[np.float64]:
    """Sums over windows of half-width ``half`` (per axis); the output is ``2 * half`` shorter on each axis."""
    out = x
    for axis, h in enumerate(half):
        c = np.cumsum(out, axis=axis)
        zero_shape = list(c.shape)
        zero_shape[axis] = 1
        c = np.concatenate([np.zeros(zero_shape), c], axis=axis)
        w = 2 * h + 1
        n = c.shape[axis]
        hi = np.take(c, np.arange(w, n), axis=axis)
        lo = np.take(c, np.arange(0, n - w), axis=axis)
        out = hi - lo
    return out


def ca_cfar_noise(
    power: npt.ArrayLike, guard: tuple[int, ...], train: tuple[int, ...], wrap: tuple[bool, ...]
) -> FloatArray:
    """Cell-averaging noise level of every cell of an n-D power map (same shape, linear power).

    The training region of a cell is the box of half-width ``guard + train`` minus the box of half-width
    ``guard`` (per axis), centred on it; axes with ``wrap`` are circular, others mirrored at the edges.
    """
    p = np.asarray(power, dtype=np.float64)
    outer = tuple(g + t for g, t in zip(guard, train, strict=True))
    padded = _pad(p, outer, wrap)
    s_outer = _box_sum(padded, outer)
    inner_view = padded[tuple(slice(t, padded.shape[i] - t) for i, t in enumerate(train))]
    s_inner = _box_sum(inner_view, guard)
    n_outer = float(np.prod([2 * h + 1 for h in outer]))
    n_inner = float(np.prod([2 * g + 1 for g in guard]))
    return np.maximum(s_outer - s_inner, 0.0) / (n_outer - n_inner)


def os_cfar_noise(
    power: npt.ArrayLike,
    guard: tuple[int, ...],
    train: tuple[int, ...],
    wrap: tuple[bool, ...],
    rank: float,
) -> FloatArray:
    """Ordered-statistic noise level of every cell of an n-D power map (same shape, linear power).

    The training cells of a cell lie on a cross through it: along each axis ``i``, the ``train[i]`` cells
    beyond ``guard[i]`` on either side.  The noise level is their ``rank`` quantile (0..1).
    """
    p = np.asarray(power, dtype=np.float64)
    outer = tuple(g + t for g, t in zip(guard, train, strict=True))
    padded = _pad(p, outer, wrap)
    centre = tuple(slice(o, o + n) for o, n in zip(outer, p.shape, strict=True))
    samples = []
    for axis in range(p.ndim):
        for off in range(guard[axis] + 1, outer[axis] + 1):
            for sign in (-1, 1):
                sl = list(centre)
                o = outer[axis] + sign * off
                sl[axis] = slice(o, o + p.shape[axis])
                samples.append(padded[tuple(sl)])
    stack = np.stack(samples)
    k = min(len(samples) - 1, max(0, round(rank * (len(samples) - 1))))
    noise: FloatArray = np.partition(stack, k, axis=0)[k]
    return noise


def local_maxima(values: npt.ArrayLike, wrap: tuple[bool, ...]) -> npt.NDArray[np.bool_]:
    """``True`` where a cell is >= all its 3^n - 1 neighbours (circular on ``wrap`` axes, edges mirrored)."""
    v = np.asarray(values, dtype=np.float64)
    padded = _pad(v, (1,) * v.ndim, wrap)
    best = np.full(v.shape, -np.inf)
    for offset in np.ndindex(*((3,) * v.ndim)):
        if all(o == 1 for o in offset):
            continue
        sl = tuple(slice(o, o + n) for o, n in zip(offset, v.shape, strict=True))
        np.maximum(best, padded[sl], out=best)
    return v >= best


# ----------------------------------------------------------------------------------------------- detection


def _parabolic(lm1: float, l0: float, lp1: float) -> float:
    """Offset (-0.5..0.5 bins) of the vertex of the parabola through three log-power samples."""
    den = lm1 - 2.0 * l0 + lp1
    if not np.isfinite(den) or den >= 0.0:
        return 0.0
    return float(np.clip(0.5 * (lm1 - lp1) / den, -0.5, 0.5))


def _extent(line: FloatArray, i: int, floor: float, circular: bool) -> tuple[int, int]:
    """Contiguous bins around ``i`` of a 1-D power ``line`` that stay >= ``floor`` (inclusive bounds)."""
    n = line.shape[0]
    lo = hi = i
    steps = 0
    while steps < n - 1:
        j = lo - 1
        if j < 0:
            if not circular:
                break
            j += n
        if line[j] < floor:
            break
        lo -= 1
        steps += 1
    while steps < n - 1:
        j = hi + 1
        if j >= n:
            if not circular:
                break
            j -= n
        if line[j] < floor:
            break
        hi += 1
        steps += 1
    return lo, hi


def _weighted_spread(weights: FloatArray, values: FloatArray) -> float:
    w = np.maximum(weights, 0.0)
    total = float(w.sum())
    if total <= 0:
        return 0.0
    mean = float((w * values).sum() / total)
    return float(np.sqrt(max(0.0, float((w * (values - mean) ** 2).sum() / total))))


def detect_cube(
    power: npt.ArrayLike,
    range_m: npt.ArrayLike,
    azimuth_sin: npt.ArrayLike,
    velocity_mps: npt.ArrayLike,
    params: CfarParams | None = None,
    *,
    elevation_rad: npt.ArrayLike | None = None,
) -> RadarObjects:
    """Detect the objects of one RAD cube (see the module doc for the chain).

    Args:
        power: ``[K, A, D]`` linear power (:func:`cube_power`).
        range_m: ``[K]`` range of each range bin (m).
        azimuth_sin: ``[A]`` direction cosine u_x of each azimuth bin (ascending).
        velocity_mps: ``[D]`` radial velocity of each Doppler bin (m/s, positive receding; any bin order).
        params: detector options (defaults: :class:`CfarParams`).
        elevation_rad: ``[K, A]`` or ``[K, A, D]`` elevation per cell (rad; NaN = none), or None.

    Returns:
        :class:`RadarObjects`, strongest first, with the ``cfar-stats-v1`` embedding; score = SNR (dB).

    Raises:
        ConfigError: bad options, or axes that do not match the cube.
    """
    p = params if params is not None else CfarParams()
    p.validate()
    pw = np.asarray(power)
    if pw.dtype not in (np.float32, np.float64):
        pw = pw.astype(np.float32)
    r_ax = np.asarray(range_m, dtype=np.float64)
    u_ax = np.asarray(azimuth_sin, dtype=np.float64)
    v_ax = np.asarray(velocity_mps, dtype=np.float64)
    if pw.ndim != 3 or pw.shape != (r_ax.size, u_ax.size, v_ax.size):
        raise ConfigError(
            f"cube shape {list(pw.shape)} does not match its axes ({r_ax.size}, {u_ax.size}, {v_ax.size})"
        )
    elev = None if elevation_rad is None else np.asarray(elevation_rad, dtype=np.float64)
    if elev is not None and elev.shape not in (pw.shape[:2], pw.shape):
        raise ConfigError(f"elevation shape {list(elev.shape)} does not match the cube {list(pw.shape)}")
    n_k, n_a, n_d = pw.shape
    n_emb = len(CFAR_EMBEDDING_FIELDS)
    if pw.size == 0:
        return empty_objects(n_emb)

    # --- CFAR on the chosen map
    guard3 = (p.guard_range, p.guard_azimuth, p.guard_doppler)
    train3 = (p.train_range, p.train_azimuth, p.train_doppler)
    wrap3 = (False, False, True)
    if p.detection_map == "range_doppler":
        axes: tuple[int, ...] = (0, 2)
        dmap = np.einsum("kad->kd", pw).astype(np.float64)
    elif p.detection_map == "range_azimuth":
        axes = (0, 1)
        dmap = pw.sum(axis=2, dtype=np.float64)
    else:
        axes = (0, 1, 2)
        dmap = pw.astype(np.float64)
    guard = tuple(guard3[a] for a in axes)
    train = tuple(train3[a] for a in axes)
    wrap = tuple(wrap3[a] for a in axes)
    if p.method == "ca":
        noise = ca_cfar_noise(dmap, guard, train, wrap)
    else:
        noise = os_cfar_noise(dmap, guard, train, wrap, p.os_rank)
    factor = 10.0 ** (p.threshold_db / 10.0)
    hit = (dmap > factor * np.maximum(noise, _TINY)) & local_maxima(dmap, wrap)
    range_ok = r_ax >= p.min_range_m
    if p.max_range_m > 0:
        range_ok &= r_ax <= p.max_range_m
    hit &= range_ok.reshape((-1,) + (1,) * (dmap.ndim - 1))
    cells = np.argwhere(hit)

    # --- complete each map peak to a cube cell (k, a, d); reject azimuth sidelobes
    cand: list[tuple[int, int, int, float]] = []  # k, a, d, snr (linear)
    peak_floor = 10.0 ** (-p.azimuth_peak_db / 10.0)

    def main_lobe(k: int, a: int, d: int) -> bool:
        return bool(pw[k, a, d] >= peak_floor * pw[k, :, d].max())

    for cell in cells:
        snr = float(dmap[tuple(cell)] / max(float(noise[tuple(cell)]), _TINY))
        if p.detection_map == "range_doppler":
            k, d = int(cell[0]), int(cell[1])
            row = pw[k, :, d]
            maxima = np.flatnonzero(local_maxima(row, (False,)) & (row >= peak_floor * row.max()))
            order = maxima[np.argsort(-row[maxima], kind="stable")][: p.max_azimuth_peaks]
            for a in order:
                cand.append((k, int(a), d, snr * float(row[a] / max(float(row.max()), _TINY))))
        elif p.detection_map == "range_azimuth":
            k, a = int(cell[0]), int(cell[1])
            d = int(np.argmax(pw[k, a, :]))
            if main_lobe(k, a, d):
                cand.append((k, a, d, snr))
        elif main_lobe(int(cell[0]), int(cell[1]), int(cell[2])):
            cand.append((int(cell[0]), int(cell[1]), int(cell[2]), snr))

    # --- grouping (non-maximum suppression, strongest first)
    cand.sort(key=lambda c: -pw[c[0], c[1], c[2]])
    kept: list[tuple[int, int, int, float, int]] = []  # + number of grouped cells
    for k, a, d, snr in cand:
        for j, (k2, a2, d2, s2, n2) in enumerate(kept):
            dd = abs(d - d2)
            dd = min(dd, n_d - dd)
            if abs(k - k2) <= p.group_range_bins and abs(a - a2) <= p.group_azimuth_bins and dd <= p.group_doppler_bins:
                kept[j] = (k2, a2, d2, s2, n2 + 1)
                break
        else:
            kept.append((k, a, d, snr, 1))
    kept = kept[: p.max_detections]
    if not kept:
        return empty_objects(n_emb)

    # --- refinement and attributes
    dr = float(r_ax[1] - r_ax[0]) if n_k > 1 else 0.0
    du = float(u_ax[1] - u_ax[0]) if n_a > 1 else 0.0
    dv = float(v_ax[1] - v_ax[0]) if n_d > 1 else 0.0

    def logp(k: int, a: int, d: int) -> float:
        return float(np.log(max(float(pw[k, a, d]), _TINY)))

    extent_floor = 10.0 ** (-p.extent_db / 10.0)
    xyz = np.zeros((len(kept), 3))
    vel = np.zeros(len(kept))
    score = np.zeros(len(kept))
    has_el = np.zeros(len(kept), dtype=bool)
    bins = np.zeros((len(kept), 6), dtype=np.int64)
    ncells = np.zeros(len(kept), dtype=np.int64)
    emb = np.zeros((len(kept), n_emb), dtype=np.float32)
    for i, (k, a, d, snr, n_group) in enumerate(kept):
        l0 = logp(k, a, d)
        ok_r = 0 < k < n_k - 1
        off_r = _parabolic(logp(k - 1, a, d), l0, logp(k + 1, a, d)) if ok_r else 0.0
        ok_a = 0 < a < n_a - 1
        off_a = _parabolic(logp(k, a - 1, d), l0, logp(k, a + 1, d)) if ok_a else 0.0
        off_d = _parabolic(logp(k, a, (d - 1) % n_d), l0, logp(k, a, (d + 1) % n_d)) if n_d > 2 else 0.0
        r = float(r_ax[k]) + off_r * dr
        u_x = float(np.clip(u_ax[a] + off_a * du, -1.0, 1.0))
        vel[i] = float(v_ax[d]) + off_d * dv
        u_z = 0.0
        if elev is not None:
            e = float(elev[k, a] if elev.ndim == 2 else elev[k, a, d])
            if np.isfinite(e):
                u_z = float(np.sin(e))
                has_el[i] = True
        u_y = float(np.sqrt(max(0.0, 1.0 - u_x * u_x - u_z * u_z)))
        xyz[i] = (r * u_x, r * u_y, r * u_z)
        score[i] = 10.0 * np.log10(max(snr, _TINY))
        peak = pw[k, a, d]
        floor = extent_floor * peak
        r_lo, r_hi = _extent(pw[:, a, d], k, floor, False)
        a_lo, a_hi = _extent(pw[k, :, d], a, floor, False)
        d_lo, d_hi = _extent(pw[k, a, :], d, floor, True)
        bins[i] = (r_lo, r_hi, a_lo, a_hi, d_lo % n_d, d_hi % n_d)
        ncells[i] = n_group
        emb[i] = (
            score[i] / 10.0,
            10.0 * np.log10(max(float(peak), _TINY)) / 10.0,
            r_hi - r_lo + 1,
            a_hi - a_lo + 1,
            d_hi - d_lo + 1,
            _weighted_spread(pw[k, a, :].astype(np.float64), v_ax),
            _weighted_spread(pw[k, :, d].astype(np.float64), u_ax),
        )
    return objects_from_points(xyz, vel, score, emb, has_elevation=has_el, num_cells=ncells, bins=bins)


__all__ = [
    "CFAR_EMBEDDING_FIELDS",
    "CFAR_EMBEDDING_NAME",
    "CFAR_MAPS",
    "CFAR_METHODS",
    "CfarParams",
    "MagnitudePower",
    "RadarObjects",
    "as_power_array",
    "ca_cfar_noise",
    "cube_power",
    "detect_cube",
    "empty_objects",
    "local_maxima",
    "objects_from_points",
    "os_cfar_noise",
]
