"""The ``solve`` stage: /calib/pairs + /camera/calibration -> /calib/extrinsic + /calib/result (+ extrinsic.json).

Two entry points share one core (:func:`solve_table`, no I/O beyond what it is handed):

* :func:`run_solve_log`: reads an MCAP log (path or ``-``) — the pairs of every /calib/pairs message, the first
  /camera/calibration (or ``--intrinsics``), the first /camera/image (its size must match the intrinsics) and a
  nominal /tf_static when there is one — and, with an output, writes it through :func:`radlog.logio.run_stage`
  (input channels copied, /calib/extrinsic and /calib/result added).  The solve runs when the log has been read
  (the pairs of the whole log are pooled), so a failure leaves no output behind.
* :func:`run_solve_table`: a pairs table (parquet) and an intrinsics file; the MCAP output is optional and then
  holds /camera/calibration, /calib/pairs, /calib/extrinsic and /calib/result.

Batch mode gives one estimate over all pairs; online mode (``OnlineConfig``) one per window, in time order, with
the change-point test of :mod:`radlog.calib.online`; extrinsic.json then holds the estimate over the pairs after
the last decalibration alarm (all pairs when there was none).  extrinsic.json and the ROS YAML are written
atomically after the MCAP output.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.calib.online import OnlineConfig, PoseEstimate, WindowResult, solve_windows, summarise_detectable
from radlog.errors import CalibrationError, InputError, LogFormatError
from radlog.fsutil import atomic_write_text, check_writable
from radlog.geometry.extrinsic_io import Extrinsic, from_frame_transform, save_extrinsic, to_frame_transform
from radlog.geometry.pnp import ExtrinsicSolution, ObjectBiases, PairSigmas, SolverConfig, solve_extrinsic
from radlog.geometry.uncertainty import sigmas_deg_cm
from radlog.logio.stage import OutMessage, StageSpec
from radlog.logio.topics import FrameId, Topic

if TYPE_CHECKING:
    import polars as pl

    from radlog.logio.records import LogMessage
    from radlog.vision.intrinsics import CameraIntrinsics

IntArray = npt.NDArray[np.int64]

SPEC = StageSpec(
    "solve",
    consumes={Topic.CALIB_PAIRS, Topic.CAMERA_CALIBRATION, Topic.CAMERA_IMAGE, Topic.TF_STATIC},
    produces={Topic.CALIB_EXTRINSIC, Topic.CALIB_RESULT},
    requires={Topic.CALIB_PAIRS},
)
"""Channel contract (/camera/calibration is required unless --intrinsics is given; checked at the end)."""


@dataclass(frozen=True)
class SolveStageConfig:
    """Resolved configuration of ``radlog solve`` (recorded as provenance)."""

    solver: SolverConfig = field(default_factory=SolverConfig)
    """Sampling, RANSAC, robust LM and noise model of the solver."""
    online: OnlineConfig | None = None
    """Windowed solving and decalibration test; None = one batch estimate over all pairs."""
    estimate_time_offset: bool = False
    """Estimate the radar–camera time offset (needs velocity or image-motion columns in the pairs)."""
    min_score: float = 0.0
    """Pairs with a match score below this are left out before solving."""
    pair_sigmas: bool = True
    """Weight each pair by its own ``sigma_*`` columns where the table has them (the match stage's point-pair
    model); False: every pair by the solver's global noise model."""
    object_biases: bool = True
    """Let the reported covariance carry the offsets the pairs of one object share (the pairs grouped by
    ``camera_object_id``, each class's spreads from the point model; :class:`~radlog.geometry.pnp.ObjectBiases`).
    Needs the ``camera_object_id`` and ``class_name`` columns; the estimate itself is unchanged.  False: the
    covariance of independent pairs (what the pairs' own noise alone allows)."""
    point_model: str | None = None
    """Point-pair model JSON the object spreads come from (None: the shipped one, as ``radlog match`` uses;
    ``prior``: the unfitted prior)."""
    compression: str = "zstd"
    """MCAP chunk compression of the output: zstd, lz4 or none."""

    def validate(self) -> None:
        """Raise :class:`InputError` for an impossible option."""
        if self.compression not in ("zstd", "lz4", "none"):
            raise InputError(f"unknown compression '{self.compression}' (zstd, lz4 or none)")
        if not math.isfinite(self.min_score):
            raise InputError(f"--min-score must be finite, got {self.min_score}")


class SolveOutcome(NamedTuple):
    """What :func:`solve_table` found."""

    solution: ExtrinsicSolution
    """The final estimate (batch: all pairs; online: the pairs after the last alarm)."""
    rows: IntArray
    """Table rows passed to ``solution`` (its indices are local to these)."""
    extrinsic: Extrinsic
    """``solution`` as extrinsic.json content, inlier indices as table rows."""
    windows: list[WindowResult]
    """Online windows in time order (empty in batch mode); their ``rows`` index the table."""
    span_ns: tuple[int, int]
    """First and last pair time used by ``solution`` (ns)."""
    num_table_rows: int
    """Rows of the table (before the score filter)."""


# ------------------------------------------------------------------------------------------------------------
# the core


def solve_table(
    df: pl.DataFrame,
    intrinsics: CameraIntrinsics,
    config: SolveStageConfig,
    *,
    nominal: Extrinsic | None = None,
    source: str = "pairs",
) -> SolveOutcome:
    """Solve a validated pairs table (:func:`radlog.calib.pairs_table.validate_pairs`) with ``intrinsics``.

    Raises :class:`InputError` for options the table cannot serve (time offset without motion columns, a
    nominal reference without a nominal extrinsic), :class:`CalibrationError` /
    :class:`~radlog.errors.DegenerateGeometryError` when no estimate can be reached.
    """
    from radlog.calib.pairs_table import (
        IMAGE_MOTION_COLUMNS,
        RADAR_VELOCITY_COLUMNS,
        correspondence_rows,
        pairs_arrays,
    )

    config.validate()
    arrays = pairs_arrays(df)
    usable = correspondence_rows(df)  # matches whose box or radar extent is cut are no correspondences
    if usable.size == 0:
        raise CalibrationError(
            f"{source}: none of the {df.height} pairs is a correspondence (every match is cut: column cut_by)"
        )
    keep = usable[arrays.score[usable] >= config.min_score]
    if keep.size == 0:
        raise CalibrationError(f"{source}: no pair has a score >= {config.min_score:g}")
    vr = vp = None
    if config.estimate_time_offset:
        if arrays.velocities_radar_mps is not None:
            vr = arrays.velocities_radar_mps[keep]
        elif arrays.velocities_px_per_s is not None:
            vp = arrays.velocities_px_per_s[keep]
        else:
            raise InputError(
                f"{source}: --estimate-time-offset needs the motion of each pair: columns "
                f"{', '.join(IMAGE_MOTION_COLUMNS)} (px/s) or {', '.join(RADAR_VELOCITY_COLUMNS)} (m/s), "
                "set for every row"
            )
    t_ns, pts, uv = arrays.timestamp_ns[keep], arrays.points_radar[keep], arrays.uv_px[keep]
    sig = arrays.sigmas[keep] if (config.pair_sigmas and arrays.sigmas is not None) else None
    track_ids = _track_ids(df, keep)
    biases = pair_object_biases(df, keep, track_ids, arrays.sigmas, config) if config.object_biases else None
    solver = config.solver
    if solver.sampling == "blocks" and solver.image_size is None:
        solver = replace(solver, image_size=(intrinsics.width, intrinsics.height))
    windows: list[WindowResult] = []
    if config.online is None:
        sel = np.arange(keep.size, dtype=np.int64)
    else:
        nominal_est = None
        if nominal is not None:
            nominal_est = PoseEstimate(int(t_ns.min()), nominal.R, nominal.t_m, np.zeros((6, 6)))
        windows = solve_windows(
            t_ns,
            pts,
            uv,
            intrinsics,
            solver,
            config.online,
            nominal=nominal_est,
            velocities_radar_mps=vr,
            velocities_px_per_s=vp,
            track_ids=track_ids,
            sigmas=sig,
            object_biases=biases,
        )
        windows = [w._replace(rows=keep[w.rows]) for w in windows]
        # the final estimate uses the pairs after the latest alarm (those between the estimated change and the
        # alarm may still hold the old mount: the change-time estimate errs early)
        alarm_ns = next((w.change.alarm_time_ns for w in reversed(windows) if w.change is not None), None)
        sel = np.arange(keep.size, dtype=np.int64)
        if alarm_ns is not None:
            sel = np.flatnonzero(t_ns > alarm_ns).astype(np.int64)
    try:
        sol = solve_extrinsic(
            pts[sel],
            uv[sel],
            intrinsics,  # type: ignore[arg-type]  # HasIntrinsics wants settable K, D
            solver,
            velocities_radar_mps=None if vr is None else vr[sel],
            velocities_px_per_s=None if vp is None else vp[sel],
            sigmas=None if sig is None else PairSigmas(*(sig[sel, i] for i in range(5))),
            object_biases=None if biases is None else biases.select(sel),
        )
        rows = keep[sel]
    except CalibrationError:
        last = next((w for w in reversed(windows) if w.solution is not None), None)
        if last is None:
            raise
        sol, rows = last.solution, last.rows  # type: ignore[assignment]
    ext = _extrinsic_for_table(sol, rows, config, windows)
    used_t = arrays.timestamp_ns[rows]
    return SolveOutcome(sol, rows, ext, windows, (int(used_t.min()), int(used_t.max())), df.height)


def pair_object_biases(
    df: pl.DataFrame,
    keep: IntArray,
    group: IntArray | None,
    sigmas: npt.NDArray[np.float64] | None,
    config: SolveStageConfig,
) -> ObjectBiases | None:
    """The kept rows' objects (``group``: their camera tracks, :func:`_track_ids`) and the spreads of the offsets
    each object's pairs share, from the point model by class; None when the table lacks ``camera_object_id`` or
    ``class_name``."""
    from radlog.calib.point_model import load_point_model

    if group is None or "class_name" not in df.columns:
        return None
    model = load_point_model(config.point_model)
    classes = [str(c) for c in df["class_name"].fill_null("").to_list()]
    nan = np.full(df.height, np.nan)
    su = sigmas[:, 3] if sigmas is not None else nan
    sv = sigmas[:, 4] if sigmas is not None else nan
    spreads = model.object_biases([classes[i] for i in keep], su[keep], sv[keep])
    return ObjectBiases(group, *spreads)


def _track_ids(df: pl.DataFrame, keep: IntArray) -> IntArray | None:
    """The camera track of each kept row (``camera_object_id``; -1 where null), or None without the column."""
    if "camera_object_id" not in df.columns:
        return None
    ids = df["camera_object_id"].fill_null(-1).to_numpy().astype(np.int64)
    return np.asarray(ids[keep], dtype=np.int64)


def detectable_summary(windows: list[WindowResult]) -> dict[str, Any]:
    """What the change-point test could see over the windows: the median over the windows where it is known of
    the smallest rotation jump it would flag within its horizon (:attr:`ChangeStatus.detectable_rotation_deg`;
    None when it is infinite in most of them), and in how many windows the test was blind (no rotation about camera
    x or y, of any size, could raise an alarm)."""
    seen = summarise_detectable([w.change for w in windows])
    return {
        "median_deg": seen.median_deg if math.isfinite(seen.median_deg) else None,
        "windows_known": seen.known,
        "windows_blind": seen.blind,
    }


def _extrinsic_for_table(
    sol: ExtrinsicSolution, rows: IntArray, config: SolveStageConfig, windows: list[WindowResult]
) -> Extrinsic:
    base = sol.to_extrinsic()
    extra = dict(base.extra)
    extra["num_table_rows_used"] = int(rows.size)
    if windows:
        changes = [w for w in windows if w.change is not None and w.change.alarm]
        extra["online"] = {
            "window_s": config.online.window_s if config.online else None,
            "step_s": config.online.step_s if config.online else None,
            "windows": len(windows),
            "windows_solved": sum(1 for w in windows if w.solution is not None),
            "decalibrated": bool(changes),
            "detectable_rotation": detectable_summary(windows),
            "changes": [
                {
                    "change_time_ns": int(w.change.change_time_ns or 0),
                    "detected_at_ns": int(w.change.alarm_time_ns or w.end_ns),
                    "statistic": float(w.change.statistic),
                }
                for w in changes
                if w.change is not None
            ],
        }
    return replace(base, inlier_indices=tuple(int(i) for i in rows[sol.inlier_indices]), extra=extra)


# ------------------------------------------------------------------------------------------------------------
# messages


def solver_config_json(config: SolveStageConfig) -> str:
    """The resolved config as compact JSON (for ``CalibrationResult.solver_config_json``)."""
    from radlog.logio.provenance import config_to_json

    try:
        return config_to_json(config)
    except Exception:  # provenance's encoder is the reference; fall back to asdict for safety
        return json.dumps(asdict(config), default=str)


def result_message(
    sol: ExtrinsicSolution | None,
    *,
    t_ns: int,
    start_ns: int,
    end_ns: int,
    config_json: str,
    inlier_rows: Iterable[int] | None = None,
    error: str | None = None,
    window: WindowResult | None = None,
    reference: str = "",
    threshold: float = 0.0,
) -> Any:
    """A ``radlog.CalibrationResult`` for a solution (or a FAILED one with ``error``)."""
    from radlog._proto.CalibrationResult_pb2 import CalibrationResult
    from radlog.geometry.se3 import matrix_to_quat
    from radlog.logio.timeconv import ns_to_timestamp

    msg = CalibrationResult(
        timestamp=ns_to_timestamp(t_ns),
        parent_frame_id=FrameId.CAMERA,
        child_frame_id=FrameId.RADAR,
        window_start=ns_to_timestamp(start_ns),
        window_end=ns_to_timestamp(end_ns),
        solver_config_json=config_json,
        reference=reference,
        decalibration_threshold=threshold,
    )
    if sol is None:
        msg.status = CalibrationResult.FAILED
        msg.message = error or "no estimate"
    else:
        m, u = sol.metrics, sol.uncertainty
        msg.status = CalibrationResult.OK
        msg.rotation_matrix.extend(float(v) for v in sol.R_camera_radar.reshape(-1))
        msg.translation_m.extend(float(v) for v in sol.t_camera_radar_m)
        msg.quaternion_xyzw.extend(float(v) for v in matrix_to_quat(sol.R_camera_radar))
        msg.num_input = sol.num_input
        msg.num_points = m.num_points
        msg.num_inliers = m.num_inliers
        idx = sol.inlier_indices if inlier_rows is None else inlier_rows
        msg.inlier_indices.extend(int(i) for i in idx)
        msg.mare_px_all, msg.mare_px_inliers = m.mare_px_all, m.mare_px_inliers
        msg.rmsre_px_all, msg.rmsre_px_inliers = m.rmsre_px_all, m.rmsre_px_inliers
        msg.rotation_sigma_deg.extend(float(v) for v in u.rotation_sigma_deg)
        msg.translation_sigma_cm.extend(float(v) for v in u.translation_sigma_cm)
        msg.chi2_per_dof = float(u.chi2_per_dof)
        if sol.time_offset_s is not None:
            msg.time_offset_s = float(sol.time_offset_s)
            if u.time_offset_sigma_s is not None:
                msg.time_offset_sigma_s = float(u.time_offset_sigma_s)
    if window is not None and window.change is not None:
        ch = window.change
        msg.decalibrated = ch.decalibrated
        if ch.change_time_ns is not None:
            msg.decalibration_time.CopyFrom(ns_to_timestamp(ch.change_time_ns))
        msg.decalibration_statistic = float(ch.statistic)
        msg.deviation_rotation_deg = float(ch.deviation_rotation_deg)
        msg.deviation_translation_cm = float(ch.deviation_translation_cm)
        msg.detectable_rotation_deg = float(ch.detectable_rotation_deg)
    return msg


def output_messages(outcome: SolveOutcome, config: SolveStageConfig, t_pairs_ns: IntArray) -> list[OutMessage]:
    """/calib/extrinsic and /calib/result messages: one each (batch), or one per window (online).

    ``t_pairs_ns [N]`` are the table's pair times (to stamp windows at their last pair).
    """
    cfg_json = solver_config_json(config)
    outs: list[OutMessage] = []
    if config.online is None:
        t0, t1 = outcome.span_ns
        outs.append(OutMessage(Topic.CALIB_EXTRINSIC, to_frame_transform(outcome.extrinsic, t1), t1))
        res = result_message(
            outcome.solution,
            t_ns=t1,
            start_ns=t0,
            end_ns=t1,
            config_json=cfg_json,
            inlier_rows=outcome.extrinsic.inlier_indices,
        )
        outs.append(OutMessage(Topic.CALIB_RESULT, res, t1))
        return outs
    online = config.online
    t_last = int(t_pairs_ns.max())
    for w in outcome.windows:
        t_w = int(t_pairs_ns[w.rows].max()) if w.rows.size else min(w.end_ns, t_last)
        first = int(t_pairs_ns[w.rows].min()) if w.rows.size else w.start_ns
        rows_in = None if w.solution is None else w.rows[w.solution.inlier_indices]
        res = result_message(
            w.solution,
            t_ns=t_w,
            start_ns=first,
            end_ns=t_w,
            config_json=cfg_json,
            inlier_rows=rows_in,
            error=w.error,
            window=w,
            reference=online.reference,
            threshold=online.glr_level if online.statistic == "glr" else online.cusum_threshold,
        )
        if w.solution is not None:
            ext = Extrinsic(w.solution.R_camera_radar, w.solution.t_camera_radar_m)
            outs.append(OutMessage(Topic.CALIB_EXTRINSIC, to_frame_transform(ext, t_w), t_w))
        outs.append(OutMessage(Topic.CALIB_RESULT, res, t_w))
    return outs


# ------------------------------------------------------------------------------------------------------------
# human summary, ROS YAML


def format_summary(outcome: SolveOutcome) -> str:
    """The paper's Table I for the final estimate, its 1σ, and the online windows' verdict (for stderr)."""
    sol, ext = outcome.solution, outcome.extrinsic
    m, u = sol.metrics, sol.uncertainty
    lines = [
        f"radlog solve: T_camera_radar from {sol.num_input} pairs ({m.num_points} used, {m.num_inliers} inliers)",
        f"  {'':12s}{'all':>10s}{'inliers':>10s}",
        f"  {'points':12s}{m.num_points:>10d}{m.num_inliers:>10d}",
        f"  {'MARE (px)':12s}{m.mare_px_all:>10.3f}{m.mare_px_inliers:>10.3f}",
        f"  {'RMSRE (px)':12s}{m.rmsre_px_all:>10.3f}{m.rmsre_px_inliers:>10.3f}",
        "  1σ rotation (deg, camera x y z): " + " ".join(f"{v:.4f}" for v in u.rotation_sigma_deg),
        "  1σ translation (cm, camera x y z): " + " ".join(f"{v:.2f}" for v in u.translation_sigma_cm),
    ]
    if u.noise_covariance is not None:
        rot_n, trans_n = sigmas_deg_cm(u.noise_covariance)
        lines.append(
            f"  (1σ with the offsets each of {u.num_objects} objects' pairs share; the pairs' own noise alone: "
            + " ".join(f"{v:.4f}" for v in rot_n)
            + " deg, "
            + " ".join(f"{v:.2f}" for v in trans_n)
            + " cm)"
        )
    lines += [
        f"  chi2/dof {u.chi2_per_dof:.2f}",
        "  t (m): " + " ".join(f"{v:+.4f}" for v in ext.t_m),
        "  q (xyzw): " + " ".join(f"{v:+.6f}" for v in ext.quaternion_xyzw),
    ]
    if sol.time_offset_s is not None:
        sig = u.time_offset_sigma_s
        lines.append(f"  time offset: {1e3 * sol.time_offset_s:+.2f} ms (1σ {1e3 * (sig or math.nan):.2f} ms)")
    if outcome.windows:
        solved = sum(1 for w in outcome.windows if w.solution is not None)
        alarms = [w for w in outcome.windows if w.change is not None and w.change.alarm]
        lines.append(f"  online: {len(outcome.windows)} windows, {solved} solved")
        for w in alarms:
            ch = w.change
            if ch is not None and ch.change_time_ns is not None:
                lines.append(
                    f"  DECALIBRATION at t = {ch.change_time_ns * 1e-9:.3f} s (detected at "
                    f"{(ch.alarm_time_ns or w.end_ns) * 1e-9:.3f} s; test statistic {ch.statistic:.1f}, "
                    f"deviation {ch.deviation_rotation_deg:.3f} deg {ch.deviation_translation_cm:.2f} cm)"
                )
        if not alarms:
            lines.append("  no decalibration detected")
        seen = detectable_summary(outcome.windows)
        if seen["windows_known"]:
            median = seen["median_deg"]
            blind = f"blind in {seen['windows_blind']} of {seen['windows_known']} windows"
            if median is not None:
                lines.append(
                    f"  the test flags a rotation jump within its horizon from {median:.2f} deg (median over "
                    f"windows); {blind}"
                )
            else:
                lines.append(f"  the test could flag no rotation jump within its horizon, of any size: {blind}")
    return "\n".join(lines)


def ros_static_transform_yaml(ext: Extrinsic, *, node_name: str = "radar_to_camera_static_tf") -> str:
    """A ROS 2 YAML launch file that runs ``tf2_ros static_transform_publisher`` with the extrinsic.

    ``ros2 launch radar_tf.launch.yaml`` publishes /tf_static with header.frame_id ``camera`` and child_frame_id
    ``radar`` (the pose of the radar in the camera's optical frame: ``p_camera = R · p_radar + t``), using the
    tf2_ros argument form ``--x --y --z --qx --qy --qz --qw --frame-id --child-frame-id``.
    """
    q = ext.quaternion_xyzw
    t = ext.t_m
    args = (
        f"--x {t[0]:.9g} --y {t[1]:.9g} --z {t[2]:.9g} "
        f"--qx {q[0]:.12g} --qy {q[1]:.12g} --qz {q[2]:.12g} --qw {q[3]:.12g} "
        f"--frame-id {ext.parent_frame} --child-frame-id {ext.child_frame}"
    )
    rows = "\n".join("#   [" + ", ".join(f"{v:+.9f}" for v in row) + "]" for row in ext.R)
    return (
        "# radar -> camera extrinsic from radlog solve (T_camera_radar: p_camera = R p_radar + t)\n"
        f"# R =\n{rows}\n"
        "# Run with: ros2 launch <this file>\n"
        "launch:\n"
        "  - node:\n"
        '      pkg: "tf2_ros"\n'
        '      exec: "static_transform_publisher"\n'
        f'      name: "{node_name}"\n'
        f'      args: "{args}"\n'
    )


def _check_output_dir(path: str | None, what: str) -> None:
    if path is None or path == "-":
        return
    check_writable(path, what)  # missing or unwritable folder: fail before the run, not after it


def write_side_outputs(outcome: SolveOutcome, json_path: str | None, ros_yaml: str | None) -> None:
    """extrinsic.json (atomic) and the ROS static-transform YAML (atomic), where asked for."""
    if json_path is not None:
        save_extrinsic(json_path, outcome.extrinsic)
    if ros_yaml is not None:
        atomic_write_text(Path(ros_yaml), ros_static_transform_yaml(outcome.extrinsic))


# ------------------------------------------------------------------------------------------------------------
# entry points


class _LogCollector:
    """The stage processor: gathers pairs, intrinsics, the image size and /tf_static; solves at the end."""

    def __init__(
        self,
        source: str,
        config: SolveStageConfig,
        intrinsics: CameraIntrinsics | None,
        intrinsics_source: str | None,
    ) -> None:
        self.source = source
        self.config = config
        self.intrinsics = intrinsics
        self.intrinsics_source = intrinsics_source
        self.pairs: list[Any] = []
        self.image_size: tuple[int, int] | None = None
        self.nominal: Extrinsic | None = None
        self.outcome: SolveOutcome | None = None

    def on_message(self, message: LogMessage) -> Iterable[OutMessage]:
        topic = message.topic
        if topic == Topic.CALIB_PAIRS:
            self.pairs.append(message.decode())
        elif topic == Topic.CAMERA_CALIBRATION and self.intrinsics is None:
            from radlog.vision.intrinsics import from_foxglove_calibration

            self.intrinsics = from_foxglove_calibration(message.decode(), source=f"{self.source}: {topic}")
            self.intrinsics_source = f"{self.source}: {topic}"
        elif topic == Topic.CAMERA_IMAGE and self.image_size is None:
            self.image_size = _image_size(message, self.source)
        elif topic == Topic.TF_STATIC and self.nominal is None:
            msg = message.decode()
            ext = from_frame_transform(msg, source=f"{self.source}: {topic}")
            if (ext.parent_frame, ext.child_frame) == (FrameId.CAMERA, FrameId.RADAR):
                self.nominal = ext
            elif (ext.parent_frame, ext.child_frame) == (FrameId.RADAR, FrameId.CAMERA):
                self.nominal = ext.inverse()
        return ()

    def finish(self) -> Iterable[OutMessage]:
        from radlog.calib.pairs_table import pairs_from_messages
        from radlog.vision.intrinsics import check_image_size

        if self.intrinsics is None:
            raise LogFormatError(
                f"{self.source}: no channel '{Topic.CAMERA_CALIBRATION}' in the log and no --intrinsics given"
            )
        if self.image_size is not None:
            check_image_size(
                self.intrinsics,
                *self.image_size,
                source=f"{self.source}: {Topic.CAMERA_IMAGE} vs {self.intrinsics_source}",
            )
        if not self.pairs or not any(len(m.pairs) for m in self.pairs):
            raise CalibrationError(f"{self.source}: {Topic.CALIB_PAIRS} holds no correspondences")
        df = pairs_from_messages(self.pairs, source=f"{self.source}: {Topic.CALIB_PAIRS}")
        self.outcome = _solve_with_nominal(df, self.intrinsics, self.config, self.nominal, self.source)
        return output_messages(self.outcome, self.config, df["timestamp_ns"].to_numpy().astype(np.int64))


def _solve_with_nominal(
    df: pl.DataFrame, intr: CameraIntrinsics, config: SolveStageConfig, nominal: Extrinsic | None, source: str
) -> SolveOutcome:
    if config.online is not None and config.online.reference == "nominal" and nominal is None:
        raise InputError(f"{source}: --reference nominal needs a nominal extrinsic (/tf_static or --nominal)")
    return solve_table(df, intr, config, nominal=nominal, source=source)


def _image_size(message: LogMessage, source: str) -> tuple[int, int] | None:
    """(width, height) of a foxglove CompressedImage (decoded header) or RawImage; None if it cannot be told."""
    msg = message.decode()
    width = getattr(msg, "width", 0)
    height = getattr(msg, "height", 0)
    if width and height:
        return int(width), int(height)
    data = getattr(msg, "data", b"")
    if not data:
        return None
    import cv2

    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise LogFormatError(f"{source}: {Topic.CAMERA_IMAGE}: the first image cannot be decoded")
    return int(img.shape[1]), int(img.shape[0])


def run_solve_log(
    config: SolveStageConfig,
    input: str,
    output: str | None,
    *,
    json_path: str | None = None,
    ros_yaml: str | None = None,
    intrinsics_path: str | None = None,
    nominal_path: str | None = None,
    drop: Iterable[str] = (),
    keep: Iterable[str] = (),
    salvage: bool = False,
    quiet: bool | None = None,
) -> SolveOutcome:
    """``radlog solve IN [-o OUT] [--json …]``: solve from a log; returns the outcome (caller prints the summary)."""
    from radlog.logio.reader import open_log
    from radlog.logio.stage import run_stage
    from radlog.vision.intrinsics import load_intrinsics

    config.validate()
    for path, what in ((output, "output log"), (json_path, "extrinsic JSON"), (ros_yaml, "ROS YAML")):
        _check_output_dir(path, what)
    intr = load_intrinsics(intrinsics_path) if intrinsics_path else None
    collector = _LogCollector(input if input != "-" else "<stdin>", config, intr, intrinsics_path)
    if nominal_path is not None:
        from radlog.geometry.extrinsic_io import load_extrinsic

        collector.nominal = load_extrinsic(nominal_path)
    if output is not None:
        extra = [p for p in (intrinsics_path, nominal_path) if p]
        run_stage(
            SPEC,
            collector,
            input=input,
            output=output,
            config=config,
            drop=drop,
            keep=keep,
            salvage=salvage,
            quiet=quiet,
            extra_inputs=extra,
            compression=config.compression,
        )
    else:
        with open_log(input, salvage=salvage) as reader:
            reader.require_topics(SPEC.requires)
            for message in reader.messages(topics=SPEC.consumes):
                collector.on_message(message)
            collector.finish()
    if collector.outcome is None:  # finish() either sets it or raises
        raise CalibrationError(f"{input}: no result")
    write_side_outputs(collector.outcome, json_path, ros_yaml)
    return collector.outcome


def run_solve_table(
    config: SolveStageConfig,
    pairs_path: str,
    intrinsics_path: str,
    output: str | None,
    *,
    json_path: str | None = None,
    ros_yaml: str | None = None,
    nominal_path: str | None = None,
) -> SolveOutcome:
    """``radlog solve --pairs pairs.parquet --intrinsics camera.yaml [-o OUT] [--json …]``."""
    from radlog.calib.pairs_table import pairs_to_messages, read_pairs
    from radlog.logio.writer import open_output
    from radlog.vision.intrinsics import load_intrinsics, to_foxglove_calibration

    config.validate()
    for path, what in ((output, "output log"), (json_path, "extrinsic JSON"), (ros_yaml, "ROS YAML")):
        _check_output_dir(path, what)
    df = read_pairs(pairs_path)
    intr = load_intrinsics(intrinsics_path)
    nominal = None
    if nominal_path is not None:
        from radlog.geometry.extrinsic_io import load_extrinsic

        nominal = load_extrinsic(nominal_path)
    outcome = _solve_with_nominal(df, intr, config, nominal, pairs_path)
    if output is not None:
        t_ns = df["timestamp_ns"].to_numpy().astype(np.int64)
        outs = output_messages(outcome, config, t_ns)
        t0 = int(t_ns.min())
        with open_output(
            output,
            stage=SPEC.name,
            config=config,
            inputs=[p for p in (pairs_path, intrinsics_path, nominal_path) if p],
            compression=config.compression,
        ) as writer:
            writer.write(Topic.CAMERA_CALIBRATION, to_foxglove_calibration(intr, t0), t0)
            for msg in pairs_to_messages(df):
                from radlog.logio.timeconv import timestamp_to_ns

                writer.write(Topic.CALIB_PAIRS, msg, timestamp_to_ns(msg.timestamp))
            for out in outs:
                writer.write(out.topic, out.message, out.log_time_ns)
    write_side_outputs(outcome, json_path, ros_yaml)
    return outcome


def print_summary(outcome: SolveOutcome) -> None:
    """Print :func:`format_summary` on stderr."""
    print(format_summary(outcome), file=sys.stderr)


__all__ = [
    "SPEC",
    "SolveOutcome",
    "SolveStageConfig",
    "format_summary",
    "output_messages",
    "pair_object_biases",
    "print_summary",
    "result_message",
    "ros_static_transform_yaml",
    "run_solve_log",
    "run_solve_table",
    "solve_table",
    "solver_config_json",
    "write_side_outputs",
]
