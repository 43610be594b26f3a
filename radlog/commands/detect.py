"""``radlog detect IN -o OUT``: radar detections (CFAR / YOLO / point clustering) and camera detections."""

from __future__ import annotations

import sys
import time
from typing import Annotated

import typer

from radlog.commands._options import CompressionOpt, DropOpt, InputArg, KeepOpt, OutputOpt, QuietOpt, SalvageOpt


def detect(
    input: InputArg = "-",
    output: OutputOpt = "-",
    radar_detector: Annotated[
        str,
        typer.Option(
            "--radar-detector",
            help="yolo: the learned YOLO-style RAD detector on /radar/rad cubes; cfar: CFAR on cubes; auto: yolo on "
            "cubes of the shape its weights were trained on, cfar on others; none: no radar detections (raw "
            "/radar/points point clouds are clustered in every case).",
        ),
    ] = "auto",
    radar_weights: Annotated[
        str, typer.Option("--radar-weights", help="yolo detector weights (default: the shipped radar_detector.pt).")
    ] = "",
    radar_features: Annotated[
        str,
        typer.Option(
            "--radar-features",
            help="3D-CNN embedding + class of every cube detection: auto (shipped weights, on cubes of their "
            "training shape), none (keep the detector's own embedding) or a weights PATH.",
        ),
    ] = "auto",
    yolo_threshold: Annotated[
        float, typer.Option("--yolo-threshold", help="yolo: score a box needs (objectness x class probability).")
    ] = 0.3,
    camera_detector: Annotated[
        str,
        typer.Option(
            "--camera-detector",
            help="builtin: radlog's own network (car, person, cyclist; builtin:WEIGHTS for other weights of it); "
            "onnx:PATH: a YOLOv5/YOLOv8 ONNX model run with cv2.dnn (COCO names mapped to radlog classes; "
            "PATH.names for other names); import:PATH: detections made elsewhere: CSV/parquet (timestamp_ns, "
            "x_min, y_min, x_max, y_max, class[, score]) or an MCAP log with foxglove.ImageAnnotations; none.",
        ),
    ] = "builtin",
    camera_score_threshold: Annotated[
        float, typer.Option("--camera-score-threshold", help="builtin/onnx: the confidence a camera box needs.")
    ] = 0.3,
    camera_embedding: Annotated[
        str,
        typer.Option(
            "--camera-embedding",
            help="Embedding of every camera box, whichever detector drew it: crop-cnn-v1 (learned) or "
            "crop-hist-hog-v1 (fixed colour/gradient histograms).",
        ),
    ] = "crop-cnn-v1",
    cfar_method: Annotated[str, typer.Option("--cfar-method", help="CFAR noise estimate: ca or os.")] = "ca",
    cfar_map: Annotated[
        str, typer.Option("--cfar-map", help="Where CFAR runs: range_doppler, range_azimuth or cube (slow).")
    ] = "range_doppler",
    threshold_db: Annotated[
        float, typer.Option("--threshold-db", help="CFAR detection threshold over the local noise (dB).")
    ] = 13.0,
    min_range: Annotated[float, typer.Option("--min-range", help="Ignore detections nearer than this (m).")] = 0.5,
    max_range: Annotated[float, typer.Option("--max-range", help="Ignore detections farther (m); 0 = all.")] = 0.0,
    max_detections: Annotated[
        int, typer.Option("--max-detections", help="At most this many radar objects per frame.")
    ] = 64,
    cluster_eps: Annotated[
        float, typer.Option("--cluster-eps", help="Point clustering radius (m, with velocity scaled 1 m/s = 1 m).")
    ] = 1.5,
    cluster_min_points: Annotated[
        int, typer.Option("--cluster-min-points", help="Points (incl. itself) a cluster core needs within eps.")
    ] = 2,
    match_tolerance_ms: Annotated[
        float,
        typer.Option("--match-tolerance-ms", help="An imported detection belongs to the image this close in time."),
    ] = 1.0,
    compression: CompressionOpt = "zstd",
    drop: DropOpt = None,
    keep: KeepOpt = None,
    salvage: SalvageOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Detect objects: /radar/rad (or raw /radar/points) -> /radar/detections + /radar/points, and \
/camera/image -> /camera/detections + /camera/annotations (built-in network by default, an ONNX \
model, or imported boxes).

    A log without camera images still gets radar detections, and the reverse.  Each camera box gets a \
detector-independent embedding of its crop (crop-cnn-v1 by default).  Other channels are copied through, except \
/radar/rad: it is dropped by default (heavy; the match stage needs only detections; --keep /radar/rad keeps it).
    """
    from radlog.radar.cfar import CfarParams
    from radlog.radar.pointcloud import ClusterParams
    from radlog.stages.detect import DetectStageConfig, run_detect

    cfg = DetectStageConfig(
        radar_detector=radar_detector,
        radar_weights=radar_weights,
        radar_features=radar_features,
        yolo_threshold=yolo_threshold,
        camera_detector=camera_detector,
        camera_score_threshold=camera_score_threshold,
        camera_embedding=camera_embedding,
        cfar=CfarParams(
            method=cfar_method,
            detection_map=cfar_map,
            threshold_db=threshold_db,
            min_range_m=min_range,
            max_range_m=max_range,
            max_detections=max_detections,
        ),
        cluster=ClusterParams(eps_m=cluster_eps, min_points=cluster_min_points),
        match_tolerance_ns=round(match_tolerance_ms * 1e6),
        compression=compression,
    )
    start = time.monotonic()
    stage = run_detect(cfg, input, output, drop=drop or (), keep=keep or (), salvage=salvage, quiet=quiet or None)
    if not quiet:
        elapsed = time.monotonic() - start
        rate = stage.radar_frames / elapsed if elapsed > 0 else float("inf")
        print(
            f"radlog detect: {stage.radar_frames} radar frames ({stage.radar_detections} objects, "
            f"{rate:.0f} frames/s), "
            f"{stage.images} images ({stage.camera_detections} boxes) -> {output}",
            file=sys.stderr,
        )
