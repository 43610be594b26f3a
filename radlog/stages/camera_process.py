"""The child side of calibrate's camera process (:class:`radlog.stages.calibrate.CameraProcess`).

``python -m radlog.stages.camera_process FD`` reads ``{"ingest": IngestConfig, "detect": DetectStageConfig,
"source": str}`` as JSON on stdin and the capture's camera frames as ``radlog ingest`` does; it runs the camera
half of the detect stage on each (decoding and the detector on one thread, the crop embedding and the messages
on another) and sends the results, in order, through the pipe whose write end is file descriptor ``FD``: one
:func:`encode_record` per message, then an ``end`` or ``error`` control record (nothing is pickled).  It is a
fresh interpreter so that neither fork (the parent runs threads) nor multiprocessing's spawn (which re-runs
the caller's main module) is needed.  Ctrl-C is the parent's: this process ignores it and is ended by the
parent.
"""

from __future__ import annotations

import dataclasses
import json
import signal
import struct
import sys
import typing
from collections.abc import Iterator
from dataclasses import replace
from typing import Any, NamedTuple, cast

from radlog.logio.topics import Topic
from radlog.stages.detect import DetectStageConfig
from radlog.stages.ingest import IngestConfig

_HEAD = struct.Struct("<I")
#: Images the camera detector runs on at once (radlog.vision.detectors.BuiltinDetector.detect_many).
IMAGE_BATCH = 8


class Record(NamedTuple):
    """One camera message from the child: its place in the merge, the serialised message and its detect outputs."""

    t_ns: int
    order: int
    position: int
    topic: str
    payload: bytes
    outs: list[tuple[str, int, bytes]]
    """``(topic, log_time_ns, serialised message)`` of each detect output."""


def encode_record(record: Record) -> bytes:
    """A :class:`Record` as bytes: a length-prefixed JSON header, then the payloads back to back."""
    head = {
        "kind": "message",
        "t_ns": record.t_ns,
        "order": record.order,
        "position": record.position,
        "topic": record.topic,
        "size": len(record.payload),
        "outs": [[topic, log_ns, len(data)] for topic, log_ns, data in record.outs],
    }
    h = json.dumps(head).encode()
    return b"".join([_HEAD.pack(len(h)), h, record.payload, *(data for _, _, data in record.outs)])


def encode_control(kind: str, **fields: str) -> bytes:
    """An ``end`` or ``error`` (``name``, ``message``) control record."""
    h = json.dumps({"kind": kind, **fields}).encode()
    return _HEAD.pack(len(h)) + h


def decode_record(data: bytes) -> Record | dict[str, str]:
    """A :class:`Record`, or a control record's fields (``kind`` ``end`` or ``error``).

    Raises:
        ValueError: bytes that are not a record.
    """
    (n,) = _HEAD.unpack_from(data)
    head = json.loads(data[_HEAD.size : _HEAD.size + n])
    if head["kind"] != "message":
        return {str(k): str(v) for k, v in head.items()}
    pos = _HEAD.size + n
    payload = data[pos : pos + head["size"]]
    pos += head["size"]
    outs = []
    for topic, log_ns, size in head["outs"]:
        outs.append((str(topic), int(log_ns), data[pos : pos + size]))
        pos += size
    if pos != len(data):
        raise ValueError(f"camera record of {len(data)} bytes, its header describes {pos}")
    return Record(int(head["t_ns"]), int(head["order"]), int(head["position"]), str(head["topic"]), payload, outs)


def config_json(ingest: IngestConfig, detect: DetectStageConfig, source: str) -> bytes:
    """What the parent writes on the child's stdin."""
    return json.dumps(
        {"ingest": dataclasses.asdict(ingest), "detect": dataclasses.asdict(detect), "source": source}
    ).encode()


def _from_dict(cls: type[Any], values: dict[str, Any]) -> Any:
    """The dataclass ``cls`` from :func:`dataclasses.asdict`'s dict (nested dataclasses rebuilt)."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        v = values[f.name]
        t = hints[f.name]
        is_class = isinstance(t, type) and dataclasses.is_dataclass(t)
        kwargs[f.name] = _from_dict(t, v) if is_class and isinstance(v, dict) else v
    return cls(**kwargs)


def serve(ingest: IngestConfig, detect: DetectStageConfig, source: str, conn: Any) -> None:
    """The camera process: the capture's camera messages and the detect stage's outputs for each, one record each.

    Each message goes as one :func:`encode_record`; the stream ends with an ``end`` control record or, on an
    error, an ``error`` one (the radlog error's class name and message).
    """
    from radlog.stages.calibrate import MemMessage, _camera_source, camera_messages, camera_slots

    try:
        from radlog.radar.dsp import import_torch

        import_torch()
        from radlog.logio.stage import batch_at, counted_groups, run_ahead
        from radlog.stages.detect import DetectStage

        stage = DetectStage(replace(detect, radar_detector="none"), source)
        camera, intrinsics = _camera_source(ingest)
        slots = camera_slots(ingest)

        def prefetched() -> Iterator[list[tuple[int, int, int, MemMessage, Any]]]:
            """The camera messages in lists of IMAGE_BATCH images (and the messages between), each with its
            prefetch: the detector runs once on each list (each image's result is the same as alone)."""
            items = camera_messages(ingest, camera, intrinsics, slots)
            for group in counted_groups(items, lambda item: item[3].topic == Topic.CAMERA_IMAGE, IMAGE_BATCH):
                msgs = [cast(Any, m) for _, _, _, m in group]
                pre = batch_at(msgs, [m.topic == Topic.CAMERA_IMAGE for m in msgs], stage.prefetch_batch)
                yield [(*item, p) for item, p in zip(group, pre, strict=True)]

        def completed() -> Iterator[tuple[int, int, int, MemMessage, Any]]:
            """The prefetched lists, their crop embeddings made (one network call per list), item by item."""
            for batch in run_ahead(prefetched(), 2, "radlog-camera-prefetch"):
                done = stage.complete_batch([item[4] for item in batch])
                for (t_ns, order, k, m, _), pre in zip(batch, done, strict=True):
                    yield t_ns, order, k, m, pre

        # decoding + the detector on one thread, a list ahead of the embedding, the messages and the pipe here
        for t_ns, order, k, m, pre in completed():
            outs = [] if m.topic != Topic.CAMERA_IMAGE else list(stage.on_prefetched(cast(Any, m), pre))
            enc = [(o.topic, o.log_time_ns, o.message.SerializeToString()) for o in outs]
            conn.send_bytes(encode_record(Record(t_ns, order, k, m.topic, m.message.SerializeToString(), enc)))
        stage.finish()
        conn.send_bytes(encode_control("end"))
    except BaseException as err:  # handed to the parent, which raises it
        try:
            conn.send_bytes(encode_control("error", name=type(err).__name__, message=str(err)))
        except (OSError, ValueError):  # the parent has gone
            pass
    finally:
        conn.close()


def _import_ahead() -> None:
    """Import what :func:`serve` will need (torch, OpenCV, the camera models) while the parent, which started
    this process first, still does its own imports and loads its models.  A module that fails to import is left
    for :func:`serve` to report."""
    import importlib

    try:
        from radlog.radar.dsp import import_torch

        import_torch()
        for name in ("cv2", "radlog.models.camera_yolo", "radlog.models.image_embedding", "radlog.vision.detectors"):
            importlib.import_module(name)
    except ImportError:
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``FD`` (the pipe's write end) as the one argument; the configs as JSON on stdin."""
    from multiprocessing.connection import Connection

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print("usage: python -m radlog.stages.camera_process FD (configs as JSON on stdin)", file=sys.stderr)
        return 2
    conn = Connection(int(args[0]), readable=False)
    _import_ahead()
    raw = sys.stdin.buffer.read()
    if not raw:  # the parent ended before it sent the configs (e.g. it was interrupted): nothing to do
        return 1
    try:
        cfg = json.loads(raw)
        ingest, detect = _from_dict(IngestConfig, cfg["ingest"]), _from_dict(DetectStageConfig, cfg["detect"])
    except (ValueError, KeyError, TypeError) as err:
        print(f"radlog camera process: bad configs on stdin: {err}", file=sys.stderr)
        return 2
    serve(ingest, detect, str(cfg["source"]), conn)
    return 0


if __name__ == "__main__":
    sys.exit(main())
