"""The ``match`` stage: /radar/detections + /camera/detections -> /calib/pairs (+ the pairs table).

Per radar frame (no extrinsic needed):

1. **Pairing in time.**  Each radar frame (time ``t_r``, radar clock) is paired with the image whose stamp
   is nearest ``t_r + time_offset`` (``--time-offset``, camera clock minus radar clock; default 0), within
   half a radar frame period; frames without such an image are skipped.  The camera's clock may be off by
   an unknown amount (~0.1 s at most): the pixel of every match is moved to the radar frame's time with the
   box track's image motion, ``uv + uv_rate * (t_r + offset - t_image)``, so that all pairs share one
   constant residual offset, and the pairs carry ``u_rate_px_per_s`` / ``v_rate_px_per_s`` so that
   ``radlog solve --estimate-time-offset`` estimates that residual.
2. **Tracks** on both sides (:class:`~radlog.calib.matching.RadarTracker`,
   :class:`~radlog.calib.matching.BoxTracker`): box tracks give the box's scale rate (the velocity cue) and
   image motion; track ids are the pairs' object ids.
3. **Scores**: the discriminator (:mod:`radlog.models.discriminator`) gives ``P[i, j]``; once enough
   confirmed matches exist, the bearing cue (radar azimuth vs box bearing, up to the mount yaw estimated from
   those matches) multiplies it.
4. **Assignment** (Hungarian with ``--threshold``) and **votes** over ``--window`` frames
   (:class:`~radlog.calib.matching.MatchVoter`): only pairs that hold the majority of both tracks' votes
   become correspondences.  A frame is decided once ``--lookahead`` later frames have voted too (a fixed delay
   of that many frames), so a track's first frames count as soon as the track is confirmed, and a box that
   switches objects just after a frame does not confirm it.
5. **The point pair** (:class:`~radlog.calib.point_model.PointModel`, ``--point-model``): the radar point and
   the box centre both moved to the object's 3D centre by the class's offsets (fitted on simulated training
   logs: ``radlog train point-model``), with the pair's 1σ (the ``sigma_*`` fields) from the class's spread, so
   that the solver weights a car's loosely placed point less than a person's.

When ground-truth labels are found (``--labels``, or ``labels.jsonl`` in the input log's folder) the stage
scores its matches against them (precision and recall on stderr) — scoring only; nothing of the labels
reaches the matching.
"""

from __future__ import annotations

import json
import math
import sys
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.calib.matching import (
    BearingOffset,
    BoxTracker,
    BoxTracks,
    MatchConfig,
    MatchVoter,
    RadarTracker,
    assign,
    assign_strongest,
    bearing_gate,
    box_bearing_rad,
    box_iou,
    occluded_boxes,
)
from radlog.errors import ConfigError, InputError, LogFormatError
from radlog.logio.records import LogMessage
from radlog.logio.stage import OutMessage, StageSpec
from radlog.logio.topics import FrameId, Topic

FloatArray = npt.NDArray[np.float64]

SPEC = StageSpec(
    "match",
    consumes={Topic.RADAR_CONFIG, Topic.RADAR_DETECTIONS, Topic.CAMERA_DETECTIONS, Topic.CAMERA_CALIBRATION},
    produces={Topic.CALIB_PAIRS},
    requires={Topic.RADAR_DETECTIONS, Topic.CAMERA_DETECTIONS, Topic.CAMERA_CALIBRATION},
)
"""Channel contract of the stage."""


@dataclass(frozen=True)
class MatchStageConfig:
    """Resolved configuration of ``radlog match`` (recorded as provenance)."""

    match: MatchConfig = field(default_factory=MatchConfig)
    """Assignment, tracking, vote and bearing-cue options."""
    weights: str | None = None
    """Discriminator weights (None: the shipped ``radlog/models/weights/discriminator.pt``)."""
    point_model: str | None = None
    """Point-pair model JSON (None: the shipped radlog/models/weights/point_model.json; ``prior``: the unfitted
    prior): where each class's radar point and box centre lie from the object's centre, and how far they scatter
    (:mod:`radlog.calib.point_model`)."""
    time_offset_s: float = 0.0
    """Prior camera-clock minus radar-clock offset (s) used to pair frames in time."""
    max_pair_gap_s: float | None = None
    """Largest |image time - (radar time + offset)| of a frame pair (s); None: half the radar frame period."""
    compression: str = "zstd"
    """MCAP chunk compression of the output: zstd, lz4 or none."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        self.match.validate()
        if not (math.isfinite(self.time_offset_s) and abs(self.time_offset_s) < 60):
            raise ConfigError(f"--time-offset must be finite and below 60 s, got {self.time_offset_s}")
        if self.max_pair_gap_s is not None and not self.max_pair_gap_s > 0:
            raise ConfigError(f"--max-pair-gap must be > 0, got {self.max_pair_gap_s}")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"unknown compression '{self.compression}' (zstd, lz4 or none)")


class RadarFrame(NamedTuple):
    """One /radar/detections message, decoded."""

    t_ns: int
    log_time_ns: int
    frame_index: int
    xyz_m: FloatArray
    """``[N, 3]`` (z NaN without elevation)."""
    range_m: FloatArray
    azimuth_rad: FloatArray
    elevation_rad: FloatArray
    radial_velocity_mps: FloatArray
    class_name: tuple[str, ...]
    embedding: FloatArray
    """``[N, Dr]``."""
    embedding_name: str
    track_id: npt.NDArray[np.int64]
    detector: str = ""
    """The message's ``detector`` ("cfar-ca", "yolo-rad-v1", ...; empty when unknown)."""
    range_bin_max: npt.NDArray[np.int64] | None = None
    """``[N]`` last range bin of each detection's extent (-1 where it has none); None: no extents."""
    range_bins: int = 0
    """Range bins of the cube the detections came from (0: unknown)."""


class ImageFrame(NamedTuple):
    """One /camera/detections message, decoded, with its box tracks."""

    t_ns: int
    boxes_px: FloatArray
    """``[M, 4]``."""
    class_name: tuple[str, ...]
    score: FloatArray
    """``[M]``: the camera detector's confidence of each box."""
    embedding: FloatArray
    """``[M, Di]``."""
    embedding_name: str
    tracks: BoxTracks


def decode_radar_detections(msg: Any, log_time_ns: int) -> RadarFrame:
    """A :class:`RadarFrame` (without tracks: ``track_id`` all -1) from a radlog.RadarDetections."""
    from radlog.logio.timeconv import timestamp_to_ns

    dets = list(msg.detections)
    n = len(dets)
    xyz = np.array([[d.x, d.y, d.z if d.has_elevation else np.nan] for d in dets], dtype=np.float64).reshape(n, 3)
    dims = {len(d.embedding) for d in dets}
    if len(dims) > 1:
        raise LogFormatError(f"{Topic.RADAR_DETECTIONS} frame {msg.frame_index}: embeddings of different sizes")
    emb = np.array([list(d.embedding) for d in dets], dtype=np.float64).reshape(n, dims.pop() if dims else 0)
    t_ns = timestamp_to_ns(msg.timestamp) if msg.HasField("timestamp") else log_time_ns
    return RadarFrame(
        t_ns,
        log_time_ns,
        int(msg.frame_index),
        xyz,
        np.array([d.range_m for d in dets], dtype=np.float64),
        np.array([d.azimuth_rad for d in dets], dtype=np.float64),
        np.array([d.elevation_rad for d in dets], dtype=np.float64),
        np.array([d.radial_velocity_mps for d in dets], dtype=np.float64),
        tuple(d.class_name or "unknown" for d in dets),
        emb,
        msg.embedding_name,
        np.full(n, -1, dtype=np.int64),
        msg.detector,
        np.array([d.range_bin_max if d.has_bins else -1 for d in dets], dtype=np.int64),
        int(msg.range_bins),
    )


def decode_image_detections(msg: Any, log_time_ns: int) -> ImageFrame:
    """An :class:`ImageFrame` (without tracks: :meth:`BoxTracks.untracked`) from a radlog.ImageDetections."""
    from radlog.logio.timeconv import timestamp_to_ns

    dets = list(msg.detections)
    m = len(dets)
    boxes = np.array([[d.x_min, d.y_min, d.x_max, d.y_max] for d in dets], dtype=np.float64).reshape(m, 4)
    dims = {len(d.embedding) for d in dets}
    if len(dims) > 1:
        raise LogFormatError(f"{Topic.CAMERA_DETECTIONS}: embeddings of different sizes in one image")
    emb = np.array([list(d.embedding) for d in dets], dtype=np.float64).reshape(m, dims.pop() if dims else 0)
    t_ns = timestamp_to_ns(msg.timestamp) if msg.HasField("timestamp") else log_time_ns
    classes = tuple(d.class_name or "unknown" for d in dets)
    scores = np.array([d.score for d in dets], dtype=np.float64)
    return ImageFrame(t_ns, boxes, classes, scores, emb, msg.embedding_name, BoxTracks.untracked(m))


#: Called by the engine for every paired frame: (radar frame, image, features [N, M, F], pixel shift [M, 2]).
FrameHook = Callable[[RadarFrame, ImageFrame, FloatArray], None]


class EmittedPairs(NamedTuple):
    """One frame's matches as written to /calib/pairs (for scoring and benchmarks)."""

    frame: RadarFrame
    image: ImageFrame
    rows: npt.NDArray[np.int64]
    """``[K]`` radar detections (rows of the frame)."""
    cols: npt.NDArray[np.int64]
    """``[K]`` boxes (columns of the image)."""
    cut_by: tuple[str, ...]
    """``[K]`` why each match yields no correspondence (:meth:`MatchEngine.cut_reasons`); empty for a correspondence."""

    @property
    def usable(self) -> npt.NDArray[np.bool_]:
        """``[K]`` the matches that are correspondences."""
        return np.array([not c for c in self.cut_by], dtype=bool)


class _Assigned(NamedTuple):
    """One radar frame's assignments, waiting for the votes of the frames after it."""

    frame: RadarFrame
    image: ImageFrame
    rows: npt.NDArray[np.int64]
    cols: npt.NDArray[np.int64]
    prob: FloatArray
    target_ns: int
    camera_tracks: npt.NDArray[np.int64]
    xy_m: FloatArray


class MatchEngine:
    """The :class:`~radlog.logio.stage.StageProcessor` of ``radlog match`` (usable in memory by ``calibrate``).

    ``discriminator`` None (training): features are computed and handed to ``hook``; no pairs are made.
    """

    def __init__(
        self,
        config: MatchStageConfig,
        source: str,
        discriminator: Any | None,
        *,
        hook: FrameHook | None = None,
    ) -> None:
        config.validate()
        self.config = config
        self.source = source
        self.model = discriminator
        self.hook = hook
        from radlog.calib.point_model import load_point_model

        self.point_model = load_point_model(config.point_model)
        mc = config.match
        self.radar_tracker = RadarTracker(mc.radar_gate_m, mc.radar_max_missed)
        self.box_tracker = BoxTracker(mc.box_min_iou, mc.box_max_missed)
        self.voter = MatchVoter(mc.window_frames, mc.min_votes, mc.vote_gate_m, mc.vote_speed_mps)
        self.bearing = BearingOffset(mc.bearing_min_weight)
        self.intrinsics: Any = None
        self.frame_period_s: float | None = None
        self._pending: deque[RadarFrame] = deque()
        self._undecided: deque[_Assigned | None] = deque()
        self._images: deque[ImageFrame] = deque()
        self._last_image_ns: int | None = None
        self._checked = False
        self.radar_frames = 0
        self.paired_frames = 0
        self.pairs_out = 0
        self.messages: list[Any] = []
        """The /calib/pairs messages written (for the pairs table)."""
        self.correspondences_out = 0
        """Of ``pairs_out``, the pairs that are correspondences (no ``cut_by``)."""
        self.boxes_matched_against = 0
        """Boxes of the images paired with radar frames that had detections (a box once per such frame)."""
        self.weak_boxes = 0
        """Of those, the boxes below ``min_box_score``: tracked, not matched."""
        self.emitted: list[EmittedPairs] = []
        """Per frame with pairs: what was written — for scoring."""
        self.keep_emitted = False

    # --- StageProcessor
    def on_message(self, message: LogMessage) -> Iterable[OutMessage]:
        """Take one consumed message; return the /calib/pairs messages that are ready."""
        topic = message.topic
        if topic == Topic.CAMERA_CALIBRATION:
            if self.intrinsics is None:
                from radlog.vision.intrinsics import from_foxglove_calibration

                self.intrinsics = from_foxglove_calibration(message.decode(), source=f"{self.source}: {topic}")
            return []
        if topic == Topic.RADAR_CONFIG:
            self.frame_period_s = float(message.decode().frame_period_s) or None
            return []
        if topic == Topic.RADAR_DETECTIONS:
            frame = decode_radar_detections(message.decode(), message.log_time_ns)
            ids = self.radar_tracker.update(frame.xyz_m[:, :2], frame.t_ns * 1e-9)
            self._pending.append(frame._replace(track_id=ids))
            self.radar_frames += 1
            return self._drain(final=False)
        image = decode_image_detections(message.decode(), message.log_time_ns)
        image = image._replace(tracks=self.box_tracker.update(image.boxes_px, image.t_ns * 1e-9))
        self._images.append(image)
        self._last_image_ns = image.t_ns
        while len(self._images) > 8:
            self._images.popleft()
        return self._drain(final=False)

    def finish(self) -> Iterable[OutMessage]:
        """Pair and match the radar frames still waiting for images, and decide the frames still undecided."""
        outs = self._drain(final=True)
        while self._undecided:
            out = self._decide(self._undecided.popleft())
            if out is not None:
                outs.append(out)
        return outs

    # --- internals
    def _gap_ns(self) -> int:
        if self.config.max_pair_gap_s is not None:
            return int(self.config.max_pair_gap_s * 1e9)
        period = self.frame_period_s if self.frame_period_s else 1 / 30
        return int(0.5 * period * 1e9)

    def _drain(self, *, final: bool) -> list[OutMessage]:
        outs: list[OutMessage] = []
        gap = self._gap_ns()
        offset = round(self.config.time_offset_s * 1e9)
        while self._pending:
            frame = self._pending[0]
            target = frame.t_ns + offset
            if not final and (self._last_image_ns is None or self._last_image_ns <= target + gap):
                break  # a nearer image may still come
            self._pending.popleft()
            best = min(self._images, key=lambda im: abs(im.t_ns - target), default=None)
            if best is None or abs(best.t_ns - target) > gap:
                outs.extend(self._vote(None, frame.t_ns))
                continue
            outs.extend(self._match(frame, best, target))
        return outs

    def _vote(self, entry: _Assigned | None, t_ns: int) -> list[OutMessage]:
        """Add one radar frame's assignments (None: none) to the votes; decide the frames that now have
        ``lookahead_frames`` later frames voted (the votes of a decision come from both sides of it)."""
        if entry is None:
            self.voter.add(np.zeros(0, np.int64), np.zeros((0, 2)), t_ns * 1e-9)
        else:
            self.voter.add(entry.camera_tracks, entry.xy_m, entry.frame.t_ns * 1e-9)
        self._undecided.append(entry)
        outs: list[OutMessage] = []
        while len(self._undecided) > self.config.match.lookahead_frames:
            out = self._decide(self._undecided.popleft())
            if out is not None:
                outs.append(out)
        return outs

    def cut_by_border(self, boxes_px: FloatArray) -> npt.NDArray[np.bool_]:
        """``[K]`` boxes ``[K, 4]`` within ``border_margin_px`` of the image border (cut by it)."""
        margin = self.config.match.border_margin_px
        width, height = getattr(self.intrinsics, "width", 0), getattr(self.intrinsics, "height", 0)
        if margin < 0 or not width or not height:
            return np.zeros(boxes_px.shape[0], dtype=bool)
        b = boxes_px.reshape(-1, 4)
        left, right = self.border_sides(b)
        return left | right | (b[:, 1] <= margin) | (b[:, 3] >= height - 1 - margin)

    def border_sides(self, boxes_px: FloatArray) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """``([K], [K])`` boxes ``[K, 4]`` within ``border_margin_px`` of the image's left, and right, border."""
        margin = self.config.match.border_margin_px
        width = getattr(self.intrinsics, "width", 0)
        b = boxes_px.reshape(-1, 4)
        if margin < 0 or not width:
            none = np.zeros(b.shape[0], dtype=bool)
            return none, none.copy()
        return b[:, 0] <= margin, b[:, 2] >= width - 1 - margin

    def cut(self, boxes_px: FloatArray) -> npt.NDArray[np.bool_]:
        """``[K]`` boxes ``[K, 4]`` of one image that yield no correspondence: cut by the image border
        (:meth:`cut_by_border`) or hidden in part by a nearer box (``occlusion_max_overlap``,
        :func:`~radlog.calib.matching.occluded_boxes`).  Their centres are not the images of their objects' centres.
        """
        return self.cut_by_border(boxes_px) | occluded_boxes(boxes_px, self.config.match.occlusion_max_overlap)

    def radar_cut(self, frame: RadarFrame) -> npt.NDArray[np.bool_]:
        """``[N]`` detections of one radar frame whose extent reaches within ``radar_range_margin_bins`` of the
        cube's last range bin: the range limit cuts the object, so its radar point is nearer than its centre, and
        it yields no correspondence (it is still tracked and matched).  Detections without an extent, or from a cube
        of unknown size, are kept."""
        n = frame.xyz_m.shape[0]
        margin = self.config.match.radar_range_margin_bins
        if margin < 0 or frame.range_bins <= 0 or frame.range_bin_max is None:
            return np.zeros(n, dtype=bool)
        return np.asarray(frame.range_bin_max >= frame.range_bins - 1 - margin, dtype=bool)

    def cut_reasons(
        self, frame: RadarFrame, image: ImageFrame, rows: npt.NDArray[np.int64], cols: npt.NDArray[np.int64]
    ) -> tuple[str, ...]:
        """``[K]`` for each match (radar row, box column): why it yields no correspondence — the pairs table's
        ``cut_by`` values (:data:`~radlog.calib.pairs_table.CUT_IMAGE_BORDER`, ``CUT_NEARER_BOX``,
        ``CUT_RANGE_LIMIT``) joined by ``,`` — or ``""`` for a correspondence.  Occlusion looks at every box of the
        image (a nearer box may be unassigned)."""
        from radlog.calib.pairs_table import CUT_IMAGE_BORDER, CUT_NEARER_BOX, CUT_RANGE_LIMIT

        border = self.cut_by_border(image.boxes_px)[cols]
        hidden = occluded_boxes(image.boxes_px, self.config.match.occlusion_max_overlap)[cols]
        ranged = self.radar_cut(frame)[rows]
        out: list[str] = []
        for b, h, r in zip(border, hidden, ranged, strict=True):
            out.append(",".join(n for n, f in ((CUT_IMAGE_BORDER, b), (CUT_NEARER_BOX, h), (CUT_RANGE_LIMIT, r)) if f))
        return tuple(out)

    def _decide(self, entry: _Assigned | None) -> OutMessage | None:
        """The /calib/pairs message of a frame's assignments that the window's votes confirm (None: none)."""
        if entry is None:
            return None
        ok = self.voter.confirmed(entry.camera_tracks, entry.xy_m, entry.frame.t_ns * 1e-9)
        rows, cols = entry.rows[ok], entry.cols[ok]
        frame, image = entry.frame, entry.image
        cut_by = self.cut_reasons(frame, image, rows, cols)
        if not self.config.match.cut_pairs:
            use = np.array([not c for c in cut_by], dtype=bool)
            rows, cols, cut_by = rows[use], cols[use], tuple(c for c in cut_by if not c)
        if rows.size == 0:
            return None
        if self.keep_emitted:
            self.emitted.append(EmittedPairs(frame, image, rows, cols, cut_by))
        return OutMessage(
            Topic.CALIB_PAIRS,
            self._pairs_message(frame, image, rows, cols, entry.prob, entry.target_ns, cut_by),
            frame.log_time_ns,
        )

    def _check_embeddings(self, frame: RadarFrame, image: ImageFrame) -> None:
        if self._checked or self.model is None or frame.embedding.shape[0] == 0 or image.embedding.shape[0] == 0:
            return
        self.model.check(
            frame.embedding_name, frame.embedding.shape[1], image.embedding_name, image.embedding.shape[1], self.source
        )
        self.model.check_detector(frame.detector, self.source)
        self._checked = True

    def _match(self, frame: RadarFrame, image: ImageFrame, target_ns: int) -> list[OutMessage]:
        from radlog.models.discriminator import ImageSide, RadarSide, pair_features

        if self.intrinsics is None:
            raise LogFormatError(f"{self.source}: {Topic.CAMERA_DETECTIONS} before any {Topic.CAMERA_CALIBRATION}")
        self.paired_frames += 1
        n, m = frame.xyz_m.shape[0], image.boxes_px.shape[0]
        if n == 0 or m == 0:
            return self._vote(None, frame.t_ns)
        self._check_embeddings(frame, image)
        k = self.intrinsics.K
        fx, fy, cx = float(k[0][0]), float(k[1][1]), float(k[0][2])
        radar = RadarSide(frame.embedding, frame.range_m, frame.radial_velocity_mps, frame.class_name)
        side = ImageSide(
            image.embedding, image.boxes_px, image.class_name, image.tracks.log_height_rate, image.tracks.age
        )
        feats = pair_features(radar, side, fx, fy)
        if self.hook is not None:
            self.hook(frame, image, feats)
        if self.model is None:
            return []
        mc = self.config.match
        prob = self.model.probability(feats)
        weak = image.score < mc.min_box_score
        self.boxes_matched_against += m
        self.weak_boxes += int(np.count_nonzero(weak))
        if weak.any():  # tracked, not matched
            prob = np.where(weak[None, :], 0.0, prob)
        bearing = box_bearing_rad(image.boxes_px, fx, cx)
        self.bearing.add(frame.azimuth_rad[:, None] - bearing[None, :], prob)
        left, right = self.border_sides(image.boxes_px)
        prob = prob * bearing_gate(
            frame.azimuth_rad,
            bearing,
            self.bearing.offset_rad,
            mc.bearing_sigma_rad,
            open_left=left,
            open_right=right,
        )
        rows, cols = assign(prob, mc.threshold)
        if mc.continue_threshold is not None:
            rows, cols = self._continue_tracks(prob, rows, cols, frame, image, mc.continue_threshold)
        entry = _Assigned(frame, image, rows, cols, prob, target_ns, image.tracks.track_id[cols], frame.xyz_m[rows, :2])
        return self._vote(entry, frame.t_ns)

    def _continue_tracks(
        self,
        prob: FloatArray,
        rows: npt.NDArray[np.int64],
        cols: npt.NDArray[np.int64],
        frame: RadarFrame,
        image: ImageFrame,
        threshold: float,
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """``rows, cols`` plus the continuations (:attr:`MatchConfig.continue_threshold`) among the rest."""
        free_r = np.setdiff1d(np.arange(prob.shape[0]), rows)
        free_c = np.setdiff1d(np.arange(prob.shape[1]), cols)
        if free_r.size == 0 or free_c.size == 0:
            return rows, cols
        est = self.voter.established(image.tracks.track_id[free_c], frame.xyz_m[free_r, :2], frame.t_ns * 1e-9)
        r2, c2 = assign_strongest(prob[np.ix_(free_r, free_c)], est, threshold)
        if r2.size == 0:
            return rows, cols
        r_all, c_all = np.concatenate([rows, free_r[r2]]), np.concatenate([cols, free_c[c2]])
        order = np.argsort(r_all, kind="stable")
        return r_all[order], c_all[order]

    def _pairs_message(
        self,
        frame: RadarFrame,
        image: ImageFrame,
        rows: npt.NDArray[np.int64],
        cols: npt.NDArray[np.int64],
        prob: FloatArray,
        target_ns: int,
        cut_by: tuple[str, ...],
    ) -> Any:
        from radlog._proto.Correspondences_pb2 import Correspondences
        from radlog.logio.timeconv import ns_to_timestamp

        classes = [image.class_name[c] for c in cols]
        pp = self.point_model.apply(frame.xyz_m[rows], image.boxes_px[cols], classes)
        pts, uv = pp.points_radar_m, pp.uv_px
        tr = image.tracks
        dt_s = (target_ns - image.t_ns) * 1e-9
        uv = uv + dt_s * np.column_stack([tr.u_rate_px_per_s[cols], tr.v_rate_px_per_s[cols]])
        msg = Correspondences(
            timestamp=ns_to_timestamp(frame.t_ns), radar_frame_id=FrameId.RADAR, camera_frame_id=FrameId.CAMERA
        )
        for k, (r, c) in enumerate(zip(rows, cols, strict=True)):
            p = msg.pairs.add()
            p.radar_x, p.radar_y = float(pts[k, 0]), float(pts[k, 1])
            if not math.isnan(pts[k, 2]):
                p.radar_z = float(pts[k, 2])
                p.elevation_rad = float(frame.elevation_rad[r])
            p.u, p.v = float(uv[k, 0]), float(uv[k, 1])
            p.score = float(prob[r, c])
            p.radar_time_ns = frame.t_ns
            p.camera_time_ns = image.t_ns
            p.radar_object_id = int(frame.track_id[r])
            p.camera_object_id = int(tr.track_id[c])
            p.class_name = classes[k]
            p.range_m = float(frame.range_m[r])
            p.azimuth_rad = float(frame.azimuth_rad[r])
            p.radial_velocity_mps = float(frame.radial_velocity_mps[r])
            p.u_rate_px_per_s = float(tr.u_rate_px_per_s[c])
            p.v_rate_px_per_s = float(tr.v_rate_px_per_s[c])
            p.sigma_range_m = float(pp.sigma_range_m[k])
            p.sigma_azimuth_rad = float(pp.sigma_azimuth_rad[k])
            if not math.isnan(pts[k, 2]):
                p.sigma_elevation_rad = float(pp.sigma_elevation_rad[k])
            p.sigma_u_px = float(pp.sigma_u_px[k])
            p.sigma_v_px = float(pp.sigma_v_px[k])
            p.cut_by = cut_by[k]
        self.pairs_out += len(msg.pairs)
        self.correspondences_out += sum(1 for c in cut_by if not c)
        self.messages.append(msg)
        return msg


# ------------------------------------------------------------------------------------------------ scoring


class GroundTruth:
    """Labels of a simulated capture (``labels.jsonl``), for scoring and training only."""

    def __init__(self, path: str | Path) -> None:
        p = Path(path)
        self.path = p
        self.radar: dict[int, list[dict[str, Any]]] = {}
        self.camera: dict[int, list[dict[str, Any]]] = {}
        try:
            with p.open() as f:
                for line in f:
                    if not line.strip():
                        continue
                    rec = json.loads(line)
                    if rec.get("sensor") == "radar":
                        self.radar[int(rec["frame_index"])] = rec["objects"]
                    elif rec.get("sensor") == "camera":
                        self.camera[int(rec["t_ns"])] = rec["objects"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise InputError(f"{p}: cannot read the labels ({type(err).__name__}: {err})") from err

    def radar_ids(self, frame: RadarFrame, margin_m: float = 0.5) -> npt.NDArray[np.int64]:
        """``[N]`` object id of each detection, -1 none: the object whose ground footprint (its 3D box seen from
        above, grown by ``margin_m``) holds the detection's x/y, the nearest centre among several.

        The detection's z plays no part.  A detection's identity is the object that returned it, and the radar
        places that return well in range and azimuth but not in elevation: on a weak return (a parked car at
        20 m) the elevation estimate of the two elevated antennas scatters by metres, and a 3D test would
        call the car's own detections strays.  Where a detection lies in height is the solver's concern (its
        noise model and robust loss), not the matcher's.
        """
        objs = self.radar.get(frame.frame_index, [])
        out = np.full(frame.xyz_m.shape[0], -1, dtype=np.int64)
        if not objs or frame.xyz_m.shape[0] == 0:
            return out
        centre = np.array([o["box3d_radar"]["center_m"] for o in objs], dtype=np.float64)  # [O, 3]
        rot = np.array([o["box3d_radar"]["rotation_matrix"] for o in objs], dtype=np.float64)  # [O, 3, 3]
        half = np.array([o["box3d_radar"]["size_m"] for o in objs], dtype=np.float64) / 2 + margin_m  # [O, 3]
        q = np.repeat(frame.xyz_m[:, None, :], len(objs), axis=1).astype(np.float64)  # [N, O, 3]
        q[..., 2] = centre[None, :, 2]  # at the centre's height: the test is on the footprint only
        offset = q - centre[None]
        local = np.einsum("oji,noj->noi", rot, offset)  # Rᵀ (q − c) per object
        inside = np.all(np.abs(local[..., :2]) <= half[None, :, :2], axis=-1)  # [N, O]
        dist = np.where(inside, np.hypot(offset[..., 0], offset[..., 1]), np.inf)
        best = np.argmin(dist, axis=1)
        ok = np.isfinite(dist[np.arange(dist.shape[0]), best])
        ids = np.array([int(o["object_id"]) for o in objs], dtype=np.int64)
        out[ok] = ids[best[ok]]
        return out

    def camera_ids(self, image: ImageFrame, min_iou: float = 0.5) -> npt.NDArray[np.int64]:
        """``[M]`` object id of each box (largest IoU >= ``min_iou`` with a labelled box), -1 none."""
        objs = [o for o in self.camera.get(image.t_ns, []) if (o.get("silhouette_bbox_px") or o.get("bbox_px"))]
        out = np.full(image.boxes_px.shape[0], -1, dtype=np.int64)
        if not objs or image.boxes_px.shape[0] == 0:
            return out
        lab = np.array([o.get("silhouette_bbox_px") or o["bbox_px"] for o in objs], dtype=np.float64)
        iou = box_iou(image.boxes_px, lab)
        best = np.argmax(iou, axis=1)
        ok = iou[np.arange(iou.shape[0]), best] >= min_iou
        out[ok] = np.array([int(objs[j]["object_id"]) for j in best[ok]], dtype=np.int64)
        return out


class MatchScore(NamedTuple):
    """Matching precision and recall against labels.

    The match (identity) figures count every pair written, cut or not: which radar object is which image object.
    The correspondence figures count the pairs the solver uses (no ``cut_by``).
    """

    pairs: int
    """Matches written (pairs, cut or not)."""
    correct: int
    """Of them, the same labelled object on both sides."""
    matchable: int
    """Object instances (per paired frame) with both a radar detection and a box."""
    recalled: int
    """Matchable instances with a correct match."""
    matchable_uncut: int = 0
    """Of the matchable instances, those whose box is not cut — neither by the image border nor, in part, by a
    nearer box — and whose radar detection is not cut by the range limit (the only ones that can yield a
    correspondence: ``border_margin_px``, ``occlusion_max_overlap``, ``radar_range_margin_bins``)."""
    recalled_uncut: int = 0
    """Of those, the ones with a correct correspondence."""
    correspondences: int = 0
    """Of the pairs, the correspondences (no ``cut_by``)."""
    correct_correspondences: int = 0
    """Of those, the correct ones."""

    @property
    def precision(self) -> float:
        """correct / pairs (NaN without pairs)."""
        return self.correct / self.pairs if self.pairs else math.nan

    @property
    def correspondence_precision(self) -> float:
        """correct_correspondences / correspondences (NaN without any)."""
        return self.correct_correspondences / self.correspondences if self.correspondences else math.nan

    @property
    def recall(self) -> float:
        """recalled / matchable (NaN when nothing was matchable)."""
        return self.recalled / self.matchable if self.matchable else math.nan

    @property
    def recall_uncut(self) -> float:
        """recalled_uncut / matchable_uncut (NaN when none)."""
        return self.recalled_uncut / self.matchable_uncut if self.matchable_uncut else math.nan


class MatchScorer:
    """Collects, per paired frame, what was matchable and what was matched (hook + emitted pairs)."""

    def __init__(
        self,
        truth: GroundTruth,
        cut: Callable[[FloatArray], npt.NDArray[np.bool_]] | None = None,
        radar_cut: Callable[[RadarFrame], npt.NDArray[np.bool_]] | None = None,
    ) -> None:
        self.truth = truth
        self.cut = cut
        """``[K, 4]`` boxes of one image -> ``[K]`` cut (the engine's :meth:`MatchEngine.cut`); None: no box is."""
        self.radar_cut = radar_cut
        """A radar frame -> ``[N]`` detections cut by the range limit (:meth:`MatchEngine.radar_cut`); None: none."""
        self.matchable = 0
        self.matchable_uncut = 0
        self._frames: dict[tuple[int, int], tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]] = {}
        self._uncut: set[tuple[int, int]] = set()

    def hook(self, frame: RadarFrame, image: ImageFrame, features: FloatArray) -> None:
        """A :data:`FrameHook`: count the matchable objects of the frame pair."""
        rid = self.truth.radar_ids(frame)
        cid = self.truth.camera_ids(image)
        both = set(rid[rid >= 0].tolist()) & set(cid[cid >= 0].tolist())
        self.matchable += len(both)
        cut = self.cut(image.boxes_px) if self.cut is not None else np.zeros(cid.shape, bool)
        radar_cut = self.radar_cut(frame) if self.radar_cut is not None else np.zeros(rid.shape, bool)
        uncut = both & set(cid[(cid >= 0) & ~cut].tolist()) & set(rid[(rid >= 0) & ~radar_cut].tolist())
        self.matchable_uncut += len(uncut)
        self._uncut.update((frame.frame_index, int(o)) for o in uncut)
        self._frames[(frame.frame_index, image.t_ns)] = (rid, cid)

    def score(self, emitted: list[EmittedPairs]) -> MatchScore:
        """Score the engine's emitted pairs."""
        pairs = correct = used = used_correct = 0
        recalled: set[tuple[int, int]] = set()
        recalled_used: set[tuple[int, int]] = set()
        for e in emitted:
            frame, image = e.frame, e.image
            rid, cid = self._frames.get((frame.frame_index, image.t_ns), (None, None))
            if rid is None or cid is None:
                rid, cid = self.truth.radar_ids(frame), self.truth.camera_ids(image)
            for r, c, usable in zip(e.rows, e.cols, e.usable, strict=True):
                pairs += 1
                used += int(usable)
                if rid[r] >= 0 and rid[r] == cid[c]:
                    correct += 1
                    used_correct += int(usable)
                    recalled.add((frame.frame_index, int(rid[r])))
                    if usable:
                        recalled_used.add((frame.frame_index, int(rid[r])))
        uncut = len(recalled_used & self._uncut)
        return MatchScore(
            pairs, correct, self.matchable, len(recalled), self.matchable_uncut, uncut, used, used_correct
        )


def find_labels(input_path: str, labels: str | None) -> Path | None:
    """The labels file to score against: ``labels``, or ``labels.jsonl`` beside the input log; None if none."""
    if labels is not None:
        p = Path(labels)
        if not p.is_file():
            raise InputError(f"{p}: labels file does not exist")
        return p
    if input_path == "-":
        return None
    cand = Path(input_path).resolve().parent / "labels.jsonl"
    return cand if cand.is_file() else None


# ------------------------------------------------------------------------------------------------ entry point


class MatchRun(NamedTuple):
    """What :func:`run_match` did."""

    engine: MatchEngine
    score: MatchScore | None


def make_engine(config: MatchStageConfig, source: str, labels: Path | None) -> tuple[MatchEngine, MatchScorer | None]:
    """An engine with the configured discriminator, and a scorer hooked in when ``labels`` is given."""
    from radlog.models.discriminator import load_discriminator

    config.validate()
    model = load_discriminator(config.weights)
    scorer = MatchScorer(GroundTruth(labels)) if labels is not None else None
    engine = MatchEngine(config, source, model, hook=scorer.hook if scorer is not None else None)
    if scorer is not None:
        scorer.cut, scorer.radar_cut = engine.cut, engine.radar_cut
    engine.keep_emitted = scorer is not None
    return engine, scorer


def write_table(engine: MatchEngine, path: str) -> int:
    """Write the engine's pairs as the DESIGN.md pairs table; returns the rows (0: nothing written)."""
    from radlog.calib.pairs_table import pairs_from_messages, write_pairs

    if not engine.pairs_out:
        raise InputError(f"{path}: no pairs to write (no confirmed matches)")
    df = pairs_from_messages(engine.messages)
    write_pairs(path, df)
    return df.height


def run_match(
    config: MatchStageConfig,
    input: str,
    output: str,
    *,
    table: str | None = None,
    labels: str | None = None,
    drop: Iterable[str] = (),
    keep: Iterable[str] = (),
    salvage: bool = False,
    quiet: bool | None = None,
) -> MatchRun:
    """``radlog match IN -o OUT [--table pairs.parquet]``; returns the engine (counts) and the score."""
    from radlog.logio.stage import run_stage

    lab = find_labels(input, labels)
    engine, scorer = make_engine(config, input if input != "-" else "<stdin>", lab)
    if table is not None:
        from radlog.fsutil import check_writable

        check_writable(table, "pairs table")  # before the run: a missing or unwritable folder
    run_stage(
        SPEC,
        engine,
        input=input,
        output=output,
        config=config,
        drop=drop,
        keep=keep,
        salvage=salvage,
        quiet=quiet,
        extra_inputs=[config.weights] if config.weights else [],
        compression=config.compression,
    )
    if table is not None:
        write_table(engine, table)
    score = scorer.score(engine.emitted) if scorer is not None else None
    return MatchRun(engine, score)


def format_summary(run: MatchRun, labels_note: str | None = None) -> str:
    """Lines for stderr: frames, pairs, and the score when there is one."""
    e = run.engine
    lines = [
        f"match: {e.radar_frames} radar frames, {e.paired_frames} paired with an image, "
        f"{e.pairs_out} pairs in {len(e.messages)} frames, {e.correspondences_out} of them correspondences "
        f"({e.pairs_out - e.correspondences_out} matches cut by the image border, a nearer box or the range limit)"
    ]
    if e.weak_boxes:
        lines.append(
            f"match: {e.weak_boxes} of {e.boxes_matched_against} boxes scored below the minimum box score "
            f"{e.config.match.min_box_score:g} (--min-box-score): tracked, not matched"
        )
    if run.score is not None:
        s = run.score
        lines.append(
            f"match vs labels{f' ({labels_note})' if labels_note else ''}: precision {s.precision:.3f} "
            f"({s.correct}/{s.pairs}), recall {s.recall:.3f} ({s.recalled}/{s.matchable} matchable object-frames); "
            f"correspondences: precision {s.correspondence_precision:.3f} "
            f"({s.correct_correspondences}/{s.correspondences}), recall {s.recall_uncut:.3f} "
            f"({s.recalled_uncut}/{s.matchable_uncut} object-frames that no border, nearer box or range limit cuts)"
        )
    return "\n".join(lines)


def print_summary(run: MatchRun, labels_note: str | None = None) -> None:
    """Print :func:`format_summary` on stderr."""
    print(format_summary(run, labels_note), file=sys.stderr)


__all__ = [
    "SPEC",
    "EmittedPairs",
    "GroundTruth",
    "ImageFrame",
    "MatchEngine",
    "MatchRun",
    "MatchScore",
    "MatchScorer",
    "MatchStageConfig",
    "RadarFrame",
    "decode_image_detections",
    "decode_radar_detections",
    "find_labels",
    "format_summary",
    "make_engine",
    "print_summary",
    "run_match",
    "write_table",
]
