"""The common-feature discriminator: P(radar detection i and image box j are the same object).

A small MLP over, for each (detection, box) pair,

* the radar detection's embedding (its meaning named by ``RadarDetections.embedding_name``, e.g.
  ``cfar-stats-v1``) and the box's image embedding (``ImageDetections.embedding_name``, e.g.
  ``crop-hist-hog-v1``) — one trained model per embedding pair; the pair is recorded in the weights and in the
  metrics file, and a log with other embeddings is refused (:class:`~radlog.errors.ConfigError`);
* cues that need no extrinsic (:data:`CUE_NAMES`, :func:`pair_cues`): range against box size for the box's
  class (a car at range r is ``fy * 1.5 m / r`` px tall), radial velocity against the box's scale rate (an
  object receding at ``v_r`` shrinks at ``d ln h / dt = -v_r / r``), class agreement, the box class.
  Every cue is independent of the image resolution (a box's size enters as an angle, over ``fx`` or ``fy``).
  The weights record the cue names they were trained on (``meta["cues"]``), and a model of other cues is refused.

Inputs are standardised with the training set's mean and standard deviation (buffers of the module).
Weights: ``radlog/models/weights/discriminator.pt`` (``torch.load(..., weights_only=True)``: a dict with
``state_dict`` and ``meta``), metrics and recipe in ``discriminator.metrics.json``.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import torch
from torch import nn

from radlog.calib.matching import class_extent_m
from radlog.errors import ConfigError, InputError

FloatArray = npt.NDArray[np.float64]

#: The shipped weights.
DEFAULT_WEIGHTS = Path(__file__).parent / "weights" / "discriminator.pt"

#: Box classes with a one-hot cue.
CUE_CLASSES: tuple[str, ...] = ("car", "person", "cyclist")

#: The extrinsic-free cues of one pair, in order.
CUE_NAMES: tuple[str, ...] = (
    "log(box height * range / (fy * class height))",
    "log(box width * range / (fx * class mean horizontal extent))",
    "box log-height rate + radial velocity / range (1/s; ~0 for a true pair)",
    "box rate known (track age >= 3 images)",
    "radial velocity (m/s, clipped to +-15)",
    "box log-height rate (1/s, clipped to +-5)",
    "class agreement (1 same, 0 different, 0.5 radar unclassified)",
    *(f"box class is {c}" for c in CUE_CLASSES),
    "log range (m)",
    "log box angular height (box height / fy)",
)

#: The cues of weights older than ``meta["cues"]``: the box height in px, tied to the training resolution.
LEGACY_CUE_NAMES: tuple[str, ...] = (*CUE_NAMES[:-1], "log box height (px)")


class RadarSide(NamedTuple):
    """The radar detections of one frame (``N`` of them)."""

    embedding: FloatArray
    """``[N, Dr]`` embeddings."""
    range_m: FloatArray
    """``[N]`` range (m)."""
    radial_velocity_mps: FloatArray
    """``[N]`` radial velocity (m/s, positive receding)."""
    class_name: tuple[str, ...]
    """``N`` class names ("unknown" when the radar detector does not classify)."""


class ImageSide(NamedTuple):
    """The boxes of one image (``M`` of them) with their track rates."""

    embedding: FloatArray
    """``[M, Di]`` embeddings."""
    boxes_px: FloatArray
    """``[M, 4]`` (x_min, y_min, x_max, y_max) px."""
    class_name: tuple[str, ...]
    """``M`` class names."""
    log_height_rate: FloatArray
    """``[M]`` d ln(height)/dt (1/s) from the box track."""
    track_age: npt.NDArray[np.int64]
    """``[M]`` images the box's track has been seen in."""


def pair_cues(radar: RadarSide, image: ImageSide, fx_px: float, fy_px: float) -> FloatArray:
    """The cues :data:`CUE_NAMES` of every pair: ``[N, M, len(CUE_NAMES)]``."""
    n, m = radar.range_m.shape[0], image.boxes_px.shape[0]
    rng = np.maximum(np.asarray(radar.range_m, dtype=np.float64), 0.3)
    vr = np.asarray(radar.radial_velocity_mps, dtype=np.float64)
    b = np.asarray(image.boxes_px, dtype=np.float64).reshape(-1, 4)
    h = np.maximum(b[:, 3] - b[:, 1], 1.0)
    w = np.maximum(b[:, 2] - b[:, 0], 1.0)
    ext = np.array([class_extent_m(c) for c in image.class_name]).reshape(-1, 3)
    cls_h = ext[:, 2]
    cls_w = 0.5 * (ext[:, 0] + ext[:, 1])
    out = np.zeros((n, m, len(CUE_NAMES)))
    out[..., 0] = np.log(h[None, :] * rng[:, None] / (fy_px * cls_h[None, :]))
    out[..., 1] = np.log(w[None, :] * rng[:, None] / (fx_px * cls_w[None, :]))
    rate = np.clip(np.asarray(image.log_height_rate, dtype=np.float64), -5.0, 5.0)
    known = (np.asarray(image.track_age) >= 3).astype(np.float64)
    out[..., 2] = np.clip(rate[None, :] + vr[:, None] / rng[:, None], -5.0, 5.0) * known[None, :]
    out[..., 3] = known[None, :]
    out[..., 4] = np.clip(vr, -15.0, 15.0)[:, None]
    out[..., 5] = (rate * known)[None, :]
    rc = np.asarray(radar.class_name, dtype=object).reshape(-1, 1)
    ic = np.asarray(image.class_name, dtype=object).reshape(1, -1)
    agree = np.where(rc == ic, 1.0, 0.0)
    out[..., 6] = np.where(np.isin(rc, ("unknown", "")), 0.5, agree)
    for k, c in enumerate(CUE_CLASSES):
        out[..., 7 + k] = np.asarray([x == c for x in image.class_name], dtype=np.float64)[None, :]
    k0 = 7 + len(CUE_CLASSES)
    out[..., k0] = np.log(rng)[:, None]
    out[..., k0 + 1] = np.log(h / fy_px)[None, :]
    return out


def pair_features(radar: RadarSide, image: ImageSide, fx_px: float, fy_px: float) -> FloatArray:
    """The discriminator's input of every pair: ``[N, M, Dr + Di + len(CUE_NAMES)]``."""
    n, m = radar.range_m.shape[0], image.boxes_px.shape[0]
    er = np.asarray(radar.embedding, dtype=np.float64).reshape(n, -1)
    ei = np.asarray(image.embedding, dtype=np.float64).reshape(m, -1)
    cues = pair_cues(radar, image, fx_px, fy_px)
    return np.concatenate(
        [
            np.broadcast_to(er[:, None, :], (n, m, er.shape[1])),
            np.broadcast_to(ei[None, :, :], (n, m, ei.shape[1])),
            cues,
        ],
        axis=-1,
    )


class DiscriminatorNet(nn.Module):
    """MLP ``[B, F] -> [B]`` logits, with input standardisation buffers."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, num_features: int, hidden: tuple[int, ...] = (64, 32)) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(num_features))
        self.register_buffer("std", torch.ones(num_features))
        layers: list[nn.Module] = []
        width = num_features
        for hdim in hidden:
            layers += [nn.Linear(width, hdim), nn.ReLU()]
            width = hdim
        layers.append(nn.Linear(width, 1))
        self.body = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits of ``x [B, F]``."""
        out: torch.Tensor = self.body((x - self.mean) / self.std)
        return out.squeeze(-1)


#: The radar detectors a discriminator (or a point model) is trained on, which :meth:`Discriminator.check_detector`
#: tells apart (the detect stage's cube detectors).
TRAINABLE_RADAR_DETECTORS: tuple[str, ...] = ("cfar", "yolo")


def check_trainable_radar_detector(name: str) -> None:
    """Raise :class:`ConfigError` when ``name`` is not one of :data:`TRAINABLE_RADAR_DETECTORS`."""
    if name not in TRAINABLE_RADAR_DETECTORS:
        raise ConfigError(f"--radar-detector must be one of {', '.join(TRAINABLE_RADAR_DETECTORS)}, got '{name}'")


def detector_family(detector_name: str) -> str:
    """The ``--radar-detector`` value behind a RadarDetections ``detector`` name: ``cfar-ca`` -> ``cfar``,
    ``yolo-rad-v1`` -> ``yolo``, ``cluster-dbscan`` -> ``cluster``; empty for an empty name."""
    if not detector_name:
        return ""
    if detector_name.startswith("cfar"):
        return "cfar"
    if "yolo" in detector_name:
        return "yolo"
    return detector_name.split("-", 1)[0]


class Discriminator:
    """A trained :class:`DiscriminatorNet` for one (radar embedding, image embedding) pair."""

    def __init__(self, net: DiscriminatorNet, meta: dict[str, Any]) -> None:
        self.net = net.eval()
        self.meta = meta
        self.radar_detector: str = str(meta.get("radar_detector", "cfar"))
        """The radar detector whose objects it was trained to pair (weights older than the field: cfar)."""
        self.radar_embedding: str = meta["radar_embedding"]
        self.image_embedding: str = meta["image_embedding"]
        self.radar_dim: int = int(meta["radar_dim"])
        self.image_dim: int = int(meta["image_dim"])
        self.num_features: int = int(meta["num_features"])
        self.cues: tuple[str, ...] = tuple(str(c) for c in meta["cues"]) if "cues" in meta else LEGACY_CUE_NAMES
        """The cue names it was trained on (:data:`LEGACY_CUE_NAMES` for weights older than the field)."""

    def check(self, radar_embedding: str, radar_dim: int, image_embedding: str, image_dim: int, source: str) -> None:
        """Raise :class:`ConfigError` when the log's embeddings are not those the model was trained on."""
        if (radar_embedding, image_embedding) != (self.radar_embedding, self.image_embedding):
            raise ConfigError(
                f"{source}: the discriminator was trained on embeddings {self.radar_embedding} + "
                f"{self.image_embedding}, the log has {radar_embedding or '(none)'} + {image_embedding or '(none)'}; "
                "train one with `radlog train discriminator`"
            )
        if (radar_dim, image_dim) != (self.radar_dim, self.image_dim):
            raise ConfigError(
                f"{source}: embedding sizes {radar_dim} + {image_dim} differ from the discriminator's "
                f"{self.radar_dim} + {self.image_dim}"
            )
        cues = self.num_features - self.radar_dim - self.image_dim
        if self.cues != CUE_NAMES or cues != len(CUE_NAMES):
            raise ConfigError(
                f"{source}: the discriminator was trained on {cues} pair cues, this radlog computes "
                f"{len(CUE_NAMES)} others ({', '.join(CUE_NAMES[-3:])}, …); train one with `radlog train discriminator`"
            )

    def check_detector(self, detector_name: str, source: str) -> None:
        """Raise :class:`ConfigError` when a log's radar detections (their ``detector`` field) come from another
        detector than the one the model was trained to pair.  Only the cube detectors it can be trained on (cfar,
        yolo) are told apart; other names (an empty one, a test log's) pass."""
        family = detector_family(detector_name)
        if family in TRAINABLE_RADAR_DETECTORS and family != self.radar_detector:
            raise ConfigError(
                f"{source}: the discriminator was trained to pair {self.radar_detector} detections, the log has "
                f"{detector_name} ones; run radlog detect --radar-detector {self.radar_detector}, or train one "
                f"with `radlog train discriminator --radar-detector {family}`"
            )

    def probability(self, features: FloatArray) -> FloatArray:
        """P(same object) of features ``[..., F]`` -> ``[...]``."""
        x = np.asarray(features, dtype=np.float32)
        shape = x.shape[:-1]
        if x.size == 0:
            return np.zeros(shape)
        with torch.no_grad():
            logits = self.net(torch.from_numpy(np.ascontiguousarray(x.reshape(-1, x.shape[-1]))))
        return torch.sigmoid(logits).numpy().astype(np.float64).reshape(shape)

    def save(self, path: str | Path) -> None:
        """Write the weights (state dict + meta) for :func:`load_discriminator`."""
        torch.save({"state_dict": self.net.state_dict(), "meta": self.meta}, str(path))


def load_discriminator(path: str | Path | None = None) -> Discriminator:
    """Load a discriminator (default: the shipped weights).

    Raises:
        InputError: the file is missing or is not discriminator weights.
    """
    p = Path(path) if path is not None else DEFAULT_WEIGHTS
    if not p.is_file():
        raise InputError(f"{p}: discriminator weights do not exist (train them: radlog train discriminator)")
    try:
        blob = torch.load(str(p), weights_only=True, map_location="cpu")
        meta = dict(blob["meta"])
        net = DiscriminatorNet(int(meta["num_features"]), tuple(int(h) for h in meta["hidden"]))
        net.load_state_dict(blob["state_dict"])
    except pickle.UnpicklingError as err:  # weights_only refused a Python object: never run it
        raise InputError(f"{p}: not discriminator weights (it holds Python objects, not only tensors)") from err
    except (KeyError, TypeError, RuntimeError, ValueError, EOFError, OSError) as err:
        raise InputError(f"{p}: not discriminator weights ({type(err).__name__}: {err})") from err
    return Discriminator(net, meta)


__all__ = [
    "CUE_CLASSES",
    "CUE_NAMES",
    "DEFAULT_WEIGHTS",
    "TRAINABLE_RADAR_DETECTORS",
    "Discriminator",
    "DiscriminatorNet",
    "ImageSide",
    "RadarSide",
    "check_trainable_radar_detector",
    "detector_family",
    "load_discriminator",
    "pair_cues",
    "pair_features",
]
