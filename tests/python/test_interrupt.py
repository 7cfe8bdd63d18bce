"""Long commands stop on Ctrl-C and SIGTERM, leave no half-written output, show progress.

Each command runs as a real ``trigrasp`` process; the signal goes to it once its work has
started (its progress bar, drawn on a pseudo-terminal, says so, or a fixed delay for the
commands started without one).
"""

import fcntl
import io
import json
import os
import pty
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest

TRIGRASP = str(Path(sys.executable).with_name("trigrasp"))
REPO = Path(__file__).resolve().parents[2]
ACTOR = REPO / "policies" / "td3_grasp" / "actor.npz"

#: Signal -> the exit code the command must end with (128 + the signal number).
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}

#: Longest accepted time from the signal to the end of the process, s (the work stops within
#: a step of each episode in flight; a loaded two-core machine takes a second for that).
STOP_WITHIN_S = 3.0


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "COLUMNS": "100"}


def _interrupt(args: list[str], cwd: Path, sig: int, delay_s: float = 2.0):
    """Runs ``trigrasp ARGS``, sends ``sig`` after ``delay_s``; (exit code, stderr, seconds)."""
    proc = subprocess.Popen(
        [TRIGRASP, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    time.sleep(delay_s)
    assert proc.poll() is None, f"ended before the signal: {proc.communicate()}"
    sent = time.monotonic()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"trigrasp {' '.join(args)} ignored {signal.Signals(sig).name} for 30 s")
    return proc.returncode, err, time.monotonic() - sent


def _open_terminal() -> tuple[int, int]:
    """A pseudo-terminal (master, slave) of 24 rows of 100 columns, as a window reports."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    return master, slave


def _read_terminal(master: int, proc: subprocess.Popen, until: str | None = None) -> str:
    """What the terminal shows until ``until`` appears (None: until the process closes it)."""
    seen = b""
    while until is None or until.encode() not in seen:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            proc.kill()
            pytest.fail(f"waited 60 s for {until!r}; the terminal shows {seen[-500:]!r}")
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the terminal closed with the process
            break
        if not chunk:
            break
        seen += chunk
    return seen.decode(errors="replace")


def _interrupt_on_terminal(args: list[str], cwd: Path, sig: int, after: str):
    """Runs ``trigrasp ARGS`` with stderr on a terminal, sends ``sig`` once ``after`` shows.

    Returns (exit code, what the terminal showed after the signal, seconds).
    """
    master, slave = _open_terminal()
    proc = subprocess.Popen(
        [TRIGRASP, *args], cwd=cwd, stdout=subprocess.DEVNULL, stderr=slave, env=_env()
    )
    os.close(slave)
    _read_terminal(master, proc, until=after)
    sent = time.monotonic()
    proc.send_signal(sig)
    rest = _read_terminal(master, proc)
    os.close(master)
    code = proc.wait(timeout=30)
    return code, rest, time.monotonic() - sent


def _assert_stopped(code: int, err: str, seconds: float, sig: int) -> None:
    name = signal.Signals(sig).name
    print(f"stopped {seconds:.2f} s after {name}")
    assert code == EXIT_CODES[sig], (code, err)
    assert seconds < STOP_WITHIN_S, f"took {seconds:.2f} s after {name}"
    assert "Traceback" not in err, err
    # A progress bar redraws its line with carriage returns: the message is the last line.
    lines = [line for line in re.split(r"[\r\n]+", err) if line.strip()]
    assert lines and name in lines[-1] and "interrupted" in lines[-1], err


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_long_scripted_evaluation_stops_on_the_signal(tmp_path, sig):
    code, err, seconds = _interrupt(
        ["evaluate", "scripted", "--episodes", "100000", "--objects", "mug"], tmp_path, sig
    )
    _assert_stopped(code, err, seconds, sig)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_evaluation_with_out_writes_nothing(tmp_path, sig):
    out = tmp_path / "out"
    out.mkdir()
    previous = {"previous": "a good summary of an earlier run"}
    (out / "summary.json").write_text(json.dumps(previous))
    args = ["evaluate", str(ACTOR), "--episodes", "100000", "--objects", "mug", "--out", "out"]
    code, err, seconds = _interrupt(args, tmp_path, sig)
    _assert_stopped(code, err, seconds, sig)
    assert "nothing written" in err, err
    assert _files(out) == ["summary.json"], _files(out)
    assert json.loads((out / "summary.json").read_text()) == previous


def test_an_evaluation_interrupted_while_its_examples_are_re_run_writes_nothing(tmp_path):
    # A long hold makes the grasp step of each episode last seconds: the signal comes
    # during the re-runs of the examples (a picture and a log each), inside that step.
    out = tmp_path / "out"
    args = ["evaluate", "scripted", "--episodes", "1", "--objects", "mug", "--out", "out"]
    args += ["--config", json.dumps({"grasp": {"hold_time": 5.0}})]
    code, err, seconds = _interrupt_on_terminal(
        args, tmp_path, signal.SIGINT, after="re-running examples"
    )
    _assert_stopped(code, err, seconds, signal.SIGINT)
    assert not out.exists(), _files(out)


@pytest.mark.parametrize(
    "args",
    [
        ["validate", "hold"],
        ["bench", "camera", "--frames", "100000"],
        ["bench", "physics", "--steps", "10000000"],
        ["bench", "ik", "--poses", "20000", "--repeats", "1000"],
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_long_reports_and_benchmarks_stop_on_ctrl_c(tmp_path, args):
    code, err, seconds = _interrupt(args, tmp_path, signal.SIGINT)
    _assert_stopped(code, err, seconds, signal.SIGINT)


def test_an_interrupted_bundle_writes_nothing(tmp_path, training_run):
    run = training_run(tmp_path / "run")
    code, err, seconds = _interrupt(
        ["bundle", str(run), "bundled", "--episodes", "1000"], tmp_path, signal.SIGINT
    )
    _assert_stopped(code, err, seconds, signal.SIGINT)
    bundled = tmp_path / "bundled"
    assert not bundled.exists() or _files(bundled) == [], _files(bundled)


def _run_on_a_terminal(args: list[str], cwd: Path) -> tuple[int, str, str]:
    """Runs ``trigrasp ARGS`` with stderr on a pseudo-terminal; (exit code, stdout, terminal)."""
    master, slave = _open_terminal()
    proc = subprocess.Popen(
        [TRIGRASP, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=slave, env=_env()
    )
    os.close(slave)
    terminal = _read_terminal(master, proc)
    os.close(master)
    out = proc.stdout.read().decode() if proc.stdout else ""
    return proc.wait(timeout=30), out, terminal


def test_progress_shows_on_a_terminal_and_not_with_json(tmp_path):
    args = ["evaluate", "scripted", "--episodes", "3", "--objects", "mug"]
    code, out, terminal = _run_on_a_terminal(args, tmp_path)
    assert code == 0, terminal
    assert "3/3" in terminal and "episode" in terminal, terminal
    assert "episode/s" in terminal or "s/episode" in terminal, terminal
    code, out, terminal = _run_on_a_terminal([*args, "--json"], tmp_path)
    assert code == 0, terminal
    assert json.loads(out)["summary"]["episodes"] == 3
    assert terminal.strip() == "", terminal


def test_no_progress_when_stderr_is_not_a_terminal(tmp_path):
    args = ["evaluate", "scripted", "--episodes", "2", "--objects", "mug"]
    done = subprocess.run([TRIGRASP, *args], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr == "", done.stderr


class _FakeTerminal(io.StringIO):
    """A stream that says it is a terminal, so the bars draw into memory."""

    def isatty(self) -> bool:
        return True


def test_a_finished_stage_draws_its_final_count_however_fast_it_ran():
    from trigrasp._progress import TerminalProgress

    stream = _FakeTerminal()
    with TerminalProgress(stream=stream).stage("evaluating") as update:
        assert update is not None
        for done in range(1, 4):
            update(done, 3)  # within tqdm's redraw interval of each other
    assert "3/3" in stream.getvalue(), stream.getvalue()
