"""The point-pair model: moving both sides to the object's centre, fitting it, and its file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from radlog.calib.point_model import (
    POINT_MODEL_FORMAT,
    CameraSamples,
    ClassPointModel,
    PointModel,
    RadarSamples,
    default_point_model_path,
    fit_point_model,
    load_point_model,
    prior_point_model,
)
from radlog.errors import InputError


def test_apply_moves_along_the_line_of_sight_and_scales_sigmas_with_the_box() -> None:
    m = PointModel(
        classes={
            "person": ClassPointModel(
                radial_offset_m=0.2, height_offset_m=0.1, offset_u=0.0, offset_v=-0.1, sigma_u=0.05, sigma_v=0.1
            )
        },
        pixel_sigma_floor_px=1.0,
    )
    pts = np.array([[3.0, 4.0, 0.5], [0.0, 10.0, np.nan]])
    boxes = np.array([[100.0, 200.0, 120.0, 260.0], [10.0, 10.0, 30.0, 50.0]])
    out = m.apply(pts, boxes, ["person", "person"])
    assert np.hypot(*out.points_radar_m[0, :2]) == pytest.approx(5.2)
    # the azimuth is kept
    assert math.atan2(out.points_radar_m[0, 0], out.points_radar_m[0, 1]) == pytest.approx(math.atan2(3.0, 4.0))
    assert out.points_radar_m[0, 2] == pytest.approx(0.6)
    assert np.isnan(out.points_radar_m[1, 2])
    assert out.uv_px[0] == pytest.approx([110.0, 230.0 - 6.0])
    assert out.sigma_v_px[0] == pytest.approx(math.hypot(1.0, 6.0))
    assert out.sigma_u_px[0] == pytest.approx(math.hypot(1.0, 1.0))


def test_unknown_class_uses_the_default() -> None:
    m = PointModel(classes={}, default=ClassPointModel(radial_offset_m=1.0))
    out = m.apply(np.array([[0.0, 5.0, 0.0]]), np.array([[0, 0, 10, 10.0]]), ["truck"])
    assert out.points_radar_m[0, 1] == pytest.approx(6.0)


def test_fit_recovers_offsets_and_spreads_despite_wrong_associations() -> None:
    rng = np.random.default_rng(0)
    n = 4000
    centre = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(5, 20, n), rng.uniform(0.5, 1.5, n)])
    ground = np.hypot(centre[:, 0], centre[:, 1])
    az = np.arctan2(centre[:, 0], centre[:, 1])
    # detections: 0.15 m short of the centre, 0.08 m low, with 2 cm radial and 1 deg azimuth noise
    g_det = ground - 0.15 + rng.normal(0, 0.02, n)
    az_det = az + rng.normal(0, math.radians(1.0), n)
    det = np.column_stack([g_det * np.sin(az_det), g_det * np.cos(az_det), centre[:, 2] - 0.08])
    bad = rng.random(n) < 0.1  # 10 % wrong associations, far off
    det[bad, :2] += rng.normal(0, 3.0, (int(bad.sum()), 2))
    boxes = np.column_stack([np.full(n, 100.0), np.full(n, 100.0), np.full(n, 140.0), np.full(n, 200.0)])
    uv = np.column_stack([120.0 + rng.normal(0, 2.0, n), 150.0 - 10.0 + rng.normal(0, 5.0, n)])
    model = fit_point_model(
        RadarSamples(["person"] * n, det, centre), CameraSamples(["person"] * n, boxes, uv), min_samples=30
    )
    p = model.for_class("person")
    assert p.radial_offset_m == pytest.approx(0.15, abs=0.01)
    assert p.height_offset_m == pytest.approx(0.08, abs=0.005)
    assert math.degrees(p.sigma_azimuth_rad) == pytest.approx(1.0, rel=0.15)
    assert p.offset_v == pytest.approx(-0.1, abs=0.005)
    assert p.sigma_v == pytest.approx(0.05, rel=0.1)
    assert p.samples_radar == n and p.samples_camera == n


def test_too_few_samples_keep_the_prior() -> None:
    prior = ClassPointModel(radial_offset_m=0.7)
    model = fit_point_model(
        RadarSamples(["car"] * 3, np.tile([0.0, 5.0, 0.0], (3, 1)), np.tile([0.0, 6.0, 0.0], (3, 1))),
        CameraSamples([], np.zeros((0, 4)), np.zeros((0, 2))),
        min_samples=30,
        prior=prior,
    )
    assert model.for_class("car").radial_offset_m == 0.7


def test_file_round_trip_and_bad_files(tmp_path: Path) -> None:
    m = prior_point_model()
    path = tmp_path / "pm.json"
    m.save(path)
    back = load_point_model(path)
    assert back.classes == m.classes
    assert back.default == m.default
    with pytest.raises(InputError, match="not a radlog point model"):
        (tmp_path / "x.json").write_text(json.dumps({"format": "other"}))
        load_point_model(tmp_path / "x.json")
    with pytest.raises(InputError, match="not JSON"):
        (tmp_path / "y.json").write_text("{")
        load_point_model(tmp_path / "y.json")
    bad = m.to_dict()
    bad["classes"]["car"]["sigma_range_m"] = -1
    (tmp_path / "z.json").write_text(json.dumps(bad))
    with pytest.raises(InputError, match="sigma_range_m must be > 0"):
        load_point_model(tmp_path / "z.json")
    bad["classes"]["car"] = {"radial_offset_m": "x"}
    (tmp_path / "w.json").write_text(json.dumps(bad))
    with pytest.raises(InputError, match="must be numbers"):
        load_point_model(tmp_path / "w.json")
    with pytest.raises(InputError, match="cannot read"):
        load_point_model(tmp_path / "missing.json")


def test_shipped_model_loads_and_was_fitted() -> None:
    if not default_point_model_path().is_file():
        pytest.skip("no shipped point model")
    m = load_point_model()
    assert m.to_dict()["format"] == POINT_MODEL_FORMAT
    fit = m.fit
    assert fit["radar_samples"] > 0 and fit["camera_samples"] > 0
    assert not set(fit["seeds"]) & set(range(100)), "trained on evaluation seeds"
    assert {"car", "person"} <= set(m.classes)


def test_fit_recovers_the_spread_of_each_objects_own_offset() -> None:
    """40 objects, each with its own offset (radar height 1σ 0.1 m, box u 1σ 0.03 of the width) on top of the
    class's mean and the per-sample noise: the fit finds the class mean as before and the spread over objects."""
    rng = np.random.default_rng(3)
    n_obj, per = 40, 60
    obj = np.repeat(np.arange(n_obj), per)
    n = obj.size
    keys = [f"log:{k}" for k in obj]
    centre = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(5, 20, n), rng.uniform(0.5, 1.5, n)])
    own_h = rng.normal(0, 0.1, n_obj)[obj]
    det = centre.copy()
    det[:, 2] = centre[:, 2] - 0.05 - own_h + rng.normal(0, 0.2, n)
    boxes = np.column_stack([np.full(n, 100.0), np.full(n, 100.0), np.full(n, 140.0), np.full(n, 200.0)])
    own_u = rng.normal(0, 0.03, n_obj)[obj]
    uv = np.column_stack([120.0 + 40.0 * own_u + rng.normal(0, 2.0, n), 150.0 + rng.normal(0, 2.0, n)])
    model = fit_point_model(
        RadarSamples(["person"] * n, det, centre, keys), CameraSamples(["person"] * n, boxes, uv, keys)
    )
    p = model.for_class("person")
    assert p.height_offset_m == pytest.approx(0.05, abs=0.03)
    assert p.bias_height_m == pytest.approx(0.1, rel=0.35)
    assert p.bias_u == pytest.approx(0.03, rel=0.35)
    assert p.bias_radial_m < 0.01 and p.bias_v < 0.01  # nothing of the kind was drawn
    assert p.objects_radar == n_obj and p.objects_camera == n_obj
    # without object keys, or with too few objects, the prior's spreads stay
    plain = fit_point_model(RadarSamples(["person"] * n, det, centre), CameraSamples(["person"] * n, boxes, uv))
    assert plain.for_class("person").bias_height_m == ClassPointModel().bias_height_m
    assert plain.for_class("person").objects_radar == 0
    few = fit_point_model(
        RadarSamples(["person"] * n, det, centre, keys), CameraSamples(["person"] * n, boxes, uv, keys),
        min_objects=41,
    )  # fmt: skip
    assert few.for_class("person").objects_radar == 0


def test_object_biases_read_the_box_size_back_from_the_pixel_sigma() -> None:
    m = PointModel(
        classes={"car": ClassPointModel(sigma_u=0.05, sigma_v=0.02, bias_u=0.03, bias_v=0.01, bias_height_m=0.2)},
        pixel_sigma_floor_px=1.0,
    )
    boxes = np.array([[100.0, 100.0, 300.0, 180.0]])  # 200 x 80 px
    pp = m.apply(np.array([[0.0, 10.0, 0.0]]), boxes, ["car"])
    radial, across, height, u_px, v_px = m.object_biases(["car", "truck"], np.r_[pp.sigma_u_px, np.nan],
                                                        np.r_[pp.sigma_v_px, np.nan])  # fmt: skip
    assert u_px[0] == pytest.approx(0.03 * 200.0) and v_px[0] == pytest.approx(0.01 * 80.0)
    assert height[0] == 0.2
    assert u_px[1] == 0.0 and v_px[1] == 0.0  # no pixel sigma: no box to scale by
    assert radial[1] == m.default.bias_radial_m and across[1] == m.default.bias_tangential_m


def test_samples_from_a_detection_log_pair_each_detection_and_box_with_its_object(tmp_path: Path) -> None:
    """The training samples of a detection log: each radar detection and each box with its labelled object's
    centre (radar frame; projected into the image), keyed by log and object."""
    import json
    import sys

    sys.path.insert(0, str(Path(__file__).parents[1] / "stages"))
    from synth_detections import R_CAMERA_RADAR, T_CAMERA_RADAR, write_synthetic_log

    from radlog.calib.point_model_train import samples_from_log

    log = write_synthetic_log(tmp_path / "det.mcap", seed=5, seconds=0.5)
    labels = tmp_path / "labels.jsonl"
    lines = [json.loads(line) for line in labels.read_text().splitlines()]
    centres = {}
    for rec in lines:  # the camera records get their objects' 3D boxes in the camera frame (as the simulator's do)
        if rec["sensor"] == "radar":
            centres = {o["object_id"]: np.asarray(o["box3d_radar"]["center_m"]) for o in rec["objects"]}
        else:
            for o in rec["objects"]:
                o["box3d_camera"] = {"center_m": (R_CAMERA_RADAR @ centres[o["object_id"]] + T_CAMERA_RADAR).tolist()}
    labels.write_text("".join(json.dumps(rec) + "\n" for rec in lines))
    radar, camera = samples_from_log(log, labels)
    assert len(radar.class_name) > 10 and len(camera.class_name) > 10
    assert set(radar.class_name) <= {"car", "person", "cyclist"} and set(camera.class_name) <= {"car", "person"}
    assert radar.detection_m.shape == radar.centre_m.shape == (len(radar.object_key), 3)
    # each detection lies in its object's footprint (grown by the labels' 0.5 m margin; a car is 4.5 m long), and
    # most at its near surface, about half the object's depth (+ noise) from the centre
    off = np.hypot(*(radar.detection_m - radar.centre_m)[:, :2].T)
    assert np.all(off < 2.8) and np.median(off) < 1.2
    # the box is the projected 3D box: its centre lies near the projected centre
    box_centre = (camera.boxes_px[:, :2] + camera.boxes_px[:, 2:]) / 2
    assert np.median(np.abs(box_centre - camera.centre_uv_px)) < 10.0
    assert all(k.startswith(f"{log}:") for k in camera.object_key)
