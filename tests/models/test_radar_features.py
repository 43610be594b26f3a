"""3D-CNN radar features (radlog.models.radar_features): crops, shapes, the shipped weights on held-out
simulated objects, weights errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from _testload import load_helper

from radlog.errors import InputError
from radlog.models.radar_dataset import CLASSES
from radlog.models.radar_features import (
    ARCH,
    FeatureGeometry,
    RadarFeatureExtractor,
    RadarFeatureNet,
    crop_box,
    default_features_path,
)
from radlog.models.radar_weights import save_weights
from radlog.models.radar_yolo import ARCH as YOLO_ARCH


def _helpers():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_radar_helpers", "models/_radar_helpers.py")


GEO = FeatureGeometry()
RANGE_M = np.arange(256) * 0.0976
AZ_SIN = -1.0 + 2.0 * np.arange(64) / 64


def test_crop_shapes_scalars_and_widening() -> None:
    power = np.ones((256, 64, 64), np.float32)
    power[100:110, 30:34, 20] = 1000.0  # 30 dB over the floor
    crops, scal = crop_box(power, np.array([[100, 109, 30, 33], [5, 5, 0, 0]]), RANGE_M, AZ_SIN, GEO)
    assert tuple(crops.shape) == (2, 1, 16, 16, 16) and tuple(scal.shape) == (2, 4)
    assert float(crops[0].max()) == pytest.approx(3.0, abs=0.05)  # dB over the floor / 10
    assert float(scal[0, 3]) == pytest.approx(1.0, abs=0.01)  # peak 30 dB over the floor / 30
    # a one-cell box is widened to min_range_bins x min_azimuth_bins (+ margin) and clipped at the edge
    assert float(scal[1, 1]) == pytest.approx(GEO.min_range_bins * 0.0976 / 5, rel=0.01)


@pytest.mark.parametrize("doppler_bins", [64, 128, 50, 16, 8])
@pytest.mark.parametrize("cube", [(256, 64), (40, 10), (3, 2)])
def test_batched_crops_are_the_box_by_box_resampling(doppler_bins: int, cube: tuple[int, int]) -> None:
    """All boxes resampled at once equal torch's trilinear interpolate box by box, with or without pooling at hand.

    Doppler axes that are a multiple of the crop, that are not (truncated groups), and that are shorter
    (upsampled); boxes clipped at the cube's edges and cubes smaller than the minimum crop.
    """
    from radlog.models.radar_features import _crop_box_reference, doppler_pooled

    rng = np.random.default_rng(doppler_bins + cube[0])
    n_r, n_a = cube
    power = (rng.gamma(1.0, 1.0, (n_r, n_a, doppler_bins)) * 10).astype(np.float32)
    r0, a0 = rng.integers(0, n_r, 12), rng.integers(0, n_a, 12)
    bins = np.stack(
        [r0, np.minimum(r0 + rng.integers(0, 12, 12), n_r - 1), a0, np.minimum(a0 + rng.integers(0, 6, 12), n_a - 1)], 1
    )
    ra, az = np.arange(n_r) * 0.1, -1.0 + 2.0 * np.arange(n_a) / n_a
    ref_crops, ref_scal = _crop_box_reference(power, bins, ra, az, GEO)
    for pooled in (None, doppler_pooled(power, max(doppler_bins // GEO.crop_size, 1))):
        crops, scal = crop_box(power, bins, ra, az, GEO, pooled=pooled)
        assert crops.shape == ref_crops.shape and scal.shape == ref_scal.shape
        np.testing.assert_allclose(crops.numpy(), ref_crops.numpy(), rtol=0, atol=1e-5)
        np.testing.assert_allclose(scal.numpy(), ref_scal.numpy(), rtol=1e-6, atol=1e-6)


def test_network_shapes_and_normalised_embedding() -> None:
    net = RadarFeatureNet(GEO).eval()
    with torch.inference_mode():
        emb, logits = net(torch.randn(5, 1, 16, 16, 16), torch.randn(5, 4))
    assert tuple(emb.shape) == (5, GEO.embedding_dim) and tuple(logits.shape) == (5, len(CLASSES))
    norms = emb.norm(dim=1)
    assert bool(torch.all(((norms - 1).abs() < 1e-5) | (norms == 0)))


def test_shipped_features_classify_held_out_objects() -> None:
    ext = RadarFeatureExtractor.load(default_features_path())
    hits, total = 0, 0
    for s in _helpers().street_frames():
        if not len(s.boxes):
            continue
        emb, prob = ext.features(s.power, s.boxes, s.range_m, s.azimuth_sin)
        assert emb.shape == (len(s.boxes), GEO.embedding_dim) and np.allclose(prob.sum(1), 1, atol=1e-5)
        hits += int(np.sum(np.argmax(prob, 1) == s.classes))
        total += len(s.boxes)
    assert total >= 5
    assert hits / total >= 0.75, f"{hits} of {total} held-out objects classified right"


def test_weights_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        RadarFeatureExtractor.load(tmp_path / "none.pt")
    other = tmp_path / "yolo.pt"
    save_weights(other, YOLO_ARCH, {}, {"w": torch.zeros(1)})
    with pytest.raises(InputError, match="architecture"):
        RadarFeatureExtractor.load(other)
    wrong = tmp_path / "wrong.pt"
    save_weights(wrong, ARCH, {}, RadarFeatureNet(FeatureGeometry(width=4)).state_dict())
    with pytest.raises(InputError, match="do not fit"):
        RadarFeatureExtractor.load(wrong)


@pytest.mark.parametrize("doppler_bins", [64, 50])
def test_a_magnitude_cube_squared_where_read_gives_the_same_crops_pools_and_objects(doppler_bins: int) -> None:
    """MagnitudePower (the learned detector's path) gives exactly what the squared cube gives: the pooled power,
    the crops and scalars, the YOLO input and the objects of decoded boxes."""
    from radlog.models.radar_features import doppler_pooled, doppler_pooled_magnitude
    from radlog.models.radar_yolo import DecodedBoxes, YoloGeometry, boxes_to_objects, yolo_input
    from radlog.radar.cfar import MagnitudePower, cube_power

    rng = np.random.default_rng(doppler_bins)
    mag = (rng.gamma(1.0, 1.0, (256, 64, doppler_bins)) * 30).astype(np.float16)
    mag[0, 0, :4] = 0.0
    mag[1, 1, 2] = np.inf  # a float16 overflow of a strong target
    readonly = np.frombuffer(mag.tobytes(), dtype="<f2").reshape(mag.shape)  # as decode_cube gives it
    lazy, full = MagnitudePower(readonly), cube_power(readonly, "magnitude_float16")
    assert lazy.shape == full.shape
    np.testing.assert_array_equal(lazy[10:20, 3:9], full[10:20, 3:9])
    for group in (1, 3, 4):
        want = doppler_pooled(full, group)
        assert torch.equal(doppler_pooled_magnitude(readonly, group), want)
        assert torch.equal(doppler_pooled(lazy, group), want)
    bins = np.array([[100, 109, 30, 33], [5, 5, 0, 0], [250, 255, 60, 63]])
    group = max(doppler_bins // GEO.crop_size, 1)
    for pooled in (None, doppler_pooled(lazy, group)):
        c_lazy, s_lazy = crop_box(MagnitudePower(readonly), bins, RANGE_M, AZ_SIN, GEO, pooled=pooled)
        c_full, s_full = crop_box(full, bins, RANGE_M, AZ_SIN, GEO, pooled=pooled)
        assert torch.equal(c_lazy, c_full) and torch.equal(s_lazy, s_full)
    if doppler_bins == 64:
        geo = YoloGeometry()
        assert torch.equal(yolo_input(MagnitudePower(readonly), geo), yolo_input(full, geo))
        boxes = DecodedBoxes(
            np.array([[104.5, 31.5], [3.0, 1.0]]), np.array([[8.0, 3.0], [2.0, 2.0]]), np.array([0.9, 0.5]),
            np.array([0, 1]), np.full((2, len(CLASSES)), 1.0 / len(CLASSES)),
        )  # fmt: skip
        elevation = rng.uniform(-0.2, 0.2, (256, 64)).astype(np.float16)
        axes = (RANGE_M, AZ_SIN, np.linspace(-5, 5, 64, endpoint=False))
        a = boxes_to_objects(boxes, MagnitudePower(readonly), elevation, *axes, geo)
        b = boxes_to_objects(boxes, full, elevation, *axes, geo)
        for field in a._fields:
            x, y = getattr(a, field), getattr(b, field)
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y)
            else:
                assert x == y
    with pytest.raises(ValueError, match="float16"):
        MagnitudePower(full)
