"""The online (windowed, decalibration-testing) options that ``radlog solve`` and ``radlog calibrate`` share.

Each option is an ``Annotated`` typer type, defined once here, and :func:`online_config` turns the values a
command received into the :class:`~radlog.calib.online.OnlineConfig` of its solve stage, so that the two commands
take the same options, with the same defaults, help and errors.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Optional

import typer

if TYPE_CHECKING:
    from radlog.calib.online import OnlineConfig

OnlineOpt = Annotated[bool, typer.Option("--online", help="Solve over sliding windows and test for decalibration.")]
"""``--online``: windowed estimates and the decalibration test."""

WindowOpt = Annotated[str, typer.Option("--window", help="Online window length (e.g. 30s).")]
"""``--window``: :attr:`~radlog.calib.online.OnlineConfig.window_s`, as a duration (default ``30s``)."""

StepOpt = Annotated[str, typer.Option("--step", help="Online window step (e.g. 5s).")]
"""``--step``: :attr:`~radlog.calib.online.OnlineConfig.step_s`, as a duration (default ``5s``)."""

DetectBlockOpt = Annotated[
    str,
    typer.Option(
        "--detect-block",
        help="Length of the disjoint blocks the decalibration test solves (default: half the step).",
    ),
]
"""``--detect-block``: :attr:`~radlog.calib.online.OnlineConfig.detect_block_s` ("" = half the step)."""

ReferenceOpt = Annotated[
    str,
    typer.Option(
        "--reference",
        help="Online change test against: running (the running estimate) or nominal (/tf_static or --nominal).",
    ),
]
"""``--reference``: ``running`` (default) or ``nominal``."""

OnlineTestOpt = Annotated[
    str,
    typer.Option(
        "--online-test",
        help="Decalibration test on: rotation (robust rotation-only block fits, 3 DOF) or pose (6-DOF blocks).",
    ),
]
"""``--online-test``: ``rotation`` (default) or ``pose``."""

OnlineStatisticOpt = Annotated[
    str,
    typer.Option(
        "--online-statistic",
        help="Change statistic: glr (likelihood ratio of a shift common to the latest blocks, up to "
        "--glr-blocks) or cusum (clipped CUSUM of each block's d²).",
    ),
]
"""``--online-statistic``: ``glr`` (default) or ``cusum``."""

GlrThresholdOpt = Annotated[
    Optional[float],  # noqa: UP045 - typer needs Optional[...] on Python 3.10
    typer.Option(
        "--glr-threshold", help="GLR alarm threshold (χ² units; default 24 for the rotation test, 31 for pose)."
    ),
]
"""``--glr-threshold`` (None: the test's default)."""

GlrBlocksOpt = Annotated[
    Optional[int],  # noqa: UP045
    typer.Option("--glr-blocks", help="GLR: longest run of latest blocks tested for a shift (default 4)."),
]
"""``--glr-blocks`` (None: 4)."""

GlrClipOpt = Annotated[
    str,
    typer.Option(
        "--glr-clip",
        help="GLR: where a block's deviation is clipped: block (at half the threshold in every window: one "
        "block can never raise an alarm, but correlated blocks, as in a parking lot, can leave the test blind "
        "to any jump) or window (at a level that grows with the window's length and scale: a persistent "
        "shift stays detectable, at more false alarms on correlated streams).",
    ),
]
"""``--glr-clip``: ``window`` (default) or ``block``."""

CusumDriftOpt = Annotated[
    Optional[float],  # noqa: UP045
    typer.Option("--cusum-drift", help="CUSUM allowance per block (in normalised d² units; default 6)."),
]
"""``--cusum-drift`` (None: 6)."""

CusumThresholdOpt = Annotated[
    Optional[float],  # noqa: UP045
    typer.Option("--cusum-threshold", help="CUSUM alarm threshold (default 12)."),
]
"""``--cusum-threshold`` (None: 12)."""

CusumCapOpt = Annotated[
    Optional[float],  # noqa: UP045
    typer.Option("--cusum-cap", help="Most one block adds to the CUSUM (default 7: two blocks to alarm)."),
]
"""``--cusum-cap`` (None: 7)."""


def parse_duration_s(text: str, option: str) -> float:
    """``30s``, ``500ms``, ``2m``, ``1.5`` (seconds) -> seconds.

    Raises:
        InputError: not a duration, or not > 0 (the message names ``option``).
    """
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


def online_config(
    *,
    window: str,
    step: str,
    detect_block: str,
    reference: str,
    online_test: str,
    online_statistic: str,
    glr_threshold: float | None,
    glr_blocks: int | None,
    glr_clip: str,
    cusum_drift: float | None,
    cusum_threshold: float | None,
    cusum_cap: float | None,
) -> OnlineConfig:
    """The :class:`~radlog.calib.online.OnlineConfig` of the shared online options, as a command received them
    (their defaults are the commands' own; None: the test's default).

    Raises:
        InputError: a bad duration or an unknown choice (from ``OnlineConfig`` itself, naming the option).
    """
    from radlog.calib.online import OnlineConfig

    defaults = OnlineConfig()
    return OnlineConfig(
        window_s=parse_duration_s(window, "--window"),
        step_s=parse_duration_s(step, "--step"),
        detect_block_s=parse_duration_s(detect_block, "--detect-block") if detect_block else None,
        reference=reference,  # type: ignore[arg-type]  # OnlineConfig checks the choice
        test=online_test,  # type: ignore[arg-type]
        statistic=online_statistic,  # type: ignore[arg-type]
        glr_threshold=glr_threshold,
        glr_blocks=defaults.glr_blocks if glr_blocks is None else glr_blocks,
        glr_clip=glr_clip,  # type: ignore[arg-type]
        cusum_drift=defaults.cusum_drift if cusum_drift is None else cusum_drift,
        cusum_threshold=defaults.cusum_threshold if cusum_threshold is None else cusum_threshold,
        cusum_cap=defaults.cusum_cap if cusum_cap is None else cusum_cap,
    )


__all__ = [
    "CusumCapOpt",
    "CusumDriftOpt",
    "CusumThresholdOpt",
    "DetectBlockOpt",
    "GlrBlocksOpt",
    "GlrClipOpt",
    "GlrThresholdOpt",
    "OnlineOpt",
    "OnlineStatisticOpt",
    "OnlineTestOpt",
    "ReferenceOpt",
    "StepOpt",
    "WindowOpt",
    "online_config",
    "parse_duration_s",
]
