"""Run the fuzz suite (tests/fuzz) with the ``long`` hypothesis profile and print how many cases each test ran.

    nice -n 10 /work/venv/bin/python pipelines/fuzz.py [--examples 1000] [--seed N] [-k EXPR] [--timeout 600]

``--examples`` is hypothesis' ``max_examples`` per test (the whole-stage tests in
``tests/fuzz/test_fuzz_stage_inputs.py`` run a quarter of it); the ``ci`` profile that plain ``pytest`` uses
runs 30 (7).  ``--seed`` makes a run reproducible (passed to pytest as ``--hypothesis-seed``); without it
every run explores new inputs.  ``-k`` selects tests as in pytest.

The table has one row per test: the cases it ran (passing + failing, over hypothesis' explicit, reuse, generate
and shrink phases, from ``--hypothesis-show-statistics``), the invalid draws it discarded, and its time; then the
totals.  The exit status is pytest's (0 when every property held for every case).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

_TEST_RE = re.compile(r"^(tests/fuzz/\S+::\S+):\s*$")
_PHASE_RE = re.compile(r"^\s*- during (\w+) phase \(([\d.]+) seconds\):")
_COUNTS_RE = re.compile(r"^\s*- (\d+) passing, (\d+) failing, and (\d+) invalid test cases")


@dataclass
class TestCases:
    """What hypothesis reported for one test."""

    name: str
    """pytest node id."""
    passing: int = 0
    """Cases run that held, over all phases."""
    failing: int = 0
    """Cases run that broke the property (and their shrinks)."""
    invalid: int = 0
    """Draws discarded by ``assume``/filters (not run)."""
    seconds: float = 0.0
    """Time in hypothesis' phases."""
    phases: list[str] = field(default_factory=list)
    """Phases seen."""


def parse_statistics(text: str) -> list[TestCases]:
    """The per-test case counts of a ``pytest --hypothesis-show-statistics`` output."""
    tests: list[TestCases] = []
    current: TestCases | None = None
    for line in text.splitlines():
        m = _TEST_RE.match(line)
        if m:
            current = TestCases(m.group(1))
            tests.append(current)
            continue
        if current is None:
            continue
        m = _PHASE_RE.match(line)
        if m:
            current.phases.append(m.group(1))
            current.seconds += float(m.group(2))
            continue
        m = _COUNTS_RE.match(line)
        if m:
            current.passing += int(m.group(1))
            current.failing += int(m.group(2))
            current.invalid += int(m.group(3))
    return tests


def format_table(tests: list[TestCases]) -> str:
    """A fixed-width table of the counts, with totals."""
    width = max([len(t.name.removeprefix("tests/fuzz/")) for t in tests] + [4])
    lines = [f"{'test':<{width}}  {'cases':>7}  {'failing':>7}  {'invalid':>7}  {'time s':>7}"]
    for t in tests:
        name = t.name.removeprefix("tests/fuzz/")
        lines.append(f"{name:<{width}}  {t.passing + t.failing:>7}  {t.failing:>7}  {t.invalid:>7}  {t.seconds:>7.1f}")
    total = sum(t.passing + t.failing for t in tests)
    lines.append(
        f"{'total (' + str(len(tests)) + ' tests)':<{width}}  {total:>7}  {sum(t.failing for t in tests):>7}  "
        f"{sum(t.invalid for t in tests):>7}  {sum(t.seconds for t in tests):>7.1f}"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the suite, print pytest's summary and the case table; return pytest's exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=1000, help="max_examples per test (default 1000)")
    ap.add_argument("--seed", type=int, default=None, help="hypothesis seed (reproducible run)")
    ap.add_argument("-k", dest="keyword", default=None, help="pytest -k expression")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit of the run (s)")
    args = ap.parse_args(argv)

    env = {**os.environ, "HYPOTHESIS_PROFILE": "long", "HYPOTHESIS_MAX_EXAMPLES": str(args.examples)}
    env["RADLOG_QUIET"] = "1"
    cmd = [sys.executable, "-m", "pytest", "tests/fuzz", "-q", "-p", "no:cacheprovider", "--hypothesis-show-statistics"]
    if args.seed is not None:
        cmd += [f"--hypothesis-seed={args.seed}"]
    if args.keyword:
        cmd += ["-k", args.keyword]
    start = time.monotonic()
    try:
        proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired as err:
        out = err.stdout if isinstance(err.stdout, str) else (err.stdout or b"").decode(errors="replace")
        print(out[-4000:], file=sys.stderr)
        print(f"fuzz: the run passed its {args.timeout:.0f} s limit", file=sys.stderr)
        return 124
    elapsed = time.monotonic() - start
    summary = [line for line in proc.stdout.splitlines() if re.search(r"\b(passed|failed|error)", line)]
    if proc.returncode != 0:
        print(proc.stdout[-8000:], file=sys.stderr)
        print(proc.stderr[-2000:], file=sys.stderr)
    tests = parse_statistics(proc.stdout)
    print(f"fuzz suite, long profile, max_examples={args.examples}: {summary[-1] if summary else 'no summary'}")
    print(f"wall time {elapsed:.0f} s")
    print(format_table(tests))
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
