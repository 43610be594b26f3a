"""Hypothesis profiles of the fuzz tests (tests/fuzz); helpers live in ``fuzz_support.py``.

Profiles (pick one with ``HYPOTHESIS_PROFILE=NAME``):

* ``ci`` (default): few examples per test, sized so the whole folder runs in well under 40 s on a 2-core
  box; ``derandomize=True`` so a CI run is reproducible.  No per-example ``deadline``: timings on a shared CI
  machine vary too much for one; a hang is caught by the wall-clock bound below instead.
* ``long``: thousands of examples per test (``pipelines/fuzz.py`` runs it), randomized, no example database;
  ``HYPOTHESIS_MAX_EXAMPLES=N`` sets its examples per test (whole-stage tests run a quarter of that).

A hang (a parser loop driven by a length field, say) is caught by ``fuzz_support.bounded`` (SIGALRM).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

_SUPPRESS = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large]
settings.register_profile(
    "ci", max_examples=30, deadline=None, derandomize=True, database=None, suppress_health_check=_SUPPRESS
)
settings.register_profile(
    "long",
    max_examples=int(os.environ.get("HYPOTHESIS_MAX_EXAMPLES", "2000")),
    deadline=5000,
    derandomize=False,
    database=None,
    suppress_health_check=_SUPPRESS,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
