"""Training of the common-feature discriminator (``radlog train discriminator``).

Recipe (what :func:`train_discriminator` does):

1. Simulate captures for the training seeds (default 1000–1005; evaluation uses seeds 0–99, see
   ``pipelines/bench_calib.py``) in each scenario (default ``parking-lot``), ``seconds`` each.
2. Run ingest → rad → detect on each, once per source of camera boxes (``camera_boxes``).  Radar: the
   configured detector, CFAR by default.  Camera: ``labels``, boxes made from the simulator's labels (the
   renderer's tight silhouette boxes of objects at least 30 % visible, imported with ``--camera-detector
   import:``; this is the only place labels become detections, and it is training/benchmark-only), and/or a
   camera detector (``builtin``: the one ``radlog calibrate`` runs).  A capture directory's
   ``det-….mcap`` is reused when present.
3. Feed each log through the match stage's own :class:`~radlog.stages.match.MatchEngine` without a model:
   the same trackers and the same :func:`~radlog.models.discriminator.pair_features` as at inference; every
   (detection, box) pair of every paired frame is a sample, positive when the labels give both the same
   object id (a detector's box is that object's when it overlaps its labelled box by IoU ≥ 0.5).
4. Train the MLP (Adam, class-balanced BCE) on all captures but the last seed's, validate on the last seed's
   capture of each scenario (on the pairs of the last box source: the detector's, the boxes inference sees); the
   shipped weights are refit on all captures for the epoch count that was best on validation.

Why the detector's boxes too, and street worlds: trained on the labels' boxes alone, the model learns its cues
(range against box size, the crop's look) from boxes that inference never sees — the built-in detector's box of
a close car is tens of px short of its silhouette.  Trained on ``labels,builtin`` of 40 parking-lot worlds alone,
it recalled more of the held-out parking-lot minutes (the object-frames that can yield a correspondence: a mean of
0.90 → 0.93) but less of 10 street minutes (precision 0.968 → 0.934, recall 0.51 → 0.43): it fitted the parking
lot's boxes.  The shipped weights learn from both scenarios (seeds 1000–1039 of each, ``pipelines/train.sh``):
parking-lot recall 0.90 → 0.94 with the calibration errors unchanged within their seed-to-seed scatter, street
precision 0.968 → 0.981 and recall 0.51 → 0.74.  Its cues then held the box height in px, which ties a model to
the resolution it was trained at (1280 × 720): in a 1 s capture at 320 × 180 it made 6 correspondences, none
right.  With the height as an angle (box height / fy; every cue is now resolution-free), the same recipe makes 48
there, 47 right (at 640 × 360: 47 of 48, against 44 of 44); on the held-out parking-lot minutes it recalls more
of all object-frames (seed 4: 0.69 → 0.89) at the same calibration errors, and on the street it recalls less
(correspondences 0.74 → 0.63, precision 0.982 → 0.977).

The metrics file records the embeddings, the seeds, the validation AUC/accuracy and the command.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import ConfigError, InputError

FloatArray = npt.NDArray[np.float64]

#: Default training seeds (disjoint from the evaluation seeds 0–99).
TRAIN_SEEDS: tuple[int, ...] = tuple(range(1000, 1006))


@dataclass(frozen=True)
class TrainConfig:
    """Options of ``radlog train discriminator``."""

    seeds: tuple[int, ...] = TRAIN_SEEDS
    """Simulation seeds of the training captures (keep them disjoint from evaluation seeds 0–99)."""
    seconds: float = 8.0
    """Length of each training capture (s)."""
    scenarios: tuple[str, ...] = ("parking-lot",)
    """Simulated scenarios; every seed is simulated in each (``radlog train point-model``'s convention), and the
    last seed of each validates."""
    hidden: tuple[int, ...] = (64, 32)
    """Hidden layer widths of the MLP."""
    epochs: int = 60
    """Most training epochs (the refit uses the best validation epoch)."""
    batch_size: int = 256
    """Minibatch size."""
    learning_rate: float = 2e-3
    """Adam learning rate."""
    weight_decay: float = 1e-4
    """Adam weight decay."""
    torch_seed: int = 0
    """Seed of the weight initialisation and minibatch order."""
    threads: int = 2
    """torch CPU threads."""
    radar_detector: str = "cfar"
    """``radlog detect --radar-detector`` of the training logs: the detector whose objects the model learns to
    pair (recorded in the weights; ``radlog calibrate`` runs the same one)."""
    radar_features: str = "none"
    """``radlog detect --radar-features`` of the training logs (none: the CFAR detector's cfar-stats-v1)."""
    camera_embedding: str = "crop-hist-hog-v1"
    """``radlog detect --camera-embedding`` of the training logs."""
    camera_boxes: tuple[str, ...] = ("labels",)
    """Where the camera boxes of the training pairs come from; each capture gives the pairs of every source:
    ``labels`` (the simulator's silhouette boxes, TRAINING ONLY) or a ``radlog detect --camera-detector`` value
    (``builtin``: the detector ``radlog calibrate`` runs).  The last source's pairs validate."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        if len(self.seeds) < 2:
            raise ConfigError("training needs at least 2 seeds (the last one validates)")
        from radlog.sim.scenarios import SCENARIOS

        _check_distinct(self.scenarios, "scenarios", "scenarios")
        unknown = [s for s in self.scenarios if s not in SCENARIOS]
        if unknown:
            raise ConfigError(f"scenarios: unknown {unknown} (known: {', '.join(SCENARIOS)})")
        if set(self.seeds) & set(range(100)):
            raise ConfigError("training seeds must be disjoint from the evaluation seeds 0-99")
        if self.seconds <= 0 or self.epochs < 1 or self.batch_size < 1 or self.learning_rate <= 0:
            raise ConfigError("seconds, epochs, batch size and learning rate must be > 0")
        _check_distinct(self.camera_boxes, "camera boxes", "sources")
        if any(not source.strip() for source in self.camera_boxes):
            raise ConfigError(f"camera boxes: an empty source name in {list(self.camera_boxes)}")
        from radlog.models.discriminator import check_trainable_radar_detector

        check_trainable_radar_detector(self.radar_detector)


def _check_distinct(values: tuple[str, ...], option: str, what: str) -> None:
    """:class:`ConfigError` unless ``values`` holds one or more names, none twice."""
    if not values or len(set(values)) != len(values):
        raise ConfigError(f"{option}: one or more distinct {what} are needed, got {list(values)}")


class Samples(NamedTuple):
    """Training samples of one log."""

    features: FloatArray
    """``[P, F]``."""
    label: npt.NDArray[np.float32]
    """``[P]`` 1 same object, 0 not."""
    radar_embedding: str
    image_embedding: str
    radar_dim: int
    """Radar embedding size."""
    image_dim: int
    """Image embedding size."""


def import_csv_from_labels(labels_path: str | Path, out_csv: str | Path, min_visibility: float = 0.3) -> int:
    """Camera boxes from a simulator's labels.jsonl as an import CSV (TRAINING / BENCHMARK ONLY); returns rows.

    Classes are written as the camera detector names them (a parked car is a ``car``), so that training pairs
    carry the class cues of inference; a class no detector knows keeps its simulator name.
    """
    from radlog.calib.point_model_train import DETECTOR_CLASS

    rows = 0
    with Path(out_csv).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["timestamp_ns", "x_min", "y_min", "x_max", "y_max", "class", "score"])
        with Path(labels_path).open() as lab:
            for line in lab:
                rec = json.loads(line)
                if rec.get("sensor") != "camera":
                    continue
                for o in rec["objects"]:
                    box = o.get("silhouette_bbox_px")
                    if box is None or float(o.get("visibility", 0.0)) < min_visibility:
                        continue
                    w.writerow([rec["t_ns"], *box, DETECTOR_CLASS.get(o["class"], o["class"]), 0.9])
                    rows += 1
    return rows


def detections_log(
    capture_dir: str | Path,
    *,
    radar_detector: str = "cfar",
    radar_features: str = "none",
    camera_embedding: str = "crop-hist-hog-v1",
    camera_detector: str | None = None,
    force: bool = False,
    quiet: bool = True,
) -> Path:
    """``capture_dir/det-<embeddings>.mcap``: ingest → rad → detect, made once and reused.

    ``radar_detector`` / ``radar_features`` / ``camera_embedding`` are the detect stage's options (the
    detector, and the embeddings); a detector other than ``cfar`` is part of the file name.
    ``camera_detector`` None: camera boxes made from the capture's labels (TRAINING ONLY); otherwise a
    ``radlog detect --camera-detector`` value (e.g. ``builtin``), which is then part of the file name.
    """
    from radlog.stages.detect import DetectStageConfig, run_detect
    from radlog.stages.ingest import IngestConfig, run_ingest
    from radlog.stages.rad import RadStageConfig, run_rad

    cap = Path(capture_dir)
    tag = f"det-{radar_features}-{camera_embedding}" + ("" if radar_detector == "cfar" else f"-{radar_detector}")
    tag += "" if camera_detector is None else f"-{camera_detector}"
    out = cap / f"{tag}.mcap"
    if out.is_file() and not force:
        return out
    if camera_detector is None:
        dets = cap / "dets.csv"
        import_csv_from_labels(cap / "labels.jsonl", dets)
        camera_detector = f"import:{dets}"
    a, b = cap / f".{tag}.ingest.mcap", cap / f".{tag}.rad.mcap"
    try:
        run_ingest(IngestConfig(capture_dir=str(cap)), str(a), force=True, quiet=quiet)
        run_rad(RadStageConfig(), str(a), str(b), quiet=quiet)
        a.unlink()
        det_cfg = DetectStageConfig(
            camera_detector=camera_detector,
            radar_detector=radar_detector,
            radar_features=radar_features,
            camera_embedding=camera_embedding,
        )
        run_detect(det_cfg, str(b), str(out), quiet=quiet)
    finally:
        a.unlink(missing_ok=True)
        b.unlink(missing_ok=True)
    return out


def samples_from_log(det_log: str | Path, labels_path: str | Path) -> Samples:
    """Every (detection, box) pair of every paired frame of ``det_log``, labelled from ``labels_path``."""
    from radlog.logio.reader import open_log
    from radlog.stages.match import SPEC, GroundTruth, ImageFrame, MatchEngine, MatchStageConfig, RadarFrame

    truth = GroundTruth(labels_path)
    feats: list[FloatArray] = []
    labels: list[npt.NDArray[np.float32]] = []
    names: dict[str, Any] = {"radar": "", "image": "", "radar_dim": 0, "image_dim": 0}

    def hook(frame: RadarFrame, image: ImageFrame, x: FloatArray) -> None:
        rid = truth.radar_ids(frame)
        cid = truth.camera_ids(image)
        same = (rid[:, None] >= 0) & (rid[:, None] == cid[None, :])
        feats.append(x.reshape(-1, x.shape[-1]))
        labels.append(same.reshape(-1).astype(np.float32))
        names["radar"], names["image"] = frame.embedding_name, image.embedding_name
        names["radar_dim"], names["image_dim"] = frame.embedding.shape[1], image.embedding.shape[1]

    engine = MatchEngine(MatchStageConfig(), str(det_log), None, hook=hook)
    with open_log(str(det_log)) as reader:
        for msg in reader.messages(topics=SPEC.consumes):
            engine.on_message(msg)
        engine.finish()
    if not feats:
        raise InputError(f"{det_log}: no paired radar frames and images with detections on both sides")
    return Samples(
        np.concatenate(feats),
        np.concatenate(labels),
        names["radar"],
        names["image"],
        int(names["radar_dim"]),
        int(names["image_dim"]),
    )


def _capture_seconds(capture_dir: Path) -> float | None:
    """The simulated length (s) of a capture (its ground_truth.json ``duration_s``); None when unreadable."""
    try:
        return float(json.loads((capture_dir / "ground_truth.json").read_text())["duration_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def training_capture(work_dir: str | Path, scenario: str, seed: int, seconds: float) -> Path:
    """``work_dir/<scenario>-<seed>``: a simulated training capture of ``seconds``, reused when one of that length
    (and its labels) is there, simulated afresh otherwise (a capture of another length, and the detection logs made
    from it, are replaced).  Shared by the trainers (discriminator, point model), which may share a work folder."""
    from radlog.sim.scenarios import ScenarioConfig
    from radlog.stages.simulate import SimulateConfig, run_simulate

    cap = Path(work_dir) / f"{scenario}-{seed}"
    if not (cap / "labels.jsonl").is_file() or _capture_seconds(cap) != seconds:
        sc = ScenarioConfig(scenario=scenario, seed=seed, duration_s=seconds)
        run_simulate(SimulateConfig(scenario=sc), cap, force=True, quiet=True)
    return cap


def _one_embedding(parts: list[Samples], what: str) -> tuple[str, str, int, int]:
    """``(radar_embedding, image_embedding, radar_dim, image_dim)`` shared by ``parts``; :class:`InputError`
    naming ``what`` when they differ."""
    kinds = {(p.radar_embedding, p.image_embedding, p.radar_dim, p.image_dim) for p in parts}
    if len(kinds) != 1:
        raise InputError(f"{what} have different embeddings: {sorted(kinds)}")
    return kinds.pop()


def _concat_samples(parts: list[Samples]) -> Samples:
    """One capture's samples from several box sources (the same embeddings: one detect configuration)."""
    _one_embedding(parts, "detection logs of one capture")
    first = parts[0]
    return first._replace(
        features=np.concatenate([p.features for p in parts]), label=np.concatenate([p.label for p in parts])
    )


def _auc(score: FloatArray, label: npt.NDArray[np.float32]) -> float:
    pos = score[label > 0.5]
    neg = score[label <= 0.5]
    if pos.size == 0 or neg.size == 0:
        return math.nan
    order = np.argsort(np.concatenate([pos, neg]), kind="stable")
    ranks = np.empty(order.size)
    ranks[order] = np.arange(1, order.size + 1)
    return float((ranks[: pos.size].sum() - pos.size * (pos.size + 1) / 2) / (pos.size * neg.size))


def fit(
    x_train: FloatArray,
    y_train: npt.NDArray[np.float32],
    config: TrainConfig,
    *,
    epochs: int,
    x_val: FloatArray | None = None,
    y_val: npt.NDArray[np.float32] | None = None,
    keep_best: bool = False,
    progress: str = "",
) -> tuple[Any, list[float]]:
    """Train a :class:`~radlog.models.discriminator.DiscriminatorNet`; returns it and the per-epoch val AUC.

    ``keep_best``: return the net as it was after the first epoch of the highest validation AUC (the net
    ``fit(..., epochs=that epoch)`` returns: the same seed, the same minibatches), not after the last epoch.
    ``progress``: a label; when given, one line per epoch on stderr (the epoch, its validation AUC, the time).
    """
    import copy

    import torch

    from radlog.models.discriminator import DiscriminatorNet

    torch.manual_seed(config.torch_seed)
    net = DiscriminatorNet(x_train.shape[1], config.hidden)
    mean = x_train.mean(axis=0)
    std = x_train.std(axis=0)
    net.mean.copy_(torch.from_numpy(mean.astype(np.float32)))
    net.std.copy_(torch.from_numpy(np.where(std > 1e-6, std, 1.0).astype(np.float32)))
    xt = torch.from_numpy(x_train.astype(np.float32))
    yt = torch.from_numpy(y_train.astype(np.float32))
    pos = float(yt.sum())
    pos_weight = torch.tensor((yt.numel() - pos) / max(pos, 1.0))
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=pos_weight)
    opt = torch.optim.Adam(net.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    gen = torch.Generator().manual_seed(config.torch_seed)
    aucs: list[float] = []
    best_auc, best_state = -math.inf, None
    t0 = time.monotonic()
    for epoch in range(1, epochs + 1):
        net.train()
        perm = torch.randperm(xt.shape[0], generator=gen)
        for i in range(0, xt.shape[0], config.batch_size):
            idx = perm[i : i + config.batch_size]
            opt.zero_grad()
            loss = loss_fn(net(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
        note = ""
        if x_val is not None and y_val is not None:
            net.eval()
            with torch.no_grad():
                s = torch.sigmoid(net(torch.from_numpy(x_val.astype(np.float32)))).numpy()
            aucs.append(_auc(s.astype(np.float64), y_val))
            if keep_best and aucs[-1] > best_auc:  # the first epoch of the highest AUC (NaN never is)
                best_auc, best_state = aucs[-1], copy.deepcopy(net.state_dict())
            note = f", validation AUC {aucs[-1]:.4f}"
        if progress:
            per_epoch = (time.monotonic() - t0) / epoch
            print(f"train: {progress}: epoch {epoch}/{epochs}{note}, {per_epoch:.1f} s/epoch", file=sys.stderr)
    if best_state is not None:
        net.load_state_dict(best_state)
    return net.eval(), aucs


@dataclass
class TrainReport:
    """What a training run reached (written as the metrics file)."""

    radar_detector: str
    radar_embedding: str
    image_embedding: str
    num_features: int
    train_samples: int
    train_positives: int
    val_samples: int
    val_positives: int
    val_auc: float
    val_accuracy_at_0_5: float
    best_epoch: int
    seeds: list[int]
    scenarios: list[str]
    validation_seed: int
    """The last seed: its capture in each scenario validates."""
    elapsed_s: float
    config: dict[str, Any] = field(default_factory=dict)
    command: str = ""


def train_discriminator(
    config: TrainConfig,
    work_dir: str | Path,
    out_weights: str | Path,
    *,
    quiet: bool = False,
    command: str = "",
) -> TrainReport:
    """The recipe of the module doc: simulate, detect, collect pairs, train, write weights + metrics."""
    import torch

    from radlog.models.discriminator import CUE_NAMES, Discriminator

    config.validate()
    torch.set_num_threads(config.threads)
    t0 = time.monotonic()
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    training: list[Samples] = []
    validation: list[Samples] = []
    for scenario_name in config.scenarios:
        for k, seed in enumerate(config.seeds):
            cap = training_capture(work, scenario_name, seed, config.seconds)
            # the validation seed: the last source's pairs only (the detector's boxes, as inference sees them)
            validates = k == len(config.seeds) - 1
            sources = config.camera_boxes[-1:] if validates else config.camera_boxes
            parts = [
                samples_from_log(
                    detections_log(
                        cap,
                        radar_detector=config.radar_detector,
                        radar_features=config.radar_features,
                        camera_embedding=config.camera_embedding,
                        camera_detector=None if source == "labels" else source,
                        quiet=True,
                    ),
                    cap / "labels.jsonl",
                )
                for source in sources
            ]
            s = _concat_samples(parts)
            (validation if validates else training).append(s)
            if not quiet:
                print(
                    f"train: {scenario_name} seed {seed} ({' + '.join(sources)} boxes): {s.label.size} pairs, "
                    f"{int(s.label.sum())} positive{' (validation)' if validates else ''}",
                    file=sys.stderr,
                )
    radar_emb, image_emb, radar_dim, image_dim = _one_embedding(training + validation, "training logs")
    x_tr = np.concatenate([s.features for s in training])
    y_tr = np.concatenate([s.label for s in training])
    x_va = np.concatenate([s.features for s in validation])
    y_va = np.concatenate([s.label for s in validation])
    # the model trained without the validation captures, as it was at its best validation epoch
    label = "" if quiet else "without the validation captures"
    net_val, aucs = fit(
        x_tr, y_tr, config, epochs=config.epochs, x_val=x_va, y_val=y_va, keep_best=True, progress=label
    )
    finite = [a for a in aucs if not math.isnan(a)]
    best = aucs.index(max(finite)) + 1 if finite else config.epochs
    with torch.no_grad():
        p_val = torch.sigmoid(net_val(torch.from_numpy(x_va.astype(np.float32)))).numpy()
    acc = float(np.mean((p_val >= 0.5) == (y_va > 0.5)))
    x_all = np.concatenate([x_tr, x_va])
    y_all = np.concatenate([y_tr, y_va])
    net, _ = fit(x_all, y_all, config, epochs=best, progress="" if quiet else "refit on every capture")
    meta = {
        "radar_detector": config.radar_detector,
        "radar_embedding": radar_emb,
        "image_embedding": image_emb,
        "radar_dim": int(radar_dim),
        "image_dim": int(image_dim),
        "num_features": int(x_all.shape[1]),
        "hidden": list(config.hidden),
        "cues": list(CUE_NAMES),
    }
    Discriminator(net, meta).save(out_weights)
    report = TrainReport(
        radar_detector=config.radar_detector,
        radar_embedding=radar_emb,
        image_embedding=image_emb,
        num_features=int(x_all.shape[1]),
        train_samples=int(y_tr.size),
        train_positives=int(y_tr.sum()),
        val_samples=int(y_va.size),
        val_positives=int(y_va.sum()),
        val_auc=float(aucs[best - 1]) if finite else math.nan,
        val_accuracy_at_0_5=acc,
        best_epoch=best,
        seeds=list(config.seeds),
        validation_seed=int(config.seeds[-1]),
        scenarios=list(config.scenarios),
        elapsed_s=round(time.monotonic() - t0, 1),
        config=asdict(config),
        command=command,
    )
    metrics = Path(out_weights).with_suffix("").with_suffix(".metrics.json")
    metrics.write_text(json.dumps(asdict(report), indent=2) + "\n")
    return report


def parse_seeds(text: str) -> tuple[int, ...]:
    """``1000-1005`` or ``1000,1001,1003`` -> seeds."""
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part[1:]:
                a, b = part.split("-", 1)
                out.extend(range(int(a), int(b) + 1))
            elif part:
                out.append(int(part))
    except ValueError as err:
        raise ConfigError(f"--seeds: cannot read '{text}' (e.g. 1000-1005 or 1000,1002)") from err
    return tuple(out)


__all__ = [
    "TRAIN_SEEDS",
    "Samples",
    "TrainConfig",
    "TrainReport",
    "detections_log",
    "fit",
    "import_csv_from_labels",
    "parse_seeds",
    "samples_from_log",
    "train_discriminator",
]
