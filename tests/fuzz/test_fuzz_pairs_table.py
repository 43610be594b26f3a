"""Fuzz pairs tables: random polars frames (missing columns, wrong dtypes, NaN/inf/null, empty) as parquet and CSV."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from fuzz_strategies import byte_mutations
from fuzz_support import outcome
from hypothesis import example, given
from hypothesis import strategies as st

from radlog.calib.pairs_table import (
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    PairsArrays,
    pairs_arrays,
    pairs_to_messages,
    read_pairs,
    validate_pairs,
)
from radlog.errors import InputError

_COLUMNS = [*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS, "extra"]
_DTYPES: list[Any] = [pl.Int64, pl.Int32, pl.UInt64, pl.UInt8, pl.Float64, pl.Float32, pl.String, pl.Boolean,
                      pl.Null, pl.Date, pl.Categorical, pl.List(pl.Int64), pl.Decimal(10, 2)]  # fmt: skip

_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.none()
_INTS = st.integers(-(2**63), 2**64 - 1) | st.none()


@st.composite
def _column(draw: st.DrawFn, n: int) -> pl.Series:
    dtype = draw(st.sampled_from(_DTYPES))
    if dtype == pl.Null:
        return pl.Series([None] * n, dtype=pl.Null)
    if dtype in (pl.Float64, pl.Float32):
        values: list[Any] = draw(st.lists(_FLOATS, min_size=n, max_size=n))
    elif dtype == pl.String or dtype == pl.Categorical:
        values = draw(st.lists(st.text(max_size=5) | st.none(), min_size=n, max_size=n))
    elif dtype == pl.Boolean:
        values = draw(st.lists(st.booleans() | st.none(), min_size=n, max_size=n))
    elif dtype == pl.Date:
        values = draw(st.lists(st.dates() | st.none(), min_size=n, max_size=n))
    elif isinstance(dtype, pl.List):
        values = draw(st.lists(st.lists(st.integers(-5, 5), max_size=2) | st.none(), min_size=n, max_size=n))
    elif isinstance(dtype, pl.Decimal):
        values = [None] * n
    else:
        info = {pl.Int64: (-(2**63), 2**63 - 1), pl.Int32: (-(2**31), 2**31 - 1), pl.UInt64: (0, 2**64 - 1),
                pl.UInt8: (0, 255)}[dtype]  # fmt: skip
        values = draw(st.lists(st.integers(*info) | st.none(), min_size=n, max_size=n))
    return pl.Series(values, dtype=dtype, strict=False)


@st.composite
def _frames(draw: st.DrawFn) -> pl.DataFrame:
    n = draw(st.integers(0, 6))
    names = draw(st.lists(st.sampled_from(_COLUMNS), unique=True, max_size=len(_COLUMNS)))
    if draw(st.booleans()):  # usually start from every required column
        names = list(dict.fromkeys([*REQUIRED_COLUMNS, *names]))
    cols = {}
    for name in names:
        if draw(st.integers(0, 3)) == 0:
            cols[name] = draw(_column(n))
        else:  # the right kind, with hostile values
            kind = REQUIRED_COLUMNS[name][0] if name in REQUIRED_COLUMNS else OPTIONAL_COLUMNS.get(name, "float")
            if kind == "int":
                cols[name] = pl.Series(draw(st.lists(st.integers(-(2**63), 2**63 - 1) | st.none(), min_size=n,
                                                     max_size=n)), dtype=pl.Int64)  # fmt: skip
            elif kind == "str":
                cols[name] = pl.Series(draw(st.lists(st.text(max_size=4) | st.none(), min_size=n, max_size=n)),
                                       dtype=pl.String)  # fmt: skip
            else:
                cols[name] = pl.Series(draw(st.lists(_FLOATS, min_size=n, max_size=n)), dtype=pl.Float64)
    return pl.DataFrame(cols)


def _use(df: pl.DataFrame, source: str) -> object:
    table = validate_pairs(df, source)
    arrays = pairs_arrays(table)
    assert arrays.points_radar.shape == (table.height, 3) and arrays.uv_px.shape == (table.height, 2)
    assert np.all(np.isfinite(arrays.points_radar[:, :2])) and np.all(np.isfinite(arrays.uv_px))
    assert np.all(np.isfinite(arrays.score))
    assert len(pairs_to_messages(table)) >= 1
    return arrays


def _check(result: object, name: str) -> None:
    if isinstance(result, InputError):
        assert name in str(result), result
    else:
        assert isinstance(result, PairsArrays), result


_UINT_TIMESTAMPS = pl.DataFrame(
    {
        "timestamp_ns": pl.Series([2**64 - 1], dtype=pl.UInt64),
        **{c: [0.0] for c in REQUIRED_COLUMNS if c != "timestamp_ns"},
    }
)


@given(_frames())
@example(_UINT_TIMESTAMPS)
def test_validate_any_frame(df: pl.DataFrame) -> None:
    _check(outcome(lambda: _use(df, "fuzz-frame")), "fuzz-frame")


@given(_frames())
@example(_UINT_TIMESTAMPS)
def test_any_frame_through_parquet(df: pl.DataFrame) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "pairs.parquet"
        df.write_parquet(path)
        _check(outcome(lambda: _use(read_pairs(path), str(path))), str(path))


@given(_frames())
def test_any_frame_through_csv(df: pl.DataFrame) -> None:
    flat = df.select([c for c in df.columns if not isinstance(df.schema[c], pl.List)])
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "pairs.csv"
        flat.write_csv(path)

        def read() -> object:
            try:
                back = pl.read_csv(path)
            except pl.exceptions.PolarsError as err:
                raise InputError(f"{path}: unreadable CSV ({err})") from err
            return _use(back, str(path))

        _check(outcome(read), str(path))
        # read_pairs takes parquet only: a CSV is refused with radlog's error, never a polars exception
        assert isinstance(outcome(lambda: read_pairs(path)), InputError)


_VALID = pl.DataFrame({c: [1, 2] if c == "timestamp_ns" else [0.5, 1.5] for c in REQUIRED_COLUMNS})


def _valid_parquet_bytes() -> bytes:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "p.parquet"
        _VALID.write_parquet(path)
        return path.read_bytes()


_VALID_BYTES = _valid_parquet_bytes()


# One flipped bit in the first column chunk made polars panic (pyo3 PanicException, a BaseException).
_PANICS_POLARS = _VALID_BYTES[:98] + bytes([_VALID_BYTES[98] ^ 0x08]) + _VALID_BYTES[99:]


@given(st.binary(max_size=2000) | byte_mutations(_VALID_BYTES))
@example(_PANICS_POLARS)
def test_random_bytes_as_parquet(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "pairs.parquet"
        path.write_bytes(data)
        _check(outcome(lambda: _use(read_pairs(path), str(path))), str(path))
