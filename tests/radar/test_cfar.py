"""Tests of radlog.radar.cfar: CFAR building blocks against brute force, and detection of synthesized targets."""

from __future__ import annotations

import numpy as np
import pytest
from _testload import load_helper

from radlog.errors import ConfigError
from radlog.radar.cfar import (
    CFAR_EMBEDDING_FIELDS,
    CfarParams,
    RadarObjects,
    ca_cfar_noise,
    cube_power,
    detect_cube,
    local_maxima,
    os_cfar_noise,
)
from radlog.radar.config import awr1843_default_config
from radlog.radar.dsp import RadParams, RadProcessor


def _load_pointtarget():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_pointtarget", "radar/pointtarget.py")


pt = _load_pointtarget()
CFG = awr1843_default_config()

#: Strong point scatterers (position m, velocity m/s); the second is 2 m above the others.
TARGETS = (
    pt.PointTarget((-3.0, 8.0, 0.0), (0.0, 1.5, 0.0), 3000.0),
    pt.PointTarget((2.5, 12.0, 2.0), (0.0, 0.0, 0.0), 3000.0),
    pt.PointTarget((4.0, 5.0, 0.0), (0.3, -2.0, 0.0), 3000.0),
    pt.PointTarget((-6.0, 15.0, 0.0), (0.0, -1.0, 0.0), 3000.0),
)


def _radial_velocity(t: object) -> float:
    p = np.asarray(t.position_m)  # type: ignore[attr-defined]
    return float(np.asarray(t.velocity_mps) @ p / np.linalg.norm(p))  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def cubes() -> list[tuple[np.ndarray, np.ndarray, RadProcessor]]:
    """Two noisy frames of TARGETS through the RAD chain: (power, elevation, processor)."""
    proc = RadProcessor(CFG)
    out = []
    for seed in (1, 2):
        x = pt.synthesize(CFG, list(TARGETS), noise_std=20.0, seed=seed).astype(np.complex64)
        res = proc.process(x)
        out.append((cube_power(res.cube[0], "magnitude_float16"), res.elevation_rad[0], proc))
    return out


def _brute_ca(p: np.ndarray, guard: tuple[int, int], train: tuple[int, int]) -> np.ndarray:
    """Reference CA-CFAR on a 2-D map, axis 0 mirrored, axis 1 circular."""
    n0, n1 = p.shape
    out = np.zeros_like(p)
    for i in range(n0):
        for j in range(n1):
            vals = []
            for di in range(-guard[0] - train[0], guard[0] + train[0] + 1):
                for dj in range(-guard[1] - train[1], guard[1] + train[1] + 1):
                    if abs(di) <= guard[0] and abs(dj) <= guard[1]:
                        continue
                    ii = i + di
                    ii = -ii - 1 if ii < 0 else (2 * n0 - ii - 1 if ii >= n0 else ii)  # symmetric mirror
                    vals.append(p[ii, (j + dj) % n1])
            out[i, j] = np.mean(vals)
    return out


def test_ca_noise_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    p = rng.exponential(size=(20, 12))
    np.testing.assert_allclose(ca_cfar_noise(p, (1, 1), (3, 2), (False, True)), _brute_ca(p, (1, 1), (3, 2)))


def test_os_noise_is_the_quantile_of_the_cross() -> None:
    rng = np.random.default_rng(1)
    p = rng.exponential(size=(30, 16))
    noise = os_cfar_noise(p, (1, 1), (4, 3), (False, True), 0.5)
    i, j = 15, 3
    cross = [p[i + s * o, j] for o in range(2, 6) for s in (-1, 1)]
    cross += [p[i, (j + s * o) % 16] for o in range(2, 5) for s in (-1, 1)]
    k = round(0.5 * (len(cross) - 1))
    assert noise[i, j] == pytest.approx(np.sort(cross)[k])


def test_ca_false_alarms_on_pure_noise_are_rare() -> None:
    rng = np.random.default_rng(2)
    p = rng.exponential(size=(256, 64))  # square-law noise
    noise = ca_cfar_noise(p, (2, 2), (8, 4), (False, True))
    rate = np.mean(p > 10**1.3 * noise)
    assert rate < 1e-3  # exp(-20) in theory, a few cells at most
    assert np.median(noise) == pytest.approx(1.0, rel=0.1)


def test_local_maxima_wraps_circular_axes() -> None:
    v = np.zeros((5, 6))
    v[2, 0] = 1.0
    v[2, 5] = 0.5  # neighbour of [2, 0] only through the wrap
    m = local_maxima(v, (False, True))
    assert m[2, 0] and not m[2, 5]
    assert not local_maxima(v, (False, False))[2, 4]


def test_cube_power_agrees_across_encodings() -> None:
    tgt = pt.radial_target(7.0, -0.3, radial_velocity_mps=1.0)
    x = pt.synthesize(CFG, [tgt], noise_std=2.0).astype(np.complex64)
    powers = []
    for enc in ("magnitude_float16", "db_float16", "complex64"):
        res = RadProcessor(CFG, RadParams(encoding=enc, elevation="none")).process(x)
        powers.append(cube_power(res.cube[0], enc))
    strong = powers[2] > 100.0
    for p in powers[:2]:
        np.testing.assert_allclose(p[strong], powers[2][strong], rtol=0.03)


@pytest.mark.parametrize(
    ("method", "detection_map"),
    [
        ("ca", "range_doppler"),
        ("os", "range_doppler"),
        ("ca", "range_azimuth"),
        ("os", "range_azimuth"),
        ("ca", "cube"),
    ],
)
def test_point_targets_are_found_at_their_positions(
    cubes: list[tuple[np.ndarray, np.ndarray, RadProcessor]], method: str, detection_map: str
) -> None:
    params = CfarParams(method=method, detection_map=detection_map)
    for power, elevation, proc in cubes:
        ax = proc.axes
        obj = detect_cube(power, ax.range_m, ax.azimuth_sin, ax.velocity_mps, params, elevation_rad=elevation)
        assert isinstance(obj, RadarObjects)
        assert obj.embedding.shape == (obj.count, len(CFAR_EMBEDDING_FIELDS))
        matched = []
        for t in TARGETS:
            p = np.asarray(t.position_m)
            d_xy = np.linalg.norm(obj.xyz_m[:, :2] - p[:2], axis=1)
            i = int(np.argmin(d_xy))
            assert d_xy[i] < 0.6, f"{method}: target at {p} found only {d_xy[i]:.2f} m away"
            assert abs(obj.radial_velocity_mps[i] - _radial_velocity(t)) < 0.45
            assert obj.has_elevation[i]
            matched.append(i)
        assert len(set(matched)) == len(TARGETS)
        # the elevated target is higher than every other one (its true z is 2 m, the others 0)
        z = obj.xyz_m[matched, 2]
        assert z[1] > max(z[0], z[2], z[3]) + 1.0
        assert z[1] == pytest.approx(2.0, abs=0.5)
        false = obj.count - len(TARGETS)
        assert false <= 3, f"{method}: {false} false detections"
        # attributes are consistent with the position
        np.testing.assert_allclose(obj.range_m, np.linalg.norm(obj.xyz_m, axis=1))
        np.testing.assert_allclose(obj.azimuth_rad, np.arctan2(obj.xyz_m[:, 0], obj.xyz_m[:, 1]))
        assert np.all(
            obj.score[matched] > (20.0 if detection_map == "range_doppler" else params.threshold_db)
        )  # SNR dB
        b = obj.bins[matched]
        assert np.all(b[:, 0] <= b[:, 1]) and np.all(b[:, 2] <= b[:, 3])


def test_no_elevation_field_gives_flat_detections(cubes: list[tuple[np.ndarray, np.ndarray, RadProcessor]]) -> None:
    power, _, proc = cubes[0]
    ax = proc.axes
    obj = detect_cube(power, ax.range_m, ax.azimuth_sin, ax.velocity_mps)
    assert obj.count >= len(TARGETS)
    assert not obj.has_elevation.any() and np.all(obj.xyz_m[:, 2] == 0.0)


def test_per_cell_elevation_is_used() -> None:
    proc = RadProcessor(CFG, RadParams(elevation="cell"))
    x = pt.synthesize(CFG, list(TARGETS[:2]), noise_std=20.0, seed=3).astype(np.complex64)
    res = proc.process(x)
    assert res.elevation_rad is not None and res.elevation_rad.shape[1:] == proc.cube_shape
    ax = proc.axes
    power = cube_power(res.cube[0], "magnitude_float16")
    obj = detect_cube(power, ax.range_m, ax.azimuth_sin, ax.velocity_mps, elevation_rad=res.elevation_rad[0])
    high = int(np.argmin(np.linalg.norm(obj.xyz_m[:, :2] - np.asarray(TARGETS[1].position_m)[:2], axis=1)))
    assert obj.xyz_m[high, 2] == pytest.approx(2.0, abs=0.5)


def test_pure_noise_gives_few_detections() -> None:
    proc = RadProcessor(CFG)
    x = pt.synthesize(CFG, [], noise_std=20.0, seed=5).astype(np.complex64)
    res = proc.process(x)
    ax = proc.axes
    obj = detect_cube(cube_power(res.cube[0], "magnitude_float16"), ax.range_m, ax.azimuth_sin, ax.velocity_mps)
    assert obj.count <= 3


def test_threshold_and_range_limits(cubes: list[tuple[np.ndarray, np.ndarray, RadProcessor]]) -> None:
    power, _elevation, proc = cubes[0]
    ax = proc.axes
    near = detect_cube(power, ax.range_m, ax.azimuth_sin, ax.velocity_mps, CfarParams(max_range_m=10.0))
    assert near.count >= 2 and np.all(near.range_m <= 10.0 + ax.range_m[1])
    strict = detect_cube(power, ax.range_m, ax.azimuth_sin, ax.velocity_mps, CfarParams(threshold_db=90.0))
    assert strict.count == 0 and strict.embedding.shape == (0, len(CFAR_EMBEDDING_FIELDS))


def test_bad_options_and_shapes() -> None:
    with pytest.raises(ConfigError, match="method"):
        CfarParams(method="xx").validate()
    with pytest.raises(ConfigError, match="map"):
        CfarParams(detection_map="polar").validate()
    with pytest.raises(ConfigError, match="OS rank"):
        CfarParams(os_rank=1.5).validate()
    with pytest.raises(ConfigError, match="axes"):
        detect_cube(np.zeros((4, 5, 6)), np.arange(4), np.arange(5), np.arange(7))
    with pytest.raises(ConfigError, match="encoding"):
        cube_power(np.zeros(3), "bogus")
