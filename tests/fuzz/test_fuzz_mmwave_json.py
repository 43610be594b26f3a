"""Fuzz mmWave Studio JSON parsing: any JSON value, mutated valid files, arbitrary text -> a config or ConfigError."""

from __future__ import annotations

import copy
import json
import tempfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from fuzz_strategies import json_values, odd_values, radar_configs
from fuzz_support import assert_sane_radar_config, outcome
from hypothesis import example, given
from hypothesis import strategies as st

from radlog.errors import ConfigError
from radlog.radar.config import RadarConfig, awr1843_default_config
from radlog.radar.mmwave_json import load_mmwave_json, mmwave_json_dict, parse_mmwave_json

_CREATED = datetime(2026, 1, 1, tzinfo=timezone.utc)
_VALID = mmwave_json_dict(awr1843_default_config(), created_on=_CREATED)


def _check(result: object) -> None:
    if not isinstance(result, ConfigError):
        assert_sane_radar_config(result)


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key/index path inside ``doc`` (objects and arrays)."""
    out = []
    if isinstance(doc, dict):
        items: Any = doc.items()
    elif isinstance(doc, list):
        items = enumerate(doc)
    else:
        return out
    for k, v in items:
        out.append((*prefix, k))
        out.extend(_paths(v, (*prefix, k)))
    return out


_VALID_PATHS = _paths(_VALID)
# the paths the parser reads, so most mutations hit something that matters
_READ_PATHS = [p for p in _VALID_PATHS if "mmWaveDevices" in p and ("rfConfig" in p or "rawDataCaptureConfig" in p)]


@given(json_values)
def test_any_json_value(value: Any) -> None:
    _check(outcome(lambda: parse_mmwave_json(json.dumps(value), "fuzz.mmwave.json")))


@given(st.dictionaries(st.sampled_from(["mmWaveDevices", "rfConfig", "radlog"]), json_values, min_size=1))
def test_any_values_under_the_known_top_level_keys(doc: dict[str, Any]) -> None:
    _check(outcome(lambda: parse_mmwave_json(json.dumps(doc), "fuzz.mmwave.json")))


@st.composite
def _mutated(draw: st.DrawFn) -> dict[str, Any]:
    doc = copy.deepcopy(_VALID)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_READ_PATHS))
        parent: Any = doc
        try:
            for k in path[:-1]:
                parent = parent[k]
            key = path[-1]
            if draw(st.booleans()) and isinstance(parent, dict):
                parent.pop(key, None)
            else:
                parent[key] = draw(odd_values)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed or replaced the path
    return doc


@given(_mutated())
@example({**_VALID, "mmWaveDevices": [{**_VALID["mmWaveDevices"][0]}]})
def test_mutations_of_a_valid_file(doc: dict[str, Any]) -> None:
    text = json.dumps(doc, allow_nan=True)  # NaN/Infinity tokens, as some tools write them
    _check(outcome(lambda: parse_mmwave_json(text, "fuzz.mmwave.json")))


def _with_chirp_range(end: Any) -> dict[str, Any]:
    doc = copy.deepcopy(_VALID)
    doc["mmWaveDevices"][0]["rfConfig"]["rlChirps"][0]["rlChirpCfg_t"]["chirpEndIdx"] = end
    return doc


@given(st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_arbitrary_text(text: str) -> None:
    _check(outcome(lambda: parse_mmwave_json(text, "fuzz.mmwave.json")))


@given(st.binary(max_size=300))
def test_arbitrary_file_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "x.mmwave.json"
        path.write_bytes(data)
        _check(outcome(lambda: load_mmwave_json(path)))


def test_huge_chirp_range_is_refused_quickly() -> None:
    """Regression: a chirp table entry 0..2**40 made the parser loop over every index (a hang)."""
    for end in (2**40, 10**18):
        result = outcome(lambda end=end: parse_mmwave_json(json.dumps(_with_chirp_range(end)), "big.mmwave.json"))
        assert isinstance(result, ConfigError) and "big.mmwave.json" in str(result)


@given(radar_configs())
def test_round_trip(cfg: RadarConfig) -> None:
    text = json.dumps(mmwave_json_dict(cfg, created_on=_CREATED))
    assert parse_mmwave_json(text, "rt.mmwave.json") == cfg
