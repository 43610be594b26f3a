"""Camera detections made elsewhere (``radlog detect --camera-detector import:PATH``).

Accepted files:

* **CSV** or **parquet** (read with polars), one row per box, columns (aliases in brackets):
  ``timestamp_ns`` [``timestamp``, ``t_ns``, ``time_ns``] — the image's time, integer ns since the Unix
  epoch (a float ``timestamp`` column below 1e11 is taken as seconds); ``x_min``, ``y_min``, ``x_max``,
  ``y_max`` [``left``, ``top``, ``right``, ``bottom``] (px); ``class`` [``class_name``, ``label``];
  ``score`` [``confidence``, ``conf``] (optional: 1.0 when absent).
* **MCAP** log (``.mcap``): every ``foxglove.ImageAnnotations`` message (on ``/camera/annotations`` if the
  log has it, else on any topic); each ``LINE_LOOP`` / ``POINTS`` points annotation of 4 or more points is a
  box (the bounding box of its points), its class and score from the annotation's metadata keys ``class``
  and ``score``, else from a text annotation ``"<class> <score>"`` placed at the box's top-left corner
  (nearest text), else ``unknown`` / 1.0.

:func:`ImageMatcher` assigns the detections to images by timestamp; a detection time that matches no
image within the tolerance is an :class:`~radlog.errors.InputError`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import InputError

_TIME_COLUMNS = ("timestamp_ns", "timestamp", "t_ns", "time_ns")
_BOX_COLUMNS = (("x_min", "left"), ("y_min", "top"), ("x_max", "right"), ("y_max", "bottom"))
_CLASS_COLUMNS = ("class", "class_name", "label")
_SCORE_COLUMNS = ("score", "confidence", "conf")


class ImportedDetections(NamedTuple):
    """``N`` boxes read from an import file."""

    t_ns: npt.NDArray[np.int64]
    """``[N]`` image time (ns since the Unix epoch)."""
    boxes_px: npt.NDArray[np.float64]
    """``[N, 4]`` (x_min, y_min, x_max, y_max) px."""
    class_name: tuple[str, ...]
    """``N`` class names."""
    score: npt.NDArray[np.float64]
    """``[N]`` confidences."""
    source: str
    """The file they came from."""


def _pick(columns: list[str], names: tuple[str, ...]) -> str | None:
    lower = {c.lower(): c for c in columns}
    for n in names:
        if n in lower:
            return lower[n]
    return None


def _from_table(df: Any, p: Path) -> ImportedDetections:
    import polars as pl

    cols = list(df.columns)
    missing = []
    t_col = _pick(cols, _TIME_COLUMNS)
    if t_col is None:
        missing.append("timestamp_ns")
    box_cols = [_pick(cols, names) for names in _BOX_COLUMNS]
    missing += [names[0] for names, c in zip(_BOX_COLUMNS, box_cols, strict=True) if c is None]
    c_col = _pick(cols, _CLASS_COLUMNS)
    if c_col is None:
        missing.append("class")
    if missing:
        raise InputError(f"{p}: missing column(s) {', '.join(missing)} (has: {', '.join(cols) or 'none'})")
    s_col = _pick(cols, _SCORE_COLUMNS)
    try:
        t_series = df.get_column(t_col)
        if t_series.dtype.is_float():
            tv = t_series.to_numpy().astype(np.float64)
            if np.any(~np.isfinite(tv)):
                raise InputError(f"{p}: column {t_col} has missing or non-finite values")
            t_ns = np.round(tv * 1e9).astype(np.int64) if np.all(np.abs(tv) < 1e11) else np.round(tv).astype(np.int64)
        else:
            if t_series.null_count():
                raise InputError(f"{p}: column {t_col} has missing values")
            t_ns = t_series.cast(pl.Int64).to_numpy().astype(np.int64)
        boxes = np.column_stack([df.get_column(c).cast(pl.Float64).to_numpy() for c in box_cols]).astype(np.float64)
        score = (
            df.get_column(s_col).cast(pl.Float64).to_numpy().astype(np.float64)
            if s_col is not None
            else np.ones(df.height)
        )
        classes = tuple("unknown" if v is None else str(v) for v in df.get_column(c_col).to_list())
    except (pl.exceptions.PolarsError, TypeError, ValueError) as err:
        raise InputError(f"{p}: bad values: {err}") from err
    _check(p, boxes, score)
    return ImportedDetections(t_ns, boxes.reshape(-1, 4), classes, score, str(p))


def _check(p: Path, boxes: npt.NDArray[np.float64], score: npt.NDArray[np.float64]) -> None:
    if boxes.size and not np.all(np.isfinite(boxes)):
        raise InputError(f"{p}: box coordinates must be finite numbers")
    bad: Any = np.flatnonzero((boxes[:, 2] < boxes[:, 0]) | (boxes[:, 3] < boxes[:, 1])) if boxes.size else []
    if len(bad):
        raise InputError(f"{p}: row {int(bad[0])}: box has x_max < x_min or y_max < y_min")
    if score.size and not np.all(np.isfinite(score)):
        raise InputError(f"{p}: scores must be finite numbers")


def _parse_text(text: str) -> tuple[str, float | None]:
    parts = text.strip().rsplit(None, 1)
    if len(parts) == 2:
        try:
            return parts[0], float(parts[1])
        except ValueError:
            pass
    return text.strip() or "unknown", None


def _from_mcap(p: Path) -> ImportedDetections:
    from radlog.errors import LogFormatError
    from radlog.logio import open_log
    from radlog.logio.timeconv import timestamp_to_ns
    from radlog.logio.topics import SchemaName, Topic

    t_list: list[int] = []
    boxes: list[tuple[float, float, float, float]] = []
    classes: list[str] = []
    scores: list[float] = []
    try:
        with open_log(str(p)) as reader:
            by_topic: dict[str, list[Any]] = {}
            for message in reader.messages():
                if message.schema_name == SchemaName.IMAGE_ANNOTATIONS:
                    by_topic.setdefault(message.topic, []).append(message)
        if not by_topic:
            raise InputError(f"{p}: the log has no {SchemaName.IMAGE_ANNOTATIONS} messages")
        wanted = [Topic.CAMERA_ANNOTATIONS] if Topic.CAMERA_ANNOTATIONS in by_topic else sorted(by_topic)
        for topic in wanted:
            for message in by_topic[topic]:
                msg = message.decode()
                t_ns = timestamp_to_ns(msg.timestamp) if msg.HasField("timestamp") else message.log_time_ns
                texts = [(np.array([tx.position.x, tx.position.y]), tx.text) for tx in msg.texts]
                for ann in msg.points:
                    if ann.type not in (1, 2) or len(ann.points) < 4:  # POINTS, LINE_LOOP
                        continue
                    xy = np.array([[q.x, q.y] for q in ann.points])
                    lo, hi = xy.min(axis=0), xy.max(axis=0)
                    meta = {kv.key: kv.value for kv in ann.metadata}
                    cls, score = meta.get("class"), meta.get("score")
                    parsed_score: float | None = None
                    if score is not None:
                        try:
                            parsed_score = float(score)
                        except ValueError as err:
                            raise InputError(f"{p}: annotation score '{score}' is not a number") from err
                    if cls is None and texts:
                        dist = [float(np.linalg.norm(pos - lo)) for pos, _ in texts]
                        cls, text_score = _parse_text(texts[int(np.argmin(dist))][1])
                        parsed_score = parsed_score if parsed_score is not None else text_score
                    t_list.append(t_ns)
                    boxes.append((float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
                    classes.append(cls or "unknown")
                    scores.append(1.0 if parsed_score is None else parsed_score)
    except LogFormatError as err:
        raise InputError(f"{p}: {err}") from err
    box_a = np.array(boxes, dtype=np.float64).reshape(-1, 4)
    score_a = np.array(scores, dtype=np.float64)
    _check(p, box_a, score_a)
    return ImportedDetections(np.array(t_list, dtype=np.int64), box_a, tuple(classes), score_a, str(p))


def load_imported_detections(path: str | os.PathLike[str]) -> ImportedDetections:
    """Read detections from a CSV, parquet or MCAP file (by suffix; see the module doc).

    Raises:
        InputError: unreadable, unknown suffix, missing columns, bad values.
    """
    import polars as pl

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: detections file not found")
    suffix = p.suffix.lower()
    if suffix == ".mcap":
        return _from_mcap(p)
    try:
        if suffix == ".csv":
            df = pl.read_csv(p, infer_schema_length=10000)
        elif suffix in (".parquet", ".pq"):
            df = pl.read_parquet(p)
        else:
            raise InputError(f"{p}: unknown detections file type '{suffix}' (use .csv, .parquet or .mcap)")
    except (pl.exceptions.PolarsError, pl.exceptions.PanicException, OSError, UnicodeDecodeError) as err:
        # polars may panic (a BaseException) on a damaged parquet file
        raise InputError(f"{p}: cannot read the detections: {' '.join(str(err).split())[:200]}") from err
    return _from_table(df, p)


@dataclass
class ImageMatcher:
    """Hands out imported detections image by image (by timestamp), and reports those left unmatched."""

    detections: ImportedDetections
    """What was imported."""
    tolerance_ns: int = 1_000_000
    """A detection belongs to an image when their times differ by at most this (ns)."""

    def __post_init__(self) -> None:
        order = np.argsort(self.detections.t_ns, kind="stable")
        self._order = order
        self._t = self.detections.t_ns[order]
        self._used = np.zeros(order.size, dtype=bool)

    def for_image(self, t_ns: int) -> npt.NDArray[np.int64]:
        """Indices (into the import) of the detections of the image at ``t_ns``.

        A detection time between two images goes to the nearer one only: the caller gives images in time
        order, and a detection already handed out is not handed out again.
        """
        lo = int(np.searchsorted(self._t, t_ns - self.tolerance_ns, side="left"))
        hi = int(np.searchsorted(self._t, t_ns + self.tolerance_ns, side="right"))
        sel = np.arange(lo, hi)
        sel = sel[~self._used[sel]]
        self._used[sel] = True
        return self._order[sel]

    def check_all_matched(self, images_seen: int) -> None:
        """Raise :class:`InputError` if any detection matched no image.

        Raises:
            InputError: naming the file, how many and the first unmatched time.
        """
        left = np.flatnonzero(~self._used)
        if left.size:
            first = int(self._t[left[0]])
            raise InputError(
                f"{self.detections.source}: {left.size} detection(s) at timestamps that match no image "
                f"(first: {first} ns; {images_seen} images; tolerance {self.tolerance_ns} ns)"
            )


__all__ = ["ImageMatcher", "ImportedDetections", "load_imported_detections"]
