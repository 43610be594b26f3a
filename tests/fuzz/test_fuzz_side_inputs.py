"""Fuzz the smaller outside inputs: imported camera detections (CSV / parquet) and the nominal extrinsic.json."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from fuzz_strategies import json_values, odd_values
from fuzz_support import outcome
from hypothesis import given
from hypothesis import strategies as st

from radlog.errors import InputError
from radlog.geometry.extrinsic_io import Extrinsic, load_extrinsic
from radlog.vision.import_detections import ImportedDetections, load_imported_detections

_DET_COLUMNS = ["timestamp_ns", "timestamp", "x_min", "y_min", "x_max", "y_max", "left", "class", "score", "conf"]
_CELLS = st.one_of(
    st.none(),
    st.integers(-(2**63), 2**63 - 1),
    st.floats(),
    st.text(max_size=4),
    st.sampled_from([1e30, -1e30, 1.7e9, 1e11, 0.5]),
)


@st.composite
def _detection_frames(draw: st.DrawFn) -> pl.DataFrame:
    n = draw(st.integers(0, 5))
    names = draw(st.lists(st.sampled_from(_DET_COLUMNS), unique=True, min_size=1))
    cols = {}
    for name in names:
        values = draw(st.lists(_CELLS, min_size=n, max_size=n))
        kinds = {type(v) for v in values if v is not None}
        if len(kinds) > 1:  # one dtype per column, as a file has
            values = [None if v is None else str(v) for v in values]
        cols[name] = pl.Series(values, strict=False)
    return pl.DataFrame(cols)


@given(_detection_frames(), st.sampled_from([".csv", ".parquet"]))
def test_imported_detection_tables(df: pl.DataFrame, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"dets{suffix}"
        if suffix == ".csv":
            df.write_csv(path)
        else:
            df.write_parquet(path)
        result = outcome(lambda: load_imported_detections(path))
        if isinstance(result, ImportedDetections):
            assert result.boxes_px.shape == (len(result.t_ns), 4) and np.all(np.isfinite(result.boxes_px))
        else:
            assert isinstance(result, InputError) and str(path) in str(result), result


@given(st.binary(max_size=300), st.sampled_from([".csv", ".parquet", ".mcap", ".txt"]))
def test_imported_detection_files_of_any_bytes(data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"dets{suffix}"
        path.write_bytes(data)
        result = outcome(lambda: load_imported_detections(path))
        assert isinstance(result, (ImportedDetections, InputError)), result


_VALID_EXTRINSIC = {
    "parent_frame": "camera",
    "child_frame": "radar",
    "rotation_matrix": [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
    "translation_m": [0.1, 0.2, 0.3],
    "quaternion_xyzw": [0.7071067811865476, 0.0, 0.0, 0.7071067811865476],
}


@st.composite
def _extrinsic_docs(draw: st.DrawFn) -> Any:
    if draw(st.integers(0, 3)) == 0:
        return draw(json_values)
    doc: dict[str, Any] = json.loads(json.dumps(_VALID_EXTRINSIC))
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from([*sorted(doc), "num_points", "inlier_indices"]))
        if draw(st.booleans()):
            doc.pop(key, None)
        elif key in ("rotation_matrix", "translation_m", "quaternion_xyzw") and draw(st.booleans()):
            flat = doc.get(key)
            if isinstance(flat, list) and flat:
                i = draw(st.integers(0, len(flat) - 1))
                if isinstance(flat[i], list) and flat[i]:
                    flat[i][draw(st.integers(0, len(flat[i]) - 1))] = draw(odd_values)
                else:
                    flat[i] = draw(odd_values)
        else:
            doc[key] = draw(odd_values)
    return doc


@given(_extrinsic_docs())
def test_extrinsic_json(doc: Any) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "extrinsic.json"
        path.write_text(json.dumps(doc), encoding="utf-8")
        result = outcome(lambda: load_extrinsic(path))
        if isinstance(result, Extrinsic):
            r = np.asarray(result.R)
            assert np.allclose(r @ r.T, np.eye(3), atol=1e-6) and np.all(np.isfinite(result.t_m))
        else:
            assert isinstance(result, InputError) and str(path) in str(result), result
