"""The radar configuration every stage works from: chirp profile, frame, ADC format, antenna geometry.

:class:`RadarConfig` is what the mmWave Studio JSON and SDK ``.cfg`` parsers produce, what
``/radar/config`` carries (as ``radlog.RadarConfig`` protobuf), and what the DSP, the simulator
and the capture reader consume.  Nothing downstream hard-codes a chirp parameter: it is all here.

Frames (DESIGN.md): radar frame ``radar`` has x right, y forward (boresight), z up.
Antenna phase-centre positions are given in that frame, in units of half the design wavelength
(``antenna_spacing_m`` is the length of one unit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from radlog.errors import ConfigError

SPEED_OF_LIGHT_MPS: float = 299_792_458.0

#: AWR1843BOOST TX phase centres (TX1, TX2, TX3) as (x, y, z) in lambda/2 units, radar frame.
AWR1843BOOST_TX_POSITIONS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0),
    (2.0, 0.0, 1.0),
    (4.0, 0.0, 0.0),
)
#: AWR1843BOOST RX phase centres (RX0..RX3) as (x, y, z) in lambda/2 units, radar frame.
AWR1843BOOST_RX_POSITIONS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0),
    (1.0, 0.0, 0.0),
    (2.0, 0.0, 0.0),
    (3.0, 0.0, 0.0),
)
#: Design frequency of the AWR1843BOOST antenna array (the lambda in "lambda/2 units").
AWR1843BOOST_DESIGN_FREQ_HZ: float = 77.0e9


@dataclass(frozen=True)
class AntennaGeometry:
    """Phase-centre positions of every TX and RX channel of the device (not only the enabled ones).

    Positions are ``(x, y, z)`` in the radar frame, in units of ``spacing_m`` (lambda/2 at the design
    frequency).  Index ``i`` of ``tx_positions`` is TX channel ``i`` (TX1 is index 0), likewise for RX.
    """

    tx_positions: tuple[tuple[float, float, float], ...] = AWR1843BOOST_TX_POSITIONS
    """TX phase centres, (x, y, z) in lambda/2 units, one per TX channel of the device."""
    rx_positions: tuple[tuple[float, float, float], ...] = AWR1843BOOST_RX_POSITIONS
    """RX phase centres, (x, y, z) in lambda/2 units, one per RX channel of the device."""
    spacing_m: float = SPEED_OF_LIGHT_MPS / AWR1843BOOST_DESIGN_FREQ_HZ / 2.0
    """Length of one position unit in metres (lambda/2 at the antenna design frequency)."""

    def tx_positions_m(self) -> npt.NDArray[np.float64]:
        """TX positions in metres, shape ``[num_tx_device, 3]``."""
        return np.asarray(self.tx_positions, dtype=np.float64).reshape(-1, 3) * self.spacing_m

    def rx_positions_m(self) -> npt.NDArray[np.float64]:
        """RX positions in metres, shape ``[num_rx_device, 3]``."""
        return np.asarray(self.rx_positions, dtype=np.float64).reshape(-1, 3) * self.spacing_m


@dataclass(frozen=True)
class RadarConfig:
    """A TI mmWave chirp/frame/ADC configuration with derived physical resolutions.

    One profile per frame is supported (every chirp of the frame uses ``profile``'s timing).
    The TDM-MIMO order is ``chirp_tx``: for each chirp of one loop, in transmit order, the
    tuple of TX channel indices (0 = TX1) that transmit in that chirp.
    """

    # --- profile (rlProfileCfg_t / profileCfg) ---
    start_freq_hz: float
    """Chirp start frequency f0 (Hz), e.g. 77e9."""
    freq_slope_hz_per_s: float
    """Chirp slope S (Hz/s), e.g. 60.012 MHz/us = 60.012e12."""
    idle_time_s: float
    """Idle time before each chirp (s)."""
    adc_start_time_s: float
    """Time from ramp start to the first ADC sample (s)."""
    ramp_end_time_s: float
    """Ramp duration (s)."""
    sample_rate_sps: float
    """ADC complex sample rate (samples/s), e.g. 10e6."""
    num_adc_samples: int
    """ADC samples per chirp per RX."""
    # --- channels ---
    rx_channels: tuple[int, ...]
    """Enabled RX channel indices (0 = RX0), in the order the data carries them."""
    chirp_tx: tuple[tuple[int, ...], ...]
    """TX channel indices transmitting in each chirp of one loop, in time order (0 = TX1)."""
    # --- frame (rlFrameCfg_t / frameCfg) ---
    num_loops: int
    """Number of loops (Doppler chirps per TX) per frame."""
    num_frames: int
    """Number of frames configured (0 = infinite)."""
    frame_period_s: float
    """Frame periodicity (s)."""
    # --- ADC output / data path ---
    adc_bits: int = 16
    """ADC resolution in bits (12, 14 or 16); samples are carried as int16."""
    complex_output: bool = True
    """True for complex (complex1x/complex2x) ADC output, False for real."""
    iq_swap: bool = False
    """rlDevDataFmtCfg iqSwapSel: False = I first (I in the lower address), True = Q first."""
    channel_interleave: bool = False
    """rlDevDataFmtCfg chInterleave==0: samples of the RX channels interleaved; False = non-interleaved."""
    num_lanes: int = 2
    """LVDS lanes enabled (rlDevLaneEnable_t); xWR18xx uses 2."""
    device: str = "AWR1843"
    """Device name, for provenance."""
    antenna: AntennaGeometry = field(default_factory=AntennaGeometry)
    """Phase-centre geometry of the device's TX and RX channels."""

    def __post_init__(self) -> None:
        for name in (
            "start_freq_hz",
            "freq_slope_hz_per_s",
            "idle_time_s",
            "adc_start_time_s",
            "ramp_end_time_s",
            "sample_rate_sps",
            "frame_period_s",
        ):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number, got {value}")
        if self.start_freq_hz <= 0:
            raise ConfigError(f"chirp start frequency must be positive, got {self.start_freq_hz} Hz")
        if self.idle_time_s < 0 or self.adc_start_time_s < 0 or self.ramp_end_time_s <= 0:
            raise ConfigError(
                f"chirp times must be non-negative and the ramp positive, got idle {self.idle_time_s} s, "
                f"ADC start {self.adc_start_time_s} s, ramp end {self.ramp_end_time_s} s"
            )
        if self.num_adc_samples <= 0:
            raise ConfigError(f"numAdcSamples must be positive, got {self.num_adc_samples}")
        if self.sample_rate_sps <= 0:
            raise ConfigError(f"ADC sample rate must be positive, got {self.sample_rate_sps}")
        if self.freq_slope_hz_per_s == 0:
            raise ConfigError("chirp frequency slope must be non-zero")
        if not self.rx_channels:
            raise ConfigError("no RX channel is enabled")
        if not self.chirp_tx or any(len(c) == 0 for c in self.chirp_tx):
            raise ConfigError("no TX channel is enabled in a chirp of the frame")
        if self.num_loops <= 0:
            raise ConfigError(f"numLoops must be positive, got {self.num_loops}")
        if self.frame_period_s <= 0:
            raise ConfigError(f"frame periodicity must be positive, got {self.frame_period_s}")
        n_tx_dev = len(self.antenna.tx_positions)
        n_rx_dev = len(self.antenna.rx_positions)
        for c in self.chirp_tx:
            for t in c:
                if not 0 <= t < n_tx_dev:
                    raise ConfigError(f"chirp uses TX{t + 1}, but the antenna table has {n_tx_dev} TX")
        for r in self.rx_channels:
            if not 0 <= r < n_rx_dev:
                raise ConfigError(f"RX{r} is enabled, but the antenna table has {n_rx_dev} RX")
        if self.active_frame_time_s > self.frame_period_s * (1 + 1e-9):
            raise ConfigError(
                f"frame needs {self.active_frame_time_s * 1e3:.3f} ms of chirps but the frame period is "
                f"{self.frame_period_s * 1e3:.3f} ms"
            )
        if self.adc_start_time_s + self.adc_sampling_time_s > self.ramp_end_time_s * (1 + 1e-9):
            raise ConfigError(
                f"ADC sampling ({self.num_adc_samples} samples at {self.sample_rate_sps / 1e6:g} Msps from "
                f"{self.adc_start_time_s * 1e6:g} us) does not fit the {self.ramp_end_time_s * 1e6:g} us ramp"
            )
        if not (math.isfinite(self.center_freq_hz) and self.center_freq_hz > 0):
            raise ConfigError(f"the chirp's centre frequency {self.center_freq_hz} Hz is not a positive finite number")

    # --- shapes ---
    @property
    def num_rx(self) -> int:
        """Number of enabled RX channels."""
        return len(self.rx_channels)

    @property
    def num_chirps_per_loop(self) -> int:
        """Chirps in one TDM loop (one per TX slot)."""
        return len(self.chirp_tx)

    @property
    def num_chirps_per_frame(self) -> int:
        """Chirps per frame = loops x chirps per loop."""
        return self.num_loops * self.num_chirps_per_loop

    @property
    def adc_frame_shape(self) -> tuple[int, int, int, int]:
        """Shape of one frame of ADC data: ``[loops, chirps_per_loop (tx slot), rx, samples]``."""
        return (self.num_loops, self.num_chirps_per_loop, self.num_rx, self.num_adc_samples)

    @property
    def bytes_per_frame(self) -> int:
        """Bytes of one frame in a DCA1000 capture (int16, 2 per complex sample)."""
        per_sample = 4 if self.complex_output else 2
        return self.num_chirps_per_frame * self.num_rx * self.num_adc_samples * per_sample

    # --- timing ---
    @property
    def chirp_period_s(self) -> float:
        """Time from one chirp start to the next: idle + ramp end (s)."""
        return self.idle_time_s + self.ramp_end_time_s

    @property
    def loop_period_s(self) -> float:
        """Time of one TDM loop: chirps per loop x chirp period (s)."""
        return self.num_chirps_per_loop * self.chirp_period_s

    @property
    def active_frame_time_s(self) -> float:
        """Time the chirps of one frame take (s)."""
        return self.num_loops * self.loop_period_s

    @property
    def adc_sampling_time_s(self) -> float:
        """Duration of ADC sampling within one chirp (s)."""
        return self.num_adc_samples / self.sample_rate_sps

    # --- physics ---
    @property
    def sampled_bandwidth_hz(self) -> float:
        """Bandwidth swept during ADC sampling: |S| x N / fs (Hz)."""
        return abs(self.freq_slope_hz_per_s) * self.adc_sampling_time_s

    @property
    def center_freq_hz(self) -> float:
        """Carrier at the middle of the ADC sampling window (Hz)."""
        return self.start_freq_hz + self.freq_slope_hz_per_s * (self.adc_start_time_s + self.adc_sampling_time_s / 2)

    @property
    def wavelength_m(self) -> float:
        """Wavelength at the centre frequency (m)."""
        return SPEED_OF_LIGHT_MPS / self.center_freq_hz

    @property
    def range_resolution_m(self) -> float:
        """Range bin size c / (2 B_sampled) (m)."""
        return SPEED_OF_LIGHT_MPS / (2.0 * self.sampled_bandwidth_hz)

    @property
    def max_range_m(self) -> float:
        """Largest unambiguous range: fs c / (2 S) for complex output, half that for real (m)."""
        if_bw = self.sample_rate_sps if self.complex_output else self.sample_rate_sps / 2
        return if_bw * SPEED_OF_LIGHT_MPS / (2.0 * abs(self.freq_slope_hz_per_s))

    @property
    def max_velocity_mps(self) -> float:
        """Largest unambiguous radial speed, lambda / (4 T_loop) (m/s); the span is +-this."""
        return self.wavelength_m / (4.0 * self.loop_period_s)

    @property
    def velocity_resolution_mps(self) -> float:
        """Doppler bin size, lambda / (2 N_loops T_loop) (m/s)."""
        return self.wavelength_m / (2.0 * self.num_loops * self.loop_period_s)

    # --- geometry ---
    def virtual_positions(self) -> npt.NDArray[np.float64]:
        """Virtual-array element positions, lambda/2 units, shape ``[chirps_per_loop, rx, 3]``.

        Element ``[c, r]`` is the sum over the TX of chirp ``c`` (their mean when several transmit
        together) and RX ``rx_channels[r]``.
        """
        tx = np.asarray(self.antenna.tx_positions, dtype=np.float64).reshape(-1, 3)
        rx = np.asarray(self.antenna.rx_positions, dtype=np.float64).reshape(-1, 3)
        tx_slot = np.stack([tx[list(c)].mean(axis=0) for c in self.chirp_tx])  # [C, 3]
        rx_sel = rx[list(self.rx_channels)]  # [R, 3]
        out: npt.NDArray[np.float64] = tx_slot[:, None, :] + rx_sel[None, :, :]
        return out

    def chirp_start_offsets_s(self) -> npt.NDArray[np.float64]:
        """Start time of every chirp relative to the frame start (s), shape ``[loops, chirps_per_loop]``."""
        loops = np.arange(self.num_loops, dtype=np.float64)[:, None] * self.loop_period_s
        slots = np.arange(self.num_chirps_per_loop, dtype=np.float64)[None, :] * self.chirp_period_s
        return loops + slots


def awr1843_default_config() -> RadarConfig:
    """The default AWR1843BOOST setup: 3 TX TDM x 4 RX, 256 samples, 64 loops, 30 fps.

    Profile: 77 GHz start, 29.982 MHz/us slope, 7 us idle, 6 us ADC start, 60 us ramp, 256 complex
    samples at 5 Msps: about 9.8 cm range bins to 25 m, +-4.8 m/s at 0.15 m/s.  This is the
    configuration the simulator writes by default and the benchmarks use.
    """
    return RadarConfig(
        start_freq_hz=77.0e9,
        freq_slope_hz_per_s=29.982e12,
        idle_time_s=7e-6,
        adc_start_time_s=6e-6,
        ramp_end_time_s=60e-6,
        sample_rate_sps=5.0e6,
        num_adc_samples=256,
        rx_channels=(0, 1, 2, 3),
        chirp_tx=((0,), (1,), (2,)),
        num_loops=64,
        num_frames=0,
        frame_period_s=1.0 / 30.0,
    )
