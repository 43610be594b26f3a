"""Fuzz View-of-Delft (KITTI-style) point-cloud captures: .bin lengths/bytes, calib text mutations, images."""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
from fuzz_strategies import byte_mutations
from fuzz_support import outcome
from hypothesis import example, given
from hypothesis import strategies as st

from radlog.errors import RadlogError
from radlog.radar.pointcloud import read_kitti_calib, read_kitti_points, vod_extrinsic
from radlog.stages.ingest_points import PointIngestConfig, PointIngestSummary, run_ingest_points

SHARED_VOD = Path(__file__).parents[2] / ".." / "shared" / "data" / "vod-example"

# A KITTI calibration in the VoD layout (made-up numbers of the right form: P2 a camera, Tr a rotation + offset).
_CALIB = (
    "P0: 1000 0 320 0 0 1000 240 0 0 0 1 0\n"
    "P1: 1000 0 320 0 0 1000 240 0 0 0 1 0\n"
    "P2: 1000.5 0 320.25 0 0 1000.5 240.75 0 0 0 1 0\n"
    "P3: 1000 0 320 0 0 1000 240 0 0 0 1 0\n"
    "R0_rect: 1 0 0 0 1 0 0 0 1\n"
    "Tr_velo_to_cam: 0 -1 0 0.1 0 0 -1 0.2 1 0 0 0.3\n"
    "Tr_imu_to_velo: 1 0 0 0 0 1 0 0 0 0 1 0\n"
)
_PNG = cv2.imencode(".png", np.zeros((48, 64, 3), np.uint8))[1].tobytes()
_JPG = cv2.imencode(".jpg", np.zeros((48, 64, 3), np.uint8))[1].tobytes()
_POINTS = np.random.default_rng(0).normal(size=(5, 7)).astype("<f4").tobytes()


def _capture(d: Path, frames: dict[str, tuple[bytes, bytes | None, str | None]]) -> None:
    """frames: id -> (radar .bin bytes, image bytes or None, calib text or None)."""
    for sub in ("radar", "calib", "image_2"):
        (d / sub).mkdir(exist_ok=True)
    for fid, (points, image, calib) in frames.items():
        (d / "radar" / f"{fid}.bin").write_bytes(points)
        if image is not None:
            suffix = ".png" if image[:4] == b"\x89PNG" else ".jpg"
            (d / "image_2" / f"{fid}{suffix}").write_bytes(image)
        if calib is not None:
            (d / "calib" / f"{fid}.txt").write_text(calib, encoding="utf-8", errors="surrogateescape")


def _ingest(frames: dict[str, tuple[bytes, bytes | None, str | None]]) -> object:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "vod"
        d.mkdir()
        _capture(d, frames)
        result = outcome(
            lambda: run_ingest_points(
                PointIngestConfig(str(d), compression="none"), str(Path(tmp) / "o.mcap"), quiet=True
            )
        )
        assert isinstance(result, (PointIngestSummary, RadlogError)), result
        return result


def test_the_valid_capture_ingests() -> None:
    result = _ingest({"00001": (_POINTS, _PNG, _CALIB), "00002": (_POINTS, _JPG, _CALIB)})
    assert isinstance(result, PointIngestSummary) and result.radar_frames == 2 and result.points == 10


@given(st.binary(max_size=300) | st.integers(0, 400).map(bytes), st.booleans())
@example(np.full((1, 7), np.nan, "<f4").tobytes(), True)
def test_point_files_of_any_bytes(points: bytes, with_image: bool) -> None:
    _ingest({"00007": (points, _PNG if with_image else None, _CALIB)})


_CALIB_LINES = _CALIB.splitlines()
_NUMBER = st.sampled_from(["nan", "inf", "-inf", "1e308", "1e999", "0", "-1", "x", "1,5", "٣"]) | st.floats().map(repr)


@st.composite
def _calib_mutated(draw: st.DrawFn) -> str:
    lines = list(_CALIB_LINES)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["drop", "number", "count", "key", "dup"]))
        key, _, rest = lines[i].partition(":")
        values = rest.split()
        if op == "drop":
            lines[i] = ""
        elif op == "number" and values:
            values[draw(st.integers(0, len(values) - 1))] = draw(_NUMBER)
            lines[i] = f"{key}: {' '.join(values)}"
        elif op == "count":
            lines[i] = f"{key}: {' '.join(values[: draw(st.integers(0, len(values)))])}"
        elif op == "key":
            lines[i] = f"{draw(st.sampled_from(['P2', 'Tr_velo_to_cam', 'p2', 'P2 ', '']))}:{rest}"
        else:
            lines.insert(i, lines[i])
    return "\n".join(lines) + "\n"


@given(_calib_mutated())
@example(_CALIB.replace("Tr_velo_to_cam: 0 -1 0", "Tr_velo_to_cam: nan -1 0"))
@example(_CALIB.replace("Tr_velo_to_cam: 0 -1 0", "Tr_velo_to_cam: 1e308 1e308 1e308"))
@example(_CALIB.replace("P2: 1000.5", "P2: inf"))
@example(_CALIB.replace("Tr_velo_to_cam: 0 -1 0 0.1 0 0 -1 0.2 1 0 0", "Tr_velo_to_cam: 0 0 0 0.1 0 0 0 0.2 0 0 0"))
def test_calibration_mutations(calib: str) -> None:
    _ingest({"00003": (_POINTS, _PNG, calib)})


@given(st.text(max_size=300))
def test_calibration_of_any_text(calib: str) -> None:
    _ingest({"00003": (_POINTS, None, calib)})


@given(byte_mutations(_PNG) | byte_mutations(_JPG) | st.binary(max_size=64))
@example(_PNG[:16] + b"\x00\x00\x00\x00\x00\x00\x00\x00" + _PNG[24:])  # 0 x 0 px
def test_image_bytes(image: bytes) -> None:
    if image[:4] != b"\x89PNG":
        image = image if image[:2] == b"\xff\xd8" else b"\x89PNG" + image
    _ingest({"00004": (_POINTS, image, _CALIB)})


_IDS = ["00001", "1", "abc", "٣", "99999999999999999999999", "00001 ", "-1", "²"]


@given(st.lists(st.sampled_from(_IDS), unique=True, min_size=1, max_size=3), st.booleans())
@example(["99999999999999999999999"], True)
@example(["٣"], True)
@example(["²"], True)
def test_frame_ids_and_missing_calibration(ids: list[str], with_calib: bool) -> None:
    _ingest({fid: (_POINTS, _PNG, _CALIB if with_calib else None) for fid in ids})


def test_shared_vod_calibrations_parse(shared_data: Path) -> None:
    """The real VoD calibration files, when /work/shared/data has them, parse into a rotation."""
    calibs = sorted((SHARED_VOD / "calib").glob("*.txt")) if SHARED_VOD.is_dir() else []
    if not calibs:
        import pytest

        pytest.skip("no View-of-Delft example")
    for path in calibs:
        r, _ = vod_extrinsic(read_kitti_calib(path))
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-9)
    for path in sorted((SHARED_VOD / "radar").glob("*.bin")):
        assert read_kitti_points(path).shape[1] == 7
