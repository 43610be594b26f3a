"""Benchmark of the radar detectors on held-out simulated street seeds (issue 5, radar part).

Measures, on frames of ``street`` seeds never used for training (default 0-3, 10 s each, every 4th frame):

* AP@0.5 of bird's-eye boxes (class-agnostic; each range x azimuth box -> the x-y box of its polar sector,
  predictions and labels alike; :func:`radlog.models.radar_train.average_precision`) of the YOLO detector
  and of CFAR (``radlog detect`` defaults), plus a centre-distance AP (a detection within 1 m of a labelled
  box centre, bird's eye, counts) that does not penalise CFAR's small peak boxes;
* the 3D-CNN features' classification accuracy on the labelled boxes and on YOLO's matched boxes;
* frames/s of each detector in ``radlog detect`` (MCAP in -> MCAP out, features included) on this CPU.

    /work/venv/bin/python pipelines/bench_detect.py [--seeds 0-3] [--seconds 10] [--fps-frames 60]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _centre_ap(preds: list[tuple[np.ndarray, np.ndarray]], truths: list[np.ndarray], max_m: float = 1.0) -> float:
    """AP where a detection (x, y) within ``max_m`` of an unmatched labelled centre (x, y) is a hit."""
    scores, hits = [], []
    n_true = sum(len(t) for t in truths)
    for (xy, sc), truth in zip(preds, truths, strict=True):
        used = np.zeros(len(truth), bool)
        for i in np.argsort(-sc):
            d = np.linalg.norm(truth[:, :2] - xy[i], axis=1) if len(truth) else np.zeros(0)
            d[used] = np.inf
            j = int(np.argmin(d)) if len(d) else -1
            hit = j >= 0 and d[j] <= max_m
            if hit:
                used[j] = True
            scores.append(sc[i])
            hits.append(hit)
    if not scores or not n_true:
        return 0.0
    order = np.argsort(-np.asarray(scores), kind="stable")
    tp = np.asarray(hits)[order].astype(float)
    ctp = np.cumsum(tp)
    prec, rec = ctp / np.arange(1, len(tp) + 1), ctp / n_true
    mprec = np.maximum.accumulate(prec[::-1])[::-1]
    return float(np.sum((rec - np.concatenate([[0.0], rec[:-1]])) * mprec))


def _per_class_ap(
    preds: list[tuple[np.ndarray, np.ndarray]],
    pred_cls: list[np.ndarray],
    truths: list[np.ndarray],
    truth_cls: list[np.ndarray],
) -> dict[str, dict[str, float]]:
    """AP@0.5 of each class: the predictions of that class against the labelled boxes of that class."""
    from radlog.models.radar_dataset import CLASSES
    from radlog.models.radar_train import average_precision

    out = {}
    for k, name in enumerate(CLASSES):
        p = [(b[c == k], sc[c == k]) for (b, sc), c in zip(preds, pred_cls, strict=True)]
        t = [tb[tc == k] for tb, tc in zip(truths, truth_cls, strict=True)]
        r = average_precision(p, t, 0.5)
        out[name] = {"ap": r["ap"], "recall": r["recall"], "num_true": r["num_true"]}
    return out


def _detect_fps(samples: list, n_frames: int, detector: str, weights: str = "") -> float:
    """frames/s of ``radlog detect --radar-detector DETECTOR`` on a /radar/rad log of ``n_frames`` cubes."""
    from radlog._proto import RadCube_pb2
    from radlog.logio import Topic, open_output
    from radlog.logio.timeconv import ns_to_timestamp
    from radlog.stages.detect import DetectStageConfig, run_detect

    with tempfile.TemporaryDirectory() as d:
        log = Path(d) / "rad.mcap"
        with open_output(log, stage="bench", config=None, inputs=[]) as w:
            for i in range(n_frames):
                s = samples[i % len(samples)]
                t_ns = 1_700_000_000_000_000_000 + i * 33_333_333
                msg = RadCube_pb2.RadCube(
                    timestamp=ns_to_timestamp(t_ns), frame_id="radar", frame_index=i, encoding=1,
                    shape=list(s.power.shape), data=np.sqrt(s.power).astype("<f2").tobytes(),
                    range_m=s.range_m.tolist(), azimuth_sin=s.azimuth_sin.tolist(),
                    velocity_mps=s.velocity_mps.tolist(),
                )  # fmt: skip
                if s.elevation_rad is not None:
                    msg.elevation_rad = s.elevation_rad.astype("<f2").tobytes()
                    msg.elevation_shape.extend(s.elevation_rad.shape)
                w.write(Topic.RADAR_RAD, msg, t_ns)
        cfg = DetectStageConfig(radar_detector=detector, radar_weights=weights)
        run_detect(cfg, str(log), str(Path(d) / "warm.mcap"), quiet=True)  # model load, page cache
        t0 = time.perf_counter()
        stage = run_detect(cfg, str(log), str(Path(d) / "det.mcap"), quiet=True)
        return stage.radar_frames / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0-3", help="held-out street seeds (0-99)")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--fps-frames", type=int, default=60)
    ap.add_argument("--json", default="", help="also write the results here")
    ap.add_argument("--radar-weights", default="", help="YOLO weights (default: the shipped ones)")
    args = ap.parse_args()

    from radlog.radar.dsp import import_torch

    torch = import_torch()  # before anything imports torch: OpenMP workers that sleep (shared CPU)
    from radlog.models.radar_dataset import RadarDataConfig, parse_seed_range, synthesize_samples
    from radlog.models.radar_features import RadarFeatureExtractor, default_features_path
    from radlog.models.radar_train import average_precision, bev_boxes, iou_matrix
    from radlog.models.radar_yolo import RadarYoloDetector, boxes_to_objects, default_detector_path
    from radlog.radar.cfar import CfarParams, detect_cube

    torch.set_num_threads(1)  # as radlog detect (DetectStageConfig.threads)
    yolo = RadarYoloDetector.load(args.radar_weights or default_detector_path(), threshold=0.05)
    feats = RadarFeatureExtractor.load(default_features_path())
    data = RadarDataConfig(scenarios=("street",), seconds=args.seconds, frame_stride=args.stride)
    samples = []
    for seed in parse_seed_range(args.seeds):
        if seed >= 1000:
            print(f"seed {seed} is a training seed; use 0-99", file=sys.stderr)
            return 2
        samples.extend(synthesize_samples("street", seed, data))
    y_pred, c_pred, y_xy, c_xy, truth_bev, truth_xy = [], [], [], [], [], []
    y_cls: list[np.ndarray] = []
    c_cls: list[np.ndarray] = []
    truth_cls: list[np.ndarray] = []
    feat_hits = feat_total = match_hits = match_total = 0
    t_yolo = t_cfar = 0.0
    for s in samples:
        tb = bev_boxes(s.boxes, s.range_m, s.azimuth_sin)
        truth_bev.append(tb)
        truth_xy.append(s.centers_m[:, :2])
        t0 = time.perf_counter()
        boxes = yolo.predict([s.power])[0]
        obj = boxes_to_objects(boxes, s.power, s.elevation_rad, s.range_m, s.azimuth_sin, s.velocity_mps, yolo.geo)
        t_yolo += time.perf_counter() - t0
        pb = bev_boxes(obj.bins[:, :4], s.range_m, s.azimuth_sin)
        y_pred.append((pb, obj.score))
        y_cls.append(boxes.cls)
        truth_cls.append(s.classes)
        y_xy.append((obj.xyz_m[:, :2], obj.score))
        t0 = time.perf_counter()
        cf = detect_cube(s.power, s.range_m, s.azimuth_sin, s.velocity_mps, CfarParams(), elevation_rad=s.elevation_rad)
        t_cfar += time.perf_counter() - t0
        c_pred.append((bev_boxes(cf.bins[:, :4], s.range_m, s.azimuth_sin), cf.score))
        # CFAR's classes: the 3D-CNN features' (what `radlog detect --radar-detector cfar` writes)
        _, cprob = feats.features(s.power, cf.bins[:, :4], s.range_m, s.azimuth_sin)
        c_cls.append(cprob.argmax(1) if len(cprob) else np.zeros(0, np.int64))
        c_xy.append((cf.xyz_m[:, :2], cf.score))
        if len(s.boxes):
            _, prob = feats.features(s.power, s.boxes, s.range_m, s.azimuth_sin)
            feat_hits += int(np.sum(prob.argmax(1) == s.classes))
            feat_total += len(s.boxes)
            if obj.count:
                iou = iou_matrix(tb, pb)
                j = iou.argmax(1)
                ok = iou[np.arange(len(tb)), j] >= 0.5
                if ok.any():
                    _, p2 = feats.features(s.power, obj.bins[j[ok], :4], s.range_m, s.azimuth_sin)
                    match_hits += int(np.sum(p2.argmax(1) == s.classes[ok]))
                    match_total += int(ok.sum())
    n = len(samples)
    res = {
        "seeds": args.seeds,
        "frames": n,
        "labelled_objects": int(sum(len(t) for t in truth_bev)),
        "yolo_bev_ap50": average_precision(y_pred, truth_bev, 0.5),
        "cfar_bev_ap50": average_precision(c_pred, truth_bev, 0.5),
        "yolo_bev_ap50_per_class": _per_class_ap(y_pred, y_cls, truth_bev, truth_cls),
        "cfar_bev_ap50_per_class": _per_class_ap(c_pred, c_cls, truth_bev, truth_cls),
        "yolo_centre_ap_1m": _centre_ap(y_xy, truth_xy),
        "cfar_centre_ap_1m": _centre_ap(c_xy, truth_xy),
        "features_accuracy_labelled_boxes": feat_hits / max(feat_total, 1),
        "features_accuracy_yolo_boxes": match_hits / max(match_total, 1),
        "features_objects": feat_total,
        "yolo_core_frames_per_s": n / t_yolo,
        "cfar_core_frames_per_s": n / t_cfar,
        "detect_stage_frames_per_s_yolo": _detect_fps(samples, args.fps_frames, "yolo", args.radar_weights),
        "detect_stage_frames_per_s_cfar": _detect_fps(samples, args.fps_frames, "cfar"),
    }
    print(json.dumps(res, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
