"""A learned, detector-independent image embedding of a detection's crop: ``crop-cnn-v1``.

The crop of a box (clipped to the image, resized to ``CROP_PX x CROP_PX`` = 64 x 64 BGR) goes through a small
CNN (four stride-2 3x3 conv + BatchNorm + ReLU blocks, channels 16-32-64-64, global average pooling, a linear
layer) to a ``EMBEDDING_DIM`` = 64 vector, L2-normalised.  It depends only on the image and the box, never on
which detector drew the box, so builtin, ONNX and imported detections all get the same kind of embedding.

Training (:func:`train_embedding`) on simulated object crops (:func:`radlog.models.camera_train.render_dataset`):
a class head (car, person, cyclist; cross-entropy) and a metric loss on object identity (batch-hard triplet
loss on cosine distance, batches of P identities x K crops from different frames), so the same object in two
frames lies closer than two different objects.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from radlog.errors import InputError

if TYPE_CHECKING:
    import torch

#: Name recorded in ImageDetections.embedding_name.
IMAGE_EMBEDDING_NAME = "crop-cnn-v1"
#: Length of the embedding.
EMBEDDING_DIM = 64
#: Side of the crop the network sees (px).
CROP_PX = 64
#: Architecture tag stored with the weights.
EMBEDDING_ARCH = "crop-cnn-v1"
#: Classes of the class head.
EMBEDDING_CLASSES: tuple[str, ...] = ("car", "person", "cyclist")
#: The weights shipped with radlog.
EMBEDDING_WEIGHTS = Path(__file__).resolve().parent / "weights" / "image_embedding.pt"


def _build(num_classes: int = len(EMBEDDING_CLASSES)) -> torch.nn.Module:
    import torch
    from torch import nn

    def cbr(ci: int, co: int) -> nn.Sequential:
        return nn.Sequential(nn.Conv2d(ci, co, 3, 2, 1, bias=False), nn.BatchNorm2d(co), nn.ReLU(inplace=True))

    class _Embed(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.features = nn.Sequential(cbr(3, 16), cbr(16, 32), cbr(32, 64), cbr(64, 64))
            self.proj = nn.Linear(64, EMBEDDING_DIM)
            self.cls = nn.Linear(EMBEDDING_DIM, num_classes)

        def embed(self, x: torch.Tensor) -> torch.Tensor:
            f = self.features(x).mean(dim=(2, 3))
            return torch.nn.functional.normalize(self.proj(f), dim=1)

        def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            e = self.embed(x)
            return e, self.cls(e * 8.0)

    return _Embed()


def create_embedding_net() -> torch.nn.Module:
    """A fresh embedding network (random weights)."""
    return _build()


def load_embedding_net(path: str | os.PathLike[str] | None = None) -> torch.nn.Module:
    """The embedding network of a weights file (default: the shipped one), eval mode.

    Raises:
        InputError: a missing or unreadable file, or weights of another architecture.
    """
    import torch

    p = Path(path) if path is not None else EMBEDDING_WEIGHTS
    if not p.is_file():
        raise InputError(f"{p}: no such image embedding weights file")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as err:
        raise InputError(f"{p}: not a torch weights file ({type(err).__name__})") from err
    if not isinstance(ckpt, dict) or ckpt.get("arch") != EMBEDDING_ARCH or "state_dict" not in ckpt:
        raise InputError(f"{p}: weights of another architecture (want {EMBEDDING_ARCH!r})")
    net = _build()
    try:
        net.load_state_dict(ckpt["state_dict"])
    except RuntimeError as err:
        raise InputError(f"{p}: weights of another architecture ({str(err).splitlines()[0][:160]})") from err
    net.eval()
    return net


def crops_tensor(crops_bgr: npt.NDArray[np.uint8]) -> torch.Tensor:
    """``[K, 3, CROP_PX, CROP_PX]`` float in [0, 1] from ``[K, CROP_PX, CROP_PX, 3]`` uint8 crops (contiguous;
    :func:`~radlog.models.inference.nhwc_images_tensor` gives the channels-last form)."""
    from radlog.models.inference import nhwc_images_tensor

    a = np.asarray(crops_bgr, dtype=np.uint8).reshape(-1, CROP_PX, CROP_PX, 3)
    return nhwc_images_tensor(a).contiguous()


class ImageEmbedder:
    """Embeds the crops of boxes in one image with the ``crop-cnn-v1`` network."""

    name = IMAGE_EMBEDDING_NAME

    def __init__(self, weights: str | os.PathLike[str] | None = None, threads: int = 1) -> None:
        import torch

        from radlog.models.inference import for_cpu_inference

        self.net = for_cpu_inference(load_embedding_net(weights))
        torch.set_num_threads(max(1, threads))

    def embed(self, image_bgr: npt.NDArray[np.uint8], boxes_px: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """``[K, EMBEDDING_DIM]`` unit vectors of the boxes ``[K, 4]`` (x_min, y_min, x_max, y_max; image px).

        A box with no pixels in the image gets a zero vector.
        """
        return self.embed_many([(image_bgr, boxes_px)])[0]

    def embed_many(
        self, images: Sequence[tuple[npt.NDArray[np.uint8], npt.ArrayLike]]
    ) -> list[npt.NDArray[np.float32]]:
        """:meth:`embed` of several images' boxes, ``(image_bgr, boxes_px)`` each, with the network run once on
        all the crops (each crop's vector is the same as alone: :mod:`radlog.models.inference`)."""
        import torch

        from radlog.models.camera_train import crop_box
        from radlog.models.inference import nhwc_images_tensor

        boxes = [np.asarray(b, dtype=np.float64).reshape(-1, 4) for _, b in images]
        counts = [len(b) for b in boxes]
        if sum(counts) == 0:
            return [np.zeros((0, EMBEDDING_DIM), dtype=np.float32) for _ in images]
        crops = np.stack(
            [crop_box(img, box, CROP_PX) for (img, _), bs in zip(images, boxes, strict=True) for box in bs]
        )
        with torch.inference_mode():
            x = nhwc_images_tensor(crops)
            e: npt.NDArray[np.float32] = self.net.embed(x).numpy().astype(np.float32)  # type: ignore[operator]
        e[~crops.reshape(len(crops), -1).any(axis=1)] = 0.0
        return np.split(e, np.cumsum(counts)[:-1])


# ----------------------------------------------------------------------------------------------- training


@dataclass(frozen=True)
class EmbeddingTrainConfig:
    """Optimisation of the crop embedding."""

    steps: int = 1500
    """Optimiser steps."""
    identities_per_batch: int = 24
    """P: identities per batch."""
    crops_per_identity: int = 4
    """K: crops of each identity per batch (from different frames where it has them)."""
    lr: float = 3e-3
    """Peak AdamW learning rate (cosine decay)."""
    weight_decay: float = 5e-4
    """AdamW weight decay."""
    margin: float = 0.3
    """Triplet margin (cosine distance)."""
    class_weight: float = 0.5
    """Weight of the class cross-entropy against the triplet loss."""
    seed: int = 0
    """Seed of the weights, the batches and the augmentation."""
    threads: int = 1
    """torch CPU threads."""


def _augment_crops(x: npt.NDArray[np.uint8], rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    out = x.astype(np.float32)
    n = len(out)
    flip = rng.random(n) < 0.5
    out[flip] = out[flip, :, ::-1]
    gain = rng.uniform(0.8, 1.2, (n, 1, 1, 1))
    bias = rng.uniform(-12, 12, (n, 1, 1, 1))
    shift = rng.integers(-4, 5, (n, 2))
    out = np.clip(out * gain + bias, 0, 255)
    for i in range(n):  # small translations: boxes of different detectors do not align exactly
        out[i] = np.roll(out[i], tuple(int(s) for s in shift[i]), axis=(0, 1))
    return out.astype(np.uint8)


def train_embedding(
    crops: npt.NDArray[np.uint8],
    identity: npt.NDArray[np.int64],
    classes: npt.NDArray[np.int64],
    cfg: EmbeddingTrainConfig,
    *,
    log: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Train a fresh embedding network; returns ``(checkpoint, history)``."""
    import torch
    import torch.nn.functional as F  # noqa: N812

    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    ids, inverse = np.unique(identity, return_inverse=True)
    members = [np.flatnonzero(inverse == k) for k in range(len(ids))]
    usable = np.array([k for k, m in enumerate(members) if len(m) >= 2])
    if len(usable) < 2:
        raise InputError("image embedding training: fewer than 2 objects seen in 2 or more crops")
    net = _build()
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    hist: list[dict[str, float]] = []
    t0 = time.time()
    net.train()
    run = {"triplet": 0.0, "ce": 0.0}
    for step in range(cfg.steps):
        q = step / max(1, cfg.steps)
        for g in opt.param_groups:
            g["lr"] = cfg.lr * min(1.0, (step + 1) / 50) * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * q)))
        pick = rng.choice(usable, size=min(cfg.identities_per_batch, len(usable)), replace=False)
        idx = np.concatenate(
            [
                rng.choice(members[k], size=cfg.crops_per_identity, replace=len(members[k]) < cfg.crops_per_identity)
                for k in pick
            ]
        )
        lab = torch.from_numpy(np.repeat(np.arange(len(pick)), cfg.crops_per_identity))
        x = crops_tensor(_augment_crops(crops[idx], rng))
        emb, logits = net(x)
        dist = 1.0 - emb @ emb.T
        same = lab[:, None] == lab[None, :]
        hardest_pos = (dist * same.float()).max(dim=1).values
        hardest_neg = (dist + same.float() * 4.0).min(dim=1).values
        triplet = F.relu(hardest_pos - hardest_neg + cfg.margin).mean()
        ce = F.cross_entropy(logits, torch.from_numpy(classes[idx]))
        loss = triplet + cfg.class_weight * ce
        opt.zero_grad(set_to_none=True)
        loss.backward()  # type: ignore[no-untyped-call]
        opt.step()
        run["triplet"] += float(triplet.detach())
        run["ce"] += float(ce.detach())
        if (step + 1) % 100 == 0 or step + 1 == cfg.steps:
            k = (step % 100) + 1
            rec = {"step": step + 1, "triplet": run["triplet"] / k, "ce": run["ce"] / k, "wall_s": time.time() - t0}
            hist.append(rec)
            run = {"triplet": 0.0, "ce": 0.0}
            if log:
                log(
                    f"step {step + 1}/{cfg.steps}: triplet {rec['triplet']:.3f} ce {rec['ce']:.3f} "
                    f"{rec['wall_s']:.0f} s"
                )
    net.eval()
    ckpt = {
        "arch": EMBEDDING_ARCH,
        "classes": list(EMBEDDING_CLASSES),
        "dim": EMBEDDING_DIM,
        "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()},
    }
    return ckpt, {"history": hist, "train_config": asdict(cfg)}


def evaluate_embedding(
    net: torch.nn.Module, crops: npt.NDArray[np.uint8], identity: npt.NDArray[np.int64], classes: npt.NDArray[np.int64]
) -> dict[str, float]:
    """Same-object retrieval and class accuracy on held-out crops.

    ``top1_same_object``: for each crop whose object has other crops, whether its nearest other crop (cosine,
    among all crops of the same world-seeded set) shows the same object; ``pair_auc``: probability that a
    same-object pair is closer than a different-object pair; ``class_accuracy`` of the class head.
    """
    import torch

    with torch.inference_mode():
        embs, logits = [], []
        for i in range(0, len(crops), 256):
            e, lg = net(crops_tensor(crops[i : i + 256]))
            embs.append(e.numpy())
            logits.append(lg.numpy())
    e = np.concatenate(embs)
    pred = np.concatenate(logits).argmax(axis=1)
    sim = e @ e.T
    np.fill_diagonal(sim, -np.inf)
    same = identity[:, None] == identity[None, :]
    has_other = same.sum(axis=1) > 1
    top1 = float(np.mean(same[np.arange(len(e)), sim.argmax(axis=1)][has_other])) if has_other.any() else 0.0
    iu = np.triu_indices(len(e), 1)
    s_pairs, is_same = sim[iu], same[iu]
    pos, neg = s_pairs[is_same], s_pairs[~is_same]
    rng = np.random.default_rng(0)
    if len(pos) and len(neg):
        pp = rng.choice(pos, 20000)
        nn_ = rng.choice(neg, 20000)
        auc = float(np.mean(pp > nn_) + 0.5 * np.mean(pp == nn_))
    else:
        auc = 0.0
    return {
        "top1_same_object": top1,
        "pair_auc": auc,
        "class_accuracy": float(np.mean(pred == classes)),
        "crops": len(e),
    }


__all__ = [
    "EMBEDDING_ARCH",
    "EMBEDDING_CLASSES",
    "EMBEDDING_DIM",
    "EMBEDDING_WEIGHTS",
    "IMAGE_EMBEDDING_NAME",
    "EmbeddingTrainConfig",
    "ImageEmbedder",
    "create_embedding_net",
    "crops_tensor",
    "evaluate_embedding",
    "load_embedding_net",
    "train_embedding",
]
