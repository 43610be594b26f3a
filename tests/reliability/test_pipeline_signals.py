"""Ctrl-C in a shell pipeline of stages, and a reader that goes away (SIGPIPE), through the real CLI."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

from _reliability import RADLOG, SOLVE_ARGS, Chain, default_signals, leftovers


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


#: A copy from stdin to stdout at about 1 MB/s that exits quietly on SIGINT / SIGPIPE (a test helper).
THROTTLE = (
    "import os, signal, sys, time\n"
    "signal.signal(signal.SIGINT, lambda *a: os._exit(130))\n"
    "signal.signal(signal.SIGPIPE, signal.SIG_DFL)\n"
    "while True:\n"
    "    b = sys.stdin.buffer.read(65536)\n"
    "    if not b:\n"
    "        break\n"
    "    sys.stdout.buffer.write(b)\n"
    "    sys.stdout.buffer.flush()\n"
    "    time.sleep(0.065)\n"
)


def test_ctrl_c_in_a_pipeline_stops_every_stage_cleanly(chain: Chain, tmp_path: Path) -> None:
    rl = " ".join(shlex.quote(a) for a in RADLOG)
    out, js = tmp_path / "out.mcap", tmp_path / "x.json"
    solve = " ".join(shlex.quote(a) for a in SOLVE_ARGS)
    # a throttle between ingest and rad (1 MB/s; it ends quietly on SIGINT) keeps the pipeline running however fast
    # the machine: every stage is still at work when the signal comes
    throttle = " ".join(shlex.quote(a) for a in (sys.executable, "-c", THROTTLE))
    line = (
        f"{rl} ingest {shlex.quote(str(chain.cap))} -o - | {throttle} | {rl} rad - -o - | {rl} detect - -o - "
        f"| {rl} match - -o - | {rl} solve - -o {shlex.quote(str(out))} --json {shlex.quote(str(js))} {solve}"
    )
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "wb") as err:
        proc = subprocess.Popen(["bash", "-c", line], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=err, env=chain.env(), start_new_session=True,
                                preexec_fn=default_signals)  # fmt: skip
        pgid = proc.pid
        try:
            end = time.monotonic() + 120
            # every stage is up once solve, the last one, has opened its output (it has read its input's header)
            while not [n for n in leftovers(tmp_path) if n.startswith(".out.mcap.")]:
                assert proc.poll() is None, err_path.read_text()
                assert time.monotonic() < end, "pipeline did not start"
                time.sleep(0.01)
            time.sleep(0.5)
            os.killpg(pgid, signal.SIGINT)
            t0 = time.monotonic()
            proc.wait(timeout=30)
            while _group_alive(pgid) and time.monotonic() - t0 < 30:
                time.sleep(0.05)
            stopped_in = time.monotonic() - t0
        finally:
            if _group_alive(pgid):
                os.killpg(pgid, signal.SIGKILL)
    stderr = err_path.read_text()
    assert not _group_alive(pgid), "a stage is still running"
    assert stopped_in < 10, f"stages took {stopped_in:.1f} s to stop"
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr[-3000:]
    assert "radlog: interrupted" in stderr, stderr[-3000:]
    assert not out.exists() and not js.exists()
    assert leftovers(tmp_path) == [], leftovers(tmp_path)


def test_a_reader_that_goes_away_ends_the_stage_quietly(chain: Chain) -> None:
    """``radlog rad X -o - | head -c 1000``: the stage ends at once with 141, no traceback, no message."""
    proc = subprocess.Popen([*RADLOG, "rad", str(chain.ingest), "-o", "-"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=chain.env())  # fmt: skip
    assert proc.stdout is not None
    head = proc.stdout.read(1000)
    proc.stdout.close()
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert len(head) == 1000 and head[:8] == b"\x89MCAP0\r\n"
    assert proc.returncode == 141, err.decode()
    assert time.monotonic() - t0 < 20
    text = err.decode()
    assert "Traceback" not in text and "Exception ignored" not in text and "error" not in text, text


def test_head_in_a_shell_pipeline(chain: Chain, tmp_path: Path) -> None:
    rl = " ".join(shlex.quote(a) for a in RADLOG)
    line = f"{rl} rad {shlex.quote(str(chain.ingest))} -o - | head -c 1000 > /dev/null; echo ${{PIPESTATUS[0]}}"
    r = subprocess.run(["bash", "-c", line], capture_output=True, text=True, env=chain.env(), timeout=60)
    assert r.stdout.strip() == "141", r.stderr
    assert r.stderr == "", r.stderr


def test_a_reader_gone_before_the_first_write(chain: Chain) -> None:
    """``radlog rad X -o - | true``: the reader is gone before the stage writes anything; still quiet, 141."""
    rl = " ".join(shlex.quote(a) for a in RADLOG)
    line = f"{rl} rad {shlex.quote(str(chain.ingest))} -o - | true; echo ${{PIPESTATUS[0]}}"
    r = subprocess.run(["bash", "-c", line], capture_output=True, text=True, env=chain.env(), timeout=60)
    assert r.stdout.strip() == "141", r.stderr
    assert r.stderr == "", r.stderr
