"""The radar→camera extrinsic from point correspondences: sampling, RANSAC PnP, weighted robust LM, covariance.

``solve_extrinsic(points_radar [N, 3], uv_px [N, 2], intrinsics, config)`` estimates ``T_camera_radar``
(``p_camera = R · p_radar + t``, DESIGN.md) in five steps:

1. **Sampling**: the paper's block-based sampling (:func:`radlog.geometry.sampling.block_sample`) or all rows.
2. **Degeneracy checks**: too few points, collinear radar or image points, all at one depth, a tiny image spread
   → :class:`radlog.errors.DegenerateGeometryError` with the reason.
3. **RANSAC** over random minimal sets (OpenCV's SQPnP / EPnP / P3P / AP3P as the minimal solver), scored MSAC-style
   by each point's Mahalanobis distance under the *propagated* measurement covariance (below), with the adaptive
   iteration count ``log(1 − confidence) / log(1 − wˢ)``.
4. **Levenberg–Marquardt** of our own on the inliers: the residual of point i is whitened by
   ``Σ_i = σ_px² I + J_i Σ_radar,i J_iᵀ`` (``J_i = ∂uv/∂p_radar``, ``Σ_radar`` from σ range / azimuth / elevation),
   so an elevation error of 5° weighs as little as it should next to an azimuth error of 1°; a robust loss
   (Huber or Cauchy) on the whitened norm; a few rounds of re-whitening and inlier re-selection.
5. **Covariance** of the estimate from the weighted normal equations (nuisance parameters marginalised),
   reported as 1σ in degrees per axis and cm per axis (:mod:`radlog.geometry.uncertainty`).  With
   ``object_biases`` (:class:`ObjectBiases`) it also carries the error the pairs of one object share: each
   object's radar point and box centre sit off its centre by an offset that lasts as long as the object is seen
   (a car's scattering corner, a person's torso height), which no number of its pairs averages away.  The
   covariance is then the sandwich ``H⁻¹ (H + Σ_k B_k B_kᵀ) H⁻¹``, ``B_k`` the response of the normal equations
   to object ``k``'s offsets (1σ each).  Without it, a minute of one person and one car claims the precision
   of thousands of independent pairs.

Radars without elevation give rows with ``points_radar[:, 2] = NaN``; their ``x, y`` are read as range
``r = hypot(x, y)`` and azimuth ``θ = atan2(x, y)`` (what a 2-D radar reports).  Each such point is constrained to
its range/azimuth arc ``r (cos φ sin θ, cos φ cos θ, sin φ)`` with its own elevation ``φ_i`` estimated as a nuisance
parameter (with a weak zero-mean prior of ``no_elevation_prior_sigma_rad``, the radar's vertical field of view),
not fixed at zero.

Time offset (optional): when the caller passes per-point velocities, a constant radar–camera time offset δ (s) is
estimated with the pose.  Convention: the image paired with a radar point stamped ``t`` shows the scene as it was at
radar-clock time ``t + δ`` (so δ > 0 when the camera's stamps lag).  The model is first order in δ:
the radar point becomes ``p_i + v_i δ`` (``velocities_radar_mps [N, 3]``, radar frame), or the pixel becomes
``uv_i − w_i δ`` (``velocities_px_per_s [N, 2]``, image motion).  Per-point timestamps are not needed for a constant
offset (the pair's time difference is already in the velocity model); drift is not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import CalibrationError, DegenerateGeometryError, InputError
from radlog.geometry.extrinsic_io import Extrinsic
from radlog.geometry.metrics import ReprojectionMetrics, reprojection_errors_px, reprojection_metrics
from radlog.geometry.projection import (
    CameraModel,
    HasIntrinsics,
    as_camera_model,
    project_radar_points,
    projection_jacobians,
)
from radlog.geometry.radar_noise import (
    RadarNoiseModel,
    cartesian_from_spherical,
    spherical_covariance_to_cartesian,
    spherical_from_cartesian,
)
from radlog.geometry.sampling import block_sample
from radlog.geometry.se3 import make_transform, matrix_to_quat, rotvec_to_matrix
from radlog.geometry.uncertainty import (
    PoseUncertainty,
    covariance_from_normal_matrix,
    pose_uncertainty,
    sigmas_deg_cm,
)

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

MinimalSolver = Literal["sqpnp", "epnp", "p3p", "ap3p"]
RobustLoss = Literal["huber", "cauchy", "none"]


@dataclass(frozen=True)
class SolverConfig:
    """Configuration of :func:`solve_extrinsic` (the ``radlog solve`` stage's solver part)."""

    sampling: Literal["blocks", "all"] = "blocks"
    """``blocks``: the paper's block-based sampling; ``all``: use every correspondence."""
    block_px: float = 20.0
    """Side of one sampling block (px)."""
    block_stride: int = 2
    """Sample every ``block_stride``-th block along each image axis (2 = every other block, as in the paper)."""
    image_size: tuple[int, int] | None = None
    """``(width, height)`` in px for block sampling; None takes ``intrinsics.width``/``height``."""
    pixel_sigma_px: float = 1.5
    """1σ of the image point's own error (detector noise), px, per axis."""
    radar_noise: RadarNoiseModel | None = field(default_factory=RadarNoiseModel)
    """Radar measurement errors propagated into the image to weight each residual; None = pixel σ only (unweighted)."""
    no_elevation_prior_sigma_rad: float = math.radians(15.0)
    """For rows without elevation (z NaN): 1σ of the zero-mean prior on the nuisance elevation (rad)."""
    minimal_solver: MinimalSolver = "sqpnp"
    """OpenCV solver run on each RANSAC sample."""
    sample_size: int = 4
    """Points per RANSAC sample (≥ 3 for sqpnp/p3p/ap3p, ≥ 4 for epnp; p3p/ap3p use 3 + the rest to score)."""
    ransac_confidence: float = 0.999
    """Probability of drawing at least one all-inlier sample, for the adaptive iteration count."""
    ransac_min_iterations: int = 100
    """Samples drawn at least (noisy minimal sets make more than the theoretical count worthwhile)."""
    ransac_max_iterations: int = 2000
    """Samples drawn at most."""
    inlier_threshold_sigma: float = 3.717
    """With ``radar_noise``: a point is an inlier when its Mahalanobis distance under ``Σ_i`` is at most this
    (3.717 = √χ²₂(0.999): a true match is rejected with probability 0.1 %)."""
    inlier_threshold_px: float = 8.0
    """Without ``radar_noise``: a point is an inlier when its reprojection error is at most this (px)."""
    robust_loss: RobustLoss = "huber"
    """Robust loss on the whitened residual norm in the refinement."""
    robust_scale: float = 2.0
    """Scale of the robust loss, in units of the whitened residual (σ)."""
    lm_max_iterations: int = 50
    """Levenberg–Marquardt iterations at most per round."""
    lm_tolerance: float = 1e-10
    """LM stops when the relative decrease of the cost falls below this."""
    refine_rounds: int = 4
    """Rounds of (re-whiten at the current estimate, LM, re-select inliers)."""
    min_points: int = 6
    """Fewest correspondences (after sampling, and inliers) accepted."""
    min_depth_spread_ratio: float = 0.05
    """Degenerate when std(range) / mean(range) of the radar points is below this (all at one depth)."""
    min_image_spread_px: float = 10.0
    """Degenerate when the image points' RMS spread along their wider principal axis is below this (px)."""
    min_collinearity_ratio: float = 0.02
    """Degenerate when the second/first principal spread of the radar or image points is below this (collinear)."""
    seed: int = 0
    """Seed of the RANSAC sampler (results are deterministic for a given seed)."""

    def __post_init__(self) -> None:
        if self.sampling not in ("blocks", "all"):
            raise InputError(f"solver sampling must be 'blocks' or 'all', got '{self.sampling}'")
        if self.minimal_solver not in ("sqpnp", "epnp", "p3p", "ap3p"):
            raise InputError(f"unknown minimal solver '{self.minimal_solver}' (sqpnp, epnp, p3p, ap3p)")
        if self.robust_loss not in ("huber", "cauchy", "none"):
            raise InputError(f"unknown robust loss '{self.robust_loss}' (huber, cauchy, none)")
        if self.sample_size < (4 if self.minimal_solver == "epnp" else 3):
            raise InputError(f"sample_size {self.sample_size} is too small for the {self.minimal_solver} solver")
        if not (self.pixel_sigma_px > 0 and self.robust_scale > 0 and self.inlier_threshold_sigma > 0):
            raise InputError("pixel_sigma_px, robust_scale and inlier_threshold_sigma must be > 0")
        if not 0.0 < self.ransac_confidence < 1.0:
            raise InputError(f"ransac_confidence must be in (0, 1), got {self.ransac_confidence}")


class PairSigmas(NamedTuple):
    """Per-correspondence 1σ errors, each ``[N]``; a NaN entry falls back to the solver's noise model.

    Upstream stages that know more than the global :class:`RadarNoiseModel` (the match stage knows each pair's
    class, and how far that class's radar point and box centre scatter about the object's centre) pass them here;
    a pairs table carries them as the ``sigma_*`` columns.
    """

    range_m: FloatArray
    """Radar point, radial (m)."""
    azimuth_rad: FloatArray
    """Radar point, azimuth (rad)."""
    elevation_rad: FloatArray
    """Radar point, elevation (rad); ignored for rows without elevation (their elevation is a nuisance)."""
    u_px: FloatArray
    """Pixel, horizontal (px)."""
    v_px: FloatArray
    """Pixel, vertical (px)."""


class ObjectBiases(NamedTuple):
    """Which object each correspondence belongs to, and the 1σ of the offsets the pairs of one object share.

    Every array is ``[N]``.  An object's radar point lies off the point its box centre stands for by an offset
    that is common to all the object's pairs (the point model corrects the class's mean offset, not one object's
    own); the solver's covariance adds those offsets' effect (module docstring).  Radar offsets are along the
    detection's horizontal line of sight, across it, and up (radar frame); pixel offsets along u and v.
    """

    group: npt.NDArray[np.int64]
    """Object of each pair (e.g. its camera track id); a negative id is an object of its own."""
    radial_m: FloatArray
    """1σ of the object's radar-point offset along the horizontal line of sight (m)."""
    tangential_m: FloatArray
    """1σ across the line of sight, horizontally (m)."""
    height_m: FloatArray
    """1σ vertically (m); ignored for rows without elevation (their elevation is a nuisance parameter)."""
    u_px: FloatArray
    """1σ of the object's box-centre offset, horizontally (px)."""
    v_px: FloatArray
    """1σ vertically (px)."""

    def select(self, rows: npt.ArrayLike) -> ObjectBiases:
        """The entries of ``rows`` (indices or a boolean mask)."""
        r = np.asarray(rows)
        return ObjectBiases(
            self.group[r], self.radial_m[r], self.tangential_m[r], self.height_m[r], self.u_px[r], self.v_px[r]
        )


@dataclass(frozen=True)
class ExtrinsicSolution:
    """The estimated ``T_camera_radar`` with its inliers, reprojection metrics and uncertainty."""

    R_camera_radar: FloatArray
    """Rotation ``[3, 3]``: ``p_camera = R · p_radar + t``."""
    t_camera_radar_m: FloatArray
    """Translation ``[3]`` (m)."""
    time_offset_s: float | None
    """Estimated time offset δ (s, see the module docstring), or None when not estimated."""
    inlier_indices: IntArray
    """Row indices (ascending) into the caller's input arrays of the final inliers."""
    sampled_indices: IntArray
    """Row indices into the input of the correspondences used (after block sampling; all rows with ``all``)."""
    num_input: int
    """Rows passed in."""
    metrics: ReprojectionMetrics
    """MARE / RMSRE (px) over the points used (``sampled_indices``) and over the inliers, with the counts."""
    uncertainty: PoseUncertainty
    """1σ of the estimate from the weighted normal equations."""
    elevation_rad: FloatArray
    """Per input row ``[num_input]``: the elevation used (measured, or estimated for rows without one) (rad)."""
    ransac_iterations: int
    """RANSAC samples drawn."""
    lm_iterations: int
    """LM iterations run in all rounds together."""

    @property
    def T_camera_radar(self) -> FloatArray:  # noqa: N802
        """4×4 homogeneous ``T_camera_radar``."""
        return make_transform(self.R_camera_radar, self.t_camera_radar_m)

    @property
    def quaternion_xyzw(self) -> FloatArray:
        """The rotation as a unit quaternion ``[4]`` (x, y, z, w), ``w ≥ 0``."""
        return matrix_to_quat(self.R_camera_radar)

    def to_extrinsic(self) -> Extrinsic:
        """The :class:`radlog.geometry.extrinsic_io.Extrinsic` (extrinsic.json) of this solution.

        DESIGN.md keys from the solution; ``uncertainty`` (1σ deg / cm, χ²/dof), ``time_offset_s`` (when
        estimated), ``num_input`` and ``ransac_iterations`` as extra keys.
        """
        m, u = self.metrics, self.uncertainty
        extra: dict[str, Any] = {
            "uncertainty": {
                "rotation_sigma_deg": [float(v) for v in u.rotation_sigma_deg],
                "translation_sigma_cm": [float(v) for v in u.translation_sigma_cm],
                "chi2_per_dof": float(u.chi2_per_dof),
            },
            "num_input": self.num_input,
            "ransac_iterations": self.ransac_iterations,
        }
        if self.time_offset_s is not None:
            extra["time_offset_s"] = float(self.time_offset_s)
            extra["uncertainty"]["time_offset_sigma_s"] = u.time_offset_sigma_s
        if u.noise_covariance is not None:
            rot_n, trans_n = sigmas_deg_cm(u.noise_covariance)
            extra["uncertainty"]["objects"] = u.num_objects
            extra["uncertainty"]["noise_only"] = {
                "rotation_sigma_deg": [float(v) for v in rot_n],
                "translation_sigma_cm": [float(v) for v in trans_n],
            }
        return Extrinsic(
            self.R_camera_radar,
            self.t_camera_radar_m,
            num_points=m.num_points,
            num_inliers=m.num_inliers,
            inlier_indices=tuple(int(i) for i in self.inlier_indices),
            mare_px={"all": m.mare_px_all, "inliers": m.mare_px_inliers},
            rmsre_px={"all": m.rmsre_px_all, "inliers": m.rmsre_px_inliers},
            extra=extra,
        )

    def to_dict(self) -> dict[str, Any]:
        """The ``extrinsic.json`` mapping (DESIGN.md keys, plus ``uncertainty`` and ``time_offset_s``)."""
        return self.to_extrinsic().to_dict()


# --------------------------------------------------------------------------------------------------------------
# the measurement model shared by RANSAC scoring and LM


@dataclass(frozen=True)
class _Problem:
    """Correspondences in solver form (rows already sampled)."""

    range_m: FloatArray  # [N]
    azimuth_rad: FloatArray  # [N]
    elevation_rad: FloatArray  # [N], NaN where not measured
    uv_px: FloatArray  # [N, 2]
    has_el: BoolArray  # [N]
    vel_radar_mps: FloatArray | None  # [N, 3]
    vel_px_per_s: FloatArray | None  # [N, 2]
    cam: CameraModel
    cfg: SolverConfig
    pixel_var_px2: FloatArray  # [N, 2] per-axis pixel variance (px²)
    sigma_rae: FloatArray | None  # [N, 3] per-row radar 1σ (range m, azimuth rad, elevation rad); NaN = model

    @property
    def n(self) -> int:
        return int(self.range_m.shape[0])

    def points(self, elevation_rad: FloatArray, time_offset_s: float) -> FloatArray:
        """Radar points ``[N, 3]`` at the given elevations and time offset."""
        p = cartesian_from_spherical(self.range_m, self.azimuth_rad, elevation_rad)
        if self.vel_radar_mps is not None and time_offset_s != 0.0:
            p = p + self.vel_radar_mps * time_offset_s
        return p

    def target_uv(self, time_offset_s: float) -> FloatArray:
        if self.vel_px_per_s is not None and time_offset_s != 0.0:
            return self.uv_px - self.vel_px_per_s * time_offset_s
        return self.uv_px

    def radar_covariance(self, elevation_rad: FloatArray, for_gating: bool) -> FloatArray | None:
        """Radar point covariances ``[N, 3, 3]`` (m²) or None for the unweighted model.

        Rows without elevation get elevation σ = the prior σ when gating at φ = 0 (RANSAC), and 0 in the
        refinement (their elevation is a parameter there).
        """
        noise = self.cfg.radar_noise
        if noise is None:
            return None
        n = self.n
        sig_r = np.full(n, noise.sigma_range_m)
        sig_az = np.full(n, noise.sigma_azimuth_rad)
        sig_el_meas = np.full(n, noise.sigma_elevation_rad)
        if self.sigma_rae is not None:
            given = self.sigma_rae
            sig_r = np.where(np.isfinite(given[:, 0]), given[:, 0], sig_r)
            sig_az = np.where(np.isfinite(given[:, 1]), given[:, 1], sig_az)
            sig_el_meas = np.where(np.isfinite(given[:, 2]), given[:, 2], sig_el_meas)
        sig_el = np.where(
            self.has_el,
            sig_el_meas,
            self.cfg.no_elevation_prior_sigma_rad if for_gating else 0.0,
        )
        return spherical_covariance_to_cartesian(self.range_m, self.azimuth_rad, elevation_rad, sig_r, sig_az, sig_el)


def _whitening(d_uv_d_point: FloatArray, cov_radar: FloatArray | None, pixel_var_px2: FloatArray) -> FloatArray:
    """Per-point whitening matrices ``W_i [N, 2, 2]``: ``W_iᵀ W_i = Σ_i⁻¹``, ``Σ_i = diag(σ_u², σ_v²) + J Σ_radar Jᵀ``.

    ``pixel_var_px2``: ``[N, 2]`` per-axis pixel variances (px²).
    """
    n = d_uv_d_point.shape[0]
    sigma = np.zeros((n, 2, 2))
    sigma[:, 0, 0] = pixel_var_px2[:, 0]
    sigma[:, 1, 1] = pixel_var_px2[:, 1]
    if cov_radar is not None:
        sigma += np.einsum("nij,njk,nlk->nil", d_uv_d_point, cov_radar, d_uv_d_point)
    bad = ~np.all(np.isfinite(sigma), axis=(1, 2))
    sigma[bad] = np.eye(2)
    chol = np.linalg.cholesky(sigma)
    w = np.linalg.inv(chol)
    w[bad] = 0.0
    return w


def _mahalanobis_sq(
    problem: _Problem,
    points_radar: FloatArray,
    R: FloatArray,  # noqa: N803
    t: FloatArray,
    cov_radar: FloatArray | None,
) -> FloatArray:
    """Squared Mahalanobis distance ``[N]`` of each residual at pose (R, t); ``inf`` behind the camera."""
    pj = projection_jacobians(points_radar, R, t, problem.cam)
    w = _whitening(pj.d_uv_d_point_radar, cov_radar, problem.pixel_var_px2)
    e = np.einsum("nij,nj->ni", w, pj.uv_px - problem.uv_px)
    d2 = np.sum(e * e, axis=1)
    return np.where(np.isfinite(d2) & (pj.depth_m > 0), d2, np.inf)


def _gate_sq(problem: _Problem) -> float:
    """Squared inlier threshold in the units of :func:`_mahalanobis_sq`."""
    cfg = problem.cfg
    if cfg.radar_noise is None:
        return (cfg.inlier_threshold_px / cfg.pixel_sigma_px) ** 2
    return cfg.inlier_threshold_sigma**2


# --------------------------------------------------------------------------------------------------------------
# RANSAC


def _minimal_poses(
    points_radar: FloatArray, xy_norm: FloatArray, solver: MinimalSolver
) -> list[tuple[FloatArray, FloatArray]]:
    """Candidate poses (R, t) from a sample: 3-D points ``[s, 3]``, undistorted normalised image points ``[s, 2]``."""
    import cv2

    eye = np.eye(3)
    out: list[tuple[FloatArray, FloatArray]] = []
    try:
        if solver in ("p3p", "ap3p"):
            flag = cv2.SOLVEPNP_P3P if solver == "p3p" else cv2.SOLVEPNP_AP3P
            count, rvecs, tvecs = cv2.solveP3P(points_radar[:3], xy_norm[:3], eye, None, flags=flag)
            for k in range(int(count)):
                out.append((rotvec_to_matrix(np.asarray(rvecs[k]).ravel()), np.asarray(tvecs[k], float).ravel()))
        else:
            flag = cv2.SOLVEPNP_SQPNP if solver == "sqpnp" else cv2.SOLVEPNP_EPNP
            ok, rvec, tvec = cv2.solvePnP(points_radar, xy_norm, eye, None, flags=flag)
            if ok:
                out.append((rotvec_to_matrix(np.asarray(rvec).ravel()), np.asarray(tvec, float).ravel()))
    except cv2.error:
        return []
    return [(r, t) for r, t in out if np.all(np.isfinite(r)) and np.all(np.isfinite(t))]


def _undistort_normalised(uv_px: FloatArray, cam: CameraModel) -> FloatArray:
    """Undistorted normalised image coordinates ``[N, 2]`` of pixels ``[N, 2]`` (OpenCV's iterative inverse)."""
    import cv2

    pts = cv2.undistortPoints(uv_px.reshape(-1, 1, 2).astype(np.float64), cam.K, cam.D)
    return np.asarray(pts, dtype=np.float64).reshape(-1, 2)


class _RansacResult:
    def __init__(self, R: FloatArray, t: FloatArray, inliers: BoolArray, iterations: int) -> None:  # noqa: N803
        self.R, self.t, self.inliers, self.iterations = R, t, inliers, iterations


def _ransac(problem: _Problem, rng: np.random.Generator) -> _RansacResult:
    cfg = problem.cfg
    el0 = np.where(problem.has_el, problem.elevation_rad, 0.0)
    pts = problem.points(el0, 0.0)
    cov = problem.radar_covariance(el0, for_gating=True)
    xy_norm = _undistort_normalised(problem.uv_px, problem.cam)
    gate2 = _gate_sq(problem)
    n = problem.n
    s = min(cfg.sample_size, n)
    best_score = math.inf
    best: tuple[FloatArray, FloatArray, BoolArray] | None = None
    needed = cfg.ransac_max_iterations
    it = 0
    while (
        it < max(cfg.ransac_min_iterations, min(needed, cfg.ransac_max_iterations)) and it < cfg.ransac_max_iterations
    ):
        it += 1
        idx = rng.choice(n, size=s, replace=False)
        for r, t in _minimal_poses(pts[idx], xy_norm[idx], cfg.minimal_solver):
            d2 = _mahalanobis_sq(problem, pts, r, t, cov)
            score = float(np.sum(np.minimum(d2, gate2)))
            if score < best_score:
                best_score = score
                inl = d2 <= gate2
                best = (r, t, inl)
                w = max(float(np.mean(inl)), 1e-9)
                denom = math.log(max(1e-300, 1.0 - w**s))
                needed = (
                    cfg.ransac_max_iterations if denom >= 0 else math.ceil(math.log(1 - cfg.ransac_confidence) / denom)
                )
    if best is None:
        raise CalibrationError(f"RANSAC found no pose: the {cfg.minimal_solver} solver failed on every sample")
    return _RansacResult(best[0], best[1], best[2], it)


# --------------------------------------------------------------------------------------------------------------
# Levenberg–Marquardt


def _robust(s: FloatArray, loss: RobustLoss, k: float) -> tuple[FloatArray, FloatArray]:
    """``(ρ(s), ρ'(s))`` of squared whitened norms ``s [N]``; ρ(s) = s for small s."""
    if loss == "none":
        return s, np.ones_like(s)
    if loss == "huber":
        root = np.sqrt(s)
        big = root > k
        rho = np.where(big, 2.0 * k * root - k * k, s)
        drho = np.where(big, k / np.where(big, root, 1.0), 1.0)
        return rho, drho
    k2 = k * k
    return k2 * np.log1p(s / k2), 1.0 / (1.0 + s / k2)


@dataclass
class _State:
    R: FloatArray
    t: FloatArray
    time_offset_s: float
    elevation_rad: FloatArray  # [N] (measured for has_el rows, estimated otherwise)


class _Linearisation:
    """Whitened residuals and Jacobians at a state, for the rows in ``rows``."""

    def __init__(self, problem: _Problem, state: _State, rows: IntArray, whiten: FloatArray, estimate_dt: bool) -> None:
        p = problem
        el = state.elevation_rad[rows]
        pts_base = cartesian_from_spherical(p.range_m[rows], p.azimuth_rad[rows], el)
        pts = pts_base
        if p.vel_radar_mps is not None:
            pts = pts_base + p.vel_radar_mps[rows] * state.time_offset_s
        pj = projection_jacobians(pts, state.R, state.t, p.cam)
        target = p.uv_px[rows]
        if p.vel_px_per_s is not None:
            target = target - p.vel_px_per_s[rows] * state.time_offset_s
        res = pj.uv_px - target
        self.valid = np.all(np.isfinite(res), axis=1) & (pj.depth_m > 0)
        res = np.where(self.valid[:, None], res, 0.0)
        jg = pj.d_uv_d_pose
        if estimate_dt:
            if p.vel_radar_mps is not None:
                jdt = np.einsum("nij,nj->ni", pj.d_uv_d_point_radar, p.vel_radar_mps[rows])
            else:
                jdt = p.vel_px_per_s[rows] if p.vel_px_per_s is not None else np.zeros((rows.size, 2))
            jg = np.concatenate([jg, jdt[:, :, None]], axis=2)
        # ∂p/∂φ on the arc
        r, th = p.range_m[rows], p.azimuth_rad[rows]
        dp_dphi = np.stack([-r * np.sin(el) * np.sin(th), -r * np.sin(el) * np.cos(th), r * np.cos(el)], axis=-1)
        jphi = np.einsum("nij,nj->ni", pj.d_uv_d_point_radar, dp_dphi)
        self.e = np.einsum("nij,nj->ni", whiten, res)
        self.jg = np.einsum("nij,njk->nik", whiten, jg)
        self.jphi = np.einsum("nij,nj->ni", whiten, jphi)
        self.jg[~self.valid] = 0.0
        self.jphi[~self.valid] = 0.0
        self.s = np.where(self.valid, np.sum(self.e * self.e, axis=1), np.inf)
        self.d_uv_d_point = pj.d_uv_d_point_radar


def _cost(problem: _Problem, lin: _Linearisation, state: _State, rows: IntArray, free_el: BoolArray) -> float:
    cfg = problem.cfg
    rho, _ = _robust(lin.s, cfg.robust_loss, cfg.robust_scale)
    prior = state.elevation_rad[rows][free_el] / cfg.no_elevation_prior_sigma_rad
    return float(np.sum(rho) + np.sum(prior * prior))


def _irls_weights(problem: _Problem, lin: _Linearisation) -> FloatArray:
    """``[N]`` robust IRLS weights of the rows of ``lin`` (0 for rows that do not project)."""
    cfg = problem.cfg
    _, w = _robust(np.where(np.isfinite(lin.s), lin.s, 0.0), cfg.robust_loss, cfg.robust_scale)
    return np.where(lin.valid, w, 0.0)


def _normal_equations(
    problem: _Problem, lin: _Linearisation, state: _State, rows: IntArray, free_el: BoolArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(H_gg [G, G], g_g [G], H_gφ [N, G], H_φφ [N], g_φ [N])`` with robust IRLS weights (H_φφ = 1 for fixed φ)."""
    cfg = problem.cfg
    w = _irls_weights(problem, lin)
    h_gg = np.einsum("n,nig,nih->gh", w, lin.jg, lin.jg)
    g_g = np.einsum("n,nig,ni->g", w, lin.jg, lin.e)
    inv_var = 1.0 / cfg.no_elevation_prior_sigma_rad**2
    phi = state.elevation_rad[rows]
    h_gphi = np.where(free_el[:, None], np.einsum("n,nig,ni->ng", w, lin.jg, lin.jphi), 0.0)
    h_phiphi = np.where(free_el, np.einsum("n,ni,ni->n", w, lin.jphi, lin.jphi) + inv_var, 1.0)
    g_phi = np.where(free_el, np.einsum("n,ni,ni->n", w, lin.jphi, lin.e) + inv_var * phi, 0.0)
    return h_gg, g_g, h_gphi, h_phiphi, g_phi


def _reduced_normal_matrix(h_gg: FloatArray, h_gphi: FloatArray, h_phiphi: FloatArray) -> FloatArray:
    """Schur complement of the per-point elevation block: the normal matrix of the global parameters alone."""
    return np.asarray(h_gg - np.einsum("ng,nh,n->gh", h_gphi, h_gphi, 1.0 / h_phiphi), dtype=np.float64)


def _apply(state: _State, delta_g: FloatArray, delta_phi: FloatArray, rows: IntArray, free_el: BoolArray) -> _State:
    el = state.elevation_rad.copy()
    el[rows[free_el]] += delta_phi[free_el]
    el = np.clip(el, -0.5 * math.pi + 1e-3, 0.5 * math.pi - 1e-3)
    dt = state.time_offset_s + (float(delta_g[6]) if delta_g.size > 6 else 0.0)
    return _State(rotvec_to_matrix(delta_g[:3]) @ state.R, state.t + delta_g[3:6], dt, el)


def _levenberg_marquardt(
    problem: _Problem, state: _State, rows: IntArray, estimate_dt: bool
) -> tuple[_State, int, FloatArray]:
    """Minimise the robust whitened cost over ``rows`` from ``state``; whitening fixed at the starting state.

    Returns the new state, the iterations run, and the whitening used.
    """
    cfg = problem.cfg
    free_el = ~problem.has_el[rows]
    lin0 = _Linearisation(problem, state, rows, np.broadcast_to(np.eye(2), (rows.size, 2, 2)), estimate_dt)
    whiten = _whitening(lin0.d_uv_d_point, _rows_cov(problem, state, rows), problem.pixel_var_px2[rows])
    lin = _Linearisation(problem, state, rows, whiten, estimate_dt)
    cost = _cost(problem, lin, state, rows, free_el)
    lam = 1e-3
    iterations = 0
    rel = math.inf
    for _ in range(cfg.lm_max_iterations):
        iterations += 1
        h_gg, g_g, h_gphi, h_phiphi, g_phi = _normal_equations(problem, lin, state, rows, free_el)
        improved = False
        for _attempt in range(10):
            hd_gg = h_gg + lam * np.diag(np.maximum(np.diag(h_gg), 1e-12))
            hd_phi = h_phiphi * (1.0 + lam)
            s_mat = hd_gg - np.einsum("ng,nh,n->gh", h_gphi, h_gphi, 1.0 / hd_phi)
            rhs = -g_g + np.einsum("ng,n->g", h_gphi, g_phi / hd_phi)
            try:
                delta_g = np.linalg.solve(s_mat, rhs)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            delta_phi = np.where(free_el, (-g_phi - h_gphi @ delta_g) / hd_phi, 0.0)
            cand = _apply(state, delta_g, delta_phi, rows, free_el)
            cand_lin = _Linearisation(problem, cand, rows, whiten, estimate_dt)
            cand_cost = _cost(problem, cand_lin, cand, rows, free_el)
            if cand_cost < cost:
                rel = (cost - cand_cost) / max(cost, 1e-300)
                state, lin, cost = cand, cand_lin, cand_cost
                lam = max(lam / 3.0, 1e-9)
                improved = True
                break
            lam *= 4.0
        if not improved or rel < cfg.lm_tolerance:
            break
    return state, iterations, whiten


def _rows_cov(problem: _Problem, state: _State, rows: IntArray) -> FloatArray | None:
    cov = problem.radar_covariance(state.elevation_rad, for_gating=False)
    return None if cov is None else cov[rows]


def _fit_free_elevations(problem: _Problem, state: _State, rows: IntArray, iterations: int = 8) -> _State:
    """Gauss–Newton on the elevation of rows without one, with the pose fixed (for rows outside the LM)."""
    free = ~problem.has_el[rows]
    if not np.any(free):
        return state
    sub = rows[free]
    inv_var = 1.0 / problem.cfg.no_elevation_prior_sigma_rad**2
    for _ in range(iterations):
        lin = _Linearisation(problem, state, sub, np.broadcast_to(np.eye(2), (sub.size, 2, 2)), False)
        px_var = np.mean(problem.pixel_var_px2[sub], axis=1)
        h = np.einsum("ni,ni->n", lin.jphi, lin.jphi) + inv_var * px_var
        g = np.einsum("ni,ni->n", lin.jphi, lin.e) + inv_var * px_var * state.elevation_rad[sub]
        step = np.where(lin.valid, -g / h, 0.0)
        state = _apply(state, np.zeros(6), step, sub, np.ones(sub.size, dtype=bool))
    return state


# --------------------------------------------------------------------------------------------------------------
# input checks and degeneracy


def _validate(
    points_radar: npt.ArrayLike,
    uv_px: npt.ArrayLike,
    velocities_radar_mps: npt.ArrayLike | None,
    velocities_px_per_s: npt.ArrayLike | None,
) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    p = np.asarray(points_radar, dtype=np.float64)
    uv = np.asarray(uv_px, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points_radar must have shape [N, 3], got {list(p.shape)}")
    if uv.ndim != 2 or uv.shape[1] != 2 or uv.shape[0] != p.shape[0]:
        raise InputError(f"uv_px must have shape [{p.shape[0]}, 2] to match points_radar, got {list(uv.shape)}")
    if not np.all(np.isfinite(p[:, :2])):
        raise InputError("points_radar has non-finite x or y (only z may be NaN, for radars without elevation)")
    if np.any(np.isinf(p[:, 2])):
        raise InputError("points_radar has an infinite z")
    if not np.all(np.isfinite(uv)):
        raise InputError("uv_px has non-finite values")
    if velocities_radar_mps is not None and velocities_px_per_s is not None:
        raise InputError("give velocities_radar_mps or velocities_px_per_s, not both")
    vr = vp = None
    if velocities_radar_mps is not None:
        vr = np.asarray(velocities_radar_mps, dtype=np.float64)
        if vr.shape != p.shape or not np.all(np.isfinite(vr)):
            raise InputError(f"velocities_radar_mps must be finite with shape {list(p.shape)}, got {list(vr.shape)}")
    if velocities_px_per_s is not None:
        vp = np.asarray(velocities_px_per_s, dtype=np.float64)
        if vp.shape != uv.shape or not np.all(np.isfinite(vp)):
            raise InputError(f"velocities_px_per_s must be finite with shape {list(uv.shape)}, got {list(vp.shape)}")
    return p, uv, vr, vp


def _validate_sigmas(sigmas: PairSigmas | None, n: int) -> FloatArray | None:
    """``[N, 5]`` (range, azimuth, elevation, u, v) 1σ from ``sigmas``, NaN where not given; None without sigmas."""
    if sigmas is None:
        return None
    cols = []
    for name in PairSigmas._fields:
        a = np.asarray(getattr(sigmas, name), dtype=np.float64)
        if a.shape != (n,):
            raise InputError(f"sigmas.{name} must have shape [{n}], got {list(a.shape)}")
        if np.any(np.isinf(a)) or np.any(a[np.isfinite(a)] <= 0.0):
            raise InputError(f"sigmas.{name} must be > 0 and finite (NaN: use the noise model)")
        cols.append(a)
    return np.stack(cols, axis=-1)


def object_bias_arrays(biases: ObjectBiases | None, n: int) -> tuple[npt.NDArray[np.int64], FloatArray] | None:
    """``(group [N], σ [N, 5])`` (radial, tangential, height m; u, v px) from ``biases`` of ``n`` pairs; None
    without them.  Raises :class:`InputError` for a wrong shape, non-integer groups or a σ not finite and >= 0."""
    if biases is None:
        return None
    group = np.asarray(biases.group)
    if group.shape != (n,) or not np.issubdtype(group.dtype, np.integer):
        raise InputError(f"object_biases.group must be [{n}] integers, got {list(group.shape)} {group.dtype}")
    cols = []
    for name in ObjectBiases._fields[1:]:
        a = np.asarray(getattr(biases, name), dtype=np.float64)
        if a.shape != (n,):
            raise InputError(f"object_biases.{name} must have shape [{n}], got {list(a.shape)}")
        if not np.all(np.isfinite(a)) or np.any(a < 0.0):
            raise InputError(f"object_biases.{name} must be finite and >= 0")
        cols.append(a)
    return group.astype(np.int64), np.stack(cols, axis=-1)


def _pixel_variances(sig: FloatArray | None, n: int, pixel_sigma_px: float) -> FloatArray:
    """``[N, 2]`` per-axis pixel variances (px²): the given σ_u, σ_v, or the config's σ where NaN."""
    if sig is None:
        return np.full((n, 2), pixel_sigma_px**2)
    uv = np.where(np.isfinite(sig[:, 3:5]), sig[:, 3:5], pixel_sigma_px)
    return np.asarray(uv**2, dtype=np.float64)


def check_degeneracy(points_radar: npt.ArrayLike, uv_px: npt.ArrayLike, config: SolverConfig, what: str = "") -> None:
    """Raise :class:`DegenerateGeometryError` when the correspondences cannot determine the extrinsic.

    Checks, in order: fewer than ``min_points``; all radar points at one depth; collinear radar points;
    tiny image spread; collinear image points.  Rows with NaN z are taken at z = 0 for the collinearity test.
    ``what`` names the set in the message (e.g. "inliers").
    """
    p = np.asarray(points_radar, dtype=np.float64).reshape(-1, 3)
    uv = np.asarray(uv_px, dtype=np.float64).reshape(-1, 2)
    label = f" {what}" if what else ""
    n = p.shape[0]
    if n < config.min_points:
        raise DegenerateGeometryError(f"too few correspondences{label}: {n} < {config.min_points}")
    range_m, az, el = spherical_from_cartesian(p)
    ratio = float(np.std(range_m) / max(float(np.mean(range_m)), 1e-12))
    if ratio < config.min_depth_spread_ratio:
        raise DegenerateGeometryError(
            f"all correspondences{label} at one depth: range spread {100 * ratio:.1f}% < "
            f"{100 * config.min_depth_spread_ratio:.1f}% of the mean range {float(np.mean(range_m)):.2f} m"
        )
    p0 = cartesian_from_spherical(range_m, az, np.where(np.isnan(el), 0.0, el))
    sv = np.linalg.svd(p0 - p0.mean(axis=0), compute_uv=False) / math.sqrt(n)
    if sv[1] < config.min_collinearity_ratio * sv[0]:
        raise DegenerateGeometryError(
            f"radar points{label} are collinear (spread {sv[0]:.2f} m along a line, {sv[1]:.3f} m across)"
        )
    svi = np.linalg.svd(uv - uv.mean(axis=0), compute_uv=False) / math.sqrt(n)
    if svi[0] < config.min_image_spread_px:
        raise DegenerateGeometryError(
            f"image points{label} span too little of the image: RMS spread {svi[0]:.1f} px < "
            f"{config.min_image_spread_px:.1f} px"
        )
    if svi[1] < config.min_collinearity_ratio * svi[0]:
        raise DegenerateGeometryError(
            f"image points{label} are collinear (spread {svi[0]:.1f} px along a line, {svi[1]:.2f} px across)"
        )


# --------------------------------------------------------------------------------------------------------------
# the solver


def solve_extrinsic(
    points_radar: npt.ArrayLike,
    uv_px: npt.ArrayLike,
    intrinsics: HasIntrinsics | CameraModel,
    config: SolverConfig | None = None,
    *,
    velocities_radar_mps: npt.ArrayLike | None = None,
    velocities_px_per_s: npt.ArrayLike | None = None,
    sigmas: PairSigmas | None = None,
    object_biases: ObjectBiases | None = None,
) -> ExtrinsicSolution:
    """Estimate ``T_camera_radar`` from radar points ``[N, 3]`` (m, radar frame; z NaN = no elevation) and their
    pixels ``uv_px [N, 2]``, for a camera ``intrinsics`` (``CameraIntrinsics`` or a :class:`CameraModel`).

    Pass ``velocities_radar_mps [N, 3]`` or ``velocities_px_per_s [N, 2]`` to estimate the time offset too (module
    docstring), ``sigmas`` (:class:`PairSigmas`) to weight each pair by its own errors instead of the config's
    noise model (NaN entries keep the model's value), and ``object_biases`` (:class:`ObjectBiases`) for a covariance
    that includes the offsets the pairs of one object share (the estimate itself does not change).  Raises
    :class:`InputError` for malformed arrays, :class:`DegenerateGeometryError` for correspondences that cannot
    determine the pose, :class:`CalibrationError` when no consensus is found.
    """
    cfg = config or SolverConfig()
    cam = as_camera_model(intrinsics)
    p_in, uv_in, vr_in, vp_in = _validate(points_radar, uv_px, velocities_radar_mps, velocities_px_per_s)
    n_in = p_in.shape[0]
    sig_in = _validate_sigmas(sigmas, n_in)
    bias_in = object_bias_arrays(object_biases, n_in)
    if cfg.sampling == "blocks":
        size = cfg.image_size
        if size is None:
            width, height = getattr(intrinsics, "width", None), getattr(intrinsics, "height", None)
            if width is None or height is None:
                raise InputError("block sampling needs the image size: set SolverConfig.image_size")
            size = (int(width), int(height))
        sampled = block_sample(uv_in, size, block_px=cfg.block_px, block_stride=cfg.block_stride)
    else:
        sampled = np.arange(n_in, dtype=np.int64)
    p, uv = p_in[sampled], uv_in[sampled]
    try:
        check_degeneracy(
            p, uv, cfg, what=f"(block sampling kept {len(sampled)} of {n_in})" if len(sampled) < n_in else ""
        )
    except DegenerateGeometryError as err:
        if cfg.sampling == "blocks" and len(sampled) < n_in:
            check_degeneracy(p_in, uv_in, cfg)  # degenerate before sampling too: that reason, without a hint
            raise DegenerateGeometryError(f"{err}; not so with every pair (sampling 'all')") from err
        raise

    range_m, az, el = spherical_from_cartesian(p)
    problem = _Problem(
        range_m=range_m,
        azimuth_rad=az,
        elevation_rad=el,
        uv_px=uv,
        has_el=~np.isnan(el),
        vel_radar_mps=None if vr_in is None else vr_in[sampled],
        vel_px_per_s=None if vp_in is None else vp_in[sampled],
        cam=cam,
        cfg=cfg,
        pixel_var_px2=_pixel_variances(sig_in, n_in, cfg.pixel_sigma_px)[sampled],
        sigma_rae=None if sig_in is None else sig_in[sampled, :3],
    )
    estimate_dt = vr_in is not None or vp_in is not None
    rng = np.random.default_rng(cfg.seed)
    ransac = _ransac(problem, rng)
    inliers = ransac.inliers
    if int(np.count_nonzero(inliers)) < cfg.min_points:
        raise CalibrationError(
            f"RANSAC found only {int(np.count_nonzero(inliers))} of {problem.n} correspondences consistent "
            f"with one pose (need {cfg.min_points}): the matches are mostly wrong or the noise model too tight"
        )
    state = _State(ransac.R, ransac.t, 0.0, np.where(problem.has_el, el, 0.0))
    all_rows = np.arange(problem.n, dtype=np.int64)
    state = _fit_free_elevations(problem, state, all_rows)
    lm_iters = 0
    gate2 = _gate_sq(problem)
    for _round in range(cfg.refine_rounds):
        rows = np.flatnonzero(inliers).astype(np.int64)
        check_degeneracy(p[rows], uv[rows], cfg, what="inliers")
        state, k, _ = _levenberg_marquardt(problem, state, rows, estimate_dt)
        lm_iters += k
        state = _fit_free_elevations(problem, state, np.flatnonzero(~inliers).astype(np.int64))
        d2 = _residual_mahalanobis_sq(problem, state)
        new_inliers = d2 <= gate2
        if np.count_nonzero(new_inliers) < cfg.min_points:
            break
        if np.array_equal(new_inliers, inliers):
            break
        inliers = new_inliers

    rows = np.flatnonzero(inliers).astype(np.int64)
    check_degeneracy(p[rows], uv[rows], cfg, what="inliers")
    uncertainty = _uncertainty(
        problem, state, rows, estimate_dt, None if bias_in is None else (bias_in[0][sampled], bias_in[1][sampled])
    )

    pts_final = problem.points(state.elevation_rad, state.time_offset_s)
    uv_proj = project_radar_points(pts_final, state.R, state.t, cam)
    errors = reprojection_errors_px(uv_proj, problem.target_uv(state.time_offset_s))
    metrics = reprojection_metrics(errors, inliers)
    elevation_out = np.full(n_in, np.nan)
    _, _, el_in = spherical_from_cartesian(p_in)
    elevation_out[:] = el_in
    elevation_out[sampled] = state.elevation_rad
    return ExtrinsicSolution(
        R_camera_radar=state.R,
        t_camera_radar_m=state.t,
        time_offset_s=state.time_offset_s if estimate_dt else None,
        inlier_indices=np.sort(sampled[inliers]),
        sampled_indices=sampled,
        num_input=n_in,
        metrics=metrics,
        uncertainty=uncertainty,
        elevation_rad=elevation_out,
        ransac_iterations=ransac.iterations,
        lm_iterations=lm_iters,
    )


def _residual_mahalanobis_sq(problem: _Problem, state: _State) -> FloatArray:
    """Squared Mahalanobis distances ``[N]`` of every row at ``state`` (rows without elevation at their fitted φ)."""
    pts = problem.points(state.elevation_rad, state.time_offset_s)
    cov = problem.radar_covariance(state.elevation_rad, for_gating=False)
    pj = projection_jacobians(pts, state.R, state.t, problem.cam)
    w = _whitening(pj.d_uv_d_point_radar, cov, problem.pixel_var_px2)
    e = np.einsum("nij,nj->ni", w, pj.uv_px - problem.target_uv(state.time_offset_s))
    d2 = np.sum(e * e, axis=1)
    return np.where(np.isfinite(d2) & (pj.depth_m > 0), d2, np.inf)


def _uncertainty(
    problem: _Problem,
    state: _State,
    rows: IntArray,
    estimate_dt: bool,
    biases: tuple[npt.NDArray[np.int64], FloatArray] | None = None,
) -> PoseUncertainty:
    """The covariance of the global parameters at ``state`` over ``rows``: ``H⁻¹`` of the reduced, robustly
    weighted normal matrix, and with ``biases`` (``group [N]``, ``σ [N, 5]``, per problem row) the sandwich
    ``H⁻¹ (H + Σ_k B_k B_kᵀ) H⁻¹`` of the module docstring."""
    free_el = ~problem.has_el[rows]
    lin0 = _Linearisation(problem, state, rows, np.broadcast_to(np.eye(2), (rows.size, 2, 2)), estimate_dt)
    whiten = _whitening(lin0.d_uv_d_point, _rows_cov(problem, state, rows), problem.pixel_var_px2[rows])
    lin = _Linearisation(problem, state, rows, whiten, estimate_dt)
    h_gg, _, h_gphi, h_phiphi, _ = _normal_equations(problem, lin, state, rows, free_el)
    reduced = _reduced_normal_matrix(h_gg, h_gphi, h_phiphi)
    try:
        cov = covariance_from_normal_matrix(reduced)
    except np.linalg.LinAlgError as err:
        raise DegenerateGeometryError(
            f"the extrinsic is not observable from these {rows.size} inliers ({err})"
        ) from err
    dof = max(2 * rows.size - reduced.shape[0] - int(np.count_nonzero(free_el)), 1)
    chi2 = float(np.sum(lin.s[lin.valid]))
    if biases is None:
        return pose_uncertainty(cov, chi2 / dof)
    group, sigma = biases[0][rows], biases[1][rows]
    response = _object_offset_response(problem, rows, lin, whiten, h_gphi, h_phiphi, sigma)  # [n, 5, G]
    meat = reduced + shared_offset_meat(response, group)
    total = cov @ meat @ cov
    num_objects = int(np.unique(group[group >= 0]).size) + int(np.count_nonzero(group < 0))
    return pose_uncertainty(0.5 * (total + total.T), chi2 / dof, noise_covariance=cov, num_objects=num_objects)


def shared_offset_meat(response: npt.ArrayLike, group: npt.ArrayLike) -> FloatArray:
    """``Σ_k B_k B_kᵀ [G, G]``: ``B_k [D, G]`` the sum over object ``k``'s rows of ``response [N, D, G]`` (how each
    row's term of the normal equations moves per 1σ of its object's ``D`` offsets); ``group [N]`` the object of
    each row, a negative one an object of its own."""
    r = np.asarray(response, dtype=np.float64)
    g = np.asarray(group, dtype=np.int64).reshape(-1)
    own = g < 0
    meat = np.einsum("ndg,ndh->gh", r[own], r[own])
    if np.any(~own):
        groups, index = np.unique(g[~own], return_inverse=True)
        summed = np.zeros((groups.size, *r.shape[1:]))
        np.add.at(summed, index, r[~own])
        meat = meat + np.einsum("kdg,kdh->gh", summed, summed)
    return np.asarray(meat, dtype=np.float64)


def object_offset_pixels(d_uv_d_point_radar: npt.ArrayLike, azimuth_rad: npt.ArrayLike) -> FloatArray:
    """``[N, 5, 2]``: the pixel change of each pair per unit of the five offsets of :class:`ObjectBiases` — the
    radar point moved 1 m along its horizontal line of sight, across it and up (radar frame), and the pixel moved
    1 px along u and v — from ``d_uv_d_point_radar [N, 2, 3]`` (px/m) and the detections' azimuths ``[N]`` (rad,
    ``x = r sinθ``, ``y = r cosθ``)."""
    jp = np.asarray(d_uv_d_point_radar, dtype=np.float64).reshape(-1, 2, 3)
    az = np.asarray(azimuth_rad, dtype=np.float64).reshape(-1)
    n = jp.shape[0]
    radial = np.stack([np.sin(az), np.cos(az), np.zeros(n)], axis=-1)
    across = np.stack([np.cos(az), -np.sin(az), np.zeros(n)], axis=-1)
    up = np.broadcast_to(np.array([0.0, 0.0, 1.0]), (n, 3))
    return np.stack(
        [
            np.einsum("nij,nj->ni", jp, radial),
            np.einsum("nij,nj->ni", jp, across),
            np.einsum("nij,nj->ni", jp, up),
            np.broadcast_to(np.array([1.0, 0.0]), (n, 2)),
            np.broadcast_to(np.array([0.0, 1.0]), (n, 2)),
        ],
        axis=1,
    )


def _object_offset_response(
    problem: _Problem,
    rows: IntArray,
    lin: _Linearisation,
    whiten: FloatArray,
    h_gphi: FloatArray,
    h_phiphi: FloatArray,
    sigma: FloatArray,
) -> FloatArray:
    """``[n, 5, G]``: how each row's term of the reduced gradient moves per 1σ of its object's five offsets.

    Offset directions: the radar point along its horizontal line of sight, across it and up (m, radar frame), and
    the pixel along u and v (px).  A row's response is ``w_i (J_gᵢ − H_gφ,i / H_φφ,i · J_φᵢ)ᵀ W_i ∂uv_i`` times the
    offset's 1σ (``∂uv_i`` the pixel change per unit offset), so that rows with a free elevation respond only
    through what their elevation cannot absorb; the robust weights are the refinement's.
    """
    w = _irls_weights(problem, lin)
    d_uv = object_offset_pixels(lin.d_uv_d_point, problem.azimuth_rad[rows])  # [n, 5, 2]
    sig = sigma.copy()
    sig[~problem.has_el[rows], 2] = 0.0  # no measured elevation: its height is the free elevation's
    de = np.einsum("nij,ndj->ndi", whiten, d_uv) * sig[:, :, None]  # whitened residual change per 1σ
    j_red = lin.jg - (h_gphi / h_phiphi[:, None])[:, None, :] * lin.jphi[:, :, None]  # [n, 2, G]
    out = np.einsum("n,nig,ndi->ndg", w, j_red, de)
    return np.asarray(np.where(lin.valid[:, None, None], out, 0.0), dtype=np.float64)
