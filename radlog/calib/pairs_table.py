"""The pairs table (DESIGN.md "Tables and files"): read, write and validate parquet; convert to and from messages.

One row per correspondence, in time order:

========================  ========  ===========================================================================
column                    dtype     meaning
========================  ========  ===========================================================================
``timestamp_ns``          int64     time of the frame the pair belongs to (ns since the epoch)
``radar_x/_y/_z``         float64   radar point (m, radar frame); ``radar_z`` null for radars without elevation
``u``, ``v``              float64   pixel (px)
``score``                 float64   match confidence
========================  ========  ===========================================================================

Optional columns (null where unknown): ``radar_time_ns``, ``camera_time_ns``, ``radar_object_id``,
``camera_object_id`` (int64), ``class_name`` (str), ``range_m``, ``azimuth_rad``, ``elevation_rad``,
``radial_velocity_mps``, ``radar_vx_mps``, ``radar_vy_mps``, ``radar_vz_mps``, ``u_rate_px_per_s``,
``v_rate_px_per_s`` (float64; the motion columns feed the time-offset estimate), ``sigma_*`` (float64, the pair's own
1σ), ``cut_by`` (str: why the match yields no correspondence — ``image_border``, ``nearer_box``, ``range_limit``,
joined by ``,``; null for a correspondence).  Other columns are kept as they are.

Rows with a ``cut_by`` are the matcher's identity decisions for objects whose box or radar extent is cut: they
say which radar object is which image object (for audits and fusion), but their two points are not one physical
point, and the solver leaves them out (:func:`correspondence_rows`).

A ``radlog.Correspondences`` message holds one frame's pairs; :func:`pairs_from_messages` and
:func:`pairs_to_messages` convert losslessly between the two (a null ``radar_z`` is an absent field).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import InputError
from radlog.fsutil import atomic_write_parquet

if TYPE_CHECKING:
    import polars as pl

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Required columns: name -> kind ("int" or "float"), and whether nulls are allowed.
REQUIRED_COLUMNS: dict[str, tuple[str, bool]] = {
    "timestamp_ns": ("int", False),
    "radar_x": ("float", False),
    "radar_y": ("float", False),
    "radar_z": ("float", True),
    "u": ("float", False),
    "v": ("float", False),
    "score": ("float", False),
}

#: Optional columns radlog knows: name -> kind ("int", "float" or "str").  Nulls allowed.
OPTIONAL_COLUMNS: dict[str, str] = {
    "radar_time_ns": "int",
    "camera_time_ns": "int",
    "radar_object_id": "int",
    "camera_object_id": "int",
    "class_name": "str",
    "range_m": "float",
    "azimuth_rad": "float",
    "elevation_rad": "float",
    "radial_velocity_mps": "float",
    "radar_vx_mps": "float",
    "radar_vy_mps": "float",
    "radar_vz_mps": "float",
    "u_rate_px_per_s": "float",
    "v_rate_px_per_s": "float",
    "sigma_range_m": "float",
    "sigma_azimuth_rad": "float",
    "sigma_elevation_rad": "float",
    "sigma_u_px": "float",
    "sigma_v_px": "float",
    "cut_by": "str",
}

#: ``cut_by`` values: the box touches the image border; a nearer box hides part of it; the radar cube's last range
#: bin cuts the object.
CUT_IMAGE_BORDER = "image_border"
CUT_NEARER_BOX = "nearer_box"
CUT_RANGE_LIMIT = "range_limit"

#: Columns that, all present and non-null, give each pair's radar-frame velocity (m/s).
RADAR_VELOCITY_COLUMNS = ("radar_vx_mps", "radar_vy_mps", "radar_vz_mps")
#: Columns that, all present and non-null, give each pixel's image motion (px/s).
IMAGE_MOTION_COLUMNS = ("u_rate_px_per_s", "v_rate_px_per_s")
#: Per-pair 1σ columns (any present; null = the solver's noise model), in the order of
#: :class:`radlog.geometry.pnp.PairSigmas`.
SIGMA_COLUMNS = ("sigma_range_m", "sigma_azimuth_rad", "sigma_elevation_rad", "sigma_u_px", "sigma_v_px")


class PairsArrays(NamedTuple):
    """The solver's view of a pairs table (row order kept)."""

    timestamp_ns: IntArray
    """``[N]`` frame time of each pair (ns since the epoch)."""
    points_radar: FloatArray
    """``[N, 3]`` radar points (m, radar frame); z NaN where the radar gave no elevation."""
    uv_px: FloatArray
    """``[N, 2]`` pixels (px)."""
    score: FloatArray
    """``[N]`` match confidence."""
    velocities_radar_mps: FloatArray | None
    """``[N, 3]`` radar-frame velocities (m/s) when the table has them for every row, else None."""
    velocities_px_per_s: FloatArray | None
    """``[N, 2]`` image motion (px/s) when the table has it for every row, else None."""
    sigmas: FloatArray | None = None
    """``[N, 5]`` per-pair 1σ (:data:`SIGMA_COLUMNS`; NaN where unknown) when the table has any of them, else None."""


def _kind(dtype: Any) -> str:
    import polars as pl

    if dtype == pl.Null:
        return "null"
    if dtype.is_integer():
        return "int"
    if dtype.is_float():
        return "float"
    if dtype in (pl.String, pl.Categorical, pl.Enum) or isinstance(dtype, (pl.Categorical, pl.Enum)):
        return "str"
    return str(dtype)


def validate_pairs(df: pl.DataFrame, source: str = "pairs table") -> pl.DataFrame:
    """Check a pairs table and return it with canonical dtypes (int64 / float64 / str).

    Raises :class:`InputError` naming ``source`` and the column for a missing required column, a wrong dtype
    (a string where a number is needed, a float timestamp), a null or NaN/inf where a number is required
    (only ``radar_z`` may be null; a NaN ``radar_z`` is read as null), or an empty table.
    """
    import polars as pl

    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"{source}: missing column(s) {', '.join(missing)} (DESIGN.md pairs table)")
    casts: list[pl.Expr] = []
    for name, (kind, nullable) in REQUIRED_COLUMNS.items():
        casts.append(_checked_cast(df, name, kind, source))
        col = df[name]
        if not nullable and col.null_count():
            raise InputError(f"{source}: column {name} has {col.null_count()} null value(s); numbers are required")
    for name, kind in OPTIONAL_COLUMNS.items():
        if name in df.columns:
            casts.append(_checked_cast(df, name, kind, source))
    try:
        out = df.with_columns(casts)
    except pl.exceptions.PolarsError as err:  # e.g. a UInt64 timestamp beyond the int64 range
        detail = " ".join(str(err).split("\n\n", 1)[0].split())
        raise InputError(f"{source}: a column does not convert to its pairs-table dtype ({detail})") from err
    for name, (kind, nullable) in REQUIRED_COLUMNS.items():
        if kind != "float":
            continue
        values = out[name].to_numpy(allow_copy=True).astype(np.float64, copy=False)
        bad = ~np.isfinite(values)
        if nullable:
            bad &= ~np.isnan(values)
            if np.any(np.isinf(values)):
                raise InputError(f"{source}: column {name} has infinite values")
        elif np.any(bad):
            first = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"{source}: column {name} has {int(np.count_nonzero(bad))} NaN/inf value(s) (first at row {first}); "
                "numbers are required"
            )
    out = out.with_columns(pl.col("radar_z").fill_nan(None))
    if out.height == 0:
        raise InputError(f"{source}: the pairs table has no rows")
    return out


def _checked_cast(df: pl.DataFrame, name: str, kind: str, source: str) -> pl.Expr:
    import polars as pl

    have = _kind(df.schema[name])
    if have == "null":
        target = {"int": pl.Int64, "float": pl.Float64, "str": pl.String}[kind]
        return pl.col(name).cast(target)
    if kind == "int":
        if have != "int":
            raise InputError(f"{source}: column {name} must be an integer (int64) column, got {df.schema[name]}")
        return pl.col(name).cast(pl.Int64)
    if kind == "float":
        if have not in ("int", "float"):
            raise InputError(f"{source}: column {name} must be numeric (float64), got {df.schema[name]}")
        return pl.col(name).cast(pl.Float64)
    if have != "str":
        raise InputError(f"{source}: column {name} must be a string column, got {df.schema[name]}")
    return pl.col(name).cast(pl.String)


def read_pairs(path: str | os.PathLike[str]) -> pl.DataFrame:
    """Read and validate a pairs table from parquet; :class:`InputError` naming the file when it cannot."""
    import polars as pl

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: pairs table does not exist")
    try:
        df = pl.read_parquet(p)
    except OSError as err:
        raise InputError(f"{p}: cannot read the pairs table: {err}") from err
    except (Exception, pl.exceptions.PanicException) as err:
        # polars raises its own ComputeError/… for a file that is not parquet, and may even panic (a
        # BaseException) on a damaged one
        detail = " ".join(str(err).split())[:200]
        raise InputError(f"{p}: not a readable parquet pairs table ({type(err).__name__}: {detail})") from err
    return validate_pairs(df, str(p))


def write_pairs(path: str | os.PathLike[str], df: pl.DataFrame) -> None:
    """Validate and write a pairs table to parquet atomically (temp file beside the target, then rename)."""
    p = Path(path)
    table = validate_pairs(df, str(p))
    atomic_write_parquet(p, table)


def pairs_arrays(df: pl.DataFrame) -> PairsArrays:
    """The arrays the solver needs from a validated table (:func:`validate_pairs`)."""
    z = df["radar_z"].to_numpy(allow_copy=True).astype(np.float64)
    pts = np.stack(
        [df["radar_x"].to_numpy().astype(np.float64), df["radar_y"].to_numpy().astype(np.float64), z], axis=-1
    )
    uv = np.stack([df["u"].to_numpy().astype(np.float64), df["v"].to_numpy().astype(np.float64)], axis=-1)
    return PairsArrays(
        timestamp_ns=df["timestamp_ns"].to_numpy().astype(np.int64),
        points_radar=pts,
        uv_px=uv,
        score=df["score"].to_numpy().astype(np.float64),
        velocities_radar_mps=_full_columns(df, RADAR_VELOCITY_COLUMNS),
        velocities_px_per_s=_full_columns(df, IMAGE_MOTION_COLUMNS),
        sigmas=_sigma_columns(df),
    )


def correspondence_rows(df: pl.DataFrame) -> IntArray:
    """``[K]`` row indices of a validated table's correspondences: the rows without a ``cut_by`` (all rows when
    the table has no such column)."""
    if "cut_by" not in df.columns:
        return np.arange(df.height, dtype=np.int64)
    cut = df["cut_by"].fill_null("").to_numpy().astype(str)
    return np.flatnonzero(cut == "").astype(np.int64)


def _sigma_columns(df: pl.DataFrame) -> FloatArray | None:
    """``[N, 5]`` of :data:`SIGMA_COLUMNS` (NaN for a missing column or a null or non-positive entry), or None."""
    if not any(n in df.columns for n in SIGMA_COLUMNS):
        return None
    cols = []
    for n in SIGMA_COLUMNS:
        if n in df.columns:
            a = df[n].to_numpy(allow_copy=True).astype(np.float64)
            a = np.where(np.isfinite(a) & (a > 0), a, np.nan)
        else:
            a = np.full(df.height, np.nan)
        cols.append(a)
    return np.stack(cols, axis=-1)


def _full_columns(df: pl.DataFrame, names: tuple[str, ...]) -> FloatArray | None:
    if not all(n in df.columns for n in names):
        return None
    a = np.stack([df[n].to_numpy(allow_copy=True).astype(np.float64) for n in names], axis=-1)
    return a if np.all(np.isfinite(a)) else None


# ------------------------------------------------------------------------------------------------------------
# messages


_MSG_FIELDS = ("radar_x", "radar_y", "radar_z", "u", "v", "score", *OPTIONAL_COLUMNS)


def pairs_from_messages(messages: Iterable[Any], source: str = "/calib/pairs") -> pl.DataFrame:
    """A validated pairs table from ``radlog.Correspondences`` messages (rows in message, then pair order)."""
    import polars as pl

    from radlog.logio.timeconv import timestamp_to_ns

    cols: dict[str, list[Any]] = {"timestamp_ns": [], **{f: [] for f in _MSG_FIELDS}}
    for msg in messages:
        t_ns = timestamp_to_ns(msg.timestamp)
        for pair in msg.pairs:
            cols["timestamp_ns"].append(t_ns)
            for f in _MSG_FIELDS:
                if f in ("radar_x", "radar_y", "u", "v", "score"):
                    cols[f].append(getattr(pair, f))
                elif f in ("class_name", "cut_by"):
                    cols[f].append(getattr(pair, f) or None)
                else:
                    cols[f].append(getattr(pair, f) if pair.HasField(f) else None)
    schema: dict[str, Any] = {"timestamp_ns": pl.Int64}
    for f in _MSG_FIELDS:
        kind = REQUIRED_COLUMNS[f][0] if f in REQUIRED_COLUMNS else OPTIONAL_COLUMNS[f]
        schema[f] = {"int": pl.Int64, "float": pl.Float64, "str": pl.String}[kind]
    df = pl.DataFrame(cols, schema=schema)
    # drop optional columns that no pair set, to keep tables small
    empty = [c for c in OPTIONAL_COLUMNS if df[c].null_count() == df.height]
    if empty and df.height:
        df = df.drop(empty)
    return validate_pairs(df, source)


def pairs_to_messages(df: pl.DataFrame, *, radar_frame_id: str = "radar", camera_frame_id: str = "camera") -> list[Any]:
    """One ``radlog.Correspondences`` per distinct ``timestamp_ns`` (in first-seen order) from a validated table."""
    from radlog._proto.Correspondences_pb2 import Correspondence, Correspondences
    from radlog.logio.timeconv import ns_to_timestamp

    present = [f for f in _MSG_FIELDS if f in df.columns]
    order: dict[int, Any] = {}
    for row in df.select(["timestamp_ns", *present]).iter_rows(named=True):
        t_ns = int(row["timestamp_ns"])
        msg = order.get(t_ns)
        if msg is None:
            msg = Correspondences(
                timestamp=ns_to_timestamp(t_ns), radar_frame_id=radar_frame_id, camera_frame_id=camera_frame_id
            )
            order[t_ns] = msg
        kwargs: dict[str, Any] = {}
        for f in present:
            value = row[f]
            if value is None or (isinstance(value, float) and math.isnan(value)):
                continue
            kwargs[f] = value
        msg.pairs.append(Correspondence(**kwargs))
    return list(order.values())


__all__ = [
    "CUT_IMAGE_BORDER",
    "CUT_NEARER_BOX",
    "CUT_RANGE_LIMIT",
    "IMAGE_MOTION_COLUMNS",
    "OPTIONAL_COLUMNS",
    "RADAR_VELOCITY_COLUMNS",
    "REQUIRED_COLUMNS",
    "SIGMA_COLUMNS",
    "PairsArrays",
    "correspondence_rows",
    "pairs_arrays",
    "pairs_from_messages",
    "pairs_to_messages",
    "read_pairs",
    "validate_pairs",
    "write_pairs",
]
