"""Tests of radlog.calib.matching: assignment, trackers, votes, the bearing cue and the point pair."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radlog.calib.matching import (
    BearingOffset,
    BoxTracker,
    MatchConfig,
    MatchVoter,
    RadarTracker,
    assign,
    assign_strongest,
    bearing_gate,
    box_bearing_rad,
    box_iou,
    class_extent_m,
    correspondence_points,
    occluded_boxes,
)
from radlog.errors import ConfigError


def test_assign_is_one_to_one_and_maximises_log_odds() -> None:
    # greedy would take (0, 0) = 0.9 and leave row 1 with 0.55; the optimum pairs 0-1 and 1-0
    p = np.array([[0.9, 0.85], [0.8, 0.1]])
    rows, cols = assign(p, 0.5)
    assert rows.tolist() == [0, 1]
    assert cols.tolist() == [1, 0]


def test_assign_threshold_leaves_weak_pairs_unassigned() -> None:
    p = np.array([[0.95, 0.2, 0.1], [0.3, 0.4, 0.45], [0.1, 0.1, 0.7]])
    rows, cols = assign(p, 0.5)
    assert list(zip(rows.tolist(), cols.tolist(), strict=True)) == [(0, 0), (2, 2)]
    rows, cols = assign(p, 0.96)
    assert rows.size == 0 and cols.size == 0


def test_assign_empty_and_rectangular() -> None:
    r, c = assign(np.zeros((0, 3)), 0.5)
    assert r.size == 0 and c.size == 0
    r, c = assign(np.array([[0.6], [0.9], [0.7]]), 0.5)
    assert r.tolist() == [1] and c.tolist() == [0]


def test_box_iou() -> None:
    a = np.array([[0, 0, 10, 10]], dtype=float)
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]], dtype=float)
    np.testing.assert_allclose(box_iou(a, b), [[1.0, 50 / 150, 0.0]])


def test_radar_tracker_keeps_ids_of_moving_points() -> None:
    tr = RadarTracker(gate_m=1.0, max_missed=2)
    ids0 = tr.update(np.array([[0.0, 10.0], [5.0, 20.0]]), 0.0)
    ids1 = tr.update(np.array([[5.0, 20.3], [0.0, 10.3]]), 0.1)  # order swapped, both moving 3 m/s
    assert ids1.tolist() == [ids0[1], ids0[0]]
    ids2 = tr.update(np.array([[0.0, 10.6], [5.0, 20.6], [-8.0, 5.0]]), 0.2)
    assert ids2[:2].tolist() == [ids0[0], ids0[1]]
    assert ids2[2] not in ids0.tolist()


def test_radar_tracker_drops_tracks_after_max_missed() -> None:
    tr = RadarTracker(gate_m=1.0, max_missed=1)
    first = tr.update(np.array([[0.0, 10.0]]), 0.0)
    tr.update(np.zeros((0, 2)), 0.1)
    tr.update(np.zeros((0, 2)), 0.2)
    again = tr.update(np.array([[0.0, 10.0]]), 0.3)
    assert again[0] != first[0]


def test_box_tracker_rates() -> None:
    tr = BoxTracker(min_iou=0.3, max_missed=2, smoothing=0.0)
    h0 = 100.0
    out = None
    for k in range(4):
        h = h0 * math.exp(0.5 * k * 0.1)  # growing at d ln h / dt = 0.5 /s, centre moving 20 px/s right
        cu = 500 + 20 * k * 0.1
        out = tr.update(np.array([[cu - 30, 300 - h / 2, cu + 30, 300 + h / 2]]), k * 0.1)
    assert out is not None
    assert out.age[0] == 4
    assert out.log_height_rate[0] == pytest.approx(0.5, rel=1e-6)
    assert out.u_rate_px_per_s[0] == pytest.approx(20.0, rel=1e-6)
    assert out.v_rate_px_per_s[0] == pytest.approx(0.0, abs=1e-9)


def test_voter_needs_consistent_votes_of_the_camera_track() -> None:
    v = MatchVoter(window_frames=5, min_votes=3, gate_m=1.0, speed_mps=0.0)
    here = np.array([[0.0, 10.0]])
    for k in range(2):
        v.add(np.array([7]), here, 0.1 * k)
        assert not v.confirmed(np.array([7]), here, 0.1 * k)[0]  # not yet min_votes
    v.add(np.array([7]), here + np.array([0.3, 0.0]), 0.2)
    assert v.confirmed(np.array([7]), here + np.array([0.3, 0.0]), 0.2)[0]
    # a vote elsewhere (another object) is not consistent with the track's history
    far = here + np.array([5.0, 0.0])
    v.add(np.array([7]), far, 0.3)
    assert not v.confirmed(np.array([7]), far, 0.3)[0]
    # other camera tracks do not count
    assert not v.confirmed(np.array([8]), here, 0.3)[0]


def test_voter_window_forgets_and_majority_is_required() -> None:
    v = MatchVoter(window_frames=4, min_votes=2, gate_m=1.0, speed_mps=0.0)
    a, b = np.array([[0.0, 10.0]]), np.array([[6.0, 10.0]])
    for k in range(4):
        v.add(np.array([1]), a, 0.1 * k)
    for k in range(4, 6):
        v.add(np.array([1]), b, 0.1 * k)
    # window: a, a, b, b -> b has 2 consistent votes but not more than half
    assert not v.confirmed(np.array([1]), b, 0.5)[0]
    v.add(np.array([1]), b, 0.6)
    assert v.confirmed(np.array([1]), b, 0.6)[0]  # window a, b, b, b


def test_voter_allows_for_motion() -> None:
    v = MatchVoter(window_frames=10, min_votes=3, gate_m=0.5, speed_mps=3.0)
    for k in range(3):
        xy = np.array([[0.0, 10.0 + 2.0 * 0.1 * k]])  # 2 m/s
        v.add(np.array([0]), xy, 0.1 * k)
    assert v.confirmed(np.array([0]), xy, 0.2)[0]


def test_bearing_offset_is_the_weighted_mode_and_gate() -> None:
    b = BearingOffset(min_weight=5.0)
    assert b.offset_rad is None
    np.testing.assert_array_equal(bearing_gate(np.zeros(2), np.zeros(3), None, 0.05), np.ones((2, 3)))
    rng = np.random.default_rng(0)
    for _ in range(30):
        true = np.radians(4.0) + rng.normal(0, np.radians(1.0), size=3)
        wrong = rng.uniform(np.radians(-30), np.radians(30), size=6)
        b.add(np.concatenate([true, wrong]), np.concatenate([np.full(3, 0.8), np.full(6, 0.4)]))
    assert b.offset_rad is not None
    assert math.degrees(b.offset_rad) == pytest.approx(4.0, abs=1.0)
    g = bearing_gate(np.array([0.3]), np.array([0.3 - b.offset_rad, -0.2]), b.offset_rad, 0.05)
    assert g[0, 0] == pytest.approx(1.0)
    assert g[0, 1] < 1e-6


def test_bearing_gate_is_one_sided_for_boxes_the_border_cuts() -> None:
    """A box cut on the left shows its object's right part: a radar azimuth left of the visible centre is not
    penalised, one right of it is, as for any box; mirrored for a box cut on the right."""
    az = np.array([-0.2, 0.2])  # rad: left, right of every box's visible centre (bearing 0)
    br = np.zeros(3)
    left, right = np.array([True, False, False]), np.array([False, True, False])
    g = bearing_gate(az, br, 0.0, 0.05, open_left=left, open_right=right)
    plain = bearing_gate(az, br, 0.0, 0.05)
    assert g[0, 0] == 1.0 and g[1, 0] == pytest.approx(plain[1, 0])  # cut on the left
    assert g[1, 1] == 1.0 and g[0, 1] == pytest.approx(plain[0, 1])  # cut on the right
    np.testing.assert_array_equal(g[:, 2], plain[:, 2])  # not cut
    assert plain[0, 0] < 1e-3


def test_box_bearing() -> None:
    boxes = np.array([[590.0, 0, 610, 10], [1090, 0, 1110, 10]])
    np.testing.assert_allclose(box_bearing_rad(boxes, 1000.0, 600.0), [0.0, math.atan(0.5)])


def test_correspondence_points_move_to_object_centre() -> None:
    pts = np.array([[0.0, 10.0, 0.5], [3.0, 4.0, np.nan]])
    boxes = np.array([[100, 200, 300, 260], [10, 20, 30, 80]], dtype=float)
    p, uv = correspondence_points(pts, boxes, ["car", "person"])
    car, person = class_extent_m("car"), class_extent_m("person")
    d_car = 0.25 * (car[0] + car[1])
    d_person = 0.25 * (person[0] + person[1])
    np.testing.assert_allclose(p[0], [0.0, 10.0 + d_car, 0.5 * (10 + d_car) / 10])  # along the line of sight
    np.testing.assert_allclose(np.linalg.norm(p[1, :2]), 5.0 + d_person)
    np.testing.assert_allclose(math.atan2(p[1, 0], p[1, 1]), math.atan2(3.0, 4.0))
    assert math.isnan(p[1, 2])
    np.testing.assert_allclose(uv, [[200, 230], [20, 50]])


def test_match_config_validation() -> None:
    MatchConfig().validate()
    with pytest.raises(ConfigError):
        MatchConfig(threshold=1.5).validate()
    with pytest.raises(ConfigError):
        MatchConfig(window_frames=3, min_votes=4).validate()
    with pytest.raises(ConfigError, match="occlusion"):
        MatchConfig(occlusion_max_overlap=1.5).validate()


def test_assign_prefers_one_strong_pair_to_two_weak_ones() -> None:
    p = np.array([[0.9, 0.6], [0.6, 0.0]])
    rows, cols = assign(p, 0.5)
    assert list(zip(rows.tolist(), cols.tolist(), strict=True)) == [(0, 0)]


def test_occluded_boxes_are_those_a_nearer_box_covers() -> None:
    boxes = np.array(
        [
            [1178.0, 277.0, 1274.0, 351.0],  # a parked car far off, its left part behind a passing car
            [880.0, 265.0, 1237.0, 408.0],  # the passing car: bottom edge lower, nearer
            [100.0, 200.0, 180.0, 400.0],  # a person on their own
            [150.0, 150.0, 400.0, 300.0],  # a car behind the person (bottom edge higher): 8 % covered
        ]
    )
    # 61 % of the parked car's box lies inside the nearer car's
    np.testing.assert_array_equal(occluded_boxes(boxes, 0.6), [True, False, False, False])
    np.testing.assert_array_equal(occluded_boxes(boxes, 0.65), [False, False, False, False])
    np.testing.assert_array_equal(occluded_boxes(boxes, 0.05), [True, False, False, True])
    # the nearer box is never the occluded one, however much the farther one overlaps it
    assert not occluded_boxes(boxes[[1, 0]], 0.0)[0]
    assert not occluded_boxes(boxes, 1.0).any() and occluded_boxes(np.zeros((0, 4)), 0.2).shape == (0,)


def test_established_pairs_are_those_the_window_already_confirms() -> None:
    v = MatchVoter(window_frames=6, min_votes=3, gate_m=1.0, speed_mps=0.0)
    here, far = np.array([0.0, 10.0]), np.array([5.0, 10.0])
    for k in range(3):
        v.add(np.array([7, 8]), np.array([here, far]), 0.1 * k)
    near, aside = here + np.array([0.4, 0.0]), here + np.array([3.0, 0.0])
    points = np.array([near, far, aside])  # near track 7's votes, at track 8's, near neither
    est = v.established(np.array([7, 8, 9]), points, 0.3)
    assert est.tolist() == [[True, False, False], [False, True, False], [False, False, False]]
    assert v.established(np.array([7]), np.zeros((0, 2)), 0.3).shape == (0, 1)
    # a track whose votes split between two places is established at neither
    for k in range(3, 6):
        v.add(np.array([7]), np.array([far]), 0.1 * k)
    assert not v.established(np.array([7]), np.array([here, far]), 0.6).any()


def test_assign_strongest_takes_weak_allowed_pairs_one_to_one() -> None:
    prob = np.array([[0.3, 0.25], [0.28, 0.1], [0.9, 0.9]])
    allowed = np.array([[True, True], [True, True], [False, False]])
    rows, cols = assign_strongest(prob, allowed, 0.2)
    assert list(zip(rows.tolist(), cols.tolist(), strict=True)) == [(0, 1), (1, 0)]  # 0.25 + 0.28 > 0.3 + 0.1
    rows, cols = assign_strongest(prob, allowed, 0.29)
    assert list(zip(rows.tolist(), cols.tolist(), strict=True)) == [(0, 0)]
    assert assign_strongest(prob, np.zeros_like(allowed), 0.1)[0].size == 0
    with pytest.raises(ValueError, match="alike"):
        assign_strongest(prob, allowed[:2], 0.1)


def test_continue_threshold_must_lie_below_the_threshold() -> None:
    MatchConfig(continue_threshold=0.2).validate()
    for bad in (0.0, 0.6, -0.1):
        with pytest.raises(ConfigError, match="continuation"):
            MatchConfig(continue_threshold=bad).validate()
