"""Covariance of the extrinsic: linear algebra, units, and consistency with the spread over seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radlog.geometry.pnp import SolverConfig, solve_extrinsic
from radlog.geometry.synthetic import SceneConfig, make_scene
from radlog.geometry.uncertainty import covariance_from_normal_matrix, pose_uncertainty, rotation_error_axes_rad


def test_covariance_is_the_inverse_and_singular_raises() -> None:
    rng = np.random.default_rng(5)
    scale = np.array([1e3, 1e3, 1e3, 1.0, 1.0, 1.0])  # badly scaled, as px/rad next to px/m
    a = rng.normal(size=(40, 6)) * scale
    h = a.T @ a
    cov = covariance_from_normal_matrix(h)
    np.testing.assert_allclose(cov, np.linalg.inv(h), rtol=1e-8, atol=0)
    np.testing.assert_allclose(cov, cov.T, rtol=0, atol=1e-15)
    with pytest.raises(np.linalg.LinAlgError):
        covariance_from_normal_matrix(np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 0.0]))


def test_units() -> None:
    cov = np.diag([math.radians(0.5) ** 2, math.radians(1.0) ** 2, math.radians(2.0) ** 2, 0.01**2, 0.02**2, 0.03**2])
    u = pose_uncertainty(cov, 1.0)
    np.testing.assert_allclose(u.rotation_sigma_deg, [0.5, 1.0, 2.0])
    np.testing.assert_allclose(u.translation_sigma_cm, [1.0, 2.0, 3.0])
    assert u.time_offset_sigma_s is None
    assert math.isclose(u.rotation_sigma_total_deg, math.sqrt(5.25))


def test_reported_sigma_is_consistent_with_the_errors_over_seeds() -> None:
    """Per-axis rotation and translation errors divided by the reported 1σ: RMS z-score near 1 (loose bounds)."""
    z_rot: list[float] = []
    z_trans: list[float] = []
    chi2: list[float] = []
    for seed in range(16):
        scene = make_scene(np.random.default_rng(100 + seed), SceneConfig(num_points=120, outlier_fraction=0.1))
        sol = solve_extrinsic(scene.points_radar, scene.uv_px, scene.camera, SolverConfig(sampling="all", seed=seed))
        sd = np.sqrt(np.diag(sol.uncertainty.covariance))
        z_rot.extend(rotation_error_axes_rad(sol.R_camera_radar, scene.R_camera_radar) / sd[:3])
        # the pose increment is (R ← exp(δω) R, t ← t + δt): the translation error is t_est − t_true
        z_trans.extend((sol.t_camera_radar_m - scene.t_camera_radar_m) / sd[3:6])
        chi2.append(sol.uncertainty.chi2_per_dof)
    rms_rot = float(np.sqrt(np.mean(np.square(z_rot))))
    rms_trans = float(np.sqrt(np.mean(np.square(z_trans))))
    # 48 z-scores each: a correct σ gives an RMS within ~[0.8, 1.2]; allow for linearisation and outlier leakage
    print(f"RMS z rotation {rms_rot:.2f}, translation {rms_trans:.2f}, median chi2/dof {np.median(chi2):.2f}")
    assert 0.6 < rms_rot < 1.6, rms_rot
    assert 0.6 < rms_trans < 1.6, rms_trans
    assert 0.7 < float(np.median(chi2)) < 1.4


def _scene_with_object_offsets(seed: int, sigma: tuple[float, float, float, float, float]):  # type: ignore[no-untyped-def]
    """A scene whose 240 pairs belong to 8 objects (azimuth sectors), each object's pairs sharing one offset of
    its radar point (along their lines of sight, across them, up) and of its pixels, drawn with 1σ ``sigma``."""
    from radlog.geometry.pnp import ObjectBiases

    rng = np.random.default_rng(300 + seed)
    scene = make_scene(rng, SceneConfig(num_points=240, outlier_fraction=0.0))
    p, uv = scene.points_radar.copy(), scene.uv_px.copy()
    az = np.arctan2(p[:, 0], p[:, 1])
    group = np.empty(p.shape[0], dtype=np.int64)
    group[np.argsort(az)] = np.repeat(np.arange(8), 30)
    offsets = rng.normal(size=(8, 5)) * np.asarray(sigma)  # per object: radial, across, up (m); u, v (px)
    g = np.hypot(p[:, 0], p[:, 1])
    los = np.column_stack([p[:, 0] / g, p[:, 1] / g, np.zeros_like(g)])
    across = np.column_stack([p[:, 1] / g, -p[:, 0] / g, np.zeros_like(g)])
    o = offsets[group]
    p += o[:, :1] * los + o[:, 1:2] * across
    p[:, 2] += o[:, 2]
    uv += o[:, 3:5]
    n = p.shape[0]
    biases = ObjectBiases(group, *(np.full(n, s) for s in sigma))
    return scene, p, uv, biases


def test_object_offsets_make_the_reported_sigma_honest() -> None:
    """Pairs of one object share an offset: taken as independent pairs the 1σ is far too small (RMS z-score well
    above 1); with :class:`ObjectBiases` the sandwich covariance brings the z-scores back near 1, and the estimate
    itself does not move."""
    sigma = (0.3, 0.25, 0.2, 6.0, 6.0)
    z_with: list[float] = []
    z_without: list[float] = []
    for seed in range(16):
        scene, p, uv, biases = _scene_with_object_offsets(seed, sigma)
        cfg = SolverConfig(sampling="all", seed=seed)
        plain = solve_extrinsic(p, uv, scene.camera, cfg)
        sol = solve_extrinsic(p, uv, scene.camera, cfg, object_biases=biases)
        np.testing.assert_allclose(sol.R_camera_radar, plain.R_camera_radar, atol=1e-12)
        np.testing.assert_allclose(sol.t_camera_radar_m, plain.t_camera_radar_m, atol=1e-12)
        assert sol.uncertainty.num_objects == 8
        assert sol.uncertainty.noise_covariance is not None
        np.testing.assert_allclose(sol.uncertainty.noise_covariance, plain.uncertainty.covariance, rtol=1e-9)
        err = np.concatenate(
            [
                rotation_error_axes_rad(sol.R_camera_radar, scene.R_camera_radar),
                sol.t_camera_radar_m - scene.t_camera_radar_m,
            ]
        )
        z_with.extend(err / np.sqrt(np.diag(sol.uncertainty.covariance)))
        z_without.extend(err / np.sqrt(np.diag(plain.uncertainty.covariance)))
    rms_with = float(np.sqrt(np.mean(np.square(z_with))))
    rms_without = float(np.sqrt(np.mean(np.square(z_without))))
    print(f"RMS z with object offsets {rms_with:.2f}, pairs taken as independent {rms_without:.2f}")
    assert 0.6 < rms_with < 1.6, rms_with
    assert rms_without > 2.5, rms_without


def test_object_biases_input_checks() -> None:
    from radlog.errors import InputError
    from radlog.geometry.pnp import ObjectBiases

    scene, p, uv, biases = _scene_with_object_offsets(0, (0.1, 0.1, 0.1, 2.0, 2.0))
    with pytest.raises(InputError, match="group"):
        solve_extrinsic(p, uv, scene.camera, SolverConfig(sampling="all"), object_biases=biases._replace(
            group=biases.group.astype(float)))  # fmt: skip
    with pytest.raises(InputError, match="u_px"):
        bad = ObjectBiases(biases.group, biases.radial_m, biases.tangential_m, biases.height_m,
                           -biases.u_px, biases.v_px)  # fmt: skip
        solve_extrinsic(p, uv, scene.camera, SolverConfig(sampling="all"), object_biases=bad)
    with pytest.raises(InputError, match=r"\[240\]"):
        solve_extrinsic(p, uv, scene.camera, SolverConfig(sampling="all"), object_biases=biases.select(np.arange(5)))
    with pytest.raises(InputError, match="height_m"):
        short = biases._replace(height_m=biases.height_m[:5])
        solve_extrinsic(p, uv, scene.camera, SolverConfig(sampling="all"), object_biases=short)
