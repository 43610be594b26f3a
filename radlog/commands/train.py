"""``radlog train {camera-detector,radar-detector,radar-features,discriminator,point-model}``: the model trainings.

Each command's body lives in its own module (``_camera_train``, ``_radar_train``, ``_discriminator_train``);
this file only registers them.  A module that is not there is skipped.
"""

from __future__ import annotations

import importlib

import typer

train = typer.Typer(
    name="train",
    help="Train radlog's models on simulated (or labelled) logs; each writes weights + <weights>.metrics.json.",
    no_args_is_help=True,
)

_COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("camera-detector", "_camera_train", "camera_detector"),
    ("radar-detector", "_radar_train", "radar_detector"),
    ("radar-features", "_radar_train", "radar_features"),
    ("discriminator", "_discriminator_train", "discriminator"),
    ("point-model", "_point_model_train", "point_model"),
)

for _name, _module, _attr in _COMMANDS:
    try:
        _fn = getattr(importlib.import_module(f"radlog.commands.{_module}"), _attr)
    except (ImportError, AttributeError):
        continue
    train.command(_name)(_fn)

__all__ = ["train"]
