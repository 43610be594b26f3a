"""radlog.interrupts: a Ctrl-C that Python drops (raised inside a callback it runs itself) is not lost."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from typing import Any

import pytest

from radlog import interrupts


class _SignalsInDel:
    """Sends ``signum`` to this process from ``__del__``, where Python drops what the handler raises."""

    def __init__(self, signum: int) -> None:
        self.signum = signum

    def __del__(self) -> None:
        os.kill(os.getpid(), self.signum)
        for _ in range(100_000):  # the handler runs at one of these bytecodes, inside __del__
            pass


@pytest.fixture(autouse=True)
def _default_handlers() -> Any:
    """Each test starts from Python's own SIGINT / SIGTERM handling (a library another test ran may have left its
    handlers: radlog.interrupts leaves those alone by design), and the handlers found are put back after."""
    found = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    yield
    for s, handler in found.items():
        signal.signal(s, handler)


def _drop_a_signal(signum: int, monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    dropped: list[Any] = []
    monkeypatch.setattr(sys, "unraisablehook", dropped.append)
    _SignalsInDel(signum)  # no reference kept: __del__ runs at once
    return dropped


@pytest.mark.parametrize(
    ("signum", "kind"), [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, interrupts.Terminated)]
)
def test_a_signal_python_drops_is_raised_again_by_check(
    monkeypatch: pytest.MonkeyPatch, signum: int, kind: type[BaseException]
) -> None:
    with interrupts.handling():
        dropped = _drop_a_signal(signum, monkeypatch)
        assert [type(d.exc_value) for d in dropped] == [kind]  # Python printed it as "ignored" and went on
        with pytest.raises(kind):
            interrupts.check()
        interrupts.clear()
        interrupts.check()  # handled: nothing pending
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_the_cli_wrapper_ends_a_command_whose_interrupt_was_dropped_as_interrupted(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from radlog.cli import EXIT_INTERRUPTED, _guarded

    @_guarded
    def command() -> str:
        _drop_a_signal(signal.SIGINT, monkeypatch)
        return "finished as if nothing had happened"

    with pytest.raises(SystemExit) as err:
        command()
    assert err.value.code == EXIT_INTERRUPTED
    assert capsys.readouterr().err.strip().splitlines()[-1] == "radlog: interrupted"
    interrupts.check()  # the wrapper handled it


_SIGNALS_WHILE_IMPORTED = """
import os, signal, time
os.kill(os.getpid(), signal.SIGINT)
t0 = time.monotonic()
while time.monotonic() - t0 < 0.3:  # bytecodes: a handler that raises at once raises here, inside the import
    pass
DONE = True
"""


def _module_that_signals(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    name = f"_radlog_signals_while_imported_{os.getpid()}_{tmp_path.name}"
    (tmp_path / f"{name}.py").write_text(_SIGNALS_WHILE_IMPORTED)
    monkeypatch.syspath_prepend(str(tmp_path))
    return name


def test_a_signal_during_an_import_is_raised_once_the_import_is_done(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Raised into an import, the interrupt could unwind through C++ frames (torch's import calls Python from
    pybind11: the process aborts); it comes at the first moment after the import instead, and soon."""
    import importlib
    import time

    name = _module_that_signals(tmp_path, monkeypatch)
    imported: list[float] = []
    with interrupts.handling():
        with pytest.raises(KeyboardInterrupt):
            importlib.import_module(name)
            imported.append(time.monotonic())
            time.sleep(5.0)  # the interrupt ends this: the look-again is sent to this thread, and wakes its sleep
        raised = time.monotonic()
        interrupts.clear()
    assert len(imported) == 1 and sys.modules[name].DONE
    assert raised - imported[0] < 1.0
    assert signal.getsignal(signal.SIGALRM) is signal.SIG_DFL


def test_without_the_timer_a_signal_during_an_import_waits_for_check(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """When another handler owns SIGALRM, radlog leaves it alone: the interrupt is recorded for :func:`check`."""
    import importlib

    alarms: list[int] = []
    signal.signal(signal.SIGALRM, lambda signum, frame: alarms.append(signum))
    name = _module_that_signals(tmp_path, monkeypatch)
    with interrupts.handling():
        importlib.import_module(name)  # not interrupted
        assert sys.modules[name].DONE
        with pytest.raises(KeyboardInterrupt):
            interrupts.check()
        interrupts.clear()
    assert alarms == []
