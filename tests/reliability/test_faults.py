"""Faults through the real CLI, for every stage that writes: SIGKILL / SIGTERM / Ctrl-C mid-run, stale temporaries,
truncated and CRC-corrupted inputs, a full disk (RLIMIT_FSIZE), unwritable and missing output folders."""

from __future__ import annotations

import os
import resource
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from _reliability import RADLOG, SIM_ARGS, SOLVE_ARGS, Chain, copy_to, default_signals, leftovers

# ----- helpers -------------------------------------------------------------------------------------------------

#: Runs the real CLI with an audit hook that SIGKILLs the process just before it renames a file onto argv[1]
#: (or, for "rmtree:PATH", just before it removes PATH's contents): the latest moment of a write.
_KILL_AT = r"""
import os, signal, sys
when, _, path = sys.argv[1].rpartition(":")
target = os.path.abspath(path)
def hook(event, args):
    if when == "rename" and event == "os.rename" and os.path.abspath(os.fsdecode(args[1])) == target:
        os.kill(os.getpid(), signal.SIGKILL)
    if when == "rmtree" and event == "shutil.rmtree":
        if os.path.dirname(os.path.abspath(os.fsdecode(args[0]))) == os.path.dirname(target):
            os.kill(os.getpid(), signal.SIGKILL)
sys.addaudithook(hook)
sys.argv = ["radlog"] + sys.argv[2:]
from radlog.cli import main
main(sys.argv[1:])
"""


def _killed_at(chain: Chain, when: str, target: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _KILL_AT, f"{when}:{target}", *args],
        capture_output=True, text=True, env=chain.env(), timeout=120,
    )  # fmt: skip


def _temps_of(folder: Path, name: str) -> list[str]:
    return [n for n in leftovers(folder) if n.startswith(f".{name}.")]


def _wait_for(cond: Callable[[], bool], proc: subprocess.Popen[bytes], timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if proc.poll() is not None:
            err = proc.stderr.read().decode() if proc.stderr else ""
            raise AssertionError(f"exited {proc.returncode} before the condition: {err[-2000:]}")
        if time.monotonic() > end:
            proc.kill()
            raise AssertionError("timed out")
        time.sleep(0.002)


def _feed_partially(proc: subprocess.Popen[bytes], data: bytes) -> threading.Thread:
    """Write ``data`` to the process's stdin and keep the pipe open (the stage then waits for more)."""

    def feed() -> None:
        try:
            assert proc.stdin is not None
            proc.stdin.write(data)
            proc.stdin.flush()
        except (BrokenPipeError, ValueError, OSError):
            pass

    thread = threading.Thread(target=feed, daemon=True)
    thread.start()
    return thread


def _popen(chain: Chain, *args: str, stdin: int | None = subprocess.PIPE) -> subprocess.Popen[bytes]:
    return subprocess.Popen([*RADLOG, *args], stdin=stdin, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env=chain.env(), preexec_fn=default_signals)  # fmt: skip


def _finish(proc: subprocess.Popen[bytes]) -> tuple[int, str]:
    """Wait for the process, then read its stderr.  Its stdin stays open until it has exited: closing it first
    (as ``communicate`` does) would hand a stage that has not yet handled its signal an end of input."""
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    err = proc.stderr.read() if proc.stderr is not None else b""
    if proc.stdin is not None:
        try:
            proc.stdin.close()
        except OSError:
            pass
    return proc.returncode, err.decode()


# stage, its input in the chain, extra args; each is fed half its input on stdin and killed while it waits for more
STREAMED = [
    ("rad", "ingest", ()),
    ("detect", "rad", ()),
    ("match", "detect", ()),
    ("solve", "match", SOLVE_ARGS),
]


# ----- SIGKILL mid-write -----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("stage", "source", "extra"), STREAMED, ids=[s[0] for s in STREAMED])
def test_sigkill_mid_stream_keeps_the_previous_output(
    chain: Chain, tmp_path: Path, stage: str, source: str, extra: tuple[str, ...]
) -> None:
    target = copy_to(getattr(chain, stage), tmp_path / "out.mcap")  # a previous good output
    before = target.read_bytes()
    data = getattr(chain, source).read_bytes()
    proc = _popen(chain, stage, "-", "-o", str(target), *extra)
    _feed_partially(proc, data[: len(data) // 2])
    _wait_for(lambda: bool(_temps_of(tmp_path, "out.mcap")), proc)
    time.sleep(0.3)  # let it process (and write) what it was given
    proc.send_signal(signal.SIGKILL)
    code, _ = _finish(proc)
    assert code == -signal.SIGKILL
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == ["out.mcap"]


@pytest.mark.parametrize("stage", ["ingest", "simulate", "calibrate"])
def test_sigkill_while_writing_from_a_capture(chain: Chain, tmp_path: Path, stage: str) -> None:
    if stage == "simulate":
        target = copy_to(chain.cap, tmp_path / "cap")
        i = SIM_ARGS.index("--seconds")
        long_args = [*SIM_ARGS[:i], "--seconds", "60", *SIM_ARGS[i + 2 :]]  # still writing when it is killed
        args = ["simulate", str(target), *long_args, "--seed", "4", "--force"]
        name = "cap"
    elif stage == "ingest":
        target = copy_to(chain.ingest, tmp_path / "out.mcap")
        args, name = ["ingest", str(chain.cap), "-o", str(target), "--force"], "out.mcap"
    else:
        target = copy_to(chain.solve, tmp_path / "out.mcap")
        args = ["calibrate", str(chain.cap), "-o", str(target), "--json", str(tmp_path / "x.json")]
        name = "out.mcap"
    import psutil

    before = _digest(target)
    proc = _popen(chain, *args, stdin=subprocess.DEVNULL)
    _wait_for(lambda: bool(_temps_of(tmp_path, name)), proc)
    children: list[psutil.Process] = []
    if stage == "simulate":  # wait for its radar process too
        _wait_for(lambda: bool(children.extend(psutil.Process(proc.pid).children(recursive=True)) or children), proc)
    else:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    code, _ = _finish(proc)
    assert code == -signal.SIGKILL
    assert _digest(target) == before
    assert not (tmp_path / "x.json").exists()
    # simulate's radar process notices that its parent is gone and ends (it must not go on writing)
    _, alive = psutil.wait_procs(children, timeout=10)
    assert alive == [], alive


def _digest(path: Path) -> dict[str, bytes]:
    if path.is_file():
        return {"": path.read_bytes()}
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


SIDE_FILES = ["solve-json", "solve-ros-yaml", "match-table", "calibrate-json", "export-rrd", "audit-table", "simulate"]


@pytest.mark.parametrize("what", SIDE_FILES)
def test_sigkill_at_the_rename_keeps_the_previous_file(chain: Chain, tmp_path: Path, what: str) -> None:
    """The process dies when the new file is complete but not yet in place: the old one is intact."""
    intr = chain.cap / "camera.yaml"
    previous = tmp_path / "previous"
    previous.write_bytes(b"previous output\n")
    when = "rename"
    if what == "solve-json":
        target, args = tmp_path / "x.json", ["solve", "--pairs", str(chain.pairs), "--intrinsics", str(intr)]
        args += ["--json", str(tmp_path / "x.json"), *SOLVE_ARGS]
    elif what == "solve-ros-yaml":
        target, args = tmp_path / "tf.yaml", ["solve", "--pairs", str(chain.pairs), "--intrinsics", str(intr)]
        args += ["--ros-yaml", str(tmp_path / "tf.yaml"), *SOLVE_ARGS]
    elif what == "match-table":
        target = tmp_path / "pairs.parquet"
        args = ["match", str(chain.detect), "-o", str(tmp_path / "m.mcap"), "--table", str(target)]
    elif what == "calibrate-json":
        target, args = tmp_path / "x.json", ["calibrate", str(chain.cap), "--json", str(tmp_path / "x.json")]
    elif what == "export-rrd":
        target, args = tmp_path / "x.rrd", ["export", "rerun", str(chain.solve), "-o", str(tmp_path / "x.rrd")]
    elif what == "audit-table":
        target = tmp_path / "audit.parquet"
        args = ["audit", str(chain.solve), "--table", str(target), "--workers", "1"]
    else:
        target = copy_to(chain.cap, tmp_path / "cap")
        args = ["simulate", str(target), *SIM_ARGS, "--seed", "4", "--force"]
        when = "rmtree"  # --force swaps the new capture in atomically, then removes the old one: die in between
    if target.exists():
        before = _digest(target)
    else:
        copy_to(previous, target)
        before = _digest(target)
    r = _killed_at(chain, when, target, *args)
    assert r.returncode == -signal.SIGKILL, r.stderr[-2000:]
    if what == "simulate":
        # the new capture is in place whole (the old one went into a hidden temp)
        assert (target / "ground_truth.json").is_file() and _digest(target) != before
        assert '"seed": 4' in (target / "ground_truth.json").read_text()
    else:
        assert _digest(target) == before
    assert _temps_of(tmp_path, target.name), "SIGKILL cannot clean up: its temp stays (hidden) until the next run"


def test_the_next_run_removes_temps_left_by_a_killed_one(chain: Chain, tmp_path: Path) -> None:
    intr = chain.cap / "camera.yaml"
    target = tmp_path / "x.json"
    args = ["solve", "--pairs", str(chain.pairs), "--intrinsics", str(intr), "--json", str(target), *SOLVE_ARGS]
    r = _killed_at(chain, "rename", target, *args)
    assert r.returncode == -signal.SIGKILL
    stale = _temps_of(tmp_path, "x.json")
    assert len(stale) == 1
    # a temp of a live process (this one) and of another host are left alone
    from radlog.fsutil import temp_path_for

    live = temp_path_for(target)  # named as this (live) process's
    live.write_text("in progress")
    other = tmp_path / ".x.json.otherhost-1.0123abcd.tmp"
    other.write_text("someone else's")
    r = chain.run(*args)
    assert r.returncode == 0, r.stderr
    assert target.is_file()
    assert sorted(_temps_of(tmp_path, "x.json")) == sorted([live.name, other.name])


def test_remove_stale_temps_keeps_live_and_foreign_files(tmp_path: Path) -> None:
    from radlog.fsutil import remove_stale_temps, temp_path_for

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    mine = temp_path_for(tmp_path / "a.mcap")
    stale = tmp_path / mine.name.replace(f"-{os.getpid()}.", f"-{dead.pid}.")
    stale_dir = tmp_path / mine.name.replace(f"-{os.getpid()}.", f"-{dead.pid}.").replace(".tmp", "")
    unrelated = tmp_path / stale.name.replace(".a.mcap.", ".b.mcap.")  # another target's
    for p in (mine, stale, unrelated):
        p.write_text("x")
    stale_dir.mkdir()
    (stale_dir / "f").write_text("x")
    removed = remove_stale_temps(tmp_path / "a.mcap")
    assert sorted(removed) == sorted([stale, stale_dir])
    assert mine.exists() and unrelated.exists()


# ----- SIGTERM / Ctrl-C ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("sig", "code", "word"), [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")]
)
def test_sigterm_and_ctrl_c_clean_up(chain: Chain, tmp_path: Path, sig: int, code: int, word: str) -> None:
    target = copy_to(chain.rad, tmp_path / "out.mcap")
    before = target.read_bytes()
    data = chain.ingest.read_bytes()
    proc = _popen(chain, "rad", "-", "-o", str(target))
    _feed_partially(proc, data[: len(data) // 2])
    _wait_for(lambda: bool(_temps_of(tmp_path, "out.mcap")), proc)
    time.sleep(0.3)
    proc.send_signal(sig)
    rc, err = _finish(proc)
    assert rc == code, err
    assert err.strip().splitlines()[-1] == f"radlog: {word}"
    assert "Traceback" not in err
    assert target.read_bytes() == before
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_simulate_interrupted_leaves_no_half_capture(chain: Chain, tmp_path: Path, sig: int, code: int) -> None:
    out = tmp_path / "cap"
    # a minute of capture: still being written when the signal comes, however fast the machine
    args = [*SIM_ARGS[: SIM_ARGS.index("--seconds")], "--seconds", "60", *SIM_ARGS[SIM_ARGS.index("--seconds") + 2 :]]
    proc = _popen(chain, "simulate", str(out), *args, stdin=subprocess.DEVNULL)
    _wait_for(lambda: bool(_temps_of(tmp_path, "cap")), proc)
    time.sleep(0.3)
    proc.send_signal(sig)
    rc, err = _finish(proc)
    assert rc == code, err
    assert "Traceback" not in err
    assert not out.exists()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize(
    ("sig", "code", "word"), [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")]
)
def test_calibrate_interrupted_ends_its_camera_process(
    chain: Chain, tmp_path: Path, sig: int, code: int, word: str
) -> None:
    """calibrate's camera child process (radlog.stages.camera_process) is ended with it; nothing is left behind."""
    import psutil

    args = ["calibrate", str(chain.cap), "--json", str(tmp_path / "x.json"), "-o", str(tmp_path / "x.mcap")]
    proc = _popen(chain, *args, stdin=subprocess.DEVNULL)
    children: list[psutil.Process] = []

    def child_started() -> bool:
        try:
            children[:] = psutil.Process(proc.pid).children(recursive=True)
            return any("radlog.stages.camera_process" in " ".join(c.cmdline()) for c in children)
        except psutil.Error:  # a process that is just starting or ending
            return False

    _wait_for(child_started, proc)
    proc.send_signal(sig)
    rc, err = _finish(proc)
    assert rc == code, err
    assert err.strip().splitlines()[-1] == f"radlog: {word}"
    assert "Traceback" not in err
    _, alive = psutil.wait_procs(children, timeout=10)
    assert alive == []
    assert leftovers(tmp_path) == []


# ----- truncated and corrupted inputs ----------------------------------------------------------------------------

# stage command, its input, extra args
READERS = [
    (["rad"], "ingest", []),
    (["detect"], "rad", []),
    (["match"], "detect", []),
    (["solve"], "match", SOLVE_ARGS),
    (["export", "rerun"], "solve", []),
]


def _chunk_ends(data: bytes) -> list[int]:
    """Byte offsets where each chunk record of an MCAP file ends."""
    pos, ends = 8, []  # after the magic
    while pos + 9 <= len(data):
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if opcode == 0x0F:  # DataEnd
            break
        pos += 9 + length
        if opcode == 0x06:
            ends.append(pos)
    return ends


def _truncated(src: Path, dst: Path) -> Path:
    """``src`` cut as a crashed recorder leaves it: in the middle of a chunk, or (one chunk) past the last one."""
    data = src.read_bytes()
    ends = _chunk_ends(data)
    cut = (ends[0] + ends[1]) // 2 if len(ends) >= 3 else ends[-1] + 100
    dst.write_bytes(data[:cut])
    return dst


@pytest.mark.parametrize(("cmd", "source", "extra"), READERS, ids=[" ".join(r[0]) for r in READERS])
def test_truncated_input_refused_by_default_read_with_salvage(
    chain: Chain, tmp_path: Path, cmd: list[str], source: str, extra: list[str]
) -> None:
    src = getattr(chain, source)
    # keep the first chunk or so: a log cut where a crashed recorder left it
    cut = _truncated(src, tmp_path / "cut.mcap")
    out = tmp_path / ("out.rrd" if cmd[0] == "export" else "out.mcap")
    r = chain.run(*cmd, str(cut), "-o", str(out), *extra)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("radlog: error:") and "truncated" in lines[0], r.stderr
    assert "cut.mcap" in lines[0]
    assert not out.exists() and leftovers(tmp_path) == []
    r = chain.run(*cmd, str(cut), "-o", str(out), "--salvage", *extra)
    assert r.returncode in (0, 1), r.stderr  # 1: solve may have too few pairs left, with its reason
    assert "radlog: warning:" in r.stderr and "Traceback" not in r.stderr
    if r.returncode == 0:
        assert out.is_file() and leftovers(tmp_path) == []
        if out.suffix == ".mcap":
            from radlog.logio.reader import open_log

            with open_log(str(out)) as reader:  # a whole, valid log (no salvage needed)
                assert sum(1 for _ in reader.messages()) > 0
    else:
        assert "radlog: error:" in r.stderr and not out.exists()


def _first_chunk_offset(data: bytes) -> int:
    pos = 8  # magic
    while pos < len(data):
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if opcode == 0x06:
            return pos
        pos += 9 + length
    raise AssertionError("no chunk")


def test_crc_error_named_with_its_byte_position(chain: Chain, tmp_path: Path) -> None:
    data = bytearray(chain.ingest.read_bytes())
    start = _first_chunk_offset(bytes(data))
    crc_at = start + 9 + 8 + 8 + 8  # opcode, length, start time, end time, uncompressed size
    data[crc_at] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    r = chain.run("rad", str(bad), "-o", str(tmp_path / "o.mcap"))
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("radlog: error:") and "CRC" in line and f"byte {start}" in line, line
    assert not (tmp_path / "o.mcap").exists()


# ----- full disk, unwritable and missing folders ----------------------------------------------------------------


def _one_error_line(stderr: str) -> str:
    """The single ``radlog: error:`` line, which must end stderr (summaries may precede it), no traceback."""
    lines = stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("radlog: error:")]
    assert len(errors) == 1 and lines[-1] == errors[0] and "Traceback" not in stderr, stderr[-3000:]
    return errors[0]


def _small_fsize(limit: int) -> Callable[[], None]:
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit then fail with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


def _writers(chain: Chain, out: Path) -> dict[str, list[str]]:
    intr = chain.cap / "camera.yaml"
    return {
        "ingest": ["ingest", str(chain.cap), "-o", str(out / "o.mcap")],
        "rad": ["rad", str(chain.ingest), "-o", str(out / "o.mcap")],
        "detect": ["detect", str(chain.rad), "-o", str(out / "o.mcap")],
        "match": ["match", str(chain.detect), "-o", str(out / "m.mcap"), "--table", str(out / "p.parquet")],
        "solve": [
            "solve",
            "--pairs",
            str(chain.pairs),
            "--intrinsics",
            str(intr),
            "--json",
            str(out / "x.json"),
            *SOLVE_ARGS,
        ],
        "calibrate": ["calibrate", str(chain.cap), "--json", str(out / "x.json")],
        "export": ["export", "rerun", str(chain.solve), "-o", str(out / "x.rrd")],
        "audit": ["audit", str(chain.solve), "--table", str(out / "a.parquet"), "--workers", "1"],
        "simulate": ["simulate", str(out / "cap"), *SIM_ARGS],
    }


WRITERS = ["ingest", "rad", "detect", "match", "solve", "calibrate", "export", "audit", "simulate"]


@pytest.mark.parametrize("stage", WRITERS)
def test_full_disk_gives_one_clear_line(chain: Chain, tmp_path: Path, stage: str) -> None:
    out = tmp_path / "out"
    out.mkdir()
    r = subprocess.run([*RADLOG, *_writers(chain, out)[stage]], capture_output=True, text=True, env=chain.env(),
                       timeout=120, preexec_fn=_small_fsize(256))  # fmt: skip
    assert r.returncode == 2, r.stderr[-3000:]
    line = _one_error_line(r.stderr)
    assert "File too large" in line or "full" in line, line
    assert list(out.iterdir()) == []


def _unwritable_folder(tmp_path: Path) -> Path:
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        return locked
    probe = Path("/sys") / f".radlog-probe-{os.getpid()}"  # root writes anywhere but in sysfs
    try:
        probe.write_text("x")
    except OSError:
        return Path("/sys")
    probe.unlink()
    pytest.skip("no unwritable folder for root here")


@pytest.mark.parametrize("stage", WRITERS)
def test_unwritable_and_missing_folders(chain: Chain, tmp_path: Path, stage: str) -> None:
    for folder, words in (
        (_unwritable_folder(tmp_path), ("ermission", "not permitted")),
        (tmp_path / "missing", ("not exist",)),
    ):
        r = chain.run(*_writers(chain, folder)[stage])
        assert r.returncode == 2, r.stderr[-3000:]
        line = _one_error_line(r.stderr)
        assert any(w in line for w in words) and str(folder) in line, line
    assert not (tmp_path / "missing").exists()


def test_side_files_get_the_usual_mode_not_a_private_temp_mode(chain: Chain) -> None:
    """Temporaries are created like a plain open() (0o666 less the umask), not 0o600 like mkstemp's."""
    umask = os.umask(0)
    os.umask(umask)
    for path in (chain.solve_json, chain.pairs, chain.ros_yaml, chain.solve, chain.cap / "camera.yaml"):
        assert path.stat().st_mode & 0o777 == 0o666 & ~umask, path
