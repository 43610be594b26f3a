"""``radlog train point-model`` (registered in radlog/commands/train.py).

The recipe lives in :mod:`radlog.calib.point_model_train`; heavy imports happen inside the function.
"""

from __future__ import annotations

import math
import shlex
import sys
from typing import Annotated

import typer


def point_model(
    seeds: Annotated[
        str, typer.Option("--seeds", help="Training seeds, e.g. 1000-1005 (disjoint from evaluation seeds 0-99).")
    ] = "1000-1005",
    scenarios: Annotated[
        str, typer.Option("--scenarios", help="Comma-separated simulated scenarios.")
    ] = "parking-lot,street",
    seconds: Annotated[float, typer.Option("--seconds", help="Simulated seconds per seed and scenario.")] = 8.0,
    work: Annotated[
        str, typer.Option("--work", help="Folder for the simulated captures and their detection logs (reused).")
    ] = "radlog-train-point-model",
    out: Annotated[
        str, typer.Option("--out", help="Point-model JSON to write.")
    ] = "radlog/models/weights/point_model.json",
    radar_detector: Annotated[
        str,
        typer.Option(
            "--radar-detector",
            help="radlog detect --radar-detector of the training logs: cfar or yolo (the one calibrate runs).",
        ),
    ] = "yolo",
) -> None:
    """Fit the point-pair model: per class, where the radar point and the box centre lie from the object's 3D
    centre, and how far they scatter (labels of simulated training captures give the centres)."""
    from radlog.calib.point_model_train import PointModelTrainConfig, train_point_model
    from radlog.models.discriminator_train import parse_seeds

    cfg = PointModelTrainConfig(
        seeds=parse_seeds(seeds),
        scenarios=tuple(s.strip() for s in scenarios.split(",") if s.strip()),
        seconds=seconds,
        radar_detector=radar_detector,
    )
    command = "radlog train point-model " + " ".join(shlex.quote(a) for a in sys.argv[3:])
    model = train_point_model(cfg, work, out, command=command)
    for name, m in sorted(model.classes.items()):
        print(
            f"point model: {name}: radial {m.radial_offset_m:+.3f} m, height {m.height_offset_m:+.3f} m, "
            f"σ range {m.sigma_range_m:.3f} m, σ az {math.degrees(m.sigma_azimuth_rad):.2f}°, "
            f"σ el {math.degrees(m.sigma_elevation_rad):.2f}°; box offset ({m.offset_u:+.3f}, {m.offset_v:+.3f}), "
            f"σ ({m.sigma_u:.3f}, {m.sigma_v:.3f}) of the box; {m.samples_radar} radar / {m.samples_camera} camera; "
            f"one object's own offset 1σ: radial {m.bias_radial_m:.3f} m, across {m.bias_tangential_m:.3f} m, "
            f"height {m.bias_height_m:.3f} m ({m.objects_radar} objects), box ({m.bias_u:.3f}, {m.bias_v:.3f}) "
            f"({m.objects_camera} objects)",
            file=sys.stderr,
        )
    print(f"point model: wrote {out}", file=sys.stderr)
