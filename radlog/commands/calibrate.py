"""``radlog calibrate``: a capture directory -> extrinsic.json, in one streaming process."""

from __future__ import annotations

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
from radlog.commands._options import (
    CutPairsOpt,
    DiscriminatorWeightsOpt,
    FrameStrideOpt,
    MinBoxScoreOpt,
    OcclusionOverlapOpt,
    PointModelOpt,
    QuietOpt,
)


def calibrate(
    capture_dir: Annotated[
        str, typer.Argument(help="Capture directory (as radlog ingest reads it).", metavar="CAPTURE_DIR")
    ],
    json_path: Annotated[
        str, typer.Option("--json", help="Write the extrinsic here (DESIGN.md extrinsic.json).", metavar="JSON")
    ],
    output: Annotated[
        Optional[str],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
        typer.Option(
            "-o",
            "--output",
            help="Also write an MCAP log of the chain (all but /radar/adc and /radar/rad).",
            metavar="OUTPUT",
        ),
    ] = None,
    camera_detector: Annotated[
        str,
        typer.Option("--camera-detector", help="Camera detector, as radlog detect takes it (e.g. import:PATH)."),
    ] = "builtin",
    radar_detector: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--radar-detector",
            help="Radar detector (cfar or yolo); default: the one the discriminator was trained to pair.",
        ),
    ] = None,
    online: OnlineOpt = False,
    window: WindowOpt = "30s",
    step: StepOpt = "5s",
    detect_block: DetectBlockOpt = "",
    reference: ReferenceOpt = "running",
    nominal: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--nominal",
            help="A nominal extrinsic.json: published on /tf_static (as radlog ingest --nominal does) and, with "
            "--online --reference nominal, what the decalibration test compares with.",
            metavar="JSON",
        ),
    ] = None,
    online_test: OnlineTestOpt = "rotation",
    online_statistic: OnlineStatisticOpt = "glr",
    glr_threshold: GlrThresholdOpt = None,
    glr_blocks: GlrBlocksOpt = None,
    glr_clip: GlrClipOpt = "window",
    cusum_drift: CusumDriftOpt = None,
    cusum_threshold: CusumThresholdOpt = None,
    cusum_cap: CusumCapOpt = None,
    sampling: Annotated[
        str,
        typer.Option(
            "--sampling",
            help="Solver sampling: all (default: matched pairs cluster on few objects, which blocks would thin to a "
            "handful) or blocks (the paper's).",
        ),
    ] = "all",
    estimate_time_offset: Annotated[
        bool, typer.Option("--estimate-time-offset", help="Estimate the radar-camera time offset too.")
    ] = False,
    weights: DiscriminatorWeightsOpt = None,
    frame_stride: FrameStrideOpt = "1",
    threads: Annotated[
        int,
        typer.Option(
            "--threads",
            help="2: reading + RAD, the detectors, and features + matching + solving pipelined on three threads "
            "(same result); 1: one thread.",
        ),
    ] = 2,
    camera_process: Annotated[
        bool,
        typer.Option(
            "--camera-process/--no-camera-process",
            help="Decode the images and run the camera detector in a child process (same result).",
        ),
    ] = True,
    point_model: PointModelOpt = None,
    time_offset: Annotated[
        float, typer.Option("--time-offset", help="Prior camera-clock minus radar-clock offset (s).")
    ] = 0.0,
    occlusion_overlap: OcclusionOverlapOpt = 0.3,
    min_box_score: MinBoxScoreOpt = 0.4,
    cut_pairs: CutPairsOpt = True,
    labels: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--labels", help="labels.jsonl to score the matches against (scoring only).", metavar="JSONL"),
    ] = None,
    ros_yaml: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--ros-yaml", help="Also write a ROS static-transform YAML.", metavar="YAML"),
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """ingest -> rad -> detect -> match -> solve in one process, frame by frame, nothing written in between.

    The detect stage computes the embeddings the discriminator was trained on.  The result is that of the
    piped stages (radlog ingest | rad | detect | match | solve).  The labels of a simulated capture are never
    read unless --labels names them, and then only to score the matches.  On 30 fps data, --frame-stride 2 (or
    auto: at most 15 radar frames a second) calibrates in about half the time, as accurately on the simulated
    parking lots (README).
    """
    from radlog.stages.calibrate import CameraProcess, camera_process_wanted, print_summary

    # First of all (before torch is imported here): the child's imports overlap this process's. run_calibrate
    # starts it, or closes it unused.
    child = CameraProcess() if camera_process and camera_process_wanted(camera_detector) else None
    try:
        from dataclasses import replace

        from radlog.calib.matching import MatchConfig
        from radlog.errors import ConfigError, InputError
        from radlog.models.discriminator import load_discriminator
        from radlog.stages.calibrate import CalibrateConfig, default_solve_config, detect_config_for, run_calibrate
        from radlog.stages.ingest import IngestConfig, parse_frame_stride
        from radlog.stages.match import MatchStageConfig

        if sampling not in ("all", "blocks"):
            raise ConfigError(f"--sampling: use all or blocks, got '{sampling}'")
        solve_cfg = default_solve_config()
        solve_cfg = replace(
            solve_cfg,
            solver=replace(solve_cfg.solver, sampling="all" if sampling == "all" else "blocks"),
            estimate_time_offset=estimate_time_offset,
            point_model=point_model,  # the object spreads of the covariance come from the model the matcher used
        )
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
            if online_cfg.reference == "nominal" and nominal is None:
                # a capture directory has no /tf_static of its own: say so before the chain runs
                raise InputError("--reference nominal needs a nominal extrinsic: give --nominal extrinsic.json")
            solve_cfg = replace(solve_cfg, online=online_cfg)
        cfg = CalibrateConfig(
            ingest=IngestConfig(
                capture_dir=capture_dir, frame_stride=parse_frame_stride(frame_stride), nominal=nominal
            ),
            detect=detect_config_for(
                camera_detector,
                load_discriminator(weights),
                **({} if radar_detector is None else {"radar_detector": radar_detector}),
            ),
            match=MatchStageConfig(
                match=MatchConfig(
                    occlusion_max_overlap=occlusion_overlap, cut_pairs=cut_pairs, min_box_score=min_box_score
                ),
                weights=weights,
                point_model=point_model,
                time_offset_s=time_offset,
            ),
            solve=solve_cfg,
            threads=threads,
            camera_process=camera_process,
        )
        run = run_calibrate(
            cfg, json_path=json_path, output=output, ros_yaml=ros_yaml, labels=labels, quiet=quiet, camera_process=child
        )
    finally:
        if child is not None:
            child.close()
    print_summary(run)
