"""``radlog ingest CAPTURE_DIR -o OUT.mcap``: raw TI radar + camera capture -> MCAP log."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from radlog.commands._options import CompressionOpt, FrameStrideOpt, OutputOpt, QuietOpt
from radlog.errors import OutputError


def ingest(
    capture_dir: Annotated[
        str, typer.Argument(help="Capture directory (DCA1000 .bin + config, camera frames or video, camera.yaml).")
    ],
    output: OutputOpt = "-",
    config: Annotated[
        Optional[str],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
        typer.Option("--config", help="Radar config (*.mmwave.json or SDK *.cfg) instead of the one discovered."),
    ] = None,
    camera: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--camera", help="Camera frames folder or video file instead of the one discovered."),
    ] = None,
    intrinsics: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--intrinsics", help="Camera intrinsics (ROS camera_info or OpenCV YAML)."),
    ] = None,
    nominal: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--nominal", help="Nominal extrinsic.json (T_camera_radar) to publish on /tf_static."),
    ] = None,
    start_time: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--start-time",
            help="Radar capture start (frame 0): ns since the epoch or ISO 8601 (UTC if no zone). "
            "Default: the DCA1000 log's 'Capture start time'.",
        ),
    ] = None,
    camera_start_time: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--camera-start-time", help="Time of the first video frame, for a video without timestamps."),
    ] = None,
    compression: CompressionOpt = "zstd",
    frame_stride: FrameStrideOpt = "1",
    frame_period: Annotated[
        float,
        typer.Option(
            "--frame-period",
            help="Frame period (s) of a point-cloud capture (View-of-Delft layout: radar/*.bin + calib/), "
            "whose files carry no clock; VoD records at 10 Hz.",
        ),
    ] = 0.1,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing output file.")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Read a capture directory as real sensors write it and write /radar/config, /radar/adc,
    /camera/image, /camera/calibration and (with --nominal) /tf_static, merged in time order."""
    from radlog.stages.ingest import IngestConfig, parse_frame_stride, parse_time_ns, run_ingest
    from radlog.stages.ingest_points import PointIngestConfig, is_vod_capture, run_ingest_points

    if is_vod_capture(capture_dir):
        if output != "-" and Path(output).exists() and not force:
            raise OutputError(f"{output}: the output exists; pass --force to overwrite it")
        point_cfg = PointIngestConfig(
            capture_dir=capture_dir,
            frame_period_s=frame_period,
            start_time_ns=parse_time_ns(start_time, "--start-time") if start_time is not None else 0,
            compression=compression,
        )
        points = run_ingest_points(point_cfg, output, quiet=quiet or None)
        if not quiet:
            print(
                f"radlog ingest: {points.radar_frames} point-cloud frames ({points.points} points), "
                f"{points.camera_frames} camera images -> {output}",
                file=sys.stderr,
            )
        return

    cfg = IngestConfig(
        capture_dir=capture_dir,
        radar_config=config,
        camera=camera,
        intrinsics=intrinsics,
        nominal=nominal,
        start_time_ns=parse_time_ns(start_time, "--start-time") if start_time is not None else None,
        camera_start_time_ns=(
            parse_time_ns(camera_start_time, "--camera-start-time") if camera_start_time is not None else None
        ),
        compression=compression,
        frame_stride=parse_frame_stride(frame_stride),
    )
    summary = run_ingest(cfg, output, force=force, quiet=quiet or None)
    if not quiet:
        mb = summary.adc_bytes / 1e6
        rate = mb / summary.elapsed_s if summary.elapsed_s > 0 else float("inf")
        print(
            f"radlog ingest: {summary.radar_frames} radar frames ({mb:.1f} MB of ADC data, {rate:.0f} MB/s), "
            f"{summary.camera_frames} camera images -> {output} ({summary.output_bytes / 1e6:.1f} MB)",
            file=sys.stderr,
        )
