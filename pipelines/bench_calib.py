"""Benchmark: radlog calibrate on held-out simulated captures, against ground truth and against OpenCV.

For each evaluation seed (default 0; evaluation seeds are 0–99, the discriminator trains on 1000+):

1. simulate the scenario (``radlog simulate``; reused when the capture directory exists);
2. the camera detections: the built-in detector (``--camera-detector builtin``, the default, as ``radlog
   calibrate`` runs), or the simulator's labels (``labels``: tight silhouette boxes of objects at least 30 %
   visible, imported with ``--camera-detector import:`` — a perfect camera detector, to isolate the radar side;
   calibrate itself never reads the labels);
3. run ``radlog calibrate`` in process (timed), with the labels given for scoring the matches only;
4. report: rotation and translation errors against ground_truth.json; matching precision and recall (of every
   match, and of the correspondences: the matches no image border, nearer box or range limit cuts); the
   paper-style table (MARE / RMSRE over all points and inliers, counts); the correspondences' noise floor
   (RMS reprojection error of the correctly matched pairs under the true extrinsic) and the inlier RMSRE
   against it; OpenCV's solvePnPRansac + solvePnPRefineLM on the same correspondences (errors and the ratio);
   the radar–camera time offset estimated from the same pairs (``radlog solve --estimate-time-offset``) against
   the simulator's clock offset, and the extrinsic errors of that solve; the wall time of calibrate; and how
   honest the reported 1σ is: each axis's error over its 1σ, for the reported 1σ (with the offsets each object's
   pairs share) and for the independent-pair 1σ alone, summarised over the seeds (RMS, share within 1σ / 2σ);
   and two scoring-only diagnostics of which side of the correspondences limits the accuracy: the solve of the
   correctly matched pairs with their radar points, or their pixels, replaced by the truth (``oracle_correct_pairs``),
   and the median residual under the true extrinsic per class and range bin (``residual_bias_under_truth``), with
   the seeds' pooled medians printed at the end; and the floor that the pairs' noise alone sets
   (``independent_noise``): the solve with each correspondence's residual under the truth given a random sign of
   its own, which keeps the noise's magnitudes and drops every correlation between pairs, over the minute and,
   as the online test sees it, over 10 s windows (a rotation-only fit about the truth), summarised at the end.

Usage: ``python pipelines/bench_calib.py --seeds 0 --seconds 60 --work /tmp/bench_calib [--json out.json]``
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np


def _opencv(points: np.ndarray, uv: np.ndarray, intr, threshold_px: float):  # type: ignore[no-untyped-def]
    import cv2

    from radlog.geometry.se3 import rotvec_to_matrix

    obj = np.ascontiguousarray(points, dtype=np.float64)
    img = np.ascontiguousarray(uv, dtype=np.float64)
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(
        obj, img, intr.K, intr.D, iterationsCount=2000, reprojectionError=threshold_px, confidence=0.999
    )
    if not ok or inliers is None or len(inliers) < 4:
        return None
    idx = inliers.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(obj[idx], img[idx], intr.K, intr.D, rvec, tvec)
    return rotvec_to_matrix(rvec.ravel()), tvec.ravel()


def _project(points: np.ndarray, R: np.ndarray, t: np.ndarray, intr) -> np.ndarray:  # type: ignore[no-untyped-def]  # noqa: N803
    from radlog.vision.camera import project_points

    return project_points(points @ R.T + t, intr).uv_px


def _object_centres(run, truth, n: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """``[n, 3]`` per pair row (in emission order): the 3D centre (radar frame) of the labelled object when the
    labels call the match correct (radar detection and box of the same object), else NaN."""
    out = np.full((n, 3), np.nan)
    k = 0
    for e in run.match.emitted:
        rid, cid = truth.radar_ids(e.frame), truth.camera_ids(e.image)
        objs = {int(o["object_id"]): o for o in truth.radar.get(e.frame.frame_index, [])}
        for r, c in zip(e.rows, e.cols, strict=True):
            if k < n and rid[r] >= 0 and rid[r] == cid[c] and int(rid[r]) in objs:
                out[k] = objs[int(rid[r])]["box3d_radar"]["center_m"]
            k += 1
    return out


def _oracle(pts, uv, centres, R_gt, t_gt, intr, solver_cfg, sigmas=None) -> dict:  # type: ignore[no-untyped-def]  # noqa: N803
    """Scoring-only diagnostic on the correctly matched pairs: the solve with the measured pairs, with the radar
    points replaced by the objects' true centres, and with the pixels replaced by the centres' true images.
    It tells which side of the correspondences limits the accuracy."""
    from radlog.geometry.metrics import rotation_error_deg, translation_error_m
    from radlog.geometry.pnp import PairSigmas, solve_extrinsic

    ok = np.all(np.isfinite(centres), axis=1)
    sig = None if sigmas is None else PairSigmas(*(sigmas[ok, i] for i in range(5)))
    if ok.sum() < 20:
        return {}
    uv_true = _project(centres[ok], R_gt, t_gt, intr)
    out = {"pairs": int(ok.sum())}
    for name, p3, p2 in (
        ("measured", pts[ok], uv[ok]),
        ("true_radar_points", centres[ok], uv[ok]),
        ("true_pixels", pts[ok], uv_true),
    ):
        try:
            sol = solve_extrinsic(p3, p2, intr, solver_cfg, sigmas=sig)
        except Exception as err:
            out[name] = {"error": str(err)}
            continue
        out[name] = {
            "rotation_error_deg": rotation_error_deg(sol.R_camera_radar, R_gt),
            "translation_error_cm": 100 * translation_error_m(sol.t_camera_radar_m, t_gt),
        }
    return out


#: Random sign draws of the independent-noise diagnostic (:func:`_independent_noise`).
INDEPENDENT_NOISE_DRAWS = 4

#: Window length (s) of its short-window part: the online test's target is a jump found within 10 s.
INDEPENDENT_NOISE_WINDOW_S = 10.0


def _independent_noise(df, R_gt, t_gt, intr, solve_cfg, draws: int, window_s: float) -> dict[str, Any]:  # type: ignore[no-untyped-def]  # noqa: N803
    """Scoring-only diagnostic: the floor that the pairs' noise alone sets on the solve, against what the pairs
    give as they are.

    Each correspondence's residual under the true extrinsic, ``r = π(T_gt · p) − uv``, gets a random sign of its
    own (``uv' = π(T_gt · p) − s · r``, ``s = ±1``). The noise keeps every magnitude and its heavy tail (false
    matches included), but loses every correlation between pairs (the offsets that one object's pairs share
    for seconds, as its scattering centre and silhouette wander) and every skew. The solve of ``uv'`` is what
    the per-pair noise alone allows this solver (``draws`` draws); the solve of the measured ``uv`` is what the
    pairs allow.

    The same over the log's disjoint windows of ``window_s`` (a last window under 90 % of that left out), as
    the online test sees them: a rotation-only fit (:func:`radlog.calib.online.fit_rotation`, the online
    test's block fit) about the true pose, whose ``δω`` (camera x, y, z) is then the window's rotation error,
    for the measured pixels and for the first draw.
    """
    import polars as pl

    from radlog.calib.online import fit_rotation
    from radlog.calib.pairs_table import pairs_arrays
    from radlog.errors import RadlogError
    from radlog.geometry.metrics import rotation_error_deg, translation_error_m
    from radlog.stages.solve import solve_table

    pts = np.column_stack([df["radar_x"].to_numpy(), df["radar_y"].to_numpy(), df["radar_z"].to_numpy()])
    uv = np.column_stack([df["u"].to_numpy(), df["v"].to_numpy()])
    sigmas = pairs_arrays(df).sigmas
    proj = _project(pts, R_gt, t_gt, intr)
    rng = np.random.default_rng(0)
    signs = rng.choice([-1.0, 1.0], size=(draws, len(df), 1))

    def errors(pixels: np.ndarray) -> tuple[float, float] | None:
        table = df.with_columns(pl.Series("u", pixels[:, 0]), pl.Series("v", pixels[:, 1]))
        try:
            sol = solve_table(table, intr, solve_cfg, source="independent-noise diagnostic").solution
        except RadlogError:
            return None
        return rotation_error_deg(sol.R_camera_radar, R_gt), 100 * translation_error_m(sol.t_camera_radar_m, t_gt)

    def window_error(rows: np.ndarray, pixels: np.ndarray) -> list[float] | None:
        try:
            fit = fit_rotation(
                pts[rows], pixels[rows], intr, R_gt, t_gt, solve_cfg.solver,
                sigmas=None if sigmas is None else sigmas[rows],
            )  # fmt: skip
        except RadlogError:
            return None
        return [float(v) for v in np.degrees(fit.delta_rotvec_rad)]

    indep = [e for e in (errors(proj - s * (proj - uv)) for s in signs) if e is not None]
    t_s = (df["radar_time_ns"].to_numpy() - int(df["radar_time_ns"].min())) * 1e-9
    measured_w: list[list[float]] = []
    indep_w: list[list[float]] = []
    for k in range(int(np.ceil(t_s.max() / window_s))):
        rows = np.flatnonzero((t_s >= k * window_s) & (t_s < (k + 1) * window_s))
        if rows.size == 0 or t_s[rows].max() - k * window_s < 0.9 * window_s:
            continue  # the log's end: a window much shorter than the others
        measured, drawn = window_error(rows, uv), window_error(rows, proj - signs[0] * (proj - uv))
        if measured is not None and drawn is not None:
            measured_w.append(measured)
            indep_w.append(drawn)
    return {
        "draws": draws,
        "independent_rotation_deg": [e[0] for e in indep],
        "independent_translation_cm": [e[1] for e in indep],
        "window_s": window_s,
        "window_rotation_deg_measured": measured_w,
        "window_rotation_deg_independent": indep_w,
    }


#: Horizontal-range bins (m) of the residual-bias diagnostic (:func:`_residual_bias`).
BIAS_RANGE_BINS_M: tuple[float, ...] = (0.0, 8.0, 12.0, 16.0, 20.0, 30.0, 100.0)


def _residual_bias(residual_px: np.ndarray, range_m: np.ndarray, classes: list[str]) -> list[dict[str, Any]]:
    """Scoring-only diagnostic: per class and range bin, the median residual ``[u, v]`` (px, projection under the
    true extrinsic minus the pair's pixel) of the correctly matched correspondences, and their count.

    Residuals under the truth that do not centre on zero are a bias the point model leaves, shared by every
    object of that class at that range (no number of pairs averages it away), e.g. a radar point that lies
    lower on a near car's body than on a far one's."""
    out: list[dict[str, Any]] = []
    cls = np.asarray(classes, dtype=object)
    edges = BIAS_RANGE_BINS_M
    for name in sorted(set(classes)):
        for lo, hi in itertools.pairwise(edges):
            m = (cls == name) & (range_m >= lo) & (range_m < hi)
            if int(m.sum()) < 20:
                continue
            du, dv = np.median(residual_px[m], axis=0)
            out.append({"class": name, "range_m": [lo, hi], "pairs": int(m.sum()), "median_du_px": float(du),
                        "median_dv_px": float(dv)})  # fmt: skip
    return out


def _coverage(ext: dict[str, Any], R: Any, t: Any, R_gt: Any, t_gt: Any) -> dict[str, Any]:  # noqa: N803
    """Per-axis error / reported 1σ (rotation about the camera axes, translation along them), for the reported
    1σ and, where the solve kept it, the independent-pair 1σ alone (``noise_only``)."""
    from radlog.geometry.uncertainty import rotation_error_axes_rad

    err_rot_deg = np.degrees(rotation_error_axes_rad(R, R_gt))
    err_t_cm = 100.0 * (np.asarray(t) - np.asarray(t_gt))
    out: dict[str, Any] = {"error_rotation_deg": err_rot_deg.tolist(), "error_translation_cm": err_t_cm.tolist()}
    u = ext.get("uncertainty") or {}
    for name, src in (("reported", u), ("noise_only", u.get("noise_only"))):
        if not src:
            continue
        z = np.concatenate(
            [err_rot_deg / np.asarray(src["rotation_sigma_deg"]), err_t_cm / np.asarray(src["translation_sigma_cm"])]
        )
        out[f"z_{name}"] = z.tolist()
    return out


def bench_seed(seed: int, args: argparse.Namespace) -> dict:
    from radlog.calib.pairs_table import correspondence_rows, pairs_arrays, pairs_from_messages
    from radlog.geometry.metrics import rotation_error_deg, translation_error_m
    from radlog.geometry.pnp import SolverConfig
    from radlog.logio.reader import open_log
    from radlog.logio.topics import Topic
    from radlog.models.discriminator import load_discriminator
    from radlog.models.discriminator_train import import_csv_from_labels
    from radlog.sim.scenarios import ScenarioConfig
    from radlog.stages.calibrate import CalibrateConfig, detect_config_for, run_calibrate
    from radlog.stages.ingest import IngestConfig, resolve_frame_stride
    from radlog.stages.match import GroundTruth, MatchStageConfig
    from radlog.stages.simulate import SimulateConfig, run_simulate
    from radlog.stages.solve import SolveStageConfig, solve_table
    from radlog.vision.intrinsics import load_intrinsics

    work = Path(args.work)
    cap = work / f"{args.scenario}-{seed}-{args.seconds:g}s"
    if not (cap / "ground_truth.json").is_file():
        t = time.perf_counter()
        scenario = ScenarioConfig(scenario=args.scenario, seed=seed, duration_s=args.seconds)
        run_simulate(SimulateConfig(scenario=scenario), cap, force=True, quiet=True)
        print(f"seed {seed}: simulated {args.seconds:g} s in {time.perf_counter() - t:.0f} s", file=sys.stderr)
    camera = "builtin"
    if args.camera_detector == "labels":
        dets = cap.parent / f"{cap.name}.dets.csv"
        import_csv_from_labels(cap / "labels.jsonl", dets)
        camera = f"import:{dets}"
    name = cap.name if args.frame_stride == 1 else f"{cap.name}.stride{args.frame_stride or 'auto'}"
    out_json, out_log = cap.parent / f"{name}.extrinsic.json", cap.parent / f"{name}.calib.mcap"
    ingest = resolve_frame_stride(IngestConfig(capture_dir=str(cap), frame_stride=args.frame_stride))
    cfg = CalibrateConfig(
        ingest=ingest,
        detect=detect_config_for(camera, load_discriminator(None)),
        match=MatchStageConfig(point_model=args.point_model),
        solve=SolveStageConfig(solver=SolverConfig(sampling=args.sampling), pair_sigmas=not args.no_pair_sigmas),
        threads=args.threads,
    )
    t0 = time.perf_counter()
    run = run_calibrate(cfg, json_path=str(out_json), output=str(out_log), labels=str(cap / "labels.jsonl"), quiet=True)
    wall = time.perf_counter() - t0
    gt = json.loads((cap / "ground_truth.json").read_text())
    R_gt, t_gt = np.asarray(gt["rotation_matrix"]), np.asarray(gt["translation_m"])  # noqa: N806
    ext = json.loads(out_json.read_text())
    R, t = np.asarray(ext["rotation_matrix"]), np.asarray(ext["translation_m"])  # noqa: N806
    intr = load_intrinsics(cap / "camera.yaml")
    with open_log(str(out_log)) as r:
        df_all = pairs_from_messages([m.decode() for m in r.messages(topics={Topic.CALIB_PAIRS})])
    use = correspondence_rows(df_all)  # the matches that are correspondences: what the solver uses
    df = df_all[use]
    pts = np.column_stack([df["radar_x"].to_numpy(), df["radar_y"].to_numpy(), df["radar_z"].to_numpy()])
    uv = np.column_stack([df["u"].to_numpy(), df["v"].to_numpy()])
    res_gt = _project(pts, R_gt, t_gt, intr) - uv
    err_gt = np.linalg.norm(res_gt, axis=1)
    # noise floor: RMS error under the true extrinsic of the pairs the labels call correct
    centres = _object_centres(run, GroundTruth(cap / "labels.jsonl"), len(df_all))[use]
    correct = np.all(np.isfinite(centres), axis=1)  # the pairs the labels call correct
    bias = _residual_bias(
        res_gt[correct], df["range_m"].to_numpy()[correct], [str(c) for c in df["class_name"].to_numpy()[correct]]
    )
    floor = float(np.sqrt(np.mean(err_gt[correct] ** 2))) if correct.any() else float("nan")
    cv = {}
    for thr in args.opencv_thresholds:
        sol = _opencv(pts, uv, intr, thr)
        cv[f"{thr:g}px"] = None
        if sol is not None:
            cv[f"{thr:g}px"] = {
                "rotation_error_deg": rotation_error_deg(sol[0], R_gt),
                "translation_error_cm": 100 * translation_error_m(sol[1], t_gt),
            }
    oracle = _oracle(
        pts,
        uv,
        centres,
        R_gt,
        t_gt,
        intr,
        SolverConfig(sampling="all"),
        None if args.no_pair_sigmas else pairs_arrays(df).sigmas,
    )
    independent = _independent_noise(
        df, R_gt, t_gt, intr, cfg.solve, INDEPENDENT_NOISE_DRAWS, INDEPENDENT_NOISE_WINDOW_S
    )
    # the time offset, estimated from the same pairs; in the solver's convention (radlog.geometry.pnp) the pairs'
    # residual offset is the match stage's prior minus the camera clock's true offset from the radar clock
    dt_true_s = cfg.match.time_offset_s - float(gt["time_offset_s"])
    timed = solve_table(df, intr, replace(cfg.solve, estimate_time_offset=True), source=str(out_log)).solution
    dt_est_s = float(timed.time_offset_s) if timed.time_offset_s is not None else float("nan")
    time_offset = {
        "true_ms": 1e3 * dt_true_s,
        "estimated_ms": 1e3 * dt_est_s,
        "sigma_ms": 1e3 * (timed.uncertainty.time_offset_sigma_s or float("nan")),
        "error_ms": 1e3 * (dt_est_s - dt_true_s),
        "rotation_error_deg": rotation_error_deg(timed.R_camera_radar, R_gt),
        "translation_error_cm": 100 * translation_error_m(timed.t_camera_radar_m, t_gt),
    }
    rot = rotation_error_deg(R, R_gt)
    coverage = _coverage(ext, R, t, R_gt, t_gt)
    best_cv = min((v["rotation_error_deg"] for v in cv.values() if v), default=float("nan"))
    s = run.score
    return {
        "seed": seed,
        "scenario": args.scenario,
        "seconds": args.seconds,
        "camera_detector": args.camera_detector,
        "point_model": args.point_model or "shipped",
        "pair_sigmas": not args.no_pair_sigmas,
        "threads": args.threads,
        "frame_stride": ingest.frame_stride,  # resolved (auto: from the radar's frame rate)
        "rotation_error_deg": rot,
        "translation_error_cm": 100 * translation_error_m(t, t_gt),
        "match_precision": s.precision if s else None,
        "match_recall": s.recall if s else None,
        "match_recall_uncut": s.recall_uncut if s else None,
        "correspondence_precision": s.correspondence_precision if s else None,
        "pairs": len(df_all),
        "correspondences": len(df),
        "num_points": ext["num_points"],
        "num_inliers": ext["num_inliers"],
        "mare_px": ext["mare_px"],
        "rmsre_px": ext["rmsre_px"],
        "noise_floor_rms_px": floor,
        "inlier_rmsre_over_floor": ext["rmsre_px"]["inliers"] / floor if floor == floor else None,
        "opencv": cv,
        "oracle_correct_pairs": oracle,
        "residual_bias_under_truth": bias,
        "independent_noise": independent,
        "time_offset": time_offset,
        "uncertainty": ext.get("uncertainty"),
        "coverage": coverage,
        "rotation_error_ratio_radlog_over_best_opencv": rot / best_cv if best_cv == best_cv else None,
        "calibrate_wall_s": wall,
        "realtime_factor": args.seconds / wall,
    }


def main(argv: list[str] | None = None) -> int:
    from radlog.stages.ingest import parse_frame_stride

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="evaluation seeds (0-99)")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--scenario", default="parking-lot")
    parser.add_argument("--work", default="/tmp/bench_calib", help="capture directories and outputs")
    parser.add_argument("--sampling", default="all", choices=["blocks", "all"])
    parser.add_argument("--camera-detector", default="builtin", choices=["builtin", "labels"])
    parser.add_argument("--point-model", default=None, help="point-model JSON (default: shipped; 'prior')")
    parser.add_argument("--no-pair-sigmas", action="store_true", help="solve with the global noise model only")
    parser.add_argument("--threads", type=int, default=2, choices=[1, 2], help="calibrate's pipeline threads")
    parser.add_argument(
        "--frame-stride",
        type=parse_frame_stride,
        default=1,
        help="calibrate --frame-stride (every Nth frame; auto: at most 15 radar frames a second)",
    )
    parser.add_argument("--opencv-thresholds", type=float, nargs="+", default=[8.0, 20.0])
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)
    Path(args.work).mkdir(parents=True, exist_ok=True)
    results = []
    for seed in args.seeds:
        if not 0 <= seed < 100:
            print(f"seed {seed}: not an evaluation seed (0-99)", file=sys.stderr)
            return 2
        res = bench_seed(seed, args)
        results.append(res)
        print(json.dumps(res, indent=2), file=sys.stderr)
    print("| seed | rot err (deg) | trans err (cm) | match P / R | correspondences P / R (uncut) | pairs | "
          "correspondences | points | inliers | MARE all/inl (px) | RMSRE all/inl (px) | floor (px) | "
          "OpenCV rot (deg) | time offset est/true (ms) | wall (s) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        cvs = ", ".join(f"{k}: {v['rotation_error_deg']:.3f}" if v else f"{k}: fail" for k, v in r["opencv"].items())
        print(f"| {r['seed']} | {r['rotation_error_deg']:.3f} | {r['translation_error_cm']:.2f} | "
              f"{r['match_precision']:.3f} / {r['match_recall']:.3f} | "
              f"{r['correspondence_precision']:.3f} / {r['match_recall_uncut']:.3f} | "
              f"{r['pairs']} | {r['correspondences']} | {r['num_points']} | "
              f"{r['num_inliers']} | {r['mare_px']['all']:.2f}/{r['mare_px']['inliers']:.2f} | "
              f"{r['rmsre_px']['all']:.2f}/{r['rmsre_px']['inliers']:.2f} | {r['noise_floor_rms_px']:.2f} | {cvs} | "
              f"{r['time_offset']['estimated_ms']:+.1f}/{r['time_offset']['true_ms']:+.1f} | "
              f"{r['calibrate_wall_s']:.1f} |")  # fmt: skip
    _print_coverage(results)
    _print_bias(results)
    _print_independent(results)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


def _print_coverage(results: list[dict[str, Any]]) -> None:
    """How honest the reported 1σ is over the seeds: RMS of error/σ (1 for an exact σ) and the share of axes
    within 1σ and 2σ (68 % and 95 % for Gaussian errors)."""
    for name in ("reported", "noise_only"):
        z = np.array([v for r in results for v in r["coverage"].get(f"z_{name}", [])])
        if z.size == 0:
            continue
        print(
            f"1σ {name}: RMS error/σ {np.sqrt(np.mean(z * z)):.2f} over {z.size} axes; "
            f"within 1σ {np.mean(np.abs(z) <= 1):.0%}, within 2σ {np.mean(np.abs(z) <= 2):.0%}"
        )


def _print_bias(results: list[dict[str, Any]]) -> None:
    """The residual-bias diagnostic over the seeds: per class and range bin, the median over seeds of each seed's
    median residual, and in how many seeds ``v`` was positive (the projection below the pixel)."""
    cells: dict[tuple[str, float, float], list[dict[str, Any]]] = {}
    for r in results:
        for b in r.get("residual_bias_under_truth", []):
            cells.setdefault((b["class"], *b["range_m"]), []).append(b)
    if not cells:
        return
    print("residual under the true extrinsic, correct correspondences (median over seeds of each seed's median):")
    for (name, lo, hi), bs in sorted(cells.items()):
        du = float(np.median([b["median_du_px"] for b in bs]))
        dv = float(np.median([b["median_dv_px"] for b in bs]))
        pos = sum(1 for b in bs if b["median_dv_px"] > 0)
        pairs = sum(b["pairs"] for b in bs)
        print(f"  {name:8s} {lo:4.0f}-{hi:<4.0f} m: du {du:+5.1f} px, dv {dv:+5.1f} px "
              f"(v > 0 in {pos} of {len(bs)} seeds; {pairs} pairs)")  # fmt: skip


def _print_independent(results: list[dict[str, Any]]) -> None:
    """The independent-noise diagnostic over the seeds: the mean errors of the pairs as measured and with their
    residuals under the truth given independent signs, over the whole log and over the short windows."""
    got = [r["independent_noise"] for r in results if r.get("independent_noise", {}).get("independent_rotation_deg")]
    if not got:
        return
    rot = np.mean([r["rotation_error_deg"] for r in results])
    trans = np.mean([r["translation_error_cm"] for r in results])
    i_rot = np.mean([np.mean(g["independent_rotation_deg"]) for g in got])
    i_trans = np.mean([np.mean(g["independent_translation_cm"]) for g in got])
    print(f"independent noise (residuals under the truth with random signs, {got[0]['draws']} draws): "
          f"rotation {i_rot:.3f} deg, translation {i_trans:.2f} cm; "
          f"as measured {rot:.3f} deg, {trans:.2f} cm")  # fmt: skip

    def scatter(key: str) -> np.ndarray:
        """``[W, 3]`` each window's δω minus its log's mean δω: what the online test, which compares a block with
        a reference from the same log, has to tell a jump from."""
        per_log = [np.asarray(g[key], dtype=np.float64).reshape(-1, 3) for g in got]
        return np.concatenate([w - w.mean(axis=0) for w in per_log if len(w) > 1] or [np.zeros((0, 3))])

    def spread(a: np.ndarray) -> str:
        rms = np.sqrt(np.mean(a**2, axis=0))
        robust = 1.4826 * np.median(np.abs(a - np.median(a, axis=0)), axis=0)
        return "RMS " + " / ".join(f"{v:.3f}" for v in rms) + ", robust 1σ " + " / ".join(f"{v:.3f}" for v in robust)

    meas, ind = scatter("window_rotation_deg_measured"), scatter("window_rotation_deg_independent")
    if len(meas):
        print(f"  {got[0]['window_s']:g} s windows ({len(meas)}), rotation-only fit about the truth, scatter about"
              f" each log's mean, about camera x / y / z (deg): as measured {spread(meas)}; with independent noise "
              f"{spread(ind)}")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
