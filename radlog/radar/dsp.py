"""The RAD chain: complex ADC frames -> Range-Azimuth-Doppler cubes with elevation, for any TDM-MIMO geometry.

Pure array code (numpy in and out, torch inside for multithreaded FFTs and GEMMs); nothing here knows MCAP.

Signal model (DESIGN.md): an IF sample of the chirp from TX ``p_tx`` received at ``p_rx`` is
``A exp(j 2 pi (S tau t + f0 tau))`` with ``tau = (|X - p_tx| + |X - p_rx|) / c``, ``t`` the time since
the ADC start.  From it, for a far scatterer with unit direction ``u = X / |X|`` and range ``R``:

* fast time: the beat frequency ``S tau = 2 S R / c`` is positive (complex1x), so range bin ``k`` of an
  ``Nr``-point FFT is at ``R = k fs c / (2 S Nr)``.  (A negative slope mirrors the spectrum; handled.)
* slow time: ``tau`` grows by ``2 v T`` / c over a time ``T`` for a receding target (``v > 0``), so the
  phase ``2 pi f0 tau`` *increases* from loop to loop: a positive Doppler frequency
  ``f_d = 2 v / lambda`` in the forward FFT over loops.  Velocity bin ``m`` (signed, after the shift) is
  ``v = m lambda / (2 Nd T_loop)``.
* TDM-MIMO: TX slot ``k`` of a loop starts ``dt_k`` after slot 0 (``cfg.chirp_start_offsets_s()[0, k]``),
  so a mover adds ``2 pi f_d dt_k`` to that slot's phase; the chain multiplies Doppler bin ``m`` of slot
  ``k`` by ``exp(-j 2 pi f_d(m) dt_k)`` with ``f_d(m) = m / (Nd T_loop)`` before the angle step.
* space: ``tau ~ (2 R - u . (p_tx + p_rx)) / c``, so virtual element ``d`` (λ/2 units,
  ``cfg.virtual_positions()``) carries ``exp(-j pi kappa u . d)`` with ``kappa = 2 spacing_m / lambda``
  (``lambda`` at the centre frequency).  The azimuth beam at direction cosine ``u_x`` is
  ``sum_d w_d exp(+j pi kappa u_x d_x) s_d`` over the horizontal (reference) row.  The azimuth bins are
  uniform in ``u_x`` (``sin(azimuth)`` for a target at zero elevation), evaluated exactly as a DFT by a
  GEMM: for ~8 elements into 64 bins this is cheaper than a zero-padded FFT and exact for any geometry,
  including non-integer positions and a carrier that differs from the antenna design frequency.
* elevation: an element at ``(x, z0 + dz)`` carries, relative to the reference-row element at the same
  ``x``, the factor ``exp(-j pi kappa u_z dz)``, so ``u_z = sin(elevation) = -arg(b_e conj(b_h)) / (pi
  kappa dz)`` where ``b_e``, ``b_h`` are the azimuth beams of the elevated elements and of their
  reference-row partners at the same azimuth bin (exact for one target per cell).

Axes (DESIGN.md frames): azimuth positive to the right (+x); the azimuth axis stores ``u_x = x / |X|``
(``azimuth_sin``) and ``arcsin(u_x)`` (``azimuth_rad``, exact at zero elevation; in general
``azimuth = atan2(u_x, sqrt(1 - u_x^2 - u_z^2))``); elevation ``arcsin(u_z)`` is positive up; velocity is
positive when the range grows.

Magnitudes are normalised so that a noiseless on-grid point target of ADC amplitude ``A`` (in ADC counts)
gives a peak of ``A`` whatever the windows and sizes (float16 holds it for int16 data).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import ConfigError
from radlog.radar.config import SPEED_OF_LIGHT_MPS, RadarConfig

WindowName = Literal["hann", "hamming", "blackman", "none"]
Encoding = Literal["magnitude_float16", "db_float16", "complex64"]
ElevationMode = Literal["range_azimuth", "cell", "none"]

WINDOW_NAMES: tuple[str, ...] = ("hann", "hamming", "blackman", "none")
ENCODINGS: tuple[str, ...] = ("magnitude_float16", "db_float16", "complex64")
ELEVATION_MODES: tuple[str, ...] = ("range_azimuth", "cell", "none")

#: Power floor before taking dB (a cell of exactly zero becomes -200 dB, not -inf).
_POWER_FLOOR = 1e-20
#: Positions closer than this (λ/2 units) count as equal (rows, matching x).
_POS_TOL = 1e-6


def import_torch() -> Any:
    """Import torch with OpenMP threads that sleep, not spin, while they wait (unless the user chose).

    On a machine shared with other busy processes, spinning OpenMP workers wait for descheduled peers at
    every parallel region and the chain slows down ~10x; ``OMP_WAIT_POLICY=PASSIVE`` avoids that.  The
    variable only takes effect if torch was not imported before.
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import torch

    return torch


def window(name: str, n: int) -> npt.NDArray[np.float64]:
    """A symmetric taper of ``n`` points (``"none"`` is all ones), shape ``[n]``.

    Raises:
        ConfigError: unknown window name.
    """
    if name == "none":
        return np.ones(n)
    if name == "hann":
        return np.hanning(n) if n > 1 else np.ones(n)
    if name == "hamming":
        return np.hamming(n) if n > 1 else np.ones(n)
    if name == "blackman":
        return np.blackman(n) if n > 1 else np.ones(n)
    raise ConfigError(f"unknown window '{name}' (choose from {', '.join(WINDOW_NAMES)})")


@dataclass(frozen=True)
class RadParams:
    """How ADC frames become RAD cubes (the options of ``radlog rad``)."""

    range_window: str = "hann"
    """Taper over the ADC samples of a chirp before the range FFT: hann, hamming, blackman or none."""
    doppler_window: str = "hann"
    """Taper over the loops (slow time) before the Doppler FFT: hann, hamming, blackman or none."""
    azimuth_window: str = "none"
    """Taper over the horizontal virtual elements (sorted by x) in the azimuth beamformer."""
    range_fft_size: int = 0
    """Range FFT length (zero-padding); 0 = the number of ADC samples."""
    doppler_fft_size: int = 0
    """Doppler FFT length (zero-padding); 0 = the number of loops."""
    azimuth_bins: int = 64
    """Azimuth bins, uniform in sin(azimuth) over [-1, 1) (an 8-element array: 8x oversampled at 64)."""
    max_range_bins: int = 0
    """Range bins kept from bin 0 (the nearest) on; 0 = all (half the FFT for real ADC output)."""
    doppler_shift: bool = True
    """Centre zero velocity (fftshift): bin m of Nd is velocity (m - Nd//2) * dv; False = FFT order."""
    remove_static_clutter: bool = False
    """Subtract the mean over loops of each chirp slot, RX and range bin (removes zero-Doppler returns)."""
    tdm_compensation: bool = True
    """Compensate the Doppler-induced phase between TDM TX slots (off only to study its effect)."""
    encoding: str = "magnitude_float16"
    """Cube values: magnitude_float16 (linear), db_float16 (20 log10 magnitude) or complex64 (the beams)."""
    elevation: str = "range_azimuth"
    """Elevation output: range_azimuth (one angle per range/azimuth cell, power-weighted over Doppler),
    cell (one per range/azimuth/Doppler cell; slower), or none."""
    range_chunk: int = 64
    """Range bins processed together in the beamforming step (cache blocking; no effect on results)."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible combination of options."""
        for what, name in (
            ("range", self.range_window),
            ("doppler", self.doppler_window),
            ("azimuth", self.azimuth_window),
        ):
            if name not in WINDOW_NAMES:
                raise ConfigError(f"unknown {what} window '{name}' (choose from {', '.join(WINDOW_NAMES)})")
        if self.encoding not in ENCODINGS:
            raise ConfigError(f"unknown encoding '{self.encoding}' (choose from {', '.join(ENCODINGS)})")
        if self.elevation not in ELEVATION_MODES:
            raise ConfigError(f"unknown elevation mode '{self.elevation}' (choose from {', '.join(ELEVATION_MODES)})")
        for what, value in (
            ("range FFT size", self.range_fft_size),
            ("Doppler FFT size", self.doppler_fft_size),
            ("max range bins", self.max_range_bins),
        ):
            if value < 0:
                raise ConfigError(f"{what} must be >= 0, got {value}")
        if self.azimuth_bins < 1:
            raise ConfigError(f"azimuth bins must be >= 1, got {self.azimuth_bins}")
        if self.range_chunk < 1:
            raise ConfigError(f"range chunk must be >= 1, got {self.range_chunk}")


class RadAxes(NamedTuple):
    """Physical value of every bin of a cube ``[range, azimuth, doppler]``."""

    range_m: npt.NDArray[np.float64]
    """Range of each range bin (m), shape ``[K]``."""
    azimuth_sin: npt.NDArray[np.float64]
    """Direction cosine u_x = x/|X| of each azimuth bin (sin(azimuth) at zero elevation), ``[A]``."""
    azimuth_rad: npt.NDArray[np.float64]
    """arcsin(azimuth_sin) (rad, positive right; clipped to +-pi/2), ``[A]``."""
    velocity_mps: npt.NDArray[np.float64]
    """Radial velocity of each Doppler bin (m/s, positive receding), ``[D]``."""


class RadResult(NamedTuple):
    """The chain's output for a batch of ``B`` frames."""

    cube: npt.NDArray[np.float16] | npt.NDArray[np.complex64]
    """``[B, K, A, D]``: float16 magnitude / dB, or complex64 beams (see RadParams.encoding)."""
    elevation_rad: npt.NDArray[np.float16] | None
    """``[B, K, A]`` (mode range_azimuth) or ``[B, K, A, D]`` (mode cell), rad, positive up; None if the
    geometry has no elevated element or the mode is none.  NaN where the cell has no power."""
    range_azimuth_db: npt.NDArray[np.float32]
    """``[B, K, A]``: 20 log10 of the largest magnitude over Doppler (dB, same scale as the cube)."""


@dataclass(frozen=True)
class ArrayLayout:
    """How the virtual array (``cfg.virtual_positions()`` flattened to ``[chirps_per_loop * rx]``) is used."""

    reference_z: float
    """z (λ/2 units) of the reference row used for azimuth."""
    azimuth_elements: tuple[int, ...]
    """Indices of the reference-row elements (the azimuth beamformer's inputs), sorted by x."""
    elevated_elements: tuple[int, ...]
    """Indices of the elevated elements used for elevation (all at reference_z + elevation_dz)."""
    partner_elements: tuple[int, ...]
    """For each elevated element, the reference-row element at the same x."""
    elevation_dz: float
    """Height of the elevated elements above the reference row (λ/2 units); 0 when there are none."""


def array_layout(virtual_positions: npt.NDArray[np.float64]) -> ArrayLayout:
    """Choose the reference row and the elevated elements of a virtual array.

    The reference row is the z level with the most elements (ties: the lowest z); for the AWR1843BOOST
    that is z = 0 with 8 elements.  Elevation uses the elements of one other z level (the one with the most
    elements that have a reference-row partner at the same x; ties: the smallest |dz|).

    Args:
        virtual_positions: ``[..., 3]`` element positions (λ/2 units), flattened in C order.

    Raises:
        ConfigError: the array has no element.
    """
    pos = np.asarray(virtual_positions, dtype=np.float64).reshape(-1, 3)
    if pos.shape[0] == 0:
        raise ConfigError("the virtual array has no element")
    z_levels: list[float] = []
    for z in pos[:, 2]:
        if not any(abs(z - lv) < _POS_TOL for lv in z_levels):
            z_levels.append(float(z))
    counts = {lv: int(np.sum(np.abs(pos[:, 2] - lv) < _POS_TOL)) for lv in z_levels}
    z_ref = min(z_levels, key=lambda lv: (-counts[lv], lv))
    ref = [i for i in range(pos.shape[0]) if abs(pos[i, 2] - z_ref) < _POS_TOL]
    ref.sort(key=lambda i: (pos[i, 0], i))
    best: tuple[list[int], list[int], float] = ([], [], 0.0)
    for lv in sorted(z_levels, key=lambda lv: abs(lv - z_ref)):
        if abs(lv - z_ref) < _POS_TOL:
            continue
        elev: list[int] = []
        partners: list[int] = []
        for i in range(pos.shape[0]):
            if abs(pos[i, 2] - lv) >= _POS_TOL:
                continue
            match = [j for j in ref if abs(pos[j, 0] - pos[i, 0]) < _POS_TOL]
            if match:
                elev.append(i)
                partners.append(match[0])
        if len(elev) > len(best[0]):
            best = (elev, partners, lv - z_ref)
    return ArrayLayout(
        reference_z=z_ref,
        azimuth_elements=tuple(ref),
        elevated_elements=tuple(best[0]),
        partner_elements=tuple(best[1]),
        elevation_dz=float(best[2]),
    )


class RadProcessor:
    """Turns complex ADC frames of one :class:`RadarConfig` into RAD cubes; tables are built once.

    Use :meth:`process` on one frame ``[loops, chirps_per_loop, rx, samples]`` or a batch
    ``[B, loops, chirps_per_loop, rx, samples]`` (complex64), or :meth:`process_iq16` on raw int16 I/Q.
    Batches of ~8 frames are fastest.  Work buffers are kept between calls, so one processor must not be
    used by two threads at once (the returned arrays are fresh and stay valid).
    """

    def __init__(self, cfg: RadarConfig, params: RadParams | None = None) -> None:
        torch = import_torch()
        self._torch = torch
        self.cfg = cfg
        self.params = params = params if params is not None else RadParams()
        self._buffers: dict[str, Any] = {}
        params.validate()
        n_samples = cfg.num_adc_samples
        n_loops = cfg.num_loops
        self.range_fft_size = nr = params.range_fft_size or n_samples
        self.doppler_fft_size = nd = params.doppler_fft_size or n_loops
        if nr < n_samples:
            raise ConfigError(f"range FFT size {nr} is smaller than the {n_samples} ADC samples")
        if nd < n_loops:
            raise ConfigError(f"Doppler FFT size {nd} is smaller than the {n_loops} loops")
        usable = nr if cfg.complex_output else nr // 2
        self.num_range_bins = k = min(params.max_range_bins, usable) if params.max_range_bins else usable
        self.num_azimuth_bins = na = params.azimuth_bins
        self.num_doppler_bins = nd

        # --- range: window with the normalisation folded in; bin order for the slope sign.
        w_r = window(params.range_window, n_samples)
        self._w_range = torch.from_numpy((w_r / w_r.sum()).astype(np.complex64))
        self._w_range_iq = torch.from_numpy(np.repeat((w_r / w_r.sum()).astype(np.float32)[:, None], 2, axis=1))
        bins = np.arange(k)
        if cfg.freq_slope_hz_per_s < 0:
            bins = (-bins) % nr  # negative slope: targets at negative beat frequency
        self._range_index = torch.from_numpy(bins.astype(np.int64))
        self._range_contiguous = bool(cfg.freq_slope_hz_per_s > 0)
        bin_hz = cfg.sample_rate_sps / nr
        range_m = np.arange(k, dtype=np.float64) * (bin_hz * SPEED_OF_LIGHT_MPS / (2.0 * abs(cfg.freq_slope_hz_per_s)))

        # --- Doppler: window, normalisation and fftshift (as a frequency shift of the input) folded in.
        w_d = window(params.doppler_window, n_loops)
        shift = nd // 2 if params.doppler_shift else 0
        loops = np.arange(n_loops)
        self._w_doppler = torch.from_numpy(
            ((w_d / w_d.sum()) * np.exp(2j * np.pi * shift * loops / nd)).astype(np.complex64)
        )
        idx = np.arange(nd)
        # signed frequency index of each output bin (FFT order: the upper half is negative)
        m = idx - shift if params.doppler_shift else np.where(idx >= (nd + 1) // 2, idx - nd, idx)
        t_loop = cfg.loop_period_s
        f_d_hz = m / (nd * t_loop)  # Doppler frequency of each output bin
        velocity_mps = f_d_hz * cfg.wavelength_m / 2.0

        # --- the virtual elements in processing order: the azimuth row, then the elevated ones, then any other.
        positions = cfg.virtual_positions().reshape(-1, 3)
        self.layout = layout = array_layout(positions)
        n_virtual = positions.shape[0]
        self.has_elevation = bool(layout.elevated_elements) and params.elevation != "none"
        az = list(layout.azimuth_elements)
        el = list(layout.elevated_elements) if self.has_elevation else []
        order = [*az, *el, *(v for v in range(n_virtual) if v not in az and v not in el)]
        new_index = {v: i for i, v in enumerate(order)}
        self._n_azimuth, self._n_elevated = n_az, n_el = len(az), len(el)
        #: ``(start, stop)`` element groups of the processing order; the real rows hold each group's re then im rows
        self._groups = [(0, n_az), (n_az, n_az + n_el), (n_az + n_el, n_virtual)]
        #: ``(source start, destination start, count)``: runs of consecutive elements (slot * rx + r) in that order
        self._element_runs = _runs(order)

        # --- TDM phase compensation table [V, D] (element v = slot * rx + r, rows in processing order).
        slot_dt = cfg.chirp_start_offsets_s()[0]  # [C] start of each TX slot after slot 0
        n_rx = cfg.num_rx
        comp = np.ones((cfg.num_chirps_per_loop, nd), dtype=np.complex128)
        if params.tdm_compensation:
            comp = np.exp(-2j * np.pi * f_d_hz[None, :] * slot_dt[:, None])
        comp = np.repeat(comp, n_rx, axis=0)[order]  # [V, D]
        self._tdm_comp = torch.from_numpy(comp.astype(np.complex64))  # broadcasts over [B, K, V, D]

        # --- azimuth beamformer as a real GEMM on the azimuth rows: [2A, 2V_az] @ [2V_az, cells] -> [re(A); im(A)].
        kappa = 2.0 * cfg.antenna.spacing_m / cfg.wavelength_m
        self.kappa = kappa
        u_x = -1.0 + 2.0 * np.arange(na) / na
        w_az = window(params.azimuth_window, len(az))
        steer = (w_az / w_az.sum())[None, :] * np.exp(1j * np.pi * kappa * u_x[:, None] * positions[az, 0][None, :])
        self._w_azimuth = torch.from_numpy(_real_gemm_matrix(steer))  # [2A, 2V_az] on [re(V_az); im(V_az)]

        # --- elevation: beams of the elevated elements and of their reference-row partners.
        if self.has_elevation:
            pa = [new_index[v] for v in layout.partner_elements]  # partners: azimuth elements, 0 <= index < n_az
            ph = np.exp(1j * np.pi * kappa * u_x[:, None] * positions[el, 0][None, :])  # [A, E]
            self._elev_scale = -1.0 / (np.pi * kappa * layout.elevation_dz)
            if params.elevation == "cell":
                s_e = np.zeros((na, n_virtual), dtype=np.complex128)
                s_h = np.zeros((na, n_virtual), dtype=np.complex128)
                s_e[:, n_az : n_az + n_el] = ph
                s_h[:, pa] = ph
                self._w_elev = torch.from_numpy(
                    np.concatenate([_grouped_gemm_matrix(s_e, self._groups), _grouped_gemm_matrix(s_h, self._groups)])
                )
            else:
                self._cross_beam = torch.from_numpy(_cross_beam_matrix(ph, pa, n_az))

        self.axes = RadAxes(
            range_m=range_m,
            azimuth_sin=u_x,
            azimuth_rad=np.arcsin(np.clip(u_x, -1.0, 1.0)),
            velocity_mps=velocity_mps,
        )

    @property
    def cube_shape(self) -> tuple[int, int, int]:
        """``(range bins K, azimuth bins A, Doppler bins D)`` of one frame's cube."""
        return (self.num_range_bins, self.num_azimuth_bins, self.num_doppler_bins)

    def processing_json(self) -> str:
        """The parameters and derived sizes as JSON (recorded in every RadCube as ``processing``)."""
        info = asdict(self.params)
        info.update(
            range_fft_size=self.range_fft_size,
            doppler_fft_size=self.doppler_fft_size,
            cube_shape=list(self.cube_shape),
            cube_axes=["range", "azimuth", "doppler"],
            azimuth_grid="uniform in u_x = sin(azimuth) on [-1, 1), exact DFT beamformer",
            magnitude_scale="normalised: an on-grid point target of ADC amplitude A peaks at A",
            kappa=self.kappa,
            azimuth_elements=list(self.layout.azimuth_elements),
            elevated_elements=list(self.layout.elevated_elements) if self.has_elevation else [],
            elevation_dz=self.layout.elevation_dz if self.has_elevation else 0.0,
        )
        return json.dumps(info, sort_keys=True)

    def process(self, adc: npt.NDArray[np.complexfloating]) -> RadResult:
        """Run the chain on one frame ``[L, C, R, N]`` or a batch ``[B, L, C, R, N]`` of complex ADC samples.

        Returns a :class:`RadResult` with a leading batch axis (``B = 1`` for a single frame).

        Raises:
            ConfigError: the frame shape does not match the configuration.
        """
        torch = self._torch
        x = np.asarray(adc)
        if x.ndim == 4:
            x = x[None]
        expected = self.cfg.adc_frame_shape
        if x.ndim != 5 or tuple(x.shape[1:]) != expected:
            raise ConfigError(f"ADC frame shape {tuple(x.shape)} does not match the radar config {expected}")
        if x.dtype != np.complex64:
            x = x.astype(np.complex64)
        windowed = self._scratch("windowed_c", x.shape, torch.complex64)
        return self._run(torch.mul(torch.from_numpy(x), self._w_range, out=windowed))

    def process_iq16(self, iq: npt.NDArray[np.int16]) -> RadResult:
        """Like :meth:`process`, from raw int16 I/Q: ``[L, C, R, N, 2]`` or ``[B, L, C, R, N, 2]`` (I, Q last).

        The int16 -> float conversion and the range window are one pass (the stage's fast path).

        Raises:
            ConfigError: the frame shape does not match the configuration.
        """
        torch = self._torch
        x = np.asarray(iq)
        if x.ndim == 5:
            x = x[None]
        expected = (*self.cfg.adc_frame_shape, 2)
        if x.ndim != 6 or tuple(x.shape[1:]) != expected or x.dtype != np.int16:
            raise ConfigError(f"int16 I/Q shape {tuple(x.shape)} {x.dtype} does not match the radar config {expected}")
        windowed = self._scratch("windowed", x.shape, torch.float32)
        torch.mul(torch.from_numpy(x), self._w_range_iq, out=windowed)  # int16 * float32 -> float32, one pass
        return self._run(torch.view_as_complex(windowed))

    def _scratch(self, name: str, shape: tuple[int, ...], dtype: Any) -> Any:
        """A work buffer kept between calls (fresh multi-MB buffers cost page faults on every batch)."""
        buf = self._buffers.get(name)
        if buf is None or tuple(buf.shape) != tuple(shape) or buf.dtype != dtype:
            buf = self._torch.empty(shape, dtype=dtype)
            self._buffers[name] = buf
        return buf

    def _run(self, t: Any) -> RadResult:
        """The chain after the range window: ``t`` is a complex64 tensor ``[B, L, C, R, N]``."""
        torch = self._torch
        p = self.params
        b = int(t.shape[0])
        k, na, nd = self.cube_shape
        n_rx = self.cfg.num_rx
        n_slots = self.cfg.num_chirps_per_loop
        n_virtual = n_slots * n_rx

        spec_shape = (*t.shape[:-1], self.range_fft_size)
        spec = torch.fft.fft(t, n=self.range_fft_size, dim=-1, out=self._scratch("spec", spec_shape, torch.complex64))
        spec = spec[..., :k] if self._range_contiguous else spec.index_select(-1, self._range_index)
        # [B, L, C, R, K] -> [B, K, V, L] (one transposing pass, Doppler window applied on the way; the virtual
        # elements V = C x R in processing order).
        slow = self._scratch("slow", (b, k, n_virtual, self.cfg.num_loops), torch.complex64)
        view = spec.permute(0, 4, 2, 3, 1)
        if p.remove_static_clutter:
            view = view - view.mean(dim=-1, keepdim=True)
        view = view.reshape(b, k, n_virtual, -1)
        for src, dst, count in self._element_runs:
            torch.mul(view[:, :, src : src + count], self._w_doppler, out=slow[:, :, dst : dst + count])
        dop = self._scratch("dop", (b, k, n_virtual, nd), torch.complex64)
        torch.fft.fft(slow, n=nd, dim=-1, out=dop)  # [B, K, V, D]
        dop.mul_(self._tdm_comp)
        real = self._scratch("real", (b * k, 2 * n_virtual, nd), torch.float32)
        dop = dop.view(b * k, n_virtual, nd)
        for g0, g1 in self._groups:  # [B*K, 2V, D]: per element group, its re rows then its im rows
            if g1 > g0:
                real[:, 2 * g0 : g0 + g1].copy_(dop[:, g0:g1].real)
                real[:, g0 + g1 : 2 * g1].copy_(dop[:, g0:g1].imag)
        n_az, n_el = self._n_azimuth, self._n_elevated
        real_az = real[:, : 2 * n_az]  # [B*K, 2V_az, D]

        if p.encoding == "complex64":
            cube_t = torch.empty((b, k, na, nd), dtype=torch.complex64)
        else:
            cube_t = torch.empty((b, k, na, nd), dtype=torch.float16)
        cube_rows = cube_t.view(b * k, na, nd)
        ra_max = torch.empty((b * k, na), dtype=torch.float32)
        elev_rows = None
        if self.has_elevation and p.elevation == "cell":
            elev_rows = torch.empty((b * k, na, nd), dtype=torch.float16)
        step = min(p.range_chunk, b * k)
        beams_buf = self._scratch("beams", (step, 2 * na, nd), torch.float32)
        power_buf = self._scratch("power", (step, na, nd), torch.float32)
        for r0 in range(0, b * k, step):
            r1 = min(b * k, r0 + step)
            n = r1 - r0
            beams = torch.matmul(self._w_azimuth, real_az[r0:r1], out=beams_buf[:n])  # [n, 2A, D]
            re, im = beams[:, :na], beams[:, na:]
            power = torch.mul(re, re, out=power_buf[:n])
            power.addcmul_(im, im)  # [n, A, D]
            torch.amax(power, dim=-1, out=ra_max[r0:r1])
            if p.encoding == "complex64":
                cube_rows[r0:r1] = torch.complex(re, im)
            elif p.encoding == "db_float16":
                torch.log10(power.clamp_min_(_POWER_FLOOR), out=power)
                torch.mul(power, 10.0, out=cube_rows[r0:r1])
            else:
                torch.sqrt(power, out=cube_rows[r0:r1])
            if elev_rows is not None:
                eb = torch.matmul(self._w_elev, real[r0:r1])  # [n, 4A, D]: re_e, im_e, re_h, im_h
                er, ei, hr, hi = eb[:, :na], eb[:, na : 2 * na], eb[:, 2 * na : 3 * na], eb[:, 3 * na :]
                cross_im = ei * hr - er * hi
                cross_re = er * hr + ei * hi
                ang = torch.atan2(cross_im, cross_re).mul_(self._elev_scale).clamp_(-1.0, 1.0).asin_()
                ang[(cross_re == 0) & (cross_im == 0)] = float("nan")
                elev_rows[r0:r1] = ang
        ra_db = ra_max.clamp_min_(_POWER_FLOOR).log10_().mul_(10.0).view(b, k, na)

        elevation: npt.NDArray[np.float16] | None = None
        if elev_rows is not None:
            elevation = elev_rows.view(b, k, na, nd).numpy()
        elif self.has_elevation:
            # power-weighted cross-beam over Doppler from a Gram block of the real rows (see _cross_beam_matrix)
            x_e = real[:, 2 * n_az : 2 * (n_az + n_el)]  # [B*K, 2E, D]
            gram = torch.bmm(x_e, real_az.transpose(1, 2)).reshape(b * k, -1)  # [B*K, 2E * 2V_az]
            q = gram @ self._cross_beam  # [B*K, 2A]: re, im of the cross-beam per azimuth
            q_re, q_im = q[:, :na], q[:, na:]
            ang = torch.atan2(q_im, q_re).mul_(self._elev_scale).clamp_(-1.0, 1.0).asin_()
            ang[(q_re == 0) & (q_im == 0)] = float("nan")
            elevation = ang.to(torch.float16).view(b, k, na).numpy()
        return RadResult(cube=cube_t.numpy(), elevation_rad=elevation, range_azimuth_db=ra_db.numpy())


def _real_gemm_matrix(steer: npt.NDArray[np.complex128]) -> npt.NDArray[np.float32]:
    """``[A, V]`` complex weights -> ``[2A, 2V]`` real matrix acting on ``[re(V); im(V)]``.

    Rows ``0..A-1`` give ``re(steer @ s)``, rows ``A..2A-1`` give ``im(steer @ s)``.
    """
    sr, si = steer.real, steer.imag
    return np.block([[sr, -si], [si, sr]]).astype(np.float32)


def _runs(order: list[int]) -> list[tuple[int, int, int]]:
    """``(source start, destination start, count)`` of the runs of consecutive values in ``order``."""
    runs: list[tuple[int, int, int]] = []
    for dst, src in enumerate(order):
        if runs and runs[-1][0] + runs[-1][2] == src:
            runs[-1] = (runs[-1][0], runs[-1][1], runs[-1][2] + 1)
        else:
            runs.append((src, dst, 1))
    return runs


def _grouped_gemm_matrix(steer: npt.NDArray[np.complex128], groups: list[tuple[int, int]]) -> npt.NDArray[np.float32]:
    """:func:`_real_gemm_matrix` for real rows laid out per element group: ``[2A, 2V]`` on, for each ``(g0, g1)``
    of ``groups``, the re rows of elements ``g0..g1-1`` then their im rows."""
    full = _real_gemm_matrix(steer)  # on [re(V); im(V)]
    n_virtual = steer.shape[1]
    columns = [c for g0, g1 in groups for c in (*range(g0, g1), *range(n_virtual + g0, n_virtual + g1))]
    return np.ascontiguousarray(full[:, columns])


def _cross_beam_matrix(
    steer: npt.NDArray[np.complex128], partners: list[int], n_azimuth: int
) -> npt.NDArray[np.float32]:
    """The matrix that gives the Doppler-summed cross-beam ``q[a] = sum_d b_e(a, d) conj(b_h(a, d))`` from a
    Gram block.

    With ``b_e(a, d) = sum_m s[a, m] e_m(d)`` and ``b_h(a, d) = sum_n s[a, n] h_n(d)`` (``e_m`` the elevated
    elements, ``h_n`` their partners in the azimuth row, at azimuth index ``partners[n]``),
    ``q[a] = sum_mn s[a, m] conj(s[a, n]) C[m, n]`` with ``C[m, n] = sum_d e_m conj(h_n)``.  If ``X_e`` stacks
    the real parts then the imaginary parts of the elevated elements over Doppler (``[2E, D]``), ``X_az`` those of
    the azimuth row (``[2V_az, D]``), and ``G = X_e X_az^T`` (``[2E, 2V_az]``), then with ``j = partners[n]``
    ``C[m, n] = G[m, j] + G[E + m, V_az + j] + i (G[E + m, j] - G[m, V_az + j])``.

    Returns:
        ``matrix`` ``[2E * 2V_az, 2A]`` so that ``G_flat @ matrix`` is ``[re q, im q]``.
    """
    n_e = steer.shape[1]
    cols = 2 * n_azimuth
    matrix = np.zeros((2 * n_e * cols, 2 * steer.shape[0]), dtype=np.float64)
    for m in range(n_e):
        for n, j in enumerate(partners):
            w = steer[:, m] * np.conj(steer[:, n])  # [A]
            c_re = np.concatenate([w.real, w.imag])  # coefficient of re C in [re q, im q]
            c_im = np.concatenate([-w.imag, w.real])  # coefficient of im C
            matrix[m * cols + j] += c_re
            matrix[(n_e + m) * cols + n_azimuth + j] += c_re
            matrix[(n_e + m) * cols + j] += c_im
            matrix[m * cols + n_azimuth + j] -= c_im
    return matrix.astype(np.float32)


def peak_index(cube: npt.NDArray[np.generic]) -> tuple[int, ...]:
    """Index of the largest magnitude of a cube (any encoding), e.g. ``(range, azimuth, doppler)``."""
    values = np.abs(cube) if np.iscomplexobj(cube) else np.asarray(cube, dtype=np.float32)
    return tuple(int(i) for i in np.unravel_index(int(np.nanargmax(values)), values.shape))


def velocity_bin(axes: RadAxes, velocity_mps: float) -> int:
    """Doppler bin nearest to a radial velocity (m/s), modulo the unambiguous span."""
    span = (axes.velocity_mps[1] - axes.velocity_mps[0]) * len(axes.velocity_mps) if len(axes.velocity_mps) > 1 else 1.0
    diff = (axes.velocity_mps - velocity_mps + span / 2) % span - span / 2
    return int(np.argmin(np.abs(diff)))
