"""Calibration health of one log: :func:`audit_log` → an :class:`AuditRow` (never raises for a bad log).

For an MCAP log from any stage the extrinsic comes from, in this order:

1. its last valid /calib/result (``source = "result"``; residuals, inliers and 1σ as the solve stage found them;
   ``decalibrated`` when any online window of the log raised the change-point alarm);
2. else its /calib/pairs, solved here with the solve stage's defaults and /camera/calibration
   (``source = "solved-pairs"``);
3. else it cannot be audited: a ``failed`` row saying what the log lacks.

A capture directory (DCA1000 ``adc_data*.bin`` beside a radar config) is calibrated with
:func:`radlog.stages.calibrate.run_calibrate` (``source = "calibrate"``; it needs a camera detector,
``AuditConfig.camera_detector``; the nominal of a capture dir is not known, so its verdict is ``no-nominal`` at
best).  Ground truth files in a capture dir are never read.

The estimate is compared with the log's nominal /tf_static: the rotation angle between the two (deg) and the
distance between the translations (cm).  Verdicts: ``ok``; ``drift`` (difference above the thresholds, or the
online change-point test fired); ``no-nominal`` (an estimate, but nothing to compare it with); ``failed`` (no
estimate; ``error`` says why — unreadable, truncated or unrelated files land here).
"""

from __future__ import annotations

import math
import os
import socket
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from radlog.logio.topics import FrameId, Topic

VERDICTS = ("ok", "drift", "no-nominal", "failed")
"""The drift verdicts, in the order the summary lists them."""


@dataclass(frozen=True)
class AuditConfig:
    """Resolved configuration of ``radlog audit``."""

    drift_rotation_deg: float = 1.0
    """Rotation difference from the nominal (deg) above which a log is ``drift``."""
    drift_translation_cm: float = 5.0
    """Translation difference from the nominal (cm) above which a log is ``drift``."""
    solve_pairs: bool = True
    """Solve the /calib/pairs of a log that has no /calib/result (False: such a log is ``failed``)."""
    salvage: bool = False
    """Read truncated logs up to their last whole chunk instead of failing them."""
    camera_detector: str = "auto"
    """Camera detector for calibrating capture dirs (as ``radlog calibrate --camera-detector``; ``auto``: the
    built-in one, see :func:`radlog.stages.demo.choose_camera_detector`)."""
    frame_stride: int | None = 1
    """Capture dirs are calibrated on every Nth radar frame and the image nearest each (``radlog calibrate
    --frame-stride``; 2 halves the work on 30 fps data; None: auto, at most 15 radar frames a second)."""

    def validate(self) -> None:
        """Raise :class:`~radlog.errors.InputError` (:class:`~radlog.errors.ConfigError` for the frame stride)
        for an impossible option."""
        from radlog.errors import InputError
        from radlog.stages.ingest import check_frame_stride

        for name in ("drift_rotation_deg", "drift_translation_cm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"--{name.replace('_', '-')} must be a positive number, got {value}")
        check_frame_stride(self.frame_stride)


@dataclass
class AuditRow:
    """One row of the audit table (columns in this order; None is a null)."""

    log: str
    """The log's path as given (absolute for directory members)."""
    kind: str = "unknown"
    """``mcap``, ``capture`` or ``unknown``."""
    verdict: str = "failed"
    """One of :data:`VERDICTS`."""
    error: str | None = None
    """Why the log failed (one line), else null."""
    source: str | None = None
    """Where the extrinsic came from: ``result``, ``solved-pairs`` or ``calibrate``."""
    rotation_diff_deg: float | None = None
    """Angle of R_estimate · R_nominalᵀ (deg)."""
    translation_diff_cm: float | None = None
    """|t_estimate − t_nominal| (cm)."""
    qx: float | None = None
    """Estimated rotation as a unit quaternion (x, y, z, w; w ≥ 0) of T_camera_radar."""
    qy: float | None = None
    """Quaternion y."""
    qz: float | None = None
    """Quaternion z."""
    qw: float | None = None
    """Quaternion w."""
    tx_m: float | None = None
    """Estimated translation x (m, camera frame)."""
    ty_m: float | None = None
    """Estimated translation y (m)."""
    tz_m: float | None = None
    """Estimated translation z (m)."""
    mare_px_all: float | None = None
    """Mean absolute reprojection error over the points used (px)."""
    mare_px_inliers: float | None = None
    """MARE over the inliers (px)."""
    rmsre_px_all: float | None = None
    """RMS reprojection error over the points used (px)."""
    rmsre_px_inliers: float | None = None
    """RMSRE over the inliers (px)."""
    num_points: int | None = None
    """Correspondences the estimate used."""
    num_inliers: int | None = None
    """Inliers among them."""
    inlier_fraction: float | None = None
    """num_inliers / num_points."""
    rotation_sigma_deg: float | None = None
    """Largest 1σ of the rotation about the camera axes (deg)."""
    translation_sigma_cm: float | None = None
    """Largest 1σ of the translation along the camera axes (cm)."""
    decalibrated: bool | None = None
    """The log's online change-point test fired (null where the log has no online results)."""
    detectable_rotation_deg: float | None = None
    """Median over the log's online results of the smallest rotation jump the test could flag within its horizon
    (``CalibrationResult.detectable_rotation_deg``; inf: the test was blind in most windows; null where no result
    carries it).  A log whose test could not see a jump of this size says nothing about one."""
    num_results: int | None = None
    """/calib/result messages in the log."""
    num_pairs: int | None = None
    """Correspondences in /calib/pairs (the pairs without a ``cut_by``)."""
    has_nominal: bool = False
    """The log has a camera↔radar /tf_static."""
    log_start_ns: int | None = None
    """First message log time (ns)."""
    log_end_ns: int | None = None
    """Last message log time (ns)."""
    log_duration_s: float | None = None
    """log_end − log_start (s)."""
    file_bytes: int | None = None
    """Size of the log file (bytes; a capture dir: its files together)."""
    elapsed_s: float = 0.0
    """Wall time spent auditing this log (s)."""
    worker: str = ""
    """host:pid of the process that audited it."""

    def as_dict(self) -> dict[str, Any]:
        """The row as a column → value mapping."""
        return asdict(self)


def column_types() -> dict[str, str]:
    """Column name → ``str`` / ``float`` / ``int`` / ``bool`` of the audit table (from :class:`AuditRow`)."""
    out: dict[str, str] = {}
    for f in fields(AuditRow):
        text = str(f.type)
        out[f.name] = next(k for k in ("bool", "float", "int", "str") if k in text)
    return out


# ------------------------------------------------------------------------------------------------------------
# pure comparison


def extrinsic_difference(
    R_a: np.ndarray,  # noqa: N803
    t_a_m: np.ndarray,
    R_b: np.ndarray,  # noqa: N803
    t_b_m: np.ndarray,
) -> tuple[float, float]:
    """(rotation angle between ``R_a`` and ``R_b`` in degrees, distance between ``t_a_m`` and ``t_b_m`` in cm)."""
    from radlog.geometry.se3 import rotation_distance_rad

    d_rot = float(np.degrees(rotation_distance_rad(np.asarray(R_a), np.asarray(R_b))))
    d_t = float(np.linalg.norm(np.asarray(t_a_m, dtype=np.float64) - np.asarray(t_b_m, dtype=np.float64))) * 100.0
    return d_rot, d_t


def drift_verdict(
    rotation_diff_deg: float | None,
    translation_diff_cm: float | None,
    decalibrated: bool | None,
    config: AuditConfig,
) -> str:
    """``ok`` / ``drift`` / ``no-nominal`` for an estimate (differences None: the log has no nominal)."""
    if decalibrated:
        return "drift"
    if rotation_diff_deg is None or translation_diff_cm is None:
        return "no-nominal"
    if rotation_diff_deg > config.drift_rotation_deg or translation_diff_cm > config.drift_translation_cm:
        return "drift"
    return "ok"


# ------------------------------------------------------------------------------------------------------------
# reading a log


def is_capture_dir(path: Path) -> bool:
    """A DCA1000 capture directory: ``adc_data*.bin`` files beside a radar config (mmWave JSON or SDK .cfg)."""
    if not path.is_dir():
        return False
    names = [p.name for p in path.iterdir()]
    has_bin = any(n.startswith("adc_data") and n.endswith(".bin") for n in names)
    has_cfg = any(n.endswith(".mmwave.json") or n.endswith(".cfg") for n in names)
    return has_bin and has_cfg


class _LogFacts:
    """What one pass over an MCAP log finds."""

    def __init__(self) -> None:
        self.results: list[Any] = []
        self.pairs: list[Any] = []
        self.intrinsics: Any = None
        self.nominal: Any = None
        self.first_ns: int | None = None
        self.last_ns: int | None = None


def _read_log(path: str, config: AuditConfig) -> _LogFacts:
    from radlog.geometry.extrinsic_io import from_frame_transform
    from radlog.logio.reader import open_log
    from radlog.vision.intrinsics import from_foxglove_calibration

    facts = _LogFacts()
    wanted = {Topic.CALIB_RESULT, Topic.TF_STATIC, Topic.CALIB_PAIRS, Topic.CAMERA_CALIBRATION}
    with open_log(path, salvage=config.salvage) as reader:
        for m in reader.messages():
            t = m.log_time_ns
            facts.first_ns = t if facts.first_ns is None else min(facts.first_ns, t)
            facts.last_ns = t if facts.last_ns is None else max(facts.last_ns, t)
            if m.topic not in wanted:
                continue
            if m.topic == Topic.CALIB_RESULT:
                facts.results.append(m.decode())
            elif m.topic == Topic.CALIB_PAIRS:
                facts.pairs.append(m.decode())
            elif m.topic == Topic.CAMERA_CALIBRATION and facts.intrinsics is None:
                facts.intrinsics = from_foxglove_calibration(m.decode(), source=f"{path}: {m.topic}")
            elif m.topic == Topic.TF_STATIC and facts.nominal is None:
                ext = from_frame_transform(m.decode(), source=f"{path}: {m.topic}")
                if (ext.parent_frame, ext.child_frame) == (FrameId.CAMERA, FrameId.RADAR):
                    facts.nominal = ext
                elif (ext.parent_frame, ext.child_frame) == (FrameId.RADAR, FrameId.CAMERA):
                    facts.nominal = ext.inverse()
    return facts


def _fill_from_result(row: AuditRow, results: list[Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """Fill the quality columns from the last OK result; (R, t) of it, or None without one."""
    from radlog._proto.CalibrationResult_pb2 import CalibrationResult

    row.num_results = len(results)
    row.decalibrated = any(r.decalibrated for r in results) if results else None
    # known figures only: NaN while the test's window fills; 0 (unset) in results written before the field existed
    seen = [float(r.detectable_rotation_deg) for r in results if float(r.detectable_rotation_deg) > 0]
    row.detectable_rotation_deg = float(np.median(seen)) if seen else None
    ok = [r for r in results if r.status == CalibrationResult.OK and len(r.rotation_matrix) == 9]
    if not ok:
        return None
    last = ok[-1]
    row.source = "result"
    row.mare_px_all, row.mare_px_inliers = float(last.mare_px_all), float(last.mare_px_inliers)
    row.rmsre_px_all, row.rmsre_px_inliers = float(last.rmsre_px_all), float(last.rmsre_px_inliers)
    row.num_points, row.num_inliers = int(last.num_points), int(last.num_inliers)
    if len(last.rotation_sigma_deg):
        row.rotation_sigma_deg = float(max(last.rotation_sigma_deg))
    if len(last.translation_sigma_cm):
        row.translation_sigma_cm = float(max(last.translation_sigma_cm))
    r = np.asarray(last.rotation_matrix, dtype=np.float64).reshape(3, 3)
    t = np.asarray(last.translation_m, dtype=np.float64)
    if (last.parent_frame_id or FrameId.CAMERA) == FrameId.RADAR:  # stored as radar <- camera
        r, t = r.T, -r.T @ t
    return r, t


def _fill_from_solution(row: AuditRow, sol: Any, source: str) -> tuple[np.ndarray, np.ndarray]:
    m, u = sol.metrics, sol.uncertainty
    row.source = source
    row.mare_px_all, row.mare_px_inliers = float(m.mare_px_all), float(m.mare_px_inliers)
    row.rmsre_px_all, row.rmsre_px_inliers = float(m.rmsre_px_all), float(m.rmsre_px_inliers)
    row.num_points, row.num_inliers = int(m.num_points), int(m.num_inliers)
    row.rotation_sigma_deg = float(max(u.rotation_sigma_deg))
    row.translation_sigma_cm = float(max(u.translation_sigma_cm))
    return np.asarray(sol.R_camera_radar, dtype=np.float64), np.asarray(sol.t_camera_radar_m, dtype=np.float64)


def _audit_mcap(row: AuditRow, path: str, config: AuditConfig) -> tuple[tuple[np.ndarray, np.ndarray] | None, Any]:
    from radlog.errors import CalibrationError

    facts = _read_log(path, config)
    row.kind = "mcap"
    row.log_start_ns, row.log_end_ns = facts.first_ns, facts.last_ns
    if facts.first_ns is not None and facts.last_ns is not None:
        row.log_duration_s = (facts.last_ns - facts.first_ns) * 1e-9
    row.num_pairs = sum(1 for m in facts.pairs for p in m.pairs if not p.cut_by) if facts.pairs else None
    pose = _fill_from_result(row, facts.results)
    if pose is None and facts.pairs and config.solve_pairs:
        if facts.intrinsics is None:
            raise CalibrationError(f"{path}: {Topic.CALIB_PAIRS} but no {Topic.CAMERA_CALIBRATION} to solve them with")
        from radlog.calib.pairs_table import pairs_from_messages
        from radlog.stages.solve import SolveStageConfig, solve_table

        df = pairs_from_messages(facts.pairs, source=f"{path}: {Topic.CALIB_PAIRS}")
        outcome = solve_table(df, facts.intrinsics, SolveStageConfig(), source=path)
        pose = _fill_from_solution(row, outcome.solution, "solved-pairs")
    if pose is None:
        if facts.results:
            raise CalibrationError(f"{path}: no {Topic.CALIB_RESULT} in the log holds an estimate")
        lacks = f"no {Topic.CALIB_RESULT} and no {Topic.CALIB_PAIRS}"
        if facts.pairs:
            lacks = f"no {Topic.CALIB_RESULT} (and solving {Topic.CALIB_PAIRS} is off)"
        raise CalibrationError(f"{path}: {lacks}: nothing to audit (run match/solve, or audit the capture dir)")
    return pose, facts.nominal


def _audit_capture(row: AuditRow, path: Path, config: AuditConfig) -> tuple[tuple[np.ndarray, np.ndarray] | None, Any]:
    from radlog.stages.calibrate import CalibrateConfig, run_calibrate
    from radlog.stages.demo import choose_camera_detector
    from radlog.stages.detect import DetectStageConfig
    from radlog.stages.ingest import IngestConfig

    row.kind = "capture"
    row.file_bytes = sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    detector = choose_camera_detector(config.camera_detector)
    cfg = CalibrateConfig(
        ingest=IngestConfig(capture_dir=str(path), frame_stride=config.frame_stride),
        detect=DetectStageConfig(camera_detector=detector),
    )
    run = run_calibrate(cfg, json_path=None, quiet=True)
    pose = _fill_from_solution(row, run.outcome.solution, "calibrate")
    row.log_start_ns, row.log_end_ns = (int(v) for v in run.outcome.span_ns)
    row.log_duration_s = (row.log_end_ns - row.log_start_ns) * 1e-9
    row.num_pairs = int(run.match.correspondences_out)
    return pose, None


def audit_log(path: str, config: AuditConfig | None = None) -> AuditRow:
    """Audit one log (an MCAP file or a capture dir); every failure becomes a ``failed`` row with the reason."""
    from radlog.geometry.se3 import matrix_to_quat

    config = config or AuditConfig()
    t0 = time.perf_counter()
    row = AuditRow(log=str(path), worker=f"{socket.gethostname()}:{os.getpid()}")
    p = Path(path)
    try:
        if p.is_dir():
            if not is_capture_dir(p):
                raise ValueError(f"{path}: a directory that is neither a capture dir nor holds logs")
            pose, nominal = _audit_capture(row, p, config)
        else:
            if p.exists():
                row.file_bytes = p.stat().st_size
            pose, nominal = _audit_mcap(row, str(path), config)
        if pose is None:
            raise ValueError(f"{path}: no estimate")
        r, t = pose
        q = matrix_to_quat(r)
        row.qx, row.qy, row.qz, row.qw = (float(v) for v in q)
        row.tx_m, row.ty_m, row.tz_m = (float(v) for v in t)
        if row.num_points:
            row.inlier_fraction = (row.num_inliers or 0) / row.num_points
        row.has_nominal = nominal is not None
        if nominal is not None:
            row.rotation_diff_deg, row.translation_diff_cm = extrinsic_difference(r, t, nominal.R, nominal.t_m)
        row.verdict = drift_verdict(row.rotation_diff_deg, row.translation_diff_cm, row.decalibrated, config)
        row.error = None
    except KeyboardInterrupt:
        raise
    except Exception as err:
        row.verdict = "failed"
        text = " ".join(str(err).split()) or type(err).__name__
        row.error = text if str(path) in text else f"{path}: {text}"
    row.elapsed_s = time.perf_counter() - t0
    return row


__all__ = [
    "VERDICTS",
    "AuditConfig",
    "AuditRow",
    "audit_log",
    "column_types",
    "drift_verdict",
    "extrinsic_difference",
    "is_capture_dir",
]
