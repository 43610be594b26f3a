"""The solver on real measurements: View-of-Delft radar points and hand-labelled image boxes, with planted errors.

The three real frames of ``../shared/data/vod-example`` (ZF FRGen21 3+1D radar, 1936x1216 camera, the rig's
calibrated ``Tr_velo_to_cam``) give target-like correspondences: for each labelled object, the centroid of the
real radar points inside its labelled 3D box (all points of an object, so a radar-side measurement) and the
centre of its labelled 2D box (an image-side measurement).  The rig's calibration is the reference, and is used
only to pick which radar points belong to which labelled box.  Gross errors are then planted in some pixels:
RANSAC must reject exactly those, and radlog's inlier RMSRE must be no worse than OpenCV's
``solvePnPRansac`` + ``solvePnPRefineLM`` on the same pairs.  Skipped where ``../shared`` is absent.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "vod-example"

pytestmark = pytest.mark.skipif(not (DATA / "calib").is_dir(), reason="../shared/data/vod-example is absent")


def _box_contains(points_cam: np.ndarray, label: list[str]) -> np.ndarray:
    """``[N]`` points (camera frame) inside a KITTI label's 3D box (h w l, bottom-centre x y z, rotation_y)."""
    h, w, length = (float(v) for v in label[8:11])
    x, y, z, ry = (float(v) for v in label[11:15])
    d = points_cam - np.array([x, y, z])
    c, s = math.cos(ry), math.sin(ry)
    # box axes: length along (cos ry, 0, -sin ry), width along (sin ry, 0, cos ry), height along -y (up)
    along = d[:, 0] * c - d[:, 2] * s
    across = d[:, 0] * s + d[:, 2] * c
    up = -d[:, 1]
    margin = 0.3
    return (
        (np.abs(along) <= length / 2 + margin)
        & (np.abs(across) <= w / 2 + margin)
        & (up >= -margin)
        & (up <= h + margin)
    )


def _real_pairs() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from radlog.radar.pointcloud import read_kitti_calib, read_kitti_points, vod_extrinsic, vod_points

    pts_all, uv_all = [], []
    R = t = K = None  # noqa: N806
    for frame in ("00549", "01047", "01201"):
        calib = read_kitti_calib(DATA / "calib" / f"{frame}.txt")
        R, t = vod_extrinsic(calib)  # noqa: N806
        K = calib.P2[:, :3]  # noqa: N806
        radar = vod_points(read_kitti_points(DATA / "radar" / f"{frame}.bin")).xyz_m
        cam = radar @ R.T + t
        for line in (DATA / "label_2d" / f"{frame}.txt").read_text().splitlines():
            f = line.split()
            if len(f) < 15 or f[0] in ("DontCare",):
                continue
            inside = _box_contains(cam, f)
            if int(np.count_nonzero(inside)) < 2:
                continue
            left, top, right, bottom = (float(v) for v in f[4:8])
            if right - left < 8 or bottom - top < 8:
                continue
            pts_all.append(radar[inside].mean(axis=0))
            uv_all.append([(left + right) / 2, (top + bottom) / 2])
    assert R is not None and t is not None and K is not None
    return np.asarray(pts_all), np.asarray(uv_all), R, t, K


def test_ransac_rejects_exactly_the_planted_errors_on_real_pairs() -> None:
    import cv2

    from radlog.geometry.metrics import rotation_error_deg
    from radlog.geometry.pnp import SolverConfig, solve_extrinsic
    from radlog.geometry.projection import camera_model, project_radar_points
    from radlog.geometry.radar_noise import RadarNoiseModel
    from radlog.geometry.se3 import rotvec_to_matrix

    pts, uv, R_ref, _t_ref, K = _real_pairs()  # noqa: N806
    n = pts.shape[0]
    assert n >= 12, f"only {n} real pairs"
    cam = camera_model(K, np.zeros(5), "plumb_bob")
    rng = np.random.default_rng(0)
    planted = np.sort(rng.choice(n, max(3, n // 5), replace=False))
    uv_bad = uv.copy()
    angle = rng.uniform(0, 2 * math.pi, planted.size)
    uv_bad[planted] += rng.uniform(250, 400, planted.size)[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)

    # an object's radar centroid and its box centre are different points of it: a noise model of that size
    noise = RadarNoiseModel(sigma_range_m=0.5, sigma_azimuth_rad=math.radians(1.5), sigma_elevation_rad=math.radians(3))
    cfg = SolverConfig(sampling="all", radar_noise=noise, pixel_sigma_px=8.0, min_points=6)
    sol = solve_extrinsic(pts, uv_bad, cam, cfg)
    rejected = sorted(set(range(n)) - set(sol.inlier_indices.tolist()))
    assert rejected == planted.tolist()
    assert rotation_error_deg(sol.R_camera_radar, R_ref) < 3.0

    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        pts.astype(np.float64), uv_bad.astype(np.float64), K, None, iterationsCount=2000, reprojectionError=40.0
    )
    assert ok and inl is not None
    idx = inl.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(pts[idx], uv_bad[idx], K, None, rvec, tvec)
    r_cv, t_cv = rotvec_to_matrix(rvec.ravel()), tvec.ravel()
    true_inliers = np.setdiff1d(np.arange(n), planted)

    def rmsre(R: np.ndarray, t: np.ndarray) -> float:  # noqa: N803
        e = project_radar_points(pts[true_inliers], R, t, cam) - uv[true_inliers]
        return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))

    assert rmsre(sol.R_camera_radar, sol.t_camera_radar_m) <= rmsre(r_cv, t_cv) * 1.001
