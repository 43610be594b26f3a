"""The CPU inference form of the 2D CNNs (radlog.models.inference) computes what the training form computes."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from radlog.models.camera_yolo import CameraYolo, to_input_tensor
from radlog.models.image_embedding import create_embedding_net, crops_tensor
from radlog.models.inference import for_cpu_inference, fuse_batchnorm, nhwc_images_tensor
from radlog.models.radar_yolo import RadarYoloNet, YoloGeometry


def _trained_like(net: torch.nn.Module) -> torch.nn.Module:
    """``net`` in eval mode with non-trivial batch-norm statistics and affine parameters, as after training."""
    torch.manual_seed(0)
    for m in net.modules():
        if isinstance(m, (torch.nn.BatchNorm2d, torch.nn.BatchNorm3d)):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.2, 0.2)
    return net.eval()


def test_batchnorm_fusion_keeps_the_outputs() -> None:
    geo = YoloGeometry()
    net = _trained_like(RadarYoloNet(geo))
    fused = fuse_batchnorm(copy.deepcopy(net))
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    x = torch.randn(2, *geo.input_shape)
    with torch.no_grad():
        assert torch.allclose(net(x), fused(x), atol=1e-4, rtol=1e-4)
    with pytest.raises(ValueError, match="eval mode"):
        fuse_batchnorm(RadarYoloNet(geo).train())


def test_camera_detector_inference_form_matches_the_training_form() -> None:
    net = _trained_like(CameraYolo.create())
    fast = for_cpu_inference(copy.deepcopy(net))
    assert all(p.is_contiguous(memory_format=torch.channels_last) for p in fast.parameters() if p.dim() == 4)
    images = np.random.default_rng(1).integers(0, 256, (2, 192, 320, 3), dtype=np.uint8)
    x_nhwc = nhwc_images_tensor(images)
    assert x_nhwc.is_contiguous(memory_format=torch.channels_last)
    want = torch.from_numpy(images.transpose(0, 3, 1, 2).astype(np.float32) / np.float32(255.0))
    assert torch.equal(x_nhwc, want) and torch.equal(to_input_tensor(images), want)
    assert to_input_tensor(images).is_contiguous()
    with torch.inference_mode():
        ref, out = net(to_input_tensor(images)), fast(x_nhwc)
    assert out.shape == ref.shape
    assert torch.allclose(out, ref, atol=1e-4, rtol=1e-4)
    assert not torch.equal(out[0], out[1])  # the two images give different maps: the comparison means something


def test_crop_embedding_inference_form_matches_the_training_form() -> None:
    net = _trained_like(create_embedding_net())
    fast = for_cpu_inference(copy.deepcopy(net))
    crops = np.random.default_rng(2).integers(0, 256, (3, 64, 64, 3), dtype=np.uint8)
    with torch.inference_mode():
        ref = net.embed(crops_tensor(crops))  # type: ignore[operator]
        out = fast.embed(nhwc_images_tensor(crops))  # type: ignore[operator]
    assert torch.allclose(out, ref, atol=1e-5, rtol=1e-4)


def test_images_tensor_refuses_other_shapes() -> None:
    with pytest.raises(ValueError, match="uint8"):
        nhwc_images_tensor(np.zeros((4, 4), dtype=np.uint8))
    assert nhwc_images_tensor(np.zeros((5, 7, 3), dtype=np.uint8)).shape == (1, 3, 5, 7)


def test_radar_features_inference_form_matches_the_training_form() -> None:
    """3D convolutions too: BatchNorm3d folded, channels-last-3d weights."""
    from radlog.models.radar_features import FeatureGeometry, RadarFeatureNet

    net = _trained_like(RadarFeatureNet(FeatureGeometry()))
    fast = for_cpu_inference(copy.deepcopy(net))
    assert not any(isinstance(m, torch.nn.BatchNorm3d) for m in fast.modules())
    crops, scalars = torch.rand(3, 1, 16, 16, 16), torch.rand(3, 4)
    with torch.inference_mode():
        (e_ref, c_ref), (e, c) = net(crops, scalars), fast(crops, scalars)
    assert torch.allclose(e, e_ref, atol=1e-5) and torch.allclose(c, c_ref, atol=1e-4)


@pytest.mark.skipif(not torch.backends.mkldnn.is_available(), reason="torch without oneDNN")  # type: ignore[no-untyped-call]
@pytest.mark.parametrize("threads", [1, 2])
def test_an_item_gives_the_same_bits_alone_and_in_any_batch(threads: int) -> None:
    """torch's own convolutions (a batch of one; on one thread, 1x1 convolutions under 16) differ from oneDNN's in
    the last bits, and a Linear's GEMM depends on its rows; the inference form runs every convolution and linear
    layer on oneDNN, so batching changes no result."""
    from radlog.models.radar_features import FeatureGeometry, RadarFeatureNet

    saved = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        geo = YoloGeometry()
        radar = for_cpu_inference(_trained_like(RadarYoloNet(geo)))
        camera = for_cpu_inference(_trained_like(CameraYolo.create()))
        features = for_cpu_inference(_trained_like(RadarFeatureNet(FeatureGeometry())))
        embedding = for_cpu_inference(_trained_like(create_embedding_net()))
        for net in (radar, camera, features, embedding):
            kinds = (torch.nn.Conv2d, torch.nn.Conv3d, torch.nn.Linear)
            assert not any(isinstance(m, kinds) for m in net.modules())
        gen = torch.Generator().manual_seed(3)
        x_radar = torch.randn(5, *geo.input_shape, generator=gen).contiguous(memory_format=torch.channels_last)
        images = np.random.default_rng(4).integers(0, 256, (5, 192, 320, 3), dtype=np.uint8)
        crops, scalars = torch.rand(5, 1, 16, 16, 16, generator=gen), torch.rand(5, 4, generator=gen)
        patches = np.random.default_rng(5).integers(0, 256, (5, 64, 64, 3), dtype=np.uint8)
        with torch.inference_mode():
            runs = {
                "radar": (lambda s: radar(x_radar[s].contiguous(memory_format=torch.channels_last))),
                "camera": (lambda s: camera(nhwc_images_tensor(images[s]))),
                "features": (lambda s: torch.cat(features(crops[s], scalars[s]), dim=1)),
                "embedding": (lambda s: embedding.embed(nhwc_images_tensor(patches[s]))),  # type: ignore[operator]
            }
            for name, run in runs.items():
                whole = run(slice(0, 5))
                for s in (slice(0, 1), slice(4, 5), slice(1, 3), slice(2, 5)):
                    assert torch.equal(run(s), whole[s]), (name, s)
                assert not torch.equal(whole[0], whole[1])
    finally:
        torch.set_num_threads(saved)
