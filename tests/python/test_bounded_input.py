"""Readers that cannot hang and inputs that are refused by name.

Special files (a FIFO, a link to /dev/zero) given to the readers end at once with an error
naming the kind of file; configuration sets, seeds and reset options out of range are refused
naming the value and what is allowed; an open mesh is imported with a warning; a closed
environment releases its native environments and threads. The commands run in a subprocess
with a timeout, so a reader that blocks again fails the test instead of hanging the suite.
"""

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import trigrasp
from trigrasp import kinematics
from trigrasp.env import GraspEnv, GraspVectorEnv
from trigrasp.objects import import_mesh
from trigrasp.pool import GraspEnvPool

CLI = [sys.executable, "-c", "from trigrasp.cli import run; run()"]
TIMEOUT_S = 60
MEMORY_CAP = 8 << 30
SEED_MAX = 2**64 - 1


def _cap_memory() -> None:
    """Caps the child's address space: a reader that regressed to reading /dev/zero whole then
    fails instead of filling the machine's memory."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def run_cli(*args: str, cap_memory: bool = False) -> subprocess.CompletedProcess:
    """Runs ``trigrasp ARGS`` to completion; a run past the timeout fails the test."""
    try:
        return subprocess.run(
            [*CLI, *args],
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            check=False,
            preexec_fn=_cap_memory if cap_memory else None,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"trigrasp {' '.join(args)} did not end within {TIMEOUT_S} s")


@pytest.mark.parametrize(
    ("command", "name"),
    [(["objects", "import"], "p.obj"), (["objects", "import"], "p.stl"), (["replay"], "p.mcap")],
)
def test_a_fifo_given_to_a_reader_is_refused_at_once(tmp_path, command, name):
    fifo = tmp_path / name
    os.mkfifo(fifo)
    extra = ["--cache-dir", str(tmp_path / "cache")] if command[0] == "objects" else []
    result = run_cli(*command, str(fifo), *extra)
    assert result.returncode != 0
    assert f"{fifo}: not a regular file (a FIFO)" in result.stderr + result.stdout
    assert "Traceback" not in result.stderr


def test_replay_of_a_link_to_dev_zero_ends_at_once(tmp_path):
    zero = tmp_path / "z.mcap"
    zero.symlink_to("/dev/zero")
    started = time.monotonic()
    result = run_cli("replay", str(zero), cap_memory=True)
    assert result.returncode != 0
    assert f"{zero}: not a regular file (a character device)" in result.stderr + result.stdout
    assert "Traceback" not in result.stderr
    assert time.monotonic() - started < 30


def test_a_fifo_in_the_decomposition_cache_does_not_hang_an_import(tmp_path):
    mesh = tmp_path / "box.obj"
    mesh.write_text(_box_obj())
    cache = tmp_path / "cache"
    first = run_cli("objects", "import", str(mesh), "--json", "--cache-dir", str(cache))
    assert first.returncode == 0, first.stderr
    entries = list(cache.glob("*.json"))
    assert len(entries) == 1
    entries[0].unlink()
    os.mkfifo(entries[0])
    again = run_cli("objects", "import", str(mesh), "--json", "--cache-dir", str(cache))
    assert again.returncode == 0, again.stderr
    assert "not a regular file (a FIFO)" in again.stdout
    assert entries[0].is_file()


def _box_obj(open_top: bool = False) -> str:
    """A 40 mm cube as OBJ text; ``open_top`` leaves out the two triangles of its top."""
    s = 0.04
    corners = [(x, y, z) for z in (0, s) for y in (0, s) for x in (0, s)]
    faces = [
        (1, 3, 4), (1, 4, 2),  # bottom
        (5, 6, 8), (5, 8, 7),  # top
        (1, 2, 6), (1, 6, 5),
        (2, 4, 8), (2, 8, 6),
        (4, 3, 7), (4, 7, 8),
        (3, 1, 5), (3, 5, 7),
    ]  # fmt: skip
    if open_top:
        faces = faces[:2] + faces[4:]
    lines = [f"v {x} {y} {z}" for x, y, z in corners]
    lines += [f"f {a} {b} {c}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def test_an_open_mesh_is_imported_with_a_warning(tmp_path):
    closed = tmp_path / "closed.obj"
    closed.write_text(_box_obj())
    report = import_mesh(str(closed), cache_dir=str(tmp_path / "cache"))
    assert report["watertight"] and report["warnings"] == []

    opened = tmp_path / "open.obj"
    opened.write_text(_box_obj(open_top=True))
    report = import_mesh(str(opened), cache_dir=str(tmp_path / "cache"))
    assert not report["watertight"]
    (warning,) = report["warnings"]
    assert warning.startswith("the mesh is not watertight (4 boundary edges)"), warning
    assert "mass" in warning and "volume" in warning
    result = run_cli("objects", "import", str(opened), "--cache-dir", str(tmp_path / "cache"))
    assert result.returncode == 0, result.stderr
    assert f"  warning: {warning}" in result.stdout


def test_feasible_psi_names_the_configuration_set_value():
    pose = kinematics.tool_down_pose(0.6, 0.0, 0.3)
    with pytest.raises(trigrasp.InvalidInputError) as error:
        kinematics.feasible_psi(pose, cs=(5, 5, 5))
    assert str(error.value) == "item 0: invalid input: cs.shoulder = 5; expected +1 or -1"
    with pytest.raises(trigrasp.InvalidInputError, match=r"cs\.wrist = 1e300;"):
        kinematics.feasible_psi(pose, cs=(1, -1, 1e300))


def test_base_seeds_that_would_wrap_are_refused_naming_the_range():
    config = {"objects": ["cube_40"], "max_steps": 4}
    message = (
        rf"seed = {SEED_MAX}; allowed: 0\.\.={SEED_MAX - 1} \(environment i is seeded "
        r"seed \+ i, and 2 environments must not pass 2\^64 - 1\)"
    )
    with pytest.raises(trigrasp.InvalidInputError, match=message):
        GraspVectorEnv(num_envs=2, config=config, seed=SEED_MAX)
    with pytest.raises(trigrasp.InvalidInputError, match=message):
        GraspEnvPool(num_envs=2, config=config, seed=SEED_MAX)
    envs = GraspVectorEnv(num_envs=2, config=config, seed=SEED_MAX - 1)
    with pytest.raises(trigrasp.InvalidInputError, match=message):
        envs.reset(seed=SEED_MAX)
    obs, _ = envs.reset(seed=SEED_MAX - 1)
    assert np.isfinite(obs).all()
    # One environment may take the largest seed.
    single = GraspVectorEnv(num_envs=1, config=config, seed=SEED_MAX)
    single.reset()


def test_seeded_runs_are_unchanged_by_the_seed_check():
    config = {"objects": ["cube_40", "can"], "max_steps": 5}
    a = GraspVectorEnv(num_envs=3, config=config, seed=7)
    b = GraspEnvPool(num_envs=3, config=config, seed=7)
    obs_a, _ = a.reset(seed=11)
    obs_b, info_b = b.reset(seed=11)
    order = np.argsort(info_b["env_id"])
    np.testing.assert_array_equal(obs_a, obs_b[order])


def test_unknown_reset_options_are_refused_naming_the_key():
    config = {"objects": ["cube_40"], "max_steps": 4}
    message = r"invalid input: reset option 'objekt'; allowed: none \(reset takes no options\)"
    env = GraspEnv(config)
    with pytest.raises(trigrasp.InvalidInputError, match=message):
        env.reset(seed=0, options={"objekt": "can"})
    env.reset(seed=0, options={})
    env.reset(seed=0, options=None)
    envs = GraspVectorEnv(num_envs=2, config=config)
    with pytest.raises(trigrasp.InvalidInputError, match=message):
        envs.reset(seed=0, options={"objekt": "can"})
    envs.reset(seed=0, options={})


def _threads() -> int:
    """Threads of this process (Linux)."""
    return len(os.listdir("/proc/self/task"))


def _settles_to(expected: int, timeout_s: float = 10.0) -> int:
    """The thread count once it reaches ``expected`` (or when the timeout ends)."""
    deadline = time.monotonic() + timeout_s
    while _threads() != expected and time.monotonic() < deadline:
        time.sleep(0.05)
    return _threads()


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
def test_close_releases_native_environments_and_worker_threads():
    config = {"objects": ["cube_40"], "max_steps": 4}
    before = _threads()
    pool = GraspEnvPool(num_envs=4, batch_size=2, config=config, threads=3)
    assert _threads() >= before + 3
    pool.async_reset(seed=0)
    pool.close()
    assert _settles_to(before) == before
    pool.close()  # idempotent
    with pytest.raises(trigrasp.TriGraspError, match="closed"):
        pool.recv()
    with pytest.raises(trigrasp.TriGraspError, match="closed"):
        pool.async_reset(seed=0)

    envs = GraspVectorEnv(num_envs=2, config=config, threads=2)
    envs.reset(seed=0)
    envs.step(np.zeros((2, 4), dtype=np.float32))
    assert _threads() >= before + 2
    envs.close()
    assert _settles_to(before) == before
    envs.close()
    with pytest.raises(trigrasp.TriGraspError, match="closed"):
        envs.step(np.zeros((2, 4), dtype=np.float32))
    with pytest.raises(trigrasp.TriGraspError, match="closed"):
        envs.reset(seed=0)

    env = GraspEnv(config)
    env.reset(seed=0)
    env.close()
    env.close()
    with pytest.raises(trigrasp.TriGraspError, match="closed"):
        env.reset(seed=0)
