"""Tests of radlog.radar.dsp against the exact point-target synthesizer (tests/radar/pointtarget.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _testload import load_helper

from radlog.errors import ConfigError
from radlog.radar.config import AntennaGeometry, RadarConfig, awr1843_default_config
from radlog.radar.dsp import RadParams, RadProcessor, array_layout, peak_index, velocity_bin


def _load_pointtarget():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_pointtarget", "radar/pointtarget.py")


pt = _load_pointtarget()

CFG = awr1843_default_config()


@pytest.fixture(scope="module")
def proc() -> RadProcessor:
    return RadProcessor(CFG)


def _frame(cfg: RadarConfig, *targets: object, noise_std: float = 0.0) -> np.ndarray:
    return pt.synthesize(cfg, list(targets), noise_std=noise_std).astype(np.complex64)


def _nearest(axis: np.ndarray, value: float) -> int:
    return int(np.argmin(np.abs(axis - value)))


# ---------------------------------------------------------------------------------------------- axes


def test_axes_follow_the_config(proc: RadProcessor) -> None:
    ax = proc.axes
    assert proc.cube_shape == (256, 64, 64)
    assert ax.range_m[0] == 0.0
    assert ax.range_m[1] == pytest.approx(CFG.range_resolution_m)
    assert np.diff(ax.velocity_mps) == pytest.approx(np.full(63, CFG.velocity_resolution_mps))
    assert ax.velocity_mps[32] == 0.0  # zero velocity at the centre (fftshift)
    assert ax.velocity_mps[0] == pytest.approx(-CFG.max_velocity_mps)
    assert np.all(np.diff(ax.azimuth_sin) > 0) and ax.azimuth_sin[32] == 0.0
    assert ax.azimuth_rad == pytest.approx(np.arcsin(ax.azimuth_sin))


def test_zero_padding_refines_the_axes() -> None:
    p = RadProcessor(CFG, RadParams(range_fft_size=512, doppler_fft_size=128, max_range_bins=300))
    assert p.cube_shape == (300, 64, 128)
    assert p.axes.range_m[1] == pytest.approx(CFG.range_resolution_m / 2)
    assert p.axes.velocity_mps[1] - p.axes.velocity_mps[0] == pytest.approx(CFG.velocity_resolution_mps / 2)


def test_no_doppler_shift_puts_zero_velocity_first() -> None:
    p = RadProcessor(CFG, RadParams(doppler_shift=False))
    v = p.axes.velocity_mps
    assert v[0] == 0.0 and v[1] > 0 and v[-1] < 0
    tgt = pt.radial_target(6.0, 0.0, radial_velocity_mps=-10 * CFG.velocity_resolution_mps)
    res = p.process(_frame(CFG, tgt))
    assert peak_index(res.cube[0])[2] == 64 - 10


# ---------------------------------------------------------------------------------------------- point targets


@pytest.mark.parametrize(
    ("range_bin", "azimuth_sin", "velocity_bins"),
    [
        (40, 0.0, 0),  # boresight, static
        (60, 0.5, 12),  # right, receding
        (120, -0.40625, -10),  # left, approaching
        (200, 0.75, 25),  # far right, fast receding
        (25, -0.71875, -30),  # near left, fast approaching
    ],
)
def test_point_target_lands_in_its_bins_with_the_right_signs(
    proc: RadProcessor, range_bin: int, azimuth_sin: float, velocity_bins: int
) -> None:
    ax = proc.axes
    velocity = velocity_bins * CFG.velocity_resolution_mps
    tgt = pt.radial_target(ax.range_m[range_bin], azimuth_sin, radial_velocity_mps=velocity)
    res = proc.process(_frame(CFG, tgt, noise_std=2.0))
    k, a, d = peak_index(res.cube[0])
    assert k == range_bin
    assert a == _nearest(ax.azimuth_sin, azimuth_sin)
    assert d == velocity_bin(ax, velocity)
    assert np.sign(ax.azimuth_sin[a]) == np.sign(azimuth_sin)  # +x is right
    assert np.sign(ax.velocity_mps[d]) == np.sign(velocity_bins)  # + is receding
    # the heatmap peaks at the same range/azimuth cell
    ra = res.range_azimuth_db[0]
    assert np.unravel_index(int(np.argmax(ra)), ra.shape) == (k, a)


def test_magnitude_is_normalised_to_adc_amplitude(proc: RadProcessor) -> None:
    tgt = pt.radial_target(proc.axes.range_m[50], 0.25, amplitude=1234.0)
    res = proc.process(_frame(CFG, tgt))
    assert float(res.cube[0].max()) == pytest.approx(1234.0, rel=0.02)


def test_encodings_agree() -> None:
    tgt = pt.radial_target(7.0, -0.3, radial_velocity_mps=1.0)
    frame = _frame(CFG, tgt, noise_std=1.0)
    mag = RadProcessor(CFG, RadParams(elevation="none")).process(frame).cube[0].astype(np.float32)
    db = RadProcessor(CFG, RadParams(encoding="db_float16", elevation="none")).process(frame).cube[0]
    cplx = RadProcessor(CFG, RadParams(encoding="complex64", elevation="none")).process(frame).cube[0]
    assert cplx.dtype == np.complex64 and db.dtype == np.float16
    strong = mag > 1.0
    assert np.abs(cplx)[strong] == pytest.approx(mag[strong], rel=2e-3)
    assert db.astype(np.float32)[strong] == pytest.approx(20 * np.log10(mag[strong]), abs=0.1)


def test_batch_equals_single_frames(proc: RadProcessor) -> None:
    frames = np.stack(
        [_frame(CFG, pt.radial_target(5.0 + i, 0.1 * i, radial_velocity_mps=0.5 * i), noise_std=1.0) for i in range(3)]
    )
    batch = proc.process(frames)
    for i in range(3):
        one = proc.process(frames[i])
        np.testing.assert_array_equal(batch.cube[i], one.cube[0])
        np.testing.assert_allclose(batch.range_azimuth_db[i], one.range_azimuth_db[0], atol=1e-3)


# ---------------------------------------------------------------------------------------------- TDM-MIMO


def test_tdm_compensation_fixes_the_angle_of_a_fast_mover() -> None:
    velocity = 28 * CFG.velocity_resolution_mps  # ~4.2 m/s, near the unambiguous limit
    u_true = 0.5
    tgt = pt.radial_target(9.0, u_true, radial_velocity_mps=velocity)
    frame = _frame(CFG, tgt, noise_std=1.0)
    on = RadProcessor(CFG, RadParams(elevation="none"))
    off = RadProcessor(CFG, RadParams(elevation="none", tdm_compensation=False))
    res_on, res_off = on.process(frame), off.process(frame)
    err_on = abs(on.axes.azimuth_sin[peak_index(res_on.cube[0])[1]] - u_true)
    err_off = abs(off.axes.azimuth_sin[peak_index(res_off.cube[0])[1]] - u_true)
    step = 2.0 / on.num_azimuth_bins
    assert err_on <= step / 2 + 1e-9
    assert err_off >= 3 * step  # the uncompensated phase ramp steers the beam away
    assert res_on.cube[0].max() > 1.05 * res_off.cube[0].max()  # and the compensated beam is more coherent


def test_tdm_compensation_has_no_effect_on_static_targets() -> None:
    frame = _frame(CFG, pt.radial_target(9.0, -0.2))
    on = RadProcessor(CFG, RadParams(elevation="none")).process(frame).cube[0]
    off = RadProcessor(CFG, RadParams(elevation="none", tdm_compensation=False)).process(frame).cube[0]
    k, a, d = peak_index(on)
    assert peak_index(off) == (k, a, d)
    assert float(on[k, a, d]) == pytest.approx(float(off[k, a, d]), rel=1e-3)


# ---------------------------------------------------------------------------------------------- elevation


@pytest.mark.parametrize("mode", ["range_azimuth", "cell"])
@pytest.mark.parametrize("elevation_sin", [0.25, -0.2, 0.0])
def test_elevation_sign_and_value(mode: str, elevation_sin: float) -> None:
    p = RadProcessor(CFG, RadParams(elevation=mode))
    tgt = pt.radial_target(10.0, 0.3, elevation_sin=elevation_sin, radial_velocity_mps=1.2)
    res = p.process(_frame(CFG, tgt, noise_std=1.0))
    k, a, d = peak_index(res.cube[0])
    assert res.elevation_rad is not None
    el = res.elevation_rad[0][k, a] if mode == "range_azimuth" else res.elevation_rad[0][k, a, d]
    assert float(el) == pytest.approx(np.arcsin(elevation_sin), abs=0.03)
    # the azimuth bin measures the direction cosine u_x, whatever the elevation
    assert abs(p.axes.azimuth_sin[a] - 0.3) <= 1.0 / p.num_azimuth_bins


def test_elevation_none_and_flat_arrays_give_no_elevation() -> None:
    assert RadProcessor(CFG, RadParams(elevation="none")).process(_frame(CFG)).elevation_rad is None
    flat = dataclasses.replace(CFG, chirp_tx=((0,), (2,)), num_loops=32)
    p = RadProcessor(flat)
    assert not p.has_elevation
    assert p.process(_frame(flat, pt.radial_target(5.0, 0.1))).elevation_rad is None


def test_array_layout_of_the_awr1843boost() -> None:
    layout = array_layout(CFG.virtual_positions())
    assert layout.reference_z == 0.0
    assert layout.azimuth_elements == (0, 1, 2, 3, 8, 9, 10, 11)  # TX1 and TX3 with RX0..3: x = 0..7
    assert layout.elevated_elements == (4, 5, 6, 7)  # TX2 (z = 1): x = 2..5
    assert layout.partner_elements == (2, 3, 8, 9)  # x = 2, 3 from TX1; x = 4, 5 from TX3
    assert layout.elevation_dz == 1.0


# ---------------------------------------------------------------------------------------------- other geometries


@pytest.mark.parametrize(
    "chirp_tx",
    [
        ((2,), (1,), (0,)),  # TX3, TX2, TX1
        ((1,), (2,), (0,)),  # TX2 first
        ((2,), (0,)),  # 2 TX, reversed order, no elevation
        ((0,),),  # 1 TX x 4 RX
    ],
)
def test_other_tx_orders_and_counts(chirp_tx: tuple[tuple[int, ...], ...]) -> None:
    cfg = dataclasses.replace(CFG, chirp_tx=chirp_tx, num_loops=32)
    p = RadProcessor(cfg)
    ax = p.axes
    velocity = 10 * cfg.velocity_resolution_mps
    u_true = -0.375
    tgt = pt.radial_target(ax.range_m[70], u_true, elevation_sin=0.15, radial_velocity_mps=velocity)
    res = p.process(_frame(cfg, tgt, noise_std=1.0))
    k, a, d = peak_index(res.cube[0])
    assert k == 70
    assert abs(ax.azimuth_sin[a] - u_true) <= 1.0 / p.num_azimuth_bins + 1e-9
    assert d == velocity_bin(ax, velocity)
    if p.has_elevation:
        assert res.elevation_rad is not None
        assert float(res.elevation_rad[0][k, a]) == pytest.approx(np.arcsin(0.15), abs=0.03)


def test_custom_geometry_with_gaps_and_two_rx() -> None:
    antenna = AntennaGeometry(
        tx_positions=((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (1.5, 0.0, -2.0)),
        rx_positions=((0.0, 0.0, 0.0), (1.5, 0.0, 0.0)),
    )
    cfg = dataclasses.replace(CFG, antenna=antenna, rx_channels=(0, 1), num_loops=32)
    p = RadProcessor(cfg, RadParams(azimuth_bins=128))
    assert p.layout.elevation_dz == -2.0
    u_true = 0.3
    tgt = pt.radial_target(8.0, u_true, elevation_sin=0.2, radial_velocity_mps=1.0)
    res = p.process(_frame(cfg, tgt, noise_std=0.5))
    k, a, _d = peak_index(res.cube[0])
    assert abs(p.axes.azimuth_sin[a] - u_true) <= 1.0 / 128 + 1e-9
    assert res.elevation_rad is not None
    assert float(res.elevation_rad[0][k, a]) == pytest.approx(np.arcsin(0.2), abs=0.03)


def test_negative_slope_keeps_range_bins() -> None:
    cfg = dataclasses.replace(CFG, freq_slope_hz_per_s=-CFG.freq_slope_hz_per_s, num_loops=32)
    p = RadProcessor(cfg)
    res = p.process(_frame(cfg, pt.radial_target(p.axes.range_m[90], 0.2)))
    assert peak_index(res.cube[0])[0] == 90


# ---------------------------------------------------------------------------------------------- clutter


def test_static_clutter_removal_removes_a_static_target_only() -> None:
    static = pt.radial_target(6.0, -0.3)
    mover = pt.radial_target(11.0, 0.4, radial_velocity_mps=2.0)
    frame = _frame(CFG, static, mover, noise_std=1.0)
    keep = RadProcessor(CFG, RadParams(elevation="none")).process(frame)
    clean = RadProcessor(CFG, RadParams(elevation="none", remove_static_clutter=True)).process(frame)
    ax = RadProcessor(CFG).axes
    ks = _nearest(ax.range_m, 6.0)
    km = _nearest(ax.range_m, 11.0)
    static_before = float(keep.cube[0][ks - 1 : ks + 2].max())
    static_after = float(clean.cube[0][ks - 1 : ks + 2].max())
    mover_before = float(keep.cube[0][km - 1 : km + 2].max())
    mover_after = float(clean.cube[0][km - 1 : km + 2].max())
    assert static_after < static_before / 100  # > 40 dB down
    assert mover_after == pytest.approx(mover_before, rel=0.05)
    assert peak_index(clean.cube[0])[0] == km


# ---------------------------------------------------------------------------------------------- bad input


def test_bad_params_and_shapes_raise_config_errors() -> None:
    with pytest.raises(ConfigError, match="window"):
        RadProcessor(CFG, RadParams(range_window="kaiser"))
    with pytest.raises(ConfigError, match="encoding"):
        RadProcessor(CFG, RadParams(encoding="int8"))
    with pytest.raises(ConfigError, match="smaller"):
        RadProcessor(CFG, RadParams(range_fft_size=100))
    with pytest.raises(ConfigError, match="does not match"):
        RadProcessor(CFG).process(np.zeros((2, 3, 4, 256), dtype=np.complex64))


def test_int16_path_matches_the_complex_path(proc: RadProcessor) -> None:
    iq = pt.synthesize(CFG, [pt.radial_target(8.0, 0.2, radial_velocity_mps=1.0)], noise_std=3.0)
    iq16 = np.stack([iq.real, iq.imag], axis=-1).round().astype(np.int16)
    a = proc.process_iq16(iq16)
    b = proc.process(iq16.astype(np.float32).view(np.complex64)[..., 0])
    np.testing.assert_array_equal(a.cube, b.cube)
    with pytest.raises(ConfigError, match="int16"):
        proc.process_iq16(iq16.astype(np.int32))


def test_pointtarget_follows_the_signal_model() -> None:
    # the synthesizer itself: a static target on boresight at range R gives the beat frequency 2 S R / c
    # and, at the first sample of the first chirp, the phase 2 pi f0 tau of DESIGN.md's model
    r = 7.3
    iq = pt.synthesize(CFG, [pt.PointTarget((0.0, r, 0.0), amplitude=10.0)])
    tx0 = np.asarray(CFG.antenna.tx_positions_m()[0])
    rx0 = np.asarray(CFG.antenna.rx_positions_m()[0])
    x = np.array([0.0, r, 0.0])
    tau = (np.linalg.norm(x - tx0) + np.linalg.norm(x - rx0)) / 299_792_458.0
    f0 = CFG.start_freq_hz + CFG.freq_slope_hz_per_s * CFG.adc_start_time_s
    assert np.angle(iq[0, 0, 0, 0] * np.exp(-2j * np.pi * f0 * tau)) == pytest.approx(0.0, abs=1e-6)
    step = np.angle(iq[0, 0, 0, 1:] / iq[0, 0, 0, :-1])
    assert step == pytest.approx(np.full(step.shape, 2 * np.pi * CFG.freq_slope_hz_per_s * tau / CFG.sample_rate_sps))
    assert np.abs(iq) == pytest.approx(np.full(iq.shape, 10.0))
