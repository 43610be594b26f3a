"""Option types shared by the stage commands (``Annotated`` typer types).

Use them in a command signature, e.g.::

    def rad(
        input: InputArg = "-",
        output: OutputOpt = "-",
        drop: DropOpt = None,
        salvage: SalvageOpt = False,
    ) -> None: ...
"""

from __future__ import annotations

from typing import Annotated, Optional

import typer

InputArg = Annotated[
    str,
    typer.Argument(help="Input MCAP log: a path, or - for stdin.", metavar="INPUT", show_default=True),
]
"""The input log argument (path or ``-``)."""

OutputOpt = Annotated[
    str,
    typer.Option("-o", "--output", help="Output MCAP log: a path, or - for stdout.", metavar="OUTPUT"),
]
"""``-o/--output`` (path or ``-``); written atomically."""

DropOpt = Annotated[
    Optional[list[str]],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
    typer.Option(
        "--drop",
        help="Do not copy this input topic to the output (repeatable).",
        metavar="TOPIC",
    ),
]
"""Repeatable ``--drop TOPIC``."""

SalvageOpt = Annotated[
    bool,
    typer.Option("--salvage", help="Read a truncated input up to its last whole chunk (with a warning)."),
]
"""``--salvage``: read a truncated input up to its last whole chunk."""

QuietOpt = Annotated[
    bool,
    typer.Option("-q", "--quiet", help="No progress on stderr (also: RADLOG_QUIET=1)."),
]
"""``-q/--quiet``: no progress output."""


KeepOpt = Annotated[
    Optional[list[str]],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
    typer.Option(
        "--keep",
        help="Copy this input topic even though the stage drops it by default (repeatable).",
        metavar="TOPIC",
    ),
]
"""Repeatable ``--keep TOPIC``: override a stage's default drop."""

CompressionOpt = Annotated[
    str,
    typer.Option("--compression", help="Output MCAP chunk compression: zstd (level 1, the default), lz4 or none."),
]
"""``--compression``: the output's MCAP chunk compression (default ``"zstd"``)."""

FrameStrideOpt = Annotated[
    str,
    typer.Option(
        "--frame-stride",
        help="Keep every Nth radar frame and the camera frame nearest each (1/N of the work; 1: every frame). "
        "auto: the smallest N that keeps at most 15 radar frames a second (2 at 30 fps, 1 at 10 fps).",
        metavar="N|auto",
    ),
]
"""``--frame-stride``: :attr:`radlog.stages.ingest.IngestConfig.frame_stride` (default ``"1"``), parsed by
:func:`radlog.stages.ingest.parse_frame_stride`."""

DiscriminatorWeightsOpt = Annotated[
    Optional[str],  # noqa: UP045
    typer.Option("--weights", help="Discriminator weights (.pt); default: the shipped ones.", metavar="PT"),
]
"""``--weights``: the common-feature discriminator's weights (match, calibrate); None = the shipped ones."""

PointModelOpt = Annotated[
    Optional[str],  # noqa: UP045
    typer.Option(
        "--point-model",
        help="Point-pair model JSON (radlog train point-model); default: the shipped one; 'prior': unfitted.",
        metavar="JSON",
    ),
]
"""``--point-model``: the point-pair model (match, calibrate); None = the shipped one."""

OcclusionOverlapOpt = Annotated[
    float,
    typer.Option(
        "--occlusion-overlap",
        help="A box covered beyond this fraction by a nearer box yields no correspondence (1: keep all).",
    ),
]
"""``--occlusion-overlap``: :attr:`radlog.calib.matching.MatchConfig.occlusion_max_overlap` (match, calibrate)."""

MinBoxScoreOpt = Annotated[
    float,
    typer.Option(
        "--min-box-score",
        help="Boxes the camera detector scored below this are tracked, not matched (suits the built-in detector; "
        "0: every box).",
    ),
]
"""``--min-box-score``: :attr:`radlog.calib.matching.MatchConfig.min_box_score` (match, calibrate)."""

CutPairsOpt = Annotated[
    bool,
    typer.Option(
        "--cut-pairs/--no-cut-pairs",
        help="Also write the matches whose box the image border or a nearer box cuts, or whose radar extent the "
        "range limit cuts, with the reason in cut_by (the solver leaves them out); --no-cut-pairs: only "
        "correspondences.",
    ),
]
"""``--cut-pairs/--no-cut-pairs``: :attr:`radlog.calib.matching.MatchConfig.cut_pairs` (match, calibrate)."""

__all__ = [
    "CompressionOpt",
    "CutPairsOpt",
    "DiscriminatorWeightsOpt",
    "DropOpt",
    "InputArg",
    "KeepOpt",
    "MinBoxScoreOpt",
    "OcclusionOverlapOpt",
    "OutputOpt",
    "PointModelOpt",
    "QuietOpt",
    "SalvageOpt",
]
