"""The radlog command line: help, error lines and exit codes, and `radlog info`."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from radlog.cli import COMMANDS, app

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "golden" / "tiny.mcap"


def _radlog(*args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess[bytes]:
    env = dict(os.environ, RADLOG_QUIET="1")
    return subprocess.run(
        [sys.executable, "-m", "radlog", *args], input=stdin, capture_output=True, env=env, cwd=REPO, timeout=120
    )


def test_help_lists_the_commands() -> None:
    result = _radlog("--help")
    assert result.returncode == 0
    text = result.stdout.decode()
    built = [name for name, module, _ in COMMANDS if importlib.util.find_spec(f"radlog.commands.{module}") is not None]
    assert "info" in built
    for name in built:
        assert f" {name} " in text, name


def test_help_imports_nothing_heavy() -> None:
    code = (
        "import sys; import radlog.cli; "
        "print(','.join(m for m in ('numpy', 'torch', 'cv2', 'mcap', 'polars') if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, cwd=REPO, timeout=120)
    assert result.returncode == 0, result.stderr.decode()
    assert result.stdout.decode().strip() == "", "command modules must import heavy packages inside the command"


def test_bad_path_is_exit_2_and_one_line(tmp_path: Path) -> None:
    result = _radlog("info", str(tmp_path / "missing.mcap"))
    assert result.returncode == 2
    lines = result.stderr.decode().strip().splitlines()
    assert lines == [f"radlog: error: {tmp_path / 'missing.mcap'}: no such file"]
    assert result.stdout == b""


def test_corrupted_log_is_exit_2_and_one_line(tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(GOLDEN.read_bytes()[:3000])
    result = _radlog("info", str(cut))
    assert result.returncode == 2
    lines = result.stderr.decode().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"radlog: error: {cut}: truncated MCAP")
    salvaged = _radlog("info", "--salvage", str(cut))
    assert salvaged.returncode == 0, salvaged.stderr.decode()
    assert "salvaged" in salvaged.stdout.decode()
    assert "radlog: warning:" in salvaged.stderr.decode()


def test_info_text() -> None:
    result = CliRunner().invoke(app, ["info", str(GOLDEN)])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "messages:   13 in 6 channels" in out
    assert "/camera/image" in out and "foxglove.CompressedImage" in out
    assert "2023-11-14T22:13:20.000000000Z .. 2023-11-14T22:13:20.099999999Z" in out
    assert "1700000000000000000 .. 1700000000099999999 ns" in out
    assert "zstd: 7" in out
    assert "[0] golden" in out and "purpose=logio golden" in out


@pytest.mark.parametrize("scan", [False, True])
def test_info_json_file_and_stdin_agree(scan: bool) -> None:
    args = ["info", "--json", *(["--scan"] if scan else [])]
    from_file = _radlog(*args, str(GOLDEN))
    from_stdin = _radlog(*args, "-", stdin=GOLDEN.read_bytes())
    assert from_file.returncode == 0 and from_stdin.returncode == 0, from_stdin.stderr.decode()
    a, b = json.loads(from_file.stdout), json.loads(from_stdin.stdout)
    assert b["path"] == "<stdin>" and b["source"] == "scan"
    assert a["source"] == ("scan" if scan else "summary")
    for key in ("message_count", "start_ns", "end_ns", "chunks", "provenance", "library", "metadata_count"):
        assert a[key] == b[key], key
    counts = {c["topic"]: c["message_count"] for c in b["channels"]}
    assert counts == {c["topic"]: c["message_count"] for c in a["channels"]}
    assert counts["/camera/image"] == 4 and counts["/debug/note"] == 2
    assert a["provenance"][0]["stage"] == "golden"


def test_ctrl_c_inside_exec_code_still_exits_130(tmp_path: Path) -> None:
    """A Ctrl-C that lands in code run by ``exec`` (dataclass creation, e.g. during torch's import) exits 130
    under ``python -m`` too: CPython would otherwise mark the handled KeyboardInterrupt as unhandled and die of
    SIGINT at exit (a flaky rc -2 in the reliability suite's Ctrl-C test)."""
    (tmp_path / "ctrl_c_in_exec.py").write_text(
        "from radlog.cli import _guarded\n\n\n"
        "@_guarded\n"
        "def command() -> None:\n"
        "    exec('raise KeyboardInterrupt')\n\n\n"
        "command()\n"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    r = subprocess.run(
        [sys.executable, "-m", "ctrl_c_in_exec"], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=60
    )
    assert r.returncode == 130, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "radlog: interrupted"


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--camera-boxes", "labels,labels", "camera boxes"),
        ("--camera-boxes", "labels, ", "camera boxes"),
        ("--camera-boxes", "", "camera boxes"),
        ("--scenarios", "parking-lot,parking-lot", "scenarios"),
        ("--scenarios", "parking-lot,highway", "unknown ['highway']"),
        ("--scenarios", "", "scenarios"),
    ],
)
def test_bad_options_of_the_discriminator_training_are_exit_2_before_any_work(
    tmp_path: Path, option: str, value: str, message: str
) -> None:
    work = tmp_path / "work"
    result = _radlog("train", "discriminator", option, value, "--work", str(work), "--out", str(tmp_path / "d.pt"))
    assert result.returncode == 2
    err = result.stderr.decode().strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not work.exists() and not (tmp_path / "d.pt").exists()
