"""Benchmark: the wall time of ``radlog calibrate`` on a capture, in its thread / process layouts, side by side.

Runs the CLI as a user does (``radlog calibrate CAPTURE --json X``, a fresh process each time, model loading
included), alternating the layouts ``--rounds`` times so that they share the machine's state, and reports each
layout's median wall time and its ratio to the one-thread, one-process chain (the reference: the stages one
after another, as the piped chain runs them).  The extrinsic of every run must be the same (the layouts only
move work between threads and processes); the script exits 1 if it is not.

    python pipelines/bench_calibrate_speed.py CAPTURE_DIR [--rounds 3] [--frame-stride 2|auto] [--json out.json]

``--frame-stride N`` adds the default layout with ``--frame-stride N`` to the rounds: its wall time against the
same references, and the angle between its extrinsic and the every-frame one (a stride calibrates on other frames,
so its extrinsic is not expected to be the same and is left out of the same-extrinsic check).

A capture: ``radlog simulate --scenario parking-lot --seed 0 --seconds 60 CAPTURE_DIR`` (the issue's 60 s of
30 fps data; keep its labels out of calibrate: they are not read).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: name -> extra calibrate arguments
LAYOUTS: dict[str, list[str]] = {
    "1 thread": ["--threads", "1", "--no-camera-process"],
    "3 threads": ["--threads", "2", "--no-camera-process"],
    "3 threads + camera process (default)": [],
}
REFERENCE = "1 thread"
DEFAULT = "3 threads + camera process (default)"


def run_once(capture: Path, extra: list[str], json_path: Path) -> float:
    """Wall time (s) of one ``radlog calibrate`` run."""
    cmd = [sys.executable, "-m", "radlog", "calibrate", str(capture), "--json", str(json_path), "-q", *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, RADLOG_QUIET="1"), check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"calibrate {' '.join(extra)} failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    return wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("capture", type=Path, help="capture directory")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each layout (alternating)")
    ap.add_argument("--json", default="", help="also write the results here")
    ap.add_argument("--frame-stride", default="1", help="also time the default layout with this stride (N|auto)")
    args = ap.parse_args()
    if not args.capture.is_dir():
        print(f"{args.capture}: not a capture directory", file=sys.stderr)
        return 2
    layouts = dict(LAYOUTS)
    strided = ""
    if args.frame_stride != "1":
        strided = f"{DEFAULT} + --frame-stride {args.frame_stride}"
        layouts[strided] = [*LAYOUTS[DEFAULT], "--frame-stride", str(args.frame_stride)]
    walls: dict[str, list[float]] = {name: [] for name in layouts}
    results: dict[str, list[dict[str, object]]] = {name: [] for name in layouts}
    with tempfile.TemporaryDirectory() as d:
        for k in range(args.rounds):
            for i, (name, extra) in enumerate(layouts.items()):
                out = Path(d) / f"{i}-{k}.json"
                walls[name].append(run_once(args.capture, extra, out))
                ext = json.loads(out.read_text())
                results[name].append({"R": ext["rotation_matrix"], "t": ext["translation_m"]})
                print(f"round {k + 1}: {name}: {walls[name][-1]:.1f} s", file=sys.stderr)
    same = all(r == results[REFERENCE][0] for name, rs in results.items() if name != strided for r in rs)
    ref = statistics.median(walls[REFERENCE])
    default = statistics.median(walls[DEFAULT])
    report: dict[str, object] = {
        "capture": str(args.capture),
        "rounds": args.rounds,
        "median_wall_s": {name: statistics.median(w) for name, w in walls.items()},
        "wall_s": walls,
        "ratio_to_one_thread": {name: statistics.median(w) / ref for name, w in walls.items()},
        "ratio_to_default": {name: statistics.median(w) / default for name, w in walls.items()},
        "same_extrinsic": same,
        "cpu_count": os.cpu_count(),
    }
    if strided:
        report["frame_stride"] = args.frame_stride
        from radlog.geometry.metrics import rotation_error_deg

        report["strided_rotation_from_every_frame_deg"] = rotation_error_deg(
            results[strided][0]["R"], results[REFERENCE][0]["R"]
        )
    print(json.dumps(report, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
