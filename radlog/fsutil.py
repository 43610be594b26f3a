"""Atomic file output for the small side files every stage writes (JSON, YAML, parquet), and temp names.

MCAP logs have their own atomic writer (:mod:`radlog.logio.writer`); this module covers the rest with the
same contract: the data goes to a hidden temporary file beside the target, which is renamed over the
target only once it is complete.  On any error, Ctrl-C or SIGTERM the temporary file is removed and an
existing target is left as it was.  OS errors become :class:`~radlog.errors.OutputError` naming the target.

Temporary names (every radlog writer uses :func:`temp_path_for`): ``.NAME.HOST-PID.TOKEN.tmp`` beside the
target ``NAME``.  A process killed with SIGKILL (or by a power cut) cannot remove its temporary file; the
next radlog run that writes the same target removes the temporaries of ``NAME`` whose process, on this host,
is gone (:func:`remove_stale_temps`).  Temporaries of live processes and of other hosts are left alone.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from radlog.errors import OutputError


def _host_tag() -> str:
    """This host's name, reduced to ``[A-Za-z0-9-]`` (at most 32 characters)."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:32] or "host"


def temp_path_for(target: str | os.PathLike[str], *, suffix: str = ".tmp") -> Path:
    """A fresh hidden temporary path beside ``target``: ``.NAME.HOST-PID.TOKEN`` + ``suffix``.

    The name carries this host and process id so that :func:`remove_stale_temps` can tell a leftover
    of a killed process from the file of a process still writing.
    """
    t = Path(target)
    folder = t.parent if str(t.parent) else Path(".")
    return folder / f".{t.name}.{_host_tag()}-{os.getpid()}.{secrets.token_hex(4)}{suffix}"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # someone else's process (or an impossible pid: keep the file, be safe)
    return True


def remove_stale_temps(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporaries of ``target`` left by dead radlog processes of this host; the paths removed.

    Only names made by :func:`temp_path_for` for this target are considered.  Errors are ignored (a
    leftover that cannot be removed is harmless: it is hidden and never read).
    """
    t = Path(target)
    folder = t.parent if str(t.parent) else Path(".")
    pattern = re.compile(re.escape(f".{t.name}.") + r"([A-Za-z0-9-]+)-(\d+)\.[0-9a-f]{8}(\.[A-Za-z0-9_.-]+)?$")
    host = _host_tag()
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match is None or match.group(1) != host or _pid_alive(int(match.group(2))):
            continue
        path = Path(entry.path)
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(path)
            else:
                path.unlink()
        except OSError:
            continue
        removed.append(path)
    return removed


def create_temp_file(target: str | os.PathLike[str], *, suffix: str = ".tmp") -> tuple[int, Path]:
    """Create (exclusively) a temporary file for ``target``; (open write-only fd, path).

    Stale temporaries of ``target`` are removed first.  The file gets the mode a normal ``open`` would
    give (0o666 less the umask), so the renamed output is not left private.
    """
    remove_stale_temps(target)
    tmp = temp_path_for(target, suffix=suffix)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    return fd, tmp


@contextmanager
def atomic_output_path(path: str | os.PathLike[str], *, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block ends without error.

    The caller writes the complete file to the yielded path (with any library: polars, cv2.FileStorage, ...).
    ``suffix`` is the temporary file's suffix, for writers that choose their format from it.
    """
    target = Path(path)
    if target.is_dir():
        raise OutputError(f"{target}: is a directory (give a file name for the output)")
    try:
        fd, tmp = create_temp_file(target, suffix=suffix)
    except OSError as err:
        raise OutputError(f"{target}: cannot write: {err.strerror or err}") from err
    os.close(fd)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException as err:
        tmp.unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise OutputError(f"{target}: cannot write: {err.strerror or err}") from err
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_output_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def exchange_paths(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Swap two existing paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported.

    Used to replace a directory (``radlog simulate --force``) with no moment at which neither exists.
    """
    import ctypes
    import ctypes.util
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    renameat2.restype = ctypes.c_int
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: the file system or kernel cannot exchange
        return False
    raise OSError(err, os.strerror(err), os.fspath(b))


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (OS errors, e.g. a full disk, become :class:`OutputError`)."""
    with atomic_output_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def atomic_write_parquet(path: str | os.PathLike[str], df: Any) -> None:
    """Write the polars DataFrame ``df`` as parquet to ``path`` atomically.

    The table is serialised in memory first and written by Python, so that a full disk or an unwritable
    folder is reported as the OS error it is (polars turns it into an unrelated "invalid thrift" message).
    """
    import io

    buf = io.BytesIO()
    df.write_parquet(buf)
    atomic_write_bytes(path, buf.getvalue())


def check_writable(path: str | os.PathLike[str], what: str = "output") -> None:
    """Fail early (before a long run) when ``path`` cannot be written: its folder is missing or unwritable.

    The check creates and removes a temporary file beside ``path`` (permission bits do not tell for root, or on
    read-only and special file systems).
    """
    target = Path(path)
    parent = target.resolve().parent
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot write the {what}: directory {parent} does not exist")
    try:
        fd, tmp = create_temp_file(target)
    except OSError as err:
        raise OutputError(f"{path}: cannot write the {what} in {parent}: {err.strerror or err}") from err
    os.close(fd)
    tmp.unlink(missing_ok=True)
