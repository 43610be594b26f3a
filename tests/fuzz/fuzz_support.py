"""Helpers of the fuzz tests: the "valid result or radlog's own error" check under a wall-clock bound."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

from hypothesis import settings

from radlog.errors import RadlogError

T = TypeVar("T")

#: Examples of the slow (whole-stage) tests, relative to the profile's max_examples.
STAGE_EXAMPLE_FRACTION = 0.25

#: Wall-clock bound of one parser call (s): far above any legitimate run on these tiny inputs, even on a loaded
#: 2-core machine (PyYAML takes 2-3 s on the deepest nesting the regressions feed it); a loop driven by the
#: input never ends, so it is still caught.
CALL_LIMIT_S = 30.0


class HangError(Exception):
    """A call ran past :data:`CALL_LIMIT_S` (a parser loop driven by the input, most likely)."""


@contextmanager
def bounded(limit_s: float = CALL_LIMIT_S) -> Iterator[None]:
    """Raise :class:`HangError` inside the block if it runs longer than ``limit_s`` seconds (main thread only)."""

    def _alarm(signum: int, frame: object) -> None:
        raise HangError(f"call did not finish within {limit_s} s")

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, limit_s)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def outcome(call: Callable[[], T], limit_s: float = CALL_LIMIT_S) -> T | RadlogError:
    """Run ``call`` under :func:`bounded`; return its result, or the :class:`RadlogError` it raised.

    Any other exception propagates, so hypothesis reports (and shrinks) it as a bug.
    """
    with bounded(limit_s):
        try:
            return call()
        except RadlogError as err:
            message = str(err)
            if not message.strip() or "\n" in message.strip():
                raise AssertionError(f"radlog error message must be one non-empty line, got {message!r}") from err
            return err


def stage_examples(n: int | None = None) -> int:
    """max_examples for a whole-stage test: a fraction of the profile's (at least 5)."""
    base = settings().max_examples if n is None else n
    return max(5, int(base * STAGE_EXAMPLE_FRACTION))


def assert_sane_radar_config(cfg: object) -> None:
    """A parsed :class:`RadarConfig` must be physically meaningful: finite timings and frequencies."""
    import dataclasses
    import math

    from radlog.radar.config import RadarConfig

    assert isinstance(cfg, RadarConfig), cfg
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if isinstance(value, float):
            assert math.isfinite(value), f"{f.name} = {value}"
    for derived in ("range_resolution_m", "max_range_m", "max_velocity_mps", "wavelength_m", "bytes_per_frame"):
        value = getattr(cfg, derived)
        assert math.isfinite(value) and value > 0, f"{derived} = {value}"
