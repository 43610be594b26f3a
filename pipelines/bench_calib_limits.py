"""Benchmark (scoring only): what limits the parking-lot calibration, from the pairs ``bench_calib.py`` left.

For each seed it reads the chain log ``bench_calib.py`` wrote (``WORK/parking-lot-SEED-60s.calib.mcap``, its
/calib/pairs) and the capture's ground truth, and solves the correspondences again (the solver ``radlog
calibrate`` uses, ``radlog.stages.solve.solve_table``) with parts of their error taken away by the truth. Each
row is the mean rotation (deg) and translation (cm) error over the seeds:

* ``measured``: the correspondences as the chain found them (the bench's own figures);
* ``independent noise``: each residual under the truth, ``r = π(T_gt · p) − uv``, with a random sign of its own
  (4 draws): the noise's magnitudes, its heavy tail and the false matches are kept; every correlation between
  pairs and every skew is gone. The floor that the per-pair noise alone sets;
* ``fast part only`` / ``slow part only``: the residual split, per labelled object, into its running median
  over ``--slow-window`` s (slow: the offsets an object's pairs share while its scattering centre and silhouette
  wander) and the rest (fast), each solved alone;
* ``object offset removed``: each labelled object's median residual taken off its pairs (an oracle of a
  per-object offset, the random-effect model's best case);
* ``object × range offset removed``: the same per object and range bin (0–8–12–16–20–30–100 m): an oracle far
  beyond any estimator, which knows from the truth how each object's offset changes with range;
* ``class × range offset removed (other seeds)``: the median residual per class and range bin of the other
  seeds taken off (what a point model whose offsets follow the range could learn);
* ``true elevation`` / ``true azimuth`` / ``true range``: that spherical coordinate of every correctly
  associated radar point set to its object's true centre's; ``true pixel u`` / ``true pixel v``: that pixel
  coordinate set to the true centre's image.

A pair's object is the labelled object whose ground footprint (grown by 0.5 m) holds its radar point at the
nearest radar label time, as ``radlog.stages.match.GroundTruth`` scores matches; pairs without one (false
matches) keep their measured values everywhere.

Usage: ``python pipelines/bench_calib.py --seeds 0 1 2 3 4 5 6 7`` first, then
``python pipelines/bench_calib_limits.py --seeds 0 1 2 3 4 5 6 7 [--work /tmp/bench_calib] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from bench_calib import BIAS_RANGE_BINS_M, _project  # the sibling script (pipelines/ is on the path when run)

#: Range bins (m) of the per-range oracles: those of ``bench_calib.py``'s residual-bias diagnostic.
RANGE_BINS_M = np.asarray(BIAS_RANGE_BINS_M)

#: Random sign draws of the independent-noise row.
DRAWS = 4

#: Residuals beyond this (px) under the truth are false matches for the offset oracles' medians.
GROSS_PX = 150.0


class SeedData(NamedTuple):
    """One seed's correspondences with their truth."""

    df: Any  # polars.DataFrame of the correspondences (rows without cut_by)
    intr: Any  # CameraIntrinsics
    R_gt: np.ndarray  # [3, 3] true R_camera_radar
    t_gt: np.ndarray  # [3] true t_camera_radar (m)
    points: np.ndarray  # [N, 3] radar points (m, radar frame)
    uv: np.ndarray  # [N, 2] pixels
    object_id: np.ndarray  # [N] labelled object of each pair, -1 none
    centre: np.ndarray  # [N, 3] that object's true centre (radar frame; the point itself where none)
    residual: np.ndarray  # [N, 2] π(T_gt · p) − uv (px)
    range_bin: np.ndarray  # [N] index into RANGE_BINS_M
    cls: np.ndarray  # [N] class names


def _labels(path: Path) -> dict[int, list[dict[str, Any]]]:
    """Radar label records by their ``t_ns``."""
    out: dict[int, list[dict[str, Any]]] = {}
    with path.open() as f:
        for line in f:
            rec = json.loads(line) if line.strip() else {}
            if rec.get("sensor") == "radar":
                out[int(rec["t_ns"])] = rec["objects"]
    return out


def _associate(points: np.ndarray, t_ns: np.ndarray, labels: dict[int, list[dict[str, Any]]]):  # type: ignore[no-untyped-def]
    """``([N] object id or -1, [N, 3] its centre)`` by the ground-footprint test at the nearest label time."""
    keys = np.array(sorted(labels), dtype=np.int64)
    ids = np.full(len(points), -1, dtype=np.int64)
    centres = points.copy()
    for i, (p, t) in enumerate(zip(points, t_ns, strict=True)):
        best: tuple[float, int, np.ndarray] | None = None
        for o in labels[int(keys[np.argmin(np.abs(keys - t))])]:
            box = o["box3d_radar"]
            c, rot = np.asarray(box["center_m"]), np.asarray(box["rotation_matrix"])
            half = np.asarray(box["size_m"]) / 2 + 0.5
            q = np.array([p[0], p[1], c[2]])
            if np.all(np.abs((rot.T @ (q - c))[:2]) <= half[:2]):
                d = float(np.hypot(*(q - c)[:2]))
                if best is None or d < best[0]:
                    best = (d, int(o["object_id"]), c)
        if best is not None:
            ids[i], centres[i] = best[1], best[2]
    return ids, centres


def load_seed(work: Path, seed: int) -> SeedData:
    """The correspondences of ``bench_calib.py``'s chain log for ``seed`` and their truth."""
    from radlog.calib.pairs_table import correspondence_rows, pairs_from_messages
    from radlog.logio.reader import open_log
    from radlog.logio.topics import Topic
    from radlog.vision.intrinsics import load_intrinsics

    cap = work / f"parking-lot-{seed}-60s"
    log = work / f"{cap.name}.calib.mcap"
    if not log.is_file():
        raise FileNotFoundError(f"{log}: run pipelines/bench_calib.py --seeds {seed} first")
    with open_log(str(log)) as r:
        df = pairs_from_messages([m.decode() for m in r.messages(topics={Topic.CALIB_PAIRS})])
    df = df[correspondence_rows(df)]
    gt = json.loads((cap / "ground_truth.json").read_text())
    R_gt, t_gt = np.asarray(gt["rotation_matrix"]), np.asarray(gt["translation_m"])  # noqa: N806
    intr = load_intrinsics(cap / "camera.yaml")
    points = df.select(["radar_x", "radar_y", "radar_z"]).to_numpy()
    uv = df.select(["u", "v"]).to_numpy()
    ids, centres = _associate(points, df["radar_time_ns"].to_numpy(), _labels(cap / "labels.jsonl"))
    residual = _project(points, R_gt, t_gt, intr) - uv
    return SeedData(
        df, intr, R_gt, t_gt, points, uv, ids, centres, residual,
        np.digitize(df["range_m"].to_numpy(), RANGE_BINS_M) - 1, df["class_name"].to_numpy().astype(str),
    )  # fmt: skip


def solve_errors(d: SeedData, points: np.ndarray, uv: np.ndarray) -> tuple[float, float]:
    """(rotation deg, translation cm) of the calibrate solver on ``points``, ``uv`` (the table's other columns)."""
    import polars as pl

    from radlog.geometry.metrics import rotation_error_deg, translation_error_m
    from radlog.stages.calibrate import default_solve_config
    from radlog.stages.solve import solve_table

    columns = {"radar_x": points[:, 0], "radar_y": points[:, 1], "radar_z": points[:, 2], "u": uv[:, 0], "v": uv[:, 1]}
    table = d.df.with_columns(*(pl.Series(k, v) for k, v in columns.items()))
    sol = solve_table(table, d.intr, default_solve_config(), source="limits").solution
    return rotation_error_deg(sol.R_camera_radar, d.R_gt), 100 * translation_error_m(sol.t_camera_radar_m, d.t_gt)


def _clean(d: SeedData) -> np.ndarray:
    """``[N]`` the pairs with a labelled object and no gross residual (for the offset medians)."""
    return (d.object_id >= 0) & (np.linalg.norm(d.residual, axis=1) < GROSS_PX)


def _remove_medians(d: SeedData, groups: np.ndarray, ok: np.ndarray, min_pairs: int = 1) -> np.ndarray:
    """``uv`` with each group's median residual (over ``ok`` pairs) taken off that group's ``ok`` pairs."""
    uv = d.uv.copy()
    for g in np.unique(groups[ok]):
        m = ok & (groups == g)
        if m.sum() >= min_pairs:
            uv[m] += np.median(d.residual[m], axis=0)
    return uv


def _spherical(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = np.linalg.norm(p, axis=1)
    return r, np.arctan2(p[:, 0], p[:, 1]), np.arctan2(p[:, 2], np.hypot(p[:, 0], p[:, 1]))


def _cartesian(r: np.ndarray, az: np.ndarray, el: np.ndarray) -> np.ndarray:
    h = r * np.cos(el)
    return np.column_stack([h * np.sin(az), h * np.cos(az), r * np.sin(el)])


def _running_median(d: SeedData, window_s: float) -> np.ndarray:
    """``[N, 2]`` each labelled pair's residual median over its object's pairs within ±window_s/2 (0 for others)."""
    t = d.df["radar_time_ns"].to_numpy() * 1e-9
    out = np.zeros_like(d.residual)
    for o in np.unique(d.object_id[d.object_id >= 0]):
        rows = np.flatnonzero(d.object_id == o)
        for i in rows:
            out[i] = np.median(d.residual[rows[np.abs(t[rows] - t[i]) <= window_s / 2]], axis=0)
    return out


def experiments(d: SeedData, others: list[SeedData], slow_window_s: float, seed: int) -> dict[str, tuple[float, float]]:
    """Every row's (rotation deg, translation cm) for one seed."""
    proj = d.uv + d.residual  # π(T_gt · p)
    ok = _clean(d)
    labelled = d.object_id >= 0
    out: dict[str, tuple[float, float]] = {"measured": solve_errors(d, d.points, d.uv)}
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=(DRAWS, len(d.uv), 1))
    draws = np.array([solve_errors(d, d.points, proj - s * d.residual) for s in signs])
    out["independent noise"] = (float(draws[:, 0].mean()), float(draws[:, 1].mean()))
    slow = _running_median(d, slow_window_s)
    out["fast part only"] = solve_errors(d, d.points, proj - (d.residual - slow))
    out["slow part only"] = solve_errors(d, d.points, proj - slow)
    out["object offset removed"] = solve_errors(d, d.points, _remove_medians(d, d.object_id, ok))
    cells = d.object_id * len(RANGE_BINS_M) + d.range_bin
    out["object × range offset removed"] = solve_errors(d, d.points, _remove_medians(d, cells, ok, min_pairs=5))
    pooled: dict[tuple[str, int], list[np.ndarray]] = {}
    for o in others:
        m = _clean(o)
        for c, b, r in zip(o.cls[m], o.range_bin[m], o.residual[m], strict=True):
            pooled.setdefault((str(c), int(b)), []).append(r)
    learnt = {k: np.median(v, axis=0) for k, v in pooled.items() if len(v) >= 30}
    shift = np.array([learnt.get((str(c), int(b)), np.zeros(2)) for c, b in zip(d.cls, d.range_bin, strict=True)])
    out["class × range offset removed (other seeds)"] = solve_errors(d, d.points, d.uv + shift)
    r1, a1, e1 = _spherical(d.points)
    r0, a0, e0 = _spherical(d.centre)

    def with_truth(p: np.ndarray) -> np.ndarray:
        return np.where(labelled[:, None], p, d.points)

    out["true elevation"] = solve_errors(d, with_truth(_cartesian(r1, a1, e0)), d.uv)
    out["true azimuth"] = solve_errors(d, with_truth(_cartesian(r1, a0, e1)), d.uv)
    out["true range"] = solve_errors(d, with_truth(_cartesian(r0, a1, e1)), d.uv)
    centre_px = _project(d.centre, d.R_gt, d.t_gt, d.intr)
    for j, name in enumerate(("u", "v")):
        uv = d.uv.copy()
        uv[labelled, j] = centre_px[labelled, j]
        out[f"true pixel {name}"] = solve_errors(d, d.points, uv)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(8)), help="evaluation seeds (0-99)")
    parser.add_argument("--work", default="/tmp/bench_calib", help="bench_calib.py's work folder")
    parser.add_argument("--slow-window", type=float, default=2.0, help="running-median window of the slow part (s)")
    parser.add_argument("--json", default=None, help="write the per-seed results here")
    args = parser.parse_args(argv)
    try:
        data = {s: load_seed(Path(args.work), s) for s in args.seeds}
    except FileNotFoundError as err:
        print(f"bench_calib_limits: {err}", file=sys.stderr)
        return 2
    results: dict[int, dict[str, tuple[float, float]]] = {}
    for s, d in data.items():
        results[s] = experiments(d, [o for k, o in data.items() if k != s], args.slow_window, s)
        print(f"seed {s}: " + "; ".join(f"{k} {r:.3f}° {t:.1f} cm" for k, (r, t) in results[s].items()),
              file=sys.stderr, flush=True)  # fmt: skip
    names: list[str] = list(next(iter(results.values())))

    def fmt(values: list[float]) -> str:
        return " / ".join(f"{x:.2f}" for x in values)

    print(f"| pairs solved with | mean rotation (deg) | mean translation (cm) | rotation per seed {args.seeds} |")
    print("|---|---|---|---|")
    for n in names:
        rot = [results[s][n][0] for s in args.seeds]
        trans = [results[s][n][1] for s in args.seeds]
        print(f"| {n} | {np.mean(rot):.3f} | {np.mean(trans):.1f} | {fmt(rot)} |")
    if args.json:
        Path(args.json).write_text(json.dumps({str(s): r for s, r in results.items()}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
