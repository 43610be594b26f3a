"""``radlog solve``: correspondences -> the radar->camera extrinsic (/calib/extrinsic, /calib/result, JSON)."""

from __future__ import annotations

import math
import sys
import time
from typing import Annotated, Optional

import typer

from radlog.commands._online import (
    CusumCapOpt,
    CusumDriftOpt,
    CusumThresholdOpt,
    DetectBlockOpt,
    GlrBlocksOpt,
    GlrClipOpt,
    GlrThresholdOpt,
    OnlineOpt,
    OnlineStatisticOpt,
    OnlineTestOpt,
    ReferenceOpt,
    StepOpt,
    WindowOpt,
    online_config,
)
from radlog.commands._options import CompressionOpt, DropOpt, KeepOpt, PointModelOpt, QuietOpt, SalvageOpt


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
    online: OnlineOpt = False,
    window: WindowOpt = "30s",
    step: StepOpt = "5s",
    detect_block: DetectBlockOpt = "",
    reference: ReferenceOpt = "running",
    nominal: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--nominal", help="A nominal extrinsic.json for --reference nominal.", metavar="JSON"),
    ] = None,
    online_test: OnlineTestOpt = "rotation",
    online_statistic: OnlineStatisticOpt = "glr",
    glr_threshold: GlrThresholdOpt = None,
    glr_blocks: GlrBlocksOpt = None,
    glr_clip: GlrClipOpt = "window",
    cusum_drift: CusumDriftOpt = None,
    cusum_threshold: CusumThresholdOpt = None,
    cusum_cap: CusumCapOpt = None,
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
        online_cfg = online_config(
            window=window,
            step=step,
            detect_block=detect_block,
            reference=reference,
            online_test=online_test,
            online_statistic=online_statistic,
            glr_threshold=glr_threshold,
            glr_blocks=glr_blocks,
            glr_clip=glr_clip,
            cusum_drift=cusum_drift,
            cusum_threshold=cusum_threshold,
            cusum_cap=cusum_cap,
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
