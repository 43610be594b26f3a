"""``radlog match``: radar detections + camera detections -> correspondences (/calib/pairs, pairs table)."""

from __future__ import annotations

import math
from typing import Annotated, Optional

import typer

from radlog.commands._options import (
    CompressionOpt,
    CutPairsOpt,
    DiscriminatorWeightsOpt,
    DropOpt,
    InputArg,
    KeepOpt,
    MinBoxScoreOpt,
    OcclusionOverlapOpt,
    OutputOpt,
    PointModelOpt,
    QuietOpt,
    SalvageOpt,
)


def match(
    input: InputArg = "-",
    output: OutputOpt = "-",
    table: Annotated[
        Optional[str],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
        typer.Option("--table", help="Also write the pairs table (parquet, DESIGN.md columns).", metavar="PARQUET"),
    ] = None,
    labels: Annotated[
        Optional[str],  # noqa: UP045
        typer.Option(
            "--labels",
            help="Ground-truth labels.jsonl to score the matches against (precision/recall on stderr; scoring "
            "only). Default: labels.jsonl beside the input log, if there is one.",
            metavar="JSONL",
        ),
    ] = None,
    weights: DiscriminatorWeightsOpt = None,
    point_model: PointModelOpt = None,
    threshold: Annotated[float, typer.Option("--threshold", help="Smallest match probability assigned.")] = 0.5,
    continue_threshold: Annotated[
        float,
        typer.Option(
            "--continue-threshold",
            help="Smaller probability at which an established camera track keeps its radar object (0: off).",
        ),
    ] = 0.2,
    min_box_score: MinBoxScoreOpt = 0.4,
    window: Annotated[int, typer.Option("--window", help="Vote window (radar frames).")] = 15,
    min_votes: Annotated[int, typer.Option("--min-votes", help="Votes a track pair needs in the window.")] = 5,
    lookahead: Annotated[
        int, typer.Option("--lookahead", help="Later frames whose votes count in a frame's decision (0: causal).")
    ] = 0,
    time_offset: Annotated[
        float,
        typer.Option("--time-offset", help="Prior camera-clock minus radar-clock offset (s) for pairing frames."),
    ] = 0.0,
    bearing_sigma_deg: Annotated[
        float, typer.Option("--bearing-sigma-deg", help="Spread of azimuth vs box bearing for true matches (deg).")
    ] = 5.0,
    occlusion_overlap: OcclusionOverlapOpt = 0.3,
    cut_pairs: CutPairsOpt = True,
    compression: CompressionOpt = "zstd",
    drop: DropOpt = None,
    keep: KeepOpt = None,
    salvage: SalvageOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Match radar detections to camera boxes without an extrinsic -> /calib/pairs.

    Per radar frame (paired with the image nearest in time, within half a frame): the discriminator's
    probabilities, a one-to-one assignment (Hungarian, --threshold; --continue-threshold for the boxes of
    camera tracks the votes already tie to a radar object), tracks on both sides and votes over --window
    frames; each confirmed match becomes a correspondence (radar point and box centre moved to the object's
    centre by the point-pair model, with the pair's 1σ; the pixel moved to the radar frame's time), unless the
    image border or a nearer box cuts its box or the range limit its radar extent: then it is written with the
    reason in cut_by, and radlog solve leaves it out (--no-cut-pairs: not written).  All input channels are
    copied.
    """
    from radlog.calib.matching import MatchConfig
    from radlog.stages.match import MatchStageConfig, find_labels, print_summary, run_match

    cfg = MatchStageConfig(
        match=MatchConfig(
            threshold=threshold,
            continue_threshold=continue_threshold if continue_threshold != 0 else None,
            min_box_score=min_box_score,
            window_frames=window,
            min_votes=min_votes,
            lookahead_frames=lookahead,
            bearing_sigma_rad=math.radians(bearing_sigma_deg),
            occlusion_max_overlap=occlusion_overlap,
            cut_pairs=cut_pairs,
        ),
        weights=weights,
        point_model=point_model,
        time_offset_s=time_offset,
        compression=compression,
    )
    lab = find_labels(input, labels)
    run = run_match(
        cfg,
        input,
        output,
        table=table,
        labels=str(lab) if lab is not None else None,
        drop=drop or (),
        keep=keep or (),
        salvage=salvage,
        quiet=quiet,
    )
    if not quiet or run.score is not None:
        print_summary(run, str(lab) if lab is not None else None)
