"""Point-cloud radars (on-chip TI detections, 4D radars): KITTI-style point files, View-of-Delft frames, clustering.

Pure numpy (plus plain file reading); nothing here knows MCAP.

* KITTI-style ``.bin`` point files: float32 little-endian, ``N x F`` row-major (:func:`read_kitti_points`).
* View-of-Delft (VoD) radar files have ``F = 7``: x, y, z (m), RCS (dBsm), v_r, v_r_compensated (m/s),
  time (s), in VoD's radar frame: **x forward, y left, z up**.  radlog's radar frame (DESIGN.md) is
  x right, y forward, z up, so ``p_radlog = R_RADLOG_VOD @ p_vod`` with ``x = -y_vod, y = x_vod, z = z_vod``
  (:func:`vod_points`).
* KITTI calibration text files (``calib/ID.txt``): ``P2`` (3 x 4 camera projection) and ``Tr_velo_to_cam``
  (3 x 4; in VoD's radar calibration it maps **radar** coordinates to the camera frame):
  :func:`read_kitti_calib`, :func:`vod_extrinsic` (-> ``T_camera_radar`` in radlog's radar frame).
* Clustering (:func:`dbscan`): density-based clustering on scaled (x, y, z, velocity) features, and
  :func:`cluster_objects`: one :class:`~radlog.radar.cfar.RadarObjects` entry per cluster, with the
  ``points-stats-v1`` embedding (:data:`POINT_EMBEDDING_FIELDS`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import CaptureFormatError, ConfigError
from radlog.radar.cfar import RadarObjects, empty_objects, objects_from_points

FloatArray = npt.NDArray[np.float64]

#: Columns of a View-of-Delft radar point file.
VOD_FIELDS: tuple[str, ...] = ("x", "y", "z", "rcs", "v_r", "v_r_compensated", "time")
#: Rotation from VoD's radar frame (x forward, y left, z up) to radlog's (x right, y forward, z up).
R_RADLOG_VOD: FloatArray = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
R_RADLOG_VOD.setflags(write=False)

#: Name of the embedding that :func:`cluster_objects` attaches.
POINT_EMBEDDING_NAME = "points-stats-v1"
#: Meaning of each element of the ``points-stats-v1`` embedding.
POINT_EMBEDDING_FIELDS: tuple[str, ...] = (
    "log(1 + number of points)",
    "mean RCS (dBsm) / 10",
    "std RCS (dBsm) / 10",
    "max RCS (dBsm) / 10",
    "mean ego-compensated radial velocity (m/s)",
    "std of the radial velocity (m/s)",
    "extent along x (m)",
    "extent along y (m)",
    "extent along z (m)",
    "radial extent (max - min range, m)",
)


# ----------------------------------------------------------------------------------------------- files


def read_kitti_points(path: str | os.PathLike[str], num_fields: int = 7) -> npt.NDArray[np.float32]:
    """Read a KITTI-style float32 point file as ``[N, num_fields]``.

    Raises:
        CaptureFormatError: unreadable, or its size is not a multiple of ``4 * num_fields`` bytes.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as err:
        raise CaptureFormatError(f"{p}: cannot read the point file: {err.strerror or err}") from err
    row = 4 * num_fields
    if len(data) % row:
        raise CaptureFormatError(
            f"{p}: {len(data)} bytes is not a whole number of {num_fields}-field float32 points ({row} bytes each)"
        )
    pts = np.frombuffer(data, dtype="<f4").reshape(-1, num_fields).astype(np.float32)
    if not np.all(np.isfinite(pts)):
        raise CaptureFormatError(f"{p}: the point file holds non-finite values")
    return pts


def write_kitti_points(path: str | os.PathLike[str], points: npt.ArrayLike) -> None:
    """Write points ``[N, F]`` as a KITTI-style float32 little-endian file."""
    a = np.ascontiguousarray(np.asarray(points, dtype="<f4"))
    if a.ndim != 2:
        raise ValueError(f"points must be [N, F], got shape {a.shape}")
    Path(path).write_bytes(a.tobytes())


class KittiCalib(NamedTuple):
    """The matrices of a KITTI calibration text file that radlog uses."""

    P2: FloatArray
    """``[3, 4]`` projection of the (left colour) camera, px."""
    Tr_velo_to_cam: FloatArray
    """``[4, 4]`` homogeneous transform from the sensor (VoD radar: its radar frame) to the camera frame."""


def read_kitti_calib(path: str | os.PathLike[str]) -> KittiCalib:
    """Parse ``P2`` and ``Tr_velo_to_cam`` from a KITTI calibration text file (``key: v v v ...`` lines).

    Raises:
        CaptureFormatError: unreadable, a key is missing, or a matrix has the wrong number of values.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise CaptureFormatError(f"{p}: cannot read the calibration file: {err}") from err
    values: dict[str, list[float]] = {}
    for lineno, line in enumerate(text.splitlines(), 1):
        key, sep, rest = line.partition(":")
        if not sep or not rest.strip():
            continue
        try:
            values[key.strip()] = [float(v) for v in rest.split()]
        except ValueError as err:
            raise CaptureFormatError(f"{p}:{lineno}: '{key.strip()}' has a non-numeric value") from err
    mats = []
    for key in ("P2", "Tr_velo_to_cam"):
        v = values.get(key)
        if v is None:
            raise CaptureFormatError(f"{p}: no '{key}' line")
        if len(v) != 12:
            raise CaptureFormatError(f"{p}: '{key}' has {len(v)} values, expected 12 (3 x 4)")
        if not all(math.isfinite(x) for x in v):
            raise CaptureFormatError(f"{p}: '{key}' has non-finite values")
        mats.append(np.array(v).reshape(3, 4))
    tr = np.vstack([mats[1], [0.0, 0.0, 0.0, 1.0]])
    return KittiCalib(P2=mats[0], Tr_velo_to_cam=tr)


def vod_extrinsic(calib: KittiCalib) -> tuple[FloatArray, FloatArray]:
    """``T_camera_radar = (R [3, 3], t [3])`` in radlog's radar frame from a VoD radar calibration.

    VoD: ``p_cam = Tr [p_vod; 1]``; radlog: ``p_vod = R_RADLOG_VOD^T p_radlog``, so
    ``R = Tr[:3, :3] R_RADLOG_VOD^T`` and ``t = Tr[:3, 3]``.  The rotation is re-orthonormalised (SVD), since
    calibration files round their values.
    """
    r = calib.Tr_velo_to_cam[:3, :3] @ R_RADLOG_VOD.T
    u, _, vt = np.linalg.svd(r)
    r = u @ vt
    if np.linalg.det(r) < 0:
        raise CaptureFormatError("Tr_velo_to_cam is not a rotation (determinant < 0)")
    return r, calib.Tr_velo_to_cam[:3, 3].copy()


class RadarPoints(NamedTuple):
    """The points of one point-cloud radar frame in radlog's radar frame (x right, y forward, z up)."""

    xyz_m: FloatArray
    """``[N, 3]`` positions (m)."""
    radial_velocity_mps: FloatArray
    """``[N]`` measured radial velocity (m/s, positive receding)."""
    velocity_compensated_mps: FloatArray
    """``[N]`` radial velocity with the ego motion removed (m/s); equal to the measured one if unknown."""
    rcs_dbsm: FloatArray
    """``[N]`` radar cross-section (dBsm); 0 if unknown."""
    time_s: FloatArray
    """``[N]`` time of the point relative to the frame (s); 0 if unknown."""


def vod_points(raw: npt.ArrayLike) -> RadarPoints:
    """VoD points ``[N, 7]`` (x fwd, y left, z up, RCS, v_r, v_r_comp, time) -> :class:`RadarPoints`.

    Raises:
        CaptureFormatError: not ``[N, 7]``.
    """
    a = np.asarray(raw, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != len(VOD_FIELDS):
        raise CaptureFormatError(f"View-of-Delft radar points must be [N, 7], got shape {list(a.shape)}")
    return RadarPoints(
        xyz_m=a[:, :3] @ R_RADLOG_VOD.T,
        radial_velocity_mps=a[:, 4].copy(),
        velocity_compensated_mps=a[:, 5].copy(),
        rcs_dbsm=a[:, 3].copy(),
        time_s=a[:, 6].copy(),
    )


# ----------------------------------------------------------------------------------------------- clustering


@dataclass(frozen=True)
class ClusterParams:
    """Options of point clustering (``radlog detect`` on point-cloud radars)."""

    eps_m: float = 1.5
    """Neighbourhood radius in the scaled feature space (m)."""
    min_points: int = 2
    """A point with at least this many neighbours (itself included) within eps is a cluster core."""
    z_weight: float = 0.5
    """Scale of z in the distance (a 4D radar's elevation is coarse; 0 ignores z)."""
    velocity_weight_s: float = 1.0
    """Seconds: 1 m/s of ego-compensated radial velocity difference counts as this many metres."""
    keep_noise: bool = False
    """Points in no cluster become single-point objects (otherwise they are dropped)."""
    max_objects: int = 128
    """At most this many objects per frame (most points first)."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        if not self.eps_m > 0:
            raise ConfigError(f"cluster eps must be > 0 m, got {self.eps_m}")
        if self.min_points < 1:
            raise ConfigError(f"cluster min points must be >= 1, got {self.min_points}")
        if self.z_weight < 0 or self.velocity_weight_s < 0:
            raise ConfigError("cluster z and velocity weights must be >= 0")
        if self.max_objects < 1:
            raise ConfigError(f"cluster max objects must be >= 1, got {self.max_objects}")


def dbscan(features: npt.ArrayLike, eps: float, min_points: int) -> npt.NDArray[np.int64]:
    """Density-based clustering (DBSCAN) of ``[N, F]`` features with Euclidean distance.

    Returns ``[N]`` labels: ``0 .. C-1`` for clusters (numbered in order of their first core point),
    ``-1`` for noise.  A core point has at least ``min_points`` points (itself included) within ``eps``;
    clusters are the connected components of core points plus the border points they reach.
    Memory is ``O(N^2)`` booleans (fine for the few thousand points of a radar frame).
    """
    f = np.asarray(features, dtype=np.float64)
    n = f.shape[0]
    labels = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return labels
    sq = np.sum(f * f, axis=1)
    d2 = sq[:, None] + sq[None, :] - 2.0 * (f @ f.T)
    near = d2 <= eps * eps + 1e-12
    core = near.sum(axis=1) >= min_points
    cluster = 0
    for seed in range(n):
        if not core[seed] or labels[seed] >= 0:
            continue
        labels[seed] = cluster
        frontier = [seed]
        while frontier:
            i = frontier.pop()
            for j in np.flatnonzero(near[i] & (labels < 0)):
                labels[j] = cluster
                if core[j]:
                    frontier.append(int(j))
        cluster += 1
    return labels


def cluster_features(points: RadarPoints, params: ClusterParams) -> FloatArray:
    """``[N, 4]`` features (x, y, z * z_weight, v_comp * velocity_weight_s) of the clustering distance."""
    return np.column_stack(
        [
            points.xyz_m[:, 0],
            points.xyz_m[:, 1],
            points.xyz_m[:, 2] * params.z_weight,
            points.velocity_compensated_mps * params.velocity_weight_s,
        ]
    )


def point_embedding(points: RadarPoints, index: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """The ``points-stats-v1`` embedding (:data:`POINT_EMBEDDING_FIELDS`) of the points ``index``."""
    i = np.asarray(index)
    xyz = points.xyz_m[i]
    rcs = points.rcs_dbsm[i]
    ranges = np.linalg.norm(xyz, axis=1)
    ext = xyz.max(axis=0) - xyz.min(axis=0)
    return np.array(
        [
            np.log1p(i.size),
            rcs.mean() / 10.0,
            rcs.std() / 10.0,
            rcs.max() / 10.0,
            points.velocity_compensated_mps[i].mean(),
            points.radial_velocity_mps[i].std(),
            ext[0],
            ext[1],
            ext[2],
            ranges.max() - ranges.min(),
        ],
        dtype=np.float32,
    )


def cluster_objects(
    points: RadarPoints, params: ClusterParams | None = None
) -> tuple[RadarObjects, npt.NDArray[np.int64]]:
    """Cluster a frame's points into objects.

    Each object is at the centroid of its points, with their mean measured radial velocity, score
    ``1 - exp(-n / 3)`` for ``n`` points (a more populated cluster is more likely a real object) and the
    ``points-stats-v1`` embedding.  Objects are ordered by number of points (most first).

    Returns:
        ``(objects, labels)``: :class:`RadarObjects` and ``[N]`` the object index of each point (-1: none).
    """
    p = params if params is not None else ClusterParams()
    p.validate()
    n = points.xyz_m.shape[0]
    labels = dbscan(cluster_features(points, p), p.eps_m, p.min_points)
    groups = [np.flatnonzero(labels == c) for c in range(int(labels.max()) + 1 if n else 0)]
    if p.keep_noise:
        groups += [np.array([i]) for i in np.flatnonzero(labels < 0)]
    groups.sort(key=lambda g: (-g.size, int(g[0])))
    groups = groups[: p.max_objects]
    object_of_point = np.full(n, -1, dtype=np.int64)
    if not groups:
        return empty_objects(len(POINT_EMBEDDING_FIELDS)), object_of_point
    for k, g in enumerate(groups):
        object_of_point[g] = k
    xyz = np.array([points.xyz_m[g].mean(axis=0) for g in groups])
    vel = np.array([points.radial_velocity_mps[g].mean() for g in groups])
    counts = np.array([g.size for g in groups])
    emb = np.stack([point_embedding(points, g) for g in groups])
    objects = objects_from_points(xyz, vel, 1.0 - np.exp(-counts / 3.0), emb, num_cells=counts)
    return objects, object_of_point


__all__ = [
    "POINT_EMBEDDING_FIELDS",
    "POINT_EMBEDDING_NAME",
    "R_RADLOG_VOD",
    "VOD_FIELDS",
    "ClusterParams",
    "KittiCalib",
    "RadarPoints",
    "cluster_features",
    "cluster_objects",
    "dbscan",
    "point_embedding",
    "read_kitti_calib",
    "read_kitti_points",
    "vod_extrinsic",
    "vod_points",
    "write_kitti_points",
]
