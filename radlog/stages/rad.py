"""The ``rad`` stage: /radar/config + /radar/adc -> /radar/rad (radlog.RadCube) + /radar/range_azimuth.

Streams the log: ADC frames are decoded into a small batch buffer (``batch_frames`` frames), the batch
goes through :class:`radlog.radar.dsp.RadProcessor`, and one RadCube and one heatmap per frame are
written with the frame's log time.  Memory is bounded by the batch, whatever the log length.  Other
channels pass through (see :func:`radlog.logio.stage.run_stage`); /radar/adc is dropped by default
because the next stage (detect) needs only the cube.

Outputs of a frame are written when its batch is complete, so in file order they can follow up to
``batch_frames - 1`` later frames' worth of passed-through messages; their log times are exact.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from radlog.errors import ConfigError, LogFormatError
from radlog.logio.records import LogMessage
from radlog.logio.stage import OutMessage, StageSpec
from radlog.logio.topics import FrameId, Topic
from radlog.radar.dsp import RadParams, RadProcessor

_ENCODING_ENUM = {"magnitude_float16": 1, "db_float16": 2, "complex64": 3}

SPEC = StageSpec(
    "rad",
    consumes={Topic.RADAR_CONFIG, Topic.RADAR_ADC},
    produces={Topic.RADAR_RAD, Topic.RADAR_RANGE_AZIMUTH},
    requires={Topic.RADAR_CONFIG, Topic.RADAR_ADC},
    default_drop={Topic.RADAR_ADC},
)
"""Channel contract of the stage."""


@dataclass(frozen=True)
class RadStageConfig:
    """Resolved configuration of ``radlog rad`` (recorded as provenance)."""

    params: RadParams = field(default_factory=RadParams)
    """The DSP chain's options (windows, FFT sizes, clutter removal, encoding, elevation)."""
    batch_frames: int = 8
    """Frames processed together (faster FFTs/GEMMs); bounds the stage's memory."""
    heatmap_dynamic_range_db: float = 40.0
    """/radar/range_azimuth maps [frame peak - this, frame peak] dB of max-over-Doppler to mono8 0..255."""
    compression: str = "zstd"
    """MCAP chunk compression of the output: zstd, lz4 or none."""

    def validate(self) -> None:
        """Raise :class:`ConfigError` for an impossible option."""
        self.params.validate()
        if self.batch_frames < 1:
            raise ConfigError(f"--batch must be >= 1, got {self.batch_frames}")
        if not self.heatmap_dynamic_range_db > 0:
            raise ConfigError(f"--heatmap-db must be > 0, got {self.heatmap_dynamic_range_db}")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError(f"unknown compression '{self.compression}' (zstd, lz4 or none)")


def heatmap_mono8(range_azimuth_db: npt.NDArray[np.float32], dynamic_range_db: float) -> npt.NDArray[np.uint8]:
    """A range-azimuth dB map ``[K, A]`` as a mono8 image ``[K, A]`` with the farthest range in row 0.

    Columns run left to right in azimuth (ascending sin(azimuth), +x right), rows from far (top) to
    near (bottom), so the image reads like a bird's-eye view from behind the radar.  The frame's peak
    maps to 255, ``peak - dynamic_range_db`` and below to 0.
    """
    db = np.asarray(range_azimuth_db, dtype=np.float32)[::-1]
    top = float(np.max(db)) if db.size else 0.0
    scaled = (db - (top - dynamic_range_db)) * (255.0 / dynamic_range_db)
    out: npt.NDArray[np.uint8] = np.clip(scaled, 0.0, 255.0).astype(np.uint8)
    return out


class CubeInMemory(NamedTuple):
    """A /radar/rad message handed on in memory (``radlog calibrate``, which never writes the channel): the
    RadCube without its value bytes, and the arrays those bytes would hold.

    Serialising a frame's megabytes into the message and reading them back (each read of a protobuf bytes
    field copies them) is most of the cost of passing a cube from one stage to the next; the values are the
    same.  :func:`decode_cube` and :func:`cube_header` take either form.
    """

    header: Any
    """The RadCube with every field but ``data`` and ``elevation_rad``."""
    cube: npt.NDArray[Any]
    """``[range, azimuth, doppler]`` values (float16 or complex64)."""
    elevation_rad: npt.NDArray[np.float16] | None
    """``[range, azimuth]`` (or ``[range, azimuth, doppler]``) elevation, or None."""


class RadStage:
    """The :class:`~radlog.logio.stage.StageProcessor` of ``radlog rad``.

    ``in_memory``: emit each cube as a :class:`CubeInMemory` instead of a serialisable RadCube (for a chain
    whose next stage runs in the same process and that does not write /radar/rad).
    """

    def __init__(self, config: RadStageConfig, source: str, *, in_memory: bool = False) -> None:
        config.validate()
        self.config = config
        self.source = source
        self.in_memory = in_memory
        self.frames_out = 0
        self._proc: RadProcessor | None = None
        self._buf: npt.NDArray[np.int16] | None = None  # [batch, L, C, R, N, 2] raw I/Q
        self._meta: list[tuple[int, int, int]] = []  # (log_time_ns, frame t_ns, frame_index)
        self._axes_msg: Any = None

    # --- StageProcessor
    def on_message(self, message: LogMessage) -> Iterable[OutMessage]:
        """Take a /radar/config (re)configuration or a /radar/adc frame; return finished outputs."""
        if message.topic == Topic.RADAR_CONFIG:
            out = self._flush()
            self._configure(message)
            return out
        return self._add_frame(message)

    def finish(self) -> Iterable[OutMessage]:
        """Process the last, partial batch."""
        return self._flush()

    # --- internals
    def _configure(self, message: LogMessage) -> None:
        from radlog.radar.adc_message import config_from_proto

        try:
            cfg = config_from_proto(message.decode())
        except ConfigError as err:
            raise ConfigError(f"{self.source}: {Topic.RADAR_CONFIG}: {err}") from err
        try:
            self._proc = RadProcessor(cfg, self.config.params)
        except ConfigError as err:
            raise ConfigError(f"{self.source}: {err}") from err
        self._buf = None  # allocated at the first frame that has the configured shape, not from the config alone
        self._axes_msg = None

    def _add_frame(self, message: LogMessage) -> list[OutMessage]:
        from radlog.radar.adc_message import adc_frame_time_ns, decode_adc_frame_int16

        if self._proc is None:
            raise LogFormatError(f"{self.source}: {Topic.RADAR_ADC} message before any {Topic.RADAR_CONFIG}")
        msg = message.decode()
        try:
            raw = decode_adc_frame_int16(msg)
        except LogFormatError as err:
            raise LogFormatError(f"{self.source}: {Topic.RADAR_ADC}: {err}") from err
        expected = self._proc.cfg.adc_frame_shape
        if tuple(raw.shape[:4]) != expected:
            raise LogFormatError(
                f"{self.source}: {Topic.RADAR_ADC} frame {msg.frame_index} has shape {list(raw.shape[:4])}, "
                f"but {Topic.RADAR_CONFIG} says {list(expected)}"
            )
        if self._buf is None:
            self._buf = np.empty((self.config.batch_frames, *expected, 2), dtype=np.int16)
        slot = len(self._meta)
        if raw.ndim == 5:  # complex: int16 (I, Q) pairs as they are
            self._buf[slot] = raw
        else:  # real ADC output: Q = 0
            self._buf[slot, ..., 0] = raw
            self._buf[slot, ..., 1] = 0
        self._meta.append((message.log_time_ns, adc_frame_time_ns(msg), int(msg.frame_index)))
        if len(self._meta) == self.config.batch_frames:
            return self._flush()
        return []

    def _flush(self) -> list[OutMessage]:
        if not self._meta or self._proc is None or self._buf is None:
            return []
        n = len(self._meta)
        result = self._proc.process_iq16(self._buf[:n])
        outs: list[OutMessage] = []
        for i, (log_time_ns, t_ns, frame_index) in enumerate(self._meta):
            elevation = result.elevation_rad[i] if result.elevation_rad is not None else None
            cube = self._cube_message(result.cube[i], elevation, t_ns, frame_index)
            image = self._image_message(result.range_azimuth_db[i], t_ns)
            outs.append(OutMessage(Topic.RADAR_RAD, cube, log_time_ns))
            outs.append(OutMessage(Topic.RADAR_RANGE_AZIMUTH, image, log_time_ns))
        self._meta.clear()
        self.frames_out += n
        return outs

    def _cube_message(
        self,
        cube: npt.NDArray[Any],
        elevation: npt.NDArray[np.float16] | None,
        t_ns: int,
        frame_index: int,
    ) -> Any:
        from radlog._proto import RadCube_pb2
        from radlog.logio.timeconv import ns_to_timestamp

        proc = self._proc
        if proc is None:  # unreachable: _add_frame requires a configured processor
            raise RuntimeError("RadStage: cube requested before configuration")
        if self._axes_msg is None:
            axes = proc.axes
            self._axes_msg = RadCube_pb2.RadCube(
                frame_id=FrameId.RADAR,
                shape=list(proc.cube_shape),
                encoding=_ENCODING_ENUM[proc.params.encoding],  # type: ignore[arg-type]
                range_m=axes.range_m.tolist(),
                azimuth_rad=axes.azimuth_rad.tolist(),
                azimuth_sin=axes.azimuth_sin.tolist(),
                velocity_mps=axes.velocity_mps.tolist(),
                processing=proc.processing_json(),
            )
        msg = RadCube_pb2.RadCube()
        msg.CopyFrom(self._axes_msg)
        msg.timestamp.CopyFrom(ns_to_timestamp(t_ns))
        msg.frame_index = frame_index
        if self.in_memory:
            return CubeInMemory(msg, cube, elevation)
        msg.data = np.ascontiguousarray(cube).astype(cube.dtype.newbyteorder("<"), copy=False).tobytes()
        if elevation is not None:
            msg.elevation_rad = np.ascontiguousarray(elevation, dtype="<f2").tobytes()
            msg.elevation_shape.extend(int(s) for s in elevation.shape)
        return msg

    def _image_message(self, range_azimuth_db: npt.NDArray[np.float32], t_ns: int) -> Any:
        from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

        from radlog.logio.timeconv import ns_to_timestamp

        img = heatmap_mono8(range_azimuth_db, self.config.heatmap_dynamic_range_db)
        return RawImage(
            timestamp=ns_to_timestamp(t_ns),
            frame_id=FrameId.RADAR,
            width=int(img.shape[1]),
            height=int(img.shape[0]),
            encoding="mono8",
            step=int(img.shape[1]),
            data=img.tobytes(),
        )


def run_rad(
    config: RadStageConfig,
    input: str,
    output: str,
    *,
    drop: Iterable[str] = (),
    keep: Iterable[str] = (),
    salvage: bool = False,
    quiet: bool | None = None,
) -> int:
    """Run the stage from ``input`` to ``output`` (paths or ``-``); returns the number of cubes written."""
    from radlog.logio.stage import run_stage

    config.validate()
    stage = RadStage(config, input)
    run_stage(
        SPEC,
        stage,
        input=input,
        output=output,
        config=config,
        drop=drop,
        keep=keep,
        salvage=salvage,
        quiet=quiet,
        compression=config.compression,
    )
    return stage.frames_out


def cube_header(msg: Any) -> Any:
    """The RadCube of a /radar/rad message (its header, for a :class:`CubeInMemory`)."""
    return msg.header if isinstance(msg, CubeInMemory) else msg


def decode_cube(msg: Any) -> tuple[npt.NDArray[Any], npt.NDArray[np.float16] | None]:
    """A RadCube's values ``[range, azimuth, doppler]`` (float16 or complex64) and its elevation (or None).

    ``msg``: a RadCube or a :class:`CubeInMemory` (whose arrays are returned as they are).

    Raises:
        LogFormatError: the byte counts do not match the shapes, or the encoding is unknown.
    """
    if isinstance(msg, CubeInMemory):
        return msg.cube, msg.elevation_rad
    shape = tuple(int(s) for s in msg.shape)
    dtype = {1: "<f2", 2: "<f2", 3: "<c8"}.get(int(msg.encoding))
    if dtype is None or len(shape) != 3:
        raise LogFormatError(f"RadCube {msg.frame_index}: unknown encoding {msg.encoding} or shape {list(shape)}")
    want = int(np.prod(shape)) * np.dtype(dtype).itemsize
    data = msg.data  # each read of a protobuf bytes field is a fresh copy of its megabytes: read it once
    if len(data) != want:
        raise LogFormatError(f"RadCube {msg.frame_index}: {len(data)} data bytes, shape {list(shape)} needs {want}")
    cube = np.frombuffer(data, dtype=dtype).reshape(shape)
    elevation = None
    elevation_bytes = msg.elevation_rad
    if elevation_bytes:
        eshape = tuple(int(s) for s in msg.elevation_shape)
        if int(np.prod(eshape)) * 2 != len(elevation_bytes):
            raise LogFormatError(f"RadCube {msg.frame_index}: elevation bytes do not match shape {list(eshape)}")
        elevation = np.frombuffer(elevation_bytes, dtype="<f2").reshape(eshape)
    return cube, elevation


__all__ = [
    "SPEC",
    "CubeInMemory",
    "RadStage",
    "RadStageConfig",
    "cube_header",
    "decode_cube",
    "heatmap_mono8",
    "run_rad",
]
