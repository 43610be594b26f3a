"""``radlog audit LOG... [--table audit.parquet] [--engine local|ray]``: calibration health over many logs."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from radlog.commands._options import FrameStrideOpt, QuietOpt


def audit(
    logs: Annotated[
        list[str],
        typer.Argument(help="MCAP logs (any stage), capture dirs, or folders of them.", metavar="LOG..."),
    ],
    table: Annotated[
        Optional[str],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
        typer.Option("--table", help="Write the audit table (one row per log) as parquet.", metavar="AUDIT.parquet"),
    ] = None,
    engine: Annotated[
        str, typer.Option("--engine", help="local: a process pool here; ray: a Ray cluster (pip install ray).")
    ] = "local",
    address: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option("--address", help="Ray cluster address (default: start a local Ray instance).", metavar="ADDR"),
    ] = None,
    workers: Annotated[
        Optional[int],  # noqa: UP045
        typer.Option("--workers", help="Parallel workers (default: one per CPU).", min=1),
    ] = None,
    drift_rotation: Annotated[
        float, typer.Option("--drift-rotation", help="Rotation from the nominal (deg) that counts as drift.")
    ] = 1.0,
    drift_translation: Annotated[
        float, typer.Option("--drift-translation", help="Translation from the nominal (cm) that counts as drift.")
    ] = 5.0,
    no_solve: Annotated[
        bool, typer.Option("--no-solve", help="Do not solve /calib/pairs of logs that have no /calib/result.")
    ] = False,
    camera_detector: Annotated[
        str,
        typer.Option(
            "--camera-detector",
            help="Camera detector for capture dirs: auto (the built-in one), or as calibrate takes it.",
        ),
    ] = "auto",
    salvage: Annotated[
        bool, typer.Option("--salvage", help="Audit truncated logs up to their last whole chunk.")
    ] = False,
    frame_stride: FrameStrideOpt = "1",
    quiet: QuietOpt = False,
) -> None:
    """For each log: the extrinsic (its /calib/result, or its pairs solved), the difference from its nominal
    /tf_static (deg, cm), residuals, inlier fraction, a verdict (ok / drift / no-nominal / failed) and timing.
    A broken log is a failed row; the audit goes on.  The summary goes to stderr."""
    from radlog.audit.core import AuditConfig
    from radlog.audit.engine import audit_table, expand_inputs, print_summary, run_audit, write_table
    from radlog.stages.ingest import parse_frame_stride

    config = AuditConfig(
        drift_rotation_deg=drift_rotation,
        drift_translation_cm=drift_translation,
        solve_pairs=not no_solve,
        salvage=salvage,
        camera_detector=camera_detector,
        frame_stride=parse_frame_stride(frame_stride),
    )
    config.validate()
    if table is not None:
        from radlog.fsutil import check_writable

        check_writable(table, "audit table")  # before auditing: a missing or unwritable folder
    paths = expand_inputs(logs)
    run = run_audit(paths, config, engine=engine, workers=workers, address=address, quiet=quiet or None)
    if table is not None:
        write_table(audit_table(run.rows), table)
    print_summary(run)
