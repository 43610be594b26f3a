"""The shared stage loop: pass-through, --drop/--keep, produced topics, required topics, pipes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from radlog.errors import LogFormatError, MissingTopicError
from radlog.logio import Topic, open_log
from radlog.logio.provenance import parse_chain

from .toy_stages import COUNT_TOPIC, SIZES_TOPIC, run

TOY = Path(__file__).with_name("toy_stages.py")
REPO = Path(__file__).resolve().parents[2]


def _read(path: Path) -> tuple[list[Any], list[Any]]:
    with open_log(path) as reader:
        messages = list(reader.messages())
        return messages, parse_chain(reader.provenance())


def test_pass_through_and_outputs_in_order(tmp_path: Path, golden: Any) -> None:
    out = tmp_path / "sizes.mcap"
    result = run("sizes", str(golden.GOLDEN_PATH), str(out))
    messages, chain = _read(out)
    originals, _ = _read(Path(golden.GOLDEN_PATH))
    assert result.messages_in == len(originals) == result.passed_through
    assert result.consumed == result.written == 4
    # Every input message is there, byte for byte, in order; each image is followed by its size.
    assert [(m.topic, m.data) for m in messages if m.topic != SIZES_TOPIC] == [(m.topic, m.data) for m in originals]
    for i, m in enumerate(messages):
        if m.topic == Topic.CAMERA_IMAGE:
            assert messages[i + 1].topic == SIZES_TOPIC
            assert messages[i + 1].decode().message == f"bytes={len(m.decode().data)}"
    assert [r.stage for r in chain] == ["golden", "sizes"]
    assert chain[1].config == {"prefix": "bytes="}


def test_drop_default_drop_keep_and_rerun(tmp_path: Path, golden: Any) -> None:
    sizes = tmp_path / "sizes.mcap"
    run("sizes", str(golden.GOLDEN_PATH), str(sizes))
    counted = tmp_path / "count.mcap"
    run("count", str(sizes), str(counted), drop=[Topic.CAMERA_IMAGE])
    messages, chain = _read(counted)
    topics = {m.topic for m in messages}
    assert Topic.CAMERA_IMAGE not in topics  # --drop
    assert Topic.RADAR_RANGE_AZIMUTH not in topics  # the stage's default drop
    assert SIZES_TOPIC in topics and Topic.RADAR_CONFIG in topics and "/debug/note" in topics
    (count,) = [m for m in messages if m.topic == COUNT_TOPIC]
    assert count.decode().message == "images=4"
    assert [(r.stage, r.sequence) for r in chain] == [("golden", 0), ("sizes", 1), ("count", 2)]
    kept = tmp_path / "kept.mcap"
    run("count", str(sizes), str(kept), keep=[Topic.RADAR_RANGE_AZIMUTH])
    assert Topic.RADAR_RANGE_AZIMUTH in {m.topic for m in _read(kept)[0]}
    # Rerunning a stage on its own output replaces its channel instead of doubling it.
    again = tmp_path / "again.mcap"
    run("count", str(counted), str(again))
    assert [m.topic for m in _read(again)[0]].count(COUNT_TOPIC) == 1


def test_missing_required_topic_leaves_no_output(tmp_path: Path, golden: Any) -> None:
    out = tmp_path / "count.mcap"
    with pytest.raises(MissingTopicError, match=f"no channel '{SIZES_TOPIC}'"):
        run("count", str(golden.GOLDEN_PATH), str(out))
    assert not out.exists()
    assert [p for p in tmp_path.iterdir()] == []


def _toy(*args: str, stdin: Any = None, stdout: Any = None) -> subprocess.Popen[bytes]:
    env = dict(os.environ, SOURCE_DATE_EPOCH="1700000000", RADLOG_QUIET="1")
    return subprocess.Popen(
        [sys.executable, str(TOY), *args], stdin=stdin, stdout=stdout, stderr=subprocess.PIPE, env=env, cwd=REPO
    )


def test_pipe_gives_the_same_bytes_as_files(tmp_path: Path, golden: Any) -> None:
    """sizes | count through stdin/stdout equals the same chain through files, except the input names."""
    mid = tmp_path / "mid.mcap"
    by_file = tmp_path / "by_file.mcap"
    for args in (("sizes", str(golden.GOLDEN_PATH), str(mid)), ("count", str(mid), str(by_file))):
        p = _toy(*args)
        _, err = p.communicate(timeout=60)
        assert p.returncode == 0, err.decode()
    by_pipe = tmp_path / "by_pipe.mcap"
    with open(golden.GOLDEN_PATH, "rb") as source, open(by_pipe, "wb") as sink:
        first = _toy("sizes", "-", "-", stdin=source, stdout=subprocess.PIPE)
        second = _toy("count", "-", "-", stdin=first.stdout, stdout=sink)
        assert first.stdout is not None
        first.stdout.close()
        _, err2 = second.communicate(timeout=60)
        _, err1 = first.communicate(timeout=60)
    assert first.returncode == 0, err1.decode()
    assert second.returncode == 0, err2.decode()
    file_bytes, pipe_bytes = by_file.read_bytes(), by_pipe.read_bytes()
    # Identical up to the provenance records (which name the inputs: a path, or <stdin>) ...
    cut = file_bytes.index(b"radlog.stage") - 13
    assert pipe_bytes[:cut] == file_bytes[:cut]
    # ... and the provenance is the same but for the input identities.
    file_chain, pipe_chain = _read(by_file)[1], _read(by_pipe)[1]
    strip = lambda chain: [(r.stage, r.sequence, r.config, r.created) for r in chain]  # noqa: E731
    assert strip(file_chain) == strip(pipe_chain)
    assert pipe_chain[-1].inputs[0]["path"] == "<stdin>"
    assert file_chain[-1].inputs[0]["path"] == str(mid)


def test_pipe_error_in_the_middle(tmp_path: Path) -> None:
    """A stage fed a broken stream fails with one radlog error line and exit code 2."""
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x01" + b"\xff" * 20)
    with open(bad, "rb") as source:
        p = _toy("sizes", "-", "-", stdin=source, stdout=subprocess.PIPE)
        _, err = p.communicate(timeout=60)
    assert p.returncode == 2
    lines = err.decode().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("radlog: error: <stdin>: ")


class _SplitSizes:
    """The sizes stage as a PrefetchingProcessor: decoding on the prefetch thread, the message on the caller's."""

    def __init__(self, fail_at: int | None = None) -> None:
        import threading

        self.fail_at = fail_at
        self.prefetch_threads: set[int] = set()
        self.caller_threads: set[int] = set()
        self.seen = 0
        self._ident = threading.get_ident

    def prefetch(self, message: Any) -> int:
        from radlog.errors import LogFormatError

        self.prefetch_threads.add(self._ident())
        size = len(message.decode().data)
        if self.fail_at is not None and message.log_time_ns == self.fail_at:
            raise LogFormatError(f"image at {message.log_time_ns} ns does not decode")
        return size

    def on_prefetched(self, message: Any, size: int) -> list[Any]:
        from .toy_stages import OutMessage, _log

        self.caller_threads.add(self._ident())
        self.seen += 1
        return [OutMessage(SIZES_TOPIC, _log(f"bytes={size}", message.log_time_ns), message.log_time_ns)]

    def on_message(self, message: Any) -> list[Any]:
        return self.on_prefetched(message, self.prefetch(message))

    def finish(self) -> list[Any]:
        return []


def test_prefetch_splits_the_work_over_two_threads_with_the_same_output(tmp_path: Path, golden: Any) -> None:
    import threading

    from radlog.logio.stage import run_stage

    from .toy_stages import SIZES_SPEC, SizesConfig

    outs = {}
    for prefetch in (0, 2):
        for read_ahead in (0, 3):
            proc = _SplitSizes()
            out = tmp_path / f"p{prefetch}r{read_ahead}.mcap"
            result = run_stage(
                SIZES_SPEC, proc, input=str(golden.GOLDEN_PATH), output=str(out), config=SizesConfig(),
                prefetch=prefetch, read_ahead=read_ahead,
            )  # fmt: skip
            assert result.consumed == result.written == proc.seen == 4
            assert proc.caller_threads == {threading.get_ident()}
            assert (proc.prefetch_threads == proc.caller_threads) is (prefetch == 0)
            outs[prefetch, read_ahead] = [(m.topic, m.log_time_ns, m.data) for m in _read(out)[0]]
    assert len({tuple(v) for v in outs.values()}) == 1  # the same messages, in the same order


def test_prefetch_error_is_raised_in_place_and_leaves_no_output(tmp_path: Path, golden: Any) -> None:
    from radlog.errors import LogFormatError
    from radlog.logio.stage import run_stage

    from .toy_stages import SIZES_SPEC, SizesConfig

    originals, _ = _read(Path(golden.GOLDEN_PATH))
    images = [m.log_time_ns for m in originals if m.topic == Topic.CAMERA_IMAGE]
    proc = _SplitSizes(fail_at=images[2])
    out = tmp_path / "bad.mcap"
    with pytest.raises(LogFormatError, match="does not decode"):
        run_stage(SIZES_SPEC, proc, input=str(golden.GOLDEN_PATH), output=str(out), config=SizesConfig(), prefetch=2)
    assert proc.seen == 2  # the images before the bad one were handled, none after it
    assert not out.exists() and not list(tmp_path.iterdir())


class _BatchSizes(_SplitSizes):
    """:class:`_SplitSizes` as a BatchPrefetchingProcessor: records the batches it is given."""

    def __init__(self, fail_at: int | None = None) -> None:
        super().__init__(fail_at)
        self.batches: list[list[int]] = []

    def prefetch_batch(self, messages: Any) -> list[int]:
        self.batches.append([m.log_time_ns for m in messages])
        return [self.prefetch(m) for m in messages]


def test_batch_prefetch_gets_consumed_messages_in_batches_with_the_same_output(
    tmp_path: Path, golden: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    from radlog.logio import stage
    from radlog.logio.stage import run_stage

    from .toy_stages import SIZES_SPEC, SizesConfig

    monkeypatch.setattr(stage, "PREFETCH_BATCH", 3)
    originals, _ = _read(Path(golden.GOLDEN_PATH))
    images = [m.log_time_ns for m in originals if m.topic == Topic.CAMERA_IMAGE]
    assert len(images) == 4
    outs = []
    for proc in (_SplitSizes(), _BatchSizes()):
        out = tmp_path / f"{type(proc).__name__}.mcap"
        run_stage(SIZES_SPEC, proc, input=str(golden.GOLDEN_PATH), output=str(out), config=SizesConfig(), prefetch=2)
        outs.append([(m.topic, m.log_time_ns, m.data) for m in _read(out)[0]])
    assert outs[0] == outs[1]  # the same messages, in the same order
    assert proc.batches == [images[:3], images[3:]]  # only consumed messages, the last batch shorter

    bad = _BatchSizes(fail_at=images[3])
    out = tmp_path / "bad.mcap"
    with pytest.raises(LogFormatError, match="does not decode"):
        run_stage(SIZES_SPEC, bad, input=str(golden.GOLDEN_PATH), output=str(out), config=SizesConfig(), prefetch=2)
    assert bad.seen == 3 and not out.exists()


def test_batch_at_runs_once_on_the_picked_items_and_puts_results_in_place() -> None:
    from radlog.logio.stage import batch_at

    calls: list[list[str]] = []

    def upper(items: list[str]) -> list[str]:
        calls.append(items)
        return [s.upper() for s in items]

    assert batch_at(["a", "b", "c", "d"], [True, False, True, False], upper) == ["A", None, "C", None]
    assert calls == [["a", "c"]]
    assert batch_at(["a", "b"], [False, False], upper) == [None, None]
    assert calls == [["a", "c"]]  # no call without a picked item


def test_counted_groups_close_at_every_nth_counted_item_and_keep_the_order() -> None:
    from radlog.logio.stage import counted_groups

    items = ["x", "A", "y", "B", "C", "z", "D"]
    groups = list(counted_groups(items, str.isupper, 2))
    assert groups == [["x", "A", "y", "B"], ["C", "z", "D"]]
    assert list(counted_groups(["A", "B", "c"], str.isupper, 2)) == [["A", "B"], ["c"]]  # the rest: a last list
    assert list(counted_groups([], str.isupper, 2)) == []
