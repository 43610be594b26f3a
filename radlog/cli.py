"""The ``radlog`` command line: a typer app whose commands live in :mod:`radlog.commands`.

Each command module defines one typer command function that parses its options, builds the
stage's config dataclass and calls the stage.  This module only assembles the app and maps
radlog's errors to exit codes (DESIGN.md "Stage I/O rules"):

* 0 success;
* 2 bad usage or bad input: one line ``radlog: error: ...`` on stderr, no traceback unless ``--debug``;
* 1 a run that could not reach a result, with the reason;
* 130 interrupted (Ctrl-C), 143 terminated (SIGTERM): one line, no traceback; the stage's atomic output
  leaves no file behind;
* 141 the reader of our stdout went away (``radlog rad x.mcap -o - | head``): no message, no traceback.

Command modules import their heavy dependencies (numpy, torch, cv2, ...) inside the command body,
so that ``radlog --help`` stays fast.
"""

from __future__ import annotations

import atexit
import functools
import gc
import importlib
import os
import sys
import traceback
from collections.abc import Callable
from typing import Annotated, Any, NoReturn

import typer

from radlog import __version__
from radlog.errors import RadlogError
from radlog.interrupts import Terminated

COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("ingest", "ingest", "ingest"),
    ("rad", "rad", "rad"),
    ("detect", "detect", "detect"),
    ("match", "match", "match"),
    ("solve", "solve", "solve"),
    ("calibrate", "calibrate", "calibrate"),
    ("train", "train", "train"),
    ("export", "export", "export"),
    ("audit", "audit", "audit"),
    ("info", "info", "info"),
    ("simulate", "simulate", "simulate"),
    ("capture", "capture", "capture"),
    ("demo", "demo", "demo"),
)
"""(command name, module under radlog.commands, attribute).  The attribute is a command function, or a
``typer.Typer`` for a command group (``radlog export rerun``, ``radlog train radar-detector``)."""

EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143
EXIT_BROKEN_PIPE = 141


def _forget_unhandled_interrupt() -> None:
    """Let the exit code stand after a KeyboardInterrupt that radlog has handled.

    CPython (seen on 3.11) marks the interpreter when a KeyboardInterrupt leaves code run by ``exec`` of a
    string — which dataclass and namedtuple creation do, so a Ctrl-C during an import (torch's takes a second)
    is such a case — even when the exception is caught further up; a program run with ``python -m`` then
    kills itself with SIGINT at exit instead of returning radlog's 130.  The mark is cleared here where the
    interpreter exposes it.
    """
    import ctypes

    try:
        flag = ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt")
    except (ValueError, AttributeError):  # another interpreter or version: nothing to clear
        return
    flag.value = 0


def _silence_stdout() -> None:
    """Flush stdout; if its reader is gone, point it at /dev/null so the interpreter's exit flush is quiet."""
    try:
        sys.stdout.flush()
    except (OSError, ValueError):
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass


class _State:
    debug: bool = False


app = typer.Typer(
    name="radlog",
    help="Targetless, online radar-camera extrinsic calibration from MCAP logs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"radlog {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version_callback, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """radlog: raw TI mmWave ADC + camera logs -> radar-to-camera extrinsic."""
    _State.debug = debug


def _guarded(func: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a command so radlog errors and Ctrl-C become one line and an exit code."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from radlog import interrupts

        try:
            with interrupts.handling():
                result = func(*args, **kwargs)
                interrupts.check()  # a signal whose KeyboardInterrupt Python dropped: the run still ends as asked
            return result
        except RadlogError as err:
            if _State.debug:
                traceback.print_exc()
            _silence_stdout()
            fail(str(err), err.exit_code)
        except KeyboardInterrupt as err:
            interrupts.clear()
            if _State.debug:
                traceback.print_exc()
            _silence_stdout()
            terminated = isinstance(err, Terminated)
            print(f"radlog: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
            _forget_unhandled_interrupt()
            raise SystemExit(EXIT_TERMINATED if terminated else EXIT_INTERRUPTED) from None
        except BrokenPipeError:
            # The reader of our stdout went away (e.g. `| head`): stop quietly.
            _silence_stdout()
            raise SystemExit(EXIT_BROKEN_PIPE) from None
        return None

    return wrapper


def _register() -> None:
    for name, module_name, attr in COMMANDS:
        try:
            module = importlib.import_module(f"radlog.commands.{module_name}")
        except ModuleNotFoundError as err:
            if err.name == f"radlog.commands.{module_name}":
                continue  # command not built yet
            raise
        target = getattr(module, attr)
        if isinstance(target, typer.Typer):
            for info in target.registered_commands:
                if info.callback is not None:
                    info.callback = _guarded(info.callback)
            app.add_typer(target, name=name)
        else:
            app.command(name)(_guarded(target))


_register()


def fail(message: str, exit_code: int) -> NoReturn:
    """Print ``radlog: error: MESSAGE`` as one line on stderr and exit."""
    one_line = " ".join(str(message).split())
    print(f"radlog: error: {one_line}", file=sys.stderr)
    raise SystemExit(exit_code)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``radlog`` console script.

    At interpreter exit the heap is frozen (``gc.freeze``) before Python tears it down, so that its final garbage
    collections skip the objects torch and the models left (0.4 -> 0.1 s of exit).  Every command has closed its
    outputs by then, and Python promises no finalizer of cyclic garbage at exit anyway.
    """
    atexit.register(gc.freeze)
    app(args=argv, prog_name="radlog")


if __name__ == "__main__":
    main()
