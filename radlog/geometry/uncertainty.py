"""Uncertainty of an estimated extrinsic from the weighted normal equations, as 1σ in degrees and cm.

For a weighted least-squares estimate with whitened residuals (unit variance under the noise model), the
covariance of the parameters is the inverse of the Gauss–Newton normal matrix ``H = Jᵀ W J`` at the solution.
Nuisance parameters (per-point elevations, a time offset not asked about) are marginalised by taking the
corresponding block of ``H⁻¹`` (equivalently, the Schur complement of ``H``).

The pose parameters are the left perturbation ``ξ = (δω, δt)`` of :mod:`radlog.geometry.projection`:
``δω`` rotates about the camera-frame axes (rad), ``δt`` shifts the camera-frame translation (m).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.geometry.se3 import matrix_to_rotvec

FloatArray = npt.NDArray[np.float64]


class PoseUncertainty(NamedTuple):
    """1σ uncertainty of ``T_camera_radar`` (and of the time offset, when estimated)."""

    covariance: FloatArray
    """Covariance ``[6, 6]`` of ``ξ = (δω [rad], δt [m])`` (camera frame); ``[7, 7]`` with the time offset (s) last."""
    rotation_sigma_deg: tuple[float, float, float]
    """1σ of the rotation about the camera x, y, z axes (degrees)."""
    translation_sigma_cm: tuple[float, float, float]
    """1σ of the translation along the camera x, y, z axes (cm)."""
    time_offset_sigma_s: float | None
    """1σ of the radar–camera time offset (s), or None when it was not estimated."""
    chi2_per_dof: float
    """Weighted residual sum of squares over the degrees of freedom: ≈ 1 when the noise model fits the data."""
    noise_covariance: FloatArray | None = None
    """With per-object biases (:class:`radlog.geometry.pnp.ObjectBiases`): the covariance from the pairs'
    independent noise alone, which ``covariance`` extends by the objects' shared offsets; None otherwise."""
    num_objects: int = 0
    """Objects (groups of pairs) whose shared offsets ``covariance`` includes; 0 = none."""

    @property
    def rotation_sigma_total_deg(self) -> float:
        """1σ of the rotation angle, root of the summed per-axis variances (degrees)."""
        return math.sqrt(sum(s * s for s in self.rotation_sigma_deg))

    @property
    def translation_sigma_total_cm(self) -> float:
        """1σ of the translation length error, root of the summed per-axis variances (cm)."""
        return math.sqrt(sum(s * s for s in self.translation_sigma_cm))


def covariance_from_normal_matrix(normal_matrix: npt.ArrayLike) -> FloatArray:
    """``H⁻¹`` of a symmetric positive-definite normal matrix ``[P, P]``, computed stably (by eigen-decomposition).

    Raises ``np.linalg.LinAlgError`` when ``H`` is not positive definite (an unobservable direction).
    """
    h = np.asarray(normal_matrix, dtype=np.float64)
    h = 0.5 * (h + h.T)
    scale = np.sqrt(np.clip(np.diag(h), 1e-300, None))
    hs = h / np.outer(scale, scale)
    w, v = np.linalg.eigh(hs)
    if not np.all(np.isfinite(w)) or w[0] <= w[-1] * 1e-14:
        raise np.linalg.LinAlgError(f"normal matrix is singular (eigenvalue ratio {w[0] / w[-1]:.3g})")
    cov_s = (v / w) @ v.T
    return np.asarray(cov_s / np.outer(scale, scale), dtype=np.float64)


def pose_uncertainty(
    covariance: npt.ArrayLike,
    chi2_per_dof: float,
    *,
    noise_covariance: npt.ArrayLike | None = None,
    num_objects: int = 0,
) -> PoseUncertainty:
    """:class:`PoseUncertainty` from the covariance of ``(δω, δt[, δt_offset])`` (``[6, 6]`` or ``[7, 7]``)."""
    c = np.asarray(covariance, dtype=np.float64)
    sd = np.sqrt(np.clip(np.diag(c), 0.0, None))
    rot = (math.degrees(sd[0]), math.degrees(sd[1]), math.degrees(sd[2]))
    trans = (100.0 * sd[3], 100.0 * sd[4], 100.0 * sd[5])
    t_off = float(sd[6]) if c.shape[0] > 6 else None
    noise = None if noise_covariance is None else np.asarray(noise_covariance, dtype=np.float64)
    return PoseUncertainty(c, rot, trans, t_off, float(chi2_per_dof), noise, int(num_objects))


def sigmas_deg_cm(covariance: npt.ArrayLike) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Per-axis 1σ ``((rotation deg x, y, z), (translation cm x, y, z))`` of a pose covariance ``[6+, 6+]``."""
    u = pose_uncertainty(covariance, 1.0)
    return u.rotation_sigma_deg, u.translation_sigma_cm


def rotation_error_axes_rad(R_estimate: npt.ArrayLike, R_true: npt.ArrayLike) -> FloatArray:  # noqa: N803
    """The rotation error as a camera-frame rotation vector ``[3]`` (rad): ``log(R_estimate · R_trueᵀ)``.

    The same left-perturbation convention as the covariance, so ``error / sigma`` is a per-axis z-score.
    """
    return matrix_to_rotvec(np.asarray(R_estimate, dtype=np.float64) @ np.asarray(R_true, dtype=np.float64).T)
