"""Output files written whole or not at all, and output folders checked before the work.

A summary, a report, a plot or a bundled policy that a full disk, a write error or an
interrupted run cut short must not be left under its final name, nor replace the previous
good file there. :func:`atomic_path` hands out a temporary file beside the final one (same
folder, so the same file system); once it is complete it is flushed to the disk and renamed
over the final name in one step. On an error the temporary file is removed and the final
name keeps what it held. :func:`atomic_write_bytes`, :func:`atomic_write_text` and
:func:`atomic_copy` write through it; a writer that only takes a path (matplotlib's
``savefig``, ``np.savez``) writes to the path :func:`atomic_path` yields.

:func:`prepare_output_dir` checks, before any long work starts, that a folder can be created
and written, so that the results of an hour's evaluation are not lost to a read-only folder
at the end.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from trigrasp._native import TriGraspError

_NEXT = itertools.count()


class OutputError(TriGraspError):
    """An output folder or file cannot be created or written (the command line's one-line error)."""


def _temporary_beside(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{next(_NEXT)}")


def fsync_path(path: Path) -> None:
    """Flushes the file or folder ``path`` to disk (``OSError`` where it cannot be synced)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_folder(folder: Path) -> None:
    """Makes the renames in ``folder`` durable, where the file system can sync a folder."""
    with contextlib.suppress(OSError):
        fsync_path(folder)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path to write the file ``path`` to; renamed over ``path`` at the end.

    The file written there is synced to the disk and renamed to ``path`` when the block ends
    without an exception; on an exception (or when nothing was written) it is removed and
    ``path`` is left as it was. A symbolic link at ``path`` is replaced, not followed.
    """
    final = Path(path)
    temporary = _temporary_beside(final)
    try:
        yield temporary
        fsync_path(temporary)
        os.replace(temporary, final)
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise
    fsync_folder(final.parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Writes ``data`` to ``path`` atomically (module docs)."""
    with atomic_path(path) as temporary, open(temporary, "xb") as f:
        f.write(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Writes ``text`` (UTF-8) to ``path`` atomically (module docs)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_copy(source: str | os.PathLike[str], path: str | os.PathLike[str]) -> None:
    """Copies the file ``source`` to ``path`` atomically (module docs)."""
    with atomic_path(path) as temporary:
        shutil.copyfile(source, temporary)


def prepare_output_dir(folder: str | os.PathLike[str]) -> bool:
    """Creates ``folder`` (and its parents) and checks that a file can be written in it.

    A probe file is written, synced and removed. Raises :class:`OutputError` naming the
    folder and the reason; returns whether the folder was created here (so that a command
    stopped before writing anything can remove it again, see :func:`remove_if_empty`).
    """
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise OutputError(f"output folder {path}: is a file, not a folder")
    created = not path.exists()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"output folder {path}: cannot be created: {e.strerror or e}") from e
    probe = _temporary_beside(path / "write-check")
    try:
        with open(probe, "xb") as f:
            f.write(b"trigrasp")
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        if created:
            remove_if_empty(path)
        raise OutputError(f"output folder {path}: cannot be written: {e.strerror or e}") from e
    finally:
        with contextlib.suppress(OSError):
            probe.unlink()
    return created


def remove_if_empty(folder: str | os.PathLike[str]) -> None:
    """Removes ``folder`` if it holds nothing (an output folder a stopped command created)."""
    with contextlib.suppress(OSError):
        Path(folder).rmdir()
