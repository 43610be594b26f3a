"""Fuzz the MCAP input of every stage: byte-level damage, garbage payloads and absurd protobuf fields.

Tiny valid inputs are built once per module with the real stages (ingest -> rad -> detect) and the test
synthesizers (detections for match, pairs for solve).  Each example damages one of them and runs the stage
in-process: the outcome must be the stage's normal result or a :class:`RadlogError`, never anything else.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _testload import load_helper
from fuzz_strategies import byte_mutations
from fuzz_support import outcome, stage_examples
from hypothesis import given, settings
from hypothesis import strategies as st

from radlog.errors import RadlogError
from radlog.logio import open_log, open_output
from radlog.radar.config import awr1843_default_config

TESTS = Path(__file__).parents[1]


START_NS = 1_765_598_449_000_000_000
CFG = dataclasses.replace(awr1843_default_config(), num_loops=4, num_adc_samples=16)


def _capture(d: Path) -> None:
    """A radar + camera capture dir as real sensors write it (3 radar frames, 3 JPEG frames)."""
    import cv2

    from radlog.radar.dca1000 import DCA1000Writer, write_capture_log
    from radlog.radar.mmwave_json import write_mmwave_json
    from radlog.vision.intrinsics import CameraIntrinsics, write_ros_camera_info

    rng = np.random.default_rng(0)
    d.mkdir(parents=True, exist_ok=True)
    with DCA1000Writer(d, CFG) as w:
        for _ in range(3):
            w.write_frame(rng.integers(-1500, 1500, size=(*CFG.adc_frame_shape, 2), dtype=np.int16))
    write_mmwave_json(d / "capture.mmwave.json", CFG)
    write_capture_log(d, START_NS)
    cam = d / "camera"
    cam.mkdir()
    rows = ["filename,timestamp_ns"]
    for k in range(3):
        ok, buf = cv2.imencode(".jpg", np.full((48, 64, 3), 40 * k, np.uint8))
        assert ok
        (cam / f"{k:06d}.jpg").write_bytes(buf.tobytes())
        rows.append(f"{k:06d}.jpg,{START_NS + k * 33_333_333}")
    (cam / "timestamps.csv").write_text("\n".join(rows) + "\n")
    write_ros_camera_info(d / "camera.yaml", CameraIntrinsics.pinhole(64, 48, 50.0, 50.0, 32.0, 24.0))


def _pad_embeddings(src: Path, dst: Path, radar_dim: int, image_dim: int) -> None:
    """Copy a detections log, padding the embeddings to the shipped discriminator's sizes."""
    from radlog.logio.topics import Topic

    with open_log(str(src)) as reader, open_output(str(dst), stage="fuzz", config=None, inputs=[],
                                                   compression="none") as w:  # fmt: skip
        for m in reader.messages():
            if m.topic in (Topic.RADAR_DETECTIONS, Topic.CAMERA_DETECTIONS):
                msg = m.decode()
                dim = radar_dim if m.topic == Topic.RADAR_DETECTIONS else image_dim
                for det in msg.detections:
                    values = list(det.embedding)[:dim]
                    del det.embedding[:]
                    det.embedding.extend(values + [0.0] * (dim - len(values)))
                w.write(m.topic, msg, m.log_time_ns, m.publish_time_ns)
            else:
                w.copy(m)


def _pairs_log(path: Path) -> None:
    from radlog.calib.pairs_table import pairs_to_messages, validate_pairs
    from radlog.logio.timeconv import timestamp_to_ns
    from radlog.logio.topics import Topic
    from radlog.vision.intrinsics import to_foxglove_calibration

    sp = load_helper("radlog_tests_synth_pairs", "calib/synth_pairs.py")
    stream = sp.make_stream(3, duration_s=2.0, per_frame=4, outlier_fraction=0.2)
    df = validate_pairs(stream.table)
    t0 = int(df["timestamp_ns"].min())
    with open_output(str(path), stage="fuzz", config=None, inputs=[], compression="none") as w:
        w.write(Topic.CAMERA_CALIBRATION, to_foxglove_calibration(stream.intrinsics, t0), t0)
        for msg in pairs_to_messages(df):
            w.write(Topic.CALIB_PAIRS, msg, timestamp_to_ns(msg.timestamp))


# ------------------------------------------------------------------------------------------- the stages


def _run_rad(inp: str, out: str) -> Any:
    from radlog.stages.rad import RadStageConfig, run_rad

    return run_rad(RadStageConfig(compression="none"), inp, out, quiet=True)


def _run_detect(inp: str, out: str) -> Any:
    from radlog.stages.detect import DetectStageConfig, run_detect

    cfg = DetectStageConfig(camera_detector="none", radar_features="none", compression="none")
    return run_detect(cfg, inp, out, quiet=True)


def _run_match(inp: str, out: str) -> Any:
    from radlog.stages.match import MatchStageConfig, run_match

    return run_match(MatchStageConfig(compression="none"), inp, out, quiet=True)


def _run_solve(inp: str, out: str) -> Any:
    from radlog.geometry.pnp import SolverConfig
    from radlog.stages.solve import SolveStageConfig, run_solve_log

    # few RANSAC iterations: the fuzzing is about the input, not the estimate
    solver = SolverConfig(ransac_min_iterations=10, ransac_max_iterations=20, refine_rounds=1, lm_max_iterations=10)
    return run_solve_log(SolveStageConfig(solver=solver, compression="none"), inp, out, quiet=True)


def _run_info(inp: str, out: str) -> Any:
    from radlog.commands.info import collect_info, format_info

    return format_info(collect_info(inp, scan=True))


STAGES: dict[str, tuple[str, Callable[[str, str], Any]]] = {
    "rad": ("adc", _run_rad),
    "detect": ("rad", _run_detect),
    "match": ("det", _run_match),
    "solve": ("pairs", _run_solve),
    "info": ("det", _run_info),
}


class _Blobs(dict[str, bytes]):
    """Named file contents, with a short repr (hypothesis prints the test's arguments on failure)."""

    def __repr__(self) -> str:
        return f"<{', '.join(f'{k}: {len(v)} bytes' for k, v in self.items())}>"


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The valid input log of each stage, as bytes."""
    from radlog.models.discriminator import load_discriminator
    from radlog.stages.ingest import IngestConfig, run_ingest

    d = tmp_path_factory.mktemp("stage-inputs")
    _capture(d / "cap")
    run_ingest(IngestConfig(str(d / "cap"), compression="none"), str(d / "adc.mcap"), quiet=True)
    _run_rad(str(d / "adc.mcap"), str(d / "rad.mcap"))
    synth = load_helper("radlog_tests_synth_detections", "stages/synth_detections.py")
    meta = load_discriminator(None).meta
    synth.write_synthetic_log(d / "det0.mcap", seconds=0.5, radar_embedding=meta["radar_embedding"],
                              image_embedding=meta["image_embedding"], labels=False)  # fmt: skip
    _pad_embeddings(d / "det0.mcap", d / "det.mcap", meta["radar_dim"], meta["image_dim"])
    _pairs_log(d / "pairs.mcap")
    out = _Blobs({name: (d / f"{name}.mcap").read_bytes() for name in ("adc", "rad", "det", "pairs")})
    for stage, (name, run) in STAGES.items():  # every stage takes its valid input
        res = run(str(d / f"{name}.mcap"), str(d / f"{stage}-out.mcap"))
        assert not isinstance(res, BaseException), (stage, res)
    return out


def _run_on(stage: str, data: bytes) -> object:
    _, run = STAGES[stage]
    with tempfile.TemporaryDirectory() as tmp:
        inp = Path(tmp) / "in.mcap"
        inp.write_bytes(data)
        out = Path(tmp) / "out.mcap"
        result = outcome(lambda: run(str(inp), str(out)))
        if isinstance(result, RadlogError):
            assert not out.exists(), f"{stage} failed ({result}) but left {out}"
        return result


_STAGE_NAMES = sorted(STAGES)


# ------------------------------------------------------------------------------------------- byte damage


@settings(max_examples=stage_examples())
@given(st.sampled_from(_STAGE_NAMES), st.data())
def test_byte_damage(logs: dict[str, bytes], stage: str, data: st.DataObject) -> None:
    _run_on(stage, data.draw(byte_mutations(logs[STAGES[stage][0]])))


# ------------------------------------------------------------------------------------------- payload damage


def _messages(blob: bytes) -> list[Any]:
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "x.mcap"
        p.write_bytes(blob)
        with open_log(str(p)) as reader:
            return list(reader.messages())


def _rewrite(messages: list[Any], replace: dict[int, bytes]) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "x.mcap"
        with open_output(str(p), stage="fuzz", config=None, inputs=[], compression="none") as w:
            for i, m in enumerate(messages):
                w.write_raw(m.channel, replace.get(i, m.data), m.log_time_ns, m.publish_time_ns, sequence=m.sequence)
        return p.read_bytes()


_ABSURD_INTS = [0, -1, 1, 2**31 - 1, -(2**31), 2**32 - 1, 2**40, 2**63 - 1, -(2**63), 2**64 - 1]
_ABSURD_FLOATS = [0.0, -0.0, -1.0, math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320, 3.4e38]


def _absurd(msg: Any, draw: st.DrawFn, depth: int = 0) -> None:
    """Set some fields of ``msg`` (recursively) to absurd values: wrong sizes, NaN, negative, huge, empty."""
    from google.protobuf.descriptor import FieldDescriptor as F

    ints = {F.TYPE_INT32: (-(2**31), 2**31 - 1), F.TYPE_SINT32: (-(2**31), 2**31 - 1),
            F.TYPE_SFIXED32: (-(2**31), 2**31 - 1), F.TYPE_UINT32: (0, 2**32 - 1), F.TYPE_FIXED32: (0, 2**32 - 1),
            F.TYPE_INT64: (-(2**63), 2**63 - 1), F.TYPE_SINT64: (-(2**63), 2**63 - 1),
            F.TYPE_SFIXED64: (-(2**63), 2**63 - 1), F.TYPE_UINT64: (0, 2**64 - 1),
            F.TYPE_FIXED64: (0, 2**64 - 1)}  # fmt: skip
    for field in msg.DESCRIPTOR.fields:
        if not draw(st.integers(0, 2)) == 0:  # touch about a third of the fields
            continue
        repeated = field.label == F.LABEL_REPEATED if hasattr(field, "label") else field.is_repeated
        if field.type == F.TYPE_MESSAGE:
            if repeated:
                items = getattr(msg, field.name)
                if len(items) and draw(st.booleans()):
                    del items[draw(st.integers(0, len(items) - 1)) :]
                elif depth < 3:
                    for item in list(items)[:3]:
                        _absurd(item, draw, depth + 1)
            elif depth < 3 and not (field.message_type and field.message_type.GetOptions().map_entry):
                _absurd(getattr(msg, field.name), draw, depth + 1)
            continue

        def value(field: Any = field) -> Any:
            if field.type in ints:
                lo, hi = ints[field.type]
                return draw(st.sampled_from([v for v in _ABSURD_INTS if lo <= v <= hi]) | st.integers(lo, hi))
            if field.type in (F.TYPE_DOUBLE, F.TYPE_FLOAT):
                return draw(st.sampled_from(_ABSURD_FLOATS) | st.floats(width=32))
            if field.type == F.TYPE_BOOL:
                return draw(st.booleans())
            if field.type == F.TYPE_STRING:
                return draw(st.sampled_from(["", "nan", "x" * 300, "radar", "camera", "\u2603"]))
            if field.type == F.TYPE_BYTES:
                return draw(st.binary(max_size=40) | st.sampled_from([b"", b"\x00" * 7, b"\xff" * 64]))
            if field.type == F.TYPE_ENUM:
                return draw(st.sampled_from([v.number for v in field.enum_type.values] + [0]))
            return None

        try:
            if repeated:
                items = getattr(msg, field.name)
                action = draw(st.sampled_from(["clear", "truncate", "extend", "set"]))
                if action == "clear":
                    del items[:]
                elif action == "truncate" and len(items):
                    del items[draw(st.integers(0, len(items) - 1)) :]
                elif action == "extend":
                    items.extend([value() for _ in range(draw(st.integers(1, 5)))])
                elif len(items):
                    items[draw(st.integers(0, len(items) - 1))] = value()
            else:
                v = value()
                if v is not None:
                    setattr(msg, field.name, v)
        except (TypeError, ValueError, AttributeError):
            continue  # a value the field cannot hold at all (the protobuf runtime refuses it)


@st.composite
def _payload_damage(draw: st.DrawFn, messages: list[Any]) -> dict[int, bytes]:
    """Replace the payloads of a few messages: garbage bytes, or the message with absurd field values."""
    replace = {}
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(messages) - 1))
        if draw(st.integers(0, 3)) == 0:
            replace[i] = draw(st.binary(max_size=64) | byte_mutations(messages[i].data, max_ops=2))
        else:
            msg = messages[i].decode()
            _absurd(msg, draw)
            replace[i] = msg.SerializeToString()
    return replace


@settings(max_examples=stage_examples())
@given(st.sampled_from(_STAGE_NAMES), st.data())
def test_payload_damage(logs: dict[str, bytes], stage: str, data: st.DataObject) -> None:
    messages = _messages(logs[STAGES[stage][0]])
    _run_on(stage, _rewrite(messages, data.draw(_payload_damage(messages))))


# ------------------------------------------------------------------------------------------- ingest


_CAPTURE_FILES = ["capture.mmwave.json", "adc_data_Raw_0.bin", "adc_data_Raw_LogFile.csv", "camera/timestamps.csv",
                  "camera.yaml", "camera/000001.jpg"]  # fmt: skip


@pytest.fixture(scope="module")
def capture_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    d = tmp_path_factory.mktemp("capture")
    _capture(d)
    return _Blobs({str(p.relative_to(d)): p.read_bytes() for p in d.rglob("*") if p.is_file()})


@settings(max_examples=stage_examples())
@given(st.sampled_from(_CAPTURE_FILES), st.data())
def test_ingest_of_damaged_capture_files(capture_files: dict[str, bytes], target: str, data: st.DataObject) -> None:
    from radlog.stages.ingest import IngestConfig, IngestSummary, run_ingest

    damaged = data.draw(byte_mutations(capture_files[target]) | st.just(b"") | st.binary(max_size=64))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "cap"
        for rel, blob in capture_files.items():
            (d / rel).parent.mkdir(parents=True, exist_ok=True)
            (d / rel).write_bytes(damaged if rel == target else blob)
        out = Path(tmp) / "out.mcap"
        result = outcome(lambda: run_ingest(IngestConfig(str(d), compression="none"), str(out), quiet=True))
        assert isinstance(result, (IngestSummary, RadlogError)), result
        if isinstance(result, RadlogError):
            assert not out.exists()


def test_rad_does_not_allocate_from_a_hostile_config() -> None:
    """Regression: rad sized its batch buffer from /radar/config alone; a config claiming 200 MB frames over
    tiny /radar/adc frames made it allocate 1.6 GB (MemoryError, or the OOM killer) before checking a frame."""
    import tracemalloc

    from radlog.logio.topics import Topic
    from radlog.radar.adc_message import config_to_proto, encode_adc_frame

    big = dataclasses.replace(CFG, num_adc_samples=2**16, sample_rate_sps=1e12, ramp_end_time_s=1.0,
                              frame_period_s=1e4, num_loops=64)  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "in.mcap"
        with open_output(str(log), stage="fuzz", config=None, inputs=[], compression="none") as w:
            w.write(Topic.RADAR_CONFIG, config_to_proto(big, START_NS, "fuzz", "fuzz"), START_NS)
            frame = np.zeros((*CFG.adc_frame_shape, 2), np.int16)
            w.write(Topic.RADAR_ADC, encode_adc_frame(frame, START_NS + 1, 0), START_NS + 1)
        tracemalloc.start()
        try:
            # (a generous bound: run alone, this test also pays the stage's first imports)
            result = outcome(lambda: _run_rad(str(log), str(Path(tmp) / "out.mcap")), limit_s=120)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert isinstance(result, RadlogError) and "says [64, 3, 4, 65536]" in str(result), result
    assert peak < 400 * 2**20, f"peak {peak / 2**20:.0f} MiB"
