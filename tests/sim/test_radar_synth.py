"""Radar IF synthesis: physics against an exact reference and the RAD chain."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _testload import load_helper

from radlog.radar.config import awr1843_default_config
from radlog.radar.dsp import RadParams, RadProcessor, peak_index
from radlog.sim.radar_synth import (
    NoiseBank,
    RadarSynthConfig,
    RadarSynthesizer,
    point_path,
    quantize_iq,
    synthesize_frame,
)
from radlog.sim.scenarios import ScenarioConfig, build_world

_PT = Path(__file__).resolve().parents[1] / "radar" / "pointtarget.py"

#: no IF filters, no pattern roll-off: to compare phases with the exact reference
_FLAT = RadarSynthConfig(highpass_hz=1e-3, lowpass_fraction=1e6, az_pattern_exponent=0.0, el_pattern_exponent=0.0)


def _small_cfg():  # type: ignore[no-untyped-def]
    return replace(awr1843_default_config(), num_loops=16, num_adc_samples=64, ramp_end_time_s=34e-6,
                   sample_rate_sps=2.5e6)  # fmt: skip


def _pointtarget():  # type: ignore[no-untyped-def]
    if not _PT.is_file():
        pytest.skip("exact point-target reference (tests/radar/pointtarget.py) not present")
    return load_helper("radlog_tests_pointtarget", "radar/pointtarget.py")


@pytest.mark.parametrize(
    ("pos", "vel"),
    [((2.0, 9.0, 0.3), (0.0, -4.0, 0.0)), ((-3.0, 5.0, -0.4), (1.5, 2.0, 0.2)), ((0.5, 14.0, 0.0), (0.0, 0.0, 0.0))],
)
def test_fast_synthesis_matches_exact_signal_model(pos: tuple, vel: tuple) -> None:
    """The matmul synthesis equals DESIGN.md's model evaluated sample by sample (up to its documented
    approximation: the beat frequency frozen at the frame's middle)."""
    pt = _pointtarget()
    cfg = _small_cfg()
    t_ref = cfg.active_frame_time_s / 2
    p_ref = np.asarray(pos) + np.asarray(vel) * t_ref
    ours = synthesize_frame(cfg, point_path(p_ref, vel, 1.0), _FLAT, t_ref_s=t_ref).astype(np.complex128)
    exact = pt.synthesize(cfg, [pt.PointTarget(position_m=pos, velocity_mps=vel, amplitude=1.0)])
    corr = abs(np.vdot(exact, ours)) / (np.linalg.norm(exact) * np.linalg.norm(ours))
    assert corr > 0.998
    # the phase at every chirp/antenna is exact: compare the first sample of each chirp
    d = np.angle(ours[..., 0] * np.conj(exact[..., 0]))
    d -= np.angle(np.mean(np.exp(1j * d)))
    assert np.abs(np.angle(np.exp(1j * d))).max() < 0.02


@pytest.mark.parametrize(
    ("range_m", "az_deg", "v_mps"), [(6.0, 0.0, 0.0), (11.3, 25.0, -2.7), (17.0, -35.0, 3.9), (3.2, 10.0, 1.1)]
)
def test_point_scatterer_rad_peak_at_true_range_velocity_angle(range_m: float, az_deg: float, v_mps: float) -> None:
    cfg = awr1843_default_config()
    az = math.radians(az_deg)
    u = np.array([math.sin(az), math.cos(az), 0.0])
    synth = RadarSynthConfig()
    t_ref = cfg.active_frame_time_s / 2
    sig = synthesize_frame(cfg, point_path(range_m * u, v_mps * u, 300.0 * range_m**2 / 4.0), synth, t_ref_s=t_ref)
    rng = np.random.default_rng(1)
    iq = quantize_iq(sig, synth.noise_std_counts, noise=NoiseBank(rng, 1 << 20).draw(sig.size * 2, rng))
    x = iq[..., 0].astype(np.float32) + 1j * iq[..., 1].astype(np.float32)
    proc = RadProcessor(cfg, RadParams())
    res = proc.process(x)
    k, a, d = peak_index(res.cube[0])
    ax = proc.axes
    assert abs(ax.range_m[k] - range_m) <= cfg.range_resolution_m
    assert abs(ax.velocity_mps[d] - v_mps) <= cfg.velocity_resolution_mps
    assert abs(ax.azimuth_sin[a] - math.sin(az)) <= 2.0 / proc.num_azimuth_bins


def test_elevation_comes_from_the_elevated_tx() -> None:
    cfg = awr1843_default_config()
    proc = RadProcessor(cfg, RadParams(elevation="cell"))
    for el_deg in (-12.0, 8.0):
        el = math.radians(el_deg)
        u = np.array([0.2 * math.cos(el), math.sqrt(1 - 0.04) * math.cos(el), math.sin(el)])
        sig = synthesize_frame(cfg, point_path(8.0 * u, np.zeros(3), 500.0), RadarSynthConfig(el_pattern_exponent=0.0))
        res = proc.process(sig)
        k, a, d = peak_index(res.cube[0])
        assert float(res.elevation_rad[0, k, a, d]) == pytest.approx(el, abs=0.03)
    # a planar array (no elevated TX) carries no elevation: identical signals for +-el
    flat_ant = replace(cfg.antenna, tx_positions=((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (4.0, 0.0, 0.0)))
    flat = replace(cfg, antenna=flat_ant)
    up = synthesize_frame(flat, point_path((1.0, 8.0, 1.0), np.zeros(3), 1.0), _FLAT)
    down = synthesize_frame(flat, point_path((1.0, 8.0, -1.0), np.zeros(3), 1.0), _FLAT)
    np.testing.assert_allclose(up, down, atol=1e-5)


def test_amplitude_follows_radar_equation_and_pattern() -> None:
    cfg = _small_cfg()
    synth = RadarSynthConfig(highpass_hz=1e-3, lowpass_fraction=1e6)  # IF filters off: range law alone

    def peak(p: tuple[float, float, float]) -> float:
        s = synthesize_frame(cfg, point_path(p, np.zeros(3), 1.0), synth)
        return float(np.abs(s).mean())

    assert peak((0.0, 10.0, 0.0)) / peak((0.0, 5.0, 0.0)) == pytest.approx(0.25, rel=0.02)  # range^-2
    off = 50.0
    side = peak((10 * math.sin(math.radians(off)), 10 * math.cos(math.radians(off)), 0.0))
    assert side / peak((0.0, 10.0, 0.0)) == pytest.approx(0.5, rel=0.05)  # two-way -6 dB at +-50 deg
    assert peak((0.0, -5.0, 0.0)) == 0.0  # nothing behind the radar


def test_quantisation_clips_and_noise_has_the_set_level() -> None:
    rng = np.random.default_rng(0)
    big = np.full((4, 256), 1e6 * (1 - 1j), dtype=np.complex64)
    iq = quantize_iq(big, 0.0)
    assert iq.dtype == np.int16 and iq[..., 0].min() == 32767 and iq[..., 1].max() == -32767
    assert quantize_iq(big, 0.0, adc_bits=12)[..., 0].max() == 2047
    zero = np.zeros((64, 3, 4, 256), dtype=np.complex64)
    bank = NoiseBank(rng, 1 << 20)
    n = quantize_iq(zero, 8.0, noise=bank.draw(zero.size * 2, rng)).astype(np.float64)
    assert n.std() == pytest.approx(8.0, rel=0.02)
    assert abs(n.mean()) < 0.1
    a, b = bank.draw(10000, rng), bank.draw(10000, rng)
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.05


def test_world_frames_deterministic_and_show_movers() -> None:
    cfg = _small_cfg()
    w = build_world(ScenarioConfig(seed=4, duration_s=6.0))
    a = RadarSynthesizer(cfg, w, RadarSynthConfig(), seed=4)
    b = RadarSynthesizer(cfg, w, RadarSynthConfig(), seed=4)
    c = RadarSynthesizer(cfg, w, RadarSynthConfig(), seed=5)
    fa, fb, fc = a.frame_iq(5.0), b.frame_iq(5.0), c.frame_iq(5.0)
    np.testing.assert_array_equal(fa, fb)
    assert not np.array_equal(fa, fc)
    paths = a.frame_paths(5.0)
    ids = set(paths.object_id.tolist())
    assert {1, 2} <= ids and -1 in ids  # person, car, ground clutter
    car = paths.object_id == 2
    assert car.sum() >= 6  # several scattering centres: glints, corners, wheels
    person = paths.object_id == 1
    v_r = np.sum(paths.tx_point_m[person] / np.linalg.norm(paths.tx_point_m[person], axis=1)[:, None]
                 * paths.tx_velocity_mps[person], axis=1)  # fmt: skip
    assert np.ptp(v_r) > 0.2 or np.allclose(paths.tx_velocity_mps[person], 0.0)  # limb micro-Doppler when walking


def test_ground_multipath_adds_delayed_mirror_paths() -> None:
    from radlog.sim.radar_synth import Scatterer, build_paths

    T_world_radar = np.eye(4)  # noqa: N806
    T_world_radar[2, 3] = 1.0  # radar 1 m above the ground, looking along world +y
    target = [Scatterer(np.array([0.0, 10.0, 1.0]), np.zeros(3), 1.0, False, 7)]
    rng = np.random.default_rng(0)
    direct = build_paths(target, T_world_radar, RadarSynthConfig(swerling=False), rng)
    multi = build_paths(target, T_world_radar, RadarSynthConfig(swerling=False, multipath=True), rng)
    assert len(direct.amplitude) == 1 and len(multi.amplitude) == 3
    # the bounce legs end at the mirror image below the ground (z = -1 world = -2 radar)
    legs = np.concatenate([multi.tx_point_m[1:], multi.rx_point_m[1:]])
    assert np.isclose(legs[:, 2], -2.0).sum() == 2
    extra = (np.linalg.norm(multi.tx_point_m, axis=1) + np.linalg.norm(multi.rx_point_m, axis=1))[1:] - 20.0
    np.testing.assert_allclose(extra, np.hypot(10.0, 2.0) - 10.0, rtol=1e-9)  # each bounce path is longer
    assert np.all(np.abs(multi.amplitude[1:]) < np.abs(multi.amplitude[0]))
