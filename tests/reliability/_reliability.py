"""Helpers of the reliability tests: the CLI environment, the chain's paths, copies and leftovers.

Every run sets ``SOURCE_DATE_EPOCH`` (so provenance times are fixed), ``RADLOG_QUIET`` and a HOME of its own.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

RADLOG = [sys.executable, "-m", "radlog"]


def default_signals() -> None:
    """``preexec_fn`` of the subprocesses the tests interrupt: SIGINT back to its default disposition.

    A job started in the background by a non-interactive shell (``bash .ci/run &``, nohup) inherits SIGINT *ignored*,
    and Python then installs no KeyboardInterrupt handler; a Ctrl-C test must start its processes as a terminal
    would.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


#: The tiny capture: 1 s of the parking lot at 640 x 360 (30 radar frames, 30 images).
SIM_ARGS = ["--scenario", "parking-lot", "--seed", "8", "--seconds", "1", "--width", "640", "--height", "360"]
#: Solve settings that reach a result on the tiny capture's few dozen pairs.
SOLVE_ARGS = ["--sampling", "all", "--min-points", "4"]
SOURCE_DATE_EPOCH = "1750000000"


def radlog_env(home: Path) -> dict[str, str]:
    """The environment of every CLI run: quiet, fixed provenance time, a HOME of its own, one thread."""
    env = dict(os.environ)
    env.update(RADLOG_QUIET="1", SOURCE_DATE_EPOCH=SOURCE_DATE_EPOCH, HOME=str(home), OMP_NUM_THREADS="1")
    env.update(PYTHONDONTWRITEBYTECODE="1")
    return env


@dataclass(frozen=True)
class Chain:
    """Paths of the tiny capture and of every stage's output (never modified by the tests: copy first)."""

    root: Path
    home: Path
    cap: Path
    ingest: Path
    rad: Path
    detect: Path
    match: Path
    pairs: Path
    solve: Path
    solve_json: Path
    ros_yaml: Path

    def env(self) -> dict[str, str]:
        """The CLI environment."""
        return radlog_env(self.home)

    def run(self, *args: str, timeout: float = 120, **kw: object) -> subprocess.CompletedProcess[str]:
        """Run ``radlog ARGS`` to completion (text output captured)."""
        return subprocess.run([*RADLOG, *args], capture_output=True, text=True, env=self.env(), timeout=timeout, **kw)  # type: ignore[call-overload]


def check(r: subprocess.CompletedProcess[str]) -> None:
    if r.returncode != 0:
        raise RuntimeError(f"{r.args}: exit {r.returncode}: {r.stderr[-3000:]}")


def copy_to(src: Path, dst: Path) -> Path:
    """Copy a file or a capture directory."""
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copyfile(src, dst)
    return dst


def leftovers(folder: Path) -> list[str]:
    """Hidden names in ``folder`` (radlog's temporaries start with a dot)."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))
