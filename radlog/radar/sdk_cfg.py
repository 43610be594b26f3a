"""mmWave SDK CLI configuration files (``*.cfg``, as the mmWave demo / Visualizer reads them).

One command per line, arguments separated by blanks, ``%`` starts a comment.  The commands that
shape the raw data are read:

* ``dfeDataOutputMode 1`` (frame mode; 3 = advanced frame is refused);
* ``channelCfg rxMask txMask cascading``;
* ``adcCfg numADCBits adcOutputFmt`` (0/1/2 = 12/14/16 bit; 0 real, 1 complex1x, 2 complex2x);
* ``adcbufCfg subFrameIdx adcOutputFmt SampleSwap ChanInterleave ChirpThreshold`` (adcOutputFmt
  0 complex, 1 real; SampleSwap 1 = Q in the lower half = Q first; ChanInterleave 0 = interleaved);
* ``profileCfg`` (14 args), ``chirpCfg`` (8 args), ``frameCfg`` (7 args).

Every other command of the SDK 2.x/3.x demos is recognised (arity checked) and ignored.  Unknown
commands and wrong arity are a :class:`ConfigError` naming ``file:line``.
"""

from __future__ import annotations

import math
from pathlib import Path

from radlog import __version__
from radlog.errors import ConfigError
from radlog.radar.config import RadarConfig
from radlog.radar.formats import (
    ADC_BITS_BY_CODE,
    ADC_CODE_BY_BITS,
    ChirpParams,
    FrameParams,
    ProfileParams,
    bits_mask,
    build_radar_config,
    check_chirp_range,
    ghz,
    ksps,
    mhz_per_us,
    msec,
    number_text,
    usec,
)

#: Known commands and their allowed argument counts (None: any count).  Read commands included.
_ARITY: dict[str, set[int] | None] = {
    "sensorStop": {0},
    "sensorStart": {0, 1},
    "flushCfg": {0},
    "dfeDataOutputMode": {1},
    "channelCfg": {3},
    "adcCfg": {2},
    "adcbufCfg": {4, 5},
    "profileCfg": {14},
    "chirpCfg": {8},
    "frameCfg": {7},
    "advFrameCfg": {5},
    "subFrameCfg": {10},
    "lowPower": {2},
    "guiMonitor": {7},
    "cfarCfg": {8, 9},
    "cfarFovCfg": {4},
    "multiObjBeamForming": {3},
    "calibDcRangeSig": {5},
    "clutterRemoval": {2},
    "extendedMaxVelocity": {2},
    "bpmCfg": {4},
    "lvdsStreamCfg": {4},
    "compRangeBiasAndRxChanPhase": None,
    "measureRangeBiasAndRxChanPhase": {3},
    "CQRxSatMonitor": {5},
    "CQSigImgMonitor": {3},
    "analogMonitor": {2},
    "aoaFovCfg": {5},
    "calibData": {3},
    "nearFieldCfg": {4},
    "idlePowerCycle": {7, 8},
    "antGeometry0": None,
    "antGeometry1": None,
    "antPhaseRot": None,
    "fovCfg": {3},
    "staticBoundaryBox": {6},
    "boundaryBox": {6},
    "sensorPosition": {3},
    "gatingParam": {5},
    "stateParam": {6},
    "allocationParam": {6},
    "maxAcceleration": {3},
    "trackingCfg": {6, 7, 8},
    "presenceBoundaryBox": {6},
    "dynamicRACfarCfg": {11},
    "staticRACfarCfg": {11},
    "dynamicRangeAngleCfg": {4},
    "dynamic2DAngleCfg": {8},
    "staticRangeAngleCfg": {3},
    "mmWaveExtensionCfg": None,
}


def _fail(source: str, line_no: int, what: str) -> ConfigError:
    return ConfigError(f"{source}:{line_no}: {what}")


def parse_sdk_cfg(text: str, source: str) -> RadarConfig:
    """Parse the text of an SDK CLI ``.cfg`` (``source`` names it in errors).

    Raises:
        ConfigError: unknown command, wrong arity, a bad number, or missing/contradictory settings.
    """
    profiles: dict[int, ProfileParams] = {}
    chirps: dict[int, ChirpParams] = {}
    frame: FrameParams | None = None
    chan: tuple[int, int, int] | None = None
    adc_cfg: tuple[int, int] | None = None
    adcbuf: tuple[int, int, int] | None = None  # (adcOutputFmt, SampleSwap, ChanInterleave)
    output_mode: int | None = None

    for line_no, raw_line in enumerate(text.splitlines(), start=1):
        line = raw_line.split("%", 1)[0].strip()
        if not line:
            continue
        cmd, *args = line.split()
        if cmd not in _ARITY:
            raise _fail(source, line_no, f"unknown command {cmd!r}")
        allowed = _ARITY[cmd]
        if allowed is not None and len(args) not in allowed:
            want = " or ".join(str(n) for n in sorted(allowed))
            raise _fail(source, line_no, f"{cmd} takes {want} arguments, got {len(args)}")

        def num(i: int, name: str, line_no: int = line_no, args: list[str] = args, cmd: str = cmd) -> float:
            try:
                value = float(args[i])
            except ValueError:
                raise _fail(source, line_no, f"{cmd} {name}: not a number: {args[i]!r}") from None
            if not math.isfinite(value):
                raise _fail(source, line_no, f"{cmd} {name}: not a finite number: {args[i]!r}")
            return value

        def integer(i: int, name: str, line_no: int = line_no, args: list[str] = args, cmd: str = cmd) -> int:
            try:
                return int(args[i], 0)
            except ValueError:
                try:
                    f = float(args[i])
                except ValueError:
                    f = float("nan")
                if f.is_integer():
                    return int(f)
                raise _fail(source, line_no, f"{cmd} {name}: not an integer: {args[i]!r}") from None

        if cmd == "dfeDataOutputMode":
            output_mode = integer(0, "modeType")
            if output_mode != 1:
                raise _fail(source, line_no, f"dfeDataOutputMode {output_mode} is not supported (only 1, frame mode)")
        elif cmd in ("advFrameCfg", "subFrameCfg"):
            raise _fail(source, line_no, f"{cmd}: advanced frame configurations are not supported")
        elif cmd == "channelCfg":
            chan = (integer(0, "rxChannelEn"), integer(1, "txChannelEn"), integer(2, "cascading"))
            if chan[2] != 0:
                raise _fail(source, line_no, f"channelCfg cascading {chan[2]}: cascaded devices are not supported")
        elif cmd == "adcCfg":
            adc_cfg = (integer(0, "numADCBits"), integer(1, "adcOutputFmt"))
            if adc_cfg[0] not in ADC_BITS_BY_CODE:
                raise _fail(source, line_no, f"adcCfg numADCBits {adc_cfg[0]}: expected 0, 1 or 2")
            if adc_cfg[1] not in (0, 1, 2):
                raise _fail(source, line_no, f"adcCfg adcOutputFmt {adc_cfg[1]}: expected 0, 1 or 2")
        elif cmd == "adcbufCfg":
            off = 1 if len(args) == 5 else 0  # SDK 1.x had no subFrameIdx
            vals = (integer(off, "adcOutputFmt"), integer(off + 1, "SampleSwap"), integer(off + 2, "ChanInterleave"))
            for name, v in zip(("adcOutputFmt", "SampleSwap", "ChanInterleave"), vals, strict=True):
                if v not in (0, 1):
                    raise _fail(source, line_no, f"adcbufCfg {name} {v}: expected 0 or 1")
            adcbuf = vals
        elif cmd == "profileCfg":
            pid = integer(0, "profileId")
            if pid in profiles:
                raise _fail(source, line_no, f"profileCfg: profile {pid} is defined twice")
            profiles[pid] = ProfileParams(
                profile_id=pid,
                start_freq_ghz=num(1, "startFreq"),
                idle_time_us=num(2, "idleTime"),
                adc_start_time_us=num(3, "adcStartTime"),
                ramp_end_time_us=num(4, "rampEndTime"),
                freq_slope_mhz_per_us=num(7, "freqSlopeConst"),
                num_adc_samples=integer(9, "numAdcSamples"),
                sample_rate_ksps=num(10, "digOutSampleRate"),
            )
        elif cmd == "chirpCfg":
            start, end = integer(0, "startIdx"), integer(1, "endIdx")
            bad_range = check_chirp_range(start, end)
            if bad_range is not None:
                raise _fail(source, line_no, f"chirpCfg: {bad_range}")
            params = ChirpParams(profile_id=integer(2, "profileId"), tx_mask=integer(7, "txEnable"))
            for idx in range(start, end + 1):
                if idx in chirps and chirps[idx] != params:
                    raise _fail(source, line_no, f"chirpCfg: chirp {idx} is defined twice with different settings")
                chirps[idx] = params
        elif cmd == "frameCfg":
            frame = FrameParams(
                chirp_start_idx=integer(0, "chirpStartIdx"),
                chirp_end_idx=integer(1, "chirpEndIdx"),
                num_loops=integer(2, "numLoops"),
                num_frames=integer(3, "numFrames"),
                frame_period_ms=num(4, "framePeriodicity"),
            )

    if chan is None or frame is None or not profiles or not chirps:
        missing = [
            name
            for name, present in (
                ("channelCfg", chan is not None),
                ("profileCfg", bool(profiles)),
                ("chirpCfg", bool(chirps)),
                ("frameCfg", frame is not None),
            )
            if not present
        ]
        raise ConfigError(f"{source}: missing {', '.join(missing)}")

    bits = ADC_BITS_BY_CODE[adc_cfg[0]] if adc_cfg else 16
    complex_output = adc_cfg[1] != 0 if adc_cfg else True
    iq_swap = False
    interleave = False
    if adcbuf is not None:
        if (adcbuf[0] == 0) != complex_output:
            raise ConfigError(
                f"{source}: adcCfg says {'complex' if complex_output else 'real'} output, "
                f"adcbufCfg says {'complex' if adcbuf[0] == 0 else 'real'}"
            )
        iq_swap = adcbuf[1] == 1
        interleave = adcbuf[2] == 0
    return build_radar_config(
        source,
        rx_mask=chan[0],
        tx_mask=chan[1],
        profiles=profiles,
        chirps=chirps,
        frame=frame,
        adc_bits=bits,
        complex_output=complex_output,
        iq_swap=iq_swap,
        channel_interleave=interleave,
        num_lanes=2,
    )


def load_sdk_cfg(path: str | Path) -> RadarConfig:
    """Read an mmWave SDK CLI ``.cfg`` into a :class:`RadarConfig` (2 LVDS lanes, AWR1843BOOST antenna table).

    Raises:
        ConfigError: unreadable file, unknown command, wrong arity, missing or contradictory settings.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig", errors="strict")
    except FileNotFoundError as err:
        raise ConfigError(f"{p}: radar config does not exist") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot read radar config ({err})") from err
    return parse_sdk_cfg(text, str(p))


def sdk_cfg_text(cfg: RadarConfig) -> str:
    """The ``.cfg`` text for ``cfg``, laid out like the SDK demo profiles (``%`` header comments)."""
    n = number_text
    tx_all = sorted({t for c in cfg.chirp_tx for t in c})
    lines = [
        f"% radlog {__version__}: {cfg.device}, {cfg.num_chirps_per_loop} TX slot(s) x {cfg.num_rx} RX",
        f"% range resolution {cfg.range_resolution_m:.4f} m, max range {cfg.max_range_m:.2f} m, "
        f"max velocity {cfg.max_velocity_mps:.3f} m/s, velocity resolution {cfg.velocity_resolution_mps:.4f} m/s",
        "sensorStop",
        "flushCfg",
        "dfeDataOutputMode 1",
        f"channelCfg {bits_mask(list(cfg.rx_channels))} {bits_mask(tx_all)} 0",
        f"adcCfg {ADC_CODE_BY_BITS[cfg.adc_bits]} {1 if cfg.complex_output else 0}",
        f"adcbufCfg -1 {0 if cfg.complex_output else 1} {1 if cfg.iq_swap else 0} "
        f"{0 if cfg.channel_interleave else 1} 1",
        "profileCfg 0 "
        + " ".join(
            [
                n(ghz(cfg.start_freq_hz)),
                n(usec(cfg.idle_time_s)),
                n(usec(cfg.adc_start_time_s)),
                n(usec(cfg.ramp_end_time_s)),
                "0",
                "0",
                n(mhz_per_us(cfg.freq_slope_hz_per_s)),
                "1",
                str(cfg.num_adc_samples),
                n(ksps(cfg.sample_rate_sps)),
                "0",
                "0",
                "30",
            ]
        ),
    ]
    for i, tx in enumerate(cfg.chirp_tx):
        lines.append(f"chirpCfg {i} {i} 0 0 0 0 0 {bits_mask(list(tx))}")
    lines += [
        f"frameCfg 0 {cfg.num_chirps_per_loop - 1} {cfg.num_loops} {cfg.num_frames} {n(msec(cfg.frame_period_s))} 1 0",
        "lowPower 0 0",
        "guiMonitor -1 1 1 0 0 0 1",
        "cfarCfg -1 0 2 8 4 3 0 15 1",
        "cfarCfg -1 1 0 4 2 3 1 15 1",
        "multiObjBeamForming -1 1 0.5",
        "clutterRemoval -1 0",
        "calibDcRangeSig -1 0 -5 8 256",
        "extendedMaxVelocity -1 0",
        "lvdsStreamCfg -1 0 1 0",
        "compRangeBiasAndRxChanPhase 0.0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0 1 0",
        "measureRangeBiasAndRxChanPhase 0 1.5 0.2",
        "CQRxSatMonitor 0 3 5 121 0",
        "CQSigImgMonitor 0 127 4",
        "analogMonitor 0 0",
        "aoaFovCfg -1 -90 90 -90 90",
        "cfarFovCfg -1 0 0 25.00",
        "cfarFovCfg -1 1 -5 5.00",
        "calibData 0 0 0",
        "sensorStart",
    ]
    return "\n".join(lines) + "\n"


def write_sdk_cfg(path: str | Path, cfg: RadarConfig) -> None:
    """Write ``cfg`` as an mmWave SDK CLI ``.cfg`` file (the antenna table is not part of this format)."""
    Path(path).write_text(sdk_cfg_text(cfg), encoding="utf-8")
