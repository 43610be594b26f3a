"""Benchmark: the online decalibration test (``radlog solve --online``) on real-chain pairs, against ground truth.

Each case is ``CAPTURE_DIR:PAIRS`` — a simulated capture directory (its ground_truth.json and camera.yaml) and
the pairs the chain found in it: a pairs table (parquet, ``radlog match --table``) or a chain MCAP holding
/calib/pairs (``radlog calibrate CAPTURE_DIR -o chain.mcap``) — or a chain MCAP alone, taken as a stable log
(no decalibration; intrinsics from its /camera/calibration), or a pairs table alone with ``X.camera.yaml``
beside ``X.parquet``.  For each case the detection blocks of
:func:`radlog.calib.online.detect_changes` run with the solver ``radlog calibrate`` uses, and the script reports:

* the stable time the test watched (s; before the jump for a ``decalibration`` capture, all of it otherwise)
  and the false alarms in it (any alarm before the jump, or a second alarm after the first one that follows it);
* for a ``decalibration`` capture: the detection delay (the first alarm at or after the jump, minus the jump
  time, s; the target is ≤ 10 s for a 0.5° jump) and the error of the estimated change time;
* the noise scale ``ĉ`` the test settled on, and the blocks tested / skipped.

``--plant DEG`` instead plants mount jumps of DEG into the stable stretches of the real pairs (trials of
:func:`plant_case`: radar yaw and pitch, every ``--plant-every`` s, each seeing ``--plant-lead`` s before its
jump) and reports how many were found within 10 s and how many trials alarmed before their jump.

Usage::

    python pipelines/bench_online.py /tmp/s2/online/decal3001:/tmp/s2/online/decal3001.chain.mcap \\
        /tmp/s2/online/street2001:/tmp/s2/online/street2001.chain.mcap [--json out.json] [--trace] \\
        [--reference nominal] [--statistic cusum] [--glr-threshold 24] [--debias] [--no-sigmas] \\
        [--plant 1.0 --plant-lead 60 --plant-every 10]

``--reference nominal`` takes the capture's ground-truth mount before the jump as the user's nominal
extrinsic (what a /tf_static or ``--nominal`` file gives ``radlog solve``); ground truth serves nothing else
but scoring.

How the logs of the figures in ``radlog/calib/online.py`` were made (nice -n 10; hours of CPU on 2 cores)::

    radlog simulate --scenario decalibration --seconds 60 --seed 3004 --decal-time 35 \\
        --decal-rotation 0.2,-0.3,0.35 --decal-translation 0,0,0 -q decal3004          # 2 min
    radlog calibrate decal3004 --json decal3004.extrinsic.json -o decal3004.chain.mcap  # 5 min
    # seeds 3005-3008 the same way, each a 0.5 deg jump (roll,pitch,yaw) in another direction:
    #   3005 0,0.35,-0.35   3006 -0.3,0,0.4   3007 0.25,0.25,0.35   3008 0,-0.5,0
    python pipelines/bench_online.py decal3004:decal3004.chain.mcap ... decal3008:decal3008.chain.mcap
    # jumps planted 35 s into the stable parking-lot minutes of bench_calib.py (its --work folder): a trial needs
    # the running reference's 20 s and some in-control blocks before its jump, as the decalibration captures have
    python pipelines/bench_online.py parking-lot-0-60s:parking-lot-0-60s.calib.mcap ... \
        parking-lot-7-60s:parking-lot-7-60s.calib.mcap --plant 2 --plant-lead 35
    # 10 stable street minutes, cheap: camera and radar at 10 Hz (frameCfg periodicity 100 ms in a copy of
    # the default radar.cfg), the built-in camera detector's 1280x720
    radlog simulate --scenario street --seconds 600 --seed 2101 --fps 10 --radar-config radar10hz.cfg street2101
    radlog calibrate street2101 --json street2101.extrinsic.json -o street2101.chain.mcap  # 8 min
    python pipelines/bench_online.py street2101:street2101.chain.mcap --write-pairs pairs  # then use the parquet
    python pipelines/bench_online.py street2101:pairs/street2101.pairs.parquet [--reference nominal]
    python pipelines/bench_online.py street2101:pairs/street2101.pairs.parquet --plant 1 --plant-lead 60

``--write-pairs DIR`` also writes each case's pairs table (``DIR/<capture>.pairs.parquet``), for
``radlog solve --pairs … --intrinsics CAPTURE_DIR/camera.yaml --online``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any


def load_pairs(path: Path) -> tuple[Any, Any]:
    """A validated pairs table from a parquet file or from the /calib/pairs of an MCAP log, and the log's
    /camera/calibration (None for a parquet file)."""
    from radlog.calib.pairs_table import pairs_from_messages, read_pairs
    from radlog.logio.reader import open_log
    from radlog.logio.topics import Topic
    from radlog.vision.intrinsics import from_foxglove_calibration

    if path.suffix == ".parquet":  # intrinsics beside it, if any: X.parquet -> X.camera.yaml
        from radlog.vision.intrinsics import load_intrinsics

        beside = path.with_suffix(".camera.yaml")
        return read_pairs(path), (load_intrinsics(beside) if beside.exists() else None)
    intr = None
    msgs = []
    with open_log(str(path)) as reader:
        for m in reader.messages(topics={Topic.CALIB_PAIRS, Topic.CAMERA_CALIBRATION}):
            if m.topic == Topic.CALIB_PAIRS:
                msgs.append(m.decode())
            elif intr is None:
                intr = from_foxglove_calibration(m.decode(), source=f"{path}: {m.topic}")
    return pairs_from_messages(msgs, source=f"{path}: {Topic.CALIB_PAIRS}"), intr


def bench_case(capture: Path | None, pairs_path: Path, args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np

    from radlog.calib.online import PoseEstimate, detect_changes
    from radlog.calib.pairs_table import correspondence_rows, pairs_arrays, write_pairs
    from radlog.stages.calibrate import default_solve_config
    from radlog.vision.intrinsics import load_intrinsics

    gt: dict[str, Any] = {}
    if capture is not None:
        gt = json.loads((capture / "ground_truth.json").read_text())
    df, log_intr = load_pairs(pairs_path)
    intr = load_intrinsics(capture / "camera.yaml") if capture is not None else log_intr
    if intr is None:
        raise SystemExit(f"{pairs_path}: no intrinsics (give CAPTURE_DIR:PAIRS, or a log with /camera/calibration)")
    name = capture.name if capture is not None else pairs_path.stem
    if args.write_pairs:
        out_dir = Path(args.write_pairs)
        out_dir.mkdir(parents=True, exist_ok=True)
        write_pairs(out_dir / f"{name}.pairs.parquet", df)
    a = pairs_arrays(df)
    keep = np.zeros(df.height, dtype=bool)
    keep[correspondence_rows(df)] = True  # the solver's pairs: matches no border, nearer box or range limit cuts
    keep &= a.score >= args.min_score
    t_ns, pts, uv = a.timestamp_ns[keep], a.points_radar[keep], a.uv_px[keep]
    track_ids = None
    if "camera_object_id" in df.columns and not args.no_tracks:
        track_ids = df["camera_object_id"].fill_null(-1).to_numpy().astype(np.int64)[keep]
    cfg = online_config(args)
    nominal = None
    if cfg.reference == "nominal":  # the true mount before any jump stands in for a /tf_static
        if not gt:
            raise SystemExit(f"{pairs_path}: --reference nominal needs the capture's ground_truth.json")
        nominal = PoseEstimate(
            int(t_ns.min()), np.asarray(gt["rotation_matrix"]), np.asarray(gt["translation_m"]), np.zeros((6, 6))
        )
    solver = default_solve_config().solver
    sigmas = None if (args.no_sigmas or a.sigmas is None) else a.sigmas[keep]
    biases = None
    if track_ids is not None and cfg.object_biases:  # the objects' shared offsets, as radlog solve builds them
        from radlog.stages.solve import SolveStageConfig, pair_object_biases

        biases = pair_object_biases(df, np.flatnonzero(keep), track_ids, a.sigmas, SolveStageConfig())
    if args.plant is not None:
        decal = gt.get("decalibration")
        t_a, t_b = int(t_ns.min()), int(t_ns.max()) + 1
        segments = [(t_a, int(decal["t_ns"])), (int(decal["t_ns"]) + round(2.5e9), t_b)] if decal else [(t_a, t_b)]
        if nominal is not None and decal:  # after the jump the nominal is wrong: plant before it only
            segments = segments[:1]
        return plant_case(name, t_ns, pts, uv, sigmas, track_ids, biases, segments, intr, solver, cfg, nominal, args)
    start = time.monotonic()
    blocks = detect_changes(
        t_ns, pts, uv, intr, solver, cfg, nominal=nominal, track_ids=track_ids, sigmas=sigmas, object_biases=biases
    )
    wall_s = time.monotonic() - start
    return score_case(name, gt, cfg, t_ns, blocks, wall_s, args.trace)


def online_config(args: argparse.Namespace) -> Any:
    """The OnlineConfig of the command line (defaults where an option is not given)."""
    from radlog.calib.online import OnlineConfig

    cfg = OnlineConfig()
    overrides = {
        "detect_block_s": args.block,
        "test": args.test,
        "cusum_drift": args.drift,
        "cusum_threshold": args.threshold,
        "cusum_cap": args.cap,
        "reference_blocks": args.reference_blocks,
        "min_block_pairs": args.min_block_pairs,
        "reference": args.reference,
        "statistic": args.statistic,
        "glr_blocks": args.glr_blocks,
        "glr_threshold": args.glr_threshold,
        "glr_cap": args.glr_cap,
        "glr_in_control": args.glr_in_control,
        "glr_clip": args.glr_clip,
        "track_debias": False if args.no_debias else (True if args.debias else None),
        "object_biases": False if args.no_object_biases else None,
        "scale_floor": args.scale_floor,
        "base_collinearity_ratio": args.base_collinearity,
    }
    cfg = replace(cfg, **{k: v for k, v in overrides.items() if v is not None})
    if args.no_cap:
        cfg = replace(cfg, cusum_cap=None)
    if args.no_self_normalise:
        cfg = replace(cfg, self_normalise=False)
    return cfg


def _detectable_summary(blocks: list[Any]) -> dict[str, Any] | None:
    """The detectable rotation (the larger of camera x and y, and per camera axis) over the stable tested blocks:
    median, share of blocks where it is infinite (the test is blind there), and the share at or below 0.5°."""
    from radlog.calib.online import summarise_detectable

    seen = summarise_detectable([b.status for b in blocks])
    if seen.known == 0:
        return None
    return {
        "median_deg": seen.median_deg,
        "blind_share": seen.blind / seen.known,
        "below_half_degree_share": seen.below_half_degree / seen.known,
        "median_axes_deg": list(seen.median_axes_deg) if seen.median_axes_deg is not None else None,
    }


def score_case(
    name: str, gt: dict[str, Any], cfg: Any, t_ns: Any, blocks: list[Any], wall_s: float, trace: bool
) -> dict[str, Any]:
    """False alarms, detection delay and change-time error of one run of the test (module docstring)."""
    import numpy as np

    decal = gt.get("decalibration")
    jump_ns = int(decal["t_ns"]) if decal else None
    tested = [b for b in blocks if b.status is not None and np.isfinite(b.status.d2)]
    alarms = [b for b in blocks if b.status is not None and b.status.alarm]
    t_first, t_last = int(t_ns.min()), int(t_ns.max())
    stable_end = jump_ns if jump_ns is not None else t_last
    before = [b for b in alarms if b.end_ns <= (jump_ns if jump_ns is not None else t_last + 1)]
    after = [b for b in alarms if jump_ns is not None and b.end_ns > jump_ns]
    false_alarms = len(before) + max(0, len(after) - 1)
    tested_stable = [b for b in tested if b.end_ns <= stable_end]
    res: dict[str, Any] = {
        "case": name,
        "scenario": gt.get("scenario"),
        "seconds": (t_last - t_first) * 1e-9,
        "pairs": int(t_ns.size),
        "blocks": len(blocks),
        "blocks_tested": len(tested),
        "stable_s_tested": len(tested_stable) * cfg.block_s,
        "false_alarms": false_alarms,
        "false_alarm_times_s": [round((b.end_ns - t_first) * 1e-9, 2) for b in before + after[1:]],
        "scale": float(tested[-1].status.scale) if tested and tested[-1].status else None,
        "detectable_rotation_deg": _detectable_summary(tested_stable),
        "wall_s": round(wall_s, 2),
    }
    if decal:
        res["jump_s"] = (jump_ns - t_first) * 1e-9
        res["jump_deg"] = decal.get("rotation_delta_deg_roll_pitch_yaw")
        if after:
            st = after[0].status
            res["delay_s"] = round((after[0].end_ns - jump_ns) * 1e-9, 2)
            if st is not None and st.change_time_ns is not None:
                res["change_time_error_s"] = round((st.change_time_ns - jump_ns) * 1e-9, 2)
        else:
            res["delay_s"] = None
        res["detected_within_10s"] = res["delay_s"] is not None and res["delay_s"] <= 10.0
    if trace:
        for b in blocks:
            s = b.status
            rel = (b.end_ns - t_first) * 1e-9
            if s is None:
                print(f"  {rel:7.2f}s n={b.num_pairs:4d} skipped", file=sys.stderr)
            else:
                print(
                    f"  {rel:7.2f}s n={b.num_pairs:4d} d2={s.d2:8.2f} S={s.statistic:7.2f} "
                    f"rot={s.deviation_rotation_deg:6.3f}deg c={s.scale:6.2f} "
                    f"min-jump={s.detectable_rotation_deg:6.3f}deg{' ALARM' if s.alarm else ''}",
                    file=sys.stderr,
                )
    return res


def plant_case(
    name: str,
    t_ns: Any,
    pts: Any,
    uv: Any,
    sigmas: Any,
    track_ids: Any,
    biases: Any,
    segments: list[tuple[int, int]],
    intr: Any,
    solver: Any,
    cfg: Any,
    nominal: Any,
    args: argparse.Namespace,
) -> dict[str, Any]:
    """Planted jumps on the stable part of real-chain pairs (``--plant DEG``).

    A mount rotation ``δ`` (radar frame) moves every radar point the camera sees to ``exp(δ) p`` in the old
    mount's radar frame, so rotating the radar points after a time ``T`` by ``exp(δ)`` is that jump, with the
    chain's own noise and mismatches — no ground truth needed.  ``segments``: the stable stretches ``[(start_ns,
    end_ns)]`` (a decalibration capture: before and after its jump).  Trials: ``T`` every ``--plant-every`` s from
    ``--plant-lead`` s after a segment's start to 15 s before its end; each trial sees the pairs from ``T − lead``
    to ``T + 15 s``; axes radar yaw (about z) and pitch (about x), signs alternating.
    """
    import numpy as np

    from radlog.calib.online import detect_changes
    from radlog.geometry.se3 import rotvec_to_matrix

    rad = np.radians(args.plant)
    axes = {"yaw": np.array([0.0, 0.0, 1.0]), "pitch": np.array([1.0, 0.0, 0.0])}
    lead, horizon = round(args.plant_lead * 1e9), round(15e9)
    t0 = int(t_ns.min())
    trials: list[dict[str, Any]] = []
    k = 0
    jumps = [tj for a, b in segments for tj in range(a + lead, b - horizon + 1, round(args.plant_every * 1e9))]
    for t_jump in jumps:
        seg_start = max(a for a, _b in segments if a <= t_jump)
        for axis_name, axis in axes.items():
            sign = 1.0 if k % 2 == 0 else -1.0
            k += 1
            sel = np.flatnonzero((t_ns >= max(t_jump - lead, seg_start)) & (t_ns < t_jump + horizon))
            p = pts[sel].copy()
            after = t_ns[sel] >= t_jump
            z_nan = np.isnan(p[:, 2])
            rot = rotvec_to_matrix(sign * rad * axis)
            q = np.where(z_nan[:, None], np.column_stack([p[:, :2], np.zeros(len(p))]), p)
            q[after] = q[after] @ rot.T
            q[z_nan, 2] = np.nan  # no elevation stays unmeasured (a yaw keeps z = 0; pitch needs elevation)
            blocks = detect_changes(
                t_ns[sel],
                q,
                uv[sel],
                intr,
                solver,
                cfg,
                nominal=nominal,
                track_ids=None if track_ids is None else track_ids[sel],
                sigmas=None if sigmas is None else sigmas[sel],
                object_biases=None if biases is None else biases.select(sel),
            )
            alarms = [b for b in blocks if b.status is not None and b.status.alarm]
            early = [b for b in alarms if b.end_ns <= t_jump]
            late = [b for b in alarms if b.end_ns > t_jump]
            delay = round((late[0].end_ns - t_jump) * 1e-9, 2) if late else None
            trials.append(
                {
                    "t_s": round((t_jump - t0) * 1e-9, 1),
                    "axis": axis_name,
                    "sign": sign,
                    "early": len(early),
                    "delay_s": delay,
                }
            )
    n = len(trials)
    det10 = [tr for tr in trials if tr["delay_s"] is not None and tr["delay_s"] <= 10.0]
    res: dict[str, Any] = {
        "case": name,
        "planted_deg": args.plant,
        "trials": n,
        "detected_within_10s": len(det10),
        "detected_within_15s": sum(1 for tr in trials if tr["delay_s"] is not None),
        "trials_with_alarm_before_jump": sum(1 for tr in trials if tr["early"]),
        "by_axis": {
            ax: f"{sum(1 for tr in det10 if tr['axis'] == ax)}/{sum(1 for tr in trials if tr['axis'] == ax)}"
            for ax in axes
        },
        "median_delay_s": float(np.median([tr["delay_s"] for tr in det10])) if det10 else None,
    }
    if args.trace:
        for tr in trials:
            print(f"  {tr}", file=sys.stderr)
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cases", nargs="+", help="CAPTURE_DIR:PAIRS (parquet or chain MCAP)")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--trace", action="store_true", help="print every block on stderr")
    ap.add_argument("--write-pairs", metavar="DIR", help="also write each case's pairs table here")
    ap.add_argument("--min-score", type=float, default=0.0, help="leave out pairs with a lower match score")
    ap.add_argument("--block", type=float, help="detection block (s)")
    ap.add_argument("--test", choices=("rotation", "pose"))
    ap.add_argument("--reference", choices=("running", "nominal"))
    ap.add_argument("--drift", type=float)
    ap.add_argument("--threshold", type=float)
    ap.add_argument("--cap", type=float)
    ap.add_argument("--no-cap", action="store_true")
    ap.add_argument("--no-self-normalise", action="store_true")
    ap.add_argument("--no-tracks", action="store_true", help="ignore camera_object_id (no track debiasing)")
    ap.add_argument("--reference-blocks", type=int)
    ap.add_argument("--statistic", choices=("glr", "cusum"))
    ap.add_argument("--glr-blocks", type=int)
    ap.add_argument("--glr-threshold", type=float)
    ap.add_argument("--glr-cap", type=float)
    ap.add_argument("--glr-in-control", type=float)
    ap.add_argument("--glr-clip", choices=("block", "window"), help="where the GLR clips a block (OnlineConfig)")
    ap.add_argument("--base-collinearity", type=float, help="collinearity limit of the running base solve")
    ap.add_argument("--debias", action="store_true", help="track debiasing (camera_object_id) on")
    ap.add_argument("--scale-floor", type=float, help="least noise scale c (OnlineConfig.scale_floor)")
    ap.add_argument(
        "--no-object-biases", action="store_true", help="blocks' covariance without their objects' shared offsets"
    )
    ap.add_argument("--no-debias", action="store_true", help="no track debiasing (track ids ignored by the test)")
    ap.add_argument("--no-sigmas", action="store_true", help="ignore the pairs' sigma_* columns (noise model only)")
    ap.add_argument("--min-block-pairs", type=int)
    ap.add_argument("--plant", type=float, metavar="DEG", help="plant jumps of DEG into the stable part (trials)")
    ap.add_argument("--plant-every", type=float, default=10.0, help="spacing of the planted jump times (s)")
    ap.add_argument("--plant-lead", type=float, default=30.0, help="stable time each trial sees before its jump")
    args = ap.parse_args(argv)
    results = []
    for case in args.cases:
        cap, sep, pairs = case.partition(":")
        res = bench_case(Path(cap), Path(pairs), args) if sep else bench_case(None, Path(cap), args)
        results.append(res)
        print(json.dumps(res))
    if args.plant is not None:
        n = sum(r["trials"] for r in results)
        det = sum(r["detected_within_10s"] for r in results)
        early = sum(r["trials_with_alarm_before_jump"] for r in results)
        print(
            f"planted {args.plant} deg: {det}/{n} detected within 10 s; {early} trial(s) alarmed before the jump",
            file=sys.stderr,
        )
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2))
        return 0
    fa = sum(r["false_alarms"] for r in results)
    stable_min = sum(r["stable_s_tested"] for r in results) / 60.0
    decal = [r for r in results if "delay_s" in r]
    print(f"total: {fa} false alarm(s) in {stable_min:.1f} min of stable time tested", file=sys.stderr)
    if decal:
        ok = sum(1 for r in decal if r["detected_within_10s"])
        delays = [r["delay_s"] for r in decal]
        print(f"decalibration: {ok}/{len(decal)} detected within 10 s; delays (s): {delays}", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
