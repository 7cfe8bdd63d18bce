"""Ctrl-C and SIGTERM in long commands.

The native long calls (evaluations, re-runs, validation reports, benchmarks) run on a worker
thread and look at Python's signal handlers every 100 ms, so Ctrl-C's ``KeyboardInterrupt``
stops them within a step. The command line makes SIGTERM do the same (:func:`handle_sigterm`
raises :class:`Terminated`, a ``KeyboardInterrupt``), turns either into a one-line message
and the exit code 128 + the signal's number (:class:`Stopped`), and holds both back while a
group of output files is put in place (:func:`signals_deferred`), so that a command stopped
by a signal has written all of its files or none.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Any

#: The signals a long command stops on.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_DESCRIPTIONS = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by the handler of :func:`handle_sigterm`."""


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated("terminated by SIGTERM")


def handle_sigterm() -> None:
    """Makes SIGTERM raise :class:`Terminated` in the main thread.

    As Ctrl-C raises ``KeyboardInterrupt``: the command stops cleanly instead of ending at
    once with its temporary files left behind.
    """
    signal.signal(signal.SIGTERM, _raise_terminated)


def signal_of(interrupt: KeyboardInterrupt) -> signal.Signals:
    """The signal behind ``interrupt``: SIGTERM for :class:`Terminated`, else SIGINT."""
    return signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT


class Stopped(BaseException):
    """A command stopped by a signal: its one-line message and exit code (128 + signal).

    A ``BaseException`` that is not a ``KeyboardInterrupt``, so that neither ``except
    Exception`` nor click's own Ctrl-C handling (which prints "Aborted!" and exits with 1)
    takes it. The notes added to the interrupt (``add_note``, see :func:`noting`) say what
    the command left behind.
    """

    def __init__(self, interrupt: KeyboardInterrupt) -> None:
        self.signal = signal_of(interrupt)
        self.exit_code = 128 + int(self.signal)
        notes = "; ".join(getattr(interrupt, "__notes__", []))
        message = f"interrupted by {_DESCRIPTIONS[self.signal]}"
        super().__init__(f"{message}: {notes}" if notes else message)


@contextlib.contextmanager
def noting(note: str) -> Iterator[None]:
    """Adds ``note`` (what a stopped command leaves behind) to an interrupt passing through."""
    try:
        yield
    except KeyboardInterrupt as interrupt:
        interrupt.add_note(note)
        raise


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Holds SIGINT and SIGTERM back while the block runs, then delivers them.

    For the moves and writes that put a command's output files in place: a signal during
    them takes effect once all of them are done. Outside the main thread (where Python
    delivers no signals) the block simply runs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)

    previous: dict[signal.Signals, Callable[[int, FrameType | None], Any] | int | None] = {
        s: signal.signal(s, hold) for s in STOP_SIGNALS
    }
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if pending:
            signal.raise_signal(pending[0])
