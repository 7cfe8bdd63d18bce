"""Progress of long commands on a terminal, fed by the native work's counters.

The native long calls take ``progress``, a callable that they call with ``(done, total)``
about every 100 ms while they run (episodes, objects, benchmark passes). A command made of
several such calls (an evaluation, its scripted baseline, the re-runs of its examples) shows
one bar per stage: :class:`TerminalProgress` draws them with tqdm on stderr (units done and
announced, rate, time left) and draws nothing when stderr is not a terminal or when the
command prints JSON. Functions of the Python API take any :class:`StageProgress`, or
``None`` for no progress at all.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterator
from typing import Protocol, TextIO

from tqdm import tqdm

#: What the native long calls report to: ``progress(done, total)``.
ProgressCallback = Callable[[int, int], None]


class StageProgress(Protocol):
    """Where the stages of a long computation report their progress."""

    def stage(
        self, label: str, unit: str = "episode"
    ) -> contextlib.AbstractContextManager[ProgressCallback | None]:
        """The callback of one stage (``None``: not shown), valid inside the ``with`` block."""
        ...


class TerminalProgress:
    """A progress bar per stage on ``stream`` (stderr), only where that is a terminal.

    ``enabled=None`` shows the bars when ``stream`` is a terminal; ``False`` never does
    (``--json``). A finished bar is cleared, so the command's own output follows alone.
    """

    def __init__(self, enabled: bool | None = None, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        terminal = bool(isatty()) if callable(isatty) else False
        self.enabled = terminal if enabled is None else enabled and terminal

    @contextlib.contextmanager
    def stage(self, label: str, unit: str = "episode") -> Iterator[ProgressCallback | None]:
        """A tqdm bar ``label`` counting ``unit``s, fed by the callback it yields."""
        if not self.enabled:
            yield None
            return
        # A terminal that reports no size (a serial line, some pseudo-terminals) gets 80
        # columns and 24 rows: tqdm draws nothing in 0.
        sized = _columns(self.stream) > 0
        bar = tqdm(
            desc=label,
            unit=unit,
            total=None,
            file=self.stream,
            leave=False,
            dynamic_ncols=sized,
            ncols=None if sized else 80,
            nrows=None if sized else 24,
        )

        def update(done: int, total: int) -> None:
            if total and bar.total != total:
                bar.total = total
                bar.refresh()
            if done > bar.n:
                bar.update(done - bar.n)
                # tqdm skips a redraw within `mininterval` of the last; the finished
                # count is always drawn, so a short stage never ends on a stale figure.
                if bar.total and bar.n >= bar.total:
                    bar.refresh()

        try:
            yield update
        finally:
            bar.close()


def _columns(stream: TextIO) -> int:
    """The width of the terminal ``stream`` writes to (0: unknown)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


class NoProgress:
    """Shows nothing: the :class:`StageProgress` of callers that gave none."""

    @contextlib.contextmanager
    def stage(self, label: str, unit: str = "episode") -> Iterator[ProgressCallback | None]:
        """No callback."""
        yield None


def stages(progress: StageProgress | None) -> StageProgress:
    """``progress``, or :class:`NoProgress` for ``None``."""
    return NoProgress() if progress is None else progress
