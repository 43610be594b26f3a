"""Writing a stage's MCAP output atomically, with protobuf schemas and provenance.

:func:`open_output` returns a :class:`LogWriter` (a context manager):

* a path target is written to a hidden temporary file beside it (same directory, so the final
  rename is atomic), flushed, fsync'ed and renamed over the target when the ``with`` block ends
  normally; on any exception, ``KeyboardInterrupt`` or SIGTERM the temporary file is removed and an
  existing target is left untouched; the temporary's name carries host and pid, and a temporary left
  by a process killed with SIGKILL is removed by the next run writing the same target
  (:func:`radlog.fsutil.remove_stale_temps`);
* ``"-"`` writes to stdout (binary), for pipelines; a terminal is refused;
* :meth:`LogWriter.write` registers a protobuf schema (a ``FileDescriptorSet`` of the message's file
  and its dependencies, as Foxglove expects) and a channel on first use of a topic;
  :meth:`LogWriter.copy` passes an input message through byte for byte, with its input schema;
* on close the inputs' ``radlog.stage`` records are carried forward and this stage's record is added
  (:mod:`radlog.logio.provenance`).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterable
from types import FrameType, TracebackType
from typing import IO, Any

from radlog.errors import OutputError
from radlog.fsutil import create_temp_file
from radlog.logio.mcapwrite import COMPRESSIONS, McapRecordWriter
from radlog.logio.provenance import merge_chain, next_sequence, path_identity, stage_record
from radlog.logio.records import LogChannel, LogIdentity, LogMessage, LogSchema
from radlog.logio.topics import MCAP_PROFILE, MESSAGE_ENCODING, PROVENANCE_METADATA, SCHEMA_ENCODING

#: Default uncompressed chunk size (bytes).
DEFAULT_CHUNK_SIZE = 4 << 20
#: Default zstd level: level 1 compresses int16 ADC data about as well as level 3 at ~6x the speed.
DEFAULT_ZSTD_LEVEL = 1


def _library() -> str:
    from importlib.metadata import PackageNotFoundError, version

    from radlog import __version__

    try:
        mcap_version = version("mcap")
    except PackageNotFoundError:
        mcap_version = "?"
    return f"radlog/{__version__} mcap-python/{mcap_version}"


class _Interrupted(KeyboardInterrupt):
    """SIGTERM, turned into an exception so the output is cleaned up."""


class LogWriter:
    """An MCAP output being written (see the module doc). Use :func:`open_output`."""

    def __init__(
        self,
        target: str,
        *,
        stage: str,
        config: Any,
        inputs: Iterable[Any],
        compression: str = "zstd",
        compression_level: int = DEFAULT_ZSTD_LEVEL,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise OutputError(f"{target}: unknown chunk compression '{compression}' (use {', '.join(COMPRESSIONS)})")
        self.target = target
        self.stage = stage
        self.config = config
        self.inputs = list(inputs)
        self._tmp_path: str | None = None
        self._file: IO[bytes]
        self._closed = False
        self._old_sigterm: Any = None
        if target == "-":
            if sys.stdout.isatty():
                raise OutputError("<stdout>: refusing to write a binary MCAP log to a terminal (use -o FILE or a pipe)")
            self.name = "<stdout>"
            self._file = sys.stdout.buffer
        else:
            self.name = target
            directory = os.path.dirname(os.path.abspath(target))
            if os.path.isdir(target):
                raise OutputError(f"{target}: is a directory (give a file name for the output)")
            if not os.path.isdir(directory):
                raise OutputError(f"{target}: directory {directory} does not exist")
            try:
                fd, tmp = create_temp_file(target)
            except OSError as err:
                raise OutputError(f"{target}: cannot write in {directory}: {err.strerror}") from err
            self._tmp_path = str(tmp)
            self._file = os.fdopen(fd, "wb", buffering=1 << 20)
        self._schemas: dict[Any, int] = {}
        self._channels: dict[Any, int] = {}
        self._topic_schema: dict[str, str] = {}
        self._sequences: dict[int, int] = {}
        self._extra_metadata: list[tuple[str, dict[str, str]]] = []
        try:
            self._mcap = McapRecordWriter(
                self._file,
                chunk_size=chunk_size,
                compression=compression,
                level=compression_level,
                profile=MCAP_PROFILE,
                library=_library(),
            )
        except BrokenPipeError:
            self.abort()
            raise  # the reader of our stdout is gone already: the CLI ends quietly (exit 141)
        except OSError as err:
            self.abort()
            raise OutputError(f"{self.name}: write failed: {err.strerror}") from err

    # ----- context manager -------------------------------------------------------------------------
    def __enter__(self) -> LogWriter:
        if threading.current_thread() is threading.main_thread():
            try:
                if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
                    self._old_sigterm = signal.signal(signal.SIGTERM, self._on_sigterm)
            except ValueError:
                self._old_sigterm = None
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            if exc_type is None:
                self.close()
            else:
                self.abort()
        finally:
            if self._old_sigterm is not None:
                signal.signal(signal.SIGTERM, self._old_sigterm)
                self._old_sigterm = None

    @staticmethod
    def _on_sigterm(signum: int, frame: FrameType | None) -> None:
        raise _Interrupted()

    # ----- writing ---------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._mcap.message_count

    @property
    def bytes_written(self) -> int:
        """Bytes written so far."""
        return self._mcap.bytes_written

    def _schema_id(self, name: str, encoding: str, data: bytes) -> int:
        key = (name, encoding, data)
        schema_id = self._schemas.get(key)
        if schema_id is None:
            schema_id = self._guard(lambda: self._mcap.add_schema(name, encoding, data))
            self._schemas[key] = schema_id
        return schema_id

    def _guard(self, action: Any) -> Any:
        try:
            return action()
        except BrokenPipeError:
            raise  # the reader of our stdout went away: the CLI ends quietly
        except OSError as err:
            raise OutputError(f"{self.name}: write failed: {err.strerror or err}") from err

    def write(
        self,
        topic: str,
        message: Any,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        *,
        sequence: int | None = None,
    ) -> None:
        """Serialize a protobuf ``message`` onto ``topic`` at ``log_time_ns`` (publish time defaults to it).

        ``sequence`` defaults to a per-channel counter (0, 1, ...).  A topic keeps the schema of its first message.
        """
        cls = type(message)
        key = (topic, cls)
        channel_id = self._channels.get(key)
        if channel_id is None:
            full_name = cls.DESCRIPTOR.full_name
            previous = self._topic_schema.get(topic)
            if previous is not None and previous != full_name:
                raise ValueError(f"topic {topic!r} carries {previous}; cannot write a {full_name} on it")
            from radlog.logio.schemas import file_descriptor_set

            schema_id = self._schema_id(full_name, SCHEMA_ENCODING, file_descriptor_set(cls))
            channel_id = self._guard(lambda: self._mcap.add_channel(topic, MESSAGE_ENCODING, schema_id, {}))
            self._channels[key] = channel_id
            self._topic_schema[topic] = full_name
        self._add(channel_id, message.SerializeToString(), log_time_ns, publish_time_ns, sequence)

    def write_raw(
        self,
        channel: LogChannel,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        *,
        sequence: int | None = None,
    ) -> None:
        """Write already-serialized ``data`` on ``channel`` (any encoding; the schema is taken from the channel)."""
        channel_id = self._channels.get(channel)
        if channel_id is None:
            schema = channel.schema
            schema_id = 0 if schema is None else self._schema_id(schema.name, schema.encoding, schema.data)
            previous = self._topic_schema.get(channel.topic)
            if previous is not None and previous != channel.schema_name:
                raise ValueError(
                    f"topic {channel.topic!r} carries {previous}; "
                    f"cannot also write {channel.schema_name or 'schemaless'}"
                )
            metadata = dict(channel.metadata)
            channel_id = self._guard(
                lambda: self._mcap.add_channel(channel.topic, channel.message_encoding, schema_id, metadata)
            )
            self._channels[channel] = channel_id
            self._topic_schema[channel.topic] = channel.schema_name
        self._add(channel_id, data, log_time_ns, publish_time_ns, sequence)

    def copy(self, message: LogMessage) -> None:
        """Pass an input message through unchanged: same bytes, times, sequence, schema and channel metadata."""
        self.write_raw(
            message.channel, message.data, message.log_time_ns, message.publish_time_ns, sequence=message.sequence
        )

    def _add(
        self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int | None, sequence: int | None
    ) -> None:
        if sequence is None:
            sequence = self._sequences.get(channel_id, 0)
        self._sequences[channel_id] = sequence + 1
        if log_time_ns < 0:
            raise ValueError(f"log time must be >= 0 ns since the epoch, got {log_time_ns}")
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        self._guard(lambda: self._mcap.add_message(channel_id, log_time_ns, publish, sequence & 0xFFFFFFFF, data))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Add a metadata record of the stage's own (written on close, before the provenance)."""
        self._extra_metadata.append((name, dict(data)))

    # ----- closing ---------------------------------------------------------------------------------
    def _input_identities_and_chains(self) -> tuple[list[LogIdentity], list[list[dict[str, str]]]]:
        from radlog.logio.reader import LogReader

        identities: list[LogIdentity] = []
        chains: list[list[dict[str, str]]] = []
        for item in self.inputs:
            if isinstance(item, LogReader):
                chains.append(item.provenance())
                identities.append(item.identity())
            elif isinstance(item, LogIdentity):
                identities.append(item)
            else:
                identities.append(path_identity(item))
        return identities, chains

    def close(self, created_ns: int | None = None) -> None:
        """Finish the file: metadata, provenance, summary; then fsync and rename over the target."""
        if self._closed:
            return
        try:
            identities, chains = self._input_identities_and_chains()
            chain = merge_chain(chains)
            record = stage_record(self.stage, self.config, identities, next_sequence(chain), created_ns)

            def finish() -> None:
                for name, data in self._extra_metadata:
                    self._mcap.add_metadata(name, data)
                for previous in chain:
                    self._mcap.add_metadata(PROVENANCE_METADATA, previous)
                self._mcap.add_metadata(PROVENANCE_METADATA, record)
                self._mcap.finish()
                self._file.flush()
                if self._tmp_path is not None:
                    os.fsync(self._file.fileno())

            self._guard(finish)
            if self._tmp_path is not None:
                self._file.close()
                try:
                    os.replace(self._tmp_path, self.target)
                except OSError as err:
                    raise OutputError(
                        f"{self.target}: cannot rename the finished output into place: {err.strerror}"
                    ) from err
                self._tmp_path = None
            self._closed = True
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Discard the output: remove the temporary file (the target is left as it was)."""
        self._closed = True
        mcap = getattr(self, "_mcap", None)
        if mcap is not None:
            mcap.abort()
        if self._tmp_path is not None:
            try:
                self._file.close()
            except OSError:
                pass
            try:
                os.unlink(self._tmp_path)
            except FileNotFoundError:
                pass
            self._tmp_path = None
        else:
            try:
                self._file.flush()
            except (OSError, ValueError):
                pass


def open_output(
    path_or_dash: str | os.PathLike[str],
    *,
    stage: str,
    config: Any,
    inputs: Iterable[Any],
    compression: str = "zstd",
    compression_level: int = DEFAULT_ZSTD_LEVEL,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> LogWriter:
    """Open a stage's MCAP output (a path, or ``"-"`` for stdout); use as a context manager.

    ``stage`` names the stage; ``config`` is its resolved config dataclass (recorded as JSON);
    ``inputs`` are :class:`~radlog.logio.reader.LogReader` objects (their provenance is carried
    forward), paths of other inputs (capture dirs, files) or :class:`LogIdentity` values.
    ``compression`` is ``zstd`` (at ``compression_level``), ``lz4`` or ``none``; ``chunk_size`` is the
    uncompressed chunk size in bytes.
    """
    return LogWriter(
        os.fspath(path_or_dash),
        stage=stage,
        config=config,
        inputs=inputs,
        compression=compression,
        compression_level=compression_level,
        chunk_size=chunk_size,
    )


__all__ = ["DEFAULT_CHUNK_SIZE", "DEFAULT_ZSTD_LEVEL", "LogSchema", "LogWriter", "open_output"]
