"""Hypothesis strategies shared by the fuzz tests: valid radar configs, byte mutations, JSON-like values."""

from __future__ import annotations

import math
from typing import Any

from hypothesis import strategies as st

from radlog.radar.config import AntennaGeometry, RadarConfig


@st.composite
def radar_configs(
    draw: st.DrawFn, *, dca_layout: bool = False, custom_antenna: bool = True, max_samples: int = 32
) -> RadarConfig:
    """A valid :class:`RadarConfig` whose values lie on the grids TI's files are written in (exact round trips).

    ``dca_layout``: only configs the 2-lane DCA1000 layout carries (2 lanes, an even sample count per frame).
    """
    n_tx_dev, n_rx_dev = 3, 4
    antenna = AntennaGeometry()
    if custom_antenna and draw(st.booleans()):
        n_tx_dev = draw(st.integers(1, 4))
        n_rx_dev = draw(st.integers(1, 5))
        coord = st.integers(-8, 8).map(float)
        antenna = AntennaGeometry(
            tx_positions=tuple((draw(coord), 0.0, draw(coord)) for _ in range(n_tx_dev)),
            rx_positions=tuple((draw(coord), 0.0, draw(coord)) for _ in range(n_rx_dev)),
            spacing_m=draw(st.sampled_from([0.5, 0.25, 1.0 / 512])),
        )
    rx = tuple(sorted(draw(st.sets(st.integers(0, n_rx_dev - 1), min_size=1))))
    slots = draw(st.integers(1, 3))
    chirp_tx = tuple(
        tuple(sorted(draw(st.sets(st.integers(0, n_tx_dev - 1), min_size=1, max_size=2)))) for _ in range(slots)
    )
    complex_output = draw(st.booleans())
    samples = draw(st.integers(1, max_samples))
    loops = draw(st.integers(1, 6))
    if dca_layout and (samples * loops * slots * len(rx)) % 2:
        samples += 1
    ksps = draw(st.integers(1000, 20000))
    adc_start_us = draw(st.integers(0, 10))
    sampling_us = math.ceil(samples / (ksps * 1e3) * 1e6)
    ramp_us = adc_start_us + sampling_us + draw(st.integers(1, 20))
    idle_us = draw(st.integers(2, 50))
    chirp_us = idle_us + ramp_us
    active_ms = loops * slots * chirp_us / 1000.0
    period_ms = math.ceil(active_ms) + draw(st.integers(1, 50))
    return RadarConfig(
        start_freq_hz=draw(st.integers(76, 80)) * 1e9,
        freq_slope_hz_per_s=draw(st.integers(1, 200)) * 0.5 * 1e12,
        idle_time_s=idle_us / 1e6,
        adc_start_time_s=adc_start_us / 1e6,
        ramp_end_time_s=ramp_us / 1e6,
        sample_rate_sps=ksps * 1e3,
        num_adc_samples=samples,
        rx_channels=rx,
        chirp_tx=chirp_tx,
        num_loops=loops,
        num_frames=draw(st.integers(0, 20)),
        frame_period_s=period_ms / 1e3,
        adc_bits=draw(st.sampled_from([12, 14, 16])),
        complex_output=complex_output,
        iq_swap=draw(st.booleans()),
        channel_interleave=draw(st.booleans()),
        num_lanes=2 if dca_layout else draw(st.sampled_from([1, 2, 4])),
        device="AWR1843" if antenna == AntennaGeometry() else draw(st.sampled_from(["AWR1843", "IWR6843"])),
        antenna=antenna,
    )


#: Any JSON value (objects, arrays, strings, numbers incl. huge ints, booleans, null).
json_values: st.SearchStrategy[Any] = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=12),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=12), children, max_size=4),
    max_leaves=20,
)

#: Values a mutation puts in place of a field: wrong types, negatives, NaN, huge, hex strings.
odd_values: st.SearchStrategy[Any] = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**64), max_value=2**64),
    st.sampled_from([0, -1, 1, 2**31, 2**40, 10**12, 10**18, 10**30]),
    st.floats(),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 1e-308, 0.5]),
    st.text(max_size=8),
    st.sampled_from(["0x", "0xFFFFFFFF", "1e999", "nan", "-0x3", "0b101", "1_000", " 7 "]),
    st.lists(st.integers(0, 3), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@st.composite
def byte_mutations(draw: st.DrawFn, data: bytes, max_ops: int = 4) -> bytes:
    """``data`` with a few random edits: flips, truncation, insertion, deletion, duplicated ranges, overwrites."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, max_ops))):
        op = draw(st.sampled_from(["flip", "truncate", "insert", "delete", "duplicate", "overwrite"]))
        n = len(out)
        pos = draw(st.integers(0, max(0, n - 1)))
        if op == "flip" and n:
            out[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "truncate":
            del out[draw(st.integers(0, n)) :]
        elif op == "insert":
            out[pos:pos] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete" and n:
            del out[pos : pos + draw(st.integers(1, 64))]
        elif op == "duplicate" and n:
            length = draw(st.integers(1, 256))
            out[pos:pos] = out[pos : pos + length]
        elif op == "overwrite" and n:
            chunk = draw(st.binary(min_size=1, max_size=8))
            out[pos : pos + len(chunk)] = chunk
    return bytes(out)
