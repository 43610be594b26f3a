"""Ctrl-C and SIGTERM in radlog commands, so that no signal is lost.

Python raises ``KeyboardInterrupt`` at the next bytecode of the main thread.  When that bytecode is inside a
callback Python runs for itself — a weakref callback of the import system while a module loads (torch's
import takes a second), a ``__del__`` — the exception is printed as "Exception ignored in …" and dropped, and
the command runs on as if nothing had happened.  :func:`handling` installs handlers that also *record* the
signal; :func:`check` raises a recorded signal again, in the main thread, at a point where it cannot be dropped
(the CLI wrapper after the command, and the calibrate chain's per-message loop).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that outputs are cleaned up as for Ctrl-C."""


_pending: type[KeyboardInterrupt] | None = None
"""The interrupt a signal asked for and that has not been handled yet (None: none)."""


def _on_signal(signum: int, frame: FrameType | None) -> None:
    global _pending
    exc = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
    _pending = exc
    raise exc()


def check() -> None:
    """Raise the interrupt a signal asked for, if one is pending (in the main thread; elsewhere nothing)."""
    exc = _pending
    if exc is not None and threading.current_thread() is threading.main_thread():
        raise exc()


def clear() -> None:
    """Forget a pending interrupt (the command has handled it)."""
    global _pending
    _pending = None


@contextmanager
def handling() -> Iterator[None]:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` / :class:`Terminated` and are recorded for :func:`check`
    while the block runs (main thread only; handlers someone else installed are left alone)."""
    old: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        defaults: tuple[tuple[signal.Signals, Any], ...] = (
            (signal.SIGINT, signal.default_int_handler),
            (signal.SIGTERM, signal.SIG_DFL),
        )
        for signum, default in defaults:
            try:
                if signal.getsignal(signum) is default:
                    old[signum] = signal.signal(signum, _on_signal)
            except ValueError:  # not the main interpreter
                pass
    try:
        yield
    finally:
        for signum, handler in old.items():
            try:
                signal.signal(signum, handler)
            except ValueError:
                pass


__all__ = ["Terminated", "check", "clear", "handling"]
