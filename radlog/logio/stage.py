"""The loop every MCAP-to-MCAP stage shares: read, pass through, process, write, record provenance.

A stage declares a :class:`StageSpec` (which topics it consumes, produces, requires, and drops by
default) and supplies a :class:`StageProcessor`: ``on_message`` gets each consumed message and returns
the messages to write (zero or more :class:`OutMessage`), ``finish`` flushes whatever it still holds
at the end of the log.  :func:`run_stage` does the rest:

* every input message whose topic is not dropped is copied to the output byte for byte, in file
  order; dropped are the ``--drop`` topics, the spec's ``default_drop`` (unless ``--keep``), and the
  topics the stage ``produces`` (so rerunning a stage replaces its channels instead of doubling them);
* a consumed message is copied first (when not dropped) and the processor's outputs follow it;
* a required topic without a message raises :class:`~radlog.errors.MissingTopicError` (before the
  pass for a seekable file with a summary; at the end for a stream), and no output is left behind;
* progress goes to stderr; the output is atomic and carries the provenance chain;
* a :class:`PrefetchingProcessor` splits its work over two threads (``prefetch=N``); a
  :class:`BatchPrefetchingProcessor` gets its prefetches in batches (same results).

Example::

    spec = StageSpec("double", consumes={Topic.RADAR_CONFIG}, produces={"/doubled"})

    def on_config(msg: LogMessage) -> list[OutMessage]:
        cfg = msg.decode()
        cfg.num_loops *= 2
        return [OutMessage("/doubled", cfg, msg.log_time_ns)]

    run_stage(spec, FunctionProcessor(on_config), input="in.mcap", output="-", config=MyConfig())
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol, TypeVar, cast

from radlog.logio.records import LogMessage

_T = TypeVar("_T")


class OutMessage(NamedTuple):
    """A message a stage writes: protobuf ``message`` on ``topic`` at ``log_time_ns`` (ns since epoch)."""

    topic: str
    message: Any
    log_time_ns: int
    publish_time_ns: int | None = None


class StageProcessor(Protocol):
    """What a stage plugs into :func:`run_stage`."""

    def on_message(self, message: LogMessage) -> Iterable[OutMessage]:
        """Handle one consumed input message; return the messages to write now (possibly none)."""
        ...

    def finish(self) -> Iterable[OutMessage]:
        """The log has ended: return what is left to write (e.g. a partial batch)."""
        ...


class PrefetchingProcessor(StageProcessor, Protocol):
    """A :class:`StageProcessor` whose per-message work splits in two, run on two threads by :func:`run_stage`.

    ``prefetch(m)`` runs on a background thread, in log order, up to ``prefetch`` messages ahead of the
    caller; ``on_prefetched(m, prefetch(m))`` then runs on the caller's thread, in the same order.  The split
    pays when both halves spend most of their time outside the GIL (decoding, numpy, torch): they overlap on
    two cores.  ``prefetch`` must not touch state that ``on_prefetched`` changes; ``on_message(m)`` must equal
    ``on_prefetched(m, prefetch(m))`` (the one-thread path).
    """

    def prefetch(self, message: LogMessage) -> Any:
        """The first half of the work on one consumed message (thread-safe against :meth:`on_prefetched`)."""
        ...

    def on_prefetched(self, message: LogMessage, prefetched: Any) -> Iterable[OutMessage]:
        """The second half: the messages to write for ``message``, given its :meth:`prefetch` result."""
        ...


class BatchPrefetchingProcessor(PrefetchingProcessor, Protocol):
    """A :class:`PrefetchingProcessor` that prefetches several messages in one call (a network on a batch), and
    may finish a batch's prefetches on the caller's thread in one call too.

    ``prefetch_batch(ms)[i]`` must equal ``prefetch(ms[i])`` for every grouping of the messages, so that the
    runners may batch as suits them (:func:`run_stage`: up to :data:`PREFETCH_BATCH` consumed messages).
    ``complete_batch(ps)`` runs on the caller's thread (it may use the processor's state) on a batch's
    prefetches, ``None`` for the messages it does not consume, before ``on_prefetched`` gets them; a result it
    was not given must be completed by ``on_prefetched`` itself, with the same outputs.
    """

    def prefetch_batch(self, messages: Sequence[LogMessage]) -> list[Any]:
        """:meth:`prefetch` of each message, in order."""
        ...

    def complete_batch(self, prefetched: Sequence[Any]) -> list[Any]:
        """The prefetches made ready for :meth:`on_prefetched`, in order (caller's thread)."""
        ...


#: Consumed messages that :func:`run_stage` hands a :class:`BatchPrefetchingProcessor` at once.
PREFETCH_BATCH = 16


def batch_at(items: Sequence[_T], picked: Sequence[bool], fn: Callable[[list[_T]], Sequence[Any]]) -> list[Any]:
    """``fn`` called once on the ``picked`` items (in order, not at all when none is); its results at their
    items' places, None at the others."""
    chosen = [item for item, p in zip(items, picked, strict=True) if p]
    results = iter(fn(chosen) if chosen else ())
    return [next(results) if p else None for p in picked]


def counted_groups(items: Iterable[_T], counts: Callable[[_T], bool], size: int) -> Iterator[list[_T]]:
    """``items`` in consecutive lists, each closed at its ``size``-th item that ``counts`` (the items between wait
    with them, so the order is kept); the last list holds the rest."""
    group: list[_T] = []
    counted = 0
    for item in items:
        group.append(item)
        if counts(item):
            counted += 1
            if counted == size:
                yield group
                group, counted = [], 0
    if group:
        yield group


def complete_pairs(
    pairs: Sequence[tuple[_T, Any]], complete: Callable[[Sequence[Any]], list[Any]] | None
) -> list[tuple[_T, Any]]:
    """``(message, prefetched)`` pairs with their prefetches passed through ``complete`` (a ``complete_batch``;
    None: unchanged)."""
    if complete is None:
        return list(pairs)
    return list(zip((m for m, _ in pairs), complete([p for _, p in pairs]), strict=True))


@dataclass
class FunctionProcessor:
    """A :class:`StageProcessor` from plain functions: ``on_message(msg)`` and optional ``at_end()``."""

    func: Callable[[LogMessage], Iterable[OutMessage]]
    """Called with each consumed message."""
    at_end: Callable[[], Iterable[OutMessage]] | None = None
    """Called once at the end of the log."""

    def on_message(self, message: LogMessage) -> Iterable[OutMessage]:
        """Delegate to ``func``."""
        return self.func(message)

    def finish(self) -> Iterable[OutMessage]:
        """Delegate to ``at_end`` (nothing if unset)."""
        return self.at_end() if self.at_end is not None else ()


@dataclass(frozen=True)
class StageSpec:
    """The channel contract of a stage."""

    name: str
    """Stage name, recorded in provenance (``radlog.stage`` ``stage`` key)."""
    consumes: frozenset[str] = frozenset()
    """Topics whose messages are handed to the processor."""
    produces: frozenset[str] = frozenset()
    """Topics the stage writes; input messages on these topics are not passed through."""
    requires: frozenset[str] = frozenset()
    """Topics that must have at least one message in the input."""
    default_drop: frozenset[str] = frozenset()
    """Input topics not passed through unless kept with ``--keep`` (document them in the command's help)."""

    def __init__(
        self,
        name: str,
        consumes: Iterable[str] = (),
        produces: Iterable[str] = (),
        requires: Iterable[str] | None = None,
        default_drop: Iterable[str] = (),
    ) -> None:
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "consumes", frozenset(consumes))
        object.__setattr__(self, "produces", frozenset(produces))
        object.__setattr__(self, "requires", frozenset(self.consumes if requires is None else requires))
        object.__setattr__(self, "default_drop", frozenset(default_drop))

    def dropped(self, drop: Iterable[str] = (), keep: Iterable[str] = ()) -> frozenset[str]:
        """Topics not passed through, given the user's ``--drop`` and ``--keep`` lists."""
        return (self.default_drop - frozenset(keep)) | frozenset(drop) | self.produces


@dataclass
class StageResult:
    """Counts of one stage run."""

    messages_in: int = 0
    """Input messages read."""
    passed_through: int = 0
    """Input messages copied to the output."""
    consumed: int = 0
    """Input messages handed to the processor."""
    written: int = 0
    """Messages the processor produced."""
    per_topic_written: dict[str, int] = field(default_factory=dict)
    """Produced messages per topic."""


def run_stage(
    spec: StageSpec,
    processor: StageProcessor,
    *,
    input: str,
    output: str,
    config: Any,
    drop: Iterable[str] | None = (),
    keep: Iterable[str] | None = (),
    salvage: bool = False,
    quiet: bool | None = None,
    extra_inputs: Iterable[Any] = (),
    compression: str = "zstd",
    chunk_size: int | None = None,
    read_ahead: int = 0,
    prefetch: int = 0,
) -> StageResult:
    """Run one MCAP-to-MCAP stage (see the module doc); returns the counts.

    ``input``/``output`` are paths or ``-``; ``config`` is the stage's resolved config dataclass
    (recorded in provenance); ``extra_inputs`` are other inputs to name in provenance (e.g. an
    intrinsics file).  ``read_ahead`` > 0: a background thread reads (decompresses, CRC-checks) up to that
    many messages ahead of the processor (:func:`run_ahead`), for compute-heavy stages on big messages.
    ``prefetch`` > 0: the processor is a :class:`PrefetchingProcessor`; a further thread runs its ``prefetch``
    on the consumed messages up to that many ahead of ``on_prefetched`` (the output is the same); for a
    :class:`BatchPrefetchingProcessor`, up to that many batches of :data:`PREFETCH_BATCH` consumed messages,
    each batch then completed (``complete_batch``) on the caller's thread.
    """
    from radlog.logio.reader import open_log
    from radlog.logio.writer import DEFAULT_CHUNK_SIZE, open_output
    from radlog.progress import Progress

    dropped = spec.dropped(drop or (), keep or ())
    consumes = spec.consumes
    result = StageResult()
    per_topic = result.per_topic_written
    with open_log(input, salvage=salvage) as reader:
        reader.require_topics(spec.requires)
        with (
            open_output(
                output,
                stage=spec.name,
                config=config,
                inputs=[reader, *extra_inputs],
                compression=compression,
                chunk_size=chunk_size or DEFAULT_CHUNK_SIZE,
            ) as writer,
            Progress(reader.size, f"radlog {spec.name}", unit="B", quiet=quiet) as progress,
        ):

            def emit(outs: Iterable[OutMessage]) -> None:
                for out in outs:
                    writer.write(out.topic, out.message, out.log_time_ns, out.publish_time_ns)
                    result.written += 1
                    per_topic[out.topic] = per_topic.get(out.topic, 0) + 1

            messages = reader.messages()
            handle: Callable[[LogMessage, Any], Iterable[OutMessage]]
            if read_ahead > 0:
                messages = run_ahead(messages, read_ahead)
            if prefetch > 0:
                if not callable(getattr(processor, "prefetch", None)):
                    raise TypeError(f"stage {spec.name}: prefetch needs a PrefetchingProcessor")
                pre = cast("PrefetchingProcessor", processor)
                batch_fn = getattr(processor, "prefetch_batch", None)
                if callable(batch_fn):  # whole batches go through the queue: the next one is made meanwhile
                    batched = _prefetched_in_batches(messages, batch_fn, consumes, PREFETCH_BATCH)
                    complete = getattr(processor, "complete_batch", None)
                    items = _flattened(run_ahead(batched, prefetch, "radlog-prefetch"), complete)
                else:
                    items = run_ahead(_prefetched(messages, pre.prefetch, consumes), prefetch, "radlog-prefetch")
                handle = pre.on_prefetched
            else:
                items = ((m, None) for m in messages)

                def handle(message: LogMessage, _: Any) -> Iterable[OutMessage]:
                    return processor.on_message(message)

            for message, prefetched in items:
                result.messages_in += 1
                topic = message.topic
                if topic not in dropped:
                    writer.copy(message)
                    result.passed_through += 1
                if topic in consumes:
                    result.consumed += 1
                    emit(handle(message, prefetched))
                progress.update(reader.bytes_read)
            emit(processor.finish())
    return result


def _prefetched(
    messages: Iterator[LogMessage], fn: Callable[[LogMessage], Any], topics: frozenset[str]
) -> Iterator[tuple[LogMessage, Any]]:
    """``(message, fn(message))`` for the messages on ``topics``, ``(message, None)`` for the others."""
    try:
        for m in messages:
            yield m, (fn(m) if m.topic in topics else None)
    finally:
        close = getattr(messages, "close", None)
        if close is not None:
            close()  # an upstream read-ahead thread stops too


def _prefetched_in_batches(
    messages: Iterator[LogMessage],
    fn: Callable[[Sequence[LogMessage]], list[Any]],
    topics: frozenset[str],
    size: int,
) -> Iterator[list[tuple[LogMessage, Any]]]:
    """:func:`_prefetched` in lists, with ``fn`` (a ``prefetch_batch``) called on up to ``size`` consumed messages
    at once; the messages between them wait with them, so the order is kept."""

    try:
        for group in counted_groups(messages, lambda m: m.topic in topics, size):
            yield list(zip(group, batch_at(group, [m.topic in topics for m in group], fn), strict=True))
    finally:
        close = getattr(messages, "close", None)
        if close is not None:
            close()  # an upstream read-ahead thread stops too


def _flattened(
    batches: Generator[list[tuple[LogMessage, Any]], None, None],
    complete: Callable[[Sequence[Any]], list[Any]] | None = None,
) -> Iterator[tuple[LogMessage, Any]]:
    """The ``(message, prefetched)`` pairs of ``batches``' lists, in order, each list's prefetches first passed
    through ``complete`` (a ``complete_batch``, on this thread); closing this closes ``batches`` (its thread
    stops)."""
    try:
        for batch in batches:
            yield from complete_pairs(batch, complete)
    finally:
        batches.close()


def run_ahead(messages: Iterator[_T], depth: int, name: str = "radlog-read-ahead") -> Generator[_T, None, None]:
    """The items of ``messages``, pulled by a daemon thread (``name``) up to ``depth`` ahead of the caller.

    Work inside ``messages`` that releases the GIL (decompression, CRC checks, numpy, torch, pipe reads) then
    overlaps the caller's work on a second core.  Order is kept; an error raised by ``messages`` (e.g. a
    :class:`~radlog.errors.LogFormatError`) is raised here, at its place in the stream.  When the caller stops
    early, the thread stops at its next item and closes ``messages`` (a nested read-ahead stops too).
    """
    import queue
    import threading

    q: queue.Queue[tuple[int, Any]] = queue.Queue(maxsize=max(1, depth))
    stop = threading.Event()

    def put(item: tuple[int, Any]) -> bool:
        while not stop.is_set():
            try:
                q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def pump() -> None:
        try:
            for m in messages:
                if not put((0, m)):
                    return
            put((1, None))
        except BaseException as err:  # handed to the caller, raised there
            put((2, err))
        finally:
            close = getattr(messages, "close", None)
            if close is not None:
                close()  # e.g. a generator with its own read-ahead thread: stopped from this thread

    worker = threading.Thread(target=pump, name=name, daemon=True)
    worker.start()
    try:
        while True:
            kind, value = q.get()
            if kind == 0:
                yield value
            elif kind == 1:
                return
            else:
                raise value
    finally:
        stop.set()
        worker.join(timeout=1.0)


__all__ = [
    "PREFETCH_BATCH",
    "BatchPrefetchingProcessor",
    "FunctionProcessor",
    "OutMessage",
    "PrefetchingProcessor",
    "StageProcessor",
    "StageResult",
    "StageSpec",
    "batch_at",
    "complete_pairs",
    "counted_groups",
    "run_ahead",
    "run_stage",
]
