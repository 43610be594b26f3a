"""Fuzz mmWave SDK ``.cfg`` parsing: random lines, mutations of a valid file, arbitrary text."""

from __future__ import annotations

import tempfile
from pathlib import Path

from fuzz_strategies import radar_configs
from fuzz_support import assert_sane_radar_config, outcome
from hypothesis import example, given
from hypothesis import strategies as st

from radlog.errors import ConfigError
from radlog.radar.config import RadarConfig, awr1843_default_config
from radlog.radar.sdk_cfg import _ARITY, load_sdk_cfg, parse_sdk_cfg, sdk_cfg_text

_VALID_LINES = sdk_cfg_text(awr1843_default_config()).splitlines()
_NUMBERS = st.one_of(
    st.integers(-(2**64), 2**64).map(str),
    st.floats().map(repr),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "0x1F", "0b11", "1_0", "-0", "1e308", "4e-320", "+7", "٣"]),
    st.text(alphabet="0123456789.-+exXabcdef", min_size=1, max_size=8),
)


def _check(result: object) -> None:
    if not isinstance(result, ConfigError):
        assert_sane_radar_config(result)


def _parse(text: str) -> object:
    return outcome(lambda: parse_sdk_cfg(text, "fuzz.cfg"))


@st.composite
def _random_line(draw: st.DrawFn) -> str:
    cmd = draw(st.sampled_from(sorted(_ARITY)) | st.text(max_size=6))
    args = draw(st.lists(_NUMBERS, max_size=15))
    comment = draw(st.sampled_from(["", " % note", "%"]))
    return " ".join([cmd, *args]) + comment


@given(st.lists(_random_line(), max_size=12))
def test_random_lines(lines: list[str]) -> None:
    _check(_parse("\n".join(lines)))


@st.composite
def _mutated(draw: st.DrawFn) -> str:
    lines = list(_VALID_LINES)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["drop", "duplicate", "swap", "number", "arity"]))
        i = draw(st.integers(0, len(lines) - 1)) if lines else 0
        if not lines:
            break
        if op == "drop":
            del lines[i]
        elif op == "duplicate":
            lines.insert(draw(st.integers(0, len(lines))), lines[i])
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        else:
            words = lines[i].split()
            if op == "number" and len(words) > 1:
                words[draw(st.integers(1, len(words) - 1))] = draw(_NUMBERS)
            elif op == "arity":
                words = words[: draw(st.integers(0, len(words)))] + draw(st.lists(_NUMBERS, max_size=2))
            lines[i] = " ".join(words)
    return "\n".join(lines)


@given(_mutated())
@example("\n".join(line.replace("chirpCfg 0 0", "chirpCfg 0 1099511627776") for line in _VALID_LINES))
@example("\n".join(line.replace("profileCfg 0 77", "profileCfg 0 nan") for line in _VALID_LINES))
@example("\n".join(line.replace("profileCfg 0 77", "profileCfg 0 1e300") for line in _VALID_LINES))
def test_mutations_of_a_valid_file(text: str) -> None:
    _check(_parse(text))


@given(st.text(max_size=300))
def test_arbitrary_text(text: str) -> None:
    _check(_parse(text))


@given(st.binary(max_size=300))
def test_arbitrary_file_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "x.cfg"
        path.write_bytes(data)
        _check(outcome(lambda: load_sdk_cfg(path)))


@given(radar_configs(custom_antenna=False))
def test_round_trip(cfg: RadarConfig) -> None:
    # the .cfg format has no lane count (2 lanes is implied) and no antenna table
    import dataclasses

    want = dataclasses.replace(cfg, num_lanes=2)
    assert parse_sdk_cfg(sdk_cfg_text(cfg), "rt.cfg") == want
