"""Output folders are checked before the work starts; output files are written atomically.

A file that refuses writes stands in for a full disk: ``/dev/full`` linked as the output
file, as the issue reproduces it, and a file size limit (``RLIMIT_FSIZE``, with SIGXFSZ
ignored so that the write fails instead of killing the process), under which a previous
good file must survive.
"""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from trigrasp._io import (
    OutputError,
    atomic_copy,
    atomic_path,
    atomic_write_text,
    prepare_output_dir,
)

TRIGRASP = str(Path(sys.executable).with_name("trigrasp"))
SHORT = ["evaluate", "scripted", "--episodes", "1", "--objects", "mug", "--examples", "0"]


def _run(args: list[str], cwd: Path, limit_bytes: int | None = None, timeout: float = 60):
    def limit_file_size() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return subprocess.run(
        [TRIGRASP, *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
        preexec_fn=None if limit_bytes is None else limit_file_size,
    )


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _assert_one_line_error(done: subprocess.CompletedProcess, *words: str) -> None:
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    for word in words:
        assert word in lines[0], done.stderr


def test_a_summary_linked_to_dev_full_is_replaced_by_a_whole_file(tmp_path):
    out = tmp_path / "full"
    out.mkdir()
    (out / "summary.json").symlink_to("/dev/full")
    done = _run([*SHORT, "--out", "full"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert not (out / "summary.json").is_symlink()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["episodes"] == 1
    assert _files(out) == ["report.html", "summary.json"]


def test_a_full_disk_keeps_the_previous_summary_and_says_so(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    previous = json.dumps({"previous": "a good summary of an earlier run"})
    (out / "summary.json").write_text(previous)
    # No file may grow past 1000 bytes: the new summary (about 1.4 kB) cannot be written.
    done = _run([*SHORT, "--out", "out"], tmp_path, limit_bytes=1000)
    _assert_one_line_error(done, "could not write the report into out", "File too large")
    assert (out / "summary.json").read_text() == previous
    assert _files(out) == ["summary.json"]


def test_episode_files_of_a_full_disk_are_never_left_half_written(tmp_path):
    # The pictures and MCAP logs of the examples exceed the limit too.
    done = _run(
        ["evaluate", "scripted", "--episodes", "1", "--objects", "mug", "--out", "out"],
        tmp_path,
        limit_bytes=20_000,
    )
    _assert_one_line_error(done, "out")
    out = tmp_path / "out"
    assert not out.exists() or _files(out) == [], _files(out)


@pytest.mark.parametrize(
    "command",
    [
        ["evaluate", "scripted", "--episodes", "100000", "--objects", "mug", "--out"],
        ["bundle", "{run}"],
    ],
    ids=["evaluate", "bundle"],
)
def test_an_output_folder_that_cannot_be_created_is_refused_before_the_work(
    tmp_path, command, training_run
):
    # Root ignores permission bits; a folder under a regular file cannot be created by anyone.
    (tmp_path / "a_file").write_text("not a folder")
    run = training_run(tmp_path / "run")
    args = [a.format(run=run) for a in command] + ["a_file/sub"]
    started = time.monotonic()
    done = _run(args, tmp_path, timeout=30)
    seconds = time.monotonic() - started
    _assert_one_line_error(done, "output folder a_file/sub", "cannot be created")
    assert seconds < 10, f"refused only after {seconds:.1f} s"


def test_the_output_folder_check_names_a_file_given_as_the_folder(tmp_path):
    (tmp_path / "taken").write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        prepare_output_dir(tmp_path / "taken")
    assert prepare_output_dir(tmp_path / "new" / "deep") is True
    assert prepare_output_dir(tmp_path / "new" / "deep") is False
    assert _files(tmp_path / "new") == ["deep"]


def test_an_atomic_write_that_fails_keeps_the_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"
    path.write_text("previous")

    def no_space(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(OSError, match="No space left"):
        atomic_write_text(path, "new and longer")
    assert path.read_text() == "previous"
    assert _files(tmp_path) == ["summary.json"]
    monkeypatch.undo()
    atomic_write_text(path, "new and longer")
    assert path.read_text() == "new and longer"
    atomic_copy(path, tmp_path / "copy.json")
    assert (tmp_path / "copy.json").read_text() == "new and longer"
    assert _files(tmp_path) == ["copy.json", "summary.json"]


def test_an_atomic_path_leaves_nothing_when_its_block_raises(tmp_path):
    path = tmp_path / "curve.png"
    with pytest.raises(RuntimeError), atomic_path(path) as temporary:
        temporary.write_bytes(b"half a picture")
        raise RuntimeError("the plot failed")
    assert _files(tmp_path) == []
