"""The extrinsic solver, tested the kornia way: sample a known pose, project, perturb, solve, compare."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from radlog.errors import CalibrationError, DegenerateGeometryError, InputError
from radlog.geometry.extrinsic_io import extrinsic_from_dict
from radlog.geometry.metrics import rotation_error_deg, translation_error_m
from radlog.geometry.pnp import SolverConfig, check_degeneracy, solve_extrinsic
from radlog.geometry.projection import project_radar_points
from radlog.geometry.radar_noise import RadarNoiseModel, spherical_from_cartesian
from radlog.geometry.sampling import block_sample
from radlog.geometry.synthetic import SceneConfig, default_camera, make_scene
from radlog.vision.intrinsics import CameraIntrinsics

ALL = SolverConfig(sampling="all")


def _errors(sol, scene) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    return (
        rotation_error_deg(sol.R_camera_radar, scene.R_camera_radar),
        100.0 * translation_error_m(sol.t_camera_radar_m, scene.t_camera_radar_m),
    )


def test_exact_correspondences_give_the_exact_pose() -> None:
    cfg = SceneConfig(num_points=60, outlier_fraction=0.0, pixel_sigma_px=0.0, radar_noise=RadarNoiseModel(0, 0, 0))
    for seed in range(3):
        scene = make_scene(np.random.default_rng(seed), cfg)
        sol = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, ALL)
        rot, trans = _errors(sol, scene)
        assert rot < 1e-5 and trans < 1e-4
        assert sol.metrics.num_inliers == 60 and sol.metrics.rmsre_px_inliers < 1e-5


def test_random_poses_with_radar_noise_and_outliers() -> None:
    rots, transs = [], []
    for seed in range(6):
        scene = make_scene(np.random.default_rng(10 + seed))
        sol = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, ALL)
        rot, trans = _errors(sol, scene)
        rots.append(rot)
        transs.append(trans)
        inl = np.zeros(len(scene.uv_px), dtype=bool)
        inl[sol.inlier_indices] = True
        # a wrong match that falls within 3σ of its true pixel is indistinguishable from a right one; few do
        assert np.count_nonzero(inl & scene.is_outlier) <= 0.05 * np.count_nonzero(inl)
        assert np.count_nonzero(inl & ~scene.is_outlier) >= 0.95 * np.count_nonzero(~scene.is_outlier)
        assert rot < 2.0 and trans < 40.0
    assert float(np.median(rots)) < 1.0
    assert float(np.median(transs)) < 20.0


def test_ransac_rejects_exactly_the_planted_gross_errors() -> None:
    cfg = SceneConfig(
        num_points=80,
        outlier_fraction=0.0,
        pixel_sigma_px=1.0,
        radar_noise=RadarNoiseModel(0.01, math.radians(0.1), math.radians(0.1)),
    )
    scene = make_scene(np.random.default_rng(7), cfg)
    rng = np.random.default_rng(8)
    planted = rng.choice(80, 16, replace=False)
    angle = rng.uniform(0, 2 * math.pi, planted.size)
    uv = scene.uv_px.copy()
    uv[planted] += rng.uniform(60, 200, planted.size)[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    noise = RadarNoiseModel(0.01, math.radians(0.1), math.radians(0.1))
    sol = solve_extrinsic(scene.points_radar, uv, scene.camera, SolverConfig(sampling="all", radar_noise=noise))
    assert sorted(set(range(80)) - set(sol.inlier_indices.tolist())) == sorted(planted.tolist())
    rot, trans = _errors(sol, scene)
    assert rot < 0.1 and trans < 3.0


def test_weighting_by_radar_uncertainty_beats_unweighted() -> None:
    # the unweighted solver gets a fair setup: an isotropic σ and a gate that fits the radar-induced pixel noise
    unweighted = SolverConfig(
        sampling="all", radar_noise=None, pixel_sigma_px=20.0, inlier_threshold_px=50.0, ransac_max_iterations=400
    )
    weighted, plain = [], []
    for seed in range(6):
        scene = make_scene(np.random.default_rng(20 + seed))
        weighted.append(_errors(solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, ALL), scene)[0])
        plain.append(_errors(solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, unweighted), scene)[0])
    assert float(np.median(weighted)) < 0.6 * float(np.median(plain))


def test_radar_without_elevation_estimates_elevation_as_nuisance() -> None:
    cfg = SceneConfig(no_elevation=True, elevation_limit_deg=15.0, outlier_fraction=0.1)
    rots, naive_rots, el_err, el_spread = [], [], [], []
    for seed in range(4):
        scene = make_scene(np.random.default_rng(30 + seed), cfg)
        assert np.all(np.isnan(scene.points_radar[:, 2]))
        sol = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, ALL)
        rots.append(_errors(sol, scene)[0])
        _, _, el_true = spherical_from_cartesian(scene.points_radar_true)
        inl = sol.inlier_indices
        el_err.append(float(np.median(np.abs(sol.elevation_rad[inl] - el_true[inl]))))
        el_spread.append(float(np.std(el_true)))
        flat = scene.points_radar.copy()
        flat[:, 2] = 0.0  # the naive alternative: elevation taken as zero (with the usual 5° σ)
        naive_rots.append(_errors(solve_extrinsic(flat, scene.uv_px, scene.camera, ALL), scene)[0])
    assert float(np.median(rots)) < 2.0
    assert float(np.median(rots)) < 0.6 * float(np.median(naive_rots))
    assert float(np.median(el_err)) < 0.3 * float(np.median(el_spread))


@pytest.mark.parametrize("kind", ["radar", "pixel"])
def test_time_offset_estimation(kind: str) -> None:
    scene = make_scene(np.random.default_rng(40), SceneConfig(outlier_fraction=0.1))
    rng = np.random.default_rng(41)
    n = len(scene.uv_px)
    v = rng.normal(0.0, 8.0, (n, 3)) * np.array([1.0, 1.0, 0.1])  # m/s, mostly horizontal
    dt_true = 0.04
    r, t, cam = scene.R_camera_radar, scene.t_camera_radar_m, scene.camera
    uv = project_radar_points(scene.points_radar_true + v * dt_true, r, t, cam) + rng.normal(0.0, 1.5, (n, 2))
    uv[scene.is_outlier] = scene.uv_px[scene.is_outlier]
    if kind == "radar":
        sol = solve_extrinsic(scene.points_radar, uv, cam, ALL, velocities_radar_mps=v)
    else:
        h = 1e-3
        w = (
            project_radar_points(scene.points_radar_true + v * (dt_true + h), r, t, cam)
            - project_radar_points(scene.points_radar_true + v * (dt_true - h), r, t, cam)
        ) / (2 * h)
        sol = solve_extrinsic(scene.points_radar, uv, cam, ALL, velocities_px_per_s=w)
    sigma = sol.uncertainty.time_offset_sigma_s
    assert sol.time_offset_s is not None and sigma is not None
    assert sigma < 0.005
    assert abs(sol.time_offset_s - dt_true) < 4 * sigma
    assert sol.uncertainty.covariance.shape == (7, 7)
    assert "time_offset_s" in sol.to_dict()


def test_block_sampling_path_and_solution_record() -> None:
    scene = make_scene(np.random.default_rng(50), SceneConfig(num_points=800))
    cfg = SolverConfig(image_size=(1280, 720))
    sol = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, cfg)
    expected = block_sample(scene.uv_px, (1280, 720), block_px=20.0, block_stride=2)
    assert sol.sampled_indices.tolist() == expected.tolist()
    assert set(sol.inlier_indices.tolist()) <= set(sol.sampled_indices.tolist())
    assert sol.metrics.num_points == expected.size and sol.num_input == 800
    assert rotation_error_deg(sol.R_camera_radar, scene.R_camera_radar) < 3.0
    record = json.loads(json.dumps(sol.to_dict()))
    for key in ("rotation_matrix", "translation_m", "quaternion_xyzw", "num_points", "num_inliers", "inlier_indices"):
        assert key in record
    assert set(record["mare_px"]) == {"all", "inliers"} and set(record["rmsre_px"]) == {"all", "inliers"}
    assert record["mare_px"]["inliers"] <= record["rmsre_px"]["inliers"]
    np.testing.assert_allclose(sol.T_camera_radar[:3, :3], sol.R_camera_radar)
    assert sol.to_extrinsic().allclose(extrinsic_from_dict(record))


def test_accepts_camera_intrinsics_and_uses_its_image_size() -> None:
    scene = make_scene(np.random.default_rng(55), SceneConfig(num_points=600))
    intr = CameraIntrinsics(
        width=1280, height=720, K=scene.camera.K, distortion_model="plumb_bob", D=scene.camera.D[:5]
    )
    sol = solve_extrinsic(scene.points_radar, scene.uv_px, intr, SolverConfig())
    assert sol.sampled_indices.size < 600
    assert rotation_error_deg(sol.R_camera_radar, scene.R_camera_radar) < 3.0


def test_deterministic_for_a_seed() -> None:
    scene = make_scene(np.random.default_rng(60), SceneConfig(num_points=100))
    a = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, ALL)
    b = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, ALL)
    np.testing.assert_array_equal(a.R_camera_radar, b.R_camera_radar)
    np.testing.assert_array_equal(a.inlier_indices, b.inlier_indices)


def _good(n: int = 30) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(70)
    pts = np.stack([rng.uniform(-5, 5, n), rng.uniform(3, 25, n), rng.uniform(-1, 2, n)], axis=1)
    uv = np.stack([rng.uniform(0, 1280, n), rng.uniform(0, 720, n)], axis=1)
    return pts, uv


def test_degenerate_geometry_is_reported_with_the_reason() -> None:
    assert issubclass(DegenerateGeometryError, CalibrationError) and DegenerateGeometryError.exit_code == 1
    pts, uv = _good()
    check_degeneracy(pts, uv, ALL)  # the good set passes
    with pytest.raises(DegenerateGeometryError, match="too few"):
        check_degeneracy(pts[:5], uv[:5], ALL)
    one_depth = pts / np.linalg.norm(pts, axis=1, keepdims=True) * 10.0
    with pytest.raises(DegenerateGeometryError, match="one depth"):
        check_degeneracy(one_depth, uv, ALL)
    line = np.outer(np.linspace(3, 25, 30), [0.2, 1.0, 0.05])
    with pytest.raises(DegenerateGeometryError, match="radar points are collinear"):
        check_degeneracy(line, uv, ALL)
    with pytest.raises(DegenerateGeometryError, match="span too little"):
        check_degeneracy(pts, 640.0 + np.random.default_rng(1).uniform(-3, 3, (30, 2)), ALL)
    uv_line = np.stack([np.linspace(0, 1200, 30), 0.3 * np.linspace(0, 1200, 30)], axis=1)
    with pytest.raises(DegenerateGeometryError, match="image points are collinear"):
        check_degeneracy(pts, uv_line, ALL)


def test_degenerate_scene_through_the_solver() -> None:
    # all targets on one ray from the camera: one pixel, collinear radar points
    cam = default_camera()
    pts = np.outer(np.linspace(3, 25, 20), [0.1, 1.0, 0.0])
    uv = np.tile([[700.0, 360.0]], (20, 1))
    with pytest.raises(DegenerateGeometryError):
        solve_extrinsic(pts, uv, cam, ALL)


def test_pairs_that_block_sampling_thins_to_too_few_say_so() -> None:
    # 200 pairs of 4 objects: each object's pixels fall in one 20-px block, so blocks keep about 4 rows
    rng = np.random.default_rng(75)
    scene = make_scene(rng, SceneConfig(num_points=4))
    cam = scene.camera
    centres = scene.points_radar
    pts = np.repeat(centres, 50, axis=0) + rng.normal(0.0, 0.01, (200, 3))
    uv = project_radar_points(pts, scene.R_camera_radar, scene.t_camera_radar_m, cam)
    blocks = SolverConfig(image_size=(1280, 720))
    with pytest.raises(DegenerateGeometryError, match=r"block sampling kept \d+ of 200.*not so with every pair"):
        solve_extrinsic(pts, uv, cam, blocks)
    # degenerate before sampling too: the reason alone, without the hint
    line = np.outer(np.linspace(3, 25, 200), [0.2, 1.0, 0.05])
    with pytest.raises(DegenerateGeometryError, match=r"^radar points are collinear \(spread [^;]*\)$"):
        solve_extrinsic(line, uv, cam, blocks)
    sol = solve_extrinsic(pts, uv, cam, ALL)
    assert rotation_error_deg(sol.R_camera_radar, scene.R_camera_radar) < 1.0


def test_no_consensus_is_a_calibration_error() -> None:
    pts, uv = _good(40)  # random pixels: nothing consistent (under an accurate radar, so the gate is tight)
    noise = RadarNoiseModel(0.01, math.radians(0.1), math.radians(0.1))
    cfg = SolverConfig(sampling="all", radar_noise=noise, ransac_max_iterations=200)
    with pytest.raises(CalibrationError, match="consistent"):
        solve_extrinsic(pts, uv, default_camera(), cfg)


def test_bad_input_is_an_input_error() -> None:
    pts, uv = _good()
    cam = default_camera()
    with pytest.raises(InputError, match="points_radar"):
        solve_extrinsic(pts[:, :2], uv, cam, ALL)
    with pytest.raises(InputError, match="uv_px"):
        solve_extrinsic(pts, uv[:-1], cam, ALL)
    bad = uv.copy()
    bad[3, 0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        solve_extrinsic(pts, bad, cam, ALL)
    with pytest.raises(InputError, match="not both"):
        solve_extrinsic(pts, uv, cam, ALL, velocities_radar_mps=pts, velocities_px_per_s=uv)
    with pytest.raises(InputError, match="image size"):
        solve_extrinsic(pts, uv, cam, SolverConfig())
    with pytest.raises(InputError, match="sampling"):
        SolverConfig(sampling="some")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("solver", "sample_size", "loss"),
    [("epnp", 5, "huber"), ("p3p", 3, "cauchy"), ("ap3p", 3, "huber"), ("sqpnp", 6, "none")],
)
def test_minimal_solvers_and_losses(solver: str, sample_size: int, loss: str) -> None:
    scene = make_scene(np.random.default_rng(80), SceneConfig(num_points=150))
    cfg = SolverConfig(sampling="all", minimal_solver=solver, sample_size=sample_size, robust_loss=loss)  # type: ignore[arg-type]
    sol = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, cfg)
    rot, trans = _errors(sol, scene)
    assert rot < 2.0 and trans < 40.0
    assert np.count_nonzero(scene.is_outlier[sol.inlier_indices]) <= 0.05 * sol.inlier_indices.size


def test_per_pair_sigmas_weight_noisy_pairs_down() -> None:
    """Half the pairs scatter 8x wider in azimuth (a car's loosely placed point): weighting each pair by its own
    sigma (PairSigmas) beats one global noise model that fits neither half."""
    from radlog.geometry.pnp import PairSigmas
    from radlog.geometry.radar_noise import cartesian_from_spherical

    cfg = SceneConfig(num_points=300, outlier_fraction=0.0, radar_noise=RadarNoiseModel(0.05, math.radians(0.5), 0.02))
    plain, weighted = [], []
    for seed in range(5):
        rng = np.random.default_rng(200 + seed)
        scene = make_scene(rng, cfg)
        noisy = np.arange(300) % 2 == 1
        r, az, el = spherical_from_cartesian(scene.points_radar)
        az = az + np.where(noisy, rng.normal(0.0, math.radians(4.0), 300), 0.0)
        pts = cartesian_from_spherical(r, az, el)
        sol_a = solve_extrinsic(pts, scene.uv_px, scene.camera, ALL)
        sig_az = np.where(noisy, math.radians(4.0), math.radians(0.5))
        nan = np.full(300, np.nan)
        sol_b = solve_extrinsic(pts, scene.uv_px, scene.camera, ALL, sigmas=PairSigmas(nan, sig_az, nan, nan, nan))
        plain.append(_errors(sol_a, scene)[0])
        weighted.append(_errors(sol_b, scene)[0])
        # the reported 1σ knows which pairs to trust: it shrinks with the right weights
        assert sol_b.metrics.num_inliers >= 0.97 * 300
    assert float(np.median(weighted)) < 0.7 * float(np.median(plain))


def test_bad_pair_sigmas_are_input_errors() -> None:
    from radlog.geometry.pnp import PairSigmas

    scene = make_scene(np.random.default_rng(3), SceneConfig(num_points=40, outlier_fraction=0.0))
    ones = np.ones(40)
    with pytest.raises(InputError, match=r"sigmas\.range_m must have shape"):
        solve_extrinsic(
            scene.points_radar, scene.uv_px, scene.camera, ALL, sigmas=PairSigmas(ones[:3], ones, ones, ones, ones)
        )
    with pytest.raises(InputError, match=r"sigmas\.u_px must be > 0"):
        solve_extrinsic(
            scene.points_radar, scene.uv_px, scene.camera, ALL, sigmas=PairSigmas(ones, ones, ones, -ones, ones)
        )
