"""Safety: no pickle execution from any file given to a command, no shell built from strings, and no path taken
from a log used to write outside the output folder."""

from __future__ import annotations

import ast
import os
from pathlib import Path

import numpy as np
import pytest
from _reliability import Chain

PACKAGE = Path(__file__).resolve().parents[2] / "radlog"


class _Payload:
    """Unpickling this creates the folder ``marker`` (a stand-in for any code a pickle can run)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (os.mkdir, (str(self.marker),))


def _malicious_checkpoint(path: Path, marker: Path) -> Path:
    import torch

    torch.save({"state_dict": {"w": torch.zeros(2)}, "meta": _Payload(marker)}, str(path))
    return path


def test_the_payload_really_runs_when_unpickled(tmp_path: Path) -> None:
    """The check below is meaningful: a plain (unsafe) load of the same file runs the payload."""
    import torch

    marker = tmp_path / "ran"
    ckpt = _malicious_checkpoint(tmp_path / "evil.pt", marker)
    torch.load(str(ckpt), weights_only=False)
    assert marker.is_dir()


WEIGHTS_OPTIONS = {
    "detect --radar-weights": lambda c, w: ["detect", str(c.rad), "-o", "-", "--radar-detector", "yolo",
                                            "--radar-weights", w],
    "detect --radar-features": lambda c, w: ["detect", str(c.rad), "-o", "-", "--radar-features", w],
    "detect --camera-detector builtin:": lambda c, w: ["detect", str(c.rad), "-o", "-", "--camera-detector",
                                                       f"builtin:{w}"],
    "match --weights": lambda c, w: ["match", str(c.detect), "-o", "-", "--weights", w],
    "calibrate --weights": lambda c, w: ["calibrate", str(c.cap), "--json", str(Path(w).parent / "x.json"),
                                         "--weights", w],
}  # fmt: skip


@pytest.mark.parametrize("option", list(WEIGHTS_OPTIONS))
def test_a_malicious_checkpoint_is_refused_without_running(chain: Chain, tmp_path: Path, option: str) -> None:
    marker = tmp_path / "pwned"
    ckpt = _malicious_checkpoint(tmp_path / "evil.pt", marker)
    args = [str(tmp_path / "out.mcap") if a == "-" else a for a in WEIGHTS_OPTIONS[option](chain, str(ckpt))]
    r = chain.run(*args)
    assert not marker.exists(), "the pickle payload ran"
    assert r.returncode == 2, r.stderr[-2000:]
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("radlog: error:") and "evil.pt" in last and "Traceback" not in r.stderr, r.stderr[-2000:]


def test_a_malicious_training_cache_is_refused_without_running(chain: Chain, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    cache = tmp_path / "cache"
    cache.mkdir()
    bad = np.empty(1, dtype=object)
    bad[0] = _Payload(marker)
    # the file the radar trainings look for first (radlog.models.radar_train.load_features)
    np.savez(cache / "train-1000-1000-1s.npz", inputs=bad)
    r = chain.run("train", "radar-features", "--out", str(tmp_path / "w.pt"), "--seeds", "1000-1000",
                  "--eval-seeds", "0-1", "--seconds", "1", "--cache", str(cache))  # fmt: skip
    assert not marker.exists(), "the pickle payload ran"
    assert r.returncode == 2, r.stderr[-2000:]
    assert "npz" in r.stderr.strip().splitlines()[-1] and "Traceback" not in r.stderr


# ----- a static check of the package source ---------------------------------------------------------------------


def _call_name(node: ast.Call) -> str:
    parts: list[str] = []
    f: ast.expr = node.func
    while isinstance(f, ast.Attribute):
        parts.append(f.attr)
        f = f.value
    parts.append(f.id if isinstance(f, ast.Name) else "<expr>")  # e.g. make().eval() is not eval()
    return ".".join(reversed(parts))


def _kw(node: ast.Call, name: str) -> ast.expr | None:
    return next((k.value for k in node.keywords if k.arg == name), None)


def _is_const(node: ast.expr | None, value: object) -> bool:
    return isinstance(node, ast.Constant) and node.value is value


UNSAFE_CALLS = {
    "os.system", "os.popen", "subprocess.getoutput", "subprocess.getstatusoutput", "pickle.load", "pickle.loads",
    "yaml.load", "yaml.unsafe_load", "yaml.full_load", "marshal.loads", "eval", "exec",
}  # fmt: skip


def unsafe_spots(source: str, filename: str = "<src>") -> list[str]:
    """Lines of ``source`` that run a shell, unpickle, or load without the safe flag (``file:line: what``)."""
    found: list[str] = []
    for node in ast.walk(ast.parse(source, filename)):
        if not isinstance(node, ast.Call):
            continue
        name = _call_name(node)
        where = f"{filename}:{node.lineno}"
        if _is_const(_kw(node, "shell"), True):
            found.append(f"{where}: shell=True")
        if name in UNSAFE_CALLS or (name.endswith(".system") and name.startswith("os")):
            found.append(f"{where}: {name}")
        if name == "torch.load":
            if not _is_const(_kw(node, "weights_only"), True):
                found.append(f"{where}: torch.load without weights_only=True")
        if name in ("np.load", "numpy.load") and not _is_const(_kw(node, "allow_pickle"), False):
            found.append(f"{where}: np.load without allow_pickle=False")
        if name.startswith("os.exec") or name.startswith("os.spawn"):
            found.append(f"{where}: {name}")
    return found


def test_the_source_check_catches_what_it_looks_for() -> None:
    bad = (
        "import os, subprocess, torch, numpy as np, pickle, yaml\n"
        "subprocess.run(cmd, shell=True)\nos.system('ls ' + name)\nos.popen(x)\n"
        "torch.load(p)\ntorch.load(p, weights_only=False)\nnp.load(p)\npickle.loads(b)\nyaml.load(t)\n"
    )
    assert len(unsafe_spots(bad)) == 8
    good = "torch.load(p, weights_only=True)\nnp.load(p, allow_pickle=False)\nsubprocess.run([exe, arg])\n"
    assert unsafe_spots(good) == []


def test_the_package_runs_no_shell_and_loads_nothing_unsafely() -> None:
    files = sorted(p for p in PACKAGE.rglob("*.py") if "_proto" not in p.parts)
    assert len(files) > 50
    found = [spot for p in files for spot in unsafe_spots(p.read_text(encoding="utf-8"), str(p.relative_to(PACKAGE)))]
    assert found == []


# ----- paths from a log never used to write outside the output folder ------------------------------------------

HOSTILE = ["../../evil", "/tmp/radlog-evil-abs", "..", "a/../../b", "C:\\evil", "evil\x00nul"]


def _hostile_log(chain: Chain, path: Path, abs_target: Path) -> Path:
    """The chain's solved log plus channels, frame ids and metadata whose names are paths out of the folder."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    from radlog.logio.reader import open_log
    from radlog.logio.writer import open_output

    names = [*HOSTILE, str(abs_target)]
    with open_log(str(chain.solve)) as reader, open_output(path, stage="hostile", config=None, inputs=[]) as w:
        t0 = None
        for m in reader.messages():
            t0 = m.log_time_ns if t0 is None else t0
            w.copy(m)
        assert t0 is not None
        for i, name in enumerate(names):
            tf = FrameTransform(parent_frame_id=name, child_frame_id=name.replace("\x00", ""))
            w.write("/" + name.lstrip("/"), tf, t0 + i)
            w.write(name if name.startswith("/") else "/tf/" + name, tf, t0 + i)
            w.add_metadata(name, {"path": name, "filename": name})
    return path


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def test_hostile_names_in_a_log_write_nothing_outside(chain: Chain, tmp_path: Path) -> None:
    abs_target = tmp_path / "abs_evil"
    work = tmp_path / "a" / "b" / "work"
    work.mkdir(parents=True)
    log = _hostile_log(chain, work / "hostile.mcap", abs_target)
    before = _tree(tmp_path)
    runs = [
        ["info", str(log)],
        ["export", "rerun", str(log), "-o", str(work / "x.rrd")],
        ["audit", str(log), "--table", str(work / "audit.parquet"), "--workers", "1"],
        ["solve", str(log), "-o", str(work / "s.mcap"), "--json", str(work / "x.json"), "--sampling", "all",
         "--min-points", "4"],
        ["match", str(log), "-o", str(work / "m.mcap"), "--table", str(work / "p.parquet")],
    ]  # fmt: skip
    for args in runs:
        r = chain.run(*args)
        assert r.returncode in (0, 1, 2) and "Traceback" not in r.stderr, (args, r.stderr[-2000:])
    created = _tree(tmp_path) - before
    expected = {f"a/b/work/{n}" for n in ("x.rrd", "audit.parquet", "s.mcap", "x.json", "m.mcap", "p.parquet")}
    assert created <= expected, created - expected
    assert not abs_target.exists() and not Path("/tmp/radlog-evil-abs").exists()
    assert not (tmp_path / "a" / "evil").exists() and not (tmp_path / "evil").exists()


def test_a_capture_naming_frames_outside_its_folder_is_refused(chain: Chain, tmp_path: Path) -> None:
    import shutil

    cap = tmp_path / "cap"
    shutil.copytree(chain.cap, cap)
    outside = tmp_path / "secret.jpg"
    shutil.copyfile(next((cap / "camera").glob("*.jpg")), outside)
    ts = cap / "camera" / "timestamps.csv"
    lines = ts.read_text().splitlines()
    first = lines[1].split(",")
    lines[1] = ",".join(["../../secret.jpg" if "jpg" in f else f for f in first])
    ts.write_text("\n".join(lines) + "\n")
    before = _tree(tmp_path)
    r = chain.run("ingest", str(cap), "-o", str(tmp_path / "o.mcap"))
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.strip().splitlines()[-1].startswith("radlog: error:")
    assert _tree(tmp_path) == before
