"""The pairs table: validation, parquet round trip, and the Correspondences message round trip."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from radlog.calib.pairs_table import (
    correspondence_rows,
    pairs_arrays,
    pairs_from_messages,
    pairs_to_messages,
    read_pairs,
    validate_pairs,
    write_pairs,
)
from radlog.errors import InputError


def _table(n: int = 6) -> pl.DataFrame:
    return pl.DataFrame(
        {
            "timestamp_ns": np.repeat(np.arange(3, dtype=np.int64) * 100_000_000 + 1_700_000_000_000_000_000, 2)[:n],
            "radar_x": np.linspace(-2.0, 2.0, n),
            "radar_y": np.linspace(5.0, 15.0, n),
            "radar_z": [0.1, None, 0.3, -0.2, None, 0.0][:n],
            "u": np.linspace(100.0, 1100.0, n),
            "v": np.linspace(300.0, 400.0, n),
            "score": np.full(n, 0.9),
            "class_name": ["car", "person", "car", None, "car", "truck"][:n],
            "radial_velocity_mps": np.linspace(-1.0, 1.0, n),
        }
    )


def test_parquet_round_trip_keeps_values_and_null_z(tmp_path: Path) -> None:
    df = _table()
    path = tmp_path / "pairs.parquet"
    write_pairs(path, df)
    back = read_pairs(path)
    assert back.schema["timestamp_ns"] == pl.Int64
    assert back.schema["radar_z"] == pl.Float64
    assert back["radar_z"].null_count() == 2
    assert back.equals(validate_pairs(df))
    arrays = pairs_arrays(back)
    assert np.isnan(arrays.points_radar[1, 2]) and arrays.points_radar[0, 2] == pytest.approx(0.1)
    assert arrays.velocities_radar_mps is None and arrays.velocities_px_per_s is None
    assert not list(tmp_path.glob(".*tmp"))


def test_message_round_trip_is_lossless() -> None:
    df = validate_pairs(_table())
    msgs = pairs_to_messages(df)
    assert len(msgs) == 3 and [len(m.pairs) for m in msgs] == [2, 2, 2]
    assert not msgs[0].pairs[1].HasField("radar_z")
    assert msgs[0].pairs[0].HasField("radar_z")
    back = pairs_from_messages(msgs)
    assert back.select(df.columns).equals(df)


def test_cut_matches_round_trip_and_are_no_correspondences() -> None:
    """``cut_by`` survives the message round trip (an empty field is a null), and only the rows without one are
    correspondences; a table without the column is all correspondences."""
    df = validate_pairs(
        _table().with_columns(pl.Series("cut_by", [None, "image_border", None, "nearer_box,range_limit", None, None]))
    )
    back = pairs_from_messages(pairs_to_messages(df))
    assert back["cut_by"].to_list() == df["cut_by"].to_list()
    np.testing.assert_array_equal(correspondence_rows(back), [0, 2, 4, 5])
    np.testing.assert_array_equal(correspondence_rows(validate_pairs(_table())), np.arange(6))
    assert "cut_by" not in pairs_from_messages(pairs_to_messages(validate_pairs(_table()))).columns


def test_nan_z_reads_as_null_and_ints_cast_to_float() -> None:
    df = _table().with_columns(pl.col("radar_z").fill_null(math.nan), pl.col("u").cast(pl.Int32))
    out = validate_pairs(df, "x.parquet")
    assert out["radar_z"].null_count() == 2
    assert out.schema["u"] == pl.Float64


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.drop("u"), "missing column(s) u"),
        (lambda d: d.drop(["score", "v"]), "v, score"),
        (lambda d: d.with_columns(pl.Series("v", [1.0, math.nan, 3.0, 4.0, 5.0, 6.0])), "column v has 1 NaN"),
        (lambda d: d.with_columns(pl.Series("radar_x", [1.0, None, 3.0, 4.0, 5.0, 6.0])), "column radar_x has 1 null"),
        (lambda d: d.with_columns(pl.col("u").cast(pl.String)), "column u must be numeric"),
        (lambda d: d.with_columns(pl.col("timestamp_ns").cast(pl.Float64)), "column timestamp_ns must be an integer"),
        (lambda d: d.with_columns(pl.col("radar_z").fill_null(math.inf)), "column radar_z has infinite"),
        (lambda d: d.head(0), "no rows"),
    ],
)
def test_bad_tables_name_file_and_column(mutate, needle: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError) as info:
        validate_pairs(mutate(_table()), "cap/pairs.parquet")
    assert str(info.value).startswith("cap/pairs.parquet: ")
    assert needle in str(info.value)


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        read_pairs(tmp_path / "none.parquet")
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"not parquet at all")
    with pytest.raises(InputError, match=r"junk\.parquet"):
        read_pairs(junk)


def test_motion_columns_become_velocities() -> None:
    df = _table().with_columns(u_rate_px_per_s=pl.lit(10.0), v_rate_px_per_s=pl.lit(-5.0))
    arrays = pairs_arrays(validate_pairs(df))
    assert arrays.velocities_px_per_s is not None
    np.testing.assert_allclose(arrays.velocities_px_per_s[0], [10.0, -5.0])


def test_sigma_columns_round_trip_and_reach_the_solver() -> None:
    df = _table().with_columns(
        pl.Series("sigma_range_m", [0.1, 0.2, None, 0.3, 0.1, 0.1]),
        pl.Series("sigma_u_px", [2.0, 3.0, 4.0, 5.0, 6.0, -1.0]),
    )
    back = pairs_from_messages(pairs_to_messages(validate_pairs(df)))
    assert back["sigma_range_m"].to_list() == [0.1, 0.2, None, 0.3, 0.1, 0.1]
    sig = pairs_arrays(back).sigmas
    assert sig is not None and sig.shape == (6, 5)
    assert sig[0, 0] == 0.1 and math.isnan(sig[2, 0])
    assert math.isnan(sig[5, 3])  # a non-positive sigma falls back to the solver's model
    assert np.all(np.isnan(sig[:, 1]))  # absent column
    assert pairs_arrays(validate_pairs(_table())).sigmas is None
