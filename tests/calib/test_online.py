"""Windowed solving and the decalibration change-point test.

Besides independent Gaussian series, the test is run on pair streams built like the real chain's pairs: a few
objects in view at a time, each with its own slowly drifting pixel bias (the box centre is not the radar's
scattering centre, and the same object is tracked over many frames, so its errors are correlated), and bursts
of mismatches.  On such streams the plain χ² CUSUM (model covariance, no clipping) raises false alarms — the
failure seen on real logs — and the defaults do not.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import pytest
from _testload import load_helper

from radlog.calib.online import (
    ChangeDetector,
    OnlineConfig,
    PoseEstimate,
    detect_changes,
    fit_rotation,
    normalised_deviation_sq,
    pose_deviation,
    solve_windows,
    window_bounds,
)
from radlog.calib.pairs_table import pairs_arrays, validate_pairs
from radlog.errors import CalibrationError, InputError
from radlog.geometry.metrics import rotation_error_deg
from radlog.geometry.pnp import ObjectBiases, SolverConfig
from radlog.geometry.projection import project_camera_points
from radlog.geometry.radar_noise import RadarNoiseModel, perturb_spherical
from radlog.geometry.se3 import rotvec_to_matrix
from radlog.geometry.synthetic import R_CAMERA_RADAR_NOMINAL, default_camera

FloatArray = npt.NDArray[np.float64]


def _synth():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_synth_pairs", "calib/synth_pairs.py")


SIGMA_ROT = math.radians(0.08)
SIGMA_T = 0.01
COV = np.diag([SIGMA_ROT**2] * 3 + [SIGMA_T**2] * 3)
R0 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
T0 = np.array([0.05, -0.1, 0.02])
BLOCK_NS = 2_500_000_000


def _series(rng: np.random.Generator, n: int, jump_at: int | None, jump_deg: float) -> list[PoseEstimate]:
    """Independent block estimates every 2.5 s; the rotation jumps about camera x at block ``jump_at``."""
    out = []
    for k in range(n):
        err = rng.normal(size=6) * np.sqrt(np.diag(COV))
        r = rotvec_to_matrix(err[:3]) @ R0
        if jump_at is not None and k >= jump_at:
            r = rotvec_to_matrix([math.radians(jump_deg), 0.0, 0.0]) @ r
        out.append(PoseEstimate((k + 1) * BLOCK_NS, r, T0 + err[3:], COV))
    return out


def test_deviation_is_the_left_perturbation() -> None:
    xi_true = np.array([0.01, -0.02, 0.005, 0.1, 0.2, -0.3])
    r = rotvec_to_matrix(xi_true[:3]) @ R0
    np.testing.assert_allclose(pose_deviation(r, T0 + xi_true[3:], R0, T0), xi_true, atol=1e-12)
    assert normalised_deviation_sq(np.ones(6), np.eye(6) * 4.0) == pytest.approx(1.5)


def test_window_bounds_cover_the_span() -> None:
    t = np.array([0, 1, 2, 3, 9, 10]) * 1_000_000_000
    assert window_bounds(t, 4.0, 2.0) == [(0, 4e9), (2e9, 6e9), (4e9, 8e9), (6e9, 10e9), (8e9, 12e9)]
    assert window_bounds(t, 60.0, 5.0) == [(0, 60_000_000_000)]
    assert window_bounds(np.array([], dtype=np.int64), 1.0, 1.0) == []


POSE_CFG = OnlineConfig(test="pose", cusum_drift=12.0, cusum_threshold=24.0, cusum_cap=14.0)  # χ²₆: twice the 3-DOF


@pytest.mark.parametrize("cfg", [OnlineConfig(), POSE_CFG], ids=["rotation", "pose"])
def test_no_false_alarm_in_ten_stable_minutes_of_gaussian_blocks(cfg: OnlineConfig) -> None:
    for seed in range(5):
        det = ChangeDetector(cfg)
        statuses = [det.update(e) for e in _series(np.random.default_rng(seed), 240, None, 0.0)]
        assert not any(s.alarm for s in statuses), seed
        assert not statuses[-1].decalibrated
        assert 0.9 <= statuses[-1].scale < 1.5  # the model is right here: ĉ stays near 1


def test_half_degree_jump_of_gaussian_blocks_is_detected_within_ten_seconds() -> None:
    for seed in range(5):
        det = ChangeDetector(OnlineConfig())
        series = _series(np.random.default_rng(100 + seed), 40, jump_at=20, jump_deg=0.5)
        statuses = [det.update(e) for e in series]
        first = next(k for k, s in enumerate(statuses) if s.alarm)
        # the cap asks for two blocks: the second to fourth block after the jump (≤ 10 s)
        assert 21 <= first <= 23, (seed, first)
        change_ns = statuses[first].change_time_ns
        assert change_ns is not None and 0 <= series[20].t_ns - change_ns <= BLOCK_NS
        assert all(s.decalibrated for s in statuses[first:])


@pytest.mark.parametrize(
    ("cfg", "uncapped"),
    [
        (OnlineConfig(), OnlineConfig(glr_cap=None)),
        (OnlineConfig(glr_clip="window"), OnlineConfig(glr_cap=None)),
        (OnlineConfig(statistic="cusum"), OnlineConfig(statistic="cusum", cusum_cap=None)),
    ],
    ids=["glr", "glr-window-clip", "cusum"],
)
def test_one_wild_block_cannot_raise_an_alarm(cfg: OnlineConfig, uncapped: OnlineConfig) -> None:
    series = _series(np.random.default_rng(3), 30, None, 0.0)
    wild = series[15]
    series[15] = wild._replace(R_camera_radar=rotvec_to_matrix([0.0, math.radians(20.0), 0.0]) @ wild.R_camera_radar)
    det = ChangeDetector(cfg)
    statuses = [det.update(e) for e in series]
    assert statuses[15].d2 > 1000 and not any(s.alarm for s in statuses)
    det_uncapped = ChangeDetector(uncapped)
    assert any(det_uncapped.update(e).alarm for e in series)


def _ar_series(rng: np.random.Generator, n: int, rho: float) -> list[PoseEstimate]:
    """Stable blocks every 2.5 s whose errors are AR(1) with correlation ``rho`` from block to block (the same
    objects seen in consecutive blocks), each block's own covariance ``COV`` true on its own."""
    out = []
    e = rng.normal(size=6)
    for k in range(n):
        e = rho * e + math.sqrt(1.0 - rho * rho) * rng.normal(size=6)
        err = e * np.sqrt(np.diag(COV))
        out.append(PoseEstimate((k + 1) * BLOCK_NS, rotvec_to_matrix(err[:3]) @ R0, T0 + err[3:], COV))
    return out


def test_window_scales_keep_correlated_blocks_from_raising_alarms() -> None:
    """Consecutive blocks that share their errors (ρ = 0.7): a window of 4 blocks is worth far less than 4
    independent blocks.  The GLR taking the blocks as independent raises an alarm or more in every one of 5
    stable 10-minute runs (12 in all); with the window scales ``f_m`` learnt in control, a few (3)."""

    def alarms(cfg: OnlineConfig) -> int:
        total = 0
        for seed in range(5):
            det = ChangeDetector(cfg)
            total += sum(det.update(e).alarm for e in _ar_series(np.random.default_rng(seed), 240, 0.7))
        return total

    assert alarms(OnlineConfig()) <= 4  # 50 stable minutes
    assert alarms(OnlineConfig(glr_window_scales=False)) >= 3 * alarms(OnlineConfig())


def _jump_found_within_horizon(
    series: list[PoseEstimate], at: int, factor: float, axis: int, fallback_deg: float = 5.0
) -> tuple[float, bool] | None:
    """Run the default test over ``series[:at]``, read the detectable rotation about camera ``axis`` there, plant
    a jump of ``factor`` times it (``fallback_deg`` where it is infinite) from block ``at`` on, and tell whether an
    alarm comes within the GLR horizon (None: the stable blocks raised a false alarm; the trial does not count)."""
    cfg = OnlineConfig()
    det = ChangeDetector(cfg)
    statuses = [det.update(e) for e in series[:at]]
    if any(s.alarm for s in statuses):
        return None
    size_deg = statuses[-1].detectable_rotation_axes_deg[axis]
    assert statuses[-1].detectable_rotation_deg == max(statuses[-1].detectable_rotation_axes_deg[:2])
    rv = np.zeros(3)
    rv[axis] = math.radians(factor * size_deg if math.isfinite(size_deg) else fallback_deg)
    jumped = [e._replace(R_camera_radar=rotvec_to_matrix(rv) @ e.R_camera_radar) for e in series[at:]]
    found = any(det.update(e).alarm for e in jumped[: cfg.glr_blocks])
    return size_deg, found


@pytest.mark.parametrize("rho", [0.0, 0.7], ids=["independent", "correlated"])
def test_detectable_rotation_predicts_what_the_test_finds(rho: float) -> None:
    """The reported detectable rotation is what the test finds within its horizon: a jump of twice it is found
    in (nearly) every trial, one of half of it in (nearly) none, for independent blocks and for blocks that share
    their errors (ρ = 0.7).  Where it is infinite (the test is blind), no alarm comes."""
    finite = big = small = blind = blind_found = 0
    sizes = []
    for seed in range(30):
        series = _ar_series(np.random.default_rng(500 + seed), 60, rho)
        a = _jump_found_within_horizon(series, 40, 2.0, seed % 3)
        b = _jump_found_within_horizon(series, 40, 0.5, seed % 3)
        if a is None or b is None:
            continue
        if math.isfinite(a[0]):
            finite += 1
            sizes.append(a[0])
            big += a[1]
            small += b[1]
        else:
            blind += 1
            blind_found += a[1]
    assert finite >= 20
    assert big >= (finite if rho == 0.0 else finite - 2), (big, finite)
    assert small <= (0 if rho == 0.0 else 2), small
    assert blind_found == 0
    if rho == 0.0:
        # independent blocks of 0.08° each: 4 blocks and the reference give about √24 · 0.05° ≈ 0.24°
        assert blind == 0 and 0.15 < float(np.median(sizes)) < 0.35


def test_the_window_clip_sees_the_jumps_the_block_clip_is_blind_to() -> None:
    """Where correlated blocks leave the block clip blind (an infinite figure), a 5° jump raises no alarm under
    it and is found within the horizon under the window clip, whose figure is finite there."""
    checked = 0
    for seed in range(30):
        series = _ar_series(np.random.default_rng(500 + seed), 60, 0.7)
        res = {}
        for clip in ("block", "window"):
            cfg = OnlineConfig(glr_clip=clip)
            det = ChangeDetector(cfg)
            statuses = [det.update(e) for e in series[:40]]
            if any(st.alarm for st in statuses):
                break
            rv = np.array([math.radians(5.0), 0.0, 0.0])
            jumped = [e._replace(R_camera_radar=rotvec_to_matrix(rv) @ e.R_camera_radar) for e in series[40:]]
            found = any(det.update(e).alarm for e in jumped[: cfg.glr_blocks])
            res[clip] = (statuses[-1].detectable_rotation_axes_deg[0], found)
        if len(res) < 2 or math.isfinite(res["block"][0]):
            continue
        checked += 1
        assert not res["block"][1]
        assert math.isfinite(res["window"][0]) and res["window"][1]
    assert checked >= 1


def test_detectable_rotation_is_unknown_until_the_window_fills_and_infinite_when_clipping_bounds_it() -> None:
    cfg = OnlineConfig()
    series = _series(np.random.default_rng(7), 12, None, 0.0)
    det = ChangeDetector(cfg)
    statuses = [det.update(e) for e in series]
    full = cfg.reference_blocks + cfg.glr_blocks - 1  # blocks before the reference and the first full window
    assert all(math.isnan(s.detectable_rotation_deg) for s in statuses[:full])
    assert all(s.detectable_rotation_deg > 0 for s in statuses[full:])  # a figure (inf allowed), not NaN
    # clipped blocks cap G: with a tiny cap no jump can raise it to the threshold
    tiny_cap = ChangeDetector(OnlineConfig(glr_cap=1e-3))
    last = [tiny_cap.update(e) for e in series][-1]
    assert last.detectable_rotation_deg == math.inf
    assert last.detectable_rotation_axes_deg == (math.inf, math.inf, math.inf)
    # without clipping, every direction has a finite figure
    free = ChangeDetector(OnlineConfig(glr_cap=None))
    last = [free.update(e) for e in series][-1]
    assert math.isfinite(last.detectable_rotation_deg)


def test_self_normalisation_absorbs_an_optimistic_covariance() -> None:
    """Block errors 3× the stated σ: with ĉ the test stays quiet and still finds a jump of 5 true σ."""
    rng = np.random.default_rng(11)
    series = []
    for k in range(160):
        err = rng.normal(size=6) * 3.0 * np.sqrt(np.diag(COV))
        r = rotvec_to_matrix(err[:3]) @ R0
        if k >= 140:
            r = rotvec_to_matrix([5 * 3.0 * SIGMA_ROT, 0.0, 0.0]) @ r
        series.append(PoseEstimate((k + 1) * BLOCK_NS, r, T0 + err[3:], COV))
    det = ChangeDetector(OnlineConfig())
    statuses = [det.update(e) for e in series]
    alarms = [k for k, s in enumerate(statuses) if s.alarm]
    assert alarms and alarms[0] in (141, 142, 143), alarms
    assert 6.0 < statuses[139].scale < 12.0  # ≈ 3² = 9
    plain = ChangeDetector(OnlineConfig(self_normalise=False))
    assert any(plain.update(e).alarm for e in series[:140])


def test_nominal_reference_flags_an_offset_mount_and_not_a_good_one() -> None:
    series = _series(np.random.default_rng(7), 24, None, 0.0)
    good = ChangeDetector(OnlineConfig(reference="nominal"), PoseEstimate(0, R0, T0, np.zeros((6, 6))))
    assert not any(good.update(e).alarm for e in series)
    r_off = rotvec_to_matrix([0.0, math.radians(0.5), 0.0]) @ R0
    bad = ChangeDetector(OnlineConfig(reference="nominal"), PoseEstimate(0, r_off, T0, np.zeros((6, 6))))
    statuses = [bad.update(e) for e in series]
    k = OnlineConfig().reference_blocks - 1  # the first blocks set ĉ, then are tested in turn
    assert not any(s.alarm for s in statuses[:k])
    assert statuses[k].alarm and not any(s.alarm for s in statuses[k + 1 :])  # one alarm per excursion
    assert all(s.decalibrated for s in statuses[k:])
    with pytest.raises(InputError, match="nominal"):
        ChangeDetector(OnlineConfig(reference="nominal"))


def test_online_config_rejects_bad_values() -> None:
    with pytest.raises(InputError, match="--window"):
        OnlineConfig(window_s=0.0)
    with pytest.raises(InputError, match="--reference"):
        OnlineConfig(reference="median")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="--online-test"):
        OnlineConfig(test="translation")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="cap"):
        OnlineConfig(cusum_cap=0.0)
    with pytest.raises(InputError, match="reference_blocks"):
        OnlineConfig(reference_blocks=1)
    with pytest.raises(InputError, match="--online-statistic"):
        OnlineConfig(statistic="sprt")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="GLR threshold"):
        OnlineConfig(glr_threshold=-1.0)
    with pytest.raises(InputError, match="glr_in_control"):
        OnlineConfig(glr_threshold=5.0)  # below the in-control level
    with pytest.raises(InputError, match="base_collinearity_ratio"):
        OnlineConfig(base_collinearity_ratio=-0.1)
    assert OnlineConfig().glr_level == 24.0 and OnlineConfig(test="pose").glr_level == 31.0


# ------------------------------------------------------------------------------------------------------------
# pair streams like the real chain's


class TrackStream(NamedTuple):
    t_ns: npt.NDArray[np.int64]
    points_radar: FloatArray
    uv_px: FloatArray
    R_camera_radar: FloatArray
    t_camera_radar_m: FloatArray
    jump_ns: int | None
    track_ids: npt.NDArray[np.int64]


RADAR_NOISE = RadarNoiseModel(0.05, math.radians(0.5), math.radians(3.0))
TRACK_SOLVER = SolverConfig(
    sampling="all", radar_noise=RADAR_NOISE, pixel_sigma_px=4.0, ransac_min_iterations=50, ransac_max_iterations=300
)


def _track_stream(
    seed: int,
    *,
    duration_s: float,
    jump_at_s: float | None = None,
    jump_deg: tuple[float, float, float] = (0.0, 0.5, 0.0),
    fps: float = 10.0,
    tracks_in_view: float = 3.0,
    bias_drift_px: float = 0.5,
    lifetime_s: tuple[float, float] = (6.0, 15.0),
    speed_mps: tuple[float, float] = (0.5, 2.5),
    height_m: tuple[float, float] = (0.4, 1.2),
) -> TrackStream:
    """Objects crossing the view (``lifetime_s``, ``speed_mps`` across, 6–25 m away), one pair per object per
    frame.

    Each object's pixel has a bias of its own (1σ 5 px across, 12 px up/down) that drifts (random walk,
    ``bias_drift_px`` px/√s; the pair's point ``height_m`` above the ground, the camera 1.2 m up), on top of
    pixel noise (3 px, 6 px) and the radar's range/azimuth/elevation noise;
    5 % of pairs are mismatches, and bursts (every 40 s on average, 1–2 s long) replace 60 % of the pairs by
    mismatches.
    The radar turns by ``jump_deg`` (camera-frame rotation vector, degrees) at ``jump_at_s``.
    """
    rng = np.random.default_rng(seed)
    cam = default_camera()
    r = rotvec_to_matrix(rng.normal(0.0, math.radians(2.0), 3)) @ R_CAMERA_RADAR_NOMINAL
    t_cr = np.array([0.0, 0.07, 0.02]) + rng.normal(0.0, 0.01, 3)
    r_jump = rotvec_to_matrix(np.radians(jump_deg)) @ r
    n_frames = round(duration_s * fps)
    lifetime = lifetime_s
    rate = tracks_in_view / np.mean(lifetime)  # arrivals per second
    tracks = []
    t_arr = -float(rng.uniform(*lifetime))
    while t_arr < duration_s:
        z0 = rng.uniform(6.0, 25.0)
        x0 = rng.uniform(-0.45, 0.45) * z0
        speed = rng.uniform(*speed_mps) * rng.choice([-1.0, 1.0])
        height = rng.uniform(*height_m)
        life = rng.uniform(*lifetime)
        bias0 = rng.normal(0.0, [5.0, 12.0])
        tracks.append((t_arr, life, x0, z0, speed, height, bias0))
        t_arr += float(rng.exponential(1.0 / rate))
    bursts = []
    tb = float(rng.exponential(40.0))
    while tb < duration_s:
        bursts.append((tb, tb + rng.uniform(1.0, 2.0)))
        tb += float(rng.exponential(40.0))
    rows_t, rows_pc, rows_bias, rows_track = [], [], [], []
    biases = {k: tr[6].copy() for k, tr in enumerate(tracks)}
    dt = 1.0 / fps
    for f in range(n_frames):
        tf = f * dt
        for k, (t_start, life, x0, z0, speed, height, _) in enumerate(tracks):
            if not (t_start <= tf < t_start + life):
                continue
            biases[k] = biases[k] + rng.normal(0.0, bias_drift_px * math.sqrt(dt), 2)
            x = x0 + speed * (tf - t_start)
            rows_t.append(tf)
            rows_pc.append([x, 1.2 - height, z0])
            rows_bias.append(biases[k].copy())
            rows_track.append(k)
    tt = np.asarray(rows_t)
    pc = np.asarray(rows_pc)
    uv = project_camera_points(pc, cam) + np.asarray(rows_bias) + rng.normal(0.0, [3.0, 6.0], (tt.size, 2))
    after = np.zeros(tt.size, dtype=bool) if jump_at_s is None else tt >= jump_at_s
    p_radar = np.where(after[:, None], (pc - t_cr) @ r_jump, (pc - t_cr) @ r)  # Rᵀ (p_c − t), row-wise
    p_meas = perturb_spherical(p_radar, RADAR_NOISE, rng)
    wrong = rng.random(tt.size) < 0.05
    for b0, b1 in bursts:
        wrong |= (tt >= b0) & (tt < b1) & (rng.random(tt.size) < 0.6)
    uv[wrong] = np.stack([rng.uniform(0, 1279, wrong.sum()), rng.uniform(0, 719, wrong.sum())], axis=-1)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 1280) & (uv[:, 1] >= 0) & (uv[:, 1] < 720)
    t_ns = np.round(tt * 1e9).astype(np.int64)[inside]
    jump_ns = None if jump_at_s is None else round(jump_at_s * 1e9)
    track_ids = np.asarray(rows_track, dtype=np.int64)[inside]
    return TrackStream(t_ns, p_meas[inside], uv[inside], r, t_cr, jump_ns, track_ids)


def _stream_biases(stream: TrackStream) -> ObjectBiases:
    """The offsets each track of :func:`_track_stream` shares, as its generator draws them (pixel 5 px, 12 px)."""
    n = stream.t_ns.size
    zero = np.zeros(n)
    return ObjectBiases(stream.track_ids, zero, zero, zero, np.full(n, 5.0), np.full(n, 12.0))


def _alarms(stream: TrackStream, cfg: OnlineConfig, object_biases: ObjectBiases | None = None) -> list[int]:
    blocks = detect_changes(
        stream.t_ns,
        stream.points_radar,
        stream.uv_px,
        default_camera(),
        TRACK_SOLVER,
        cfg,
        track_ids=stream.track_ids,
        object_biases=object_biases,
    )
    return [b.end_ns for b in blocks if b.status is not None and b.status.alarm]


def test_fit_rotation_recovers_a_planted_turn_through_outliers() -> None:
    s = _track_stream(5, duration_s=20.0, jump_at_s=0.0, jump_deg=(0.3, -0.4, 0.2))
    fit = fit_rotation(s.points_radar, s.uv_px, default_camera(), s.R_camera_radar, s.t_camera_radar_m, TRACK_SOLVER)
    err = np.degrees(fit.delta_rotvec_rad - np.radians([0.3, -0.4, 0.2]))
    sigma = np.degrees(np.sqrt(np.diag(fit.covariance)))
    assert abs(err[0]) < 4 * sigma[0] + 0.05 and abs(err[1]) < 4 * sigma[1] + 0.05, (err, sigma)
    assert fit.inliers.size > 0.8 * s.t_ns.size


def test_fit_rotation_weights_each_pair_by_its_own_sigmas() -> None:
    """Pairs that say they are poor (σ_u, σ_v 200 px) cannot drag the fit (it is the fit of the other pairs);
    told nothing, the fit follows them."""
    s = _track_stream(6, duration_s=10.0, jump_at_s=0.0, jump_deg=(0.0, -0.4, 0.0))
    n = s.t_ns.size
    uv = s.uv_px.copy()
    poor = np.arange(n) % 3 == 0
    uv[poor, 0] += 15.0  # a third of the pairs 15 px off, all to one side (within the robust gate)
    sig = np.full((n, 5), np.nan)
    sig[poor, 3:] = 200.0
    cam = default_camera()
    args = (s.points_radar, uv, cam, s.R_camera_radar, s.t_camera_radar_m, TRACK_SOLVER)
    good = ~poor
    clean = fit_rotation(s.points_radar[good], uv[good], cam, s.R_camera_radar, s.t_camera_radar_m, TRACK_SOLVER)
    told = fit_rotation(*args, sigmas=sig)
    blind = fit_rotation(*args)
    moved_told = abs(math.degrees(told.delta_rotvec_rad[1] - clean.delta_rotvec_rad[1]))
    moved_blind = abs(math.degrees(blind.delta_rotvec_rad[1] - clean.delta_rotvec_rad[1]))
    assert moved_told < 0.05 and moved_blind > 0.15, (moved_told, moved_blind)
    with pytest.raises(InputError, match="sigmas"):
        fit_rotation(*args, sigmas=sig[:-1])


def test_fit_rotation_covariance_carries_what_the_pairs_of_one_object_share() -> None:
    """The objects' offsets widen a block's covariance (not its estimate), more when the pairs share them than
    when each pair is an object of its own; zero spreads change nothing."""
    s = _track_stream(7, duration_s=5.0)
    cam = default_camera()
    args = (s.points_radar, s.uv_px, cam, s.R_camera_radar, s.t_camera_radar_m, TRACK_SOLVER)
    plain = fit_rotation(*args)
    shared = _stream_biases(s)
    own = shared._replace(group=np.full(s.t_ns.size, -1, dtype=np.int64))
    zero = shared._replace(u_px=np.zeros(s.t_ns.size), v_px=np.zeros(s.t_ns.size))
    with_shared, with_own, with_zero = (fit_rotation(*args, object_biases=b) for b in (shared, own, zero))
    assert np.allclose(with_shared.delta_rotvec_rad, plain.delta_rotvec_rad)
    np.testing.assert_allclose(with_zero.covariance, plain.covariance, rtol=1e-9, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(with_shared.covariance - with_own.covariance) > -1e-12)
    assert np.all(np.linalg.eigvalsh(with_own.covariance - plain.covariance) > -1e-12)
    yaw = [math.degrees(math.sqrt(f.covariance[1, 1])) for f in (plain, with_own, with_shared)]
    assert yaw[2] > 2 * yaw[0] and yaw[1] < yaw[2], yaw  # a handful of tracks: their offsets dominate


def test_blocks_with_object_biases_may_shrink_the_noise_scale_to_the_floor() -> None:
    """Without object biases the noise scale is at least 1; with them it may fall to 0.3 (the spreads are whole
    objects', and a block's deviation from a reference of the same objects holds less of them)."""
    s = _track_stream(8, duration_s=120.0)

    def scales(cfg: OnlineConfig, biases: ObjectBiases | None) -> list[float]:
        blocks = detect_changes(
            s.t_ns, s.points_radar, s.uv_px, default_camera(), TRACK_SOLVER, cfg, track_ids=s.track_ids,
            object_biases=biases,
        )  # fmt: skip
        return [b.status.scale for b in blocks if b.status is not None]

    wide = _stream_biases(s)._replace(u_px=np.full(s.t_ns.size, 40.0), v_px=np.full(s.t_ns.size, 80.0))
    assert min(scales(OnlineConfig(), None)) >= 1.0
    with_wide = scales(OnlineConfig(), wide)
    assert min(with_wide) >= 0.3 - 1e-12 and with_wide[-1] < 1.0  # spreads far too wide: the data shrink them
    assert min(scales(OnlineConfig(scale_floor=0.8), wide)) >= 0.8 - 1e-12
    assert scales(OnlineConfig(object_biases=False), wide) == scales(OnlineConfig(), None)
    with pytest.raises(InputError, match="scale_floor"):
        OnlineConfig(scale_floor=0.0)


def test_correlated_track_errors_fool_the_plain_test_but_not_the_robust_one() -> None:
    """Ten stable minutes of street-like pairs: the plain χ² CUSUM raises alarm after alarm; the default test
    raises 2 when it does not know which pairs share an object's offset, and none when it does (its blocks'
    covariance then carries those offsets, ``object_biases``).  The 2 are the price of the window clip
    (``glr_clip``): the block clip stays quiet on this stream because it is blind to a shift its correlated
    blocks share, of any size (the test of the two clips above); on the real chain's 10 stable street minutes
    none of them raised one (``pipelines/bench_online.py``)."""
    stream = _track_stream(22, duration_s=600.0)
    assert len(_alarms(stream, OnlineConfig())) <= 2
    assert _alarms(stream, OnlineConfig(), _stream_biases(stream)) == []
    assert _alarms(stream, OnlineConfig(glr_clip="block")) == []
    plain = OnlineConfig(statistic="cusum", self_normalise=False, cusum_cap=None, track_debias=False)
    assert len(_alarms(stream, plain)) >= 5  # the stream reproduces the real failure mode (16 alarms)


# ------------------------------------------------------------------------------------------------------------
# the windows


NOISE = RadarNoiseModel(0.02, math.radians(0.3), math.radians(1.0))
SOLVER = SolverConfig(sampling="all", radar_noise=NOISE, pixel_sigma_px=1.0, ransac_min_iterations=50)


def test_solve_windows_finds_a_planted_jump() -> None:
    sp = _synth()
    online = OnlineConfig(window_s=10.0, step_s=5.0, reference_blocks=4)
    jumped: Any = sp.make_stream(
        3, duration_s=40.0, per_frame=2, jump_at_s=22.0, jump_deg=1.0, noise=NOISE, pixel_sigma_px=1.0
    )
    a = pairs_arrays(validate_pairs(jumped.table))
    blocks: list[Any] = []
    wins = solve_windows(a.timestamp_ns, a.points_radar, a.uv_px, jumped.intrinsics, SOLVER, online, blocks_out=blocks)
    alarms = [w for w in wins if w.change is not None and w.change.alarm]
    assert len(alarms) == 1
    assert alarms[0].end_ns - jumped.jump_time_ns <= 10e9
    assert len(blocks) == 16 and sum(b.status is not None and b.status.alarm for b in blocks) == 1
    first = wins[0].solution
    assert first is not None and rotation_error_deg(first.R_camera_radar, jumped.R_camera_radar) < 0.3
    last = wins[-1].solution
    assert last is not None and rotation_error_deg(last.R_camera_radar, jumped.R_after_jump) < 0.5
    assert rotation_error_deg(last.R_camera_radar, jumped.R_camera_radar) > 0.5

    # (the stable stream through the same path: tests/stages/test_solve.py::test_online_stable_stream_raises_no_alarm)


def test_solve_windows_reports_failed_windows_and_fails_when_none_solves() -> None:
    sp = _synth()
    s = sp.make_stream(5, duration_s=4.0, fps=1.0, per_frame=1, outlier_fraction=0.0)
    a = pairs_arrays(validate_pairs(s.table))
    with pytest.raises(CalibrationError, match="no window"):
        solve_windows(a.timestamp_ns, a.points_radar, a.uv_px, s.intrinsics, SOLVER, OnlineConfig(2.0, 1.0))


def test_summarise_detectable_counts_known_blind_and_half_degree_states() -> None:
    """NaN states (window not full) are not known; inf ones are known and blind; None entries are skipped."""
    from radlog.calib.online import ChangeStatus, summarise_detectable

    def status(deg: float, axes: tuple[float, float, float]) -> ChangeStatus:
        return ChangeStatus(0.0, 0.0, 0.0, 0.0, False, False, None, None, 1.0, deg, axes)

    nan = math.nan
    states = [
        None,
        status(nan, (nan, nan, nan)),
        status(0.4, (0.3, 0.4, 1.0)),
        status(0.6, (0.5, 0.6, 2.0)),
        status(math.inf, (math.inf, 0.7, math.inf)),
    ]
    seen = summarise_detectable(states)
    assert (seen.known, seen.blind, seen.below_half_degree) == (3, 1, 1)
    assert seen.median_deg == pytest.approx(0.6)
    assert seen.median_axes_deg == pytest.approx((0.5, 0.6, 2.0))
    empty = summarise_detectable([None, status(nan, (nan, nan, nan))])
    assert empty.known == 0 and math.isnan(empty.median_deg) and empty.median_axes_deg is None


def test_fit_rotation_refuses_object_biases_of_another_length() -> None:
    s = _track_stream(9, duration_s=3.0)
    cam = default_camera()
    short = _stream_biases(s).select(np.arange(s.t_ns.size - 1))
    with pytest.raises(InputError, match="object_biases"):
        fit_rotation(
            s.points_radar, s.uv_px, cam, s.R_camera_radar, s.t_camera_radar_m, TRACK_SOLVER, object_biases=short
        )
