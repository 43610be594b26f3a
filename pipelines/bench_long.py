"""Benchmark: peak memory and wall time of the whole chain on a short and a long simulated log.

For each length (default 60 s and 600 s, same scenario, seed and settings):

1. ``radlog simulate`` the capture (reused when the directory exists and ``--reuse``);
2. ``radlog calibrate CAPTURE --json X`` (one streaming process);
3. the piped stages, each its own process connected by OS pipes (no shell)::

       radlog ingest CAP -o - | radlog rad - -o - | radlog detect - -o - | radlog match - -o - \\
           | radlog solve - -o OUT --json X

Each process's peak RSS comes from ``os.wait4`` (the kernel's ``ru_maxrss`` of that child alone); process
trees (simulate's radar process) are also polled with psutil every 0.2 s and the peak of the sum is kept.
The report is one row per (length, process) with the peak RSS (MiB) and the wall time (s), then the
long/short ratio of the peaks: the target is flat memory (ratio <= 1.1).

Usage::

    nice -n 10 python pipelines/bench_long.py --seconds 60 600 --work /tmp/bench_long [--json out.json]

Measured (2026-12-13, the 2-core shared dev VM under heavy load from other work, so wall times are inflated;
``--seconds 60 600 --fps 10 --frame-period-ms 100 --width 320 --height 180``, parking-lot seed 0: 600 and 6000
radar frames, as many images)::

     length  process     peak_MiB   wall_s
        60s  simulate       156.3     41.6
        60s  calibrate      533.2    142.5
        60s  ingest         108.3    198.0   (the five piped stages run concurrently)
        60s  rad            428.4    214.1
        60s  detect         343.2    215.7
        60s  match          320.3    220.9
        60s  solve          129.3    218.5
       600s  simulate       168.4    717.4
       600s  calibrate      559.4   1129.2
       600s  ingest         112.1   1453.4
       600s  rad            456.9   1458.7
       600s  detect         353.8   1459.2
       600s  match          328.2   1460.1
       600s  solve          131.4   1459.3
    ratio of peaks (600s / 60s): simulate 1.08, calibrate 1.05, ingest 1.04, rad 1.07, detect 1.03, match 1.02,
    solve 1.02
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path

RADLOG = [sys.executable, "-m", "radlog"]


@dataclass(frozen=True)
class Measured:
    """One process's figures."""

    length_s: float
    """Simulated log length (s)."""
    process: str
    """Which process (simulate, calibrate, ingest, rad, ...)."""
    peak_rss_mib: float
    """Peak resident memory (MiB): ru_maxrss of the process, or the polled peak of its tree if larger."""
    wall_s: float
    """Wall time from start to exit (s)."""
    returncode: int
    """Exit status."""


class _TreePoller:
    """Poll the summed RSS of each process tree (the process and its descendants) every ``period_s``."""

    def __init__(self, pids: list[int], period_s: float = 0.2) -> None:
        self.peaks = dict.fromkeys(pids, 0)
        self._stop = threading.Event()
        self._period = period_s
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import psutil

        while not self._stop.is_set():
            for pid in self.peaks:
                try:
                    proc = psutil.Process(pid)
                    total = proc.memory_info().rss + sum(
                        c.memory_info().rss for c in proc.children(recursive=True) if c.is_running()
                    )
                except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                    continue
                self.peaks[pid] = max(self.peaks[pid], total)
            self._stop.wait(self._period)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def run_pipeline(
    length_s: float, names: list[str], argvs: list[list[str]], env: dict[str, str], log: Path
) -> list[Measured]:
    """Run ``argvs`` as a pipeline (stdout of each into stdin of the next); one :class:`Measured` per process."""
    procs: list[subprocess.Popen[bytes]] = []
    starts: list[float] = []
    with open(log, "ab") as err:
        prev = None
        for i, argv in enumerate(argvs):
            last = i == len(argvs) - 1
            p = subprocess.Popen(
                argv, stdin=prev, stdout=subprocess.DEVNULL if last else subprocess.PIPE, stderr=err, env=env
            )
            if prev is not None:
                prev.close()
            prev = p.stdout
            procs.append(p)
            starts.append(time.perf_counter())
        poller = _TreePoller([p.pid for p in procs])
        results: dict[int, Measured] = {}
        pending = {p.pid: i for i, p in enumerate(procs)}
        while pending:
            pid, status, usage = os.wait4(-1, 0)
            if pid not in pending:
                continue
            i = pending.pop(pid)
            wall = time.perf_counter() - starts[i]
            procs[i].returncode = os.waitstatus_to_exitcode(status)
            peak = max(usage.ru_maxrss * 1024, poller.peaks.get(pid, 0)) / 2**20
            results[i] = Measured(length_s, names[i], round(peak, 1), round(wall, 1), procs[i].returncode)
        poller.stop()
    return [results[i] for i in range(len(procs))]


def bench_length(seconds: float, work: Path, args: argparse.Namespace) -> list[Measured]:
    """Simulate, calibrate and pipe one log of ``seconds``."""
    env = dict(os.environ, RADLOG_QUIET="1")
    base = work / f"{seconds:g}s"
    base.mkdir(parents=True, exist_ok=True)
    cap = base / "cap"
    log = base / "stderr.log"
    rows: list[Measured] = []
    settings = ["--scenario", args.scenario, "--seed", str(args.seed), "--width", str(args.width)]
    settings += ["--height", str(args.height), "--fps", f"{args.fps:g}"]
    if args.frame_period_ms is not None:
        settings += ["--radar-config", str(_radar_cfg(work, args.frame_period_ms))]
    if not (args.reuse and (cap / "ground_truth.json").is_file()):
        argv = [*RADLOG, "simulate", str(cap), "--seconds", f"{seconds:g}", "--force", *settings]
        rows += run_pipeline(seconds, ["simulate"], [argv], env, log)
        _print(rows[-1])
    if "calibrate" in args.runs:
        argv = [*RADLOG, "calibrate", str(cap), "--json", str(base / "calibrate.json")]
        rows += run_pipeline(seconds, ["calibrate"], [argv], env, log)
        _print(rows[-1])
    if "piped" in args.runs:
        names = ["ingest", "rad", "detect", "match", "solve"]
        argvs = [
            [*RADLOG, "ingest", str(cap), "-o", "-"],
            [*RADLOG, "rad", "-", "-o", "-"],
            [*RADLOG, "detect", "-", "-o", "-"],
            [*RADLOG, "match", "-", "-o", "-"],
            [*RADLOG, "solve", "-", "-o", str(base / "solve.mcap"), "--json", str(base / "solve.json")],
        ]
        piped = run_pipeline(seconds, names, argvs, env, log)
        for row in piped:
            _print(row)
        rows += piped
    return rows


def _radar_cfg(work: Path, frame_period_ms: float) -> Path:
    """The default AWR1843BOOST SDK .cfg with another frame period (fewer frames per second of log)."""
    from radlog.radar.config import awr1843_default_config
    from radlog.radar.sdk_cfg import sdk_cfg_text

    lines = []
    for line in sdk_cfg_text(awr1843_default_config()).splitlines():
        if line.startswith("frameCfg "):
            parts = line.split()
            parts[5] = f"{frame_period_ms:g}"
            line = " ".join(parts)
        lines.append(line)
    path = work / f"radar_{frame_period_ms:g}ms.cfg"
    work.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _print(row: Measured) -> None:
    print(f"{row.length_s:6g}s  {row.process:<10} {row.peak_rss_mib:9.1f} {row.wall_s:8.1f}  rc={row.returncode}")
    sys.stdout.flush()


def main() -> None:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, nargs="+", default=[60.0, 600.0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/bench_long"))
    ap.add_argument("--scenario", default="parking-lot")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--fps", type=float, default=30.0, help="Camera frame rate (Hz).")
    ap.add_argument(
        "--frame-period-ms", type=float, help="Radar frame period (ms; default: the AWR1843BOOST config's 33.3)."
    )
    ap.add_argument("--runs", nargs="+", default=["calibrate", "piped"], choices=["calibrate", "piped"])
    ap.add_argument("--reuse", action="store_true", help="Reuse an existing capture of the same length.")
    ap.add_argument("--json", type=Path, help="Also write the rows as JSON.")
    args = ap.parse_args()
    print(f"{'length':>7}  {'process':<10} {'peak_MiB':>9} {'wall_s':>8}")
    rows: list[Measured] = []
    for seconds in args.seconds:
        rows += bench_length(seconds, args.work, args)
        if args.json is not None:
            args.json.write_text(json.dumps([asdict(r) for r in rows], indent=2) + "\n")
    if len(args.seconds) >= 2:
        short, long = min(args.seconds), max(args.seconds)
        peaks = {(r.length_s, r.process): r.peak_rss_mib for r in rows}
        ratios = [
            f"{name} {peaks[(long, name)] / peaks[(short, name)]:.2f}"
            for (length, name) in peaks
            if length == short and (long, name) in peaks and peaks[(short, name)] > 0
        ]
        print(f"ratio of peaks ({long:g}s / {short:g}s): " + ", ".join(ratios))


if __name__ == "__main__":
    main()
