"""Fuzz intrinsics files: ROS camera_info YAML and OpenCV FileStorage YAML/XML, mutated, and arbitrary bytes."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from fuzz_strategies import byte_mutations, odd_values
from fuzz_support import outcome
from hypothesis import example, given
from hypothesis import strategies as st

from radlog.errors import InputError
from radlog.vision.intrinsics import CameraIntrinsics, load_intrinsics, ros_camera_info_yaml, write_opencv_yaml

_INTR = CameraIntrinsics.pinhole(640, 480, 500.0, 510.0, 320.0, 240.0, D=[0.1, -0.05, 0.001, 0.002, 0.01])
_ROS = ros_camera_info_yaml(_INTR)


def _opencv_text(suffix: str) -> str:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / f"cam{suffix}"
        write_opencv_yaml(p, _INTR)
        return p.read_text(encoding="utf-8")


_OPENCV_YAML = _opencv_text(".yaml")
_OPENCV_XML = _opencv_text(".xml")


def _load(data: bytes, suffix: str = ".yaml") -> object:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"camera{suffix}"
        path.write_bytes(data)
        result = outcome(lambda: load_intrinsics(path))
        if isinstance(result, InputError):
            assert str(path) in str(result), result  # the message names the file
        else:
            assert isinstance(result, CameraIntrinsics), result
        return result


def test_the_valid_files_load() -> None:
    for text, suffix in ((_ROS, ".yaml"), (_OPENCV_YAML, ".yaml"), (_OPENCV_XML, ".xml")):
        loaded = _load(text.encode(), suffix)
        assert isinstance(loaded, CameraIntrinsics) and loaded.allclose(_INTR)


def _yaml_scalar(v: object) -> str:
    if isinstance(v, float):
        return {float("inf"): ".inf", float("-inf"): "-.inf"}.get(v, ".nan" if v != v else repr(v))
    if isinstance(v, (list, dict)) or v is None or isinstance(v, bool):
        import json

        return json.dumps(v)
    if isinstance(v, str):
        return v if v.strip() and ":" not in v and "#" not in v else repr(v)
    return str(v)


_ROS_KEYS = ["image_width", "image_height", "camera_name", "distortion_model", "rows", "cols", "data"]


@st.composite
def _ros_mutated(draw: st.DrawFn) -> bytes:
    lines = _ROS.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        key, sep, _ = lines[i].partition(":")
        op = draw(st.sampled_from(["value", "drop", "key"]))
        if op == "drop":
            del lines[i]
        elif op == "key" or not sep:
            lines[i] = lines[i].replace(key.strip(), draw(st.sampled_from([*_ROS_KEYS, "K", "D", "width"])), 1)
        else:
            lines[i] = f"{key}: {_yaml_scalar(draw(odd_values | st.sampled_from(['2001-02-30', '!!binary x', '*a'])))}"
    return ("\n".join(lines) + "\n").encode()


@given(_ros_mutated())
@example(_ROS.replace("image_width: 640", "image_width: .inf").encode())
@example(_ROS.replace("image_width: 640", "image_width: .nan").encode())
@example(_ROS.replace("image_width: 640", "image_width: 2001-02-30").encode())
@example(_ROS.replace("data: [500.0", "data: [1" + "0" * 400).encode())
def test_ros_camera_info_mutations(data: bytes) -> None:
    _load(data)


@given(st.sampled_from([(_OPENCV_YAML, ".yaml"), (_OPENCV_XML, ".xml")]), st.data())
@example((_OPENCV_YAML.replace("rows: 3", "rows: 2", 1), ".yaml"), None)
@example((_OPENCV_YAML.replace("dt: d", "dt: q", 1), ".yaml"), None)
@example((_OPENCV_XML.replace("<rows>3</rows>", "<rows>7</rows>", 1), ".xml"), None)
def test_opencv_filestorage_mutations(base: tuple[str, str], data: st.DataObject | None) -> None:
    text, suffix = base
    blob = text.encode() if data is None else data.draw(byte_mutations(text.encode()))
    _load(blob, suffix)


@given(st.binary(max_size=400), st.sampled_from([".yaml", ".xml", ".yml"]))
@example(b"%YAML:1.0\n\x00\x01", ".yaml")
@example(b"<?xml version='1.0'?><opencv_storage><a>", ".xml")
def test_arbitrary_bytes(data: bytes, suffix: str) -> None:
    _load(data, suffix)


_ALL_KEYS = [*_ROS_KEYS, "camera_matrix", "distortion_coefficients", "image_size", "projection_matrix",
             "rectification_matrix"]  # fmt: skip


@given(st.dictionaries(st.sampled_from(_ALL_KEYS), odd_values, max_size=6))
def test_any_mapping(doc: dict[str, object]) -> None:
    import yaml

    try:
        text = yaml.safe_dump(doc)
    except yaml.YAMLError:
        return
    _load(text.encode())


def test_regressions() -> None:
    """Bugs the fuzzing found: each gave a raw Python/OpenCV exception instead of an InputError."""
    cases = [
        (_ROS.replace("image_width: 640", "image_width: .inf"), ".yaml", "image_width"),  # OverflowError
        (_ROS.replace("image_width: 640", "image_width: .nan"), ".yaml", "image_width"),  # ValueError
        (_ROS.replace("image_width: 640", "image_width: 2001-02-30"), ".yaml", "not valid YAML"),  # ValueError
        (_ROS.replace("data: [500.0", "data: [1" + "0" * 400), ".yaml", "too large"),  # OverflowError
        ("[" * 1100 + "]" * 1100, ".yaml", "not valid YAML"),  # RecursionError
        (_OPENCV_YAML.replace("rows: 3", "rows: 2", 1), ".yaml", "FileStorage"),  # node.mat(): heap overflow, abort
        ("%YAML:1.0\n\x00\x01", ".yaml", "FileStorage"),  # cv2.error in root.keys()
    ]
    for text, suffix, needle in cases:
        result = _load(text.encode(), suffix)
        assert isinstance(result, InputError) and needle in str(result), (text[:60], result)


def test_matrices_stay_finite() -> None:
    loaded = _load(_ROS.encode())
    assert isinstance(loaded, CameraIntrinsics) and np.all(np.isfinite(loaded.K))
