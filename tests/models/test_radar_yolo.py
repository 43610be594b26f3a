"""The YOLO-style RAD detector (radlog.models.radar_yolo): shapes, target/box round trip, decoding to
detections, the shipped weights on a held-out simulated street frame, weights errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from _testload import load_helper

from radlog.errors import ConfigError, InputError
from radlog.models.radar_features import ARCH as FEATURES_ARCH
from radlog.models.radar_weights import save_weights
from radlog.models.radar_yolo import (
    ARCH,
    DecodedBoxes,
    RadarYoloDetector,
    RadarYoloNet,
    YoloGeometry,
    boxes_to_objects,
    decode_boxes,
    default_detector_path,
    encode_targets,
    yolo_input,
)


def _helpers():  # type: ignore[no-untyped-def]
    return load_helper("radlog_tests_radar_helpers", "models/_radar_helpers.py")


street_frames = _helpers().street_frames

GEO = YoloGeometry()
RANGE_M = np.arange(256) * 0.0976
AZ_SIN = -1.0 + 2.0 * np.arange(64) / 64
VEL = (np.arange(64) - 32) * 0.1495


def test_input_and_output_shapes() -> None:
    power = np.random.default_rng(0).exponential(1.0, (256, 64, 64)).astype(np.float32)
    x = yolo_input(power, GEO)
    assert tuple(x.shape) == GEO.input_shape == (16, 128, 64)
    assert abs(float(x.median())) < 0.01  # normalised by the frame's median (of a 1-in-7 subsample)
    out = RadarYoloNet(GEO)(x[None].repeat(2, 1, 1, 1))
    assert tuple(out.shape) == (2, 8, *GEO.grid_shape)
    with pytest.raises(ConfigError):
        GEO.check_cube((128, 64, 32))


def _perfect_output(boxes: np.ndarray, classes: np.ndarray) -> torch.Tensor:
    """Head output that encodes the targets exactly (logits of the objectness / offsets / classes)."""
    t = encode_targets(boxes, classes, GEO)
    h, w = GEO.grid_shape
    out = torch.full((1, 8, h, w), -8.0)
    for k, idx in enumerate(t.cells):
        i, j = divmod(int(idx), w)
        out[0, 0, i, j] = 8.0
        off = np.clip(t.box[k, :2], 1e-4, 1 - 1e-4)
        out[0, 1:3, i, j] = torch.from_numpy(np.log(off / (1 - off)))
        out[0, 3:5, i, j] = torch.from_numpy(t.box[k, 2:])
        out[0, 5 + int(t.cls[k]), i, j] = 8.0
    return out


def test_targets_decode_back_to_the_labelled_boxes() -> None:
    boxes = np.array([[99, 109, 40, 44, 25, 35], [156, 178, 23, 34, 30, 40], [10, 14, 2, 3, 31, 33]])
    classes = np.array([1, 0, 2])
    dec = decode_boxes(_perfect_output(boxes, classes), GEO, threshold=0.5)[0]
    order = np.argsort(dec.center[:, 0])
    got = dec.inclusive_bins(GEO)[order]
    np.testing.assert_allclose(got, boxes[np.argsort(boxes[:, 0])][:, :4], atol=1)
    assert dec.cls[order].tolist() == classes[np.argsort(boxes[:, 0])].tolist()


def test_neighbour_cells_learn_the_box_too_with_a_wide_offset_span() -> None:
    geo = YoloGeometry(offset_span=3)
    boxes = np.array([[99, 109, 40, 44, 25, 35], [156, 178, 23, 34, 30, 40]])
    t = encode_targets(boxes, np.array([1, 0]), geo, radius=1)
    assert len(t.reg_cells) == 18 and len(set(t.reg_cells.tolist())) == 18
    centre = np.isin(t.reg_cells, t.cells)
    assert np.all(t.reg_weight[centre] == 1.0) and np.all((t.reg_weight[~centre] >= 0.3) & (t.reg_weight[~centre] < 1))
    assert np.all((t.reg_box[:, :2] > -1) & (t.reg_box[:, :2] < 2))
    h, w = geo.grid_shape
    for k, idx in enumerate(t.reg_cells):  # a peak at any of them decodes to its labelled box
        i, j = divmod(int(idx), w)
        out = torch.full((1, 8, h, w), -8.0)
        out[0, 0, i, j] = 8.0
        sig = np.clip((t.reg_box[k, :2] + 1.0) / 3.0, 1e-6, 1 - 1e-6)
        out[0, 1:3, i, j] = torch.from_numpy(np.log(sig / (1 - sig)))
        out[0, 3:5, i, j] = torch.from_numpy(t.reg_box[k, 2:])
        out[0, 5 + int(t.reg_cls[k]), i, j] = 8.0
        dec = decode_boxes(out, geo, threshold=0.5)[0]
        want = boxes[0 if t.reg_cls[k] == 1 else 1, :4]
        np.testing.assert_allclose(dec.inclusive_bins(geo)[0], want, atol=1)
    with pytest.raises(ConfigError, match="offset_span"):
        encode_targets(boxes, np.array([1, 0]), YoloGeometry(), radius=1)


def test_fast_input_equals_its_definition() -> None:
    from radlog.models.radar_yolo import _yolo_input_reference

    power = np.random.default_rng(1).exponential(1.0, (256, 64, 64)).astype(np.float32) ** 3
    assert torch.equal(yolo_input(power, GEO), _yolo_input_reference(power, GEO))


def test_boxes_to_objects_reads_range_azimuth_velocity_elevation() -> None:
    power = np.full((256, 64, 64), 1.0, np.float32)
    power[120:125, 40:44, 40] = 1e4  # the object: Doppler bin 40 = +1.196 m/s
    power[120:125, 40:44, 39] = 1e3
    power[120:125, 40:44, 41] = 1e3
    elev = np.zeros((256, 64), np.float16)
    elev[120:125, 40:44] = 0.1
    boxes = DecodedBoxes(
        np.array([[122.0, 41.5]]), np.array([[5.0, 4.0]]), np.array([0.9]), np.array([0]), np.ones((1, 3))
    )
    obj = boxes_to_objects(boxes, power, elev, RANGE_M, AZ_SIN, VEL, GEO)
    assert obj.count == 1 and obj.class_name == ("car",)
    assert obj.range_m[0] == pytest.approx(122 * 0.0976, abs=1e-3)
    assert obj.xyz_m[0, 0] / obj.range_m[0] == pytest.approx(AZ_SIN[0] + 41.5 * 2 / 64, abs=1e-6)
    assert obj.radial_velocity_mps[0] == pytest.approx(VEL[40], abs=1e-6)  # symmetric profile: the peak bin
    assert obj.elevation_rad[0] == pytest.approx(0.1, abs=1e-3) and obj.has_elevation[0]
    assert obj.bins[0].tolist() == [120, 124, 40, 43, 39, 41]


def test_shipped_weights_find_a_labelled_car_on_a_held_out_street_frame() -> None:
    det = RadarYoloDetector.load(default_detector_path())
    found, total = 0, 0
    for s in street_frames():
        cars = [k for k in range(len(s.classes)) if s.classes[k] == 0]
        boxes = det.predict([s.power])[0]
        obj = boxes_to_objects(boxes, s.power, s.elevation_rad, s.range_m, s.azimuth_sin, s.velocity_mps, det.geo)
        for k in cars:
            total += 1
            d = np.linalg.norm(obj.xyz_m[:, :2] - s.centers_m[k, :2], axis=1) if obj.count else np.array([np.inf])
            found += int(d.min() < 1.5)
    assert total >= 1
    assert found / total >= 0.5, f"{found} of {total} labelled cars detected within 1.5 m"


def test_weights_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        RadarYoloDetector.load(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(InputError, match="not a readable"):
        RadarYoloDetector.load(junk)
    other = tmp_path / "features.pt"
    save_weights(other, FEATURES_ARCH, {}, {"w": torch.zeros(1)})
    with pytest.raises(InputError, match="architecture"):
        RadarYoloDetector.load(other)
    wrong = tmp_path / "wrong.pt"
    save_weights(wrong, ARCH, {"width": 16}, RadarYoloNet(YoloGeometry(width=8)).state_dict())
    with pytest.raises(InputError, match="do not fit"):
        RadarYoloDetector.load(wrong)
