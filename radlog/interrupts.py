"""Ctrl-C and SIGTERM in radlog commands, so that no signal is lost.

Python raises ``KeyboardInterrupt`` at the next bytecode of the main thread.  When that bytecode is inside a
callback Python runs for itself — a weakref callback of the import system while a module loads (torch's
import takes a second), a ``__del__`` — the exception is printed as "Exception ignored in …" and dropped, and
the command runs on as if nothing had happened.  :func:`handling` installs handlers that also *record* the
signal; :func:`check` raises a recorded signal again, in the main thread, at a point where it cannot be dropped
(the CLI wrapper after the command, and the calibrate chain's per-message loop).

A signal that lands while a module is being imported is not raised there at all: torch's import runs Python code
from C++ (pybind11), and an exception raised into it cannot unwind through the C++ frames — the process aborts
("terminate called after throwing an instance of 'pybind11::error_already_set'", exit -6) with its temporary
outputs left behind.  The handler then only records the signal and looks again every :data:`REDELIVER_S` (a
timer thread sends the main thread a ``SIGALRM`` of its own, which also wakes a blocking call there), raising it at
the first moment no import is running.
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

#: How often (s) a signal that landed inside an import looks again whether the import has finished.
REDELIVER_S = 0.05

_redelivering = False
"""Whether :func:`handling` installed the ``SIGALRM`` handler that looks again (else a signal inside an import is
only recorded, for :func:`check`)."""

_timers: list[threading.Timer] = []
"""The look-agains started (a second signal inside an import starts another)."""


def _look_again_later() -> None:
    """In :data:`REDELIVER_S`, send the main thread a ``SIGALRM`` (thread-directed: a process-wide timer's signal
    may go to another thread, and then a sleep or a lock wait in the main thread would not wake)."""
    main = threading.main_thread().ident
    if main is None:
        return
    timer = threading.Timer(REDELIVER_S, signal.pthread_kill, (main, signal.SIGALRM))
    timer.daemon = True
    _timers[:] = [t for t in _timers if t.is_alive()]
    _timers.append(timer)
    timer.start()


def _importing(frame: FrameType | None) -> bool:
    """Whether ``frame`` runs inside an import (a frame of the import system is on its stack)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _raise_unless_importing(frame: FrameType | None) -> None:
    """Raise the pending interrupt, or, inside an import, look again in :data:`REDELIVER_S`."""
    exc = _pending
    if exc is None:
        return
    if _importing(frame):
        if _redelivering:
            _look_again_later()
        return
    raise exc()


def _on_signal(signum: int, frame: FrameType | None) -> None:
    global _pending
    _pending = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
    _raise_unless_importing(frame)


def _on_redeliver(signum: int, frame: FrameType | None) -> None:
    if _redelivering:  # not once handling() is leaving (a look-again that was already on its way)
        _raise_unless_importing(frame)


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
    while the block runs, outside imports (module docstring; main thread only; handlers someone else installed
    are left alone)."""
    global _redelivering
    old: dict[signal.Signals, Any] = {}
    if threading.current_thread() is threading.main_thread():
        defaults: list[tuple[signal.Signals, Any, Any]] = [
            (signal.SIGINT, signal.default_int_handler, _on_signal),
            (signal.SIGTERM, signal.SIG_DFL, _on_signal),
        ]
        if hasattr(signal, "SIGALRM") and hasattr(signal, "pthread_kill"):
            defaults.append((signal.SIGALRM, signal.SIG_DFL, _on_redeliver))
        for signum, default, handler in defaults:
            try:
                if signal.getsignal(signum) is default:
                    old[signum] = signal.signal(signum, handler)
            except ValueError:  # not the main interpreter
                pass
    alarm = getattr(signal, "SIGALRM", None)
    mine = alarm is not None and alarm in old
    if mine:
        _redelivering = True
    try:
        yield
    finally:
        if mine:
            _redelivering = False
            for timer in _timers:
                timer.cancel()
                timer.join()
            _timers.clear()
            signal.signal(signal.SIGALRM, signal.SIG_IGN)  # discards a look-again still on its way
        for signum, handler in old.items():
            try:
                signal.signal(signum, handler)
            except ValueError:
                pass


__all__ = ["Terminated", "check", "clear", "handling"]
