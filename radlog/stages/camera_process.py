"""The child side of calibrate's camera process (:class:`radlog.stages.calibrate.CameraProcess`).

``python -m radlog.stages.camera_process FD`` reads ``(IngestConfig, DetectStageConfig, source)`` pickled on
stdin, reads the capture's camera frames as ``radlog ingest`` does, runs the camera half of the detect stage on
each (decoding and the detector on one thread, the crop embedding and the messages on another) and sends the
results, in order and in batches, through the pipe whose write end is file descriptor ``FD``.  It is a fresh
interpreter so that neither fork (the parent runs threads) nor multiprocessing's spawn (which re-runs the
caller's main module) is needed.  Ctrl-C is the parent's: this process ignores it and is ended by the parent.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from dataclasses import replace
from typing import Any, cast

from radlog.logio.topics import Topic
from radlog.stages.detect import DetectStageConfig
from radlog.stages.ingest import IngestConfig


def serve(ingest: IngestConfig, detect: DetectStageConfig, source: str, conn: Any) -> None:
    """The camera process: the capture's camera messages and the detect stage's outputs for each, sent in batches.

    Each record is ``(t_ns, order, index, topic, payload, outs)``: the serialised message and, for an image,
    the serialised detect outputs ``[(topic, log_time_ns, payload)]``.  The stream ends with ``("end",)`` or, on
    an error, ``("error", class name, message)``.  Ctrl-C is the parent's to handle (it ends this process).
    """
    from radlog.stages.calibrate import CAMERA_BATCH, MemMessage, _camera_source, camera_messages

    try:
        from radlog.radar.dsp import import_torch

        import_torch()
        from radlog.logio.stage import _read_ahead
        from radlog.stages.detect import DetectStage

        stage = DetectStage(replace(detect, radar_detector="none"), source)
        camera, intrinsics = _camera_source(ingest)

        def prefetched() -> Iterator[tuple[int, int, int, MemMessage, Any]]:
            for t_ns, order, k, m in camera_messages(ingest, camera, intrinsics):
                yield t_ns, order, k, m, (stage.prefetch(cast(Any, m)) if m.topic == Topic.CAMERA_IMAGE else None)

        batch: list[Any] = []
        for t_ns, order, k, m, pre in _read_ahead(prefetched(), 2):  # decode + detector | embedding + messages
            outs = [] if m.topic != Topic.CAMERA_IMAGE else list(stage.on_prefetched(cast(Any, m), pre))
            enc = [(o.topic, o.log_time_ns, o.message.SerializeToString()) for o in outs]
            batch.append((t_ns, order, k, m.topic, m.message.SerializeToString(), enc))
            if len(batch) >= CAMERA_BATCH:
                conn.send(batch)
                batch = []
        stage.finish()
        conn.send(batch)
        conn.send(("end",))
    except BaseException as err:  # handed to the parent, which raises it
        try:
            conn.send(("error", type(err).__name__, str(err)))
        except (OSError, ValueError):  # the parent has gone
            pass
    finally:
        conn.close()


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``FD`` (the pipe's write end) as the one argument; the configs pickled on stdin."""
    import pickle
    from multiprocessing.connection import Connection

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print("usage: python -m radlog.stages.camera_process FD (configs pickled on stdin)", file=sys.stderr)
        return 2
    conn = Connection(int(args[0]), readable=False)
    ingest, detect, source = pickle.loads(sys.stdin.buffer.read())  # written by the parent process only
    serve(ingest, detect, source, conn)
    return 0


if __name__ == "__main__":
    sys.exit(main())
