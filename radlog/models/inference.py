"""CPU inference form of radlog's CNNs: batch norms folded into the convolutions, channels-last layout.

Both change the arithmetic only at float rounding level (tests compare the outputs with the training form),
and on this project's 2-core CPU they take 25-45 % off a forward pass of the camera detector, the radar
detector and the crop embedding (oneDNN's direct convolutions run on NHWC without reordering), and 10-25 % off
the 3D-CNN radar features.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import torch
    from torch import nn


def fuse_batchnorm(model: nn.Module) -> nn.Module:
    """Fold every eval-mode ``BatchNorm2d`` (``BatchNorm3d``) that follows a ``Conv2d`` (``Conv3d``) in an
    ``nn.Sequential`` into the convolution.

    For inference only: the fused convolution computes ``bn(conv(x))`` in one pass (the same values up to float
    rounding), which saves the normalisation's pass over every feature map.  ``model`` must be in eval mode.

    Raises:
        ValueError: ``model`` is in training mode.
    """
    from torch import nn
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    if model.training:
        raise ValueError("fuse_batchnorm needs a model in eval mode")
    for module in model.modules():
        if not isinstance(module, nn.Sequential):
            continue
        children = list(module.children())
        for i in range(len(children) - 1):
            conv, bn = children[i], children[i + 1]
            if (isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d)) or (
                isinstance(conv, nn.Conv3d) and isinstance(bn, nn.BatchNorm3d)
            ):
                module[i] = fuse_conv_bn_eval(conv, bn)
                module[i + 1] = nn.Identity()
    return model


def for_cpu_inference(model: nn.Module) -> nn.Module:
    """``model`` (eval mode) with its batch norms fused and its weights channels-last (2D and 3D convolutions);
    feed a 2D network :func:`channels_last` inputs.  Modifies and returns ``model``.

    Raises:
        ValueError: ``model`` is in training mode.
    """
    import torch

    fused = fuse_batchnorm(model)
    for param in fused.parameters():  # Module.to(memory_format=...) does this too, but is not in torch's stubs
        if param.dim() == 4:
            param.data = param.data.contiguous(memory_format=torch.channels_last)
        elif param.dim() == 5:
            param.data = param.data.contiguous(memory_format=torch.channels_last_3d)
    return fused


def channels_last(x: torch.Tensor) -> torch.Tensor:
    """A ``[B, C, H, W]`` tensor in channels-last memory layout (the same values)."""
    import torch

    return x.contiguous(memory_format=torch.channels_last)


def nhwc_images_tensor(images: npt.NDArray[np.uint8]) -> torch.Tensor:
    """``[B, 3, H, W]`` float32 in [0, 1], channels-last, from ``[B, H, W, 3]`` or ``[H, W, 3]`` uint8 images.

    The pixels keep their channel order; the channels-last layout is the images' own, so nothing is transposed.
    """
    import torch

    a = np.ascontiguousarray(np.asarray(images, dtype=np.uint8))
    if a.ndim == 3:
        a = a[None]
    if a.ndim != 4 or a.shape[-1] != 3:
        raise ValueError(f"images must be [B, H, W, 3] or [H, W, 3] uint8, got shape {a.shape}")
    return torch.from_numpy(a).permute(0, 3, 1, 2).float().div_(255.0)


__all__ = ["channels_last", "for_cpu_inference", "fuse_batchnorm", "nhwc_images_tensor"]
