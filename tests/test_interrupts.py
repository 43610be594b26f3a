"""radlog.interrupts: a Ctrl-C that Python drops (raised inside a callback it runs itself) is not lost."""

from __future__ import annotations

import os
import signal
import sys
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
    found = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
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
