"""Radar-to-image matching without an extrinsic: assignment, tracks, votes, and the correspondence point.

Pure numpy (no MCAP).  The match stage (:mod:`radlog.stages.match`) feeds it, frame by frame, the radar
detections of one radar frame and the boxes of the image paired with it, plus a score matrix
``P[i, j]`` = probability that radar detection ``i`` and box ``j`` are the same object (the discriminator,
:mod:`radlog.models.discriminator`).  Then:

1. :func:`assign` — a one-to-one assignment maximising the summed log-odds (Hungarian,
   ``scipy.optimize.linear_sum_assignment``), keeping only pairs with ``P >= threshold``.
2. :class:`RadarTracker` / :class:`BoxTracker` — tracks on both sides (nearest neighbour in the radar's
   x/y plane with a velocity prediction; greedy IoU for boxes), so that a detection keeps its identity from
   frame to frame.
3. :class:`MatchVoter` — each frame's assignment is a vote of the camera track for a radar position; over a
   sliding window of frames a match must agree (same place, allowing for motion) with at least ``min_votes``
   votes of its camera track, and with most of them, before its correspondence is emitted.  A single frame's
   confusion (two cars at similar range) is outvoted by the frames around it.
4. Where on the object the correspondence lies: the match stage uses the fitted point-pair model
   (:mod:`radlog.calib.point_model`); :func:`correspondence_points` is the fixed rule it replaced (the radar point
   pushed back by half the class depth, the box centre), kept for scripts that use it.

The bearing cue: without an extrinsic, the radar azimuth and the box's horizontal bearing ``atan((u - cx)/fx)``
differ by the unknown mount yaw (plus parallax).  :class:`BearingOffset` estimates that common offset as the
mode of a probability-weighted histogram of all candidate pairs' differences, and :func:`bearing_gate` then
turns the residual into a likelihood factor; until the histogram holds enough weight the gate is 1 (no cue).
The same would hold for elevation against the vertical bearing (mount pitch); the radar's elevation is poor,
so only the horizontal bearing is used.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import ConfigError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Class-typical extents (length, width, height) in m, for the correspondence point and the size cue.
CLASS_EXTENTS_M: dict[str, tuple[float, float, float]] = {
    "car": (4.5, 1.8, 1.5),
    "person": (0.5, 0.5, 1.75),
    "cyclist": (1.8, 0.6, 1.7),
}
#: Extent used for a class not in :data:`CLASS_EXTENTS_M`.
DEFAULT_EXTENT_M: tuple[float, float, float] = (1.0, 1.0, 1.5)


def class_extent_m(class_name: str) -> tuple[float, float, float]:
    """(length, width, height) m typical of ``class_name``."""
    return CLASS_EXTENTS_M.get(class_name, DEFAULT_EXTENT_M)


# ------------------------------------------------------------------------------------------------ assignment


@dataclass(frozen=True)
class MatchConfig:
    """Options of the matcher (``radlog match``)."""

    threshold: float = 0.5
    """A pair is assigned only when the discriminator's probability is at least this."""
    window_frames: int = 15
    """Sliding window of the votes (radar frames)."""
    min_votes: int = 5
    """Votes a (radar track, camera track) pair needs in the window before it yields correspondences."""
    lookahead_frames: int = 0
    """Frames after a frame whose votes count in its decision (0: causal, decided at once); the window then
    spans ``window_frames - 1 - lookahead_frames`` frames before it and ``lookahead_frames`` after.  On the
    held-out parking-lot minute, 7 raised recall 0.698 -> 0.711 and lowered precision 0.885 -> 0.864."""
    border_margin_px: float = 2.0
    """A box within this many px of the image border is cut by it: its centre is not the image of the object's
    centre, so it yields no correspondence (it is still tracked and matched: its pair has ``cut_by`` set), and the
    bearing cue only bounds the object's bearing on the cut side.  Negative: keep every box."""
    occlusion_max_overlap: float = 0.3
    """A box whose area is covered by more than this fraction by a nearer box (one whose bottom edge lies lower in
    the image: on a ground plane seen from above, the nearer object) shows only the part left visible, and its
    centre is not the image of the object's centre: like a cut box, it yields no correspondence (it is still
    tracked and matched).  1: keep every box.  On the 8 held-out parking-lot minutes (0.3, set before they were
    run), precision 0.966-0.993 -> 0.988-0.997 and the mean rotation error 0.41 -> 0.35 deg."""
    cut_pairs: bool = True
    """Write the matches that yield no correspondence (a cut box or radar extent) to /calib/pairs too, with
    their ``cut_by`` reason: the matcher's identity decision for every object seen on both sides (for audits and
    fusion); the solver leaves them out.  False: only correspondences."""
    radar_range_margin_bins: int = 1
    """A radar detection whose extent reaches within this many bins of the cube's last range bin is cut by the
    radar's range limit: its point is nearer than the object's centre, so, like a cut box, it yields no
    correspondence (it is still tracked and matched).  Negative: keep every detection."""
    radar_gate_m: float = 2.0
    """Radar track association: largest distance (m, x/y plane) from the predicted position."""
    continue_threshold: float | None = 0.2
    """Track continuation (a second, lower threshold): a box left unassigned at ``threshold`` whose camera track
    is established (at least ``min_votes`` of its votes in the window, and most of them, agree with a radar
    detection left unassigned) is assigned that detection when their probability is at least this; the
    strongest such pairs, one to one.  The frames where a tracked car is seen end-on, or far, score low; the
    votes vouch for them.  None: off (one threshold).  On the parking-lot minutes (seeds 0-7; 0.1 on seed 0,
    0.2, 0.3 and 0.35 tried on them), 0.2 raised recall 0.850-0.977 -> 0.908-0.985 and lowered precision
    0.980-0.996 -> 0.977-0.996; the mean rotation error went 0.39 -> 0.36 deg."""
    min_box_score: float = 0.4
    """Boxes whose detector score is below this are tracked but not matched (every pair with them scores 0, and
    they give the bearing cue nothing).  A weak box is most often a false one (part of a car, two objects merged,
    a box left over beside a cut one), and the votes and the continuation carry a track through the frames where
    its true box scores low.  0: every box the detector kept (its own threshold is 0.3).  Chosen on seed 0 of the
    parking-lot minutes, whose false matches were mostly weak boxes (0.4, then checked on seeds 1-9): precision
    0.977-0.995 -> 0.981-0.997 on seeds 0-9 (seed 0: 0.977 -> 0.981), recall within 0.005 (down to 0.906 on seed
    6), rotation error within 0.04 deg (mean of seeds 0-7 0.361 -> 0.371 deg)."""
    vote_gate_m: float = 1.5
    """Votes agree when their radar points lie this close (m, x/y plane), plus ``vote_speed_mps`` * time apart."""
    vote_speed_mps: float = 3.0
    """Object speed (m/s) allowed for between votes at different times."""
    radar_max_missed: int = 5
    """Frames a radar track survives without a detection."""
    box_min_iou: float = 0.3
    """Camera track association: smallest IoU with the track's last box."""
    box_max_missed: int = 5
    """Images a camera track survives without a box."""
    bearing_sigma_rad: float = math.radians(5.0)
    """Spread of (radar azimuth - box bearing - mount yaw offset) for true matches (rad)."""
    bearing_min_weight: float = 20.0
    """Summed candidate weight (probabilities) needed before the bearing offset is estimated and used."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        if not 0.0 < self.threshold < 1.0:
            raise ConfigError(f"match threshold must be in (0, 1), got {self.threshold}")
        if self.window_frames < 1 or self.min_votes < 1 or self.min_votes > self.window_frames:
            raise ConfigError(f"votes: need 1 <= min_votes ({self.min_votes}) <= window_frames ({self.window_frames})")
        if not 0 <= self.lookahead_frames < self.window_frames:
            raise ConfigError(
                f"lookahead: need 0 <= lookahead ({self.lookahead_frames}) < window_frames ({self.window_frames})"
            )
        if self.radar_gate_m <= 0 or self.bearing_sigma_rad <= 0:
            raise ConfigError("radar gate and bearing sigma must be > 0")
        if not 0.0 < self.box_min_iou < 1.0:
            raise ConfigError(f"box IoU must be in (0, 1), got {self.box_min_iou}")
        if self.radar_max_missed < 0 or self.box_max_missed < 0 or self.bearing_min_weight < 0:
            raise ConfigError("missed-frame limits and bearing_min_weight must be >= 0")
        if not 0.0 <= self.occlusion_max_overlap <= 1.0:
            raise ConfigError(f"occlusion overlap must be in [0, 1], got {self.occlusion_max_overlap}")
        if not 0.0 <= self.min_box_score <= 1.0:
            raise ConfigError(f"min box score must be in [0, 1], got {self.min_box_score}")
        if self.continue_threshold is not None and not 0.0 < self.continue_threshold <= self.threshold:
            raise ConfigError(
                f"continuation threshold must be in (0, threshold {self.threshold}], got {self.continue_threshold}"
            )


def occluded_boxes(boxes_px: FloatArray, max_overlap: float) -> npt.NDArray[np.bool_]:
    """``[K]``: boxes ``[K, 4]`` (x_min, y_min, x_max, y_max) covered by more than ``max_overlap`` of their area by
    one nearer box of the same image — one whose bottom edge lies lower (on a ground plane seen from above the
    objects, the nearer object hides the farther).  ``max_overlap >= 1``: none.
    """
    b = np.asarray(boxes_px, dtype=np.float64).reshape(-1, 4)
    if max_overlap >= 1.0 or b.shape[0] < 2:
        return np.zeros(b.shape[0], dtype=bool)
    covered = _box_intersections(b, b) / np.maximum(_box_areas(b), 1e-9)[:, None]  # [j, k]: part of j inside k
    nearer = b[None, :, 3] > b[:, None, 3]  # k's bottom edge below j's
    return np.asarray(((covered > max_overlap) & nearer).any(axis=1), dtype=bool)


def assign(prob: FloatArray, threshold: float) -> tuple[IntArray, IntArray]:
    """One-to-one assignment of rows (radar) to columns (boxes) from ``prob [N, M]`` in [0, 1].

    Maximises the summed log-odds ``log(p / (1 - p))`` over the chosen pairs, among pairs with
    ``prob >= threshold`` (a pair with ``p <= 0.5`` never helps the sum, so thresholds below 0.5 act as 0.5).
    Every row may also stay unassigned (a zero-cost dummy column of its own), so the solver never takes two
    weak pairs in place of one strong one just to assign more rows.  Returns ``(rows [K], cols [K])``, sorted
    by row.
    """
    p = np.asarray(prob, dtype=np.float64)
    if p.ndim != 2:
        raise ValueError(f"prob must be [N, M], got shape {p.shape}")
    if p.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    eps = 1e-9
    q = np.clip(p, eps, 1 - eps)
    logit = np.log(q) - np.log1p(-q)
    return _assign_allowed(logit, (p >= threshold) & (logit > 0))


def _assign_allowed(gain: FloatArray, ok: npt.NDArray[np.bool_]) -> tuple[IntArray, IntArray]:
    """The one-to-one assignment of rows to columns of ``gain [N, M]`` that maximises the summed gain over
    ``ok [N, M]`` pairs; every row may also stay unassigned (a zero-cost dummy column of its own).  Returns
    ``(rows [K], cols [K])``, sorted by row, of ``ok`` pairs only."""
    from scipy.optimize import linear_sum_assignment

    n, m = gain.shape
    big = 1e9
    cost = np.full((n, m + n), big)
    cost[:, :m] = np.where(ok, -gain, big)
    cost[np.arange(n), m + np.arange(n)] = 0.0
    rows, cols = linear_sum_assignment(cost)
    keep = cols < m
    rows, cols = rows[keep], cols[keep]
    keep = ok[rows, cols]
    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)


# ------------------------------------------------------------------------------------------------ trackers


def _box_areas(b: FloatArray) -> FloatArray:
    """``[N]`` areas of boxes ``[N, 4]`` (px², 0 for an empty box)."""
    return np.asarray(np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None), dtype=np.float64)


def _box_intersections(a: FloatArray, b: FloatArray) -> FloatArray:
    """``[N, M]`` intersection areas (px²) of boxes ``a [N, 4]`` and ``b [M, 4]``."""
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    return np.asarray(np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None), dtype=np.float64)


def box_iou(a: FloatArray, b: FloatArray) -> FloatArray:
    """IoU of boxes ``a [N, 4]`` and ``b [M, 4]`` (x_min, y_min, x_max, y_max px) -> ``[N, M]``."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    inter = _box_intersections(a, b)
    union = _box_areas(a)[:, None] + _box_areas(b)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


@dataclass
class _RadarTrack:
    track_id: int
    xy_m: FloatArray
    v_xy_mps: FloatArray
    t_s: float
    missed: int = 0
    hits: int = 1


class RadarTracker:
    """Nearest-neighbour tracks of radar detections in the x/y plane (constant-velocity prediction)."""

    def __init__(self, gate_m: float = 2.0, max_missed: int = 5) -> None:
        self.gate_m = gate_m
        self.max_missed = max_missed
        self._tracks: list[_RadarTrack] = []
        self._next_id = 0

    def update(self, xy_m: FloatArray, t_s: float) -> IntArray:
        """Associate the detections ``xy_m [N, 2]`` (m) of the frame at ``t_s`` (s); returns track ids ``[N]``."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        ids = np.full(xy.shape[0], -1, dtype=np.int64)
        if self._tracks and xy.shape[0]:
            pred = np.array([tr.xy_m + tr.v_xy_mps * (t_s - tr.t_s) for tr in self._tracks])
            dist = np.linalg.norm(pred[:, None, :] - xy[None, :, :], axis=-1)
            rows, cols = _greedy_min(dist, self.gate_m)
            for r, c in zip(rows, cols, strict=True):
                tr = self._tracks[r]
                dt = t_s - tr.t_s
                if dt > 0:
                    v_new = (xy[c] - tr.xy_m) / dt
                    tr.v_xy_mps = v_new if tr.hits == 1 else 0.6 * tr.v_xy_mps + 0.4 * v_new
                tr.xy_m, tr.t_s = xy[c].copy(), t_s
                tr.missed, tr.hits = 0, tr.hits + 1
                ids[c] = tr.track_id
            matched = set(rows.tolist())
            for k, tr in enumerate(self._tracks):
                if k not in matched:
                    tr.missed += 1
        else:
            for tr in self._tracks:
                tr.missed += 1
        for c in np.flatnonzero(ids < 0):
            self._tracks.append(_RadarTrack(self._next_id, xy[c].copy(), np.zeros(2), t_s))
            ids[c] = self._next_id
            self._next_id += 1
        self._tracks = [tr for tr in self._tracks if tr.missed <= self.max_missed]
        return ids


@dataclass
class _BoxTrack:
    track_id: int
    box: FloatArray
    t_s: float
    log_h_rate: float = 0.0
    u_rate: float = 0.0
    v_rate: float = 0.0
    missed: int = 0
    hits: int = 1


class BoxTracks(NamedTuple):
    """What :meth:`BoxTracker.update` tells about each box of an image."""

    track_id: IntArray
    """``[M]`` track ids."""
    log_height_rate: FloatArray
    """``[M]`` d ln(box height)/dt (1/s; positive when the box grows, i.e. the object approaches); 0 when new."""
    u_rate_px_per_s: FloatArray
    """``[M]`` horizontal motion of the box centre (px/s); 0 when new."""
    v_rate_px_per_s: FloatArray
    """``[M]`` vertical motion of the box centre (px/s); 0 when new."""
    age: IntArray
    """``[M]`` images the track has been seen in (1 when new)."""

    @classmethod
    def untracked(cls, m: int) -> BoxTracks:
        """``m`` boxes before any tracking: track id -1, no motion, age 0."""
        zeros = np.zeros(m)
        return cls(np.full(m, -1, dtype=np.int64), zeros, zeros, zeros, np.zeros(m, dtype=np.int64))


class BoxTracker:
    """Greedy-IoU tracks of image boxes, with smoothed box-scale and centre rates."""

    def __init__(self, min_iou: float = 0.3, max_missed: int = 5, smoothing: float = 0.5) -> None:
        self.min_iou = min_iou
        self.max_missed = max_missed
        self.smoothing = smoothing
        self._tracks: list[_BoxTrack] = []
        self._next_id = 0

    def update(self, boxes_px: FloatArray, t_s: float) -> BoxTracks:
        """Associate the boxes ``[M, 4]`` (px) of the image at ``t_s`` (s)."""
        boxes = np.asarray(boxes_px, dtype=np.float64).reshape(-1, 4)
        m = boxes.shape[0]
        ids = np.full(m, -1, dtype=np.int64)
        rate = np.zeros(m)
        ur = np.zeros(m)
        vr = np.zeros(m)
        age = np.ones(m, dtype=np.int64)
        if self._tracks and m:
            iou = box_iou(np.array([tr.box for tr in self._tracks]), boxes)
            rows, cols = _greedy_min(-iou, -self.min_iou)
            a = self.smoothing
            for r, c in zip(rows, cols, strict=True):
                tr = self._tracks[r]
                dt = t_s - tr.t_s
                if dt > 0:
                    h0 = max(tr.box[3] - tr.box[1], 1.0)
                    h1 = max(boxes[c, 3] - boxes[c, 1], 1.0)
                    new_rate = math.log(h1 / h0) / dt
                    cu0, cv0 = (tr.box[0] + tr.box[2]) / 2, (tr.box[1] + tr.box[3]) / 2
                    cu1, cv1 = (boxes[c, 0] + boxes[c, 2]) / 2, (boxes[c, 1] + boxes[c, 3]) / 2
                    nu, nv = (cu1 - cu0) / dt, (cv1 - cv0) / dt
                    if tr.hits == 1:
                        tr.log_h_rate, tr.u_rate, tr.v_rate = new_rate, nu, nv
                    else:
                        tr.log_h_rate = a * tr.log_h_rate + (1 - a) * new_rate
                        tr.u_rate = a * tr.u_rate + (1 - a) * nu
                        tr.v_rate = a * tr.v_rate + (1 - a) * nv
                tr.box, tr.t_s = boxes[c].copy(), t_s
                tr.missed, tr.hits = 0, tr.hits + 1
                ids[c], rate[c], ur[c], vr[c], age[c] = tr.track_id, tr.log_h_rate, tr.u_rate, tr.v_rate, tr.hits
            matched = set(rows.tolist())
            for k, tr in enumerate(self._tracks):
                if k not in matched:
                    tr.missed += 1
        else:
            for tr in self._tracks:
                tr.missed += 1
        for c in np.flatnonzero(ids < 0):
            self._tracks.append(_BoxTrack(self._next_id, boxes[c].copy(), t_s))
            ids[c] = self._next_id
            self._next_id += 1
        self._tracks = [tr for tr in self._tracks if tr.missed <= self.max_missed]
        return BoxTracks(ids, rate, ur, vr, age)


def _greedy_min(cost: FloatArray, gate: float) -> tuple[IntArray, IntArray]:
    """Greedy one-to-one pairs of smallest ``cost [N, M]`` with ``cost <= gate``."""
    c = np.array(cost, dtype=np.float64, copy=True)
    rows: list[int] = []
    cols: list[int] = []
    if c.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order = np.argsort(c, axis=None)
    used_r: set[int] = set()
    used_c: set[int] = set()
    for flat in order:
        if c.flat[flat] > gate:
            break
        r, k = divmod(int(flat), c.shape[1])
        if r in used_r or k in used_c:
            continue
        used_r.add(r)
        used_c.add(k)
        rows.append(r)
        cols.append(k)
    return np.asarray(rows, np.int64), np.asarray(cols, np.int64)


def assign_strongest(prob: FloatArray, allowed: npt.NDArray[np.bool_], threshold: float) -> tuple[IntArray, IntArray]:
    """One-to-one assignment maximising the summed probability over the pairs of ``prob [N, M]`` that are
    ``allowed [N, M]`` and at least ``threshold`` (any threshold: unlike :func:`assign`'s log-odds, a weak pair
    still adds).  Returns ``(rows [K], cols [K])``, sorted by row."""
    p = np.asarray(prob, dtype=np.float64)
    mask = np.asarray(allowed, dtype=bool)
    if p.ndim != 2 or mask.shape != p.shape:
        raise ValueError(f"prob and allowed must be [N, M] alike, got {p.shape} and {mask.shape}")
    ok = mask & (p >= threshold)
    if not ok.any():
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return _assign_allowed(p, ok)


# ------------------------------------------------------------------------------------------------ votes


@dataclass
class MatchVoter:
    """Votes of per-frame assignments over a sliding window of frames, keyed by camera track.

    A radar object often yields several detections that trade places from frame to frame (a car's wheel
    house, bumper, mirror), so radar track ids are unstable identities to vote on.  Each frame's assignment is
    instead a vote "camera track ``c`` saw a radar detection at ``xy``"; a current assignment is confirmed when,
    in the window, at least ``min_votes`` earlier or current votes of the same camera track lie within
    ``gate_m + speed_mps * |dt|`` of it (the same radar object, allowing for its motion), and those make up
    more than half of the camera track's votes (a box that keeps switching between objects is not trusted).
    """

    window_frames: int = 15
    """Frames in the window."""
    min_votes: int = 5
    """Consistent votes a match needs (the current one included)."""
    gate_m: float = 1.5
    """Largest distance (m, radar x/y plane) between consistent votes, at zero time apart."""
    speed_mps: float = 15.0
    """Largest object speed (m/s) allowed for between votes at different times."""
    _frames: deque[list[tuple[int, float, float, float]]] = field(default_factory=deque)

    def add(self, camera_tracks: IntArray, xy_m: FloatArray, t_s: float) -> None:
        """Record one frame's assignments: camera track ids ``[K]`` and the assigned radar points ``[K, 2]`` (m)."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        self._frames.append(
            [(int(c), float(p[0]), float(p[1]), float(t_s)) for c, p in zip(camera_tracks, xy, strict=True)]
        )
        while len(self._frames) > self.window_frames:
            self._frames.popleft()

    def _votes_by_track(self) -> dict[int, list[tuple[float, float, float]]]:
        """The window's votes ``(x_m, y_m, t_s)``, by camera track."""
        votes: dict[int, list[tuple[float, float, float]]] = {}
        for frame in self._frames:
            for c, x, y, t in frame:
                votes.setdefault(c, []).append((x, y, t))
        return votes

    def established(self, camera_tracks: IntArray, xy_m: FloatArray, t_s: float) -> npt.NDArray[np.bool_]:
        """``[N, M]`` whether radar point ``xy_m[n]`` (m, ``[N, 2]``) at ``t_s`` agrees with at least ``min_votes``
        of the window's votes of camera track ``camera_tracks[m]`` (``[M]``), and with most of them: a pair the
        votes already confirm, before this frame votes (track continuation)."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        tracks = np.asarray(camera_tracks, dtype=np.int64).reshape(-1)
        out = np.zeros((xy.shape[0], tracks.size), dtype=bool)
        if xy.shape[0] == 0 or tracks.size == 0:
            return out
        votes = self._votes_by_track()
        for m, track in enumerate(tracks.tolist()):
            v = np.asarray(votes.get(track, []), dtype=np.float64).reshape(-1, 3)
            if v.shape[0] < self.min_votes:
                continue
            d = np.hypot(v[None, :, 0] - xy[:, None, 0], v[None, :, 1] - xy[:, None, 1])  # [N, V]
            consistent = np.count_nonzero(d <= self.gate_m + self.speed_mps * np.abs(v[None, :, 2] - t_s), axis=1)
            out[:, m] = (consistent >= self.min_votes) & (2 * consistent > v.shape[0])
        return out

    def confirmed(self, camera_tracks: IntArray, xy_m: FloatArray, t_s: float) -> npt.NDArray[np.bool_]:
        """``[K]`` whether each current assignment (already added) is confirmed by the window's votes."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        votes = self._votes_by_track()
        out = np.zeros(xy.shape[0], dtype=bool)
        for k, c in enumerate(camera_tracks):
            v = np.asarray(votes.get(int(c), []), dtype=np.float64).reshape(-1, 3)
            if v.shape[0] == 0:
                continue
            d = np.hypot(v[:, 0] - xy[k, 0], v[:, 1] - xy[k, 1])
            consistent = int(np.count_nonzero(d <= self.gate_m + self.speed_mps * np.abs(v[:, 2] - t_s)))
            out[k] = consistent >= self.min_votes and 2 * consistent > v.shape[0]
        return out


# ------------------------------------------------------------------------------------------------ bearing cue


def box_bearing_rad(boxes_px: FloatArray, fx_px: float, cx_px: float) -> FloatArray:
    """Horizontal bearing ``atan((u_centre - cx) / fx)`` (rad, positive right) of boxes ``[M, 4]``."""
    b = np.asarray(boxes_px, dtype=np.float64).reshape(-1, 4)
    return np.arctan(((b[:, 0] + b[:, 2]) / 2 - cx_px) / fx_px)


@dataclass
class BearingOffset:
    """Running estimate of the common (radar azimuth - box bearing) offset: the mount's yaw, plus parallax.

    Every frame adds all its candidate pairs' differences, weighted by their discriminator probability, to a
    histogram that forgets old frames (factor ``decay`` per frame).  True pairs agree on one offset and false
    pairs spread over all of them, so the histogram's smoothed mode is the offset — without trusting any single
    match (a first wrong match cannot lock the estimate in).
    """

    min_weight: float = 20.0
    """Summed weight the histogram needs before :attr:`offset_rad` is known."""
    decay: float = 0.995
    """Per-frame forgetting factor of the histogram."""
    span_rad: float = math.radians(45.0)
    """Offsets considered: ``[-span, span]``."""
    bin_rad: float = math.radians(0.5)
    """Histogram bin width."""
    smooth_rad: float = math.radians(2.0)
    """Gaussian smoothing of the histogram before taking the mode."""
    _hist: FloatArray | None = None

    def _edges(self) -> int:
        return round(2 * self.span_rad / self.bin_rad)

    def add(self, differences_rad: FloatArray, weights: FloatArray) -> None:
        """Add one frame's candidate differences (rad) with their weights (same shapes)."""
        nb = self._edges()
        if self._hist is None:
            self._hist = np.zeros(nb)
        self._hist *= self.decay
        d = np.asarray(differences_rad, dtype=np.float64).reshape(-1)
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        idx = np.floor((d + self.span_rad) / self.bin_rad).astype(np.int64)
        ok = (idx >= 0) & (idx < nb) & np.isfinite(w)
        np.add.at(self._hist, idx[ok], w[ok])

    @property
    def offset_rad(self) -> float | None:
        """The smoothed histogram's mode (rad), or None while its weight is below ``min_weight``."""
        if self._hist is None or float(self._hist.sum()) < self.min_weight:
            return None
        half = math.ceil(3 * self.smooth_rad / self.bin_rad)
        x = np.arange(-half, half + 1) * self.bin_rad
        kernel = np.exp(-0.5 * (x / self.smooth_rad) ** 2)
        smooth = np.convolve(self._hist, kernel, mode="same")
        k = int(np.argmax(smooth))
        return float(-self.span_rad + (k + 0.5) * self.bin_rad)


def bearing_gate(
    azimuth_rad: FloatArray,
    bearing_rad: FloatArray,
    offset_rad: float | None,
    sigma_rad: float,
    *,
    open_left: npt.NDArray[np.bool_] | None = None,
    open_right: npt.NDArray[np.bool_] | None = None,
) -> FloatArray:
    """Likelihood factor ``[N, M]`` in (0, 1]: ``exp(-½(r_ij/σ)²)`` with ``r_ij = az_i - bearing_j - offset``; all
    1 when the offset is unknown.

    ``open_left`` / ``open_right`` ``[M]``: boxes the image border cuts on that side.  Such a box shows only part
    of its object, whose centre lies further out than the visible centre, so ``r`` on that side is not
    penalised (a box cut on the left: ``r < 0``, the object further left, counts as 0).
    """
    az = np.asarray(azimuth_rad, dtype=np.float64).reshape(-1)
    br = np.asarray(bearing_rad, dtype=np.float64).reshape(-1)
    if offset_rad is None:
        return np.ones((az.size, br.size))
    r = az[:, None] - br[None, :] - offset_rad
    if open_left is not None:
        r = np.where(np.asarray(open_left, dtype=bool).reshape(1, -1) & (r < 0), 0.0, r)
    if open_right is not None:
        r = np.where(np.asarray(open_right, dtype=bool).reshape(1, -1) & (r > 0), 0.0, r)
    r = r / sigma_rad
    return np.exp(-0.5 * np.minimum(r * r, 200.0))


# ------------------------------------------------------------------------------------------------ the point pair


def correspondence_points(
    points_radar_m: FloatArray, boxes_px: FloatArray, class_names: list[str] | tuple[str, ...]
) -> tuple[FloatArray, FloatArray]:
    """The radar point and the pixel of each matched (detection, box) pair.

    A radar detection is the object's strongest scattering centre, which lies on the surface facing the radar;
    the box centre is the image of the object's middle.  Both are moved to one physical point, the object's
    centre:

    * the radar point is pushed away from the radar along its line of sight by half the class-typical
      horizontal depth (mean of half-length and half-width: the facing side is unknown without a heading);
      its elevation is kept (the radar's elevation is its poorest measurement and the solver weights it so);
    * the pixel is the box centre (u, v) — the 2D box of the object's 3D box, whose centre is very near the
      projection of the 3D centre at the ranges radars see (the perspective shift is below a pixel past ~5 m
      for a car).

    Args:
        points_radar_m: ``[K, 3]`` detections (m, radar frame; z may be NaN without elevation).
        boxes_px: ``[K, 4]`` boxes (x_min, y_min, x_max, y_max px).
        class_names: ``K`` class names (the box's class: the camera classifies).

    Returns:
        ``(points [K, 3] m, uv [K, 2] px)``.
    """
    p = np.asarray(points_radar_m, dtype=np.float64).reshape(-1, 3).copy()
    b = np.asarray(boxes_px, dtype=np.float64).reshape(-1, 4)
    if len(class_names) != p.shape[0] or b.shape[0] != p.shape[0]:
        raise ValueError("points, boxes and class names must have the same length")
    depth = np.array([0.25 * (class_extent_m(c)[0] + class_extent_m(c)[1]) for c in class_names])
    xy = p[:, :2]
    rng = np.linalg.norm(xy, axis=1)
    scale = np.where(rng > 1e-6, (rng + depth) / np.maximum(rng, 1e-6), 1.0)
    p[:, 0] *= scale
    p[:, 1] *= scale
    p[:, 2] = np.where(np.isnan(p[:, 2]), np.nan, p[:, 2] * scale)
    uv = np.column_stack([(b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2])
    return p, uv


__all__ = [
    "CLASS_EXTENTS_M",
    "DEFAULT_EXTENT_M",
    "BearingOffset",
    "BoxTracker",
    "BoxTracks",
    "MatchConfig",
    "MatchVoter",
    "RadarTracker",
    "assign",
    "bearing_gate",
    "box_bearing_rad",
    "box_iou",
    "class_extent_m",
    "correspondence_points",
]
