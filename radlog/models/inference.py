"""CPU inference form of radlog's CNNs: batch norms folded into the convolutions, channels-last layout, and
every convolution and linear layer on oneDNN.

The first two change the arithmetic only at float rounding level (tests compare the outputs with the training
form), and on this project's 2-core CPU they take 25-45 % off a forward pass of the camera detector, the radar
detector and the crop embedding (oneDNN's direct convolutions run on NHWC without reordering), and 10-25 % off
the 3D-CNN radar features.

The third makes an item's output independent of the batch it is in.  ``torch.nn.functional.conv2d`` picks a
kernel by shape: a batch of one (and, on one thread, a 1x1 convolution of a batch under 16) goes to torch's own
convolution, larger batches to oneDNN, and the two differ in the last bits; a ``Linear``'s GEMM kernel depends
on its number of rows.  A stage that batches its frames (the detectors, the 3D-CNN features and the crop
embedding run on batches of frames) would then give a frame other numbers than the same stage fed one frame at
a time, and ``radlog calibrate`` would no longer equal the piped stages exactly.  :func:`onednn_layers` runs
every convolution and linear layer on oneDNN at every batch size: a frame's outputs are bit-identical alone or
in any batch (tests check it).  A batch of eight runs the radar detector in ~0.6x and the camera detector in
~0.75x the time per frame of one frame at a time.  Where torch has no oneDNN
(``torch.backends.mkldnn.is_available()`` is false), the layers are left as they are.
"""

from __future__ import annotations

import functools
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


@functools.cache
def _onednn_classes() -> tuple[type[nn.Module], type[nn.Module]]:
    """The two layer classes, made once (torch is imported lazily, so they are defined at the first call)."""
    import torch
    from torch import nn

    class OneDnnConv(nn.Module):
        """A ``Conv2d`` / ``Conv3d`` (zero padding given as numbers) that always runs on oneDNN
        (``torch.mkldnn_convolution``, the operator ``conv2d`` itself calls for oneDNN), whatever the batch size;
        the same weights, bias and geometry."""

        def __init__(self, conv: nn.Conv2d | nn.Conv3d) -> None:
            super().__init__()
            self.weight = conv.weight
            self.bias = conv.bias
            self.stride = tuple(conv.stride)
            self.padding = tuple(int(p) for p in conv.padding)
            self.dilation = tuple(conv.dilation)
            self.groups = int(conv.groups)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.mkldnn_convolution(
                x, self.weight, self.bias, self.padding, self.stride, self.dilation, self.groups
            )

        def extra_repr(self) -> str:
            return f"stride={self.stride}, padding={self.padding}, weight={list(self.weight.shape)}"

    class OneDnnLinear(nn.Module):
        """A ``Linear`` as a 1x1 convolution on oneDNN: ``[..., in] -> [..., out]``, the same weights and bias.

        torch's ``Linear`` calls a GEMM whose kernel (and last bits) depends on the number of rows; the
        convolution's does not."""

        def __init__(self, linear: nn.Linear) -> None:
            super().__init__()
            self.weight = nn.Parameter(linear.weight.detach()[:, :, None, None].clone(), requires_grad=False)
            self.bias = linear.bias
            self.in_features, self.out_features = int(linear.in_features), int(linear.out_features)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            rows = x.reshape(-1, self.in_features, 1, 1)
            y = torch.mkldnn_convolution(rows, self.weight, self.bias, (0, 0), (1, 1), (1, 1), 1)
            return y.reshape(*x.shape[:-1], self.out_features)

        def extra_repr(self) -> str:
            return f"in_features={self.in_features}, out_features={self.out_features}"

    return OneDnnConv, OneDnnLinear


def onednn_layers(model: nn.Module) -> nn.Module:
    """``model`` with every ``Conv2d`` / ``Conv3d`` of zero padding and every ``Linear`` replaced by a layer that
    runs on oneDNN at every batch size (see the module docstring: outputs independent of the batch); unchanged
    where torch has no oneDNN.  Modifies and returns ``model``."""
    import torch
    from torch import nn

    if not torch.backends.mkldnn.is_available():  # type: ignore[no-untyped-call]
        return model
    conv_cls, linear_cls = _onednn_classes()
    for module in list(model.modules()):
        for name, child in list(module.named_children()):
            if (
                isinstance(child, (nn.Conv2d, nn.Conv3d))
                and child.padding_mode == "zeros"
                and not isinstance(child.padding, str)
            ):
                setattr(module, name, conv_cls(child))
            elif isinstance(child, nn.Linear):
                setattr(module, name, linear_cls(child))
    return model


def for_cpu_inference(model: nn.Module) -> nn.Module:
    """``model`` (eval mode) with its batch norms fused, its weights channels-last (2D and 3D convolutions) and its
    convolutions and linear layers on oneDNN (:func:`onednn_layers`); feed a 2D network :func:`channels_last` inputs.
    Modifies and returns ``model``.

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
    return onednn_layers(fused)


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


__all__ = ["channels_last", "for_cpu_inference", "fuse_batchnorm", "nhwc_images_tensor", "onednn_layers"]
