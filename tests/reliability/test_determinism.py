"""Determinism: the same inputs and seed give byte-identical outputs from every stage, through the real CLI.

Provenance timestamps are fixed with ``SOURCE_DATE_EPOCH`` (every run here sets it); the provenance also names
the input files (path, size, mtime), so each stage is rerun on the very same input files.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from _reliability import SIM_ARGS, SOLVE_ARGS, Chain, check


def _digest(path: Path) -> dict[str, str]:
    if path.is_file():
        return {"": hashlib.sha256(path.read_bytes()).hexdigest()}
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def test_simulate_twice_gives_the_same_capture_directory(chain: Chain, tmp_path: Path) -> None:
    check(chain.run("simulate", str(tmp_path / "cap"), *SIM_ARGS))
    assert _digest(tmp_path / "cap") == _digest(chain.cap)


def test_every_mcap_stage_rerun_gives_the_same_bytes(chain: Chain, tmp_path: Path) -> None:
    t = tmp_path
    check(chain.run("ingest", str(chain.cap), "-o", str(t / "ingest.mcap")))
    check(chain.run("rad", str(chain.ingest), "-o", str(t / "rad.mcap")))
    check(chain.run("detect", str(chain.rad), "-o", str(t / "detect.mcap")))
    check(chain.run("match", str(chain.detect), "-o", str(t / "match.mcap"), "--table", str(t / "pairs.parquet")))
    check(chain.run("solve", str(chain.match), "-o", str(t / "solve.mcap"), "--json", str(t / "extrinsic.json"),
                    "--ros-yaml", str(t / "static_tf.yaml"), *SOLVE_ARGS))  # fmt: skip
    differ = [
        name
        for name in ("ingest", "rad", "detect", "match", "pairs", "solve", "solve_json", "ros_yaml")
        if _digest(getattr(chain, name)) != _digest(t / getattr(chain, name).name)
    ]
    assert differ == []


def test_calibrate_twice_gives_the_same_bytes(chain: Chain, tmp_path: Path) -> None:
    for k in (1, 2):
        check(chain.run("calibrate", str(chain.cap), "--json", str(tmp_path / f"x{k}.json"),
                        "-o", str(tmp_path / f"c{k}.mcap")))  # fmt: skip
    assert _digest(tmp_path / "x1.json") == _digest(tmp_path / "x2.json")
    assert _digest(tmp_path / "c1.mcap") == _digest(tmp_path / "c2.mcap")


def _rrd_rows(chain: Chain, rrd: Path) -> tuple[list[str], Counter[tuple[str, tuple[str, ...]]]]:
    """(store ids, multiset of (entity, row cells)) from ``rerun rrd print -vvv``, without rerun's own row ids,
    regardless of how rerun's batcher cut the rows into chunks."""
    r = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", "-vvv", str(rrd)], capture_output=True,
                       text=True, env=chain.env(), timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    stores = [lines[i + 2].strip() for i, x in enumerate(lines[:-2]) if "StoreId(" in x]
    rows: Counter[tuple[str, tuple[str, ...]]] = Counter()
    entity, drop = "", set()
    for line in lines:
        if line.startswith("Chunk("):
            entity = line.split(" - ", 1)[1].split(" - ", 1)[0] if " - " in line else ""
            continue
        if "┆" not in line:
            continue
        cells = [c.strip(" │") for c in line.split("┆")]
        if cells[0].startswith("RowId"):
            drop = {i for i, c in enumerate(cells) if c.startswith("RowId")}
        elif cells[0].startswith("row_"):
            rows[(entity, tuple(c for i, c in enumerate(cells) if i not in drop))] += 1
    return stores, rows


def test_export_rerun_twice(chain: Chain, tmp_path: Path) -> None:
    """The .rrd is not byte-identical: rerun gives every row and chunk a time-based id (TUID) and its batcher
    cuts rows into chunks by timing.  Its content is identical, and on the log's clock (not the export's)."""
    for k in (1, 2):
        check(chain.run("export", "rerun", str(chain.solve), "-o", str(tmp_path / f"x{k}.rrd")))
    (ids_a, a), (ids_b, b) = (_rrd_rows(chain, tmp_path / f"x{k}.rrd") for k in (1, 2))
    assert ids_a and ids_a == ids_b  # the recording id comes from the input log
    assert sum(a.values()) > 50
    assert a == b
    cells = " ".join(c for _, row in a for c in row)
    assert "2025-06-14" in cells and time.strftime("%Y-%m-%d") not in cells  # the simulated log's day, not today


def test_audit_table_twice(chain: Chain, tmp_path: Path) -> None:
    import polars as pl

    for k in (1, 2):
        check(chain.run("audit", str(chain.solve), "--table", str(tmp_path / f"a{k}.parquet"), "--workers", "1"))
    a, b = (pl.read_parquet(tmp_path / f"a{k}.parquet") for k in (1, 2))
    per_run = ["elapsed_s", "worker"]  # how long each log took and which process (host:pid) audited it
    assert set(per_run) <= set(a.columns) and a.height == 1
    assert a.drop(per_run).equals(b.drop(per_run))


@pytest.mark.parametrize("threads", ["1", "2"])
def test_solve_does_not_depend_on_thread_count(chain: Chain, tmp_path: Path, threads: str) -> None:
    env = dict(chain.env(), OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
    out = tmp_path / "x.json"
    r = subprocess.run([sys.executable, "-m", "radlog", "solve", str(chain.match), "--json", str(out), *SOLVE_ARGS],
                       capture_output=True, text=True, env=env, timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert out.read_bytes() == chain.solve_json.read_bytes()
