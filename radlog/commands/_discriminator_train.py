"""``radlog train discriminator`` (registered in radlog/commands/train.py).

The recipe lives in :mod:`radlog.models.discriminator_train`; heavy imports happen inside the function.
"""

from __future__ import annotations

import shlex
import sys
from typing import Annotated

import typer


def discriminator(
    seeds: Annotated[
        str, typer.Option("--seeds", help="Training seeds, e.g. 1000-1005 (disjoint from evaluation seeds 0-99).")
    ] = "1000-1005",
    scenarios: Annotated[
        str,
        typer.Option(
            "--scenarios", help="Comma-separated simulated scenarios; every seed in each, the last seed validates."
        ),
    ] = "parking-lot",
    seconds: Annotated[float, typer.Option("--seconds", help="Simulated seconds per seed and scenario.")] = 8.0,
    work: Annotated[
        str, typer.Option("--work", help="Folder for the simulated captures and their detection logs (reused).")
    ] = "radlog-train-discriminator",
    out: Annotated[
        str, typer.Option("--out", help="Weights file to write (<name>.metrics.json goes beside it).")
    ] = "radlog/models/weights/discriminator.pt",
    epochs: Annotated[int, typer.Option("--epochs", help="Most training epochs.")] = 60,
    threads: Annotated[int, typer.Option("--threads", help="torch CPU threads.")] = 2,
    radar_detector: Annotated[
        str,
        typer.Option(
            "--radar-detector",
            help="radlog detect --radar-detector of the training logs: cfar or yolo (recorded in the weights; "
            "calibrate runs the same detector).",
        ),
    ] = "cfar",
    radar_features: Annotated[
        str,
        typer.Option(
            "--radar-features", help="radlog detect --radar-features of the training logs (none: cfar-stats-v1)."
        ),
    ] = "none",
    camera_embedding: Annotated[
        str, typer.Option("--camera-embedding", help="radlog detect --camera-embedding of the training logs.")
    ] = "crop-hist-hog-v1",
    camera_boxes: Annotated[
        str,
        typer.Option(
            "--camera-boxes",
            help="Comma-separated sources of the training pairs' camera boxes: labels (the simulator's silhouette "
            "boxes) and/or a camera detector (builtin: the one calibrate runs). The last one validates.",
        ),
    ] = "labels",
) -> None:
    """Train the common-feature discriminator on simulated captures (labels give the pairs).

    Camera boxes for training come from the simulator's labels and/or a camera detector (--camera-boxes); radar
    detections from the detect stage (--radar-detector).
    The weights hold the embedding pair they were trained on (set by --radar-features / --camera-embedding);
    match refuses logs with other embeddings.
    """
    from radlog.models.discriminator_train import TrainConfig, parse_seeds, train_discriminator

    cfg = TrainConfig(
        seeds=parse_seeds(seeds),
        scenarios=tuple(part.strip() for part in scenarios.split(",")),
        seconds=seconds,
        epochs=epochs,
        threads=threads,
        radar_detector=radar_detector,
        radar_features=radar_features,
        camera_embedding=camera_embedding,
        camera_boxes=tuple(part.strip() for part in camera_boxes.split(",")),
    )
    command = "radlog train discriminator " + " ".join(shlex.quote(a) for a in sys.argv[3:])
    rep = train_discriminator(cfg, work, out, command=command)
    print(
        f"discriminator: {rep.radar_embedding} + {rep.image_embedding}, {rep.train_samples} training pairs, "
        f"validation AUC {rep.val_auc:.4f}, accuracy {rep.val_accuracy_at_0_5:.4f} (seed {rep.validation_seed}); "
        f"wrote {out}",
        file=sys.stderr,
    )
