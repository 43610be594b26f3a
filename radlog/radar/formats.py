"""Shared pieces of the TI configuration readers, and :func:`load_radar_config` (dispatch on suffix).

Both mmWave Studio JSON (:mod:`radlog.radar.mmwave_json`) and the mmWave SDK CLI ``.cfg``
(:mod:`radlog.radar.sdk_cfg`) describe the same mmWaveLink structures: channel masks, profiles,
a chirp table and a frame.  Each parser fills the neutral records below, and
:func:`build_radar_config` checks them against each other and produces the :class:`RadarConfig`,
so that both formats share one set of rules and one set of error messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from radlog.errors import ConfigError
from radlog.radar.config import AntennaGeometry, RadarConfig

#: mmWaveLink ``b2AdcBits`` / SDK ``adcCfg numADCBits`` code -> ADC bits.
ADC_BITS_BY_CODE: dict[int, int] = {0: 12, 1: 14, 2: 16}
#: ADC bits -> code (inverse of :data:`ADC_BITS_BY_CODE`).
ADC_CODE_BY_BITS: dict[int, int] = {v: k for k, v in ADC_BITS_BY_CODE.items()}
#: Last index of the mmWaveLink chirp table (``rlChirpCfg_t`` / ``chirpCfg`` hold indices 0..511).
MAX_CHIRP_INDEX: int = 511


@dataclass(frozen=True)
class ProfileParams:
    """One ``rlProfileCfg_t`` / ``profileCfg``, in the units TI writes."""

    profile_id: int
    """Profile index referenced by chirps."""
    start_freq_ghz: float
    """startFreqConst (GHz)."""
    idle_time_us: float
    """idleTimeConst (us)."""
    adc_start_time_us: float
    """adcStartTimeConst (us)."""
    ramp_end_time_us: float
    """rampEndTime (us)."""
    freq_slope_mhz_per_us: float
    """freqSlopeConst (MHz/us)."""
    num_adc_samples: int
    """numAdcSamples."""
    sample_rate_ksps: float
    """digOutSampleRate (ksps)."""


@dataclass(frozen=True)
class ChirpParams:
    """One chirp-table entry (``rlChirpCfg_t`` / ``chirpCfg`` expanded to one index)."""

    profile_id: int
    """Profile the chirp uses."""
    tx_mask: int
    """txEnable bit mask (bit 0 = TX1)."""


@dataclass(frozen=True)
class FrameParams:
    """``rlFrameCfg_t`` / ``frameCfg``."""

    chirp_start_idx: int
    """First chirp-table index of the loop."""
    chirp_end_idx: int
    """Last chirp-table index of the loop (inclusive)."""
    num_loops: int
    """Loops per frame."""
    num_frames: int
    """Frames (0 = infinite)."""
    frame_period_ms: float
    """framePeriodicity (ms)."""


def mask_bits(mask: int) -> tuple[int, ...]:
    """Indices of the set bits of ``mask``, ascending (bit 0 -> 0)."""
    return tuple(i for i in range(mask.bit_length()) if mask >> i & 1)


def check_chirp_range(start: int, end: int) -> str | None:
    """Why a chirp-table index range ``start..end`` (inclusive) is impossible, or None when it is valid.

    Bounds the range before anything iterates over it: indices are 0..:data:`MAX_CHIRP_INDEX`.
    """
    if end < start:
        return f"chirpEndIdx {end} is before chirpStartIdx {start}"
    if start < 0 or end > MAX_CHIRP_INDEX:
        return f"chirp indices {start}..{end} are outside the chirp table 0..{MAX_CHIRP_INDEX}"
    return None


def bits_mask(indices: tuple[int, ...] | list[int]) -> int:
    """Bit mask with the given bit indices set."""
    m = 0
    for i in indices:
        m |= 1 << i
    return m


def build_radar_config(
    source: str,
    *,
    rx_mask: int,
    tx_mask: int,
    profiles: dict[int, ProfileParams],
    chirps: dict[int, ChirpParams],
    frame: FrameParams,
    adc_bits: int,
    complex_output: bool,
    iq_swap: bool,
    channel_interleave: bool,
    num_lanes: int,
    device: str = "AWR1843",
    antenna: AntennaGeometry | None = None,
) -> RadarConfig:
    """Check the parsed TI records against each other and build the :class:`RadarConfig`.

    Args:
        source: file name used in error messages.
        rx_mask, tx_mask: channel enable masks (bit 0 = RX0 / TX1).
        profiles: profiles by id.  chirps: chirp-table entries by index.  frame: the frame.
        adc_bits, complex_output, iq_swap, channel_interleave, num_lanes: ADC data path.

    Raises:
        ConfigError: naming ``source``: no enabled TX/RX, a frame chirp that no chirp config
            defines, a chirp referring to a missing profile, mixed profiles in one frame, a chirp
            enabling a TX that channelCfg disables, or any check of :class:`RadarConfig`.
    """
    if rx_mask == 0:
        raise ConfigError(f"{source}: no RX channel is enabled (rxChannelEn = 0)")
    if tx_mask == 0:
        raise ConfigError(f"{source}: no TX channel is enabled (txChannelEn = 0)")
    bad_range = check_chirp_range(frame.chirp_start_idx, frame.chirp_end_idx)
    if bad_range is not None:
        raise ConfigError(f"{source}: frame {bad_range}")
    chirp_tx: list[tuple[int, ...]] = []
    profile_ids: set[int] = set()
    for idx in range(frame.chirp_start_idx, frame.chirp_end_idx + 1):
        chirp = chirps.get(idx)
        if chirp is None:
            raise ConfigError(f"{source}: the frame uses chirp {idx}, but no chirp config defines it")
        if chirp.profile_id not in profiles:
            raise ConfigError(
                f"{source}: chirp {idx} refers to profile {chirp.profile_id}, which is not defined "
                f"(profiles: {sorted(profiles) or 'none'})"
            )
        if chirp.tx_mask == 0:
            raise ConfigError(f"{source}: chirp {idx} enables no TX (txEnable = 0)")
        if chirp.tx_mask & ~tx_mask:
            raise ConfigError(
                f"{source}: chirp {idx} transmits on TX mask 0x{chirp.tx_mask:X}, but the channel config "
                f"enables only 0x{tx_mask:X}"
            )
        profile_ids.add(chirp.profile_id)
        chirp_tx.append(mask_bits(chirp.tx_mask))
    if len(profile_ids) > 1:
        raise ConfigError(
            f"{source}: the frame mixes profiles {sorted(profile_ids)}; radlog needs one profile per frame"
        )
    profile = profiles[profile_ids.pop()]
    if adc_bits not in ADC_CODE_BY_BITS:
        raise ConfigError(f"{source}: unsupported ADC resolution {adc_bits} bits")
    if num_lanes <= 0:
        raise ConfigError(f"{source}: no LVDS lane is enabled")
    try:
        return RadarConfig(
            start_freq_hz=profile.start_freq_ghz * 1e9,
            freq_slope_hz_per_s=profile.freq_slope_mhz_per_us * 1e12,
            idle_time_s=profile.idle_time_us / 1e6,
            adc_start_time_s=profile.adc_start_time_us / 1e6,
            ramp_end_time_s=profile.ramp_end_time_us / 1e6,
            sample_rate_sps=profile.sample_rate_ksps * 1e3,
            num_adc_samples=profile.num_adc_samples,
            rx_channels=mask_bits(rx_mask),
            chirp_tx=tuple(chirp_tx),
            num_loops=frame.num_loops,
            num_frames=frame.num_frames,
            frame_period_s=frame.frame_period_ms / 1e3,
            adc_bits=adc_bits,
            complex_output=complex_output,
            iq_swap=iq_swap,
            channel_interleave=channel_interleave,
            num_lanes=num_lanes,
            device=device,
            antenna=antenna if antenna is not None else AntennaGeometry(),
        )
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from err


# Output helpers shared by the writers: TI units with a few decimals, as TI's tools write them.


def ghz(hz: float) -> float:
    """Hz -> GHz, rounded to 1 Hz precision."""
    return round(hz / 1e9, 9)


def mhz_per_us(hz_per_s: float) -> float:
    """Hz/s -> MHz/us, rounded to 1e-6 MHz/us."""
    return round(hz_per_s / 1e12, 6)


def usec(s: float) -> float:
    """s -> us, rounded to 1 ps."""
    return round(s * 1e6, 6)


def msec(s: float) -> float:
    """s -> ms, rounded to 1 ps."""
    return round(s * 1e3, 9)


def ksps(sps: float) -> float:
    """samples/s -> ksps, rounded to 1 mS/s."""
    return round(sps / 1e3, 6)


def number_text(x: float) -> str:
    """A number as TI writes it in a .cfg: integers without a decimal point, else shortest repr."""
    if float(x).is_integer():
        return str(int(x))
    return repr(float(x))


def load_radar_config(path: str | Path) -> tuple[RadarConfig, str]:
    """Load a TI radar configuration, choosing the parser from the file name.

    ``*.json`` (mmWave Studio, e.g. ``capture.mmwave.json``) -> :func:`load_mmwave_json`;
    ``*.cfg`` (mmWave SDK CLI) -> :func:`load_sdk_cfg`.

    Returns:
        ``(config, source_format)`` with source_format ``"mmwave-json"`` or ``"sdk-cfg"``.

    Raises:
        ConfigError: unknown suffix, missing file, or an invalid configuration.
    """
    from radlog.radar.mmwave_json import load_mmwave_json
    from radlog.radar.sdk_cfg import load_sdk_cfg

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".json":
        return load_mmwave_json(p), "mmwave-json"
    if suffix == ".cfg":
        return load_sdk_cfg(p), "sdk-cfg"
    raise ConfigError(f"{p}: unknown radar config format (expected *.mmwave.json or *.cfg)")


def find_radar_config(capture_dir: str | Path) -> Path | None:
    """The radar config file of a capture directory: ``*.mmwave.json`` first, else a single ``*.cfg``.

    Returns None when there is none.

    Raises:
        ConfigError: several candidates of the same kind (pass one with ``--config``).
    """
    d = Path(capture_dir)
    for pattern in ("*.mmwave.json", "*.cfg"):
        found = sorted(p for p in d.glob(pattern) if p.is_file())
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            names = ", ".join(p.name for p in found)
            raise ConfigError(f"{d}: several radar configs ({names}); choose one with --config")
    return None
