"""``radlog solve``: correspondences -> the radar->camera extrinsic (/calib/extrinsic, /calib/result, JSON)."""

from __future__ import annotations

import math
import sys
import time
from typing import Annotated, Optional

import typer

from radlog.commands._options import CompressionOpt, DropOpt, KeepOpt, PointModelOpt, QuietOpt, SalvageOpt


def _parse_duration_s(text: str, option: str) -> float:
    """``30s``, ``500ms``, ``2m``, ``1.5`` (seconds) -> seconds."""
    from radlog.errors import InputError

    t = text.strip().lower()
    scale = 1.0
    for suffix, factor in (("ms", 1e-3), ("s", 1.0), ("min", 60.0), ("m", 60.0), ("h", 3600.0)):
        if t.endswith(suffix):
            t, scale = t[: -len(suffix)], factor
            break
    try:
        value = float(t) * scale
    except ValueError as err:
        raise InputError(f"{option}: cannot read duration '{text}' (e.g. 30s, 500ms, 2m)") from err
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{option}: duration must be > 0, got '{text}'")
    return value


def solve(
    input: Annotated[
        Optional[str],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
        typer.Argument(
            help="Input MCAP log with /calib/pairs (a path, or - for stdin); omit with --pairs.",
            metavar="INPUT",
            show_default=False,
        ),
    ] = None,
    output: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("-o", "--output", help="Output MCAP log (a path, or - for stdout); optional.", metavar="OUTPUT"),
    ] = None,
    json_path: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--json", help="Write extrinsic.json (DESIGN.md keys + uncertainty, time offset).", metavar="PATH"
        ),
    ] = None,
    pairs: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--pairs", help="Solve from a pairs table (parquet) instead of a log.", metavar="PARQUET"),
    ] = None,
    intrinsics: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--intrinsics",
            help="Camera intrinsics (ROS camera_info or OpenCV YAML); required with "
            "--pairs, overrides /camera/calibration otherwise.",
            metavar="YAML",
        ),
    ] = None,
    ros_yaml: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--ros-yaml",
            help="Also write a ROS 2 launch YAML running tf2_ros static_transform_publisher (camera -> radar).",
            metavar="PATH",
        ),
    ] = None,
    sampling: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--sampling",
            help="blocks: the paper's block sampling (the default); all: every pair (the default with --online: "
            "one pair per block leaves a window a dozen points, on a street all on one image row).",
        ),
    ] = None,
    block_px: Annotated[float, typer.Option("--block-px", help="Side of a sampling block (px).")] = 20.0,
    block_stride: Annotated[
        int, typer.Option("--block-stride", help="Sample every N-th block per axis (2 = every other).")
    ] = 2,
    ransac_threshold: Annotated[
        float,
        typer.Option(
            "--ransac-threshold",
            help="Inlier gate: Mahalanobis distance (σ) with the radar noise model, or px with --no-weighting.",
        ),
    ] = float("nan"),
    ransac_iterations: Annotated[int, typer.Option("--ransac-iterations", help="RANSAC samples at most.")] = 2000,
    loss: Annotated[
        str, typer.Option("--loss", help="Robust loss of the refinement: huber, cauchy or none.")
    ] = "huber",
    loss_scale: Annotated[float, typer.Option("--loss-scale", help="Scale of the robust loss (σ).")] = 2.0,
    pixel_sigma: Annotated[float, typer.Option("--pixel-sigma", help="1σ pixel error of the image points (px).")] = 1.5,
    sigma_range: Annotated[float, typer.Option("--sigma-range", help="Radar 1σ range error (m).")] = 0.05,
    sigma_azimuth: Annotated[float, typer.Option("--sigma-azimuth", help="Radar 1σ azimuth error (deg).")] = 1.0,
    sigma_elevation: Annotated[float, typer.Option("--sigma-elevation", help="Radar 1σ elevation error (deg).")] = 5.0,
    no_weighting: Annotated[
        bool, typer.Option("--no-weighting", help="Do not weight residuals by the radar's measurement noise.")
    ] = False,
    min_points: Annotated[int, typer.Option("--min-points", help="Fewest pairs (and inliers) accepted.")] = 6,
    min_score: Annotated[float, typer.Option("--min-score", help="Ignore pairs with a lower match score.")] = 0.0,
    pair_sigmas: Annotated[
        bool,
        typer.Option(
            "--pair-sigmas/--no-pair-sigmas",
            help="Weight each pair by its own sigma_* columns where the pairs carry them (the point-pair model).",
        ),
    ] = True,
    object_biases: Annotated[
        bool,
        typer.Option(
            "--object-biases/--no-object-biases",
            help="Let the 1σ carry the offsets the pairs of one object (camera track) share, with each class's "
            "spreads from the point model; --no-object-biases: pairs taken as independent.",
        ),
    ] = True,
    point_model: PointModelOpt = None,
    estimate_time_offset: Annotated[
        bool,
        typer.Option(
            "--estimate-time-offset",
            help="Estimate the radar-camera time offset (needs u/v_rate_px_per_s or radar_v*_mps columns).",
        ),
    ] = False,
    seed: Annotated[int, typer.Option("--seed", help="RANSAC seed.")] = 0,
    online: Annotated[
        bool, typer.Option("--online", help="Solve over sliding windows and test for decalibration.")
    ] = False,
    window: Annotated[str, typer.Option("--window", help="Online window length (e.g. 30s).")] = "30s",
    step: Annotated[str, typer.Option("--step", help="Online window step (e.g. 5s).")] = "5s",
    detect_block: Annotated[
        str,
        typer.Option(
            "--detect-block",
            help="Length of the disjoint blocks the decalibration test solves (default: half the step).",
        ),
    ] = "",
    reference: Annotated[
        str,
        typer.Option(
            "--reference",
            help="Online change test against: running (the running estimate) or nominal (/tf_static or --nominal).",
        ),
    ] = "running",
    nominal: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--nominal", help="A nominal extrinsic.json for --reference nominal.", metavar="JSON"),
    ] = None,
    online_test: Annotated[
        str,
        typer.Option(
            "--online-test",
            help="Decalibration test on: rotation (robust rotation-only block fits, 3 DOF) or pose (6-DOF blocks).",
        ),
    ] = "rotation",
    online_statistic: Annotated[
        str,
        typer.Option(
            "--online-statistic",
            help="Change statistic: glr (likelihood ratio of a shift common to the latest blocks, up to "
            "--glr-blocks) or cusum (clipped CUSUM of each block's d²).",
        ),
    ] = "glr",
    glr_threshold: Annotated[
        Optional[float],  # noqa: UP045
        typer.Option(
            "--glr-threshold", help="GLR alarm threshold (χ² units; default 24 for the rotation test, 31 for pose)."
        ),
    ] = None,
    glr_blocks: Annotated[
        Optional[int],  # noqa: UP045
        typer.Option("--glr-blocks", help="GLR: longest run of latest blocks tested for a shift (default 4)."),
    ] = None,
    glr_clip: Annotated[
        str,
        typer.Option(
            "--glr-clip",
            help="GLR: where a block's deviation is clipped: block (at half the threshold in every window: one "
            "block can never raise an alarm, but correlated blocks, as in a parking lot, can leave the test blind "
            "to any jump) or window (at a level that grows with the window's length and scale: a persistent "
            "shift stays detectable, at more false alarms on correlated streams).",
        ),
    ] = "window",
    cusum_drift: Annotated[
        Optional[float],  # noqa: UP045
        typer.Option("--cusum-drift", help="CUSUM allowance per block (in normalised d² units; default 6)."),
    ] = None,
    cusum_threshold: Annotated[
        Optional[float],  # noqa: UP045
        typer.Option("--cusum-threshold", help="CUSUM alarm threshold (default 12)."),
    ] = None,
    cusum_cap: Annotated[
        Optional[float],  # noqa: UP045
        typer.Option("--cusum-cap", help="Most one block adds to the CUSUM (default 7: two blocks to alarm)."),
    ] = None,
    compression: CompressionOpt = "zstd",
    drop: DropOpt = None,
    keep: KeepOpt = None,
    salvage: SalvageOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Estimate T_camera_radar from the correspondences: block sampling, RANSAC PnP, weighted robust LM.

    Reads /calib/pairs and /camera/calibration from INPUT (or --pairs and --intrinsics), writes /calib/extrinsic \
(foxglove.FrameTransform, parent camera, child radar) and /calib/result (radlog.CalibrationResult) to OUTPUT, \
extrinsic.json with --json, and prints the paper's Table I (MARE/RMSRE over all points and inliers) and the 1σ \
on stderr.  Input channels are copied through.  With --online, one estimate per window (--window, --step) and a \
change-point test on disjoint blocks (a GLR of a persistent shift, or a CUSUM) that flags a decalibration with its \
time.

    Exit codes: 2 bad input (pairs columns or NaNs, intrinsics that disagree with the images, unreadable files); \
1 could not calibrate (too few pairs, degenerate geometry, no consensus).
    """
    from radlog.calib.online import OnlineConfig
    from radlog.errors import InputError
    from radlog.geometry.pnp import SolverConfig
    from radlog.geometry.radar_noise import RadarNoiseModel
    from radlog.stages.solve import SolveStageConfig, print_summary, run_solve_log, run_solve_table

    if pairs is not None and input is not None:
        raise InputError("give an INPUT log or --pairs, not both")
    if pairs is None and input is None:
        raise InputError("nothing to solve: give an INPUT log (or -) or --pairs PARQUET --intrinsics YAML")
    if pairs is not None and intrinsics is None:
        raise InputError("--pairs needs --intrinsics (the camera's ROS camera_info or OpenCV YAML)")
    for name, value in (
        ("--sigma-range", sigma_range),
        ("--sigma-azimuth", sigma_azimuth),
        ("--sigma-elevation", sigma_elevation),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{name} must be finite and >= 0, got {value}")
    if block_px <= 0 or block_stride < 1:
        raise InputError(f"--block-px must be > 0 and --block-stride >= 1 (got {block_px}, {block_stride})")
    if ransac_iterations < 1 or min_points < 4:
        raise InputError("--ransac-iterations must be >= 1 and --min-points >= 4")
    base = SolverConfig()
    noise = (
        None
        if no_weighting
        else RadarNoiseModel(sigma_range, math.radians(sigma_azimuth), math.radians(sigma_elevation))
    )
    threshold_kw = {}
    if math.isfinite(ransac_threshold):
        if ransac_threshold <= 0:
            raise InputError(f"--ransac-threshold must be > 0, got {ransac_threshold}")
        threshold_kw = {"inlier_threshold_px" if no_weighting else "inlier_threshold_sigma": ransac_threshold}
    if sampling is None:
        sampling = "all" if online else "blocks"
    solver = SolverConfig(
        sampling=sampling,  # type: ignore[arg-type]
        block_px=block_px,
        block_stride=block_stride,
        pixel_sigma_px=pixel_sigma,
        radar_noise=noise,
        robust_loss=loss,  # type: ignore[arg-type]
        robust_scale=loss_scale,
        ransac_max_iterations=ransac_iterations,
        ransac_min_iterations=min(base.ransac_min_iterations, ransac_iterations),
        min_points=min_points,
        seed=seed,
        **threshold_kw,  # type: ignore[arg-type]
    )
    online_cfg = None
    if online:
        defaults = OnlineConfig()
        online_cfg = OnlineConfig(
            window_s=_parse_duration_s(window, "--window"),
            step_s=_parse_duration_s(step, "--step"),
            detect_block_s=_parse_duration_s(detect_block, "--detect-block") if detect_block else None,
            reference=reference,  # type: ignore[arg-type]
            test=online_test,  # type: ignore[arg-type]
            cusum_drift=defaults.cusum_drift if cusum_drift is None else cusum_drift,
            cusum_threshold=defaults.cusum_threshold if cusum_threshold is None else cusum_threshold,
            cusum_cap=defaults.cusum_cap if cusum_cap is None else cusum_cap,
            statistic=online_statistic,  # type: ignore[arg-type]
            glr_threshold=glr_threshold,
            glr_blocks=defaults.glr_blocks if glr_blocks is None else glr_blocks,
            glr_clip=glr_clip,  # type: ignore[arg-type]
        )
    cfg = SolveStageConfig(
        solver=solver,
        online=online_cfg,
        estimate_time_offset=estimate_time_offset,
        min_score=min_score,
        pair_sigmas=pair_sigmas,
        object_biases=object_biases,
        point_model=point_model,
        compression=compression,
    )
    start = time.monotonic()
    if pairs is not None:
        outcome = run_solve_table(
            cfg, pairs, intrinsics or "", output, json_path=json_path, ros_yaml=ros_yaml, nominal_path=nominal
        )
    else:
        outcome = run_solve_log(
            cfg,
            input or "-",
            output,
            json_path=json_path,
            ros_yaml=ros_yaml,
            intrinsics_path=intrinsics,
            nominal_path=nominal,
            drop=drop or (),
            keep=keep or (),
            salvage=salvage,
            quiet=quiet or None,
        )
    if not quiet:
        print_summary(outcome)
        print(f"radlog solve: done in {time.monotonic() - start:.2f} s", file=sys.stderr)
