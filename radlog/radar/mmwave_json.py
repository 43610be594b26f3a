"""mmWave Studio JSON configuration files (``*.mmwave.json``, mmWave Studio 2.x/3.x).

The reader takes ``mmWaveDevices[0]`` (a list of one device, a single device object, or a file
that is the device object itself) and reads:

* ``rfConfig.rlChanCfg_t``: ``rxChannelEn``, ``txChannelEn`` (hex strings like ``"0xF"`` or ints);
* ``rfConfig.rlAdcOutCfg_t.fmt``: ``b2AdcBits`` (0/1/2 = 12/14/16 bit), ``b2AdcOutFmt``
  (0 real, 1 complex1x, 2 complex2x);
* ``rfConfig.rlProfiles[].rlProfileCfg_t``: ``profileId``, ``startFreqConst_GHz``,
  ``idleTimeConst_usec``, ``adcStartTimeConst_usec``, ``rampEndTime_usec``,
  ``freqSlopeConst_MHz_usec``, ``numAdcSamples``, ``digOutSampleRate`` (ksps);
* ``rfConfig.rlChirps[].rlChirpCfg_t``: ``chirpStartIdx``, ``chirpEndIdx``, ``profileId``, ``txEnable``;
* ``rfConfig.rlFrameCfg_t``: ``chirpStartIdx``, ``chirpEndIdx``, ``numLoops``, ``numFrames``,
  ``framePeriodicity_msec``;
* ``rawDataCaptureConfig.rlDevDataFmtCfg_t``: ``iqSwapSel`` (0 = I first), ``chInterleave``
  (0 = interleaved, 1 = non-interleaved); ``rawDataCaptureConfig.rlDevLaneEnable_t.laneEn``.

The antenna geometry is not part of TI's file; the AWR1843BOOST table is used unless the file
carries radlog's optional top-level ``"radlog": {"device": ..., "antenna": {...}}`` block (written
by :func:`write_mmwave_json` only for a non-default geometry).
"""

from __future__ import annotations

import json
import math
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from radlog import __version__
from radlog.errors import ConfigError
from radlog.radar.config import AntennaGeometry, RadarConfig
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
    usec,
)


class _Doc:
    """Typed access to JSON fields with errors that name the file and the field path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, what: str) -> ConfigError:
        return ConfigError(f"{self.source}: {where}: {what}")

    def obj(self, parent: Any, key: str, where: str, *, required: bool = True) -> dict[str, Any]:
        if not isinstance(parent, dict):
            raise self.fail(where, "expected an object")
        val = parent.get(key)
        if val is None:
            if required:
                raise self.fail(f"{where}.{key}", "missing")
            return {}
        if not isinstance(val, dict):
            raise self.fail(f"{where}.{key}", f"expected an object, got {type(val).__name__}")
        return val

    def array(self, parent: dict[str, Any], key: str, where: str, *, required: bool = True) -> list[Any]:
        val = parent.get(key)
        if val is None:
            if required:
                raise self.fail(f"{where}.{key}", "missing")
            return []
        if isinstance(val, dict):
            return [val]
        if not isinstance(val, list):
            raise self.fail(f"{where}.{key}", f"expected an array, got {type(val).__name__}")
        return val

    def integer(self, parent: dict[str, Any], key: str, where: str, default: int | None = None) -> int:
        val = parent.get(key)
        if val is None:
            if default is None:
                raise self.fail(f"{where}.{key}", "missing")
            return default
        if isinstance(val, bool):
            return int(val)
        if isinstance(val, int):
            return val
        if isinstance(val, float) and val.is_integer():
            return int(val)
        if isinstance(val, str):
            try:
                return int(val.strip(), 0)
            except ValueError:
                pass
        raise self.fail(f"{where}.{key}", f"expected an integer or hex string, got {val!r}")

    def number(self, parent: dict[str, Any], key: str, where: str) -> float:
        val = parent.get(key)
        if val is None:
            raise self.fail(f"{where}.{key}", "missing")
        if isinstance(val, bool):
            raise self.fail(f"{where}.{key}", f"expected a number, got {val!r}")
        if isinstance(val, (int, float)):
            out = float(val)
        elif isinstance(val, str):
            try:
                out = float(int(val, 0)) if val.strip().lower().startswith("0x") else float(val)
            except ValueError:
                raise self.fail(f"{where}.{key}", f"expected a number, got {val!r}") from None
        else:
            raise self.fail(f"{where}.{key}", f"expected a number, got {val!r}")
        if not math.isfinite(out):
            raise self.fail(f"{where}.{key}", f"not a finite number: {val!r}")
        return out


def _device_object(doc: _Doc, top: Any) -> tuple[dict[str, Any], str]:
    if not isinstance(top, dict):
        raise ConfigError(f"{doc.source}: expected a JSON object at the top level")
    if "mmWaveDevices" in top:
        devs = top["mmWaveDevices"]
        if isinstance(devs, dict):
            return devs, "mmWaveDevices"
        if not isinstance(devs, list) or not devs:
            raise ConfigError(f"{doc.source}: mmWaveDevices: expected a non-empty list of devices")
        if len(devs) > 1:
            raise ConfigError(
                f"{doc.source}: mmWaveDevices lists {len(devs)} devices (a cascade); radlog reads single-chip captures"
            )
        if not isinstance(devs[0], dict):
            raise ConfigError(f"{doc.source}: mmWaveDevices[0]: expected an object")
        return devs[0], "mmWaveDevices[0]"
    if "rfConfig" in top:
        return top, "(top)"
    raise ConfigError(f"{doc.source}: no mmWaveDevices (and no rfConfig): not an mmWave Studio JSON config")


def _antenna_extension(doc: _Doc, top: dict[str, Any]) -> tuple[AntennaGeometry | None, str | None]:
    ext = top.get("radlog")
    if not isinstance(ext, dict):
        return None, None
    device = ext.get("device") if isinstance(ext.get("device"), str) else None
    ant = ext.get("antenna")
    if ant is None:
        return None, device
    try:
        tx = tuple((float(p[0]), float(p[1]), float(p[2])) for p in ant["tx_positions"])
        rx = tuple((float(p[0]), float(p[1]), float(p[2])) for p in ant["rx_positions"])
        spacing = float(ant["spacing_m"])
    except (KeyError, TypeError, ValueError, IndexError) as err:
        raise doc.fail("radlog.antenna", f"malformed antenna table ({err})") from err
    return AntennaGeometry(tx_positions=tx, rx_positions=rx, spacing_m=spacing), device


def parse_mmwave_json(text: str, source: str) -> RadarConfig:
    """Parse the text of an mmWave Studio JSON config (``source`` names it in errors).

    Raises:
        ConfigError: invalid JSON, missing or contradictory fields.
    """
    try:
        top = json.loads(text)
    except json.JSONDecodeError as err:
        raise ConfigError(f"{source}: not valid JSON ({err.msg} at line {err.lineno} column {err.colno})") from err
    doc = _Doc(source)
    dev, where = _device_object(doc, top)
    rf = doc.obj(dev, "rfConfig", where)
    rfw = f"{where}.rfConfig"

    waveform = rf.get("waveformType")
    if waveform is not None and waveform != "legacyFrameChirp":
        raise doc.fail(f"{rfw}.waveformType", f"{waveform!r} is not supported (only legacyFrameChirp)")

    chan = doc.obj(rf, "rlChanCfg_t", rfw)
    rx_mask = doc.integer(chan, "rxChannelEn", f"{rfw}.rlChanCfg_t")
    tx_mask = doc.integer(chan, "txChannelEn", f"{rfw}.rlChanCfg_t")

    adc_out = doc.obj(rf, "rlAdcOutCfg_t", rfw, required=False)
    fmt_obj = adc_out.get("fmt")
    fmt: dict[str, Any] = fmt_obj if isinstance(fmt_obj, dict) else adc_out  # some tools flatten "fmt"
    aw = f"{rfw}.rlAdcOutCfg_t.fmt"
    bits_code = doc.integer(fmt, "b2AdcBits", aw, default=2)
    if bits_code not in ADC_BITS_BY_CODE:
        raise doc.fail(f"{aw}.b2AdcBits", f"unknown code {bits_code} (0, 1, 2 = 12, 14, 16 bits)")
    out_fmt = doc.integer(fmt, "b2AdcOutFmt", aw, default=1)
    if out_fmt not in (0, 1, 2):
        raise doc.fail(f"{aw}.b2AdcOutFmt", f"unknown code {out_fmt} (0 real, 1 complex1x, 2 complex2x)")

    profiles: dict[int, ProfileParams] = {}
    for i, entry in enumerate(doc.array(rf, "rlProfiles", rfw)):
        pw = f"{rfw}.rlProfiles[{i}].rlProfileCfg_t"
        p = doc.obj(entry, "rlProfileCfg_t", f"{rfw}.rlProfiles[{i}]")
        pid = doc.integer(p, "profileId", pw)
        if pid in profiles:
            raise doc.fail(pw, f"profile {pid} is defined twice")
        profiles[pid] = ProfileParams(
            profile_id=pid,
            start_freq_ghz=doc.number(p, "startFreqConst_GHz", pw),
            idle_time_us=doc.number(p, "idleTimeConst_usec", pw),
            adc_start_time_us=doc.number(p, "adcStartTimeConst_usec", pw),
            ramp_end_time_us=doc.number(p, "rampEndTime_usec", pw),
            freq_slope_mhz_per_us=doc.number(p, "freqSlopeConst_MHz_usec", pw),
            num_adc_samples=doc.integer(p, "numAdcSamples", pw),
            sample_rate_ksps=doc.number(p, "digOutSampleRate", pw),
        )

    chirps: dict[int, ChirpParams] = {}
    for i, entry in enumerate(doc.array(rf, "rlChirps", rfw)):
        cw = f"{rfw}.rlChirps[{i}].rlChirpCfg_t"
        c = doc.obj(entry, "rlChirpCfg_t", f"{rfw}.rlChirps[{i}]")
        start = doc.integer(c, "chirpStartIdx", cw)
        end = doc.integer(c, "chirpEndIdx", cw)
        bad_range = check_chirp_range(start, end)
        if bad_range is not None:
            raise doc.fail(cw, bad_range)
        params = ChirpParams(profile_id=doc.integer(c, "profileId", cw), tx_mask=doc.integer(c, "txEnable", cw))
        for idx in range(start, end + 1):
            if idx in chirps and chirps[idx] != params:
                raise doc.fail(cw, f"chirp {idx} is defined twice with different settings")
            chirps[idx] = params

    fr = doc.obj(rf, "rlFrameCfg_t", rfw)
    fw = f"{rfw}.rlFrameCfg_t"
    frame = FrameParams(
        chirp_start_idx=doc.integer(fr, "chirpStartIdx", fw),
        chirp_end_idx=doc.integer(fr, "chirpEndIdx", fw),
        num_loops=doc.integer(fr, "numLoops", fw),
        num_frames=doc.integer(fr, "numFrames", fw),
        frame_period_ms=doc.number(fr, "framePeriodicity_msec", fw),
    )

    raw = doc.obj(dev, "rawDataCaptureConfig", where, required=False)
    rw = f"{where}.rawDataCaptureConfig"
    dfmt = doc.obj(raw, "rlDevDataFmtCfg_t", rw, required=False)
    iq_swap_sel = doc.integer(dfmt, "iqSwapSel", f"{rw}.rlDevDataFmtCfg_t", default=0)
    ch_interleave = doc.integer(dfmt, "chInterleave", f"{rw}.rlDevDataFmtCfg_t", default=1)
    if iq_swap_sel not in (0, 1):
        raise doc.fail(f"{rw}.rlDevDataFmtCfg_t.iqSwapSel", f"must be 0 or 1, got {iq_swap_sel}")
    if ch_interleave not in (0, 1):
        raise doc.fail(f"{rw}.rlDevDataFmtCfg_t.chInterleave", f"must be 0 or 1, got {ch_interleave}")
    lanes = doc.obj(raw, "rlDevLaneEnable_t", rw, required=False)
    lane_mask = doc.integer(lanes, "laneEn", f"{rw}.rlDevLaneEnable_t", default=0x3)

    antenna, device = _antenna_extension(doc, top)
    return build_radar_config(
        source,
        rx_mask=rx_mask,
        tx_mask=tx_mask,
        profiles=profiles,
        chirps=chirps,
        frame=frame,
        adc_bits=ADC_BITS_BY_CODE[bits_code],
        complex_output=out_fmt != 0,
        iq_swap=iq_swap_sel == 1,
        channel_interleave=ch_interleave == 0,
        num_lanes=bin(lane_mask).count("1"),
        device=device or "AWR1843",
        antenna=antenna,
    )


def load_mmwave_json(path: str | Path) -> RadarConfig:
    """Read an mmWave Studio JSON config (``*.mmwave.json``) into a :class:`RadarConfig`.

    Raises:
        ConfigError: unreadable file, invalid JSON, missing or contradictory fields (naming the file).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise ConfigError(f"{p}: radar config does not exist") from err
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot read radar config ({err})") from err
    return parse_mmwave_json(text, str(p))


def _hex(x: int) -> str:
    return f"0x{x:X}"


def mmwave_json_dict(cfg: RadarConfig, *, created_on: datetime | None = None) -> dict[str, Any]:
    """The complete mmWave Studio JSON document for ``cfg``, as mmWave Studio 2.x/3.x lays it out."""
    created = (created_on or datetime.now(timezone.utc)).isoformat(timespec="milliseconds")
    tx_all = sorted({t for c in cfg.chirp_tx for t in c})
    tx_mask = bits_mask(tx_all)
    rx_mask = bits_mask(list(cfg.rx_channels))
    n_chirps = cfg.num_chirps_per_loop
    chirps = [
        {
            "rlChirpCfg_t": {
                "chirpStartIdx": i,
                "chirpEndIdx": i,
                "profileId": 0,
                "startFreqVar_MHz": 0.0,
                "freqSlopeVar_KHz_usec": 0.0,
                "idleTimeVar_usec": 0.0,
                "adcStartTimeVar_usec": 0.0,
                "txEnable": _hex(bits_mask(list(tx))),
            }
        }
        for i, tx in enumerate(cfg.chirp_tx)
    ]
    sampled_bw_mhz = cfg.sampled_bandwidth_hz / 1e6
    device: dict[str, Any] = {
        "mmWaveDeviceId": 0,
        "rfConfig": {
            "waveformType": "legacyFrameChirp",
            "MIMOScheme": "TDM" if n_chirps > 1 else "SISO",
            "rlCalibrationDataFile": "",
            "rlChanCfg_t": {
                "rxChannelEn": _hex(rx_mask),
                "txChannelEn": _hex(tx_mask),
                "cascading": 0,
                "cascadingPinoutCfg": "0x0",
            },
            "rlAdcOutCfg_t": {
                "fmt": {
                    "b2AdcBits": ADC_CODE_BY_BITS[cfg.adc_bits],
                    "b8FullScaleReducFctr": 0,
                    "b2AdcOutFmt": 1 if cfg.complex_output else 0,
                }
            },
            "rlLowPowerModeCfg_t": {"lpAdcMode": 0},
            "rlProfiles": [
                {
                    "rlProfileCfg_t": {
                        "profileId": 0,
                        "pfVcoSelect": "0x0",
                        "pfCalLutUpdate": "0x0",
                        "startFreqConst_GHz": ghz(cfg.start_freq_hz),
                        "idleTimeConst_usec": usec(cfg.idle_time_s),
                        "adcStartTimeConst_usec": usec(cfg.adc_start_time_s),
                        "rampEndTime_usec": usec(cfg.ramp_end_time_s),
                        "txOutPowerBackoffCode": "0x0",
                        "txPhaseShifter": "0x0",
                        "freqSlopeConst_MHz_usec": mhz_per_us(cfg.freq_slope_hz_per_s),
                        "txStartTime_usec": 0.0,
                        "numAdcSamples": cfg.num_adc_samples,
                        "digOutSampleRate": ksps(cfg.sample_rate_sps),
                        "hpfCornerFreq1": 0,
                        "hpfCornerFreq2": 0,
                        "rxGain_dB": "0x1E",
                    }
                }
            ],
            "rlChirps": chirps,
            "rlRfInitCalConf_t": {"calibEnMask": "0x1FF0"},
            "rlFrameCfg_t": {
                "chirpEndIdx": n_chirps - 1,
                "chirpStartIdx": 0,
                "numLoops": cfg.num_loops,
                "numFrames": cfg.num_frames,
                "framePeriodicity_msec": msec(cfg.frame_period_s),
                "triggerSelect": 1,
                "frameTriggerDelay": 0.0,
            },
            "rlBpmChirps": [],
            "rlRfMiscConf_t": {"miscCtl": "0x1"},
            "rlRfPhaseShiftCfgs": [],
            "rlRfProgFiltConfs": [],
            "rlRfLdoBypassCfg_t": {"ldoBypassEnable": 0, "supplyMonIrDrop": 0, "ioSupplyIndicator": 0},
            "rlLoopbackBursts": [],
            "rlDynChirpCfgs": [],
            "rlDynPerChirpPhShftCfgs": [],
        },
        "rawDataCaptureConfig": {
            "rlDevDataFmtCfg_t": {
                "iqSwapSel": 1 if cfg.iq_swap else 0,
                "chInterleave": 0 if cfg.channel_interleave else 1,
            },
            "rlDevDataPathCfg_t": {
                "intfSel": 1,
                "transferFmtPkt0": "0x1",
                "transferFmtPkt1": "0x0",
                "cqConfig": 2,
                "cq0TransSize": 64,
                "cq1TransSize": 64,
                "cq2TransSize": 64,
            },
            "rlDevDataPathClkCfg_t": {"laneClkCfg": 1, "dataRate_Mbps": 600},
            "rlDevHsiClk_t": {"hsiClk": "0x9"},
            "rlDevLaneEnable_t": {"laneEn": _hex((1 << cfg.num_lanes) - 1)},
            "rlDevLvdsLaneCfg_t": {"laneFmtMap": 0, "laneParamCfg": "0x1"},
        },
        "monitoringConfig": {},
    }
    doc: dict[str, Any] = {
        "configGenerator": {
            "createdBy": f"radlog {__version__}",
            "createdOn": created,
            "isConfigIntermediate": 1,
        },
        "currentVersion": {
            "jsonCfgVersion": {"major": 0, "minor": 4, "patch": 0},
            "DFPVersion": {"major": 1, "minor": 2, "patch": 0},
            "SDKVersion": {"major": 3, "minor": 0, "patch": 0},
            "mmwavelinkVersion": {"major": 1, "minor": 2, "patch": 0},
        },
        "lastBackwardCompatibleVersion": {
            "DFPVersion": {"major": 1, "minor": 1, "patch": 0},
            "SDKVersion": {"major": 2, "minor": 0, "patch": 0},
            "mmwavelinkVersion": {"major": 1, "minor": 1, "patch": 0},
        },
        "regulatoryRestrictions": {
            "frequencyRangeBegin_GHz": 76,
            "frequencyRangeEnd_GHz": 81,
            "maxBandwidthAllowed_MHz": 4000,
            "maxTransmitPowerAllowed_dBm": 12,
        },
        "systemConfig": {
            "summary": f"{cfg.device}: {n_chirps} TX slot(s) x {cfg.num_rx} RX, {cfg.num_adc_samples} samples, "
            f"{cfg.num_loops} loops, {sampled_bw_mhz:.1f} MHz sampled bandwidth",
            "sceneParameters": {
                "ambientTemperature_degC": 20,
                "maxDetectableRange_m": round(cfg.max_range_m, 3),
                "rangeResolution_cm": round(cfg.range_resolution_m * 100, 3),
                "maxVelocity_kmph": round(cfg.max_velocity_mps * 3.6, 3),
                "velocityResolution_kmph": round(cfg.velocity_resolution_mps * 3.6, 3),
                "measurementRate": round(1.0 / cfg.frame_period_s, 3),
                "typicalDetectedObjectRCS": 1.0,
            },
        },
        "mmWaveDevices": [device],
        "processingChainConfig": {
            "detectionChain": {
                "name": "TI_GenericChain",
                "detectionLoss": 1,
                "systemLoss": 1,
                "implementationMargin": 2,
                "detectionSNR": 12,
                "theoreticalRxAntennaGain": 9,
                "theoreticalTxAntennaGain": 9,
            }
        },
    }
    if cfg.antenna != AntennaGeometry() or cfg.device != "AWR1843":
        doc["radlog"] = {
            "device": cfg.device,
            "antenna": {
                "tx_positions": [list(p) for p in cfg.antenna.tx_positions],
                "rx_positions": [list(p) for p in cfg.antenna.rx_positions],
                "spacing_m": cfg.antenna.spacing_m,
            },
        }
    return doc


def write_mmwave_json(path: str | Path, cfg: RadarConfig) -> None:
    """Write ``cfg`` as a complete mmWave Studio JSON config file (2-space indent, as Studio does).

    The chirp table has one entry per TX slot of the loop (``chirp_tx``), profile 0 for all.
    """
    Path(path).write_text(json.dumps(mmwave_json_dict(cfg), indent=2) + "\n", encoding="utf-8")
