"""Training and evaluation of the learned radar models (YOLO detector, 3D-CNN features) from simulated data.

Data (:func:`collect`): frames of :mod:`radlog.models.radar_dataset` reduced to what the models need —
the detector's input tensors and labelled boxes, and the feature model's crops of the labelled boxes
(each exact, plus ``jitter_copies`` randomly shifted / resized copies so that the model sees boxes like a
detector's).  A collection can be cached as ``.npz`` (``cache``) and shared by both trainings.

Evaluation: :func:`average_precision` — AP at IoU >= 0.5 of bird's-eye boxes: each range x azimuth box
(range interval in m x azimuth interval) becomes the x-y bounding box of its polar sector in the radar
frame, for predictions and labels alike; class-agnostic (CFAR has no classes), 11-point-free (exact area
under the interpolated precision-recall curve, VOC 2010+ style).

Training seeds come from :data:`~radlog.models.radar_dataset.TRAIN_SEEDS` (1000-1999), evaluation seeds
from :data:`~radlog.models.radar_dataset.EVAL_SEEDS` (0-99).
"""
# ruff: noqa: N803, N806

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import InputError
from radlog.models.radar_dataset import CLASSES, RadarDataConfig, RadarFrameSample


class Collection(NamedTuple):
    """Model-ready arrays of a set of frames."""

    inputs: npt.NDArray[np.float16]
    """``[F, G, H, W]`` detector inputs."""
    boxes: npt.NDArray[np.int64]
    """``[M, 6]`` labelled boxes (inclusive bins) of all frames."""
    box_frame: npt.NDArray[np.int64]
    """``[M]`` frame of each box."""
    box_class: npt.NDArray[np.int64]
    """``[M]`` class of each box."""
    crops: npt.NDArray[np.float16]
    """``[Q, S, S, S]`` feature-model crops (of labelled boxes, exact and jittered)."""
    crop_scalars: npt.NDArray[np.float32]
    """``[Q, 4]`` their scalars."""
    crop_class: npt.NDArray[np.int64]
    """``[Q]`` their classes."""
    crop_exact: npt.NDArray[np.bool_]
    """``[Q]`` the crop is of the exact labelled box (not a jittered copy)."""
    range_m: npt.NDArray[np.float64]
    """``[K]`` range axis."""
    azimuth_sin: npt.NDArray[np.float64]
    """``[A]`` azimuth axis."""


def _jitter(box: npt.NDArray[np.int64], rng: np.random.Generator, K: int, A: int) -> npt.NDArray[np.int64]:
    r0, r1, a0, a1 = (int(v) for v in box[:4])
    hr, ha = r1 - r0 + 1, a1 - a0 + 1
    s = rng.uniform(0.5, 1.3, 2)
    cr = (r0 + r1) / 2 + rng.normal(0, 0.15) * hr
    ca = (a0 + a1) / 2 + rng.normal(0, 0.15) * ha
    nr, na = max(1.0, hr * s[0]), max(1.0, ha * s[1])
    out = np.array([cr - (nr - 1) / 2, cr + (nr - 1) / 2, ca - (na - 1) / 2, ca + (na - 1) / 2])
    out = np.round(out).astype(np.int64)
    out[:2] = np.clip(out[:2], 0, K - 1)
    out[2:] = np.clip(out[2:], 0, A - 1)
    return out


def collect(
    samples: Iterable[RadarFrameSample], *, jitter_copies: int = 2, seed: int = 0, progress: bool = True
) -> Collection:
    """Reduce frames to detector inputs, boxes and feature crops."""
    import torch

    from radlog.models.radar_features import FeatureGeometry, crop_box
    from radlog.models.radar_yolo import YoloGeometry, yolo_input

    geo, fgeo = YoloGeometry(), FeatureGeometry()
    rng = np.random.default_rng(seed)
    inputs, boxes, bframe, bcls = [], [], [], []
    crops, scal, ccls, exact = [], [], [], []
    axes: tuple[Any, Any] | None = None
    t0 = time.perf_counter()
    for f, s in enumerate(samples):
        geo.check_cube(s.power.shape)
        axes = (s.range_m, s.azimuth_sin)
        inputs.append(yolo_input(s.power, geo).half().numpy())
        boxes.append(s.boxes)
        bframe.append(np.full(len(s.boxes), f, dtype=np.int64))
        bcls.append(s.classes)
        if len(s.boxes):
            K, A, _ = s.power.shape
            p = torch.from_numpy(s.power)
            sets = [(s.boxes[:, :4], True)] + [
                (np.stack([_jitter(b, rng, K, A) for b in s.boxes]), False) for _ in range(jitter_copies)
            ]
            for bb, is_exact in sets:
                c, sc = crop_box(p, bb, s.range_m, s.azimuth_sin, fgeo)
                crops.append(c[:, 0].half().numpy())
                scal.append(sc.numpy())
                ccls.append(s.classes)
                exact.append(np.full(len(bb), is_exact))
        if progress and f % 50 == 0:
            print(
                f"collect: {f + 1} frames, {sum(map(len, boxes))} boxes, {time.perf_counter() - t0:.0f} s",
                file=sys.stderr,
            )
    if axes is None:
        raise InputError("no radar frame to train or evaluate on")
    S = fgeo.crop_size
    return Collection(
        np.stack(inputs),
        np.concatenate(boxes).astype(np.int64).reshape(-1, 6),
        np.concatenate(bframe),
        np.concatenate(bcls).astype(np.int64),
        np.concatenate(crops) if crops else np.zeros((0, S, S, S), np.float16),
        np.concatenate(scal) if scal else np.zeros((0, 4), np.float32),
        np.concatenate(ccls).astype(np.int64) if ccls else np.zeros(0, np.int64),
        np.concatenate(exact) if exact else np.zeros(0, bool),
        np.asarray(axes[0]),
        np.asarray(axes[1]),
    )


def save_collection(path: str | Path, c: Collection) -> None:
    """Cache a collection as an uncompressed .npz."""
    np.savez(path, **c._asdict())


def load_collection(path: str | Path) -> Collection:
    """A cached collection (InputError when the file is not one)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return Collection(**{k: z[k] for k in Collection._fields})
    except (OSError, KeyError, ValueError) as err:
        raise InputError(f"{path}: not a radlog radar training cache ({err})") from err


def simulated_collection(seeds: list[int], data: RadarDataConfig, cache: str | Path | None = None) -> Collection:
    """The collection of simulated ``seeds`` (cached in ``cache`` when given and reused when present)."""
    from radlog.models.radar_dataset import seed_plan, synthesize_samples

    if cache is not None and Path(cache).is_file():
        return load_collection(cache)

    def frames() -> Iterable[RadarFrameSample]:
        for scenario, s in seed_plan(seeds, data):
            yield from synthesize_samples(scenario, s, data)

    c = collect(frames(), seed=seeds[0] if seeds else 0)
    if cache is not None:
        Path(cache).parent.mkdir(parents=True, exist_ok=True)
        save_collection(cache, c)
    return c


def capture_collection(dirs: list[str], frame_stride: int = 4) -> Collection:
    """The collection of labelled capture directories."""
    from radlog.models.radar_dataset import capture_samples

    def frames() -> Iterable[RadarFrameSample]:
        for d in dirs:
            yield from capture_samples(d, frame_stride)

    return collect(frames())


# ----------------------------------------------------------------------------------------------- metrics


def bev_boxes(
    bins: npt.NDArray[np.int64], range_m: npt.NDArray[np.float64], azimuth_sin: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """``[N, 4]`` (x_min, y_min, x_max, y_max) m of the polar sectors of inclusive boxes ``bins [N, >=4]``."""
    b = np.asarray(bins, dtype=np.float64).reshape(-1, np.shape(bins)[-1] if np.ndim(bins) == 2 else 4)
    dr = range_m[1] - range_m[0]
    du = azimuth_sin[1] - azimuth_sin[0]
    r_lo = np.maximum(range_m[0] + (b[:, 0] - 0.5) * dr, 0.0)
    r_hi = range_m[0] + (b[:, 1] + 0.5) * dr
    u_lo = np.clip(azimuth_sin[0] + (b[:, 2] - 0.5) * du, -1, 1)
    u_hi = np.clip(azimuth_sin[0] + (b[:, 3] + 0.5) * du, -1, 1)
    xs = np.stack([r_lo * u_lo, r_lo * u_hi, r_hi * u_lo, r_hi * u_hi], axis=1)
    ys = np.stack([r * np.sqrt(1 - u * u) for r in (r_lo, r_hi) for u in (u_lo, u_hi)], axis=1)
    y_min = ys.min(axis=1)
    y_max = np.where((u_lo <= 0) & (u_hi >= 0), r_hi, ys.max(axis=1))  # the sector crosses boresight
    return np.stack([xs.min(axis=1), y_min, xs.max(axis=1), y_max], axis=1)


def iou_matrix(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``[N, M]`` IoU of axis-aligned boxes ``a [N, 4]``, ``b [M, 4]`` (x_min, y_min, x_max, y_max)."""
    ix = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    iy = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = ix * iy
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    iou: npt.NDArray[np.float64] = inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-12)
    return iou


def average_precision(
    predictions: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]],
    truths: list[npt.NDArray[np.float64]],
    iou_threshold: float = 0.5,
) -> dict[str, float]:
    """AP of per-frame ``(boxes [N, 4], scores [N])`` against per-frame true boxes ``[M, 4]`` (greedy by score).

    Returns ``{"ap", "precision", "recall", "num_true", "num_pred"}`` (precision/recall at all predictions).
    """
    scores, tps = [], []
    n_true = sum(len(t) for t in truths)
    for (boxes, sc), truth in zip(predictions, truths, strict=True):
        order = np.argsort(-sc)
        used = np.zeros(len(truth), dtype=bool)
        iou = iou_matrix(boxes[order], truth) if len(truth) and len(boxes) else np.zeros((len(boxes), len(truth)))
        for k, i in enumerate(order):
            j = int(np.argmax(np.where(used, -1.0, iou[k]))) if len(truth) else -1
            hit = j >= 0 and not used[j] and iou[k, j] >= iou_threshold
            if hit:
                used[j] = True
            scores.append(sc[i])
            tps.append(hit)
    if not scores or n_true == 0:
        return {"ap": 0.0, "precision": 0.0, "recall": 0.0, "num_true": float(n_true), "num_pred": float(len(scores))}
    order = np.argsort(-np.asarray(scores), kind="stable")
    tp = np.asarray(tps)[order].astype(np.float64)
    ctp = np.cumsum(tp)
    prec = ctp / np.arange(1, len(tp) + 1)
    rec = ctp / n_true
    mprec = np.maximum.accumulate(prec[::-1])[::-1]
    r_prev = np.concatenate([[0.0], rec[:-1]])
    ap = float(np.sum((rec - r_prev) * mprec))
    return {"ap": ap, "precision": float(prec[-1]), "recall": float(rec[-1]), "num_true": float(n_true),
            "num_pred": float(len(tp))}  # fmt: skip


# ----------------------------------------------------------------------------------------------- training


@dataclass(frozen=True)
class DetectorTrainConfig:
    """Hyper-parameters of ``radlog train radar-detector``."""

    epochs: int = 12
    """Passes over the training frames."""
    batch_size: int = 16
    """Frames per step."""
    lr: float = 3e-3
    """AdamW peak learning rate (one-cycle cosine schedule)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    seed: int = 0
    """torch / shuffling seed."""
    threads: int = 2
    """torch CPU threads."""
    max_minutes: float = 25.0
    """Time budget (the recipe must finish in 30 minutes on 2 cores): the learning-rate schedule ends at
    whichever comes first, the last epoch or this many minutes."""
    flip_azimuth: bool = True
    """Augment by mirroring azimuth (the array is symmetric)."""
    range_shift: int = 6
    """Augment by shifting each frame by up to this many input rows in range (boxes follow; 0 = off)."""
    offset_span: int = 3
    """The model's centre-offset span in cells (:attr:`~radlog.models.radar_yolo.YoloGeometry.offset_span`)."""
    regression_radius: int = 1
    """Cells around each box's centre cell that also learn its box and class (0: the centre cell only)."""


@dataclass(frozen=True)
class FeatureTrainConfig:
    """Hyper-parameters of ``radlog train radar-features``."""

    epochs: int = 15
    """Passes over the training crops."""
    batch_size: int = 128
    """Crops per step."""
    lr: float = 3e-3
    """AdamW peak learning rate (one-cycle cosine schedule)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    seed: int = 0
    """torch / shuffling seed."""
    threads: int = 2
    """torch CPU threads."""
    max_minutes: float = 20.0
    """Time budget: the learning-rate schedule ends at the last epoch or after this many minutes."""
    hparams: dict[str, int] = field(default_factory=dict)
    """Overrides of FeatureGeometry fields."""


def _set_lr(opt: Any, peak: float, step: int, steps: int, elapsed_s: float, max_s: float) -> float:
    """Set a warm-up + cosine learning rate; progress is the larger of step / steps and elapsed / max time.

    Returns the progress (>= 1: training is over) — a time limit still ends with an annealed rate.
    """
    progress = max(step / max(steps, 1), elapsed_s / max(max_s, 1e-9))
    warm = min(1.0, (step + 1) / 50)
    lr = peak * warm * 0.5 * (1.0 + np.cos(np.pi * min(progress, 1.0)))
    for g in opt.param_groups:
        g["lr"] = max(lr, peak * 1e-3)
    return progress


def _shift_rows(x: Any, rows: int) -> Any:
    """``x [G, H, W]`` moved by ``rows`` along H (positive: farther), filled with the frame's floor (0)."""
    out = x.roll(rows, dims=1)
    if rows > 0:
        out[:, :rows] = 0.0
    else:
        out[:, rows:] = 0.0
    return out


def _shift_boxes(
    boxes: npt.NDArray[np.int64], cls: npt.NDArray[np.int64], bins: int, K: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Boxes moved by ``bins`` range bins; those whose centre leaves ``[0, K)`` are dropped, the rest clipped."""
    out = boxes.copy()
    out[:, :2] += bins
    centre = (out[:, 0] + out[:, 1]) / 2
    keep = (centre >= 0) & (centre < K)
    out[:, :2] = np.clip(out[:, :2], 0, K - 1)
    return out[keep], cls[keep]


def _flip_boxes(boxes: npt.NDArray[np.int64], A: int) -> npt.NDArray[np.int64]:
    out = boxes.copy()
    out[:, 2], out[:, 3] = A - 1 - boxes[:, 3], A - 1 - boxes[:, 2]
    return out


def train_detector(train: Collection, cfg: DetectorTrainConfig, log: Any = None) -> tuple[Any, dict[str, Any]]:
    """Train the YOLO detector; returns ``(model, history)``."""
    import torch

    from radlog.models.radar_yolo import RadarYoloNet, YoloGeometry, encode_targets, yolo_loss

    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    geo = YoloGeometry(offset_span=cfg.offset_span)
    model = RadarYoloNet(geo)
    F = train.inputs.shape[0]
    A = geo.azimuth_bins
    per_frame = [np.flatnonzero(train.box_frame == f) for f in range(F)]
    K = geo.range_bins
    steps = cfg.epochs * max(F // cfg.batch_size, 1)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    rng = np.random.default_rng(cfg.seed)
    t0 = time.perf_counter()
    history: dict[str, Any] = {"loss": [], "steps": 0}
    step = 0
    model.train()
    progress = 0.0
    for epoch in range(cfg.epochs):
        order = rng.permutation(F)
        losses = []
        for s in range(0, F - cfg.batch_size + 1, cfg.batch_size):
            idx = order[s : s + cfg.batch_size]
            x = torch.from_numpy(train.inputs[idx].astype(np.float32))
            tg = []
            for k, i in enumerate(idx):
                boxes, cls = train.boxes[per_frame[i]], train.box_class[per_frame[i]]
                if cfg.flip_azimuth and rng.random() < 0.5:
                    x[k] = x[k].flip(-1)
                    boxes = _flip_boxes(boxes, A)
                shift = int(rng.integers(-cfg.range_shift, cfg.range_shift + 1)) if cfg.range_shift else 0
                if shift:
                    x[k] = _shift_rows(x[k], shift)
                    boxes, cls = _shift_boxes(boxes, cls, shift * geo.range_pool, K)
                tg.append(encode_targets(boxes, cls, geo, cfg.regression_radius))
            loss, _ = yolo_loss(model(x), tg, geo)
            opt.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            progress = _set_lr(opt, cfg.lr, step, steps, time.perf_counter() - t0, cfg.max_minutes * 60)
            opt.step()
            step += 1
            if progress >= 1.0:
                break
            losses.append(float(loss.detach()))
        history["loss"].append(float(np.mean(losses)) if losses else float("nan"))
        minutes = (time.perf_counter() - t0) / 60
        if log is not None:
            log(f"radar-detector: epoch {epoch + 1}/{cfg.epochs} loss {history['loss'][-1]:.4f} ({minutes:.1f} min)")
        if progress >= 1.0:
            break
    history["steps"] = step
    history["train_minutes"] = (time.perf_counter() - t0) / 60
    return model.eval(), history


def evaluate_detector(model: Any, c: Collection, threshold: float = 0.05) -> dict[str, Any]:
    """AP@0.5 of bird's-eye boxes (class-agnostic) and class accuracy of matched boxes on a collection."""
    import torch

    from radlog.models.radar_yolo import decode_boxes

    geo = model.geo
    preds, truths, cls_hits, cls_total = [], [], 0, 0
    with torch.inference_mode():
        for s in range(0, c.inputs.shape[0], 32):
            out = model(torch.from_numpy(c.inputs[s : s + 32].astype(np.float32)))
            for k, d in enumerate(decode_boxes(out, geo, threshold)):
                f = s + k
                ix = np.flatnonzero(c.box_frame == f)
                pb = bev_boxes(d.inclusive_bins(geo), c.range_m, c.azimuth_sin)
                tb = bev_boxes(c.boxes[ix], c.range_m, c.azimuth_sin)
                preds.append((pb, d.score))
                truths.append(tb)
                if len(ix) and len(pb):
                    iou = iou_matrix(tb, pb)
                    for t in range(len(ix)):
                        j = int(np.argmax(iou[t]))
                        if iou[t, j] >= 0.5:
                            cls_total += 1
                            cls_hits += int(d.cls[j] == c.box_class[ix[t]])
    res = average_precision(preds, truths, 0.5)
    res["class_accuracy_matched"] = cls_hits / cls_total if cls_total else 0.0
    res["frames"] = float(c.inputs.shape[0])
    return res


def train_features(train: Collection, cfg: FeatureTrainConfig, log: Any = None) -> tuple[Any, dict[str, Any]]:
    """Train the 3D-CNN feature model; returns ``(model, history)``."""
    import torch

    from radlog.models.radar_features import FeatureGeometry, RadarFeatureNet

    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    geo = FeatureGeometry(**cfg.hparams)
    model = RadarFeatureNet(geo)
    Q = train.crops.shape[0]
    if Q == 0:
        raise InputError("no labelled object to train the radar features on")
    counts = np.bincount(train.crop_class, minlength=len(CLASSES)).astype(np.float64)
    weight = torch.tensor(counts.sum() / np.maximum(counts, 1) / len(CLASSES), dtype=torch.float32)
    steps = cfg.epochs * max(Q // cfg.batch_size, 1)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    rng = np.random.default_rng(cfg.seed)
    t0 = time.perf_counter()
    history: dict[str, Any] = {"loss": []}
    step = 0
    model.train()
    progress = 0.0
    for epoch in range(cfg.epochs):
        order = rng.permutation(Q)
        losses = []
        for s in range(0, Q - cfg.batch_size + 1, cfg.batch_size):
            idx = np.sort(order[s : s + cfg.batch_size])
            x = torch.from_numpy(train.crops[idx].astype(np.float32))[:, None]
            flip = torch.from_numpy(rng.random(len(idx)) < 0.5)
            x[flip] = x[flip].flip(3)  # mirror azimuth
            _, logits = model(x, torch.from_numpy(train.crop_scalars[idx]))
            loss = torch.nn.functional.cross_entropy(logits, torch.from_numpy(train.crop_class[idx]), weight=weight)
            opt.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            progress = _set_lr(opt, cfg.lr, step, steps, time.perf_counter() - t0, cfg.max_minutes * 60)
            opt.step()
            step += 1
            if progress >= 1.0:
                break
            losses.append(float(loss.detach()))
        history["loss"].append(float(np.mean(losses)) if losses else float("nan"))
        minutes = (time.perf_counter() - t0) / 60
        if log is not None:
            log(f"radar-features: epoch {epoch + 1}/{cfg.epochs} loss {history['loss'][-1]:.4f} ({minutes:.1f} min)")
        if progress >= 1.0:
            break
    history["steps"] = step
    history["train_minutes"] = (time.perf_counter() - t0) / 60
    return model.eval(), history


def evaluate_features(model: Any, c: Collection, exact_only: bool = True) -> dict[str, Any]:
    """Classification accuracy (overall and per class) of the feature model on a collection's crops."""
    import torch

    sel = np.flatnonzero(c.crop_exact) if exact_only else np.arange(len(c.crop_class))
    if sel.size == 0:
        return {"accuracy": 0.0, "num": 0.0}
    preds = []
    with torch.inference_mode():
        for s in range(0, sel.size, 512):
            ix = sel[s : s + 512]
            _, logits = model(
                torch.from_numpy(c.crops[ix].astype(np.float32))[:, None], torch.from_numpy(c.crop_scalars[ix])
            )
            preds.append(logits.argmax(1).numpy())
    pred = np.concatenate(preds)
    truth = c.crop_class[sel]
    res: dict[str, Any] = {"accuracy": float(np.mean(pred == truth)), "num": float(sel.size)}
    for k, name in enumerate(CLASSES):
        m = truth == k
        res[f"accuracy_{name}"] = float(np.mean(pred[m] == k)) if m.any() else float("nan")
        res[f"num_{name}"] = float(m.sum())
    return res


def config_dict(cfg: Any) -> dict[str, Any]:
    """A dataclass as a JSON-able dict."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(cfg).items()}


# ----------------------------------------------------------------------------------------------- commands


def _log(quiet: bool) -> Any:
    return None if quiet else (lambda line: print(line, file=sys.stderr))


def _collections(
    logs: list[str] | None, seeds: str | None, eval_seeds: str, seconds: float, cache_dir: str | None
) -> tuple[Collection, Collection, dict[str, Any]]:
    from radlog.models.radar_dataset import EVAL_SEEDS, parse_seed_range

    if bool(logs) == bool(seeds):
        raise InputError("give either --logs CAPTURE_DIR... or --seeds A-B (training seeds, e.g. 1000-1023)")
    ev = parse_seed_range(eval_seeds)
    data = RadarDataConfig(seconds=seconds)
    eval_data = RadarDataConfig(scenarios=("street",), seconds=seconds)
    cache = Path(cache_dir) if cache_dir else None
    info: dict[str, Any] = {"data": config_dict(data), "eval_seeds": eval_seeds, "eval_scenario": "street"}
    if seeds:
        tr = parse_seed_range(seeds)
        overlap = sorted(set(tr) & set(ev))
        if overlap:
            raise InputError(f"--seeds {seeds} overlaps the evaluation seeds {eval_seeds} (e.g. {overlap[0]})")
        if any(s in EVAL_SEEDS for s in tr):
            raise InputError(f"--seeds {seeds}: seeds 0-99 are reserved for evaluation (use 1000-1999)")
        name = f"train-{seeds}-{seconds:g}s.npz"
        train = simulated_collection(tr, data, cache / name if cache else None)
        info["train_seeds"] = seeds
    else:
        train = capture_collection(list(logs or []))
        info["train_logs"] = [str(x) for x in logs or []]
    ename = f"eval-street-{eval_seeds}-{seconds:g}s.npz"
    evalc = simulated_collection(ev, eval_data, cache / ename if cache else None)
    info["train_frames"], info["train_boxes"] = int(train.inputs.shape[0]), int(train.boxes.shape[0])
    info["eval_frames"], info["eval_boxes"] = int(evalc.inputs.shape[0]), int(evalc.boxes.shape[0])
    return train, evalc, info


def _save_run(
    out: str | Path,
    arch: str,
    cfg: Any,
    model: Any,
    history: Any,
    evals: dict[str, Any],
    *,
    command: str,
    t0: float,
    info: dict[str, Any],
) -> dict[str, Any]:
    """Write a trained model's weights and its ``.metrics.json`` (training config, history, held-out metrics)."""
    from radlog.models.radar_weights import save_weights, write_metrics

    metrics = {
        "arch": arch,
        "train": config_dict(cfg),
        "history": history,
        **evals,
        "command": command,
        "wall_minutes": (time.perf_counter() - t0) / 60,
        **info,
    }
    save_weights(out, arch, config_dict(model.geo), model.state_dict())
    write_metrics(out, metrics)
    return metrics


def run_detector_training(
    out: str | Path,
    *,
    logs: list[str] | None = None,
    seeds: str | None = None,
    eval_seeds: str = "0-3",
    seconds: float = 10.0,
    cache_dir: str | None = None,
    cfg: DetectorTrainConfig | None = None,
    command: str = "",
    quiet: bool = False,
) -> dict[str, Any]:
    """``radlog train radar-detector``: train, evaluate on held-out street seeds, write weights + metrics."""
    from radlog.models.radar_yolo import ARCH

    cfg = cfg or DetectorTrainConfig()
    t0 = time.perf_counter()
    train, evalc, info = _collections(logs, seeds, eval_seeds, seconds, cache_dir)
    model, hist = train_detector(train, cfg, _log(quiet))
    evals = {"eval": evaluate_detector(model, evalc)}
    return _save_run(out, ARCH, cfg, model, hist, evals, command=command, t0=t0, info=info)


def run_features_training(
    out: str | Path,
    *,
    logs: list[str] | None = None,
    seeds: str | None = None,
    eval_seeds: str = "0-3",
    seconds: float = 10.0,
    cache_dir: str | None = None,
    cfg: FeatureTrainConfig | None = None,
    command: str = "",
    quiet: bool = False,
) -> dict[str, Any]:
    """``radlog train radar-features``: train, evaluate on held-out street seeds, write weights + metrics."""
    from radlog.models.radar_features import ARCH

    cfg = cfg or FeatureTrainConfig()
    t0 = time.perf_counter()
    train, evalc, info = _collections(logs, seeds, eval_seeds, seconds, cache_dir)
    model, hist = train_features(train, cfg, _log(quiet))
    evals = {
        "eval": evaluate_features(model, evalc, exact_only=True),
        "eval_jittered_boxes": evaluate_features(model, evalc, exact_only=False),
    }
    return _save_run(out, ARCH, cfg, model, hist, evals, command=command, t0=t0, info=info)


__all__ = [
    "Collection",
    "DetectorTrainConfig",
    "FeatureTrainConfig",
    "average_precision",
    "bev_boxes",
    "capture_collection",
    "collect",
    "config_dict",
    "evaluate_detector",
    "evaluate_features",
    "iou_matrix",
    "load_collection",
    "run_detector_training",
    "run_features_training",
    "save_collection",
    "simulated_collection",
    "train_detector",
    "train_features",
]
